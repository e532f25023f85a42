//! Fuzzing support: the seed inputs in fuzz/seeds/ are valid, and every crash the fuzz targets
//! (fuzz/fuzz_targets/, run by scripts/fuzz.sh) found is replayed here as a regression test
//! named after it.

#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};

use gtpfa::io::{GraspFrame, read_graspnet_npy, read_grasps_json};
use gtpfa::mesh::{Mesh, MeshFormat};
use gtpfa::object::{ObjectModel, no_files};

fn seeds(target: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../fuzz/seeds").join(target)
}

/// What the `object` fuzz target does with one input.
fn object_target(data: &[u8]) {
    if let Ok(s) = std::str::from_utf8(data) {
        let _ = ObjectModel::from_toml_str(s, &mut no_files);
        let _ = ObjectModel::from_json_str(s, &mut no_files);
    }
    let _ = Mesh::parse(data, MeshFormat::Obj);
    let _ = Mesh::parse(data, MeshFormat::Stl);
}

#[test]
fn object_seeds_parse() {
    let dir = seeds("object");
    let read = |name: &str| std::fs::read_to_string(dir.join(name)).unwrap();
    let cube = ObjectModel::from_json_str(&read("cube.json"), &mut no_files).unwrap();
    assert_eq!(cube.parts(), ["body", "lid", "knob", "ball"]);
    ObjectModel::from_toml_str(&read("tetra_inline.toml"), &mut no_files).unwrap();
    for (name, format) in
        [("tetra.obj", MeshFormat::Obj), ("tetra_ascii.stl", MeshFormat::Stl), ("tetra_binary.stl", MeshFormat::Stl)]
    {
        let mesh =
            Mesh::parse(&std::fs::read(dir.join(name)).unwrap(), format).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(mesh.triangles.len(), 4, "{name}");
    }
}

#[test]
fn npy_seeds_do_not_panic() {
    for entry in std::fs::read_dir(seeds("npy")).unwrap() {
        let bytes = std::fs::read(entry.unwrap().path()).unwrap();
        let _ = read_graspnet_npy(&bytes);
    }
}

#[test]
fn object_seeds_do_not_panic() {
    for entry in std::fs::read_dir(seeds("object")).unwrap() {
        object_target(&std::fs::read(entry.unwrap().path()).unwrap());
    }
}

#[test]
fn grasps_json_seeds_parse() {
    let dir = seeds("grasps_json");
    let read = |name: &str| std::fs::read_to_string(dir.join(name)).unwrap();
    let wrapped = read_grasps_json(&read("wrapper.json")).unwrap();
    assert_eq!((wrapped.frame, wrapped.grasps.len()), (Some(GraspFrame::Object), 2));
    let bare = read_grasps_json(&read("bare.json")).unwrap();
    assert_eq!((bare.frame, bare.grasps.len()), (None, 1));
}
