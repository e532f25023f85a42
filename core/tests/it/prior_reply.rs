//! The VLM reply parser, text grounding, 2D masks and selection.

#![allow(clippy::unwrap_used)]

use std::collections::BTreeMap;

use gtpfa::math::{Mat3, Pose, Quat, Vec3};
use gtpfa::object::Axis;
use gtpfa::pipeline::{NoRisk, SelectionWeights, argmax, score_candidates, top_k};
use gtpfa::prior::{
    CameraIntrinsics, GeometricRule, ImageMaskPrior, MaskRole, Region, TaskPrior, Verdict, ground_text, parse_reply,
};

const PAPER_REPLY: &str = "Here is my analysis.\n\n```\npreferred_grasp_region: the middle-to-rear part of the straight handle\nforbidden_grasp_region: the hook tip, the curved hook and the hook-root transition\noptional_buffer_region: none\ngeometric_rule: approach from above, never from below\nexplanation: the hook must engage the cube\n```\n";

#[test]
fn parses_the_papers_reply_format_in_a_fence() {
    let r = parse_reply(PAPER_REPLY).unwrap();
    assert_eq!(r.text.preferred_grasp_region, "the middle-to-rear part of the straight handle");
    assert_eq!(r.text.forbidden_grasp_region, "the hook tip, the curved hook and the hook-root transition");
    assert_eq!(r.text.optional_buffer_region, "none");
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
}

#[test]
fn parses_bullets_bold_keys_and_continuation_lines() {
    let text = "- **Preferred grasp region**: the rear half\n  of the peg\n- **Forbidden grasp region**: the head\n* geometric rule: none\n";
    let r = parse_reply(text).unwrap();
    assert_eq!(r.text.preferred_grasp_region, "the rear half of the peg");
    assert_eq!(r.text.forbidden_grasp_region, "the head");
    assert_eq!(r.warnings.len(), 2, "buffer and explanation missing: {:?}", r.warnings);
}

#[test]
fn parses_numbered_lists_backticks_and_short_keys() {
    let text = "1. `preferred_grasp_region`: the rear half\n2) Forbidden: the head\n3. Buffer region: none\n\
                4. Geometric rules: do not grasp from below\n5. Reasoning: the head strikes.\nRule: keep it simple\n";
    let r = parse_reply(text).unwrap();
    assert_eq!(r.text.preferred_grasp_region, "the rear half");
    assert_eq!(r.text.forbidden_grasp_region, "the head");
    assert_eq!(r.text.optional_buffer_region, "none");
    assert_eq!(r.text.geometric_rule, "do not grasp from below");
    // A short key seen again is text of the field before, not a second field.
    assert_eq!(r.text.explanation, "the head strikes. Rule: keep it simple");
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    // A short key, then the full one: the full one is the answer.
    let r = parse_reply("preferred_grasp_region: a\nforbidden: b\nforbidden_grasp_region: c").unwrap();
    assert_eq!(r.text.forbidden_grasp_region, "c");
}

#[test]
fn parses_tables_one_line_replies_and_lists_under_a_key() {
    let table = "| field | value |\n|---|---|\n| preferred_grasp_region | the rear half |\n\
                 | forbidden_grasp_region | the head |\n";
    let r = parse_reply(table).unwrap();
    assert_eq!(
        (r.text.preferred_grasp_region.as_str(), r.text.forbidden_grasp_region.as_str()),
        ("the rear half", "the head")
    );
    let line = "preferred_grasp_region: the handle; forbidden_grasp_region: the head, the neck; geometric_rule: none";
    let r = parse_reply(line).unwrap();
    assert_eq!(r.text.preferred_grasp_region, "the handle");
    assert_eq!(r.text.forbidden_grasp_region, "the head, the neck");
    assert_eq!(r.text.geometric_rule, "none");
    // A bold key after a bullet is one key, not a cut.
    let r = parse_reply("- **preferred_grasp_region:** a\n- **forbidden_grasp_region:** b").unwrap();
    assert_eq!(r.text.forbidden_grasp_region, "b");
    // Items under a key stay apart (a separator between them).
    let r = parse_reply("preferred_grasp_region:\n  - the grip\nforbidden_grasp_region:\n  - the head\n  - the neck\n")
        .unwrap();
    assert_eq!(r.text.forbidden_grasp_region, "the head; the neck");
}

#[test]
fn parses_json_after_prose_and_json_wrapped_in_one_member() {
    let r = parse_reply("Reasoning: the head strikes.\n\n```json\n{\"preferred_grasp_region\": \"the grip\", \"forbidden_grasp_region\": \"the head\"}\n```").unwrap();
    assert_eq!(
        (r.text.preferred_grasp_region.as_str(), r.text.forbidden_grasp_region.as_str()),
        ("the grip", "the head")
    );
    let r = parse_reply(
        "Here you go: {\"preferred_grasp_region\": \"a\", \"forbidden_grasp_region\": \"b\"} Hope it helps.",
    )
    .unwrap();
    assert_eq!(r.text.forbidden_grasp_region, "b");
    let r = parse_reply("{\"task_prior\": {\"preferred_grasp_region\": \"a\", \"forbidden_grasp_region\": \"b\"}}")
        .unwrap();
    assert_eq!(r.text.preferred_grasp_region, "a");
    // Prose and JSON without the fields is still an error naming the field.
    let e = parse_reply("I think {\"x\": 1}").unwrap_err();
    assert!(e.to_string().contains("preferred_grasp_region"), "{e}");
}

#[test]
fn parses_json_replies_with_a_grounded_block() {
    let json = r#"{"preferred_grasp_region": "handle", "forbidden_grasp_region": "hook",
        "optional_buffer_region": "", "geometric_rule": "", "explanation": "x",
        "grounded": {"forbidden": [{"kind": "part", "part": "hook"}]}}"#;
    let r = parse_reply(json).unwrap();
    assert_eq!(r.grounded.unwrap().forbidden, vec![Region::part("hook")]);
}

#[test]
fn broken_replies_name_the_field() {
    let e = parse_reply("preferred_grasp_region: handle\nexplanation: none").unwrap_err().to_string();
    assert!(e.contains("forbidden_grasp_region"), "{e}");
    let e = parse_reply("forbidden_grasp_region: hook").unwrap_err().to_string();
    assert!(e.contains("preferred_grasp_region"), "{e}");
    // A field given twice (a draft, then the answer): the last counts, with a warning.
    let r = parse_reply("preferred_grasp_region: a\nforbidden_grasp_region: b\nforbidden_grasp_region: c").unwrap();
    assert_eq!(r.text.forbidden_grasp_region, "c");
    assert!(r.warnings.iter().any(|w| w.contains("more than once")), "{:?}", r.warnings);
    let e =
        parse_reply(r#"{"preferred_grasp_region": "a", "forbidden_grasp_region": "b", "grounded": {"forbid": []}}"#)
            .unwrap_err()
            .to_string();
    assert!(e.contains("grounded"), "{e}");
}

#[test]
fn grounds_the_papers_pull_cube_tool_reply() {
    let tool = gtpfa::assets::object("l_tool").unwrap();
    let r = parse_reply(PAPER_REPLY).unwrap();
    let (g, warnings) = ground_text(&r.text, &tool, &BTreeMap::new()).unwrap();
    assert!(warnings.is_empty(), "{warnings:?}");
    // "middle-to-rear" of the handle: front is towards the hook (+x), so 0–75 % along x.
    assert_eq!(g.preferred, vec![Region::part_along("handle", Axis::X, 0.0, 0.75)]);
    assert!(
        g.forbidden.contains(&Region::part_along("hook", Axis::Y, 0.8, 1.0))
            || g.forbidden.iter().any(|r| matches!(r, Region::Part { part, .. } if part == "hook")),
        "{:?}",
        g.forbidden
    );
    assert!(
        g.forbidden.iter().any(|r| matches!(r, Region::Part { part, .. } if part == "hook_root")),
        "{:?}",
        g.forbidden
    );
    assert!(g.rules.contains(&GeometricRule::NoApproachFromBelow { max_up: 0.0 }));
    assert!(g.rules.iter().any(|r| matches!(r, GeometricRule::ApproachCone { .. })));
}

#[test]
fn rear_and_front_follow_the_functional_part() {
    // LiftPegUpright: the red end (at −x) is functional, so "the red end" is its outer part at −x.
    let peg = gtpfa::assets::object("peg_lift").unwrap();
    let text = gtpfa::prior::PriorText {
        preferred_grasp_region: "the middle of the blue end".into(),
        forbidden_grasp_region: "near the red end".into(),
        ..Default::default()
    };
    let (g, _) = ground_text(&text, &peg, &BTreeMap::new()).unwrap();
    // The middle of the blue end (+x half): 25–75 % of it.
    assert_eq!(g.preferred, vec![Region::part_along("blue_end", Axis::X, 0.25, 0.75)]);
    // "near the red end", with no subject: the third of the whole peg at the red (−x) end.
    let [Region::Box { centre, half_extents }] = g.forbidden.as_slice() else { panic!("{:?}", g.forbidden) };
    let (lo, hi) = (centre[0] - half_extents[0], centre[0] + half_extents[0]);
    assert!((lo + 0.12).abs() < 2e-3 && (hi + 0.04).abs() < 1e-3, "x ∈ [{lo}, {hi}]");
}

#[test]
fn unknown_parts_and_marks_warn_and_a_reply_naming_nothing_is_an_error() {
    let tool = gtpfa::assets::object("l_tool").unwrap();
    // One field names nothing: a warning with its words; the other field still counts.
    let text = gtpfa::prior::PriorText {
        preferred_grasp_region: "the blade".into(),
        forbidden_grasp_region: "hook".into(),
        ..Default::default()
    };
    let (g, w) = ground_text(&text, &tool, &BTreeMap::new()).unwrap();
    assert_eq!(g.forbidden, vec![Region::part("hook")]);
    assert!(g.preferred.is_empty());
    assert!(w.iter().any(|w| w.contains("preferred_grasp_region") && w.contains("the blade")), "{w:?}");
    // No field names anything: an error listing the parts and their aliases.
    let text = gtpfa::prior::PriorText {
        preferred_grasp_region: "the blade".into(),
        forbidden_grasp_region: "the spout".into(),
        ..Default::default()
    };
    let e = ground_text(&text, &tool, &BTreeMap::new()).unwrap_err().to_string();
    assert!(e.contains("'the blade'") && e.contains("`hook_root`") && e.contains("corner"), "{e}");

    let marks: BTreeMap<u32, Region> = [(1, Region::part("handle")), (2, Region::part("hook"))].into();
    let text = gtpfa::prior::PriorText {
        preferred_grasp_region: "mark 1".into(),
        forbidden_grasp_region: "marks 2 and 7".into(),
        ..Default::default()
    };
    let (g, w) = ground_text(&text, &tool, &marks).unwrap();
    assert_eq!(g.forbidden, vec![Region::Mark { id: 2 }]);
    assert!(w.iter().any(|w| w.contains("mark 7") && w.contains("1, 2")), "{w:?}");

    let text = gtpfa::prior::PriorText {
        preferred_grasp_region: "mark 1".into(),
        forbidden_grasp_region: "#2".into(),
        ..Default::default()
    };
    let (g, _) = ground_text(&text, &tool, &marks).unwrap();
    assert_eq!(g.preferred, vec![Region::Mark { id: 1 }]);
    assert_eq!(g.forbidden, vec![Region::Mark { id: 2 }]);

    let e = TaskPrior::new(
        "preferred_grasp_region: x\nforbidden_grasp_region: y",
        Some(gtpfa::prior::GroundedPrior { forbidden: vec![Region::part("blade")], ..Default::default() }),
        &tool,
        &BTreeMap::new(),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("unknown part `blade`") && e.contains("handle"), "{e}");
}

#[test]
fn contradictions_and_vague_rules_warn() {
    let tool = gtpfa::assets::object("l_tool").unwrap();
    let text = gtpfa::prior::PriorText {
        preferred_grasp_region: "the hook".into(),
        forbidden_grasp_region: "the hook".into(),
        ..Default::default()
    };
    // Both: forbidden wins on the overlap, with a warning.
    let (g, w) = ground_text(&text, &tool, &BTreeMap::new()).unwrap();
    assert_eq!(g.forbidden, vec![Region::part("hook")]);
    assert!(w.iter().any(|w| w.contains("both preferred and forbidden") && w.contains("forbidden wins")), "{w:?}");
    let text = gtpfa::prior::PriorText {
        preferred_grasp_region: "handle".into(),
        forbidden_grasp_region: "hook".into(),
        geometric_rule: "be careful".into(),
        ..Default::default()
    };
    let (g, w) = ground_text(&text, &tool, &BTreeMap::new()).unwrap();
    assert!(g.rules.is_empty());
    assert!(w.iter().any(|w| w.contains("be careful")), "{w:?}");
}

#[test]
fn image_mask_projects_known_points_through_a_known_camera() {
    // Camera 1 m above the origin looking straight down: camera x = world x, camera y = world −y,
    // camera z (optical axis) = world −z.
    let r = Mat3::from_cols(Vec3::X, -Vec3::Y, -Vec3::Z);
    let world_from_camera = Pose::from_parts(Vec3::new(0.0, 0.0, 1.0), Quat::from_mat3(&r));
    let cam = CameraIntrinsics { fx: 500.0, fy: 500.0, cx: 320.0, cy: 240.0, width: 640, height: 480 };
    // Label 2 (forbidden) on u ∈ [360, 380) × v ∈ [205, 225); label 1 (preferred) elsewhere.
    let mut labels = vec![1u32; 640 * 480];
    for v in 205..225 {
        for u in 360..380 {
            labels[v * 640 + u] = 2;
        }
    }
    let roles = [(1, MaskRole::Preferred), (2, MaskRole::Forbidden)].into();
    let m = ImageMaskPrior::new(cam, world_from_camera, labels.clone(), (640, 480), roles).unwrap();
    // (0.1, 0.05, 0): camera coords (0.1, −0.05, 1) → u = 500·0.1 + 320 = 370, v = −25 + 240 = 215.
    let (u, v) = m.project(Vec3::new(0.1, 0.05, 0.0)).unwrap();
    assert!((u - 370.0).abs() < 1e-3 && (v - 215.0).abs() < 1e-3, "({u}, {v})");
    assert_eq!(m.label_at(Vec3::new(0.1, 0.05, 0.0)), Some(2));
    // (−0.2, −0.1, 0.5): camera (−0.2, 0.1, 0.5) → u = 500·(−0.4) + 320 = 120, v = 100 + 240 = 340.
    let (u, v) = m.project(Vec3::new(-0.2, -0.1, 0.5)).unwrap();
    assert!((u - 120.0).abs() < 1e-3 && (v - 340.0).abs() < 1e-3, "({u}, {v})");
    assert_eq!(m.project(Vec3::new(0.0, 0.0, 2.0)), None, "behind the camera");

    assert_eq!(m.evaluate(&[Vec3::new(0.1, 0.05, 0.0), Vec3::new(-0.2, -0.1, 0.5)]).verdict, Verdict::Drop);
    let keep = m.evaluate(&[Vec3::new(-0.2, -0.1, 0.5), Vec3::new(0.0, 0.0, 0.0)]);
    assert_eq!((keep.verdict, keep.s_prior), (Verdict::Keep, 1.0));
    // Outside the image: never a silent keep.
    assert_eq!(m.evaluate(&[Vec3::new(5.0, 0.0, 0.0)]).verdict, Verdict::Buffer);

    let e = ImageMaskPrior::new(cam, world_from_camera, labels, (320, 240), BTreeMap::new()).unwrap_err().to_string();
    assert!(e.contains("320×240") && e.contains("640×480"), "{e}");
}

#[test]
fn selection_scores_every_term_and_picks_the_best_eligible() {
    let t = gtpfa::assets::task("pull-cube-tool").unwrap();
    let target = t.target_object();
    let gripper = gtpfa::gripper::Gripper::panda();
    let grasps = gtpfa::sampler::AntipodalSampler::new(&target.model, &gripper).sample(1500, 3);
    let reports = gtpfa::check::check_grasps(&t.scene, t.target, &gripper, &grasps, &Default::default());
    let prior = TaskPrior::builtin("pull-cube-tool", &target.model).unwrap();
    let scene = gtpfa::prior::PriorScene {
        object: &target.model,
        world_from_object: target.world_from_object,
        table: t.scene.table,
    };
    let verdicts: Vec<_> =
        grasps.iter().zip(&reports).map(|(g, r)| prior.compiled.evaluate(&scene, &gripper, g, r)).collect();
    for lambda in [0.0_f32, 1.0, 3.0] {
        let w = SelectionWeights { lambda, beta: 1.0 };
        let scored = score_candidates(&grasps, &reports, &verdicts, w, &NoRisk);
        for s in &scored {
            assert!((s.score - (s.s_base + lambda * s.s_prior)).abs() < 1e-6);
        }
        let best = argmax(&scored).unwrap();
        let expected = scored
            .iter()
            .filter(|s| s.geometry_pass && s.prior_verdict != Verdict::Drop)
            .map(|s| s.score)
            .fold(f32::NEG_INFINITY, f32::max);
        assert_eq!(best.score, expected);
        assert!(best.prior_verdict != Verdict::Drop && best.geometry_pass);
        let top = top_k(&scored, 5);
        assert!(top.windows(2).all(|w| w[0].score >= w[1].score));
        if lambda >= 1.0 {
            assert_eq!(
                reports[best.index].contacts.iter().filter(|c| c.part == "handle").count(),
                2,
                "with the prior on, g* grasps the handle"
            );
        }
    }
}

#[test]
fn hostile_replies_warn_or_fail_with_the_field_and_words() {
    let tool = gtpfa::assets::object("l_tool").unwrap();
    let marks = BTreeMap::new();
    // Every region field "none"-like: a neutral prior, no error.
    let p = TaskPrior::new(
        "preferred_grasp_region: n/a\nforbidden_grasp_region: -\noptional_buffer_region: none\ngeometric_rule: \nexplanation: x",
        None,
        &tool,
        &marks,
    )
    .unwrap();
    assert!(p.compiled.prior().preferred.is_empty() && p.compiled.prior().forbidden.is_empty());

    // Another language: nothing grounds, an error naming the parts and their aliases.
    let e = TaskPrior::new(
        "preferred_grasp_region: la parte trasera del mango\nforbidden_grasp_region: el gancho",
        None,
        &tool,
        &marks,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("la parte trasera del mango") && e.contains("`hook_root`") && e.contains("bar"), "{e}");

    // A 10 MB reply: read (cut, with a warning), not hung and not a panic.
    let long = format!(
        "preferred_grasp_region: the rear half of the handle {}\nforbidden_grasp_region: the hook",
        "and the handle ".repeat(700_000)
    );
    assert!(long.len() > 10_000_000);
    let p = TaskPrior::new(&long, None, &tool, &marks).unwrap();
    assert!(p.warnings.iter().any(|w| w.contains("very long")), "{:?}", &p.warnings[..p.warnings.len().min(3)]);
    assert_eq!(p.compiled.prior().forbidden, vec![Region::part("hook")]);

    // JSON with an extra key: a warning naming it; the fields still count.
    let p = TaskPrior::new(
        r#"{"preferred_grasp_region": "the bar", "forbidden_grasp_region": "the hook", "confidence": 0.9}"#,
        None,
        &tool,
        &marks,
    )
    .unwrap();
    assert!(p.warnings.iter().any(|w| w.contains("`confidence`")), "{:?}", p.warnings);
    assert_eq!(p.compiled.prior().preferred, vec![Region::part("handle")]);

    // A structured block with a part that does not exist, an interval outside [0, 1] and a
    // negative distance: each entry is a warning naming where it stands; the usable ones count.
    let reply = r#"{"preferred_grasp_region": "the bar", "forbidden_grasp_region": "the hook",
        "regions": {"preferred": [{"part": "blade"}, {"part": "handle", "start": 0.5, "end": 1.4},
                                  {"part": "handle", "from_end": "hook_root", "start": -2, "end": 3, "unit": "cm"},
                                  {"part": "bar", "from_end": "rear", "start": 0, "end": 50, "unit": "percent"}],
                    "forbidden": [], "buffer": []},
        "rules": []}"#;
    let p = TaskPrior::new(reply, None, &tool, &marks).unwrap();
    for at in ["regions.preferred[0]", "regions.preferred[1]", "regions.preferred[2]"] {
        assert!(p.warnings.iter().any(|w| w.contains(at)), "{at}: {:?}", p.warnings);
    }
    assert!(p.warnings.iter().any(|w| w.contains("`blade`")));
    assert!(p.warnings.iter().any(|w| w.contains("negative")));
    // The one usable entry: the rear half of the handle, exactly.
    assert_eq!(p.compiled.prior().preferred, vec![Region::part_along("handle", Axis::X, 0.0, 0.5)]);
    // The forbidden field had no entries: read from its text.
    assert_eq!(p.compiled.prior().forbidden, vec![Region::part("hook")]);
}

#[test]
fn a_structured_answer_grounds_exactly() {
    // Hand-computed: the L-tool's handle spans x ∈ [0, 0.15]; the 3 cm from the end touching
    // the hook root are x ∈ [0.12, 0.15], i.e. fractions 0.8–1.
    let tool = gtpfa::assets::object("l_tool").unwrap();
    let reply = "preferred_grasp_region: rear two thirds of the bar\nforbidden_grasp_region: hook and 3 cm of bar\n\
        optional_buffer_region: none\ngeometric_rule: top-down\nexplanation: x\n```json\n\
        {\"regions\": {\"preferred\": [{\"part\": \"handle\", \"from_end\": \"rear\", \"start\": 0, \"end\": 66.6667, \"unit\": \"percent\"}],\
         \"forbidden\": [{\"part\": \"hook\"}, {\"part\": \"bar\", \"from_end\": \"hook_root\", \"start\": 0, \"end\": 30, \"unit\": \"mm\"}],\
         \"buffer\": [{\"part\": \"handle\", \"near\": \"hook_root\", \"within\": 1, \"unit\": \"cm\"}]},\
         \"rules\": [{\"code\": \"approach_cone\", \"value\": 45}]}\n```\n";
    let p = TaskPrior::new(reply, None, &tool, &BTreeMap::new()).unwrap();
    let g = p.compiled.prior();
    let close = |r: &Region, from: f32, to: f32| match r {
        Region::Part { part, along: Some(a) } => {
            part == "handle" && (a.from - from).abs() < 1e-4 && (a.to - to).abs() < 1e-4
        }
        _ => false,
    };
    assert!(close(&g.preferred[0], 0.0, 2.0 / 3.0), "{:?}", g.preferred);
    assert_eq!(g.forbidden[0], Region::part("hook"));
    assert!(close(&g.forbidden[1], 0.8, 1.0), "{:?}", g.forbidden);
    assert_eq!(
        g.buffer,
        vec![Region::Intersection {
            of: vec![
                Region::part("handle"),
                Region::Margin { around: Box::new(Region::part("hook_root")), margin: 0.01 }
            ]
        }]
    );
    assert_eq!(g.rules, vec![GeometricRule::ApproachCone { axis: [0.0, 0.0, -1.0], max_angle_deg: 45.0 }]);
    // The explanation says the fields came from the structured block.
    assert!(p.grounding.iter().take(3).all(|f| f.source == "structured" || f.phrases.is_empty()), "{:?}", p.grounding);
    assert!(p.explain().contains("handle x ∈ [0.120, 0.150] m"), "{}", p.explain());
}
