//! The task-prior prompt: what the VLM is asked, in Markdown.
//!
//! [`build_prompt`] writes the request that goes with the Set-of-Mark image
//! ([`crate::som`]): the task, the object's parts (their colours in the image, which of them are
//! functional, and their geometry: size, long axis, which end touches which neighbour, which end
//! is the front), the numbered marks, the questions to think about, and the answer format that
//! [`super::parse_reply`] reads. The answer is the five text fields plus the structured block
//! ([`super::StructuredAnswer`]: `regions` and `rules` in terms of the listed parts, intervals
//! along them, mark numbers and [`super::RULE_CODES`]), either as one JSON object
//! ([`PromptOptions::json`], the shape of [`super::answer_schema`]) or as five `key: value` lines
//! followed by a fenced ```` ```json ```` block. In the text fields the VLM is asked to name
//! regions only by the listed part names, mark numbers and a fixed set of qualifiers
//! ([`QUALIFIERS`]) so that grounding can map the words back to geometry.
//!
//! The worked example in the prompt is about an object that is not the one in the image (a
//! kitchen spatula), so it does not suggest an answer.
//!
//! ```
//! use gtpfa::prior::{build_prompt, MarkTable, PromptOptions};
//! let task = gtpfa::assets::task("pull-cube-tool").unwrap();
//! let prompt = build_prompt(&task.spec.instruction, &task.target_object().model, &MarkTable::default(), &PromptOptions::default());
//! assert!(prompt.contains("`hook`") && prompt.contains("functional"));
//! assert!(prompt.contains("15 cm along x") && prompt.contains("its +x end touches `hook_root`"));
//! for field in gtpfa::prior::FIELDS {
//!     assert!(prompt.contains(&format!("{field}:")), "the prompt asks for {field}");
//! }
//! // The text format: five lines, then a fenced JSON block with `regions` and `rules`.
//! assert!(prompt.contains("```json") && prompt.contains("\"regions\""));
//! let json = build_prompt("x", &task.target_object().model, &MarkTable::default(), &PromptOptions { json: true, ..Default::default() });
//! assert!(json.contains("one JSON object"));
//! ```

use std::fmt::Write as _;

use serde::{Deserialize, Serialize};

pub use super::parts::part_aabb;
use super::parts::{End, PartFrame, PartFrames};
use super::{FIELDS, MarkTable, RULE_CODES, RegionRef, RuleRef};
use crate::math::{Pose, Vec3};
use crate::object::{Axis, ObjectModel};
use crate::palette::part_colour;

/// The words the VLM may use to narrow a part down ("rear half of `handle`").
pub const QUALIFIERS: [&str; 14] = [
    "rear half",
    "front half",
    "middle",
    "middle-to-rear",
    "middle-to-front",
    "tip",
    "end",
    "root",
    "top",
    "bottom",
    "side",
    "edges",
    "corners",
    "near",
];

/// A short system message for chat APIs.
pub const SYSTEM_PROMPT: &str = "You advise a robot's grasp planner on task constraints. You never output grasp poses or \
coordinates for the gripper; you name object regions and rules, in exactly the format the user asks for.";

/// What goes into the prompt.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PromptOptions {
    /// Ask for the answer as one JSON object (the five fields, `regions` and `rules`: the shape
    /// of [`super::answer_schema`]) instead of five `key: value` lines followed by a fenced
    /// JSON block with `regions` and `rules`. (`grounded_json`, the old name, is read too.)
    #[serde(alias = "grounded_json")]
    pub json: bool,
    /// Where the object stands (`world_from_object`), to describe the marks' approach directions
    /// in world words ("from above").
    pub world_from_object: Pose,
    /// List each part's geometry: size along its long axis and across, its extent in the
    /// object frame, which end touches which neighbour and which end is the front (what the
    /// structured block's `from_end`, `start` and `end` refer to).
    pub part_extents: bool,
    /// The image also shows failing candidates (grey); say so.
    pub failing_drawn: bool,
    /// An image accompanies the prompt (otherwise the image section is left out).
    pub with_image: bool,
}

impl Default for PromptOptions {
    fn default() -> Self {
        Self {
            json: false,
            world_from_object: Pose::IDENTITY,
            part_extents: true,
            failing_drawn: false,
            with_image: true,
        }
    }
}

/// Writes the prompt (Markdown) for a task instruction, the target object and its marks.
pub fn build_prompt(instruction: &str, object: &ObjectModel, marks: &MarkTable, options: &PromptOptions) -> String {
    let mut s = String::new();
    let w = &mut s;
    let _ = writeln!(w, "# Where should the robot hold the object?\n");
    let _ = writeln!(w, "## The situation\n");
    let _ = writeln!(
        w,
        "A robot arm with a two-finger parallel-jaw gripper is about to pick up an object and use it for this task:\n"
    );
    for line in instruction.trim().lines() {
        let _ = writeln!(w, "> {line}");
    }
    let _ = writeln!(
        w,
        "\nA grasp detector has already proposed many grasps that are physically possible. Please do **not** \
         design a grasp, and do not give poses, angles or coordinates for the gripper. What we need from you \
         is coarse, task-level judgement: which places on the object the fingers should close on, which places \
         they must keep off, and any simple rules about direction or position. We turn your answer into rules \
         that keep or discard the detector's grasps.\n"
    );

    object_section(w, object, options);
    if options.with_image {
        image_section(w, object, marks, options);
    } else if !marks.marks.is_empty() {
        let _ = writeln!(w, "## Marked grasps\n");
        marks_table(w, marks, options);
    }

    let _ = writeln!(w, "## Think about\n");
    let _ = writeln!(
        w,
        "1. Which part of the object has to touch, push, pull, hook, pour or otherwise act on something while \
         the task is carried out?"
    );
    let _ = writeln!(
        w,
        "2. Where should the fingers hold the object so that this part stays free and the object stays steady?"
    );
    let _ = writeln!(
        w,
        "3. Where must the fingers *not* go: on the working part, where the hold would be shaky (for example \
         far from the middle, so the object swings or twists when lifted), or where holding it makes setting \
         it down or letting go awkward?"
    );
    let _ = writeln!(
        w,
        "4. If no part has a special job, which simple geometric limits make the motion reliable? For example: \
         no grasp from underneath or at the spot where the object rests on the table, not on corners or edges, \
         the middle of the grasp inside the main body of the object.\n"
    );

    vocabulary_section(w, object, marks);
    structured_section(w, marks, options.json);
    if options.json {
        json_answer_section(w);
    } else {
        lines_answer_section(w);
    }
    s
}

fn object_section(w: &mut String, object: &ObjectModel, options: &PromptOptions) {
    let _ = writeln!(w, "## The object: `{}`\n", object.name);
    if let Some(d) = &object.spec.description {
        let _ = writeln!(w, "{}\n", d.trim());
    }
    let _ = writeln!(w, "It is made of these parts (refer to them by exactly these names):\n");
    let _ = writeln!(w, "| part | colour in the image | role |");
    let _ = writeln!(w, "|---|---|---|");
    for (k, name) in object.parts().iter().enumerate() {
        let (colour, _) = part_colour(k);
        let (shown, role) = if object.is_functional_index(k) {
            (format!("{colour}, with dark diagonal stripes"), "functional: the task needs it free")
        } else {
            (colour.to_owned(), "-")
        };
        let _ = writeln!(w, "| `{name}` | {shown} | {role} |");
    }
    let _ = writeln!(w);
    if options.part_extents {
        geometry_section(w, object, options);
    }
}

fn geometry_section(w: &mut String, object: &ObjectModel, options: &PromptOptions) {
    let frames = PartFrames::new(object);
    let _ = writeln!(
        w,
        "Each part's size and place in the object's own frame (x, y, z; box from min to max in metres), \
         its long axis, what touches its two ends along that axis, and which end is its front (towards \
         the functional parts; the other end is its rear):\n"
    );
    for f in &frames.parts {
        let _ = writeln!(w, "{}", part_line(object, f));
    }
    let up = options.world_from_object.rotation.inverse() * Vec3::Z;
    let _ = writeln!(w, "\nIn that frame, straight up (away from the table) is {}.\n", direction_words(up));
}

/// One part's geometry line: ``- `handle`: 15 cm along x, 5 × 5 cm across (y, z); … ``.
fn part_line(object: &ObjectModel, f: &PartFrame) -> String {
    let k = f.index;
    let mut s = format!("- `{}`", f.name);
    let aliases = object.part_aliases(k);
    let mut about = Vec::new();
    if !aliases.is_empty() {
        about.push(format!("also called {}", aliases.iter().map(|a| format!("`{a}`")).collect::<Vec<_>>().join(", ")));
    }
    if let Some(d) = object.part_description(k) {
        about.push(d.trim().to_owned());
    }
    if !about.is_empty() {
        let _ = write!(s, " ({})", about.join("; "));
    }
    let across: Vec<Axis> = [Axis::X, Axis::Y, Axis::Z].into_iter().filter(|a| *a != f.axis).collect();
    let extent = |a: Axis| {
        let (lo, hi) = f.range(a);
        hi - lo
    };
    let _ = write!(
        s,
        ": {} cm along {}, {} × {} cm across ({}, {}); box",
        cm(f.length()),
        axis_name(f.axis),
        cm(extent(across[0])),
        cm(extent(across[1])),
        axis_name(across[0]),
        axis_name(across[1])
    );
    for (i, a) in [Axis::X, Axis::Y, Axis::Z].into_iter().enumerate() {
        let (lo, hi) = f.range(a);
        let _ = write!(s, "{} {} {lo:.3} to {hi:.3}", if i == 0 { "" } else { "," }, axis_name(a));
    }
    s.push_str(" m. ");
    let names = |list: &[usize]| list.iter().map(|&j| format!("`{}`", object.part_name(j))).collect::<Vec<_>>();
    let touching = |end: End, list: &[usize]| {
        let n = names(list);
        if n.is_empty() {
            format!("its {} end is free", end_name(f.axis, end))
        } else {
            format!("its {} end touches {}", end_name(f.axis, end), n.join(" and "))
        }
    };
    let _ = write!(s, "{}, {}", capitalise(&touching(End::Min, &f.at_min)), touching(End::Max, &f.at_max));
    let beside = names(&f.beside);
    if !beside.is_empty() {
        let _ = write!(
            s,
            "; {} {} it along its side",
            beside.join(" and "),
            if beside.len() == 1 { "touches" } else { "touch" }
        );
    }
    let _ = write!(s, ". Front: its {} end.", end_name(f.axis, f.front));
    s
}

fn axis_name(a: Axis) -> &'static str {
    match a {
        Axis::X => "x",
        Axis::Y => "y",
        Axis::Z => "z",
    }
}

/// `+x`, `-y`: the end of a part along its axis.
fn end_name(a: Axis, e: End) -> String {
    format!("{}{}", if e == End::Min { "-" } else { "+" }, axis_name(a))
}

fn capitalise(s: &str) -> String {
    let mut c = s.chars();
    c.next().map_or_else(String::new, |f| f.to_uppercase().chain(c).collect())
}

/// Metres as centimetres with at most one decimal: `15`, `2.5`.
fn cm(m: f32) -> String {
    let tenths = (f64::from(m) * 1000.0).round() / 10.0;
    if tenths.fract() == 0.0 { format!("{tenths:.0}") } else { format!("{tenths:.1}") }
}

fn image_section(w: &mut String, object: &ObjectModel, marks: &MarkTable, options: &PromptOptions) {
    let _ = writeln!(w, "## The image\n");
    let _ = writeln!(
        w,
        "The image shows the object standing on the table (the beige plane), seen from above at an angle, with \
         each part in the colour listed for it above (these colours are only for the picture, not the \
         object's real colours)."
    );
    if object.parts().iter().enumerate().any(|(k, _)| object.is_functional_index(k)) {
        let _ = writeln!(w, "Functional parts are covered with dark diagonal stripes.");
    }
    let _ = writeln!(
        w,
        "Each proposed grasp is drawn as a small \"U\": the two prongs are the fingers, the bar joining them is \
         the palm, and the short stem behind the palm points to where the hand comes from. Thin yellow U's are \
         proposals that passed our geometry checks{}.",
        if options.failing_drawn { "; thin grey ones failed them" } else { "" }
    );
    if marks.marks.is_empty() {
        let _ = writeln!(w, "No grasp carries a number in this image.\n");
        return;
    }
    let _ = writeln!(
        w,
        "A few well-spread proposals are drawn bold in red, with a number in a white circle placed at the point \
         between the fingers. A mark stands for the area of the object around it, so you can say \"mark 3\" \
         instead of describing that area.\n"
    );
    marks_table(w, marks, options);
}

fn marks_table(w: &mut String, marks: &MarkTable, options: &PromptOptions) {
    let _ = writeln!(w, "| mark | nearest part | hand comes |");
    let _ = writeln!(w, "|---|---|---|");
    for m in &marks.marks {
        let approach = options.world_from_object.rotation * Vec3::from(m.approach);
        let _ = writeln!(w, "| {} | `{}` | {} |", m.id, m.part, approach_words(approach));
    }
    let _ = writeln!(w);
}

fn vocabulary_section(w: &mut String, object: &ObjectModel, marks: &MarkTable) {
    let _ = writeln!(w, "## Words to use\n");
    let names: Vec<String> = object.parts().iter().map(|p| format!("`{p}`")).collect();
    let _ = writeln!(w, "Describe regions only with:\n");
    let aliases = (0..object.parts().len()).any(|k| !object.part_aliases(k).is_empty());
    let _ = writeln!(
        w,
        "- the part names {}{};",
        names.join(", "),
        if aliases { " (or the other names listed for them above)" } else { "" }
    );
    if !marks.marks.is_empty() {
        let _ = writeln!(
            w,
            "- mark numbers 1 to {}, written `mark 3` or `marks 2, 5`;",
            marks.marks.last().map_or(0, |m| m.id)
        );
    }
    let quals: Vec<String> = QUALIFIERS.iter().map(|q| format!("\"{q}\"")).collect();
    let _ = writeln!(w, "- these qualifiers in front of a part name: {}.\n", quals.join(", "));
    let _ = writeln!(
        w,
        "For rules, prefer short phrases such as \"approach from above\", \"no approach from below\", \"avoid \
         corners and edges\", \"grasp centre inside the main body\", \"keep contacts off `<part>`\". Write \
         `none` for a field that does not apply.\n"
    );
}

fn structured_section(w: &mut String, marks: &MarkTable, json: bool) {
    let _ = writeln!(w, "## The structured part of the answer\n");
    let _ = writeln!(
        w,
        "Besides the five text fields, state the same regions and rules once more in machine-readable form, \
         with the part names{} above:\n",
        if marks.marks.is_empty() { "" } else { " and mark numbers" }
    );
    let _ = writeln!(
        w,
        "- `regions`: an object with three lists, `preferred`, `forbidden` and `buffer` (an empty list when \
         there is nothing to say). Each entry is one region:"
    );
    let _ = writeln!(w, "  - `part`: a part name from the list above (or one of its other names);");
    if !marks.marks.is_empty() {
        let _ = writeln!(w, "  - or instead `mark`: a mark number from the image (the area around that mark);");
    }
    let _ = writeln!(
        w,
        "  - `start`, `end`, `unit`: only the stretch of the part from `start` to `end` along its long axis, \
         measured from `from_end`; `unit` is `fraction` (of the part's length: 0 to 1, the default), \
         `percent`, `m`, `cm` or `mm`. Without `start` and `end` the entry is the whole part;"
    );
    let _ = writeln!(
        w,
        "  - `from_end`: the end `start` and `end` are measured from: `rear` (the default) or `front` (the \
         ends named in the part list), `min` or `max` (the end at the smaller or larger coordinate along the \
         part's axis), or the name of the neighbouring part that touches that end;"
    );
    let _ = writeln!(
        w,
        "  - `near` and `within`: only what lies within `within` of the part named by `near` (in `unit`; in \
         metres when `unit` is a fraction);"
    );
    let _ = writeln!(
        w,
        "  - `side`: `outer` or `inner` (the outside or inside of a wall), `top` or `bottom` (the upper or \
         lower half of the part)."
    );
    let _ = writeln!(w, "- `rules`: a list of rules, each with a `code`:");
    for (i, code) in RULE_CODES.iter().enumerate() {
        let end = if i + 1 == RULE_CODES.len() { "." } else { ";" };
        let _ = writeln!(w, "  - `{code}`{}{end}", rule_hint(code));
    }
    if json {
        let _ = writeln!(
            w,
            "\nEvery region entry has all of the members `part`, `mark`, `from_end`, `start`, `end`, `unit`, \
             `near`, `within`, `side`, and every rule `code`, `value`, `part`: set those you do not use to \
             `null`.\n"
        );
    } else {
        let _ = writeln!(w, "\nLeave out the members you do not use.\n");
    }
    let _ = writeln!(
        w,
        "The structured part is what the robot uses; the text fields say the same in words (and are used where \
         the structured part has nothing for a field).\n"
    );
}

fn rule_hint(code: &str) -> &'static str {
    match code {
        "approach_cone" => ": the hand comes from above, at most `value` degrees from straight down (default 60)",
        "no_approach_from_below" => ": the hand never comes from below",
        "centre_inside_body" => ": the point between the fingers lies inside the object's main body",
        "away_from_edges" => ": the fingers touch at least `value` metres away from edges and corners (default 0.005)",
        "contacts_not_on" => ": no finger touches the part named by `part`",
        "min_centre_height" => {
            ": the point between the fingers is at least `value` metres above the table (default 0.01)"
        }
        _ => "",
    }
}

fn lines_answer_section(w: &mut String) {
    let _ = writeln!(w, "## Answer format\n");
    let _ = writeln!(
        w,
        "Answer with exactly these five lines, each `key: value` on one line, followed by a fenced ```json block \
         holding one JSON object with `regions` and `rules`, and nothing else:\n"
    );
    let _ = writeln!(w, "````text");
    for f in FIELDS {
        let _ = writeln!(w, "{f}: <{}>", field_hint(f));
    }
    let _ = writeln!(w, "```json");
    let _ = writeln!(
        w,
        "{{\"regions\": {{\"preferred\": [...], \"forbidden\": [...], \"buffer\": [...]}}, \"rules\": [...]}}"
    );
    let _ = writeln!(w, "```");
    let _ = writeln!(w, "````\n");
    example_intro(w);
    let _ = writeln!(w, "````text");
    for (f, v) in FIELDS.iter().zip(example_text()) {
        let _ = writeln!(w, "{f}: {v}");
    }
    let _ = writeln!(w, "```json\n{}\n```", example_json(false, false));
    let _ = writeln!(w, "````");
}

fn json_answer_section(w: &mut String) {
    let _ = writeln!(w, "## Answer format\n");
    let _ = writeln!(
        w,
        "Answer with one JSON object and nothing else. It has the five text fields {} (strings; \
         `\"none\"` when a field does not apply) and the structured members `regions` and \
         `rules` described above.\n",
        FIELDS.iter().map(|f| format!("`{f}`")).collect::<Vec<_>>().join(", ")
    );
    let _ = writeln!(w, "The text fields:\n");
    for f in FIELDS {
        let _ = writeln!(w, "- `{f}`: {}", field_hint(f));
    }
    let _ = writeln!(w);
    example_intro(w);
    let _ = writeln!(w, "```json\n{}\n```", example_json(true, true));
}

fn example_intro(w: &mut String) {
    let _ = writeln!(
        w,
        "For instance, for a kitchen spatula with the parts `grip` (20 cm along x; its +x end touches `blade`; \
         front: its +x end) and `blade` (functional) and the task \"flip the pancake\", a good answer would be:\n"
    );
}

fn field_hint(f: &str) -> &'static str {
    match f {
        "preferred_grasp_region" => "where the fingers should close",
        "forbidden_grasp_region" => "where the fingers must never be",
        "optional_buffer_region" => "a margin between the two that is allowed but not wanted, or none",
        "geometric_rule" => "direction and position rules, separated by semicolons, or none",
        _ => "one or two sentences on why",
    }
}

fn example_text() -> [&'static str; 5] {
    [
        "middle-to-rear of `grip`",
        "`blade`; the 3 cm of `grip` next to `blade`",
        "the next 2 cm of `grip`",
        "approach from above; keep contacts off `blade`",
        "the blade has to slide under the pancake, so the fingers stay on the grip, away from the blade",
    ]
}

/// The worked example's structured block: preferred, forbidden, buffer, rules.
fn example_structured() -> ([Vec<RegionRef>; 3], Vec<RuleRef>) {
    let grip = |from: &str, start: f64, end: f64, unit: &str| RegionRef {
        part: Some("grip".into()),
        from_end: Some(from.into()),
        start: Some(start),
        end: Some(end),
        unit: Some(unit.into()),
        ..RegionRef::default()
    };
    (
        [
            vec![grip("rear", 0.0, 0.6, "fraction")],
            vec![RegionRef { part: Some("blade".into()), ..RegionRef::default() }, grip("blade", 0.0, 3.0, "cm")],
            vec![grip("blade", 3.0, 5.0, "cm")],
        ],
        vec![
            RuleRef { code: "approach_cone".into(), value: Some(45.0), part: None },
            RuleRef { code: "contacts_not_on".into(), value: None, part: Some("blade".into()) },
        ],
    )
}

/// The worked example as JSON: the structured block, with the five text fields when
/// `with_text`; `full` writes every member (`null` where unused), as a strict schema wants.
fn example_json(with_text: bool, full: bool) -> String {
    let (regions, rules) = example_structured();
    let mut s = String::from("{\n");
    if with_text {
        for (f, v) in FIELDS.iter().zip(example_text()) {
            let _ = writeln!(s, "  \"{f}\": {},", serde_json::Value::from(v));
        }
    }
    s.push_str("  \"regions\": {\n");
    for (i, (name, list)) in ["preferred", "forbidden", "buffer"].iter().zip(&regions).enumerate() {
        let entries: Vec<String> = list.iter().map(|r| format!("      {}", region_json(r, full))).collect();
        let _ = write!(s, "    \"{name}\": [\n{}\n    ]", entries.join(",\n"));
        s.push_str(if i < 2 { ",\n" } else { "\n" });
    }
    s.push_str("  },\n  \"rules\": [\n");
    let entries: Vec<String> = rules.iter().map(|r| format!("    {}", rule_json(r, full))).collect();
    let _ = write!(s, "{}\n  ]\n}}", entries.join(",\n"));
    s
}

/// `{"part": "grip", "from_end": "rear", …}` in the members' order; `null` members only when `full`.
fn object_json(members: &[(&str, serde_json::Value)], full: bool) -> String {
    let items: Vec<String> =
        members.iter().filter(|(_, v)| full || !v.is_null()).map(|(k, v)| format!("\"{k}\": {v}")).collect();
    format!("{{{}}}", items.join(", "))
}

fn region_json(r: &RegionRef, full: bool) -> String {
    use serde_json::Value;
    let s = |x: &Option<String>| x.as_deref().map_or(Value::Null, Value::from);
    let n = |x: Option<f64>| x.map_or(Value::Null, Value::from);
    object_json(
        &[
            ("part", s(&r.part)),
            ("mark", r.mark.map_or(Value::Null, Value::from)),
            ("from_end", s(&r.from_end)),
            ("start", n(r.start)),
            ("end", n(r.end)),
            ("unit", s(&r.unit)),
            ("near", s(&r.near)),
            ("within", n(r.within)),
            ("side", s(&r.side)),
        ],
        full,
    )
}

fn rule_json(r: &RuleRef, full: bool) -> String {
    use serde_json::Value;
    object_json(
        &[
            ("code", Value::from(r.code.as_str())),
            ("value", r.value.map_or(Value::Null, Value::from)),
            ("part", r.part.as_deref().map_or(Value::Null, Value::from)),
        ],
        full,
    )
}

/// "from above", "from below", "from the side" for a world approach direction.
pub fn approach_words(approach_world: Vec3) -> &'static str {
    let a = approach_world.normalize_or_zero();
    if a.z < -0.8 {
        "from above"
    } else if a.z < -0.3 {
        "from above, tilted"
    } else if a.z <= 0.3 {
        "from the side"
    } else {
        "from below"
    }
}

fn direction_words(v: Vec3) -> String {
    let axes = [(v.x, "x"), (v.y, "y"), (v.z, "z")];
    let (val, name) =
        axes.iter().copied().fold((0.0_f32, "z"), |b, (c, n)| if c.abs() > b.0.abs() { (c, n) } else { b });
    if val.abs() > 0.99 {
        format!("{}{name}", if val > 0.0 { "+" } else { "-" })
    } else {
        format!("({:.2}, {:.2}, {:.2})", v.x, v.y, v.z)
    }
}
