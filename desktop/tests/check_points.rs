//! `gtpfa check --points`: decisions on hand-placed points, the summary, the report, `--kept`,
//! NaN points, every point format, Contact-GraspNet candidates and bad input (exit code 2).

#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};

use assert_cmd::Command;
use gtpfa::grasp::Grasp;
use gtpfa::math::{Pose, Vec3};

fn gtpfa() -> Command {
    Command::cargo_bin("gtpfa").expect("binary built")
}

fn stdout(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn stderr(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// A float32 `.npy` of `shape`, written byte by byte (not with our writer).
fn npy_f32(shape: &str, values: &[f32]) -> Vec<u8> {
    let dict = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': {shape}, }}");
    let total = (10 + dict.len() + 1).div_ceil(64) * 64;
    let mut b = b"\x93NUMPY\x01\x00".to_vec();
    b.extend_from_slice(&((total - 10) as u16).to_le_bytes());
    b.extend_from_slice(dict.as_bytes());
    b.resize(total - 1, b' ');
    b.push(b'\n');
    for v in values {
        b.extend_from_slice(&v.to_le_bytes());
    }
    b
}

/// An `(N, 3)` float32 `.npy`.
fn npy_points(points: &[[f32; 3]]) -> Vec<u8> {
    npy_f32(&format!("({}, 3)", points.len()), points.as_flattened())
}

/// Four grasps 1 m apart along x, all with our identity orientation (approach +z, closing +y),
/// width 4 cm, depth 2 cm.
fn grasps() -> Vec<Grasp> {
    (0..4)
        .map(|i| Grasp { depth: 0.02, ..Grasp::new(Pose::from_translation(Vec3::new(i as f32, 0.0, 0.0)), 0.04) })
        .collect()
}

/// Points placed by hand against graspnetAPI's boxes (height 0.02 along x, fingers 0.01 wide
/// outside ±w/2 = ±0.02 along y, from z = −0.02 to the depth 0.02, palm z ∈ (−0.03, −0.02)):
///
/// - grasp 0: 12 points between the fingers → passes;
/// - grasp 1: the same 12, and one in the left finger (y = −0.025) → collision_points;
/// - grasp 2: 3 points between the fingers (fewer than 10) → empty;
/// - grasp 3: the 12, and one in the palm (z = −0.025) → collision_points.
///
/// Plus two NaN points (dropped with a warning).
fn scene() -> Vec<[f32; 3]> {
    let inner = |cx: f32, n: usize| -> Vec<[f32; 3]> {
        (0..n).map(|k| [cx, -0.011 + 0.002 * k as f32, 0.004 * (k % 3) as f32 - 0.004]).collect()
    };
    let mut p = inner(0.0, 12);
    p.extend(inner(1.0, 12));
    p.push([1.0, -0.025, 0.0]);
    p.extend(inner(2.0, 3));
    p.push([f32::NAN, 0.0, 0.0]);
    p.extend(inner(3.0, 12));
    p.push([3.0, 0.0, -0.025]);
    p.push([0.5, f32::INFINITY, 0.0]);
    p
}

struct Files {
    _dir: tempfile::TempDir,
    root: PathBuf,
}

impl Files {
    fn new() -> Self {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path().to_path_buf();
        Self { _dir: dir, root }
    }

    fn write(&self, name: &str, bytes: &[u8]) -> PathBuf {
        let p = self.root.join(name);
        std::fs::write(&p, bytes).unwrap();
        p
    }

    fn path(&self, name: &str) -> PathBuf {
        self.root.join(name)
    }
}

fn check(points: &Path, cands: &Path, extra: &[&str]) -> std::process::Output {
    gtpfa().arg("check").arg("--points").arg(points).arg("--candidates").arg(cands).args(extra).output().unwrap()
}

fn report_reasons(report: &serde_json::Value) -> Vec<Vec<String>> {
    report["candidates"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["reasons"].as_array().unwrap().iter().map(|s| s.as_str().unwrap().to_owned()).collect())
        .collect()
}

fn expected_reasons() -> Vec<Vec<String>> {
    vec![vec![], vec!["collision_points".into()], vec!["empty".into()], vec!["collision_points".into()]]
}

#[test]
fn hand_placed_points_give_the_expected_decisions_report_and_kept() {
    let f = Files::new();
    let points = f.write("scene.npy", &npy_points(&scene()));
    let cands = f.write("grasps.npy", &gtpfa::io::write_graspnet_npy(&grasps()));
    let (report, kept) = (f.path("report.json"), f.path("kept.npy"));
    let out = check(&points, &cands, &["--out", report.to_str().unwrap(), "--kept", kept.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = stdout(&out);
    assert!(text.contains("4 candidates, 1 pass (25.0%)"), "{text}");
    assert!(text.contains("collision_points         2 ( 50.0%)"), "{text}");
    assert!(text.contains("empty                    1 ( 25.0%)"), "{text}");
    assert!(
        stderr(&out).contains("2 of 43 points have a NaN or infinite coordinate (the first at row 28)"),
        "{}",
        stderr(&out)
    );

    let r: serde_json::Value = serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
    assert_eq!(r["format"], "gtpfa.check-points-report");
    assert_eq!(r["version"], 1);
    assert_eq!(r["config"]["rule"], "graspnet-eval");
    assert_eq!(r["config"]["parameters"]["empty_thresh"], 10);
    assert_eq!(r["points"]["total"], 43);
    assert_eq!(r["points"]["dropped_non_finite"], 2);
    assert_eq!(r["summary"]["passed"], 1);
    assert_eq!(r["summary"]["reason_counts"]["collision_points"], 2);
    assert_eq!(report_reasons(&r), expected_reasons());
    let c = &r["candidates"];
    assert_eq!(c[0]["counts"]["inner"], 12);
    assert_eq!(c[1]["counts"]["left"], 1);
    assert_eq!(c[1]["counts"]["right"], 0);
    assert_eq!(c[2]["counts"]["inner"], 3);
    assert_eq!(c[3]["counts"]["bottom"], 1);
    assert_eq!(c[3]["grasp"]["translation"][0], 3.0);

    // --kept: the one passing grasp, readable as a GraspNet array.
    let back = gtpfa::io::read_graspnet_npy(&std::fs::read(&kept).unwrap()).unwrap();
    assert_eq!(back.len(), 1);
    assert!((back[0].centre() - Vec3::ZERO).length() < 1e-6);
    assert!((back[0].approach() - Vec3::Z).length() < 1e-6);
}

#[test]
fn pcd_ascii_pcd_binary_and_ply_give_the_same_decisions() {
    let f = Files::new();
    let pts = scene();
    let cands = f.write("grasps.npy", &gtpfa::io::write_graspnet_npy(&grasps()));
    let n = pts.len();
    let mut ascii = format!(
        "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH {n}\nHEIGHT 1\nPOINTS {n}\nDATA ascii\n"
    );
    for p in &pts {
        ascii.push_str(&format!("{} {} {}\n", p[0], p[1], p[2]));
    }
    let mut binary = format!(
        "FIELDS x y z intensity\nSIZE 4 4 4 2\nTYPE F F F U\nCOUNT 1 1 1 1\nWIDTH {n}\nHEIGHT 1\nPOINTS {n}\nDATA binary\n"
    )
    .into_bytes();
    for p in &pts {
        for v in p {
            binary.extend_from_slice(&v.to_le_bytes());
        }
        binary.extend_from_slice(&7_u16.to_le_bytes());
    }
    let mut ply = format!(
        "ply\nformat binary_little_endian 1.0\nelement vertex {n}\nproperty float x\nproperty float y\n\
         property float z\nproperty uchar red\nend_header\n"
    )
    .into_bytes();
    for p in &pts {
        for v in p {
            ply.extend_from_slice(&v.to_le_bytes());
        }
        ply.push(200);
    }
    for (name, bytes) in [("a.pcd", ascii.into_bytes()), ("b.pcd", binary), ("c.ply", ply)] {
        let points = f.write(name, &bytes);
        let report = f.path("r.json");
        let out = check(&points, &cands, &["--out", report.to_str().unwrap()]);
        assert!(out.status.success(), "{name}: {}", stderr(&out));
        let r: serde_json::Value = serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
        assert_eq!(report_reasons(&r), expected_reasons(), "{name}");
        assert_eq!(r["points"]["dropped_non_finite"], 2, "{name}");
    }
}

#[test]
fn crop_boxes_and_the_model_free_rule() {
    let f = Files::new();
    let points = f.write("scene.npy", &npy_points(&scene()));
    let cands = f.write("grasps.npy", &gtpfa::io::write_graspnet_npy(&grasps()));
    let report = f.path("r.json");
    // A crop box around grasp 1 only: its finger point stays, every other grasp becomes empty.
    let out = check(&points, &cands, &["--crop", "0.9,-0.1,-0.1,1.1,0.1,0.1", "--out", report.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
    let r: serde_json::Value = serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
    assert_eq!(r["points"]["used"], 13);
    let reasons = report_reasons(&r);
    assert_eq!(reasons[0], vec!["empty"]);
    assert_eq!(reasons[1], vec!["collision_points"]);
    // `auto` (centres ± 5 cm) keeps every finite point here: the same decisions as no crop.
    let out = check(&points, &cands, &["--crop", "auto", "--out", report.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
    let r: serde_json::Value = serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
    assert_eq!(report_reasons(&r), expected_reasons());
    // The model-free rule: voxel size in the config, ious in every row.
    let out = check(&points, &cands, &["--rule", "model-free", "--voxel", "0.004", "--out", report.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
    let r: serde_json::Value = serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
    assert_eq!(r["config"]["rule"], "model-free");
    assert_eq!(r["config"]["parameters"]["voxel_size"], 0.004);
    assert!(r["candidates"][0]["ious"]["global"].is_number());
}

#[test]
fn contact_graspnet_predictions_are_converted_and_checked() {
    let f = Files::new();
    // Grasp 0 of the fixture: centre (0.1, 0.2, 0.3966), approach −z, closing x, width 0.035.
    // 12 points between its fingers along x; nothing near the other two grasps.
    let pts: Vec<[f32; 3]> = (0..12).map(|k| [0.1 - 0.011 + 0.002 * k as f32, 0.2, 0.3966 + 0.001]).collect();
    let points = f.write("scene.npy", &npy_points(&pts));
    let cands = Path::new(env!("CARGO_MANIFEST_DIR")).join("../core/tests/data/cgn_predictions.npz");
    let report = f.path("r.json");
    let out = check(&points, &cands, &["--out", report.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = stdout(&out);
    assert!(text.contains("Contact-GraspNet segments 1 (2), 4 (1); widths from contact_pts"), "{text}");
    assert!(text.contains("3 candidates, 1 pass"), "{text}");
    let r: serde_json::Value = serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
    assert_eq!(r["candidates_file"]["format"], "contact_graspnet_npz");
    assert_eq!(report_reasons(&r)[0], Vec::<String>::new());
    assert_eq!(r["candidates"][0]["counts"]["inner"], 12);
    assert_eq!(r["candidates"][2]["grasp"]["object_id"], 4);
}

fn assert_bad(out: &std::process::Output, needles: &[&str]) {
    assert_eq!(out.status.code(), Some(2), "stdout {}\nstderr {}", stdout(out), stderr(out));
    let e = stderr(out);
    for n in needles {
        assert!(e.contains(n), "`{n}` not in: {e}");
    }
    assert!(!e.contains("panicked"), "{e}");
}

#[test]
fn bad_point_clouds_are_exit_2_with_the_file_name() {
    let f = Files::new();
    let cands = f.write("grasps.npy", &gtpfa::io::write_graspnet_npy(&grasps()));
    let good = npy_points(&scene());
    let truncated = f.write("truncated.npy", &good[..good.len() - 5]);
    assert_bad(&check(&truncated, &cands, &[]), &["truncated.npy", "truncated"]);
    // N × 2: wrong column count.
    let two = f.write("two.npy", &npy_f32("(4, 2)", &[0.0; 8]));
    assert_bad(&check(&two, &cands, &[]), &["two.npy", "2 columns"]);
    // A PCD whose POINTS disagrees with WIDTH × HEIGHT.
    let lie =
        f.write("lie.pcd", b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 3\nHEIGHT 1\nPOINTS 5\nDATA ascii\n0 0 0\n");
    assert_bad(&check(&lie, &cands, &[]), &["lie.pcd", "POINTS 5 disagrees"]);
    // A PCD ascii line with a bad value names the row and the field.
    let word = f.write("word.pcd", b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nDATA ascii\n0 0 0\n0 zero 0\n");
    assert_bad(&check(&word, &cands, &[]), &["word.pcd", "row 1", "`y`"]);
    // Only NaN points.
    let nan = f.write("nan.npy", &npy_points(&[[f32::NAN, 0.0, 0.0]; 4]));
    assert_bad(&check(&nan, &cands, &[]), &["nan.npy", "no finite points", "all 4 points"]);
    // Points in millimetres: nothing near any grasp.
    let far: Vec<[f32; 3]> = scene().iter().map(|p| [p[0] * 1000.0 + 50.0, p[1] * 1000.0, p[2] * 1000.0]).collect();
    let far = f.write("far.npy", &npy_points(&far));
    assert_bad(&check(&far, &cands, &[]), &["far.npy", "same frame", "metres"]);
    // Unknown extension, missing file, a directory.
    let xyz = f.write("scene.xyz", b"0 0 0\n");
    assert_bad(&check(&xyz, &cands, &[]), &["scene.xyz", ".npy, .pcd or .ply"]);
    assert_bad(&check(&f.path("missing.npy"), &cands, &[]), &["missing.npy", "no such file"]);
    std::fs::create_dir(f.path("cloud.npy")).unwrap();
    assert_bad(&check(&f.path("cloud.npy"), &cands, &[]), &["cloud.npy", "directory"]);
    // A crop box that keeps nothing.
    let points = f.write("scene.npy", &good);
    assert_bad(&check(&points, &cands, &["--crop", "5,5,5,6,6,6"]), &["scene.npy", "keeps none"]);
    assert_bad(&check(&points, &cands, &["--crop", "1,2,3"]), &["--crop", "six numbers"]);
}

#[test]
fn bad_candidates_and_flag_mixes_are_exit_2() {
    let f = Files::new();
    let points = f.write("scene.npy", &npy_points(&scene()));
    let cands = f.write("grasps.npy", &gtpfa::io::write_graspnet_npy(&grasps()));
    let npz = f.write("preds.npz", b"PK\x03\x04 not a zip at all");
    assert_bad(&check(&points, &npz, &[]), &["preds.npz", "Contact-GraspNet"]);
    let txt = f.write("grasps.txt", b"0 0 0");
    assert_bad(&check(&points, &txt, &[]), &["grasps.txt", "unknown candidates format"]);
    assert_bad(&check(&points, &cands, &["--voxel", "0.01"]), &["--voxel", "model-free"]);
    assert_bad(&check(&points, &cands, &["--task", "pick-cube"]), &["--points", "--task"]);
    assert_bad(&check(&points, &cands, &["--gripper", "panda"]), &["--gripper"]);
    let out = gtpfa().args(["check", "--points"]).arg(&points).output().unwrap();
    assert_bad(&out, &["--candidates"]);
    let out = gtpfa().args(["check", "--help"]).output().unwrap();
    let help = stdout(&out);
    assert!(help.contains("--points") && help.contains("same frame (camera or world)"), "{help}");
}
