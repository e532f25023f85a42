//! The filtering pipeline's overall verdict and its report (format `gtpfa.filter-report` v2).

use std::collections::BTreeMap;

use gtpfa::assets;
use gtpfa::check::{CheckConfig, check_grasps};
use gtpfa::grasp::Grasp;
use gtpfa::gripper::Gripper;
use gtpfa::math::{Pose, Quat, Vec3};
use gtpfa::pipeline::{Bucket, FILTER_REPORT_VERSION, FilterInput, FilterReport, Filtered, NoRisk, SelectionWeights};
use gtpfa::prior::{TaskPrior, Verdict};
use gtpfa::sampler::AntipodalSampler;

/// Sampled candidates plus grasps pushed into the table: a mix of geometry passes and fails.
fn candidates(object: &gtpfa::object::ObjectModel, gripper: &Gripper) -> Vec<Grasp> {
    let mut grasps = AntipodalSampler::new(object, gripper).sample(300, 11);
    // Approaching straight up from below the object's centre: the palm is under the table.
    for k in 0..20 {
        let x = -0.05 + 0.005 * k as f32;
        let pose = Pose::from_parts(Vec3::new(x, 0.0, -0.02), Quat::from_rotation_x(std::f32::consts::PI));
        grasps.push(Grasp::new(pose, 0.04));
    }
    grasps
}

#[test]
fn a_geometry_failure_is_never_kept_whatever_the_prior() {
    let task = assets::task("pull-cube-tool").unwrap();
    let gripper = Gripper::panda();
    let object = &task.target_object().model;
    let grasps = candidates(object, &gripper);
    let check = CheckConfig::default();
    // Independently of the pipeline: which candidates fail the geometry checks.
    let reports = check_grasps(&task.scene, task.target, &gripper, &grasps, &check);
    let fails: Vec<usize> = (0..grasps.len()).filter(|&i| !reports[i].pass).collect();
    assert!(fails.len() >= 20, "the test needs geometry failures, got {}", fails.len());
    assert!(fails.len() < grasps.len(), "and some passes");

    // A neutral prior keeps everything, so the prior's verdict on every failure is `keep`.
    for prior in [TaskPrior::neutral(object).unwrap(), TaskPrior::builtin("pull-cube-tool", object).unwrap()] {
        let input = FilterInput::new(&task.scene, task.target, &gripper, &prior.compiled, &check);
        let f = Filtered::run(&input, &grasps, SelectionWeights::default(), &NoRisk);
        for &i in &fails {
            let s = &f.scored[i];
            assert_eq!(s.verdict(), Bucket::GeometryFail, "candidate {i}");
            assert!(!s.eligible() && !f.ranked.contains(&i) && !f.kept(false).contains(&i));
        }
        assert_eq!(f.counts.geometry_fail, fails.len());
        let json: serde_json::Value = serde_json::from_str(
            &FilterReport { scene: "t", gripper: "panda", prior: &prior, filtered: &f }.to_json().unwrap(),
        )
        .unwrap();
        assert_eq!(json["version"], FILTER_REPORT_VERSION);
        let rows = json["candidates"].as_array().unwrap();
        let mut by_verdict: BTreeMap<String, usize> = BTreeMap::new();
        for (i, row) in rows.iter().enumerate() {
            let verdict = row["verdict"].as_str().unwrap();
            *by_verdict.entry(verdict.to_owned()).or_default() += 1;
            if verdict == "keep" {
                assert_eq!(row["geometry_pass"], true, "row {i} kept but fails the geometry checks");
            }
            if !reports[i].pass {
                assert_eq!(verdict, "geometry_fail", "row {i}");
            }
            // The prior's own verdict is kept beside it, also on geometry failures.
            assert_eq!(row["prior_verdict"], serde_json::to_value(f.verdicts[i].verdict).unwrap(), "row {i}");
        }
        assert_eq!(serde_json::to_value(&by_verdict).unwrap(), json["counts"]);
    }
    // With the neutral prior, the prior keeps every failure: the rule is not vacuous.
    let neutral = TaskPrior::neutral(object).unwrap();
    let input = FilterInput::new(&task.scene, task.target, &gripper, &neutral.compiled, &check);
    let f = Filtered::run(&input, &grasps, SelectionWeights::default(), &NoRisk);
    assert!(fails.iter().all(|&i| f.scored[i].prior_verdict == Verdict::Keep));
}

#[test]
fn stages_rerun_alone_give_what_a_full_run_gives() {
    let task = assets::task("pull-cube-tool").unwrap();
    let gripper = Gripper::panda();
    let object = &task.target_object().model;
    let prior = TaskPrior::builtin("pull-cube-tool", object).unwrap();
    let grasps = candidates(object, &gripper);
    let check = CheckConfig::default();
    let input = FilterInput::new(&task.scene, task.target, &gripper, &prior.compiled, &check);
    let mut f = Filtered::run(&input, &grasps, SelectionWeights::default(), &NoRisk);
    let w = SelectionWeights { lambda: 3.0, beta: 0.5 };
    f.score(&grasps, w, &NoRisk);
    let full = Filtered::run(&input, &grasps, w, &NoRisk);
    assert_eq!(f.scored, full.scored);
    assert_eq!((f.ranked.clone(), f.counts, f.reasons.clone()), (full.ranked, full.counts, full.reasons));
    // Counts add up and match a count by hand.
    let c = f.counts;
    assert_eq!(c.geometry_fail + c.keep + c.buffer + c.drop, grasps.len());
    let by_hand = f.scored.iter().filter(|s| s.geometry_pass && s.prior_verdict == Verdict::Buffer).count();
    assert_eq!(c.buffer, by_hand);
    // Only λ changed: the ranking follows S = s_base + 3·s_prior.
    for w2 in f.ranked.windows(2) {
        let s = |i: usize| f.scored[i].s_base + 3.0 * f.scored[i].s_prior;
        assert!(s(w2[0]) >= s(w2[1]));
    }
}
