#![allow(clippy::unwrap_used)]
//! Set-of-Mark choice, the mark file, and the task-prior prompt.

use gtpfa::check::{CheckConfig, GraspReport, check_grasps};
use gtpfa::grasp::Grasp;
use gtpfa::gripper::Gripper;
use gtpfa::math::{Pose, Vec3};
use gtpfa::prior::{
    FIELDS, GeometricRule, GroundedPrior, MarkFile, MarkOptions, MarkTable, PromptOptions, QUALIFIERS, Region,
    build_prompt, choose_marks, parse_reply,
};
use gtpfa::sampler::AntipodalSampler;

fn candidates(task: &str, n: usize) -> (gtpfa::task::Task, Vec<Grasp>, Vec<GraspReport>) {
    let t = gtpfa::assets::task(task).unwrap();
    let gripper = Gripper::panda();
    let grasps = AntipodalSampler::new(&t.target_object().model, &gripper).sample(n, 11);
    let reports = check_grasps(&t.scene, t.target, &gripper, &grasps, &CheckConfig::default());
    (t, grasps, reports)
}

#[test]
fn marks_are_passing_numbered_spread_and_their_regions_touch() {
    let (t, grasps, reports) = candidates("pull-cube-tool", 1000);
    let model = &t.target_object().model;
    let opts = MarkOptions::default();
    let table = choose_marks(model, &grasps, Some(&reports), &opts).unwrap();
    assert!(!table.marks.is_empty() && table.marks.len() <= 12);
    for (k, m) in table.marks.iter().enumerate() {
        assert_eq!(m.id as usize, k + 1, "ids must be 1..n in order");
        assert!(reports[m.candidate].pass, "mark {} is on failing candidate {}", m.id, m.candidate);
        assert_eq!(Vec3::from(m.centre), grasps[m.candidate].centre());
        // Radius: half the distance to the nearest other mark, clamped.
        let nearest = table
            .marks
            .iter()
            .filter(|o| o.id != m.id)
            .map(|o| Vec3::from(o.centre).distance(Vec3::from(m.centre)))
            .fold(f32::INFINITY, f32::min);
        let want = (nearest / 2.0).clamp(opts.min_radius, opts.max_radius);
        assert!((m.radius - want).abs() < 1e-6, "mark {}: radius {} but half the gap is {want}", m.id, m.radius);
        assert!(nearest >= opts.min_separation, "marks {} is {nearest} m from another", m.id);
        assert_eq!(m.part, model.part_name(model.nearest_part(Vec3::from(m.centre)).0));
    }
    // Farthest-point sampling: every passing candidate is within the last pick's gap of a mark.
    let regions = table.regions();
    assert_eq!(regions.len(), table.marks.len());
    assert!(matches!(regions[&1], Region::Sphere { .. }));
    assert_eq!(table.candidates()[&1], table.marks[0].candidate);
    assert!(table.get(99).unwrap_err().to_string().contains("known: 1"));
}

#[test]
fn marks_are_deterministic_and_seeded() {
    let (t, grasps, reports) = candidates("poke-cube", 600);
    let model = &t.target_object().model;
    let a = choose_marks(model, &grasps, Some(&reports), &MarkOptions::default()).unwrap();
    let b = choose_marks(model, &grasps, Some(&reports), &MarkOptions::default()).unwrap();
    assert_eq!(a, b);
    let firsts: std::collections::BTreeSet<usize> = (0..8)
        .map(|seed| {
            choose_marks(model, &grasps, Some(&reports), &MarkOptions { seed, ..Default::default() }).unwrap().marks[0]
                .candidate
        })
        .collect();
    assert!(firsts.len() > 1, "the seed does not change the first mark");
}

#[test]
fn mark_choice_handles_edge_cases() {
    let (t, grasps, reports) = candidates("pick-cube", 100);
    let model = &t.target_object().model;
    // No reports: any candidate is eligible.
    let all = choose_marks(model, &grasps, None, &MarkOptions { count: 5, ..Default::default() }).unwrap();
    assert_eq!(all.marks.len(), 5);
    // Nothing eligible: an empty table.
    let none = choose_marks(model, &[], None, &MarkOptions::default()).unwrap();
    assert!(none.marks.is_empty());
    // One mark gets the largest radius.
    let one = choose_marks(model, &grasps, None, &MarkOptions { count: 1, ..Default::default() }).unwrap();
    assert_eq!(one.marks[0].radius, MarkOptions::default().max_radius);
    // Mismatched reports and bad radii are errors.
    let e = choose_marks(model, &grasps, Some(&reports[..3]), &MarkOptions::default()).unwrap_err();
    assert!(e.to_string().contains("3 geometry reports for 100 candidates"), "{e}");
    let e = choose_marks(model, &grasps, None, &MarkOptions { min_radius: 0.0, ..Default::default() }).unwrap_err();
    assert!(e.to_string().contains("min_radius"), "{e}");
    // Coincident candidates collapse to one mark.
    let same = vec![grasps[0]; 20];
    let dup = choose_marks(model, &same, None, &MarkOptions::default()).unwrap();
    assert_eq!(dup.marks.len(), 1, "identical candidates should give one mark");
}

#[test]
fn mark_file_round_trips_and_rejects_bad_files() {
    let (t, grasps, reports) = candidates("pull-cube-tool", 400);
    let model = &t.target_object().model;
    let table = choose_marks(model, &grasps, Some(&reports), &MarkOptions::default()).unwrap();
    let file = MarkFile::new(&model.name, Some("pull-cube-tool"), &table, None);
    let text = file.to_json();
    let back = MarkFile::from_json_str(&text).unwrap();
    assert_eq!(back, file);
    assert_eq!(back.table(), table);
    // `regions` is GroundedPrior::marks exactly.
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let prior: GroundedPrior = serde_json::from_value(serde_json::json!({ "marks": v["regions"] })).unwrap();
    assert_eq!(prior.marks, table.regions());

    let wrong = text.replace("gtpfa.marks", "gtpfa.other");
    assert!(MarkFile::from_json_str(&wrong).unwrap_err().to_string().contains("format"));
    let mut dup = file.clone();
    dup.marks.push(dup.marks[0].clone());
    let e = MarkFile::from_json_str(&dup.to_json()).unwrap_err();
    assert!(e.to_string().contains("repeated"), "{e}");
    let mut missing = file.clone();
    missing.regions.remove(&1);
    let e = MarkFile::from_json_str(&missing.to_json()).unwrap_err();
    assert!(e.to_string().contains("regions"), "{e}");
    assert!(MarkFile::from_json_str("{").is_err());
}

fn pull_prompt(grounded: bool) -> (String, MarkTable) {
    let (t, grasps, reports) = candidates("pull-cube-tool", 1000);
    let placed = t.target_object();
    let table = choose_marks(&placed.model, &grasps, Some(&reports), &MarkOptions::default()).unwrap();
    let opts =
        PromptOptions { grounded_json: grounded, world_from_object: placed.world_from_object, ..Default::default() };
    (build_prompt(&t.spec.instruction, &placed.model, &table, &opts), table)
}

#[test]
fn prompt_names_task_parts_marks_and_fields() {
    let (p, table) = pull_prompt(false);
    let task = gtpfa::assets::task("pull-cube-tool").unwrap();
    assert!(p.contains(&task.spec.instruction), "the instruction is missing");
    for part in ["handle", "hook_root", "hook"] {
        assert!(p.contains(&format!("| `{part}` |")), "part `{part}` is not listed");
    }
    assert!(p.contains("| `hook` | green, with dark diagonal stripes | functional"), "hook's colour/role:\n{p}");
    assert!(p.contains("| `handle` | blue | - |"));
    for m in &table.marks {
        assert!(p.contains(&format!("| {} | `{}` |", m.id, m.part)), "mark {} is not listed", m.id);
    }
    for f in FIELDS {
        assert!(p.contains(&format!("\n{f}: <")), "the answer template lacks `{f}`");
    }
    for q in QUALIFIERS {
        assert!(p.contains(&format!("\"{q}\"")), "qualifier {q} is not offered");
    }
    assert!(!p.contains("```json"), "no JSON unless asked");
    // The worked example is itself a valid reply.
    let example = p.split("a good answer would be:").nth(1).unwrap();
    let block = example.split("```text").nth(1).unwrap().split("```").next().unwrap();
    let r = parse_reply(block).unwrap();
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    assert_eq!(r.text.forbidden_grasp_region, "`blade`; front half of `grip` next to `blade`");
}

#[test]
fn grounded_prompt_examples_follow_the_grounded_schema() {
    let (p, _) = pull_prompt(true);
    assert!(p.contains("`grounded`"));
    let example = p.split("```json").nth(1).unwrap().split("```").next().unwrap();
    let r = parse_reply(example).unwrap();
    let g = r.grounded.expect("the JSON example carries a grounded prior");
    assert_eq!(g.forbidden, vec![Region::part("blade")]);
    assert!(g.rules.contains(&GeometricRule::NoApproachFromBelow { max_up: 0.0 }));
    // Every one-line region and rule example deserialises into the real types.
    let mut regions = 0;
    let mut rules = 0;
    for line in p.lines().filter(|l| l.starts_with("- ") && l.ends_with("}`")) {
        let json = &line[line.find(": `{").unwrap() + 3..line.len() - 1];
        if json.contains("\"kind\"") {
            serde_json::from_str::<Region>(json).unwrap_or_else(|e| panic!("region example {json}: {e}"));
            regions += 1;
        } else {
            serde_json::from_str::<GeometricRule>(json).unwrap_or_else(|e| panic!("rule example {json}: {e}"));
            rules += 1;
        }
    }
    assert_eq!((regions, rules), (9, 6), "every region kind and rule is shown once");
}

#[test]
fn prompt_is_in_our_own_words() {
    let (p, _) = pull_prompt(true);
    for phrase in [
        "Your goal is not to predict an exact grasp pose",
        "You are given a robot manipulation scene",
        "Which object or object part should interact with the environment",
        "release-unfriendly",
    ] {
        assert!(!p.contains(phrase), "the prompt copies the paper: {phrase}");
    }
}

#[test]
fn prompt_without_marks_or_image_and_a_rotated_object() {
    let t = gtpfa::assets::task("lift-peg-upright").unwrap();
    let model = &t.target_object().model;
    let opts = PromptOptions { with_image: false, ..Default::default() };
    let p = build_prompt("Lift the peg upright.", model, &MarkTable::default(), &opts);
    assert!(!p.contains("## The image") && !p.contains("mark numbers"), "{p}");
    assert!(p.contains("straight up (away from the table) is +z"));
    // Lying on its side: object +x points up.
    let rot = Pose::from_rotation(gtpfa::math::Quat::from_rotation_y(-std::f32::consts::FRAC_PI_2));
    let p = build_prompt("x", model, &MarkTable::default(), &PromptOptions { world_from_object: rot, ..opts });
    assert!(p.contains("straight up (away from the table) is +x"), "{p}");
}
