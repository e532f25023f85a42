//! Set-of-Mark candidates: a few well-spread grasps, numbered, that the VLM can refer to.
//!
//! A Set-of-Mark (SoM) prompt shows the VLM an image in which some candidates carry a number in a
//! circle. The VLM may then answer "prefer mark 3, avoid marks 7 and 9" instead of describing a
//! region in words. [`choose_marks`] picks those candidates and [`MarkTable`] records what each
//! number stands for.
//!
//! # What a mark means
//!
//! Mark `k` stands for **the region of the object near mark `k`'s grasp**: the ball
//! ([`Region::Sphere`]) centred on that candidate's grasp centre (object frame) whose radius is
//! half the distance to the nearest other mark's centre, clamped to
//! [`MarkOptions::min_radius`]..=[`MarkOptions::max_radius`]. Neighbouring balls therefore touch
//! but do not overlap (unless the clamp forces it), so "mark 3" selects the grasps around mark 3
//! and not those around its neighbours. A lone mark gets `max_radius`. The grounding step maps
//! `Region::Mark { id }` to this ball through [`GroundedPrior::marks`](super::GroundedPrior).
//!
//! # Choice
//!
//! Farthest-point sampling over the grasp centres of the eligible candidates (by default those
//! whose geometry report passes): the first mark is drawn from the eligible candidates by the
//! seed, each next one is the candidate whose centre is farthest from every mark chosen so far
//! (ties go to the lower candidate index), until `count` marks are chosen or every remaining
//! candidate is within [`MarkOptions::min_separation`] of a mark. Marks are numbered 1, 2, … in the order they were
//! chosen. The result depends only on the inputs and the seed.
//!
//! # The mark file (`marks.json`)
//!
//! `gtpfa prompt` writes the table next to the image as JSON ([`MarkFile`]); `gtpfa filter` reads
//! it back to resolve mark ids in a reply:
//!
//! ```json
//! {
//!   "format": "gtpfa.marks",
//!   "version": 1,
//!   "object": "l_tool",
//!   "frame": "object",
//!   "marks": [
//!     { "id": 1, "candidate": 17, "centre": [0.05, 0.0, 0.025], "approach": [0.0, 0.0, -1.0],
//!       "width": 0.06, "radius": 0.021, "part": "handle" }
//!   ],
//!   "regions": { "1": { "kind": "sphere", "centre": [0.05, 0.0, 0.025], "radius": 0.021 } }
//! }
//! ```
//!
//! - `marks[].candidate` is the zero-based row of the candidate in the candidate list the marks
//!   were chosen from; `centre` (grasp centre) and `approach` (unit vector) are in the object
//!   frame, metres; `part` is the part nearest to the centre.
//! - `regions` is exactly [`GroundedPrior::marks`](super::GroundedPrior): id → [`Region`] in the
//!   serde form of `region.rs`, ready to be copied into a grounded prior.
//! - `camera` (optional) is the Set-of-Mark image's camera ([`Camera`], in the serde form of [`crate::camera`]), so that mark
//!   pixels can be recomputed; `task` (optional) is the task name.
//!
//! ```
//! use gtpfa::{assets, check::{check_grasps, CheckConfig}, gripper::Gripper, sampler::AntipodalSampler};
//! use gtpfa::prior::{choose_marks, MarkOptions, Region};
//! let task = assets::task("pull-cube-tool").unwrap();
//! let gripper = Gripper::panda();
//! let object = &task.target_object().model;
//! let grasps = AntipodalSampler::new(object, &gripper).sample(1000, 0);
//! let reports = check_grasps(&task.scene, task.target, &gripper, &grasps, &CheckConfig::default());
//! let table = choose_marks(object, &grasps, Some(&reports), &MarkOptions::default()).unwrap();
//! assert!((1..=12).contains(&table.marks.len()));
//! assert_eq!(table.marks[0].id, 1);
//! let first = &table.marks[0];
//! assert!(reports[first.candidate].pass, "marks are drawn from passing candidates");
//! match &table.regions()[&1] {
//!     Region::Sphere { centre, .. } => assert_eq!(*centre, grasps[first.candidate].centre().to_array()),
//!     other => panic!("mark 1 should be a sphere, got {other:?}"),
//! }
//! ```

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::Region;
use crate::camera::Camera;
use crate::check::GraspReport;
use crate::error::{Error, Location, Result};
use crate::grasp::Grasp;
use crate::math::Vec3;
use crate::object::ObjectModel;

/// How marks are chosen.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MarkOptions {
    /// Largest number of marks (fewer when fewer candidates are eligible).
    pub count: usize,
    /// Use only candidates whose geometry report passes (when reports are given).
    pub only_passing: bool,
    /// Seed of the first pick.
    pub seed: u64,
    /// Smallest region radius, metres.
    pub min_radius: f32,
    /// Largest region radius, metres (also the radius of a lone mark).
    pub max_radius: f32,
    /// Stop adding marks once every remaining candidate is closer than this to a mark, metres
    /// (so that labels do not pile up on near-duplicate grasps); 0 keeps going.
    pub min_separation: f32,
}

impl Default for MarkOptions {
    fn default() -> Self {
        Self { count: 12, only_passing: true, seed: 0, min_radius: 0.005, max_radius: 0.05, min_separation: 0.012 }
    }
}

/// One numbered candidate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mark {
    /// The number shown in the image, 1-based.
    pub id: u32,
    /// Zero-based index of the candidate in the list the marks were chosen from.
    pub candidate: usize,
    /// Grasp centre, object frame, metres.
    pub centre: [f32; 3],
    /// Unit approach direction, object frame.
    pub approach: [f32; 3],
    /// Opening width of the candidate, metres.
    pub width: f32,
    /// Radius of the region the mark stands for, metres.
    pub radius: f32,
    /// The part nearest to the grasp centre.
    pub part: String,
}

impl Mark {
    /// The region this mark stands for: a ball around the grasp centre.
    pub fn region(&self) -> Region {
        Region::Sphere { centre: self.centre, radius: self.radius }
    }
}

/// The chosen marks, in id order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MarkTable {
    /// Marks with ids 1..=len, in that order.
    pub marks: Vec<Mark>,
}

impl MarkTable {
    /// Mark id → region, the form [`GroundedPrior::marks`](super::GroundedPrior) takes.
    pub fn regions(&self) -> BTreeMap<u32, Region> {
        self.marks.iter().map(|m| (m.id, m.region())).collect()
    }

    /// Mark id → candidate index.
    pub fn candidates(&self) -> BTreeMap<u32, usize> {
        self.marks.iter().map(|m| (m.id, m.candidate)).collect()
    }

    /// The mark with this id, or an error listing the ids that exist.
    pub fn get(&self, id: u32) -> Result<&Mark> {
        self.marks
            .iter()
            .find(|m| m.id == id)
            .ok_or_else(|| Error::unknown("mark", &id.to_string(), self.marks.iter().map(|m| m.id.to_string())))
    }

    /// The mark drawn on candidate `candidate`, if any.
    pub fn mark_of(&self, candidate: usize) -> Option<&Mark> {
        self.marks.iter().find(|m| m.candidate == candidate)
    }
}

/// Picks up to `options.count` well-spread candidates and numbers them (see the module docs).
///
/// `grasps` are in the object frame. `reports`, when given, must be the geometry reports of the
/// same candidates in the same order; with [`MarkOptions::only_passing`] only passing candidates
/// are eligible. No eligible candidate gives an empty table, not an error.
///
/// # Errors
/// When `reports` has a different length from `grasps`, a grasp centre is not finite, or the
/// radius range is not `0 < min_radius <= max_radius`.
pub fn choose_marks(
    object: &ObjectModel,
    grasps: &[Grasp],
    reports: Option<&[GraspReport]>,
    options: &MarkOptions,
) -> Result<MarkTable> {
    let field = |f: &str| Location { row: None, field: Some(f.into()) };
    if !(options.min_radius.is_finite() && options.min_radius > 0.0 && options.max_radius >= options.min_radius) {
        return Err(Error::invalid(
            field("min_radius"),
            format!(
                "mark radii must satisfy 0 < min_radius <= max_radius (got {} and {})",
                options.min_radius, options.max_radius
            ),
        ));
    }
    if let Some(r) = reports
        && r.len() != grasps.len()
    {
        return Err(Error::invalid(
            field("reports"),
            format!("{} geometry reports for {} candidates; they must match one to one", r.len(), grasps.len()),
        ));
    }
    if let Some(i) = grasps.iter().position(|g| !g.centre().is_finite()) {
        return Err(Error::invalid(Location::field(i, "translation"), "grasp centre is not finite"));
    }
    let eligible: Vec<usize> =
        (0..grasps.len()).filter(|&i| !options.only_passing || reports.is_none_or(|r| r[i].pass)).collect();
    if !(options.min_separation.is_finite() && options.min_separation >= 0.0) {
        return Err(Error::invalid(
            field("min_separation"),
            format!("min_separation must be >= 0 (got {})", options.min_separation),
        ));
    }
    let chosen =
        farthest_points(&eligible, |i| grasps[i].centre(), options.count, options.seed, options.min_separation);
    let centres: Vec<Vec3> = chosen.iter().map(|&i| grasps[i].centre()).collect();
    let mut marks = Vec::with_capacity(chosen.len());
    for (k, &i) in chosen.iter().enumerate() {
        let g = &grasps[i];
        let nearest = centres
            .iter()
            .enumerate()
            .filter(|(j, _)| *j != k)
            .map(|(_, c)| c.distance(centres[k]))
            .fold(f32::INFINITY, f32::min);
        let radius = if nearest.is_finite() {
            (nearest * 0.5).clamp(options.min_radius, options.max_radius)
        } else {
            options.max_radius
        };
        let (part, _) = object.nearest_part(g.centre());
        marks.push(Mark {
            id: u32::try_from(k + 1).unwrap_or(u32::MAX),
            candidate: i,
            centre: g.centre().to_array(),
            approach: g.approach().normalize_or_zero().to_array(),
            width: g.width,
            radius,
            part: object.part_name(part).to_owned(),
        });
    }
    Ok(MarkTable { marks })
}

/// Farthest-point sampling of up to `count` items of `pool` by their positions.
fn farthest_points(pool: &[usize], pos: impl Fn(usize) -> Vec3, count: usize, seed: u64, min_sep: f32) -> Vec<usize> {
    if pool.is_empty() || count == 0 {
        return vec![];
    }
    let n = pool.len();
    let first = usize::try_from(splitmix64(seed) % n as u64).unwrap_or(0);
    let mut chosen = vec![pool[first]];
    let mut dist: Vec<f32> = pool.iter().map(|&i| pos(i).distance_squared(pos(pool[first]))).collect();
    while chosen.len() < count.min(n) {
        // The farthest remaining point; strict `>` keeps the lowest index on ties.
        let mut best: Option<usize> = None;
        for k in 0..n {
            if dist[k] > 0.0 && best.is_none_or(|b| dist[k] > dist[b]) {
                best = Some(k);
            }
        }
        // Only coincident centres are left: take the unchosen ones in order.
        let k = match best {
            Some(k) if dist[k] < min_sep * min_sep => break,
            Some(k) => k,
            None if min_sep > 0.0 => break,
            None => match (0..n).find(|&k| !chosen.contains(&pool[k])) {
                Some(k) => k,
                None => break,
            },
        };
        chosen.push(pool[k]);
        let p = pos(pool[k]);
        for (j, d) in dist.iter_mut().enumerate() {
            *d = d.min(pos(pool[j]).distance_squared(p));
        }
        dist[k] = 0.0;
    }
    chosen
}

/// SplitMix64: a tiny, portable hash for the seeded first pick.
fn splitmix64(seed: u64) -> u64 {
    let mut z = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The mark file (`marks.json`), see the module docs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MarkFile {
    /// Always `gtpfa.marks`.
    pub format: String,
    /// Format version, 1.
    pub version: u32,
    /// Task name, when the marks were chosen for a task.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub task: Option<String>,
    /// Object name.
    pub object: String,
    /// Frame of every coordinate: always `object`.
    pub frame: String,
    /// The marks.
    pub marks: Vec<Mark>,
    /// Mark id → region ([`GroundedPrior::marks`](super::GroundedPrior)).
    pub regions: BTreeMap<u32, Region>,
    /// The Set-of-Mark image's camera, when an image was rendered.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera: Option<Camera>,
}

/// The `format` value of a mark file.
pub const MARK_FILE_FORMAT: &str = "gtpfa.marks";

impl MarkFile {
    /// A mark file for a table.
    pub fn new(object: &str, task: Option<&str>, table: &MarkTable, camera: Option<Camera>) -> Self {
        Self {
            format: MARK_FILE_FORMAT.into(),
            version: 1,
            task: task.map(str::to_owned),
            object: object.into(),
            frame: "object".into(),
            marks: table.marks.clone(),
            regions: table.regions(),
            camera,
        }
    }

    /// The table back from the file.
    pub fn table(&self) -> MarkTable {
        MarkTable { marks: self.marks.clone() }
    }

    /// Pretty JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// Parses and validates a mark file: the format tag, version 1, ids 1.. unique, finite
    /// centres, positive radii, and a `regions` entry for every mark.
    ///
    /// ```
    /// let e = gtpfa::prior::MarkFile::from_json_str(r#"{"format": "other"}"#).unwrap_err();
    /// assert!(e.to_string().contains("JSON"));
    /// ```
    pub fn from_json_str(s: &str) -> Result<Self> {
        let f: Self = serde_json::from_str(crate::io::strip_bom(s))
            .map_err(|e| Error::parse("JSON", format!("mark file: {e}")))?;
        let field = |name: &str| Location { row: None, field: Some(name.into()) };
        if f.format != MARK_FILE_FORMAT {
            return Err(Error::invalid(
                field("format"),
                format!("not a mark file: format is `{}`, expected `{MARK_FILE_FORMAT}`", f.format),
            ));
        }
        if f.version != 1 {
            return Err(Error::invalid(
                field("version"),
                format!("mark file version {} (this build reads 1)", f.version),
            ));
        }
        let mut seen = std::collections::BTreeSet::new();
        for (row, m) in f.marks.iter().enumerate() {
            if m.id == 0 || !seen.insert(m.id) {
                return Err(Error::invalid(Location::field(row, "id"), format!("mark id {} is 0 or repeated", m.id)));
            }
            if m.centre.iter().chain(&m.approach).any(|v| !v.is_finite()) {
                return Err(Error::invalid(Location::field(row, "centre"), "mark has a NaN or infinite coordinate"));
            }
            if !(m.radius.is_finite() && m.radius > 0.0) {
                return Err(Error::invalid(
                    Location::field(row, "radius"),
                    format!("radius must be > 0 (got {})", m.radius),
                ));
            }
            if !f.regions.contains_key(&m.id) {
                return Err(Error::invalid(field("regions"), format!("mark {} has no entry in `regions`", m.id)));
            }
        }
        Ok(f)
    }
}
