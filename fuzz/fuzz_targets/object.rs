//! The object and mesh parsers on arbitrary input: `ObjectModel::from_toml_str` and
//! `from_json_str` on the input as UTF-8 (when it is), and `Mesh::parse` as OBJ and as STL.
//! Each must return `Ok` or `Err`, never panic.
#![no_main]

use gtpfa::mesh::{Mesh, MeshFormat};
use gtpfa::object::{ObjectModel, no_files};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(s) = std::str::from_utf8(data) {
        let _ = ObjectModel::from_toml_str(s, &mut no_files);
        let _ = ObjectModel::from_json_str(s, &mut no_files);
    }
    let _ = Mesh::parse(data, MeshFormat::Obj);
    let _ = Mesh::parse(data, MeshFormat::Stl);
});
