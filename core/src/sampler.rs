//! Seeded candidate samplers: uniform surface points and antipodal grasps.
//!
//! Every sampler takes a seed and is deterministic: the same object, gripper, count and seed
//! give the same candidates on every platform (ChaCha8 random numbers, no clocks).

use parry3d::query::Ray;
use rand::{Rng, RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::grasp::Grasp;
use crate::gripper::Gripper;
use crate::math::{Pose, Quat, Vec3, pose_from_axes};
use crate::object::ObjectModel;

/// The most candidates or points the command line asks a sampler for in one call (ten million:
/// about half a gigabyte of grasps). The samplers themselves take any count and grow their
/// output as they go, so a huge count costs time, never a huge allocation up front.
pub const MAX_SAMPLES: usize = 10_000_000;

/// Capacity reserved up front for `n` samples: at most a chunk, the rest grows as it comes.
fn initial_capacity(n: usize) -> usize {
    n.min(1 << 16)
}

/// A point on an object's surface with its outward normal, in the object frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfacePoint {
    /// The point.
    pub point: Vec3,
    /// Outward unit normal of the exact shape at the point.
    pub normal: Vec3,
    /// The part the point lies on.
    pub part: usize,
}

/// Area-weighted uniform sampling of an object's surface.
#[derive(Debug)]
pub struct SurfaceSampler<'a> {
    object: &'a ObjectModel,
    /// (piece, triangle) with cumulative area.
    cumulative: Vec<(usize, usize, f32)>,
}

impl<'a> SurfaceSampler<'a> {
    /// Prepares the sampler (triangle areas of every piece's surface mesh).
    pub fn new(object: &'a ObjectModel) -> Self {
        let mut cumulative = Vec::new();
        let mut acc = 0.0;
        for (pi, mesh) in object.surfaces.iter().enumerate() {
            for (ti, t) in mesh.triangles.iter().enumerate() {
                let [a, b, c] = t.map(|i| mesh.vertices[i as usize]);
                let area = 0.5 * (b - a).cross(c - a).length();
                if area > 0.0 {
                    acc += area;
                    cumulative.push((pi, ti, acc));
                }
            }
        }
        Self { object, cumulative }
    }

    /// Total surface area of the pieces (overlaps between pieces counted twice).
    pub fn area(&self) -> f32 {
        self.cumulative.last().map_or(0.0, |c| c.2)
    }

    /// `n` surface points with exact normals. Points inside another piece are skipped, so the
    /// result may hold fewer than `n` points for objects whose pieces overlap.
    pub fn sample(&self, n: usize, seed: u64) -> Vec<SurfacePoint> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut out = Vec::with_capacity(initial_capacity(n));
        if self.cumulative.is_empty() {
            return out;
        }
        let mut tries = 0;
        while out.len() < n && tries < n.saturating_mul(4) {
            tries += 1;
            if let Some(p) = self.sample_one(&mut rng) {
                out.push(p);
            }
        }
        out
    }

    /// One surface point, or `None` when it falls inside another piece.
    pub fn sample_one(&self, rng: &mut (impl Rng + ?Sized)) -> Option<SurfacePoint> {
        let total = self.area();
        let r = rng.random::<f32>() * total;
        let k = self.cumulative.partition_point(|c| c.2 < r).min(self.cumulative.len() - 1);
        let (pi, ti, _) = self.cumulative[k];
        let mesh = &self.object.surfaces[pi];
        let [a, b, c] = mesh.triangles[ti].map(|i| mesh.vertices[i as usize]);
        let (mut u, mut v) = (rng.random::<f32>(), rng.random::<f32>());
        if u + v > 1.0 {
            u = 1.0 - u;
            v = 1.0 - v;
        }
        let p = a + (b - a) * u + (c - a) * v;
        let facet_normal = (b - a).cross(c - a).normalize_or_zero();
        // Project onto the exact shape with a ray along the facet normal.
        let piece = &self.object.pieces[pi];
        let origin = p + facet_normal * 0.01;
        let ray = Ray::new(origin, -facet_normal);
        let hit = piece.shape.cast_ray_and_get_normal(&piece.pose, &ray, 0.05, false)?;
        let point = ray.point_at(hit.time_of_impact);
        let normal = hit.normal.normalize_or_zero();
        if normal == Vec3::ZERO {
            return None;
        }
        // Reject points buried inside another piece (e.g. where the hook meets the handle).
        let probe = point + normal * 1e-4;
        if self.object.contains_point(probe) {
            return None;
        }
        Some(SurfacePoint { point, normal, part: piece.part })
    }
}

/// Settings of the [`AntipodalSampler`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AntipodalConfig {
    /// Friction coefficient of the sampling cone (half angle `atan(mu)`).
    pub friction: f32,
    /// Approach directions tried per contact pair (rotations about the closing axis).
    pub rotations: usize,
    /// Clearance added to the contact distance on each side to get the opening width.
    pub clearance: f32,
    /// Reach of the finger tips beyond the grasp centre; `None` uses the gripper's `tcp_depth`.
    pub depth: Option<f32>,
}

impl Default for AntipodalConfig {
    fn default() -> Self {
        Self { friction: 0.5, rotations: 8, clearance: 0.005, depth: None }
    }
}

/// Antipodal grasp sampler over an object's surface.
///
/// For each sample: a surface point `p1` with outward normal `n1`; a closing axis `d` drawn
/// uniformly in the friction cone around `−n1`; the second contact `p2` where a finger closing
/// along `−d` from beyond the object first meets it (a ray cast); the grasp centre at the
/// midpoint; and `rotations` approach directions about `d`, evenly spaced from a random offset.
/// Grasps are in the object frame. Checks decide later which are feasible.
///
/// ```
/// use gtpfa::{assets, gripper::Gripper, sampler::AntipodalSampler};
/// let cube = assets::object("cube_pick").unwrap();
/// let a = AntipodalSampler::new(&cube, &Gripper::panda()).sample(32, 1);
/// let b = AntipodalSampler::new(&cube, &Gripper::panda()).sample(32, 1);
/// assert_eq!(a, b, "same seed, same candidates");
/// assert_eq!(a.len(), 32);
/// ```
#[derive(Debug)]
pub struct AntipodalSampler<'a> {
    object: &'a ObjectModel,
    gripper: &'a Gripper,
    surface: SurfaceSampler<'a>,
    /// Settings.
    pub config: AntipodalConfig,
}

impl<'a> AntipodalSampler<'a> {
    /// A sampler with default settings.
    pub fn new(object: &'a ObjectModel, gripper: &'a Gripper) -> Self {
        Self { object, gripper, surface: SurfaceSampler::new(object), config: AntipodalConfig::default() }
    }

    /// Replaces the settings.
    #[must_use]
    pub fn with_config(mut self, config: AntipodalConfig) -> Self {
        self.config = config;
        self
    }

    /// Up to `n` grasps (fewer only if the object offers almost no antipodal pairs that fit the
    /// gripper), deterministic in `seed`.
    pub fn sample(&self, n: usize, seed: u64) -> Vec<Grasp> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut out = Vec::with_capacity(initial_capacity(n));
        let rotations = self.config.rotations.max(1);
        let max_tries = n.saturating_mul(50).max(1000);
        let mut tries = 0;
        while out.len() < n && tries < max_tries {
            tries += 1;
            let Some(g) = self.sample_pair(&mut rng) else { continue };
            let (centre, axis, width) = g;
            let u = axis.any_orthonormal_vector();
            let v = axis.cross(u);
            let offset = rng.random::<f32>() * std::f32::consts::TAU;
            for k in 0..rotations {
                if out.len() >= n {
                    break;
                }
                let theta = offset + k as f32 * std::f32::consts::TAU / rotations as f32;
                let approach = (u * theta.cos() + v * theta.sin()).normalize();
                let x = axis.cross(approach);
                let pose = pose_from_axes(x, axis, approach, centre);
                let mut grasp = Grasp::new(pose, width);
                grasp.depth = self.config.depth.unwrap_or(self.gripper.tcp_depth);
                grasp.height = self.gripper.finger.height;
                out.push(grasp);
            }
        }
        out
    }

    /// One antipodal contact pair: (centre, closing axis, opening width).
    fn sample_pair(&self, rng: &mut ChaCha8Rng) -> Option<(Vec3, Vec3, f32)> {
        let s = self.surface.sample_one(rng)?;
        let inward = -s.normal;
        let half_angle = self.config.friction.max(0.0).atan();
        let axis = sample_cone(inward, half_angle, rng);
        let reach = self.gripper.max_width + 0.01;
        let origin = s.point + axis * reach;
        let ray = Ray::new(origin, -axis);
        let mut best: Option<(f32, Vec3)> = None;
        for piece in &self.object.pieces {
            if let Some(hit) = piece.shape.cast_ray_and_get_normal(&piece.pose, &ray, reach, false)
                && best.is_none_or(|b| hit.time_of_impact < b.0)
            {
                best = Some((hit.time_of_impact, hit.normal));
            }
        }
        let (t, n2) = best?;
        let p2 = ray.point_at(t);
        let dist = (p2 - s.point).dot(axis);
        if dist < 1e-4 {
            return None;
        }
        // The second contact must be antipodal too: its outward normal within the cone of +axis.
        if n2.normalize_or_zero().dot(axis) < half_angle.cos() {
            return None;
        }
        let width = dist + 2.0 * self.config.clearance;
        if width > self.gripper.max_width || width < self.gripper.min_width {
            return None;
        }
        Some(((s.point + p2) * 0.5, axis, width))
    }
}

/// A direction uniformly distributed over the spherical cap of `half_angle` around `axis`.
fn sample_cone(axis: Vec3, half_angle: f32, rng: &mut (impl Rng + ?Sized)) -> Vec3 {
    let cos_max = half_angle.cos();
    let cos_t = 1.0 - rng.random::<f32>() * (1.0 - cos_max);
    let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
    let phi = rng.random::<f32>() * std::f32::consts::TAU;
    let local = Vec3::new(sin_t * phi.cos(), sin_t * phi.sin(), cos_t);
    (Quat::from_rotation_arc(Vec3::Z, axis) * local).normalize()
}

/// Places object-frame grasps into the world: `world_from_object * grasp`.
pub fn to_world(grasps: &[Grasp], world_from_object: &Pose) -> Vec<Grasp> {
    grasps.iter().map(|g| g.transformed(world_from_object)).collect()
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_huge_count_reserves_a_chunk_not_the_count() {
        // `sample(10^12, seed)` must not ask the allocator for 10^12 grasps up front.
        assert_eq!(super::initial_capacity(usize::MAX), 1 << 16);
        assert_eq!(super::initial_capacity(1_000_000_000_000), 1 << 16);
        assert_eq!(super::initial_capacity(10), 10);
    }
}
