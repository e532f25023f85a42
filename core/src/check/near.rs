//! Box queries against a triangle-mesh piece that give parry's answers with less work.
//!
//! parry answers a box-vs-mesh query by visiting every triangle whose bounding box meets the
//! box's world-aligned bounding box, which for a tilted finger near a finely tessellated surface
//! is hundreds of exact triangle tests per query. Here the triangles near the box are gathered
//! once ([`NearTriangles::gather`]: the mesh's BVH walked with an oriented-box test), each with
//! cheap separating-axis bounds in the box's frame, and only the triangles those bounds cannot
//! rule out get parry's own triangle test — called exactly as parry's composite-shape query calls
//! it (same relative pose, same argument order), so distances, intersections and contacts come
//! out bit for bit as parry's full query gives them.

use parry3d::bounding_volume::BoundingVolume;
use parry3d::partitioning::BvhNode;
use parry3d::query::{Contact, DefaultQueryDispatcher, QueryDispatcher};
use parry3d::shape::{Cuboid, Shape, TriMesh};

use crate::math::{Mat3, Pose, Vec3};

/// An oriented box: centre, axes (the columns of `axes`) and half extents, in a piece's frame.
#[derive(Clone, Copy, Debug)]
struct Obb {
    centre: Vec3,
    axes: Mat3,
    half: Vec3,
}

impl Obb {
    /// Whether the box overlaps the axis-aligned box `[mins, maxs]` (separating-axis test on the
    /// three world and the three box axes; touching counts as overlapping).
    #[inline]
    fn overlaps_aabb(&self, mins: Vec3, maxs: Vec3) -> bool {
        let e = (maxs - mins) * 0.5;
        let d = self.centre - (mins + maxs) * 0.5;
        let (a, b, c) = (self.axes.x_axis, self.axes.y_axis, self.axes.z_axis);
        let radius = a.abs() * self.half.x + b.abs() * self.half.y + c.abs() * self.half.z;
        if d.abs().cmpgt(e + radius).any() {
            return false;
        }
        a.dot(d).abs() <= self.half.x + a.abs().dot(e)
            && b.dot(d).abs() <= self.half.y + b.abs().dot(e)
            && c.dot(d).abs() <= self.half.z + c.abs().dot(e)
    }
}

/// A triangle seen from a box's frame: its bounds and its plane there.
#[derive(Clone, Copy, Debug)]
struct NearTriangle {
    /// Index in the mesh (its BVH leaf).
    id: u32,
    lo: Vec3,
    hi: Vec3,
    /// Unit normal in the box frame (zero for a degenerate triangle).
    normal: Vec3,
    /// `normal · vertex`.
    offset: f32,
    /// The box's half width along `normal`.
    radius: f32,
}

impl NearTriangle {
    /// A lower bound on the distance between the triangle and the box of half extents `h`
    /// moved by `shift` along its own `y` axis: the largest separation along the box's three
    /// axes and the triangle's normal (negative when those axes do not separate them).
    #[inline]
    fn separation(&self, h: Vec3, shift: f32) -> f32 {
        let sx = (self.lo.x - h.x).max(-h.x - self.hi.x);
        let sy = (self.lo.y - shift - h.y).max(shift - h.y - self.hi.y);
        let sz = (self.lo.z - h.z).max(-h.z - self.hi.z);
        let sn = (self.offset - self.normal.y * shift).abs() - self.radius;
        sx.max(sy).max(sz).max(sn)
    }
}

/// A box's frame relative to a mesh piece, and the region (the box, swept and grown) whose
/// triangles are wanted.
struct BoxFrame {
    origin: Vec3,
    to_box: Mat3,
    half: Vec3,
    region: Obb,
    region_lo: Vec3,
    region_hi: Vec3,
    slack: f32,
}

impl BoxFrame {
    fn new(mesh: &TriMesh, piece_from_box: &Pose, half: Vec3, sweep: (f32, f32), margin: f32) -> Self {
        let axes = Mat3::from_quat(piece_from_box.rotation);
        let origin = piece_from_box.translation;
        let aabb = mesh.local_aabb();
        let extent = aabb.half_extents().max_element() + aabb.center().abs().max_element();
        let slack = 1e-6 + 1e-5 * extent.max(origin.abs().max_element());
        let mid = (sweep.0 + sweep.1) * 0.5;
        let region_half = half + Vec3::new(0.0, (sweep.1 - sweep.0) * 0.5, 0.0) + Vec3::splat(margin + slack);
        let region = Obb { centre: origin + axes.y_axis * mid, axes, half: region_half };
        let centre = Vec3::new(0.0, mid, 0.0);
        Self {
            origin,
            to_box: axes.transpose(),
            half,
            region,
            region_lo: centre - region_half,
            region_hi: centre + region_half,
            slack,
        }
    }

    /// Triangle `id` in the box frame, unless it lies outside the region.
    #[inline]
    fn triangle(&self, mesh: &TriMesh, id: u32) -> Option<NearTriangle> {
        let t = mesh.triangle(id);
        let (a, b, c) =
            (self.to_box * (t.a - self.origin), self.to_box * (t.b - self.origin), self.to_box * (t.c - self.origin));
        let lo = a.min(b).min(c);
        let hi = a.max(b).max(c);
        if lo.cmpgt(self.region_hi).any() || hi.cmplt(self.region_lo).any() {
            return None;
        }
        let normal = (b - a).cross(c - a).normalize_or_zero();
        Some(NearTriangle { id, lo, hi, normal, offset: normal.dot(a), radius: normal.abs().dot(self.half) })
    }
}

/// What `query::intersection_test(piece_pose, mesh, object_from_box, cuboid)` answers, with
/// `piece_from_box = piece_pose.inv_mul(object_from_box)`: the triangles near the box, culled by
/// their separation, then parry's triangle–box test on the rest.
pub(super) fn mesh_intersects_box(mesh: &TriMesh, piece_from_box: &Pose, cuboid: &Cuboid) -> bool {
    let frame = BoxFrame::new(mesh, piece_from_box, cuboid.half_extents, (0.0, 0.0), 0.0);
    mesh.bvh().leaves(|node: &BvhNode| frame.region.overlaps_aabb(node.mins(), node.maxs())).any(|id| {
        frame.triangle(mesh, id).is_some_and(|tri| {
            tri.separation(frame.half, 0.0) <= frame.slack
                && DefaultQueryDispatcher
                    .intersection_test(piece_from_box, &mesh.triangle(id), cuboid)
                    .is_ok_and(|r| r.intersecting)
        })
    })
}

/// The triangles of one mesh piece that come within a margin of a box (or of the volume it
/// sweeps along its `y` axis), in BVH depth-first order.
#[derive(Debug)]
pub(super) struct NearTriangles<'a> {
    mesh: &'a TriMesh,
    /// Half extents of the box.
    half: Vec3,
    /// Slack on every bound, metres: covers the rounding of the box-frame coordinates.
    slack: f32,
    tris: Vec<NearTriangle>,
    /// The triangle that gave the last distance (tried first next time).
    last_best: usize,
}

impl<'a> NearTriangles<'a> {
    /// Gathers the triangles of `mesh` within `margin` of the box of half extents `half` posed
    /// at `piece_from_box`, swept along its `y` axis over shifts `[sweep.0, sweep.1]`.
    pub(super) fn gather(mesh: &'a TriMesh, piece_from_box: &Pose, half: Vec3, sweep: (f32, f32), margin: f32) -> Self {
        let frame = BoxFrame::new(mesh, piece_from_box, half, sweep, margin);
        let mut tris = Vec::with_capacity(256);
        for id in mesh.bvh().leaves(|node: &BvhNode| frame.region.overlaps_aabb(node.mins(), node.maxs())) {
            if let Some(tri) = frame.triangle(mesh, id) {
                tris.push(tri);
            }
        }
        let slack = frame.slack;
        Self { mesh, half, slack, tris, last_best: 0 }
    }

    /// Slack on every separation bound, metres.
    pub(super) fn slack(&self) -> f32 {
        self.slack
    }

    #[inline]
    fn separation(&self, tri: &NearTriangle, shift: f32) -> f32 {
        tri.separation(self.half, shift)
    }

    /// What `query::distance(object_from_box, cuboid, piece_pose, mesh)` answers for the box
    /// moved by `shift` along its `y` axis (`object_from_box` is that moved pose), provided the
    /// answer is at most `within`; `None` when it may be larger (the caller asks parry then).
    pub(super) fn distance(
        &mut self,
        object_from_box: &Pose,
        piece_pose: &Pose,
        cuboid: &Cuboid,
        shift: f32,
        within: f32,
        touch_gap: f32,
    ) -> Option<f32> {
        // parry: `pos12 = pos1.inv_mul(pos2)`, then the composite query on its inverse, then
        // `distance(pos21, triangle, cuboid)` per triangle; the answer is the smallest.
        let pos21 = object_from_box.inv_mul(piece_pose).inverse();
        let mut best = f32::MAX;
        let mut best_at = None;
        let first = self.last_best.min(self.tris.len().saturating_sub(1));
        let order = std::iter::once(first).chain((0..self.tris.len()).filter(|&i| i != first));
        for i in order.take(self.tris.len()) {
            let tri = &self.tris[i];
            let lb = self.separation(tri, shift);
            if lb - self.slack >= best.min(within) {
                continue;
            }
            let triangle = self.mesh.triangle(tri.id);
            let mut d = DefaultQueryDispatcher.distance(&pos21, &triangle, cuboid).ok()?.distance;
            // parry's GJK answers 0 when it does not converge (or wrongly finds the shapes
            // intersecting). A triangle provably `lb` away is then taken at `lb`, and one apart
            // from the box grown by `touch_gap` (separating-axis test) at `touch_gap`: steps
            // that never overshoot, instead of a touch that is not there.
            if d < lb - self.slack {
                d = lb;
            } else if d == 0.0 {
                let grown = Cuboid::new(cuboid.half_extents + Vec3::splat(touch_gap));
                if !DefaultQueryDispatcher.intersection_test(&pos21, &triangle, &grown).is_ok_and(|r| r.intersecting) {
                    d = lb.max(touch_gap);
                }
            }
            if d < best {
                best = d;
                best_at = Some(i);
            }
        }
        if let Some(i) = best_at {
            self.last_best = i;
        }
        (best <= within).then_some(best)
    }

    /// What `query::contact(object_from_box, cuboid, piece_pose, mesh, prediction)` answers
    /// (the box moved by `shift` along its `y` axis), when the box is within `prediction` of the
    /// gathered triangles only (the gather margin must be at least `prediction`).
    pub(super) fn contact(
        &self,
        object_from_box: &Pose,
        piece_pose: &Pose,
        cuboid: &Cuboid,
        shift: f32,
        prediction: f32,
    ) -> Option<Contact> {
        // parry: `contact_composite_shape_shape(pos21, mesh, cuboid)` over the BVH leaves that
        // meet the box's loosened AABB, in depth-first order, keeping the first smallest `dist`;
        // then flipped and moved to the callers' frames.
        let pos21 = object_from_box.inv_mul(piece_pose).inverse();
        let query = BvhNode::leaf(cuboid.compute_aabb(&pos21).loosened(prediction), 0);
        // The first triangle (in order) with the smallest `dist`, as parry keeps it. The triangle
        // nearest at the last distance goes first; then a triangle whose separation bound
        // exceeds the best `dist` so far cannot beat it and is not asked.
        let mut result: Option<(usize, Contact)> = None;
        let first = self.last_best.min(self.tris.len().saturating_sub(1));
        let order = std::iter::once(first).chain((0..self.tris.len()).filter(|&i| i != first));
        for i in order.take(self.tris.len()) {
            let tri = &self.tris[i];
            let lb = self.separation(tri, shift) - self.slack;
            if lb > prediction
                || result.is_some_and(|(_, best)| lb > best.dist)
                || !self.mesh.bvh().leaf_node(tri.id).is_some_and(|n| n.intersects(&query))
            {
                continue;
            }
            if let Ok(Some(c)) = DefaultQueryDispatcher.contact(&pos21, &self.mesh.triangle(tri.id), cuboid, prediction)
                && result.is_none_or(|(at, best)| c.dist < best.dist || (c.dist == best.dist && i < at))
            {
                result = Some((i, c));
            }
        }
        let mut c = result?.1.flipped();
        c.transform_by_mut(object_from_box, piece_pose);
        Some(c)
    }
}
