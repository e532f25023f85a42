//! Hostile inputs the core must refuse with a message naming the problem (line, row, field) or
//! read correctly anyway: byte order marks, inside-out and inconsistently oriented meshes, OBJ
//! syntax errors, binary STL files whose size does not match their count, gripper and grasp
//! numbers in the wrong unit, view angles, label counts in words.

#![allow(clippy::unwrap_used)]

use std::collections::BTreeMap;

use gtpfa::attribution::labels::LabelCounts;
use gtpfa::camera::{Camera, View};
use gtpfa::episode::{EpisodeRecord, parse_records};
use gtpfa::grasp::Grasp;
use gtpfa::gripper::Gripper;
use gtpfa::io::{GraspFrame, read_graspnet_npy, read_grasps_json, write_graspnet_npy, write_grasps_json};
use gtpfa::math::{Pose, Vec3};
use gtpfa::mesh::{Mesh, MeshFormat};
use gtpfa::object::{ObjectModel, no_files};
use gtpfa::prior::{MarkFile, MarkTable, TaskPrior, parse_reply};

const BOM: &str = "\u{feff}";

/// A unit cube [0, 1]³ as OBJ text with outward-facing (counter-clockwise) triangles.
const CUBE_OBJ: &str = "\
v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n\
f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 2 3 7\nf 2 7 6\nf 3 4 8\nf 3 8 7\nf 4 1 5\nf 4 5 8\n";

fn cube() -> Mesh {
    Mesh::parse(CUBE_OBJ.as_bytes(), MeshFormat::Obj).unwrap()
}

/// The same cube with every triangle wound the other way (normals pointing in).
fn inside_out(m: &Mesh) -> Mesh {
    Mesh::new(m.vertices.clone(), m.triangles.iter().map(|&[a, b, c]| [a, c, b]).collect()).unwrap()
}

/// Binary STL bytes of `m`, with the triangle count field set to `count`.
fn binary_stl(m: &Mesh, header: &[u8], count: u32) -> Vec<u8> {
    let mut out = vec![b' '; 80];
    out[..header.len()].copy_from_slice(header);
    out.extend_from_slice(&count.to_le_bytes());
    for t in &m.triangles {
        out.extend_from_slice(&[0u8; 12]); // normal
        for &i in t {
            for c in m.vertices[i as usize].to_array() {
                out.extend_from_slice(&c.to_le_bytes());
            }
        }
        out.extend_from_slice(&[0, 0]);
    }
    out
}

fn err<T: std::fmt::Debug>(r: gtpfa::Result<T>) -> String {
    r.unwrap_err().to_string()
}

#[test]
fn inside_out_mesh_is_flipped_with_a_warning() {
    let m = cube();
    assert!((m.signed_volume() - 1.0).abs() < 1e-9, "{}", m.signed_volume());
    let bad = inside_out(&m);
    assert!((bad.signed_volume() + 1.0).abs() < 1e-9);

    let good = ObjectModel::from_mesh("cube", "body", &m).unwrap();
    assert!(good.warnings.is_empty(), "{:?}", good.warnings);
    let flipped = ObjectModel::from_mesh("cube", "body", &bad).unwrap();
    assert_eq!(flipped.warnings.len(), 1, "{:?}", flipped.warnings);
    assert!(flipped.warnings[0].contains("inside out"), "{}", flipped.warnings[0]);
    // The checks see the same solid: the centre inside, a point beyond a face outside, and the
    // same volume and centre of mass.
    for model in [&good, &flipped] {
        assert!(model.contains_point(Vec3::splat(0.5)));
        assert!(!model.contains_point(Vec3::new(0.5, 0.5, 1.2)));
        assert!((model.com() - Vec3::splat(0.5)).length() < 1e-4, "{:?}", model.com());
        assert!((model.mass.mass() - 1000.0).abs() < 1e-2, "{}", model.mass.mass());
    }
    assert!(flipped.surfaces[0].signed_volume() > 0.0, "the surface used for sampling faces out");
}

#[test]
fn built_in_objects_build_without_warnings() {
    for (name, _) in gtpfa::assets::OBJECTS {
        let o = gtpfa::assets::object(name).unwrap();
        assert!(o.warnings.is_empty(), "{name}: {:?}", o.warnings);
    }
}

#[test]
fn inconsistently_oriented_mesh_is_repaired_with_a_warning() {
    let m = cube();
    let mut tris = m.triangles.clone();
    tris[0].swap(1, 2); // one triangle flipped against its neighbours
    let model = ObjectModel::from_mesh("cube", "body", &Mesh::new(m.vertices, tris).unwrap()).unwrap();
    assert_eq!(model.warnings.len(), 1, "{:?}", model.warnings);
    assert!(model.warnings[0].contains("1 triangles faced against their neighbours"), "{:?}", model.warnings);
    assert!((model.mass.mass() - 1000.0).abs() < 1e-2, "{}", model.mass.mass());
}

#[test]
fn obj_syntax_errors_name_their_line() {
    let cases = [
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 zz\nf 1 2 3\n", "line 4:", "`zz` is not a number"),
        ("v 0 0 0\nv 1 0\n", "line 2:", "needs 3 numbers, found 2"),
        ("# comment\nv 0 0 nan\n", "line 2:", "not a finite number"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n", "line 4:", "vertex index 7 is out of range (3 vertices in the file)"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", "line 4:", "vertex index 0"),
        ("v 0 0 0\nf -1 -2 -3\nv 1 0 0\nv 0 1 0\n", "line 2:", "vertex index -2 is out of range (1 vertices so far)"),
        ("v 0 0 0\nv 1 0 0\nf 1 2\n", "line 3:", "a face needs at least 3 vertices"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/x 2 3\n", "line 4:", "`x` is not an index"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf a 2 3\n", "line 4:", "`a` is not a vertex index"),
        ("v 0 0 0 0\n", "line 1:", "vertex weight"),
        ("v 0 0 0 1 2\n", "line 1:", "found 5 numbers"),
        ("vn 0 0\n", "line 1:", "normal"),
    ];
    for (text, line, what) in cases {
        let e = err(Mesh::parse(text.as_bytes(), MeshFormat::Obj));
        assert!(e.contains("OBJ") && e.contains(line) && e.contains(what), "{text:?}: {e}");
    }
    let e = err(Mesh::parse(b"v 0 0 0\n\xff\xfe 1 2\n", MeshFormat::Obj));
    assert!(e.contains("line 2: not UTF-8"), "{e}");
    // Through an object file the piece and the file are named too.
    let toml = "name = \"x\"\n[[pieces]]\npart = \"body\"\nshape = { type = \"mesh\", file = \"bad.obj\" }\n";
    let mut resolve = |_: &str| Ok(b"v 0 0 0\nv 1 0 zz\n".to_vec());
    let e = err(ObjectModel::from_toml_str(toml, &mut resolve));
    assert!(e.contains("row 0") && e.contains("bad.obj") && e.contains("line 2"), "{e}");
}

#[test]
fn valid_obj_files_still_read_as_before() {
    // Quads, v/vt/vn entries, relative indices, comments, groups and a w component all parse.
    let text = "# a cube\no cube\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 0.5 0.5 0.5\n\
        vt 0 0\nvn 0 0 1\ng sides\nf 1/1/1 4/1/1 3/1/1 2/1/1\nf 5//1 6//1 7//1 8//1\nf 1 2 6 5\nf -7 -6 -2 -3\nf 3 4 8 7\nf 4 1 5 8\n";
    let m = Mesh::parse(text.as_bytes(), MeshFormat::Obj).unwrap();
    assert_eq!(m.triangles.len(), 12);
    assert!((m.signed_volume() - 1.0).abs() < 1e-6, "{}", m.signed_volume());
    for name in ["cup_body.obj", "cup_handle.obj", "cup_rim.obj"] {
        Mesh::parse(&gtpfa::assets::mesh_bytes(name).unwrap(), MeshFormat::Obj).unwrap();
    }
}

#[test]
fn binary_stl_size_must_match_its_triangle_count() {
    let m = cube();
    let n = u32::try_from(m.triangles.len()).unwrap();
    let ok = binary_stl(&m, b"binary cube", n);
    let back = Mesh::parse(&ok, MeshFormat::Stl).unwrap();
    assert_eq!(back.triangles.len(), 12);
    assert!((back.signed_volume() - 1.0).abs() < 1e-6);

    // A count larger than the data: truncated.
    let e = err(Mesh::parse(&binary_stl(&m, b"x", n + 3), MeshFormat::Stl));
    assert!(e.contains("15 triangles") && e.contains("834 bytes") && e.contains("684 bytes"), "{e}");
    assert!(!e.contains("failed to fill"), "{e}");
    // A smaller count would silently drop triangles.
    let e = err(Mesh::parse(&binary_stl(&m, b"x", n - 2), MeshFormat::Stl));
    assert!(e.contains("10 triangles") && e.contains("584 bytes") && e.contains("684 bytes"), "{e}");
    // Cut inside the header.
    let e = err(Mesh::parse(&ok[..50], MeshFormat::Stl));
    assert!(e.contains("50 bytes") && e.contains("84-byte header"), "{e}");
    // A binary file whose header starts with `solid ` (some exporters do that) is still binary.
    let solid = binary_stl(&m, b"solid exported by a CAD tool", n);
    assert_eq!(Mesh::parse(&solid, MeshFormat::Stl).unwrap().triangles.len(), 12);
}

#[test]
fn text_inputs_tolerate_a_byte_order_mark() {
    // Meshes: OBJ and ASCII STL.
    let obj = format!("{BOM}{CUBE_OBJ}");
    assert_eq!(Mesh::parse(obj.as_bytes(), MeshFormat::Obj).unwrap(), cube());
    let stl = format!(
        "{BOM}solid t\nfacet normal 0 0 0\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\n\
         facet normal 0 0 0\nouter loop\nvertex 0 0 0\nvertex 0 1 0\nvertex 0 0 1\nendloop\nendfacet\n\
         facet normal 0 0 0\nouter loop\nvertex 0 0 0\nvertex 0 0 1\nvertex 1 0 0\nendloop\nendfacet\n\
         facet normal 0 0 0\nouter loop\nvertex 1 0 0\nvertex 0 0 1\nvertex 0 1 0\nendloop\nendfacet\nendsolid t\n"
    );
    assert_eq!(Mesh::parse(stl.as_bytes(), MeshFormat::Stl).unwrap().triangles.len(), 4);

    // Grippers, objects, candidates, mark tables, records.
    let g = Gripper::panda();
    assert_eq!(Gripper::from_toml_str(&format!("{BOM}{}", toml::to_string(&g).unwrap())).unwrap(), g);
    assert_eq!(Gripper::from_json_str(&format!("{BOM}{}", serde_json::to_string(&g).unwrap())).unwrap(), g);
    let object = "name = \"b\"\n[[pieces]]\npart = \"p\"\nshape = { type = \"sphere\", radius = 0.02 }\n";
    assert_eq!(ObjectModel::from_toml_str(&format!("{BOM}{object}"), &mut no_files).unwrap().parts(), ["p"]);
    let json = r#"{"name": "b", "pieces": [{"part": "p", "shape": {"type": "sphere", "radius": 0.02}}]}"#;
    assert_eq!(ObjectModel::from_json_str(&format!("{BOM}{json}"), &mut no_files).unwrap().parts(), ["p"]);
    let grasps = vec![Grasp::new(Pose::from_translation(Vec3::new(0.0, 0.0, 0.1)), 0.05)];
    let text = write_grasps_json(&grasps, GraspFrame::Object);
    assert_eq!(read_grasps_json(&format!("{BOM}{text}")).unwrap().grasps, grasps);
    let file = MarkFile::new("b", None, &MarkTable::default(), None);
    assert_eq!(MarkFile::from_json_str(&format!("{BOM}{}", file.to_json())).unwrap(), file);
    let line = EpisodeRecord::failed("pick-cube", "PickCube-v1", 0, 0, 1, "hung").to_json_line();
    let records = format!("{BOM}{line}\n");
    let parsed = parse_records(&records).unwrap();
    assert_eq!(parsed.records.len(), 1);
    assert_eq!(parsed.valid_len, records.len(), "valid_len is a byte offset into the text, BOM included");

    // Priors: a bare reply and a prior file.
    let reply = "preferred_grasp_region: handle\nforbidden_grasp_region: hook\n";
    assert_eq!(parse_reply(&format!("{BOM}{reply}")).unwrap().text.preferred_grasp_region, "handle");
    let tool = gtpfa::assets::object("l_tool").unwrap();
    for name in ["reply.txt", "reply.md"] {
        let p = TaskPrior::from_file_text(name, &format!("{BOM}{reply}"), &tool, &BTreeMap::new()).unwrap();
        assert_eq!(p.text.forbidden_grasp_region, "hook");
    }
    let prior_file = format!("{BOM}task = \"pull-cube-tool\"\nreply = \"\"\"\n{reply}\"\"\"\n");
    let p = TaskPrior::from_file_text("p.toml", &prior_file, &tool, &BTreeMap::new()).unwrap();
    assert_eq!(p.text.preferred_grasp_region, "handle");
}

#[test]
fn gripper_sizes_must_be_plausible() {
    let panda = || Gripper::panda();
    let cases: [(Gripper, &str, &str); 6] = [
        (Gripper { tcp_depth: 0.06, ..panda() }, "tcp_depth", "beyond the finger length"),
        (Gripper { tcp_depth: -0.001, ..panda() }, "tcp_depth", ">= 0"),
        (Gripper { pad_length: 0.1, ..panda() }, "pad_length", "beyond the finger length"),
        (Gripper { max_width: 80.0, ..panda() }, "max_width", "larger than 1 m"),
        (
            Gripper { finger: gtpfa::gripper::Finger { length: 54.0, ..panda().finger }, ..panda() },
            "finger.length",
            "larger than 1 m",
        ),
        (
            Gripper {
                extras: vec![gtpfa::gripper::ExtraBox {
                    name: None,
                    centre: [0.0, 0.0, -0.05],
                    half_extents: [0.02, 30.0, 0.02],
                }],
                ..panda()
            },
            "extras.half_extents",
            "larger than 1 m",
        ),
    ];
    for (g, field, what) in cases {
        let e = g.validate().unwrap_err();
        let text = e.to_string();
        assert!(text.contains(&format!("field `{field}`")) && text.contains(what), "{field}: {text}");
        // The same through a file.
        let e = err(Gripper::from_toml_str(&toml::to_string(&g).unwrap()));
        assert!(e.contains(field), "{e}");
    }
    for name in gtpfa::gripper::PRESETS {
        Gripper::preset(name).unwrap().validate().unwrap();
    }
}

#[test]
fn grasp_depth_and_height_in_the_wrong_unit_name_row_and_field() {
    let ok = Grasp::new(Pose::from_translation(Vec3::new(0.0, 0.0, 0.1)), 0.05);
    for (field, g) in [("depth", Grasp { depth: 20.0, ..ok }), ("height", Grasp { height: 20.0, ..ok })] {
        let grasps = [ok, ok, g];
        let e = err(read_graspnet_npy(&write_graspnet_npy(&grasps)));
        assert!(e.contains(&format!("row 2, field `{field}`")) && e.contains("larger than 1 m"), "{e}");
        let e = err(read_grasps_json(&write_grasps_json(&grasps, GraspFrame::Object)));
        assert!(e.contains(&format!("row 2, field `{field}`")), "{e}");
    }
    // GraspNet-style values (including the small negative depths graspnetAPI's rules take)
    // still read.
    let fine = [ok, Grasp { depth: -0.005, ..ok }, Grasp { depth: 0.04, height: 0.02, ..ok }];
    assert_eq!(read_graspnet_npy(&write_graspnet_npy(&fine)).unwrap().len(), 3);
}

#[test]
fn a_bad_azimuth_is_named_as_the_azimuth() {
    let pts = [Vec3::ZERO, Vec3::ONE];
    let e = err(Camera::fit(&View { azimuth_deg: f32::INFINITY, ..View::default() }, &pts, 64, 64));
    assert!(e.contains("azimuth") && !e.contains("elevation"), "{e}");
    let e = err(Camera::fit(&View { elevation_deg: f32::NAN, ..View::default() }, &pts, 64, 64));
    assert!(e.contains("elevation"), "{e}");
}

#[test]
fn label_counts_read_as_words() {
    let c = LabelCounts { g1: 1, success: 3, ambiguous: 4, ..LabelCounts::default() };
    let s = c.to_string();
    assert_eq!(s, "G1 1, G2 0, P 0, soft 0, success 3, ambiguous 4, no evidence 0, no outcome 0");
    assert!(!s.contains('{') && !s.contains("LabelCounts"), "{s}");
}
