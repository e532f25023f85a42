//! `gtpfa filter --explain` (how the prior was grounded) and `--strict` (a prior warning is an
//! error), and the report's `grounding` member.

#![allow(clippy::unwrap_used)]

use assert_cmd::Command;

fn gtpfa() -> Command {
    Command::cargo_bin("gtpfa").expect("binary built")
}

fn stdout(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn stderr(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// The lines under the `grounding:` heading, up to the blank line that ends them.
fn grounding_lines(text: &str) -> Vec<String> {
    let mut lines = text.lines();
    assert!(lines.any(|l| l == "grounding:"), "no `grounding:` heading in:\n{text}");
    lines.take_while(|l| !l.is_empty()).map(str::to_owned).collect()
}

/// A bare reply whose forbidden field has words that name nothing on the L-shaped tool.
const REPLY_WITH_NONSENSE: &str = "preferred_grasp_region: the rear half of the handle\n\
    forbidden_grasp_region: the hook, and the flux capacitor\n\
    optional_buffer_region: none\n\
    geometric_rule: none\n\
    explanation: test\n";

#[test]
fn explain_prints_the_grounding_before_the_results() {
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("report.json");
    let out = gtpfa()
        .args(["filter", "--task", "pull-cube-tool", "-n", "60", "--explain", "--report"])
        .arg(&report)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let text = stdout(&out);
    let lines = grounding_lines(&text);
    // A line per field: preferred, forbidden, buffer, rules.
    let fields: Vec<&str> = lines.iter().map(|l| l.split(':').next().unwrap()).collect();
    assert_eq!(fields, ["preferred", "forbidden", "buffer", "rules"], "{text}");
    let forbidden = lines.iter().find(|l| l.starts_with("forbidden:")).unwrap();
    assert!(forbidden.contains("part `hook`"), "{forbidden}");
    // Before the results.
    assert!(text.find("grounding:").unwrap() < text.find("candidates (λ").unwrap(), "{text}");
    // The same text the library gives.
    let task = gtpfa::assets::task("pull-cube-tool").unwrap();
    let prior = gtpfa::prior::TaskPrior::builtin("pull-cube-tool", &task.target_object().model).unwrap();
    assert_eq!(lines.join("\n") + "\n", prior.explain());

    // The report has the grounding too: a member per field, with the regions.
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!(json["version"], 2);
    let grounding = json["grounding"].as_array().expect("the report has no `grounding` list");
    let forbidden = grounding.iter().find(|f| f["field"] == "forbidden").unwrap();
    let parts: Vec<&str> =
        forbidden["phrases"].as_array().unwrap().iter().filter_map(|p| p["region"]["part"].as_str()).collect();
    assert!(parts.contains(&"hook"), "{forbidden}");
    assert_eq!(serde_json::to_value(&prior.grounding).unwrap(), json["grounding"]);

    // Without --explain, no grounding lines.
    let out = gtpfa().args(["filter", "--task", "pull-cube-tool", "-n", "60"]).output().unwrap();
    assert!(out.status.success() && !stdout(&out).contains("grounding:"), "{}", stdout(&out));
}

#[test]
fn words_that_ground_to_nothing_warn_and_strict_refuses_them() {
    let dir = tempfile::tempdir().unwrap();
    let reply = dir.path().join("reply.txt");
    std::fs::write(&reply, REPLY_WITH_NONSENSE).unwrap();

    let out = gtpfa()
        .args(["filter", "--task", "pull-cube-tool", "-n", "40", "--explain", "--prior"])
        .arg(&reply)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let err = stderr(&out);
    assert!(err.contains("warning:") && err.contains("flux capacitor"), "{err}");
    let lines = grounding_lines(&stdout(&out));
    let forbidden = lines.iter().find(|l| l.starts_with("forbidden:")).unwrap();
    assert!(forbidden.contains("part `hook`"), "{forbidden}");
    assert!(forbidden.contains("not grounded: 'the flux capacitor'"), "{forbidden}");

    let out = gtpfa()
        .args(["filter", "--task", "pull-cube-tool", "-n", "40", "--strict", "--prior"])
        .arg(&reply)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "--strict accepted a prior with warnings: {}", stderr(&out));
    let err = stderr(&out);
    assert!(err.contains("--strict") && err.contains("flux capacitor"), "{err}");
    assert!(stdout(&out).is_empty(), "--strict printed results: {}", stdout(&out));

    // A prior without warnings passes --strict.
    let out = gtpfa().args(["filter", "--task", "pull-cube-tool", "-n", "40", "--strict"]).output().unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
}
