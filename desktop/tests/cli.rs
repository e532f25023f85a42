//! The `gtpfa` command line: the README's commands, errors and exit codes.

#![allow(clippy::unwrap_used)]

use assert_cmd::Command;
use gtpfa::prior::Region;

fn gtpfa() -> Command {
    Command::cargo_bin("gtpfa").expect("binary built")
}

fn stdout(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn stderr(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn main_job_prints_per_reason_counts() {
    let out = gtpfa().args(["check", "--task", "pull-cube-tool", "-n", "200"]).output().unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let text = stdout(&out);
    assert!(text.contains("200 candidates"), "{text}");
    // The sampler places its candidates in the scene: most pass, the rest are counted by reason.
    let passed: usize = text.split(" pass (").next().and_then(|s| s.rsplit(' ').next()).unwrap().parse().unwrap();
    assert!(passed >= 120, "{text}");
    assert!(text.contains("failed checks") && text.contains("no_force_closure"), "{text}");
}

#[test]
fn sample_then_check_agrees_with_the_library() {
    let dir = tempfile::tempdir().unwrap();
    let cands = dir.path().join("cands.npy");
    let report = dir.path().join("report.json");
    let kept = dir.path().join("kept.json");
    let out =
        gtpfa().args(["sample", "--task", "pick-cube", "-n", "120", "--seed", "4", "-o"]).arg(&cands).output().unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let out = gtpfa()
        .args(["check", "--task", "pick-cube", "--candidates"])
        .arg(&cands)
        .arg("--out")
        .arg(&report)
        .arg("--kept")
        .arg(&kept)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));

    // The same candidates through the library directly.
    let grasps = gtpfa::io::read_graspnet_npy(&std::fs::read(&cands).unwrap()).unwrap();
    assert_eq!(grasps.len(), 120);
    let task = gtpfa::assets::task("pick-cube").unwrap();
    let reports = gtpfa::check::check_grasps(
        &task.scene,
        task.target,
        &gtpfa::gripper::Gripper::panda(),
        &grasps,
        &gtpfa::check::CheckConfig::default(),
    );
    let passed = reports.iter().filter(|r| r.pass).count();
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!(json["summary"]["passed"].as_u64(), Some(passed as u64));
    assert_eq!(json["candidates"].as_array().unwrap().len(), 120);
    assert!(stdout(&out).contains(&format!("{passed} pass")), "{}", stdout(&out));
    let kept = gtpfa::io::read_grasps_json(&std::fs::read_to_string(&kept).unwrap()).unwrap();
    assert_eq!(kept.grasps.len(), passed);
}

#[test]
fn same_seed_gives_the_same_file() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a.npy");
    let b = dir.path().join("b.npy");
    for p in [&a, &b] {
        let out = gtpfa()
            .args(["sample", "--task", "pull-cube-tool", "-n", "64", "--seed", "9", "-o"])
            .arg(p)
            .output()
            .unwrap();
        assert!(out.status.success());
    }
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
}

#[test]
fn unknown_task_exits_2_and_lists_the_tasks() {
    let out = gtpfa().args(["check", "--task", "pull-cube-tools"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let e = stderr(&out);
    assert!(e.contains("unknown task `pull-cube-tools`") && e.contains("pick-cube"), "{e}");
}

#[test]
fn truncated_npy_exits_2_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let cands = dir.path().join("cands.npy");
    let out = gtpfa().args(["sample", "--task", "pick-cube", "-n", "10", "-o"]).arg(&cands).output().unwrap();
    assert!(out.status.success());
    let bytes = std::fs::read(&cands).unwrap();
    let cut = dir.path().join("cut.npy");
    std::fs::write(&cut, &bytes[..bytes.len() - 7]).unwrap();
    let out = gtpfa().args(["check", "--task", "pick-cube", "--candidates"]).arg(&cut).output().unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).contains("cut.npy"), "{}", stderr(&out));
}

#[test]
fn bad_rotation_in_json_names_row_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.npy");
    // Row 1 has a rotation scaled by 2: not a rotation.
    let mut rows = [[0.0_f32; 17]; 2];
    for (i, row) in rows.iter_mut().enumerate() {
        row[1] = 0.05;
        row[2] = 0.02;
        row[3] = 0.02;
        let s = if i == 1 { 2.0 } else { 1.0 };
        row[4] = s;
        row[8] = s;
        row[12] = s;
    }
    let mut header = "{'descr': '<f4', 'fortran_order': False, 'shape': (2, 17), }".to_owned();
    while !(10 + header.len() + 1).is_multiple_of(64) {
        header.push(' ');
    }
    header.push('\n');
    let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
    bytes.extend_from_slice(&(header.len() as u16).to_le_bytes());
    bytes.extend_from_slice(header.as_bytes());
    for v in rows.iter().flatten() {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    std::fs::write(&path, bytes).unwrap();
    let out = gtpfa().args(["check", "--task", "pick-cube", "--candidates"]).arg(&path).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let e = stderr(&out);
    assert!(e.contains("bad.npy") && e.contains("row 1") && e.contains("rotation"), "{e}");
}

#[test]
fn custom_gripper_file_is_used_and_validated() {
    let dir = tempfile::tempdir().unwrap();
    let out = gtpfa().args(["grippers", "--show", "panda"]).output().unwrap();
    assert!(out.status.success());
    let wide =
        stdout(&out).replace("max_width = 0.08", "max_width = 0.3").replace("name = \"panda\"", "name = \"wide\"");
    let path = dir.path().join("wide.toml");
    std::fs::write(&path, wide).unwrap();
    let out = gtpfa().args(["check", "--task", "pick-cube", "-n", "50", "--gripper"]).arg(&path).output().unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(stdout(&out).contains("gripper wide"), "{}", stdout(&out));

    let broken = dir.path().join("broken.toml");
    std::fs::write(&broken, "name = \"b\"\nmax_width = -1\n").unwrap();
    let out = gtpfa().args(["check", "--task", "pick-cube", "--gripper"]).arg(&broken).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("broken.toml"), "{}", stderr(&out));
}

#[test]
fn custom_mesh_object_with_a_hole_loads_with_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("open.obj");
    // A single triangle: not a closed surface, accepted as it comes (issue 10), with a warning.
    std::fs::write(&path, "v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nf 1 2 3\n").unwrap();
    let out = gtpfa().args(["check", "--alone", "-n", "20", "--object"]).arg(&path).output().unwrap();
    let e = stderr(&out);
    assert_eq!(out.status.code(), Some(0), "{e}");
    assert!(e.contains("warning") && e.contains("open.obj") && e.contains("3 boundary edges (open mesh)"), "{e}");
}

#[test]
fn help_explains_the_conventions() {
    let out = gtpfa().arg("--help").output().unwrap();
    let text = stdout(&out);
    assert!(text.contains("grasp frame") && text.contains("approach") && text.contains("Exit codes"), "{text}");
}

#[test]
fn filter_keeps_no_hook_grasp_and_reports_every_term() {
    let dir = tempfile::tempdir().unwrap();
    let kept = dir.path().join("kept.npy");
    let report = dir.path().join("filter.json");
    let out = gtpfa()
        .args(["filter", "--task", "pull-cube-tool", "-n", "1500", "--lambda", "2", "--out"])
        .arg(&kept)
        .arg("--report")
        .arg(&report)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let text = stdout(&out);
    assert!(
        text.contains("prior keeps") && text.contains("forbidden_region") && text.contains("g* = candidate"),
        "{text}"
    );
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    let rows = json["candidates"].as_array().unwrap();
    assert_eq!(rows.len(), 1500);
    let mut kept_rows = 0;
    for r in rows {
        let s = r["score"].as_f64().unwrap();
        let expected =
            r["s_base"].as_f64().unwrap() + 2.0 * r["s_prior"].as_f64().unwrap() - r["risk"].as_f64().unwrap();
        assert!((s - expected).abs() < 1e-5);
        let touches_hook = r["contacts"].as_array().unwrap().iter().any(|c| c == "hook" || c == "hook_root");
        let eligible = r["geometry_pass"] == true && r["verdict"] != "drop";
        if eligible {
            kept_rows += 1;
            assert!(!touches_hook, "kept a hook grasp: {r}");
        }
    }
    let kept = gtpfa::io::read_graspnet_npy(&std::fs::read(&kept).unwrap()).unwrap();
    assert_eq!(kept.len(), kept_rows);
}

#[test]
fn filter_refuses_weights_that_are_not_finite() {
    for (flag, value) in [("--lambda", "nan"), ("--lambda", "inf"), ("--beta", "inf"), ("--beta=-1", "")] {
        let mut cmd = gtpfa();
        cmd.args(["filter", "--task", "pick-cube", "-n", "20", flag]);
        if !value.is_empty() {
            cmd.arg(value);
        }
        let out = cmd.output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{flag} {value}: {}", stderr(&out));
        let name = flag.split('=').next().unwrap();
        assert!(stderr(&out).contains(name), "{flag} {value}: {}", stderr(&out));
        assert!(!stdout(&out).contains("g* ="), "{flag} {value}: no selection is printed");
    }
}

#[test]
fn filter_with_an_ungroundable_reply_exits_2() {
    let dir = tempfile::tempdir().unwrap();
    let reply = dir.path().join("reply.txt");
    // No region field names anything on the tool: an error that lists its parts.
    std::fs::write(&reply, "preferred_grasp_region: the blade\nforbidden_grasp_region: the scabbard\n").unwrap();
    let out = gtpfa().args(["filter", "--task", "pull-cube-tool", "-n", "50", "--prior"]).arg(&reply).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let e = stderr(&out);
    assert!(e.contains("reply.txt") && e.contains("preferred_grasp_region") && e.contains("handle"), "{e}");

    // One field grounds: the words that do not are a warning, and with --strict an error.
    std::fs::write(&reply, "preferred_grasp_region: the blade\nforbidden_grasp_region: the hook\n").unwrap();
    let out = gtpfa().args(["filter", "--task", "pull-cube-tool", "-n", "50", "--prior"]).arg(&reply).output().unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(stderr(&out).contains("warning:") && stderr(&out).contains("the blade"), "{}", stderr(&out));
    let out = gtpfa()
        .args(["filter", "--task", "pull-cube-tool", "-n", "50", "--strict", "--prior"])
        .arg(&reply)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let e = stderr(&out);
    assert!(e.contains("--strict") && e.contains("reply.txt") && e.contains("the blade"), "{e}");
}

#[test]
fn filter_grounds_mark_ids_from_the_prompt_mark_file() {
    let dir = tempfile::tempdir().unwrap();
    let cands = dir.path().join("c.npy");
    let marks = dir.path().join("marks.json");
    let out = gtpfa().args(["sample", "--task", "pull-cube-tool", "-n", "1500", "-o"]).arg(&cands).output().unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let out = gtpfa()
        .args(["prompt", "--task", "pull-cube-tool", "--candidates"])
        .arg(&cands)
        .arg("--out")
        .arg(dir.path().join("prompt.md"))
        .arg("--image")
        .arg(dir.path().join("marks.png"))
        .arg("--marks-json")
        .arg(&marks)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let file = gtpfa::prior::MarkFile::from_json_str(&std::fs::read_to_string(&marks).unwrap()).unwrap();
    let table = file.table();
    let rows = table.candidates();
    assert!(rows.len() >= 2, "need two marks");
    let (&m1, &c1) = rows.iter().next().unwrap();
    let reply = dir.path().join("reply.txt");
    std::fs::write(
        &reply,
        format!("preferred_grasp_region: none\nforbidden_grasp_region: mark {m1}\ngeometric_rule: none\n"),
    )
    .unwrap();
    let report = dir.path().join("r.json");
    let out = gtpfa()
        .args(["filter", "--task", "pull-cube-tool", "--candidates"])
        .arg(&cands)
        .arg("--prior")
        .arg(&reply)
        .arg("--marks")
        .arg(&marks)
        .arg("--report")
        .arg(&report)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    let row = &json["candidates"][c1];
    assert_eq!(row["verdict"], "drop", "the marked candidate itself lies in its forbidden mark: {row}");
    // Every dropped candidate's grasp centre or contacts lie in the mark's ball; candidates far
    // from it are not dropped.
    let Region::Sphere { centre, radius } = file.regions[&m1].clone() else { panic!("marks are balls") };
    let grasps = gtpfa::io::read_graspnet_npy(&std::fs::read(&cands).unwrap()).unwrap();
    for (i, r) in json["candidates"].as_array().unwrap().iter().enumerate() {
        let far = (grasps[i].centre() - gtpfa::math::Vec3::from(centre)).length() > radius + 0.2;
        if far {
            assert_ne!(r["verdict"], "drop", "candidate {i} is 20 cm from the mark but dropped: {r}");
        }
    }
}

fn write_mask(dir: &std::path::Path, label: u8, png_size: (u32, u32)) -> std::path::PathBuf {
    let png_path = dir.join("labels.png");
    let file = std::fs::File::create(&png_path).unwrap();
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), png_size.0, png_size.1);
    enc.set_color(png::ColorType::Grayscale);
    enc.set_depth(png::BitDepth::Eight);
    let mut w = enc.write_header().unwrap();
    w.write_image_data(&vec![label; (png_size.0 * png_size.1) as usize]).unwrap();
    w.finish().unwrap();
    // A camera 1 m above the cube looking straight down (OpenCV: x right, y down, z forward):
    // rotation by π about x.
    let json = serde_json::json!({
        "format": "gtpfa.image-mask", "version": 1, "labels": "labels.png",
        "camera": { "fx": 600.0, "fy": 600.0, "cx": 320.0, "cy": 240.0, "width": 640, "height": 480 },
        "world_from_camera": { "translation": [0.0, 0.0, 1.0], "rotation": { "quat_xyzw": [1.0, 0.0, 0.0, 0.0] } },
        "roles": { "1": "preferred", "2": "forbidden" }
    });
    let path = dir.join("mask.json");
    std::fs::write(&path, json.to_string()).unwrap();
    path
}

#[test]
fn image_mask_labels_decide_the_verdicts() {
    let dir = tempfile::tempdir().unwrap();
    let count = |mask: Option<&std::path::Path>| {
        let report = dir.path().join("r.json");
        let mut cmd = gtpfa();
        cmd.args(["filter", "--task", "pick-cube", "-n", "400", "--report"]).arg(&report);
        if let Some(m) = mask {
            cmd.arg("--mask").arg(m);
        }
        let out = cmd.output().unwrap();
        assert!(out.status.success(), "{}", stderr(&out));
        let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
        let c = |k: &str| json["counts"][k].as_u64().unwrap_or(0);
        (c("keep"), c("buffer"), c("drop"))
    };
    let (keep0, buffer0, drop0) = count(None);
    assert!(keep0 > 0);
    // Everything the camera sees is forbidden: every geometry-passing candidate is dropped.
    let forbidden = write_mask(dir.path(), 2, (640, 480));
    let (keep, buffer, drop) = count(Some(&forbidden));
    assert_eq!((keep, buffer), (0, 0));
    assert_eq!(drop, keep0 + buffer0 + drop0);
    // Everything preferred: the same candidates as without the mask survive.
    let preferred = write_mask(dir.path(), 1, (640, 480));
    let (keep, buffer, _) = count(Some(&preferred));
    assert_eq!(keep + buffer, keep0 + buffer0);
    // A label image of the wrong size is refused.
    let wrong = write_mask(dir.path(), 1, (320, 240));
    let out = gtpfa().args(["filter", "--task", "pick-cube", "-n", "10", "--mask"]).arg(&wrong).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("320×240"), "{}", stderr(&out));
}
