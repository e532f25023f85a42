#![allow(clippy::unwrap_used)]
//! `gtpfa prompt`: the three files it writes, and its bad-input errors.

use assert_cmd::Command;

fn gtpfa() -> Command {
    Command::cargo_bin("gtpfa").unwrap()
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

#[test]
fn writes_prompt_image_and_mark_table() {
    let dir = tempfile::tempdir().unwrap();
    let out = gtpfa()
        .current_dir(dir.path())
        .args(["prompt", "--task", "pull-cube-tool", "-n", "400", "--seed", "2", "--marks", "6"])
        .args(["--out", "prompt.md", "--image", "marks.png"])
        .output()
        .unwrap();
    let stdout = text(&out.stdout);
    assert!(out.status.success(), "{stdout}\n{}", text(&out.stderr));
    for needle in ["prompt: prompt.md", "image:  marks.png (768×576", "marks:  marks.json"] {
        assert!(stdout.contains(needle), "stdout lacks {needle}:\n{stdout}");
    }
    let prompt = std::fs::read_to_string(dir.path().join("prompt.md")).unwrap();
    assert!(prompt.contains("`hook`") && prompt.contains("forbidden_grasp_region:"));
    // Text lines and a fenced JSON block by default; the parts' geometry is listed.
    assert!(prompt.contains("followed by a fenced ```json block") && prompt.contains("\"regions\""), "{prompt}");
    assert!(prompt.contains("15 cm along x") && prompt.contains("its +x end touches `hook_root`"), "{prompt}");
    assert!(stdout.contains("answer as text lines and a JSON block"), "{stdout}");
    let png = std::fs::read(dir.path().join("marks.png")).unwrap();
    assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"));
    let marks = gtpfa::prior::MarkFile::from_json_str(&std::fs::read_to_string(dir.path().join("marks.json")).unwrap())
        .unwrap();
    assert_eq!(marks.task.as_deref(), Some("pull-cube-tool"));
    assert_eq!(marks.object, "l_tool");
    assert!(!marks.marks.is_empty() && marks.marks.len() <= 6);
    assert!(marks.camera.is_some(), "the mark file records the image's camera");
    for m in &marks.marks {
        assert!(prompt.contains(&format!("| {} | `{}` |", m.id, m.part)), "mark {} not in the prompt", m.id);
    }

    // Same inputs, same files.
    let again = tempfile::tempdir().unwrap();
    let out = gtpfa()
        .current_dir(again.path())
        .args(["prompt", "--task", "pull-cube-tool", "-n", "400", "--seed", "2", "--marks", "6"])
        .args(["--out", "p.md", "--image", "m.png", "--marks-json", "table.json"])
        .output()
        .unwrap();
    assert!(out.status.success());
    assert_eq!(std::fs::read(again.path().join("m.png")).unwrap(), png, "the image is not deterministic");
    assert_eq!(std::fs::read_to_string(again.path().join("p.md")).unwrap(), prompt);
    assert!(again.path().join("table.json").exists());
}

#[test]
fn json_prompt_from_candidate_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = gtpfa()
        .current_dir(dir.path())
        .args(["sample", "--task", "poke-cube", "-n", "200", "-o", "c.npy"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out.stderr));
    let out = gtpfa()
        .current_dir(dir.path())
        .args(["prompt", "--task", "poke-cube", "--candidates", "c.npy", "--json", "--all-candidates", "--fov", "40"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(text(&out.stdout).contains("200 candidates"));
    let prompt = std::fs::read_to_string(dir.path().join("prompt.md")).unwrap();
    assert!(prompt.contains("Answer with one JSON object and nothing else"), "{prompt}");
    assert!(prompt.contains("```json") && prompt.contains("\"regions\"") && !prompt.contains("\"grounded\""));
    assert!(prompt.contains("thin grey ones failed them"));
    // `--grounded`, the old name of `--json`, still works and writes the same prompt.
    let out = gtpfa()
        .current_dir(dir.path())
        .args(["prompt", "--task", "poke-cube", "--candidates", "c.npy", "--grounded", "--all-candidates"])
        .args(["--fov", "40", "--out", "old.md", "--image", "old.png"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert_eq!(std::fs::read_to_string(dir.path().join("old.md")).unwrap(), prompt);
}

#[test]
fn bad_input_exits_2() {
    let dir = tempfile::tempdir().unwrap();
    let run = |args: &[&str]| {
        let out = gtpfa().current_dir(dir.path()).arg("prompt").args(args).output().unwrap();
        (out.status.code(), text(&out.stderr))
    };
    let (code, err) = run(&["--task", "pull-cube-tools"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("pull-cube-tool"), "{err}");
    let (code, err) = run(&["--image", "marks.jpg", "-n", "10"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains(".png"), "{err}");
    let (code, err) = run(&["--width", "5", "-n", "50"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("16..=4096"), "{err}");
    let (code, err) = run(&["--candidates", "missing.npy"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("missing.npy"), "{err}");
    let object = concat!(env!("CARGO_MANIFEST_DIR"), "/../assets/objects/cube_pick.toml");
    let (code, err) = run(&["--object", object, "--alone", "-n", "50"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--instruction"), "{err}");
    let (code, err) = run(&["--elevation", "100", "-n", "50"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("elevation"), "{err}");
}

#[test]
fn help_describes_the_files() {
    let out = gtpfa().args(["prompt", "--help"]).output().unwrap();
    let help = text(&out.stdout);
    for needle in ["--image", "--marks-json", "gtpfa.marks", "Set-of-Mark", "--json", "regions", "rules"] {
        assert!(help.contains(needle), "`gtpfa prompt --help` lacks {needle}:\n{help}");
    }
}
