//! Seeded candidate samplers: uniform surface points and antipodal grasps.
//!
//! Every sampler takes a seed and is deterministic: the same object, gripper, count and seed
//! give the same candidates on every platform (ChaCha8 random numbers, no clocks).

use std::collections::BTreeMap;

use parry3d::bounding_volume::BoundingVolume;
use parry3d::query::Ray;
use parry3d::shape::{Cuboid, Shape};
use rand::{Rng, RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::grasp::Grasp;
use crate::gripper::{Gripper, GripperBox};
use crate::math::{Mat3, Pose, Quat, Vec3};
use crate::object::ObjectModel;
use crate::scene::Scene;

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
    /// Place each candidate in the scene before returning it: approaches that lead the hand
    /// through the table are skipped, the finger depth is fitted to the height of the contacts
    /// above the table, and a hand that collides is backed off along its approach (a depth
    /// search). When `false`, every approach is returned at the nominal depth, unchecked.
    pub place: bool,
    /// Step of the depth search, metres.
    pub back_off_step: f32,
    /// How far behind the finger tips' nominal position the hand may back off, as a fraction
    /// of the finger length.
    pub max_back_off: f32,
    /// Length of the approach corridor kept free behind every gripper box, metres (the checks'
    /// [`crate::check::CheckConfig::approach_standoff`]); 0 keeps none.
    pub approach_standoff: f32,
}

impl Default for AntipodalConfig {
    fn default() -> Self {
        Self {
            friction: 0.5,
            rotations: 8,
            clearance: 0.005,
            depth: None,
            place: true,
            back_off_step: 0.004,
            max_back_off: 0.6,
            approach_standoff: 0.05,
        }
    }
}

/// Why the antipodal sampler gave up a draw (a surface point or an approach direction).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Rejection {
    /// The drawn surface point lay inside another piece of the object, or its projection
    /// onto the exact shape missed.
    SurfaceMiss,
    /// A contact lay on the face the object rests on: no finger fits between it and the table.
    OnTable,
    /// A ray closing from beyond the object met nothing opposite the first contact.
    NoSecondContact,
    /// The second contact's normal lies outside the friction cone of the closing axis.
    NotAntipodal,
    /// The contacts are further apart than the gripper opens.
    TooWide,
    /// The contacts are closer than the gripper's smallest opening.
    TooNarrow,
    /// Every depth puts a gripper box (or its approach corridor) through the table.
    IntoTable,
    /// At every depth the hand collides with the object or another scene object.
    Collision,
    /// At every collision-free depth something blocks the approach corridor.
    ApproachBlocked,
    /// Backed off far enough to be free, nothing was left between the fingers.
    Empty,
}

impl Rejection {
    /// Every rejection, in the order the sampler meets them.
    pub const ALL: [Self; 10] = [
        Self::SurfaceMiss,
        Self::OnTable,
        Self::NoSecondContact,
        Self::NotAntipodal,
        Self::TooWide,
        Self::TooNarrow,
        Self::IntoTable,
        Self::Collision,
        Self::ApproachBlocked,
        Self::Empty,
    ];

    /// The reason's code, as in reports.
    pub fn code(self) -> &'static str {
        match self {
            Self::SurfaceMiss => "surface_miss",
            Self::OnTable => "on_table",
            Self::NoSecondContact => "no_second_contact",
            Self::NotAntipodal => "not_antipodal",
            Self::TooWide => "too_wide",
            Self::TooNarrow => "too_narrow",
            Self::IntoTable => "into_table",
            Self::Collision => "collision",
            Self::ApproachBlocked => "approach_blocked",
            Self::Empty => "empty",
        }
    }

    /// The reason in words.
    pub fn describe(self) -> &'static str {
        match self {
            Self::SurfaceMiss => "surface point buried in another piece",
            Self::OnTable => "contact on the face resting on the table",
            Self::NoSecondContact => "no opposite contact",
            Self::NotAntipodal => "opposite contact outside the friction cone",
            Self::TooWide => "contacts wider than the gripper opens",
            Self::TooNarrow => "contacts narrower than the smallest opening",
            Self::IntoTable => "approach leads the hand through the table",
            Self::Collision => "hand collides at every depth",
            Self::ApproachBlocked => "approach corridor blocked at every free depth",
            Self::Empty => "backed off until nothing was between the fingers",
        }
    }
}

/// What one sampling run did: draws, rejections by reason, and how candidates were placed.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SampleStats {
    /// Surface points drawn as first contacts.
    pub points_drawn: usize,
    /// Antipodal contact pairs that fit the gripper.
    pub pairs: usize,
    /// Approach directions tried on those pairs.
    pub approaches: usize,
    /// Candidates returned.
    pub returned: usize,
    /// Returned candidates whose finger depth was reduced to clear the table.
    pub depth_fitted: usize,
    /// Returned candidates whose hand was backed off along the approach to clear a collision.
    pub backed_off: usize,
    /// Draws given up, per reason (a point or pair counts once; an approach once).
    pub rejected: BTreeMap<Rejection, usize>,
}

impl SampleStats {
    fn reject(&mut self, r: Rejection) {
        *self.rejected.entry(r).or_default() += 1;
    }

    /// How many surface points were drawn per candidate that passed, given that count;
    /// `None` when none passed.
    pub fn draws_per(&self, passing: usize) -> Option<f64> {
        (passing > 0).then(|| self.points_drawn as f64 / passing as f64)
    }
}

/// Antipodal grasp sampler over an object's surface, aware of the scene it stands in.
///
/// For each draw: a surface point `p1` with outward normal `n1`; a closing axis `d` drawn
/// uniformly in the friction cone around `−n1`; the second contact `p2` where a finger closing
/// along `−d` from beyond the object first meets it (a ray cast); the grasp centre at the
/// midpoint; and `rotations` approach directions about `d`, evenly spaced from a random offset
/// (with a table, over the half circle of approaches that do not point up from below it).
///
/// With [`AntipodalConfig::place`] (the default) each approach is then placed: the finger tips
/// start at the nominal depth, or higher where the table is nearer (the depth fitted to the
/// contacts' height above it); an approach that cannot clear the table is skipped; a hand that
/// collides with the object or the scene, or whose approach corridor is blocked, is backed off
/// along its approach in [`AntipodalConfig::back_off_step`]s (a depth search), keeping the pads
/// on the closing line as long as the tips still reach past it. Placing uses the same gripper
/// boxes and corridor as [`crate::check`], so what it returns mostly passes the checks; the
/// checks still decide (contacts and force closure are theirs alone).
///
/// Without a scene ([`AntipodalSampler::new`]) the object stands alone, with no table. Grasps
/// are in the object frame.
///
/// ```
/// use gtpfa::{assets, check::{check_grasps, CheckConfig}, gripper::Gripper, sampler::AntipodalSampler};
/// let task = assets::task("pick-cube").unwrap();
/// let gripper = Gripper::panda();
/// let sampler = AntipodalSampler::in_scene(&task.scene, task.target, &gripper);
/// let (a, stats) = sampler.sample_with_stats(32, 1);
/// assert_eq!(a, sampler.sample(32, 1), "same seed, same candidates");
/// assert_eq!(a.len(), 32);
/// assert!(stats.points_drawn >= stats.pairs);
/// let passed = check_grasps(&task.scene, task.target, &gripper, &a, &CheckConfig::default())
///     .iter().filter(|r| r.pass).count();
/// assert!(passed > 16, "{passed}/32 pass");
/// ```
#[derive(Debug)]
pub struct AntipodalSampler<'a> {
    object: &'a ObjectModel,
    gripper: &'a Gripper,
    surface: SurfaceSampler<'a>,
    /// `world_from_object` of the target.
    world_from_object: Pose,
    /// Every object of the scene (target included) with its `world_from_object`.
    obstacles: Vec<(&'a ObjectModel, Pose)>,
    /// The table's height in the world frame, if there is a table.
    table: Option<f32>,
    /// Settings.
    pub config: AntipodalConfig,
}

/// Finger tips nearer the table than this count as touching it, metres.
const TABLE_MARGIN: f32 = 1e-4;

impl<'a> AntipodalSampler<'a> {
    /// A sampler with default settings for an object alone (no table, no other objects).
    pub fn new(object: &'a ObjectModel, gripper: &'a Gripper) -> Self {
        Self {
            object,
            gripper,
            surface: SurfaceSampler::new(object),
            world_from_object: Pose::IDENTITY,
            obstacles: vec![(object, Pose::IDENTITY)],
            table: None,
            config: AntipodalConfig::default(),
        }
    }

    /// A sampler for `scene.objects[target]` that places candidates among the scene's other
    /// objects and above its table.
    ///
    /// # Panics
    /// If `target` is not an index of `scene.objects`.
    pub fn in_scene(scene: &'a Scene, target: usize, gripper: &'a Gripper) -> Self {
        let placed = &scene.objects[target];
        Self {
            object: &placed.model,
            gripper,
            surface: SurfaceSampler::new(&placed.model),
            world_from_object: placed.world_from_object,
            obstacles: scene.objects.iter().map(|o| (&*o.model, o.world_from_object)).collect(),
            table: scene.table.map(|t| t.height),
            config: AntipodalConfig::default(),
        }
    }

    /// Replaces the settings.
    #[must_use]
    pub fn with_config(mut self, config: AntipodalConfig) -> Self {
        self.config = config;
        self
    }

    /// Up to `n` grasps (fewer only if the object offers almost no antipodal pairs that fit the
    /// gripper and the scene), deterministic in `seed`.
    pub fn sample(&self, n: usize, seed: u64) -> Vec<Grasp> {
        self.sample_with_stats(n, seed).0
    }

    /// [`AntipodalSampler::sample`], with what the sampler did.
    pub fn sample_with_stats(&self, n: usize, seed: u64) -> (Vec<Grasp>, SampleStats) {
        // Points are drawn in chunks, one after the other from the one random stream; every
        // approach of a chunk is then placed at once (on rayon's threads with the `parallel`
        // feature), and the results are taken in draw order, stopping exactly where drawing one
        // point at a time would have stopped. So the candidates and the counts do not depend on
        // the chunking or the number of threads.
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut out = Vec::with_capacity(initial_capacity(n));
        let mut stats = SampleStats::default();
        let rotations = self.config.rotations.max(1);
        let max_draws = n.saturating_mul(50).max(1000);
        let mut drawn = 0usize;
        'chunks: while out.len() < n && stats.points_drawn < max_draws {
            // Enough points that the chunk likely finishes the job, in bounded memory.
            let want = ((n - out.len()) * 2 / rotations + 4).min(1024).min(max_draws - drawn);
            let chunk: Vec<Draw> = (0..want)
                .map(|_| {
                    self.sample_pair(&mut rng).map(|(centre, axis, width)| {
                        let offset = rng.random::<f32>();
                        PairDraw { centre, axis, width, offset }
                    })
                })
                .collect();
            drawn += chunk.len();
            let jobs: Vec<(usize, usize)> = chunk
                .iter()
                .enumerate()
                .filter(|(_, d)| d.is_ok())
                .flat_map(|(i, _)| (0..rotations).map(move |k| (i, k)))
                .collect();
            let placed = crate::check::map_in_order(&jobs, |_, &(i, k)| match &chunk[i] {
                Ok(pair) => self.place(pair.centre, pair.axis, self.approach(pair, k, rotations), pair.width),
                Err(r) => Err(*r),
            });
            let mut placed = placed.into_iter();
            for draw in &chunk {
                if out.len() >= n || stats.points_drawn >= max_draws {
                    break 'chunks;
                }
                stats.points_drawn += 1;
                if let Err(r) = draw {
                    stats.reject(*r);
                    continue;
                }
                stats.pairs += 1;
                for result in placed.by_ref().take(rotations) {
                    if out.len() >= n {
                        continue; // the serial sampler stops trying here
                    }
                    stats.approaches += 1;
                    match result {
                        Ok(p) => {
                            stats.depth_fitted += usize::from(p.fitted);
                            stats.backed_off += usize::from(p.backed_off);
                            out.push(p.grasp);
                        }
                        Err(r) => stats.reject(r),
                    }
                }
            }
        }
        stats.returned = out.len();
        (out, stats)
    }

    /// The `k`-th of `rotations` approach directions about a pair's closing axis.
    fn approach(&self, pair: &PairDraw, k: usize, rotations: usize) -> Vec3 {
        let u = pair.axis.any_orthonormal_vector();
        let v = pair.axis.cross(u);
        let (start, arc) = self.approach_arc(u, v);
        let theta = start + (pair.offset + k as f32) / rotations as f32 * arc;
        (u * theta.cos() + v * theta.sin()).normalize()
    }

    /// The angles `[start, start + arc]` of the approaches `u·cos θ + v·sin θ` to draw: the
    /// whole circle without a table; with one (and placing on), the half that does not point
    /// up, away from the table (the hand would come from below it).
    fn approach_arc(&self, u: Vec3, v: Vec3) -> (f32, f32) {
        use std::f32::consts::{FRAC_PI_2, PI, TAU};
        if self.table.is_none() || !self.config.place {
            return (0.0, TAU);
        }
        // a_z(θ) = R·cos(θ − φ) in the world; a_z ≤ 0 on [φ + π/2, φ + 3π/2].
        let (uz, vz) = ((self.world_from_object.rotation * u).z, (self.world_from_object.rotation * v).z);
        if uz.hypot(vz) < 1e-6 {
            return (0.0, TAU); // a vertical closing axis: every approach is level
        }
        (vz.atan2(uz) + FRAC_PI_2, PI)
    }

    /// The nominal reach of the finger tips beyond the closing line.
    fn nominal_depth(&self) -> f32 {
        self.config.depth.unwrap_or(self.gripper.tcp_depth)
    }

    /// The grasp whose finger tips reach `h` beyond the contact midpoint `c` along `approach`:
    /// the pads stay on the closing line (`depth = h`) while `h >= 0`, then the whole hand moves
    /// back (`depth` nominal, centre behind `c`).
    fn grasp_at(&self, c: Vec3, rotation: Quat, approach: Vec3, width: f32, h: f32) -> Grasp {
        let d0 = self.nominal_depth();
        let (centre, depth) = if h >= 0.0 || d0 <= 0.0 { (c, h) } else { (c + approach * (h - d0), d0) };
        let mut g = Grasp::new(Pose::from_parts(centre, rotation), width);
        g.depth = depth;
        g.height = self.gripper.finger.height;
        g
    }

    /// Places one approach (see the type's documentation).
    fn place(&self, c: Vec3, axis: Vec3, approach: Vec3, width: f32) -> Result<Placed, Rejection> {
        let x = axis.cross(approach);
        let rotation = Quat::from_mat3(&Mat3::from_cols(x, axis, approach)).normalize();
        let d0 = self.nominal_depth();
        if !self.config.place {
            return Ok(Placed {
                grasp: self.grasp_at(c, rotation, approach, width, d0),
                fitted: false,
                backed_off: false,
            });
        }
        // Every box of the hand (and of its corridor) with tips at h = 0, in the grasp frame.
        let reference = self.grasp_at(c, rotation, approach, width, 0.0);
        let boxes = self.hand_boxes(&reference);
        // The table bounds the tips' reach: the lowest corner moves by h·a_z with the tips.
        let lowest_h = self.world_from_object.rotation * approach;
        let (mut hi, mut lo) = (d0, -self.config.max_back_off.max(0.0) * self.gripper.finger.length);
        if let Some(table) = self.table {
            let world_from_grasp = self.world_from_object * reference.pose;
            let lowest0 = boxes.iter().map(|(b, _)| lowest_z(&world_from_grasp, b)).fold(f32::INFINITY, f32::min);
            let room = lowest0 - table - TABLE_MARGIN;
            let az = lowest_h.z;
            if az < -1e-6 {
                hi = hi.min(room / -az);
            } else if az > 1e-6 {
                lo = lo.max(-room / az);
            } else if room < 0.0 {
                return Err(Rejection::IntoTable);
            }
            if hi < lo {
                return Err(Rejection::IntoTable);
            }
        }
        let step = self.config.back_off_step.max(1e-4);
        let mut last = Rejection::Collision;
        let mut h = hi;
        while h >= lo - 1e-7 {
            let grasp = self.grasp_at(c, rotation, approach, width, h);
            let world_from_grasp = self.world_from_object * grasp.pose;
            let (hand, corridor): (Vec<_>, Vec<_>) = self.hand_boxes(&grasp).into_iter().partition(|(_, c)| !c);
            if h < 0.0 && !self.between_fingers(&grasp) {
                last = Rejection::Empty;
                break;
            }
            if hand.iter().any(|(b, _)| self.box_hits(&world_from_grasp, b)) {
                last = Rejection::Collision;
            } else if corridor.iter().any(|(b, _)| self.box_hits(&world_from_grasp, b)) {
                last = Rejection::ApproachBlocked;
            } else {
                return Ok(Placed { grasp, fitted: hi < d0 && h == hi, backed_off: h < hi });
            }
            h -= step;
        }
        Err(last)
    }

    /// The gripper's boxes for `grasp` and, flagged `true`, the corridor each sweeps when the
    /// hand backs off by the standoff (as the checks build them), in the grasp frame.
    fn hand_boxes(&self, grasp: &Grasp) -> Vec<(GripperBox, bool)> {
        let boxes = self.gripper.boxes(grasp.width, grasp.depth);
        let s = self.config.approach_standoff;
        let mut out: Vec<(GripperBox, bool)> = boxes.iter().map(|b| (*b, false)).collect();
        if s > 0.0 {
            for b in &boxes {
                let behind = b.pose.translation - Vec3::Z * (b.half_extents.z + s * 0.5);
                out.push((
                    GripperBox {
                        body: b.body,
                        pose: Pose::from_parts(behind, b.pose.rotation),
                        half_extents: Vec3::new(b.half_extents.x, b.half_extents.y, s * 0.5),
                    },
                    true,
                ));
            }
        }
        out
    }

    /// Whether a box of the hand intersects any object of the scene (surface, or buried in a
    /// solid, or swallowing a whole object): the checks' own collision test.
    fn box_hits(&self, world_from_grasp: &Pose, b: &GripperBox) -> bool {
        let world_from_box = *world_from_grasp * b.pose;
        let cuboid = Cuboid::new(b.half_extents);
        self.obstacles.iter().any(|(model, world_from_object)| {
            let object_from_box = world_from_object.inv_mul(&world_from_box);
            cuboid.compute_aabb(&object_from_box).intersects(&model.aabb)
                && !crate::check::parts_hit(model, &object_from_box, &cuboid).is_empty()
        })
    }

    /// Whether the target still lies on the closing line between the fingers of `grasp`.
    fn between_fingers(&self, grasp: &Grasp) -> bool {
        let axis = grasp.closing_axis();
        let start = grasp.pose.translation - axis * (grasp.width * 0.5);
        let ray = Ray::new(start, axis);
        self.object.pieces.iter().any(|p| p.shape.intersects_ray(&p.pose, &ray, grasp.width))
    }

    /// One antipodal contact pair: (centre, closing axis, opening width).
    fn sample_pair(&self, rng: &mut ChaCha8Rng) -> Result<(Vec3, Vec3, f32), Rejection> {
        let s = self.surface.sample_one(rng).ok_or(Rejection::SurfaceMiss)?;
        if self.rests_on_table(s.point, s.normal) {
            return Err(Rejection::OnTable);
        }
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
        let (t, n2) = best.ok_or(Rejection::NoSecondContact)?;
        let p2 = ray.point_at(t);
        let dist = (p2 - s.point).dot(axis);
        if dist < 1e-4 {
            return Err(Rejection::NoSecondContact);
        }
        // The second contact must be antipodal too: its outward normal within the cone of +axis.
        if n2.normalize_or_zero().dot(axis) < half_angle.cos() {
            return Err(Rejection::NotAntipodal);
        }
        if self.rests_on_table(p2, n2.normalize_or_zero()) {
            return Err(Rejection::OnTable);
        }
        let width = dist + 2.0 * self.config.clearance;
        if width > self.gripper.max_width {
            return Err(Rejection::TooWide);
        }
        if width < self.gripper.min_width {
            return Err(Rejection::TooNarrow);
        }
        Ok(((s.point + p2) * 0.5, axis, width))
    }

    /// Whether an object-frame surface point with outward normal `n` touches the table from
    /// above (a face the object stands on).
    fn rests_on_table(&self, p: Vec3, n: Vec3) -> bool {
        let Some(table) = self.table else { return false };
        let world = self.world_from_object.transform_point(p);
        let down = (self.world_from_object.rotation * n).z;
        world.z < table + 2e-3 && down < -0.5
    }
}

/// A drawn antipodal pair with the random offset of its approaches.
struct PairDraw {
    centre: Vec3,
    axis: Vec3,
    width: f32,
    offset: f32,
}

/// One drawn surface point: a pair, or why it gave none.
type Draw = Result<PairDraw, Rejection>;

/// A placed candidate.
struct Placed {
    grasp: Grasp,
    fitted: bool,
    backed_off: bool,
}

/// The lowest world z of a box of a grasp placed at `world_from_grasp`.
fn lowest_z(world_from_grasp: &Pose, b: &GripperBox) -> f32 {
    let world_from_box = *world_from_grasp * b.pose;
    let m = Mat3::from_quat(world_from_box.rotation);
    let reach: f32 = (0..3).map(|i| m.col(i).z.abs() * b.half_extents[i]).sum();
    world_from_box.translation.z - reach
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
