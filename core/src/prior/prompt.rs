//! The task-prior prompt: what the VLM is asked, in Markdown.
//!
//! [`build_prompt`] writes the request that goes with the Set-of-Mark image
//! ([`crate::som`]): the task, the object's parts (with their colours in the image and which of
//! them are functional), the numbered marks, the questions to think about, and the answer format
//! that [`super::parse_reply`] reads — the five `key: value` lines, or, with
//! [`PromptOptions::grounded_json`], one JSON object that also carries a `grounded` member in the
//! serde form of [`super::GroundedPrior`]. The VLM is asked to name regions only by the listed
//! part names, mark numbers and a fixed set of qualifiers ([`QUALIFIERS`]) so that grounding can
//! map the words back to geometry.
//!
//! The worked example in the prompt is about an object that is not the one in the image (a
//! kitchen spatula), so it does not suggest an answer.
//!
//! ```
//! use gtpfa::prior::{build_prompt, MarkTable, PromptOptions};
//! let task = gtpfa::assets::task("pull-cube-tool").unwrap();
//! let prompt = build_prompt(&task.spec.instruction, &task.target_object().model, &MarkTable::default(), &PromptOptions::default());
//! assert!(prompt.contains("`hook`") && prompt.contains("functional"));
//! for field in gtpfa::prior::FIELDS {
//!     assert!(prompt.contains(&format!("{field}:")), "the prompt asks for {field}");
//! }
//! ```

use std::fmt::Write as _;

use parry3d::bounding_volume::{Aabb, BoundingVolume};
use serde::{Deserialize, Serialize};

use super::{Along, FIELDS, GeometricRule, GroundedPrior, MarkTable, Region};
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
    /// Ask for one JSON object with the five fields and a `grounded` member
    /// ([`super::GroundedPrior`]) instead of five `key: value` lines.
    pub grounded_json: bool,
    /// Where the object stands (`world_from_object`), to describe the marks' approach directions
    /// in world words ("from above").
    pub world_from_object: Pose,
    /// List each part's extent in the object frame (useful for `along` intervals).
    pub part_extents: bool,
    /// The image also shows failing candidates (grey); say so.
    pub failing_drawn: bool,
    /// An image accompanies the prompt (otherwise the image section is left out).
    pub with_image: bool,
}

impl Default for PromptOptions {
    fn default() -> Self {
        Self {
            grounded_json: false,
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
    if options.grounded_json {
        json_answer_section(w, object, marks);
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
        let _ = writeln!(w, "Extent of each part in the object's own frame (metres, min to max):\n");
        for (k, name) in object.parts().iter().enumerate() {
            if let Some(b) = part_aabb(object, k) {
                let (lo, hi) = (b.mins, b.maxs);
                let _ = writeln!(
                    w,
                    "- `{name}`: x {:.3} to {:.3}, y {:.3} to {:.3}, z {:.3} to {:.3}",
                    lo.x, hi.x, lo.y, hi.y, lo.z, hi.z
                );
            }
        }
        let up = options.world_from_object.rotation.inverse() * Vec3::Z;
        let _ = writeln!(w, "\nIn that frame, straight up (away from the table) is {}.\n", direction_words(up));
    }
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
    let _ = writeln!(w, "- the part names {};", names.join(", "));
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

fn lines_answer_section(w: &mut String) {
    let _ = writeln!(w, "## Answer format\n");
    let _ = writeln!(w, "Answer with exactly these five lines, each `key: value` on one line, and nothing else:\n");
    let _ = writeln!(w, "```text");
    for f in FIELDS {
        let _ = writeln!(w, "{f}: <{}>", field_hint(f));
    }
    let _ = writeln!(w, "```\n");
    let _ = writeln!(
        w,
        "For instance, for a kitchen spatula with parts `grip` and `blade` and the task \"flip the pancake\", a good answer would be:\n"
    );
    let _ = writeln!(w, "```text");
    for (f, v) in FIELDS.iter().zip(example_text()) {
        let _ = writeln!(w, "{f}: {v}");
    }
    let _ = writeln!(w, "```");
}

fn json_answer_section(w: &mut String, object: &ObjectModel, marks: &MarkTable) {
    let _ = writeln!(w, "## Answer format\n");
    let _ = writeln!(
        w,
        "Answer with one JSON object and nothing else. It has the five text fields {} (strings; `\"none\"` \
         when a field does not apply) and a `grounded` member that states the same answer in machine-readable \
         form.\n",
        FIELDS.iter().map(|f| format!("`{f}`")).collect::<Vec<_>>().join(", ")
    );
    let _ = writeln!(w, "`grounded` has these members (all optional):\n");
    let _ = writeln!(w, "- `preferred`, `forbidden`, `buffer`: lists of regions (below);");
    let _ = writeln!(w, "- `buffer_margin`: metres around every forbidden region that count as buffer too;");
    let _ = writeln!(w, "- `rules`: list of geometric rules (below);");
    let _ = writeln!(w, "- `require_preferred`: `true` to discard grasps that touch no preferred region.\n");
    let _ = writeln!(w, "Leave out `marks`: we fill it in from the marks in the image.\n");
    let part = object.parts().first().map_or("part", String::as_str);
    let regions = [
        ("a whole part", Region::part(part)),
        (
            "an interval of a part along an object axis, as fractions of the part's extent (0 = its smallest coordinate on that axis, 1 = its largest)",
            Region::Part { part: part.into(), along: Some(Along { axis: Axis::X, from: 0.0, to: 0.5 }) },
        ),
        ("the area around a mark", Region::Mark { id: marks.marks.first().map_or(1, |m| m.id) }),
        ("a box in the object frame", Region::Box { centre: [0.0, 0.0, 0.0], half_extents: [0.02, 0.02, 0.02] }),
        ("a ball in the object frame", Region::Sphere { centre: [0.0, 0.0, 0.0], radius: 0.02 }),
        ("the half-space `normal · p <= offset`", Region::HalfSpace { normal: [0.0, 0.0, 1.0], offset: 0.0 }),
        ("any of several regions", Region::Union { of: vec![Region::Mark { id: 1 }, Region::Mark { id: 2 }] }),
        (
            "a region minus others",
            Region::Difference { base: Box::new(Region::part(part)), minus: vec![Region::Mark { id: 1 }] },
        ),
        ("a region grown by a margin (metres)", Region::Margin { around: Box::new(Region::part(part)), margin: 0.01 }),
    ];
    let _ = writeln!(w, "Regions (the `kind` member says which):\n");
    for (what, r) in &regions {
        let _ = writeln!(w, "- {what}: `{}`", serde_json::to_string(r).unwrap_or_default());
    }
    let rules = [
        (
            "approach direction within a cone around a world axis (default straight down)",
            GeometricRule::ApproachCone { axis: [0.0, 0.0, -1.0], max_angle_deg: 45.0 },
        ),
        (
            "no upward component in the approach (`max_up` 0 forbids any)",
            GeometricRule::NoApproachFromBelow { max_up: 0.0 },
        ),
        ("the middle of the grasp inside the object's main body", GeometricRule::CentreInsideBody),
        (
            "contacts at least this far from box edges and corners (metres)",
            GeometricRule::AwayFromEdges { min_distance: 0.005 },
        ),
        ("no contact on a part", GeometricRule::ContactsNotOn { part: part.into() }),
        ("grasp centre at least this high above the table (metres)", GeometricRule::MinCentreHeight { height: 0.01 }),
    ];
    let _ = writeln!(w, "\nRules (the `rule` member says which):\n");
    for (what, r) in &rules {
        let _ = writeln!(w, "- {what}: `{}`", serde_json::to_string(r).unwrap_or_default());
    }
    let _ = writeln!(
        w,
        "\nFor instance, for a kitchen spatula with parts `grip` and `blade` and the task \"flip the pancake\", a good answer would be:\n"
    );
    let _ = writeln!(w, "```json\n{}\n```", example_json());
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
        "`blade`; front half of `grip` next to `blade`",
        "middle of `grip`",
        "approach from above; no approach from below",
        "the blade has to slide under the pancake, so the fingers stay on the grip, away from the blade",
    ]
}

/// The worked example as the JSON answer: the five fields and a valid [`GroundedPrior`].
fn example_json() -> String {
    let grounded = GroundedPrior {
        preferred: vec![Region::part_along("grip", Axis::X, 0.0, 0.6)],
        forbidden: vec![Region::part("blade")],
        buffer: vec![Region::part_along("grip", Axis::X, 0.6, 1.0)],
        buffer_margin: 0.01,
        rules: vec![
            GeometricRule::NoApproachFromBelow { max_up: 0.0 },
            GeometricRule::ContactsNotOn { part: "blade".into() },
        ],
        require_preferred: false,
        marks: Default::default(),
    };
    let mut map = serde_json::Map::new();
    for (f, v) in FIELDS.iter().zip(example_text()) {
        map.insert((*f).into(), serde_json::Value::String(v.into()));
    }
    let mut g = serde_json::to_value(&grounded).unwrap_or_default();
    if let Some(o) = g.as_object_mut() {
        o.remove("marks");
    }
    map.insert("grounded".into(), g);
    serde_json::to_string_pretty(&serde_json::Value::Object(map)).unwrap_or_default()
}

/// The bounding box of part `k` in the object frame.
pub fn part_aabb(object: &ObjectModel, k: usize) -> Option<Aabb> {
    object.pieces.iter().filter(|p| p.part == k).map(|p| p.aabb).reduce(|a, b| a.merged(&b))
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
