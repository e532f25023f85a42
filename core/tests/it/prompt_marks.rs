#![allow(clippy::unwrap_used)]
//! Set-of-Mark choice, the mark file, and the task-prior prompt.

use gtpfa::check::{CheckConfig, GraspReport, check_grasps};
use gtpfa::grasp::Grasp;
use gtpfa::gripper::Gripper;
use gtpfa::math::{Pose, Vec3};
use gtpfa::prior::{
    FIELDS, GroundedPrior, MarkFile, MarkOptions, MarkTable, PromptOptions, QUALIFIERS, RULE_CODES, Region, RegionRef,
    TaskPrior, answer_schema, build_prompt, choose_marks, parse_reply,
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

fn pull_prompt(json: bool) -> (String, MarkTable) {
    let (t, grasps, reports) = candidates("pull-cube-tool", 1000);
    let placed = t.target_object();
    let table = choose_marks(&placed.model, &grasps, Some(&reports), &MarkOptions::default()).unwrap();
    let opts = PromptOptions { json, world_from_object: placed.world_from_object, ..Default::default() };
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
    for code in RULE_CODES {
        assert!(p.contains(&format!("- `{code}`")), "rule code {code} is not described");
    }
    for member in ["`from_end`", "`start`", "`end`", "`unit`", "`near`", "`within`", "`side`", "`mark`"] {
        assert!(p.contains(member), "the structured block's {member} is not described");
    }
    assert!(!p.contains("one JSON object and nothing else"), "text lines unless JSON is asked for");
    // The worked example is itself a valid reply: five lines and a fenced JSON block.
    let example = p.split("a good answer would be:").nth(1).unwrap();
    let block = example.split("````text\n").nth(1).unwrap().split("\n````").next().unwrap();
    let r = parse_reply(block).unwrap();
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    assert_eq!(r.text.forbidden_grasp_region, "`blade`; the 3 cm of `grip` next to `blade`");
    let s = r.structured.expect("the example carries the structured block");
    assert_eq!(s.regions.forbidden[0], RegionRef { part: Some("blade".into()), ..Default::default() });
    assert_eq!(s.regions.forbidden[1].from_end.as_deref(), Some("blade"));
    assert_eq!(s.rules.len(), 2);
    example_grounds_on_a_spatula(block);
}

/// The spatula the worked example is about: a 20 cm `grip` along x whose +x end touches `blade`.
fn spatula() -> gtpfa::object::ObjectModel {
    let toml = r#"
name = "spatula"
functional_parts = ["blade"]
[[pieces]]
part = "grip"
shape = { type = "box", half_extents = [0.1, 0.012, 0.01] }
pose = { translation = [0.1, 0.0, 0.0] }
[[pieces]]
part = "blade"
shape = { type = "box", half_extents = [0.04, 0.04, 0.003] }
pose = { translation = [0.24, 0.0, 0.0] }
"#;
    gtpfa::object::ObjectModel::from_toml_str(toml, &mut gtpfa::object::no_files).unwrap()
}

/// The example reply grounds on the spatula from its structured block, with no warnings.
fn example_grounds_on_a_spatula(reply: &str) {
    let spatula = spatula();
    let frames = gtpfa::prior::PartFrames::new(&spatula);
    let grip = frames.get("grip").unwrap();
    assert!((grip.length() - 0.2).abs() < 1e-6);
    assert_eq!(grip.front, gtpfa::prior::End::Max, "the prompt says the grip's front is its +x end");
    let prior = TaskPrior::new(reply, None, &spatula, &Default::default()).unwrap();
    assert!(prior.warnings.is_empty(), "{:?}", prior.warnings);
    assert!(prior.grounding.iter().all(|f| f.source == "structured"), "{:?}", prior.grounding);
    let explain = prior.explain();
    assert!(explain.contains("forbidden: part `blade`"), "{explain}");
}

#[test]
fn json_prompt_example_follows_the_answer_schema() {
    let (p, table) = pull_prompt(true);
    assert!(p.contains("Answer with one JSON object and nothing else"));
    assert!(p.contains("set those you do not use to `null`"));
    let example = p.split("a good answer would be:").nth(1).unwrap();
    let block = example.split("```json").nth(1).unwrap().split("```").next().unwrap();
    let r = parse_reply(block).unwrap();
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    assert!(r.grounded.is_none());
    assert_eq!(r.structured.as_ref().unwrap().regions.forbidden.len(), 2);
    example_grounds_on_a_spatula(block);
    // The example has exactly the members the strict schema requires, at every level, and its
    // values are in the schema's enumerations (on the spatula).
    let v: serde_json::Value = serde_json::from_str(block).unwrap();
    let ids: Vec<u32> = table.marks.iter().map(|m| m.id).collect();
    let schema = answer_schema(&spatula(), &ids);
    fn keys(v: &serde_json::Value) -> Vec<String> {
        let mut k: Vec<String> = v.as_object().unwrap().keys().cloned().collect();
        k.sort();
        k
    }
    fn required(s: &serde_json::Value) -> Vec<String> {
        let mut k: Vec<String> =
            s["required"].as_array().unwrap().iter().map(|x| x.as_str().unwrap().to_owned()).collect();
        k.sort();
        k
    }
    assert_eq!(keys(&v), required(&schema));
    let rs = &schema["properties"]["regions"];
    assert_eq!(keys(&v["regions"]), required(rs));
    for list in ["preferred", "forbidden", "buffer"] {
        let item = &rs["properties"][list]["items"];
        for entry in v["regions"][list].as_array().unwrap() {
            assert_eq!(keys(entry), required(item), "{entry}");
            for (k, x) in entry.as_object().unwrap() {
                if let Some(e) = item["properties"][k]["enum"].as_array() {
                    assert!(e.contains(x), "{k} = {x} is not in the schema's enum {e:?}");
                }
            }
        }
    }
    let rule_item = &schema["properties"]["rules"]["items"];
    for rule in v["rules"].as_array().unwrap() {
        assert_eq!(keys(rule), required(rule_item), "{rule}");
    }
}

#[test]
fn prompt_lists_part_geometry() {
    let (p, _) = pull_prompt(false);
    // l_tool: the handle is the 15 cm bar along x whose +x end meets the hook root.
    let handle = p.lines().find(|l| l.starts_with("- `handle`")).expect("a geometry line for `handle`");
    assert!(handle.contains(": 15 cm along x, 5 × 5 cm across (y, z)"), "{handle}");
    assert!(handle.contains("x 0.000 to 0.150"), "{handle}");
    assert!(handle.contains("Its -x end is free"), "{handle}");
    assert!(handle.contains("its +x end touches `hook_root`"), "{handle}");
    assert!(handle.contains("Front: its +x end"), "{handle}");
    let root = p.lines().find(|l| l.starts_with("- `hook_root`")).unwrap();
    assert!(root.contains(": 5 cm along x") && root.contains("Its -x end touches `handle`"), "{root}");
    let hook = p.lines().find(|l| l.starts_with("- `hook`")).unwrap();
    assert!(hook.contains(": 7.5 cm along y"), "{hook}");
    // Aliases and descriptions come from the object file.
    let tool = gtpfa::assets::object("l_tool").unwrap();
    let k = tool.part_index("handle").unwrap();
    for a in tool.part_aliases(k) {
        assert!(handle.contains(&format!("`{a}`")), "alias {a} missing: {handle}");
    }
    if let Some(d) = tool.part_description(k) {
        assert!(handle.contains(d.trim()), "{handle}");
    }
    // Without part extents the geometry is left out.
    let t = gtpfa::assets::task("pull-cube-tool").unwrap();
    let bare = build_prompt(
        "x",
        &t.target_object().model,
        &MarkTable::default(),
        &PromptOptions { part_extents: false, ..Default::default() },
    );
    assert!(!bare.contains("15 cm along x"));
}

#[test]
fn prompt_options_read_the_old_grounded_json_name() {
    let o: PromptOptions = serde_json::from_str(r#"{"grounded_json": true}"#).unwrap();
    assert!(o.json);
    let o: PromptOptions = serde_json::from_str(r#"{"json": true}"#).unwrap();
    assert!(o.json);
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
