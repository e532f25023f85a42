//! The CLI with meshes as users bring them: every mesh format through `--object`, `--scale`
//! for a mesh in millimetres, and refusals (several URDF links, unknown formats, a bad scale)
//! with exit code 2 and a message naming the file or the flag.

#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::time::Duration;

use assert_cmd::Command;

fn gtpfa() -> Command {
    let mut c = Command::cargo_bin("gtpfa").expect("binary built");
    c.timeout(Duration::from_secs(120));
    c
}

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../core/tests/data/meshes")
}

fn run(args: &[&str]) -> (i32, String, String) {
    let out = gtpfa().current_dir(fixtures()).args(args).output().unwrap();
    let text = |b: &[u8]| String::from_utf8_lossy(b).into_owned();
    (out.status.code().unwrap_or(-1), text(&out.stdout), text(&out.stderr))
}

#[test]
fn every_mesh_format_checks_through_object() {
    for (file, scale) in [
        ("cube_groups.obj", "0.05"),
        ("tetra_le.ply", "0.1"),
        ("cube.stl", "0.05"),
        ("two_boxes.glb", "1"),
        ("tetra.gltf", "0.1"),
        ("urdf/mug/urdf/cube.urdf", "1"),
    ] {
        let (code, out, err) = run(&["check", "--object", file, "--alone", "--scale", scale, "-n", "30"]);
        assert_eq!(code, 0, "{file}: {err}");
        assert!(!err.contains("panicked"), "{file}: {err}");
        assert!(out.contains("candidates"), "{file}: {out}");
    }
}

#[test]
fn a_mesh_in_millimetres_is_flagged_and_scale_fixes_it() {
    let dir = tempfile::tempdir().unwrap();
    // The grouped cube, 60 units (mm) on a side.
    let text: String = std::fs::read_to_string(fixtures().join("cube_groups.obj"))
        .unwrap()
        .lines()
        .map(|l| if l.starts_with("v ") { l.replace('1', "60") } else { l.to_owned() } + "\n")
        .collect();
    let path = dir.path().join("mm.obj");
    std::fs::write(&path, text).unwrap();
    let p = path.to_str().unwrap();
    let (code, _, err) = run(&["check", "--object", p, "--alone", "-n", "5"]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("warning") && err.contains("mm.obj") && err.contains("--scale 0.001"), "{err}");
    let (code, _, err) = run(&["check", "--object", p, "--alone", "--scale", "0.001", "-n", "5"]);
    assert_eq!(code, 0, "{err}");
    assert!(!err.contains("units across"), "{err}");
}

#[test]
fn bad_mesh_inputs_are_refused_with_where() {
    let (code, _, err) = run(&["check", "--object", "urdf/mug/urdf/two_links.urdf", "--alone"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("two_links.urdf") && err.contains("2 links (base, lid)"), "{err}");
    let (code, _, err) = run(&["check", "--object", "points.ply", "--alone"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("points.ply") && err.contains("point cloud"), "{err}");
    let (code, _, err) = run(&["check", "--object", "README.md", "--alone"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("unknown object format") && err.contains(".glb") && err.contains(".urdf"), "{err}");
    let (code, _, err) = run(&["check", "--object", "cube.stl", "--alone", "--scale=-2"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--scale"), "{err}");
}
