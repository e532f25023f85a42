//! Box queries against a triangle-mesh piece with less work than parry's whole-mesh queries.
//!
//! parry answers a box-vs-mesh query by visiting every triangle whose bounding box meets the
//! box's world-aligned bounding box, which for a tilted finger near a finely tessellated surface
//! is hundreds of exact triangle tests per query. Here the triangles near the box are gathered
//! once ([`NearTriangles::gather`]: the mesh's BVH walked with an oriented-box test), each with
//! cheap separating-axis bounds in the box's frame, and only the triangles those bounds cannot
//! rule out get parry's own triangle test — called exactly as parry's composite-shape query calls
//! it (same relative pose, same argument order), so intersections and contacts come out bit for
//! bit as parry's full query gives them. A finger's sweep to its first touch is the exception:
//! it is solved exactly on the gathered triangles by a separating-axis test on the moving box
//! ([`NearTriangles::time_of_impact`]) instead of parry's iterated distances.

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
    /// The vertices in the box frame.
    v: [Vec3; 3],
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

    /// A lower bound on [`time_of_impact`](Self::time_of_impact): the travel before the box's
    /// leading face (half extents `h`, moving by `sign·t` along `y`) reaches the triangle's
    /// nearest `y`.
    #[inline]
    fn earliest_touch(&self, h: Vec3, sign: f32) -> f32 {
        if sign > 0.0 { self.lo.y - h.y } else { -self.hi.y - h.y }
    }

    /// The smallest travel `t` in `[0, limit]` at which the box of half extents `h`, moved by
    /// `sign·t` along its own `y` axis, meets the triangle; `None` when it does not.
    ///
    /// The separating-axis test of a box and a triangle, on a moving box: along each of the 13
    /// axes (the box's three, the triangle's normal, and the nine products of a box axis and an
    /// edge) the projections overlap over an interval of `t`; the box meets the triangle where
    /// every interval holds, so the first touch is the latest interval start, when it comes
    /// before the earliest end. Axes made by an edge parallel to a box axis are left out (the
    /// face axes decide there), as is the normal of a degenerate triangle.
    #[inline]
    fn time_of_impact(&self, h: Vec3, sign: f32, limit: f32) -> Option<f32> {
        let (mut enter, mut exit) = (0.0_f32, limit);
        // Box axes x and z: the motion does not change these projections.
        if self.lo.x > h.x || self.hi.x < -h.x || self.lo.z > h.z || self.hi.z < -h.z {
            return None;
        }
        // One axis `l` with the triangle's projection `[tmin, tmax]` on it; `false` once the
        // intervals cannot all hold.
        let mut along = |l: Vec3, tmin: f32, tmax: f32| -> bool {
            let r = l.abs().dot(h);
            let k = l.y * sign;
            let (lo, hi) = (tmin - r, tmax + r);
            if k == 0.0 {
                return lo <= 0.0 && hi >= 0.0;
            }
            let (a, b) = if k > 0.0 { (lo / k, hi / k) } else { (hi / k, lo / k) };
            enter = enter.max(a);
            exit = exit.min(b);
            enter <= exit
        };
        if !along(Vec3::Y, self.lo.y, self.hi.y) {
            return None;
        }
        let [a, b, c] = self.v;
        // The vertices' own projections on the normal: on a sliver the rounded normal is not
        // quite normal to it, and one offset for all three would separate falsely.
        let (na, nb, nc) = (self.normal.dot(a), self.normal.dot(b), self.normal.dot(c));
        if self.normal != Vec3::ZERO && !along(self.normal, na.min(nb).min(nc), na.max(nb).max(nc)) {
            return None;
        }
        for e in [b - a, c - b, a - c] {
            let floor = 1e-12 * e.length_squared();
            for l in [Vec3::new(0.0, -e.z, e.y), Vec3::new(e.z, 0.0, -e.x), Vec3::new(-e.y, e.x, 0.0)] {
                if l.length_squared() <= floor {
                    continue;
                }
                let (pa, pb, pc) = (l.dot(a), l.dot(b), l.dot(c));
                if !along(l, pa.min(pb).min(pc), pa.max(pb).max(pc)) {
                    return None;
                }
            }
        }
        Some(enter)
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
        Some(NearTriangle {
            id,
            lo,
            hi,
            normal,
            offset: normal.dot(a),
            radius: normal.abs().dot(self.half),
            v: [a, b, c],
        })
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
    /// The triangle of the last first touch (tried first by [`contact`](Self::contact)).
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

    #[inline]
    fn separation(&self, tri: &NearTriangle, shift: f32) -> f32 {
        tri.separation(self.half, shift)
    }

    /// The first travel `t` in `[0, limit]` at which the gathered box, moved by `sign·t` along
    /// its own `y` axis, meets one of the gathered triangles ([`NearTriangle::time_of_impact`]);
    /// triangles whose earliest possible touch comes after the best so far are not tested.
    /// Remembers the triangle for [`contact`](Self::contact).
    pub(super) fn time_of_impact(&mut self, sign: f32, limit: f32) -> Option<f32> {
        let h = self.half;
        let mut best: Option<(f32, usize)> = None;
        for (i, tri) in self.tris.iter().enumerate() {
            let bound = best.map_or(limit, |b| b.0);
            if tri.earliest_touch(h, sign) > bound {
                continue;
            }
            if let Some(t) = tri.time_of_impact(h, sign, bound)
                && best.is_none_or(|b| t < b.0)
            {
                best = Some((t, i));
            }
        }
        let (t, i) = best?;
        self.last_best = i;
        Some(t)
    }

    /// What `query::contact(object_from_box, cuboid, piece_pose, mesh, prediction)` answers
    /// (the box moved by `shift` along its `y` axis), when the triangle nearest the box is among
    /// the gathered ones: the box touches one of them, or the gather margin is at least
    /// `prediction`.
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
        // of the first touch goes first; then a triangle whose separation bound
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

#[cfg(test)]
mod tests {
    use parry3d::query;
    use parry3d::shape::{Cuboid, TriMesh};
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::NearTriangles;
    use crate::math::{Pose, Quat, Vec3};

    fn vec(rng: &mut ChaCha8Rng, scale: f32) -> Vec3 {
        Vec3::new(rng.random::<f32>() - 0.5, rng.random::<f32>() - 0.5, rng.random::<f32>() - 0.5) * scale
    }

    /// The moving separating-axis test against parry's exact box–triangle intersection test: at
    /// the first touch it reports, the box is apart a hair before and meets the triangle a hair
    /// after; where it reports none, the box meets the triangle at no point of a fine scan.
    #[test]
    fn time_of_impact_is_the_first_touch_parry_sees() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let (mut touched, mut missed) = (0, 0);
        for case in 0..2000 {
            // A finger-sized box, and one triangle about its path (some of them slivers).
            let half = Vec3::new(0.01, 0.005, 0.02);
            let q = Quat::from_xyzw(rng.random(), rng.random(), rng.random(), rng.random::<f32>() + 0.1).normalize();
            let box_pose = Pose::from_parts(vec(&mut rng, 0.02), q);
            let sign = if case % 2 == 0 { 1.0 } else { -1.0 };
            let ahead = box_pose.rotation * Vec3::Y * (sign * rng.random::<f32>() * 0.06);
            let a = box_pose.translation + ahead + vec(&mut rng, 0.05);
            let (b, mut c) = (a + vec(&mut rng, 0.03), a + vec(&mut rng, 0.03));
            if case % 10 == 0 {
                c = a + (b - a) * 0.5 + vec(&mut rng, 1e-5);
            }
            let Ok(mesh) = TriMesh::new(vec![a, b, c], vec![[0, 1, 2]]) else { continue };
            let limit = 0.06;
            let shifts = if sign > 0.0 { (0.0, limit) } else { (-limit, 0.0) };
            let mut near = NearTriangles::gather(&mesh, &box_pose, half, shifts, 1e-4);
            let cuboid = Cuboid::new(half);
            let meets = |t: f32| {
                let moved = Pose::from_parts(box_pose.translation + box_pose.rotation * Vec3::Y * (sign * t), q);
                query::intersection_test(&Pose::IDENTITY, &mesh, &moved, &cuboid).is_ok_and(|r| r.intersecting)
            };
            match near.time_of_impact(sign, limit) {
                Some(t) => {
                    touched += 1;
                    assert!(t >= 0.0 && t <= limit, "case {case}: {t}");
                    assert!(meets(t + 1e-6), "case {case}: no touch just after {t}");
                    assert!(t < 1e-6 || !meets(t - 1e-6), "case {case}: a touch before {t}");
                }
                None => {
                    missed += 1;
                    let hit = (0..=600).map(|i| limit * i as f32 / 600.0).find(|&t| meets(t));
                    assert!(hit.is_none(), "case {case}: the box meets the triangle at {hit:?}");
                }
            }
        }
        assert!(touched > 300 && missed > 300, "{touched} touched, {missed} missed");
    }
}
