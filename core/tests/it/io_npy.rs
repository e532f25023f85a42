//! GraspNet `.npy` reading and writing. The reader is checked against files assembled by hand
//! here (header text written out literally), so it is tested independently of the writer.

#![allow(clippy::unwrap_used)]

use gtpfa::error::{Error, Location};
use gtpfa::grasp::Grasp;
use gtpfa::io::{read_graspnet_npy, write_graspnet_npy};
use gtpfa::math::{Pose, Vec3};

use crate::support::Rng;

// ---------------------------------------------------------------------------------------------
// Hand-built npy files.

/// An npy 1.0 file with the given header dictionary text (padded like numpy) and raw data.
fn npy_v1(dict: &str, data: &[u8]) -> Vec<u8> {
    let mut header = dict.to_owned();
    while !(10 + header.len() + 1).is_multiple_of(64) {
        header.push(' ');
    }
    header.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(data);
    out
}

/// An npy 2.0 file (4-byte header length).
fn npy_v2(dict: &str, data: &[u8]) -> Vec<u8> {
    let header = format!("{dict}\n");
    let mut out = b"\x93NUMPY\x02\x00".to_vec();
    out.extend_from_slice(&(header.len() as u32).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(data);
    out
}

fn dict(descr: &str, fortran: bool, shape: &str) -> String {
    let f = if fortran { "True" } else { "False" };
    format!("{{'descr': '{descr}', 'fortran_order': {f}, 'shape': {shape}, }}")
}

fn f32_bytes(values: &[f64]) -> Vec<u8> {
    values.iter().flat_map(|&v| (v as f32).to_le_bytes()).collect()
}

fn f64_bytes(values: &[f64]) -> Vec<u8> {
    values.iter().flat_map(|&v| v.to_le_bytes()).collect()
}

/// Row 0: identity GraspNet rotation (approach +x, closing +y, height +z).
/// Row 1: top-down grasp: approach −z, closing +x, height = approach × closing = −y.
/// Matrices are written row-major, as GraspNet does.
fn two_rows() -> Vec<f64> {
    #[rustfmt::skip]
    let rows = vec![
        // score width height depth | rotation row-major      | translation     | object id
        0.9, 0.05, 0.02, 0.03,        1.0, 0.0, 0.0,
                                      0.0, 1.0, 0.0,
                                      0.0, 0.0, 1.0,            0.1, 0.2, 0.3,    7.0,
        0.4, 0.08, 0.01, 0.02,        0.0, 1.0, 0.0,
                                      0.0, 0.0, -1.0,
                                      -1.0, 0.0, 0.0,           -0.1, 0.0, 0.5,   -1.0,
    ];
    rows
}

fn close(a: Vec3, b: Vec3) -> bool {
    (a - b).length() < 1e-6
}

fn check_two_rows(g: &[Grasp]) {
    assert_eq!(g.len(), 2);
    let a = &g[0];
    assert!((a.score - 0.9).abs() < 1e-6);
    assert!((a.width - 0.05).abs() < 1e-7);
    assert!((a.height - 0.02).abs() < 1e-7);
    assert!((a.depth - 0.03).abs() < 1e-7);
    assert_eq!(a.object_id, 7);
    assert!(close(a.centre(), Vec3::new(0.1, 0.2, 0.3)));
    // GraspNet x approach → our z approach; closing y → y; our x = y × z = −(GraspNet height).
    assert!(close(a.approach(), Vec3::X), "{:?}", a.approach());
    assert!(close(a.closing_axis(), Vec3::Y));
    assert!(close(a.binormal(), -Vec3::Z));

    let b = &g[1];
    assert!((b.score - 0.4).abs() < 1e-6);
    assert!((b.width - 0.08).abs() < 1e-7);
    assert_eq!(b.object_id, -1);
    assert!(close(b.centre(), Vec3::new(-0.1, 0.0, 0.5)));
    assert!(close(b.approach(), -Vec3::Z), "{:?}", b.approach());
    assert!(close(b.closing_axis(), Vec3::X), "{:?}", b.closing_axis());
    assert!(close(b.binormal(), Vec3::Y), "{:?}", b.binormal());
}

/// The same values in Fortran (column-major) order.
fn to_fortran(rows: &[f64], n: usize) -> Vec<f64> {
    let mut out = vec![0.0; rows.len()];
    for i in 0..n {
        for j in 0..17 {
            out[j * n + i] = rows[i * 17 + j];
        }
    }
    out
}

// ---------------------------------------------------------------------------------------------
// Good inputs.

#[test]
fn reads_hand_built_f32_c_order() {
    let bytes = npy_v1(&dict("<f4", false, "(2, 17)"), &f32_bytes(&two_rows()));
    check_two_rows(&read_graspnet_npy(&bytes).unwrap());
}

#[test]
fn reads_hand_built_f64_c_order() {
    let bytes = npy_v1(&dict("<f8", false, "(2, 17)"), &f64_bytes(&two_rows()));
    check_two_rows(&read_graspnet_npy(&bytes).unwrap());
}

#[test]
fn reads_fortran_order_f32_and_f64() {
    let f = to_fortran(&two_rows(), 2);
    let b32 = npy_v1(&dict("<f4", true, "(2, 17)"), &f32_bytes(&f));
    check_two_rows(&read_graspnet_npy(&b32).unwrap());
    let b64 = npy_v1(&dict("<f8", true, "(2, 17)"), &f64_bytes(&f));
    check_two_rows(&read_graspnet_npy(&b64).unwrap());
}

#[test]
fn reads_version_2_header_and_odd_spacing() {
    let bytes = npy_v2(&dict("<f8", false, "(2, 17)"), &f64_bytes(&two_rows()));
    check_two_rows(&read_graspnet_npy(&bytes).unwrap());
    // No trailing comma, double quotes, other key order, Python 2 longs.
    let d = "{\"shape\":(2L,17L),\"fortran_order\":False,\"descr\":\"<f4\"}";
    let bytes = npy_v1(d, &f32_bytes(&two_rows()));
    check_two_rows(&read_graspnet_npy(&bytes).unwrap());
}

#[test]
fn one_dimensional_row_is_one_grasp() {
    let row = &two_rows()[..17];
    let bytes = npy_v1(&dict("<f8", false, "(17,)"), &f64_bytes(row));
    let g = read_graspnet_npy(&bytes).unwrap();
    assert_eq!(g.len(), 1);
    assert_eq!(g[0].object_id, 7);
}

#[test]
fn zero_rows_is_empty() {
    let bytes = npy_v1(&dict("<f4", false, "(0, 17)"), &[]);
    assert!(read_graspnet_npy(&bytes).unwrap().is_empty());
    let bytes = npy_v1(&dict("<f8", true, "(0, 17)"), &[]);
    assert!(read_graspnet_npy(&bytes).unwrap().is_empty());
    assert!(read_graspnet_npy(&write_graspnet_npy(&[])).unwrap().is_empty());
}

#[test]
fn writer_matches_graspnet_layout_byte_for_byte() {
    // Internal identity pose: approach +z, closing +y, binormal +x. In GraspNet's columns
    // (approach, closing, height = approach × closing) that is (z, y, −x).
    let g0 = Grasp {
        score: 0.75,
        depth: 0.03,
        height: 0.015,
        object_id: 12,
        ..Grasp::new(Pose::from_translation(Vec3::new(0.5, -0.25, 1.0)), 0.0625)
    };
    let bytes = write_graspnet_npy(&[g0, g0]);

    let header = "{'descr': '<f4', 'fortran_order': False, 'shape': (2, 17), }";
    assert_eq!(&bytes[..8], b"\x93NUMPY\x01\x00");
    let hlen = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    assert_eq!((10 + hlen) % 64, 0, "data must start 64-byte aligned like numpy's");
    let text = std::str::from_utf8(&bytes[10..10 + hlen]).unwrap();
    assert!(text.starts_with(header), "{text:?}");
    assert!(text.ends_with('\n'));
    assert!(text[header.len()..text.len() - 1].bytes().all(|b| b == b' '));

    #[rustfmt::skip]
    let row: [f64; 17] = [
        0.75, 0.0625, 0.015, 0.03,
        0.0, 0.0, -1.0,
        0.0, 1.0, 0.0,
        1.0, 0.0, 0.0,
        0.5, -0.25, 1.0,
        12.0,
    ];
    let mut expected = f32_bytes(&row);
    expected.extend(f32_bytes(&row));
    assert_eq!(&bytes[10 + hlen..], &expected[..]);
}

fn random_grasps(rng: &mut Rng, n: usize) -> Vec<Grasp> {
    (0..n)
        .map(|i| {
            let q = rng.rough_quat();
            let t = Vec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(0.0, 2.0));
            Grasp {
                score: rng.unit(),
                depth: rng.range(0.0, 0.04),
                height: rng.range(0.0, 0.03),
                object_id: i as i32 - 1,
                ..Grasp::new(Pose::from_parts(t, q), rng.range(0.0, 0.1))
            }
        })
        .collect()
}

#[test]
fn write_then_read_round_trips() {
    let mut rng = Rng(7);
    let grasps = random_grasps(&mut rng, 200);
    let back = read_graspnet_npy(&write_graspnet_npy(&grasps)).unwrap();
    assert_eq!(back.len(), grasps.len());
    for (a, b) in grasps.iter().zip(&back) {
        assert_eq!(a.score, b.score);
        assert_eq!(a.width, b.width);
        assert_eq!(a.depth, b.depth);
        assert_eq!(a.height, b.height);
        assert_eq!(a.object_id, b.object_id);
        assert_eq!(a.centre(), b.centre());
        let angle = a.pose.rotation.angle_between(b.pose.rotation);
        assert!(angle < 1e-3, "rotation changed by {angle} rad");
        assert!((a.approach() - b.approach()).length() < 1e-5);
        assert!((a.closing_axis() - b.closing_axis()).length() < 1e-5);
    }
}

#[test]
fn f64_file_of_written_values_reads_the_same() {
    // Convert a written f32 file to f64 by hand (same header except the dtype) and compare.
    let mut rng = Rng(11);
    let grasps = random_grasps(&mut rng, 20);
    let bytes = write_graspnet_npy(&grasps);
    let hlen = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    let values: Vec<f64> =
        bytes[10 + hlen..].chunks_exact(4).map(|c| f64::from(f32::from_le_bytes([c[0], c[1], c[2], c[3]]))).collect();
    let f64_file = npy_v1(&dict("<f8", false, "(20, 17)"), &f64_bytes(&values));
    assert_eq!(read_graspnet_npy(&f64_file).unwrap(), read_graspnet_npy(&bytes).unwrap());
}

// ---------------------------------------------------------------------------------------------
// Bad inputs: structure.

fn parse_err(bytes: &[u8]) -> String {
    match read_graspnet_npy(bytes) {
        Err(e @ Error::Parse { .. }) => e.to_string(),
        Err(e) => panic!("expected a parse error, got {e:?}"),
        Ok(g) => panic!("expected an error, got {} grasps", g.len()),
    }
}

fn assert_parse_err(bytes: &[u8], needle: &str) {
    let msg = parse_err(bytes);
    assert!(msg.starts_with("npy parse error"), "{msg}");
    assert!(msg.contains(needle), "`{msg}` should mention `{needle}`");
}

#[test]
fn rejects_non_npy_and_truncated_preambles() {
    assert_parse_err(b"", "truncated");
    assert_parse_err(b"\x93NUM", "truncated");
    assert_parse_err(b"hello world, this is not npy", "magic");
    assert_parse_err(b"PK\x03\x04 an npz is a zip", "magic");
    assert_parse_err(b"\x93NUMPY\x04\x00\x10\x00{}", "version 4.0");
    assert_parse_err(b"\x93NUMPY\x02\x00\x10\x00", "truncated");
    // Declared header length larger than the file (both versions), including 4 GiB.
    assert_parse_err(b"\x93NUMPY\x01\x00\xff\xff{'descr'", "truncated header");
    assert_parse_err(b"\x93NUMPY\x02\x00\xff\xff\xff\xff{", "truncated header");
}

#[test]
fn rejects_malformed_header_dicts() {
    let data = f32_bytes(&two_rows());
    for (d, needle) in [
        ("", "expected `{`"),
        ("[1, 2]", "expected `{`"),
        ("{'descr': '<f4', 'fortran_order': False, 'shape': (2, 17), ", "expected a quoted string"),
        ("{'descr': '<f4', 'fortran_order': False}", "no 'shape'"),
        ("{'fortran_order': False, 'shape': (2, 17)}", "no 'descr'"),
        ("{'descr': '<f4', 'shape': (2, 17)}", "no 'fortran_order'"),
        ("{'descr': '<f4', 'fortran_order': False, 'shape': (2, 17), 'extra': 1}", "'extra'"),
        ("{'descr': '<f4', 'descr': '<f4', 'fortran_order': False, 'shape': (2, 17)}", "twice"),
        ("{'descr': '<f4', 'fortran_order': 0, 'shape': (2, 17)}", "'fortran_order'"),
        ("{'descr': '<f4', 'fortran_order': False, 'shape': '2, 17'}", "wrong type"),
        ("{'descr': '<f4', 'fortran_order': False, 'shape': (2, 17}", "tuple"),
        ("{'descr': '<f4', 'fortran_order': False, 'shape': (2, 17.0)}", "tuple"),
        ("{'descr': '<f4', 'fortran_order': False, 'shape': (-2, 17)}", "negative"),
        ("{'descr': '<f4', 'fortran_order': False, 'shape': (99999999999999999999999, 17)}", "too large"),
        ("{'descr': '<f4', 'fortran_order': False, 'shape': (2, 17)} trailing", "after the header"),
        ("{'descr': '<f\\x34', 'fortran_order': False, 'shape': (2, 17)}", "escape"),
        ("{'descr': '<f4, 'fortran_order': False, 'shape': (2, 17)}", "expected `,` or `}`"),
        ("{'descr' '<f4', 'fortran_order': False, 'shape': (2, 17)}", "expected `:`"),
        ("{'descr': '<f4', 'fortran_order': Fals, 'shape': (2, 17)}", "unexpected value"),
    ] {
        assert_parse_err(&npy_v1(d, &data), needle);
    }
    // Not UTF-8: replace the placeholder `#` with a byte that never occurs in UTF-8.
    let mut bytes = npy_v1("{'descr': '#', 'fortran_order': False, 'shape': (2, 17)}", &data);
    for b in bytes.iter_mut().filter(|b| **b == b'#') {
        *b = 0xff;
    }
    assert_parse_err(&bytes, "UTF-8");
}

#[test]
fn rejects_unsupported_dtypes() {
    let data = vec![0u8; 2 * 17 * 8];
    for (descr, needle) in [
        ("<i8", "dtype '<i8' is not supported"),
        ("<i4", "dtype '<i4'"),
        ("<f2", "dtype '<f2'"),
        ("|u1", "dtype '|u1'"),
        ("<c16", "dtype '<c16'"),
        ("|O", "dtype '|O'"),
        (">f4", "big-endian"),
        (">f8", "big-endian"),
    ] {
        assert_parse_err(&npy_v1(&dict(descr, false, "(2, 17)"), &data), needle);
    }
    let structured = "{'descr': [('score', '<f4'), ('width', '<f4')], 'fortran_order': False, 'shape': (2,)}";
    assert_parse_err(&npy_v1(structured, &data), "structured");
}

#[test]
fn rejects_wrong_shapes() {
    let data = f32_bytes(&two_rows());
    for (shape, needle) in [
        ("()", "0-dimensional"),
        ("(34,)", "1-D array of length 34"),
        ("(0,)", "1-D array of length 0"),
        ("(2, 16)", "16 columns"),
        ("(17, 2)", "2 columns"),
        ("(1, 2, 17)", "3-D array of shape (1, 2, 17)"),
        ("(2, 17, 1)", "3-D"),
    ] {
        assert_parse_err(&npy_v1(&dict("<f4", false, shape), &data), needle);
    }
}

#[test]
fn lying_shapes_are_errors_not_allocations() {
    // Each of these declares far more data than is present; none may allocate for it.
    let data = f32_bytes(&two_rows());
    for shape in ["(1000000000000, 17)", "(18446744073709551615, 17)", "(1085102592571150095, 17)"] {
        let msg = parse_err(&npy_v1(&dict("<f8", false, shape), &data));
        assert!(msg.contains("truncated") || msg.contains("too large"), "{msg}");
    }
}

#[test]
fn rejects_truncated_and_oversized_data() {
    let mut data = f32_bytes(&two_rows());
    data.pop();
    let msg = parse_err(&npy_v1(&dict("<f4", false, "(2, 17)"), &data));
    assert!(msg.contains("truncated data") && msg.contains("needs 136 bytes") && msg.contains("found 135"), "{msg}");
    // f64 declared, f32 data present.
    let msg = parse_err(&npy_v1(&dict("<f8", false, "(2, 17)"), &f32_bytes(&two_rows())));
    assert!(msg.contains("needs 272 bytes"), "{msg}");
    let mut data = f32_bytes(&two_rows());
    data.extend_from_slice(&[0, 0, 0, 0]);
    assert_parse_err(&npy_v1(&dict("<f4", false, "(2, 17)"), &data), "4 unexpected trailing bytes");
}

// ---------------------------------------------------------------------------------------------
// Bad inputs: values. Errors must name the row and the field.

fn with_value(rows: &mut [f64], row: usize, col: usize, v: f64) {
    rows[row * 17 + col] = v;
}

fn three_rows() -> Vec<f64> {
    let mut r = two_rows();
    r.extend_from_slice(&two_rows()[..17]);
    r
}

fn assert_invalid(bytes: &[u8], row: usize, field: &str, needle: &str) {
    match read_graspnet_npy(bytes) {
        Err(Error::Invalid { location, message }) => {
            assert_eq!(location, Location::field(row, field), "message: {message}");
            assert!(message.contains(needle), "`{message}` should mention `{needle}`");
        }
        other => panic!("expected an invalid-value error at row {row} `{field}`, got {other:?}"),
    }
    let shown = read_graspnet_npy(bytes).unwrap_err().to_string();
    assert!(shown.starts_with(&format!("row {row}, field `{field}`")), "{shown}");
}

/// Runs `case` against both float32 and float64 files of `rows`.
fn both_dtypes(rows: &[f64], row: usize, field: &str, needle: &str) {
    let n = rows.len() / 17;
    let shape = format!("({n}, 17)");
    assert_invalid(&npy_v1(&dict("<f4", false, &shape), &f32_bytes(rows)), row, field, needle);
    assert_invalid(&npy_v1(&dict("<f8", false, &shape), &f64_bytes(rows)), row, field, needle);
    let f = to_fortran(rows, n);
    assert_invalid(&npy_v1(&dict("<f8", true, &shape), &f64_bytes(&f)), row, field, needle);
}

#[test]
fn non_finite_values_name_row_and_field() {
    for (col, field, needle) in [
        (0, "score", "score is NaN"),
        (1, "width", "width is NaN"),
        (2, "height", "height is NaN"),
        (3, "depth", "depth is NaN"),
        (4, "rotation", "rotation[0][0] is NaN"),
        (9, "rotation", "rotation[1][2] is NaN"),
        (12, "rotation", "rotation[2][2] is NaN"),
        (13, "translation", "translation[0] is NaN"),
        (15, "translation", "translation[2] is NaN"),
        (16, "object_id", "object_id is NaN"),
    ] {
        let mut rows = three_rows();
        with_value(&mut rows, 2, col, f64::NAN);
        both_dtypes(&rows, 2, field, needle);
    }
    let mut rows = three_rows();
    with_value(&mut rows, 1, 14, f64::INFINITY);
    both_dtypes(&rows, 1, "translation", "translation[1] is inf");
    let mut rows = three_rows();
    with_value(&mut rows, 0, 1, f64::NEG_INFINITY);
    both_dtypes(&rows, 0, "width", "width is -inf");
}

#[test]
fn float64_values_outside_float32_range_are_errors() {
    let mut rows = three_rows();
    with_value(&mut rows, 1, 3, 1e300);
    let bytes = npy_v1(&dict("<f8", false, "(3, 17)"), &f64_bytes(&rows));
    assert_invalid(&bytes, 1, "depth", "outside the float32 range");
}

#[test]
fn negative_sizes_name_row_and_field() {
    let mut rows = three_rows();
    with_value(&mut rows, 1, 1, -0.01);
    both_dtypes(&rows, 1, "width", "negative");
    let mut rows = three_rows();
    with_value(&mut rows, 2, 2, -0.01);
    both_dtypes(&rows, 2, "height", "negative");
}

#[test]
fn non_rotations_name_row_and_field() {
    // Scaled.
    let mut rows = three_rows();
    for col in 4..13 {
        rows[17 + col] *= 2.0;
    }
    both_dtypes(&rows, 1, "rotation", "not orthonormal");
    // Reflection: negate the last row of the matrix.
    let mut rows = three_rows();
    for col in 10..13 {
        rows[2 * 17 + col] = -rows[2 * 17 + col];
    }
    both_dtypes(&rows, 2, "rotation", "reflection");
    // All zeros.
    let mut rows = three_rows();
    rows[4..13].fill(0.0);
    both_dtypes(&rows, 0, "rotation", "not orthonormal");
    // Sheared slightly beyond the tolerance.
    let mut rows = three_rows();
    with_value(&mut rows, 1, 4, 0.01);
    both_dtypes(&rows, 1, "rotation", "not orthonormal");
}

#[test]
fn object_id_must_be_an_integer() {
    let mut rows = three_rows();
    with_value(&mut rows, 2, 16, 1.5);
    both_dtypes(&rows, 2, "object_id", "not a 32-bit integer");
    let mut rows = three_rows();
    with_value(&mut rows, 0, 16, 3e9);
    both_dtypes(&rows, 0, "object_id", "not a 32-bit integer");
}

#[test]
fn first_bad_row_is_reported() {
    let mut rows = three_rows();
    with_value(&mut rows, 1, 1, -1.0);
    with_value(&mut rows, 2, 0, f64::NAN);
    both_dtypes(&rows, 1, "width", "negative");
}

// ---------------------------------------------------------------------------------------------
// Fuzz seeds (fuzz/seeds/npy/) stay valid and current: they are exactly what the writer and the
// hand-built helpers produce. Refresh with `GTPFA_UPDATE_SEEDS=1 cargo test --test io_npy`.

fn seed_files() -> Vec<(&'static str, Vec<u8>)> {
    let mut rng = Rng(3);
    let mut grasps = random_grasps(&mut rng, 4);
    grasps.push(Grasp::new(Pose::IDENTITY, 0.05));
    let f = to_fortran(&two_rows(), 2);
    vec![
        ("graspnet_f32.npy", write_graspnet_npy(&grasps)),
        ("graspnet_empty.npy", write_graspnet_npy(&[])),
        ("graspnet_f64_fortran.npy", npy_v1(&dict("<f8", true, "(2, 17)"), &f64_bytes(&f))),
        ("graspnet_v2_one_row.npy", npy_v2(&dict("<f4", false, "(17,)"), &f32_bytes(&two_rows()[17..]))),
    ]
}

#[test]
fn fuzz_seeds_are_current_and_valid() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../fuzz/seeds/npy");
    let update = std::env::var_os("GTPFA_UPDATE_SEEDS").is_some();
    if update {
        std::fs::create_dir_all(&dir).unwrap();
    }
    for (name, bytes) in seed_files() {
        assert!(read_graspnet_npy(&bytes).is_ok(), "{name} must be a valid file");
        let path = dir.join(name);
        if update {
            std::fs::write(&path, &bytes).unwrap();
        }
        let on_disk =
            std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}; run with GTPFA_UPDATE_SEEDS=1", path.display()));
        assert_eq!(on_disk, bytes, "{name} is stale; run with GTPFA_UPDATE_SEEDS=1");
    }
}

/// Files written by numpy 2.4 (`np.save`) from `graspnet_f32.npy`: `a.astype(np.float64)`,
/// `np.asfortranarray(...)`, `a.astype('>f8')` and `a.astype(np.int64)`.
#[test]
fn reads_files_written_by_numpy() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../fuzz/seeds/npy");
    let read = |name: &str| std::fs::read(dir.join(name)).unwrap();
    let reference = read_graspnet_npy(&read("graspnet_f32.npy")).unwrap();
    assert_eq!(reference.len(), 5);
    assert_eq!(read_graspnet_npy(&read("numpy_f64.npy")).unwrap(), reference);
    assert_eq!(read_graspnet_npy(&read("numpy_f64_fortran.npy")).unwrap(), reference);
    assert_parse_err(&read("numpy_big_endian.npy"), "big-endian dtype '>f8'");
    assert_parse_err(&read("numpy_int64.npy"), "dtype '<i8' is not supported");
}
