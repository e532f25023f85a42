//! The thing a clause is about (a part, or the whole object) measured along its long axis, and
//! the regions cut from it: intervals from an end, slabs in height, proximity to a neighbour.

use super::super::parts::{End, PartFrames, axis_index, longest_axis};
use super::super::region::{Along, Region};
use super::lexicon::Referent;
use crate::math::Vec3;
use crate::object::{Axis, ObjectModel};
use parry3d::bounding_volume::{Aabb, BoundingVolume};

/// All of a part, or of the object (its parts; one part for a one-part object).
pub fn whole_region(object: &ObjectModel, r: Referent) -> Region {
    match r {
        Referent::Part(k) => Region::part(object.part_name(k)),
        Referent::Object => {
            let mut of: Vec<Region> = object.parts().iter().map(|n| Region::part(n)).collect();
            if of.len() == 1 { of.remove(0) } else { Region::Union { of } }
        }
        // (another field's regions are known to the field's grounding, not here)
        Referent::Field(_) => Region::Union { of: vec![] },
    }
}

/// A subject's geometry.
#[derive(Clone, Debug)]
pub struct Subject {
    /// What it is.
    pub referent: Referent,
    /// Its name for messages.
    pub name: String,
    /// Bounding box (object frame).
    pub aabb: Aabb,
    /// Long axis.
    pub axis: Axis,
    /// The end towards the functional parts.
    pub front: End,
    /// Neighbours at each end (parts only).
    at_min: Vec<usize>,
    at_max: Vec<usize>,
}

impl Subject {
    /// The subject for a referent (`None`: a part without geometry).
    pub fn new(referent: Referent, object: &ObjectModel, frames: &PartFrames) -> Option<Self> {
        match referent {
            Referent::Part(k) => {
                let f = frames.by_index(k)?;
                Some(Self {
                    referent,
                    name: f.name.clone(),
                    aabb: f.aabb,
                    axis: f.axis,
                    front: f.front,
                    at_min: f.at_min.clone(),
                    at_max: f.at_max.clone(),
                })
            }
            Referent::Object => {
                let aabb = object.aabb;
                let axis = longest_axis(&aabb);
                let i = axis_index(axis);
                let functional: Vec<Vec3> = (0..object.parts().len())
                    .filter(|&k| object.is_functional_index(k))
                    .filter_map(|k| frames.by_index(k).map(|f| f.aabb.center()))
                    .collect();
                let front = if functional.is_empty() {
                    End::Max
                } else {
                    let c = functional.iter().copied().sum::<Vec3>() / functional.len() as f32;
                    if c[i] >= aabb.center()[i] { End::Max } else { End::Min }
                };
                Some(Self { referent, name: object.name.clone(), aabb, axis, front, at_min: vec![], at_max: vec![] })
            }
            // Another field is a reference only, never a subject.
            Referent::Field(_) => None,
        }
    }

    /// `(lo, hi)` along `axis`.
    pub fn range(&self, axis: Axis) -> (f32, f32) {
        let i = axis_index(axis);
        (self.aabb.mins[i], self.aabb.maxs[i])
    }

    /// The end that touches no other part ("the end of the handle"), else the front.
    pub fn free_end(&self) -> End {
        match (self.at_min.is_empty(), self.at_max.is_empty()) {
            (true, false) => End::Min,
            (false, true) => End::Max,
            _ => self.front,
        }
    }

    /// The end farther from the object's centre.
    pub fn outer_end(&self, object: &ObjectModel) -> End {
        let i = axis_index(self.axis);
        let d = self.aabb.center()[i] - object.aabb.center()[i];
        if d.abs() < 1e-6 {
            self.front
        } else if d > 0.0 {
            End::Max
        } else {
            End::Min
        }
    }

    /// Length along the long axis.
    pub fn length(&self) -> f32 {
        let (lo, hi) = self.range(self.axis);
        (hi - lo).max(1e-9)
    }

    /// Whether the subject is long and thin enough for "next to Y" to mean an end of it
    /// (its length at least 1.5 times its next extent).
    pub fn elongated(&self) -> bool {
        let mut e = self.aabb.extents().to_array();
        e.sort_by(|a, b| b.total_cmp(a));
        e[0] >= 1.5 * e[1]
    }

    /// The end of the subject that part `k` touches, or, for an elongated subject, the end
    /// nearer to `k`'s centre when `k` lies beyond its middle half (`None`: `k` lies beside it).
    pub fn end_towards(&self, k: usize, frames: &PartFrames) -> Option<End> {
        if self.referent != Referent::Object && !self.elongated() {
            return None;
        }
        if self.at_min.contains(&k) {
            return Some(End::Min);
        }
        if self.at_max.contains(&k) {
            return Some(End::Max);
        }
        let other = frames.by_index(k)?;
        let (lo, hi) = self.range(self.axis);
        let c = other.aabb.center()[axis_index(self.axis)];
        let t = (c - lo) / (hi - lo).max(1e-9);
        if t <= 0.25 {
            Some(End::Min)
        } else if t >= 0.75 {
            Some(End::Max)
        } else {
            None
        }
    }

    /// The whole subject.
    pub fn whole(&self, object: &ObjectModel) -> Region {
        whole_region(object, self.referent)
    }

    /// The interval `[f0, f1]` (fractions, 0 = the axis minimum) along `axis`.
    pub fn interval(&self, object: &ObjectModel, axis: Axis, f0: f32, f1: f32) -> Region {
        let (f0, f1) = (f0.clamp(0.0, 1.0), f1.clamp(0.0, 1.0));
        if f0 <= 1e-6 && f1 >= 1.0 - 1e-6 {
            return self.whole(object);
        }
        match self.referent {
            Referent::Part(k) => {
                Region::Part { part: object.part_name(k).to_owned(), along: Some(Along { axis, from: f0, to: f1 }) }
            }
            Referent::Object | Referent::Field(_) => {
                let a = self.aabb.loosened(1e-3);
                let i = axis_index(axis);
                let (lo, hi) = self.range(axis);
                let (x0, x1) = (lo + (hi - lo) * f0, lo + (hi - lo) * f1);
                let mut centre = a.center().to_array();
                let mut half = a.half_extents().to_array();
                centre[i] = 0.5 * (x0 + x1);
                // A hair beyond the ends of the object, so its end faces count.
                let pad = if f0 <= 1e-6 || f1 >= 1.0 - 1e-6 { 1e-3 } else { 0.0 };
                half[i] = (0.5 * (x1 - x0) + pad).max(1e-6);
                if f0 <= 1e-6 {
                    centre[i] -= pad;
                } else if f1 >= 1.0 - 1e-6 {
                    centre[i] += pad;
                }
                Region::Box { centre, half_extents: half }
            }
        }
    }

    /// Fractions `[a, b]` of the length counted from `end`, as axis fractions.
    pub fn counted_from(&self, end: End, a: f32, b: f32) -> (f32, f32) {
        let (a, b) = (a.min(b).clamp(0.0, 1.0), a.max(b).clamp(0.0, 1.0));
        match end {
            End::Min => (a, b),
            End::Max => (1.0 - b, 1.0 - a),
        }
    }
}
