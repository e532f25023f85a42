//! Part geometry in the words grounding and prompts use: each part's extent, its long axis, which
//! end touches which neighbouring part, which way is its "front", and its convex hull (for the
//! outer and inner sides of a wall).
//!
//! ```
//! use gtpfa::prior::PartFrames;
//! let tool = gtpfa::assets::object("l_tool").unwrap();
//! let frames = PartFrames::new(&tool);
//! let handle = frames.get("handle").unwrap();
//! assert_eq!(handle.axis, gtpfa::object::Axis::X);
//! assert!((handle.length() - 0.15).abs() < 1e-6);
//! // The handle's +x end touches the hook root.
//! assert_eq!(handle.end_touching(tool.part_index("hook_root").unwrap()), Some(gtpfa::prior::End::Max));
//! ```

use parry3d::bounding_volume::{Aabb, BoundingVolume};

use super::region::Along;
use crate::math::Vec3;
use crate::object::{Axis, ObjectModel};

/// One end of a part along its axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum End {
    /// The end at the part's smallest coordinate.
    Min,
    /// The end at the part's largest coordinate.
    Max,
}

impl End {
    /// The other end.
    pub fn opposite(self) -> Self {
        match self {
            Self::Min => Self::Max,
            Self::Max => Self::Min,
        }
    }
}

/// How far apart two parts' bounding boxes may be and still touch, metres.
const TOUCH: f32 = 1e-3;

/// A part's geometry.
#[derive(Clone, Debug)]
pub struct PartFrame {
    /// Part index.
    pub index: usize,
    /// Part name.
    pub name: String,
    /// Bounding box in the object frame.
    pub aabb: Aabb,
    /// The longest axis of the bounding box.
    pub axis: Axis,
    /// Parts touching the `Min` end, the `Max` end, and elsewhere.
    pub at_min: Vec<usize>,
    /// See `at_min`.
    pub at_max: Vec<usize>,
    /// See `at_min`.
    pub beside: Vec<usize>,
    /// The end that is the part's "front": towards the object's functional parts, or, for a
    /// functional part (or an object without any), away from the object's centre.
    pub front: End,
}

impl PartFrame {
    /// `(lo, hi)` of the part along `axis`.
    pub fn range(&self, axis: Axis) -> (f32, f32) {
        let k = axis_index(axis);
        (self.aabb.mins[k], self.aabb.maxs[k])
    }

    /// Length along the part's own axis, metres.
    pub fn length(&self) -> f32 {
        let (lo, hi) = self.range(self.axis);
        hi - lo
    }

    /// The end of this part that part `other` touches (`None`: it touches elsewhere or not at all).
    pub fn end_touching(&self, other: usize) -> Option<End> {
        if self.at_min.contains(&other) {
            Some(End::Min)
        } else if self.at_max.contains(&other) {
            Some(End::Max)
        } else {
            None
        }
    }

    /// Whether `other` touches this part anywhere.
    pub fn touches(&self, other: usize) -> bool {
        self.at_min.contains(&other) || self.at_max.contains(&other) || self.beside.contains(&other)
    }

    /// The interval from `d0` to `d1` metres away from `end` along the part's axis, as fractions
    /// (clamped to the part; the second value says whether clamping was needed).
    pub fn metres_from_end(&self, end: End, d0: f32, d1: f32) -> (Along, bool) {
        let len = self.length().max(1e-9);
        self.fraction_from_end(end, d0 / len, d1 / len)
    }

    /// The interval from fraction `f0` to `f1` of the part's length, counted from `end`
    /// (clamped to [0, 1]; the second value says whether clamping was needed).
    pub fn fraction_from_end(&self, end: End, f0: f32, f1: f32) -> (Along, bool) {
        let (a, b) = (f0.min(f1), f0.max(f1));
        let clamped = a < -1e-6 || b > 1.0 + 1e-6;
        let (a, b) = (a.clamp(0.0, 1.0), b.clamp(0.0, 1.0));
        let (from, to) = match end {
            End::Min => (a, b),
            End::Max => (1.0 - b, 1.0 - a),
        };
        (Along { axis: self.axis, from, to }, clamped)
    }
}

/// The frames of all parts of an object.
#[derive(Clone, Debug)]
pub struct PartFrames {
    /// One per part, in part order (a part without pieces is left out).
    pub parts: Vec<PartFrame>,
    /// The object's bounding box.
    pub object_aabb: Aabb,
}

impl PartFrames {
    /// Measures the parts of `object`.
    pub fn new(object: &ObjectModel) -> Self {
        let n = object.parts().len();
        let boxes: Vec<Option<Aabb>> = (0..n).map(|k| part_aabb(object, k)).collect();
        let functional: Vec<usize> = (0..n).filter(|&k| object.is_functional_index(k)).collect();
        let centre = object.aabb.center();
        let mut parts = Vec::new();
        for k in 0..n {
            let Some(aabb) = boxes[k] else { continue };
            let axis = connection_axis(object, k, &aabb, &boxes).unwrap_or_else(|| longest_axis(&aabb));
            let ai = axis_index(axis);
            let (lo, hi) = (aabb.mins[ai], aabb.maxs[ai]);
            let (mut at_min, mut at_max, mut beside) = (vec![], vec![], vec![]);
            for (j, other) in boxes.iter().enumerate() {
                let Some(other) = other else { continue };
                if j == k || !pieces_touch(object, k, j) {
                    continue;
                }
                // Where they meet: the overlap of the two boxes (grown by the touch distance).
                let meet = aabb.loosened(TOUCH).intersection(&other.loosened(TOUCH));
                let c = meet.map_or(other.center()[ai], |m| m.center()[ai]);
                let t = if hi > lo { (c - lo) / (hi - lo) } else { 0.5 };
                if t <= 0.25 {
                    at_min.push(j);
                } else if t >= 0.75 {
                    at_max.push(j);
                } else {
                    beside.push(j);
                }
            }
            let part_c = aabb.center();
            let others: Vec<Vec3> =
                functional.iter().filter(|&&f| f != k).filter_map(|&f| boxes[f].map(|b| b.center())).collect();
            let dir = if others.is_empty() || object.is_functional_index(k) {
                part_c - centre
            } else {
                others.iter().copied().sum::<Vec3>() / others.len() as f32 - part_c
            };
            let front = if dir[ai] >= 0.0 { End::Max } else { End::Min };
            parts.push(PartFrame {
                index: k,
                name: object.part_name(k).to_owned(),
                aabb,
                axis,
                at_min,
                at_max,
                beside,
                front,
            });
        }
        Self { parts, object_aabb: object.aabb }
    }

    /// The frame of a part by name.
    pub fn get(&self, name: &str) -> Option<&PartFrame> {
        self.parts.iter().find(|p| p.name == name)
    }

    /// The frame of part `k`.
    pub fn by_index(&self, k: usize) -> Option<&PartFrame> {
        self.parts.iter().find(|p| p.index == k)
    }
}

/// The axis of a squat part (no axis at least 1.5 times the next) along which it meets its
/// neighbours, when they all meet it along one axis: a flashlight's tail cap (3.2 cm across, 2 cm
/// long) is measured along the torch, from its free end to the barrel.
fn connection_axis(object: &ObjectModel, k: usize, aabb: &Aabb, boxes: &[Option<Aabb>]) -> Option<Axis> {
    let mut e = aabb.extents().to_array();
    e.sort_by(|a, b| b.total_cmp(a));
    if e[0] >= 1.5 * e[1] {
        return None;
    }
    let c = aabb.center();
    let mut axis: Option<usize> = None;
    for (j, other) in boxes.iter().enumerate() {
        let Some(other) = other else { continue };
        if j == k || !pieces_touch(object, k, j) {
            continue;
        }
        let meet = aabb.loosened(TOUCH).intersection(&other.loosened(TOUCH))?;
        // Where the neighbour meets it, relative to the part's half extents.
        let d = (meet.center() - c) / aabb.half_extents().max(Vec3::splat(1e-6));
        let a = (0..3).max_by(|&x, &y| d[x].abs().total_cmp(&d[y].abs()))?;
        if d[a].abs() < 0.75 || axis.is_some_and(|b| b != a) {
            return None;
        }
        axis = Some(a);
    }
    axis.map(|a| [Axis::X, Axis::Y, Axis::Z][a])
}

/// Whether any piece of part `a` is within [`TOUCH`] of a piece of part `b` (bounding boxes
/// first, then the shapes).
fn pieces_touch(object: &ObjectModel, a: usize, b: usize) -> bool {
    object.pieces.iter().filter(|p| p.part == a).any(|pa| {
        object.pieces.iter().filter(|p| p.part == b).any(|pb| {
            pa.aabb.loosened(TOUCH).intersects(&pb.aabb)
                && parry3d::query::distance(&pa.pose, &*pa.shape, &pb.pose, &*pb.shape)
                    .map_or(true, |d| d.distance <= TOUCH)
        })
    })
}

/// The bounding box of part `k` in the object frame.
pub fn part_aabb(object: &ObjectModel, k: usize) -> Option<Aabb> {
    object.pieces.iter().filter(|p| p.part == k).map(|p| p.aabb).reduce(|a, b| a.merged(&b))
}

/// `(lo, hi)` of a named part along an axis.
pub fn part_range(object: &ObjectModel, name: &str, axis: Axis) -> Option<(f32, f32)> {
    let k = object.part_index(name).ok()?;
    let a = part_aabb(object, k)?;
    let i = axis_index(axis);
    Some((a.mins[i], a.maxs[i]))
}

/// 0, 1, 2 for x, y, z.
pub fn axis_index(a: Axis) -> usize {
    match a {
        Axis::X => 0,
        Axis::Y => 1,
        Axis::Z => 2,
    }
}

/// The longest axis of a box (ties: x before y before z).
pub fn longest_axis(a: &Aabb) -> Axis {
    let e = a.extents();
    if e.x >= e.y && e.x >= e.z {
        Axis::X
    } else if e.y >= e.z {
        Axis::Y
    } else {
        Axis::Z
    }
}

/// The planes `(n, d)` (outward unit normal, `n·x <= d` inside) of the convex hull of part
/// `k`'s surface vertices; empty when the hull is flat or the part has no surface.
pub fn hull_planes(object: &ObjectModel, k: usize) -> Vec<(Vec3, f32)> {
    let points: Vec<Vec3> = object
        .pieces
        .iter()
        .zip(object.surfaces.iter())
        .filter(|(p, _)| p.part == k)
        .flat_map(|(_, m)| m.vertices.iter().copied())
        .collect();
    if points.len() < 4 {
        return vec![];
    }
    let Ok((verts, tris)) = parry3d::transformation::try_convex_hull(&points) else { return vec![] };
    let mut planes: Vec<(Vec3, f32)> = Vec::new();
    for t in tris {
        let [a, b, c] = t.map(|i| verts[i as usize]);
        let n = (b - a).cross(c - a);
        if n.length() < 1e-12 {
            continue;
        }
        let n = n.normalize();
        let d = n.dot(a);
        if !planes.iter().any(|(m, e)| m.dot(n) > 0.999_999 && (e - d).abs() < 1e-6) {
            planes.push((n, d));
        }
    }
    planes
}

/// How deep a point lies inside a convex hull given by its planes (negative: outside).
pub fn hull_depth(planes: &[(Vec3, f32)], p: Vec3) -> f32 {
    planes.iter().map(|(n, d)| d - n.dot(p)).fold(f32::INFINITY, f32::min)
}
