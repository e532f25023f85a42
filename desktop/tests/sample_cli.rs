//! `gtpfa sample` on objects resting alone on the table: `--rest`, `--stats`, placed candidates.

#![allow(clippy::unwrap_used)]

use assert_cmd::Command;

fn gtpfa() -> Command {
    Command::cargo_bin("gtpfa").expect("binary built")
}

fn stderr(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// A 10 × 4 × 2 cm box whose frame's origin is at its centre, lying on its side in the file
/// (the 2 cm extent along x).
const BOX: &str = r#"
name = "bar"
[[pieces]]
part = "body"
shape = { type = "box", half_extents = [0.01, 0.05, 0.02] }
"#;

#[test]
fn alone_rests_the_lowest_point_on_the_table_and_stable_picks_the_broad_face() {
    let dir = tempfile::tempdir().unwrap();
    let obj = dir.path().join("bar.toml");
    std::fs::write(&obj, BOX).unwrap();
    for (rest, z, up) in [("lowest", 0.02_f64, None), ("stable", 0.01, Some('x')), ("origin", 0.0, None)] {
        let stats = dir.path().join(format!("{rest}.json"));
        let out = gtpfa()
            .args(["sample", "--alone", "--rest", rest, "-n", "200", "--seed", "3", "--object"])
            .arg(&obj)
            .arg("-o")
            .arg(dir.path().join("c.npy"))
            .arg("--stats")
            .arg(&stats)
            .output()
            .unwrap();
        assert!(out.status.success(), "{rest}: {}", stderr(&out));
        let err = stderr(&out);
        assert!(err.contains("resting pose:"), "{err}");
        let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
        assert_eq!(v["format"], "gtpfa.sample-stats");
        let t = &v["world_from_object"]["translation"];
        let tz = t[2].as_f64().or_else(|| t["z"].as_f64()).unwrap_or_else(|| panic!("{v}"));
        assert!((tz - z).abs() < 1e-4, "{rest}: origin at z = {tz}, expected {z}");
        if up == Some('x') {
            // Standing on a 10 × 4 cm face: its normal (±x in the object frame) points down.
            assert!(err.contains("probability"), "{err}");
            let normal: Vec<f64> = err
                .split("normal [")
                .nth(1)
                .and_then(|r| r.split(']').next())
                .unwrap()
                .split(", ")
                .map(|x| x.parse().unwrap())
                .collect();
            assert!((normal[0].abs() - 1.0).abs() < 1e-3 && normal[1].abs() < 1e-3 && normal[2].abs() < 1e-3, "{err}");
        }
        // What the sampler drew adds up.
        let drawn = v["points_drawn"].as_u64().unwrap();
        let pairs = v["pairs"].as_u64().unwrap();
        let rejected: u64 = v["rejected"].as_object().unwrap().values().map(|x| x.as_u64().unwrap()).sum();
        assert_eq!(v["returned"], 200);
        assert!(drawn <= pairs + rejected && pairs > 0, "{v}");
    }
}

#[test]
fn a_bad_rest_value_is_refused_with_the_choices() {
    let dir = tempfile::tempdir().unwrap();
    let obj = dir.path().join("bar.toml");
    std::fs::write(&obj, BOX).unwrap();
    for bad in ["stable:0", "upright", "stable:x"] {
        let out =
            gtpfa().args(["sample", "--alone", "--rest", bad, "-o", "x.npy", "--object"]).arg(&obj).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{bad}");
        assert!(stderr(&out).contains("lowest, stable, stable:K"), "{}", stderr(&out));
    }
    let out = gtpfa()
        .args(["sample", "--alone", "--rest", "stable:40", "-o"])
        .arg(dir.path().join("c.npy"))
        .arg("--object")
        .arg(&obj)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("only 6 stable poses"), "{}", stderr(&out));
}

#[test]
fn placed_candidates_pass_far_more_often_than_raw_ones() {
    let dir = tempfile::tempdir().unwrap();
    let obj = dir.path().join("bar.toml");
    std::fs::write(&obj, BOX).unwrap();
    let mut rates = Vec::new();
    for extra in [&[][..], &["--no-place"][..]] {
        let cands = dir.path().join("c.npy");
        let report = dir.path().join("r.json");
        let out = gtpfa()
            .args(["sample", "--alone", "--rest", "stable", "-n", "300", "--object"])
            .arg(&obj)
            .args(extra)
            .arg("-o")
            .arg(&cands)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", stderr(&out));
        let out = gtpfa()
            .args(["check", "--alone", "--rest", "stable", "--object"])
            .arg(&obj)
            .arg("-c")
            .arg(&cands)
            .arg("--out")
            .arg(&report)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", stderr(&out));
        let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
        rates.push(v["summary"]["passed"].as_f64().unwrap() / 300.0);
    }
    assert!(rates[0] > 0.6 && rates[0] > 2.0 * rates[1], "placed {} vs raw {}", rates[0], rates[1]);
}
