//! Grasp candidates as JSON.
//!
//! # Format `gtpfa.grasps`, version 1
//!
//! ```json
//! {"format": "gtpfa.grasps", "version": 1, "frame": "object", "grasps": [
//!   {"pose": {"rotation": [0.0, 0.0, 0.0, 1.0], "translation": [0.0, 0.0, 0.1]},
//!    "width": 0.06, "depth": 0.02, "height": 0.02, "score": 0.9, "object_id": -1}
//! ]}
//! ```
//!
//! - `format` must be `"gtpfa.grasps"` and `version` must be `1`; files from a newer version are
//!   refused rather than half-read.
//! - `frame` is the parent frame of every pose: `"object"` (the target object's frame) or
//!   `"world"`.
//! - each grasp is a [`Grasp`] in the internal grasp frame (see [`crate::grasp`]: z approach,
//!   y closing, origin between the pads): `pose.rotation` is a unit quaternion `[x, y, z, w]`,
//!   `pose.translation` the grasp centre in metres. `width` and `pose` are required; `depth` and
//!   `height` default to 0.02 m, `score` to 0 and `object_id` to -1. Unknown keys are errors, so
//!   a misspelt optional field is not silently replaced by its default.
//!
//! The grasp objects are the same as [`Grasp`]'s own serde form, except that the pose's
//! `padding` member (an artefact of the maths library's memory layout) is neither written nor
//! required (it is accepted and ignored when present).
//!
//! Reading also accepts a bare JSON array of grasps; its frame is then unknown (`None`). Every
//! grasp is checked with [`Grasp::validate`]; errors name the row (the zero-based index in
//! `grasps`) and the field.

use serde_json::{Map, Value};

use crate::error::{Error, Location, Result};
use crate::grasp::Grasp;
use crate::math::{Pose, Quat, Vec3};

/// The `format` value of a grasp list file.
pub const GRASPS_FORMAT: &str = "gtpfa.grasps";

/// The newest (and only) version of the `gtpfa.grasps` format.
pub const GRASPS_VERSION: u64 = 1;

const FORMAT: &str = "JSON";

/// The parent frame of the poses in a grasp list.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GraspFrame {
    /// Poses are `object_from_grasp`, in the target object's frame.
    Object,
    /// Poses are `world_from_grasp`.
    World,
}

impl GraspFrame {
    /// The name used in files: `object` or `world`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Object => "object",
            Self::World => "world",
        }
    }
}

/// Grasps read from JSON, with the frame their poses are in.
#[derive(Clone, Debug, PartialEq)]
pub struct GraspList {
    /// The parent frame of the poses; `None` when the input was a bare array.
    pub frame: Option<GraspFrame>,
    /// The grasps, in file order.
    pub grasps: Vec<Grasp>,
}

/// Reads a `gtpfa.grasps` document (see the [module docs](self)) or a bare array of grasps.
///
/// ```
/// use gtpfa::io::{read_grasps_json, GraspFrame};
/// let doc = r#"{"format": "gtpfa.grasps", "version": 1, "frame": "object", "grasps": [
///   {"pose": {"rotation": [0, 0, 0, 1], "translation": [0, 0, 0.1]}, "width": 0.05}
/// ]}"#;
/// let list = read_grasps_json(doc).unwrap();
/// assert_eq!(list.frame, Some(GraspFrame::Object));
/// assert_eq!(list.grasps[0].width, 0.05);
/// assert_eq!(list.grasps[0].depth, 0.02); // default
///
/// // Errors name the row and the field:
/// let bad = r#"[{"pose": {"rotation": [0, 0, 0, 1], "translation": [0, 0, 0]}, "width": -1}]"#;
/// let err = read_grasps_json(bad).unwrap_err();
/// assert!(err.to_string().starts_with("row 0, field `width`"), "{err}");
/// ```
pub fn read_grasps_json(s: &str) -> Result<GraspList> {
    let root: Value = serde_json::from_str(super::strip_bom(s)).map_err(|e| Error::parse(FORMAT, e))?;
    let (frame, items) = match root {
        Value::Array(items) => (None, items),
        Value::Object(mut map) => {
            let frame = read_header(&mut map)?;
            let items = match map.remove("grasps") {
                Some(Value::Array(items)) => items,
                Some(other) => {
                    return Err(Error::parse(FORMAT, format!("`grasps` must be an array, found {}", kind(&other))));
                }
                None => return Err(Error::parse(FORMAT, "the document has no `grasps` array")),
            };
            if let Some(key) = map.keys().next() {
                return Err(Error::parse(
                    FORMAT,
                    format!("unknown top-level key `{key}` (expected format, version, frame, grasps)"),
                ));
            }
            (Some(frame), items)
        }
        other => {
            return Err(Error::parse(
                FORMAT,
                format!("expected a `{GRASPS_FORMAT}` object or an array of grasps, found {}", kind(&other)),
            ));
        }
    };
    let grasps = items.into_iter().enumerate().map(|(row, v)| grasp_from_value(row, v)).collect::<Result<Vec<_>>>()?;
    Ok(GraspList { frame, grasps })
}

/// Writes grasps as a `gtpfa.grasps` version 1 document, one grasp per line.
///
/// Writing never fails. Non-finite values (which [`Grasp::validate`] rejects) are written as
/// `null`, so such a document does not read back.
///
/// ```
/// use gtpfa::io::{read_grasps_json, write_grasps_json, GraspFrame};
/// use gtpfa::grasp::Grasp;
/// use gtpfa::math::{Pose, Vec3};
/// let g = Grasp::new(Pose::from_translation(Vec3::new(0.0, 0.0, 0.1)), 0.06);
/// let text = write_grasps_json(&[g], GraspFrame::World);
/// let back = read_grasps_json(&text).unwrap();
/// assert_eq!(back.frame, Some(GraspFrame::World));
/// assert_eq!(back.grasps, vec![g]);
/// ```
pub fn write_grasps_json(grasps: &[Grasp], frame: GraspFrame) -> String {
    let mut out = format!(
        "{{\"format\": \"{GRASPS_FORMAT}\", \"version\": {GRASPS_VERSION}, \"frame\": \"{}\", \
         \"grasps\": [",
        frame.as_str()
    );
    for (i, g) in grasps.iter().enumerate() {
        out.push_str(if i == 0 { "\n  " } else { ",\n  " });
        out.push_str(&grasp_to_json(g));
    }
    if !grasps.is_empty() {
        out.push('\n');
    }
    out.push_str("]}\n");
    out
}

/// A JSON number that prints as the shortest decimal that reads back as exactly `x` (`0.1`, not
/// `0.10000000149011612`). NaN and infinities become `null`: JSON has no such numbers.
fn num(x: f32) -> Value {
    x.to_string().parse::<f64>().ok().and_then(serde_json::Number::from_f64).map_or(Value::Null, Value::Number)
}

/// The written form of a grasp; a struct rather than a map so the keys keep this order.
#[derive(serde::Serialize)]
struct GraspOut {
    pose: PoseOut,
    width: Value,
    depth: Value,
    height: Value,
    score: Value,
    object_id: i32,
}

#[derive(serde::Serialize)]
struct PoseOut {
    rotation: [Value; 4],
    translation: [Value; 3],
}

fn grasp_to_json(g: &Grasp) -> String {
    let q = g.pose.rotation;
    let t = g.pose.translation;
    let out = GraspOut {
        pose: PoseOut {
            rotation: [num(q.x), num(q.y), num(q.z), num(q.w)],
            translation: [num(t.x), num(t.y), num(t.z)],
        },
        width: num(g.width),
        depth: num(g.depth),
        height: num(g.height),
        score: num(g.score),
        object_id: g.object_id,
    };
    // Serialising plain numbers, nulls and an integer into a string cannot fail.
    serde_json::to_string(&out).unwrap_or_default()
}

/// Checks `format` and `version` and returns `frame`, removing the three keys from `map`.
fn read_header(map: &mut Map<String, Value>) -> Result<GraspFrame> {
    match map.remove("format") {
        Some(Value::String(f)) if f == GRASPS_FORMAT => {}
        Some(Value::String(f)) => {
            return Err(Error::parse(FORMAT, format!("`format` is \"{f}\", expected \"{GRASPS_FORMAT}\"")));
        }
        Some(other) => {
            return Err(Error::parse(
                FORMAT,
                format!("`format` must be the string \"{GRASPS_FORMAT}\", found {}", kind(&other)),
            ));
        }
        None => {
            return Err(Error::parse(
                FORMAT,
                format!("the object has no `format` key (expected \"format\": \"{GRASPS_FORMAT}\")"),
            ));
        }
    }
    match map.remove("version") {
        Some(Value::Number(n)) if n.as_u64() == Some(GRASPS_VERSION) => {}
        Some(Value::Number(n)) if n.as_u64().is_some_and(|v| v > GRASPS_VERSION) => {
            return Err(Error::parse(
                FORMAT,
                format!(
                    "`{GRASPS_FORMAT}` version {n} is newer than this build reads \
                     (version {GRASPS_VERSION})"
                ),
            ));
        }
        Some(v) => {
            return Err(Error::parse(FORMAT, format!("`version` must be {GRASPS_VERSION}, found {v}")));
        }
        None => return Err(Error::parse(FORMAT, "the document has no `version`")),
    }
    match map.remove("frame") {
        Some(Value::String(f)) if f == "object" => Ok(GraspFrame::Object),
        Some(Value::String(f)) if f == "world" => Ok(GraspFrame::World),
        Some(v) => Err(Error::parse(FORMAT, format!("`frame` must be \"object\" or \"world\", found {v}"))),
        None => Err(Error::parse(FORMAT, "the document has no `frame` (\"object\" or \"world\")")),
    }
}

fn kind(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    }
}

/// A JSON number as a finite `f32`.
fn f32_field(row: usize, field: &str, v: &Value) -> Result<f32> {
    let x = v.as_f64().ok_or_else(|| {
        Error::invalid(Location::field(row, field), format!("{field} must be a number, found {}", kind(v)))
    })?;
    if !x.is_finite() || x.abs() > f64::from(f32::MAX) {
        return Err(Error::invalid(
            Location::field(row, field),
            format!("{field} = {x:e} is outside the float32 range"),
        ));
    }
    Ok(x as f32)
}

fn array_field<const N: usize>(row: usize, field: &str, v: &Value) -> Result<[f32; N]> {
    let items = match v {
        Value::Array(items) if items.len() == N => items,
        Value::Array(items) => {
            return Err(Error::invalid(
                Location::field(row, field),
                format!("{field} must have {N} numbers, found {}", items.len()),
            ));
        }
        other => {
            return Err(Error::invalid(
                Location::field(row, field),
                format!("{field} must be an array of {N} numbers, found {}", kind(other)),
            ));
        }
    };
    let mut out = [0.0; N];
    for (slot, item) in out.iter_mut().zip(items) {
        *slot = f32_field(row, field, item)?;
    }
    Ok(out)
}

fn grasp_from_value(row: usize, v: Value) -> Result<Grasp> {
    let Value::Object(map) = v else {
        return Err(Error::invalid(Location::row(row), format!("a grasp must be an object, found {}", kind(&v))));
    };
    let mut pose = None;
    let mut width = None;
    let mut g = Grasp::new(Pose::IDENTITY, 0.0);
    for (key, value) in &map {
        match key.as_str() {
            "pose" => pose = Some(pose_from_value(row, value)?),
            "width" => width = Some(f32_field(row, "width", value)?),
            "depth" => g.depth = f32_field(row, "depth", value)?,
            "height" => g.height = f32_field(row, "height", value)?,
            "score" => g.score = f32_field(row, "score", value)?,
            "object_id" => {
                g.object_id = value.as_i64().and_then(|id| i32::try_from(id).ok()).ok_or_else(|| {
                    Error::invalid(
                        Location::field(row, "object_id"),
                        format!("object_id must be a 32-bit integer, found {value}"),
                    )
                })?;
            }
            other => {
                return Err(Error::invalid(
                    Location::field(row, other),
                    format!(
                        "unknown grasp field `{other}` (expected pose, width, depth, height, \
                         score, object_id)"
                    ),
                ));
            }
        }
    }
    g.pose = pose.ok_or_else(|| Error::invalid(Location::field(row, "pose"), "the grasp has no `pose`"))?;
    g.width = width.ok_or_else(|| Error::invalid(Location::field(row, "width"), "the grasp has no `width`"))?;
    g.validate(row)?;
    Ok(g)
}

fn pose_from_value(row: usize, v: &Value) -> Result<Pose> {
    let Value::Object(map) = v else {
        return Err(Error::invalid(
            Location::field(row, "pose"),
            format!("pose must be an object with rotation and translation, found {}", kind(v)),
        ));
    };
    let mut rotation = None;
    let mut translation = None;
    for (key, value) in map {
        match key.as_str() {
            "rotation" => rotation = Some(array_field::<4>(row, "rotation", value)?),
            "translation" => translation = Some(array_field::<3>(row, "translation", value)?),
            // Written by `Grasp`'s own serde form; carries no information.
            "padding" => {}
            other => {
                return Err(Error::invalid(
                    Location::field(row, "pose"),
                    format!("unknown pose field `{other}` (expected rotation, translation)"),
                ));
            }
        }
    }
    let [x, y, z, w] = rotation
        .ok_or_else(|| Error::invalid(Location::field(row, "rotation"), "the pose has no `rotation` quaternion"))?;
    let [tx, ty, tz] = translation
        .ok_or_else(|| Error::invalid(Location::field(row, "translation"), "the pose has no `translation`"))?;
    Ok(Pose::from_parts(Vec3::new(tx, ty, tz), Quat::from_xyzw(x, y, z, w)))
}
