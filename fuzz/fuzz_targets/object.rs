//! The object and mesh parsers on arbitrary input: `ObjectModel::from_toml_str` and
//! `from_json_str` on the input as UTF-8 (when it is), `gtpfa::io::ply::read`, `Mesh::parse` in
//! every mesh format, and `ObjectModel::from_file_bytes` under every object file name (OBJ,
//! STL, PLY, glTF, GLB, URDF, TOML, JSON), which also builds the object (repair, convex hull,
//! mass). Each must return `Ok` or `Err`, never panic.
#![no_main]

use gtpfa::mesh::{Mesh, MeshFormat};
use gtpfa::object::{LoadOptions, ObjectModel, no_files};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(s) = std::str::from_utf8(data) {
        let _ = ObjectModel::from_toml_str(s, &mut no_files);
        let _ = ObjectModel::from_json_str(s, &mut no_files);
    }
    let _ = gtpfa::io::ply::read(data);
    for (format, _) in MeshFormat::ALL {
        let _ = Mesh::parse(data, format);
    }
    // The resolver hands back the input itself, so that a URDF's mesh or a glTF's buffer is
    // fuzzed too.
    let mut echo = |_: &str| Ok(data.to_vec());
    for name in ["f.obj", "f.stl", "f.ply", "f.gltf", "f.glb", "f.urdf"] {
        let _ = ObjectModel::from_file_bytes(name, data, &mut echo, &LoadOptions::default());
    }
});
