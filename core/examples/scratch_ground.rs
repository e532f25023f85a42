//! scratch (not committed)
#![allow(missing_docs)]
use std::collections::BTreeMap;
use std::path::Path;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let spec = &args[1];
    let reply = std::fs::read_to_string(&args[2]).unwrap();
    let object = if let Some(name) = spec.strip_prefix("builtin:") {
        gtpfa::assets::object(name).unwrap()
    } else {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/replies/objects");
        let text = std::fs::read_to_string(dir.join(spec)).unwrap();
        let mut resolve = |f: &str| {
            std::fs::read(dir.join(f))
                .map_err(|e| gtpfa::Error::invalid(gtpfa::error::Location::default(), format!("objects/{f}: {e}")))
        };
        gtpfa::object::ObjectModel::from_toml_str(&text, &mut resolve).unwrap()
    };
    match gtpfa::prior::TaskPrior::new(&reply, None, &object, &BTreeMap::new()) {
        Ok(p) => {
            println!("{}", p.explain());
            for w in &p.warnings {
                println!("W: {w}");
            }
        }
        Err(e) => println!("ERR {e}"),
    }
}
