//! Which field of a prior each bit of the object's surface lies in: the "show regions" tint of
//! the inspector and of the Set-of-Mark image, computed once here.

use super::mask::CompiledPrior;
use super::region::Region;
use crate::math::Vec3;
use crate::object::ObjectModel;

/// The field a point of the object's surface lies in. A point in several takes the first of
/// forbidden, buffer, preferred (the order of the prior's decision: forbidden wins).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum RegionField {
    /// In a forbidden region.
    Forbidden,
    /// In a buffer region, or within the prior's `buffer_margin` of a forbidden region.
    Buffer,
    /// In a preferred region.
    Preferred,
}

impl CompiledPrior {
    /// The field that the surface point `p` (object frame, on part `part`) lies in, with the
    /// test the verdicts use for contacts ([`CompiledPrior::region_contains_point`]).
    ///
    /// ```
    /// use gtpfa::prior::{RegionField, TaskPrior};
    /// use gtpfa::math::Vec3;
    /// let tool = gtpfa::assets::object("l_tool").unwrap();
    /// let prior = TaskPrior::builtin("pull-cube-tool", &tool).unwrap();
    /// let hook = tool.part_index("hook").ok();
    /// assert_eq!(prior.compiled.field_at(&tool, Vec3::new(0.175, 0.1, 0.0), hook), Some(RegionField::Forbidden));
    /// ```
    pub fn field_at(&self, object: &ObjectModel, p: Vec3, part: Option<usize>) -> Option<RegionField> {
        let g = self.prior();
        let inside = |r: &Region| self.region_contains_point(object, r, p, part);
        if g.forbidden.iter().any(inside) {
            return Some(RegionField::Forbidden);
        }
        let near_forbidden = g.buffer_margin > 0.0
            && g.forbidden
                .iter()
                .any(|r| inside(&Region::Margin { around: Box::new(r.clone()), margin: g.buffer_margin }));
        if near_forbidden || g.buffer.iter().any(inside) {
            return Some(RegionField::Buffer);
        }
        g.preferred.iter().any(inside).then_some(RegionField::Preferred)
    }
}

/// A triangle of the object as the tint draws it (object frame): a mesh triangle, or a piece of
/// one where it is large (a box's face is one triangle pair, too coarse for "the rear 70 % of the
/// handle").
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TintedTriangle {
    /// The part it lies on.
    pub part: usize,
    /// Corners, object frame.
    pub corners: [Vec3; 3],
    /// The field its centroid lies in.
    pub field: Option<RegionField>,
}

/// Triangles longer than the object's diagonal over this are split for the tint.
const TINT_DIVISIONS: f32 = 40.0;
/// At most this many splits into four of one mesh triangle (4⁴ = 256 pieces).
const TINT_MAX_DEPTH: u32 = 4;

fn subdivide(t: [Vec3; 3], max_edge: f32, depth: u32, out: &mut Vec<[Vec3; 3]>) {
    let longest = (t[0].distance(t[1])).max(t[1].distance(t[2])).max(t[2].distance(t[0]));
    if longest <= max_edge || depth >= TINT_MAX_DEPTH {
        out.push(t);
        return;
    }
    let [a, b, c] = t;
    let (ab, bc, ca) = ((a + b) * 0.5, (b + c) * 0.5, (c + a) * 0.5);
    for q in [[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]] {
        subdivide(q, max_edge, depth + 1, out);
    }
}

/// The object's triangles, split where large, each with the field of `prior` its centroid lies
/// in ([`CompiledPrior::field_at`]), piece by piece. Triangles with a vertex index out of range
/// are left out.
pub fn tinted_triangles(prior: &CompiledPrior, object: &ObjectModel) -> Vec<TintedTriangle> {
    let diagonal = (object.aabb.maxs - object.aabb.mins).length();
    let max_edge = (diagonal / TINT_DIVISIONS).max(1e-4);
    let mut out = Vec::new();
    let mut pieces = Vec::new();
    for (piece, mesh) in object.pieces.iter().zip(object.surfaces.iter()) {
        for t in &mesh.triangles {
            let [Some(a), Some(b), Some(c)] = t.map(|k| mesh.vertices.get(k as usize).copied()) else { continue };
            pieces.clear();
            subdivide([a, b, c], max_edge, 0, &mut pieces);
            for &corners in &pieces {
                let centroid = (corners[0] + corners[1] + corners[2]) / 3.0;
                let field = prior.field_at(object, centroid, Some(piece.part));
                out.push(TintedTriangle { part: piece.part, corners, field });
            }
        }
    }
    out
}
