//! Geometry checks of parallel-jaw grasps against objects and the table.
//!
//! For each candidate (given in the target object's frame) the checks are, in order:
//!
//! 1. **width**: the opening lies within the gripper's limits;
//! 2. **collision**: the open gripper's boxes (fingers, palm, extras) against every object of the
//!    scene and the table (parry intersection tests; meshes are treated as solids);
//! 3. **approach corridor**: the volume each gripper box sweeps when it backs off by
//!    [`CheckConfig::approach_standoff`] along −approach must be free;
//! 4. **closing contacts**: each finger is swept along the closing axis (parry shape cast) to the
//!    first touch with the target; the contact patch is sampled with rays across the finger's
//!    inner face, giving the contact point (patch centroid), the outward normal and the part;
//! 5. **force closure**: the smallest friction coefficient that closes the two contacts
//!    ([`closure::min_friction`]) and the smallest of graspnetAPI's list 0.2…1.2 that does;
//! 6. **torque arm**: the offset of the grasp centre from the object's centre of mass along its
//!    principal axes, and the distance from the centre of mass to the contact line.
//!
//! Every failed check adds a [`Reason`]; a candidate passes when there is none.
//!
//! ```
//! use gtpfa::{assets, check::{check_grasp, CheckConfig, Reason}, grasp::Grasp, gripper::Gripper};
//! use gtpfa::math::{pose_from_axes, Vec3};
//! let task = assets::task("pick-cube").unwrap();
//! // Top-down on the 4 cm cube, closing along object x, 6 cm open.
//! let pose = pose_from_axes(Vec3::Y, Vec3::X, -Vec3::Z, Vec3::ZERO);
//! let g = Grasp { depth: 0.01, ..Grasp::new(pose, 0.06) };
//! let r = check_grasp(&task.scene, task.target, &Gripper::panda(), &g, &CheckConfig::default());
//! assert!(r.pass, "{:?}", r.reasons);
//! assert_eq!(r.mu_graspnet, Some(0.2));
//! // The same grasp 5 cm open is too narrow for the cube: the fingers cut it.
//! let narrow = Grasp { width: 0.03, ..g };
//! let r = check_grasp(&task.scene, task.target, &Gripper::panda(), &narrow, &CheckConfig::default());
//! assert!(r.reasons.contains(&Reason::CollisionObject));
//! ```

pub mod closure;
mod near;
mod reason;

use std::collections::BTreeMap;

use parry3d::bounding_volume::{Aabb, BoundingVolume};
use parry3d::query::{self, PointQuery, Ray};
use parry3d::shape::{Cuboid, HalfSpace, Shape};
use serde::{Deserialize, Serialize};

pub use reason::Reason;

use crate::grasp::Grasp;
use crate::gripper::{Gripper, GripperBody, GripperBox};
use crate::math::{Pose, Vec3};
use crate::object::{ObjectModel, Piece};
use crate::scene::Scene;

use near::NearTriangles;

/// How `s_base` is computed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BaseScore {
    /// From the checks: `0.75·(1 − μ_min/μ_max) + 0.25·exp(−torque_arm / object_size)` for
    /// passing candidates, 0 otherwise (see [`geometric_score`]).
    #[default]
    Geometric,
    /// The imported detector score (e.g. GraspNet's), 0 for failing candidates.
    Detector,
}

/// Settings of the checks.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct CheckConfig {
    /// How far behind the grasp the approach corridor reaches, metres (ManiSkill's pre-grasp
    /// offset is 0.05 m).
    pub approach_standoff: f32,
    /// Skip the corridor check.
    pub check_approach: bool,
    /// Friction coefficients tried, ascending (graspnetAPI's list by default).
    pub friction_list: Vec<f32>,
    /// Rays across each finger's inner face (along height × along length) for the contact patch.
    pub patch_rays: [usize; 2],
    /// Points within this distance of the first touch belong to the contact patch, metres.
    pub patch_tolerance: f32,
    /// How `s_base` is computed.
    pub base_score: BaseScore,
}

impl Default for CheckConfig {
    fn default() -> Self {
        Self {
            approach_standoff: 0.05,
            check_approach: true,
            friction_list: closure::GRASPNET_FRICTION_LIST.to_vec(),
            patch_rays: [5, 9],
            patch_tolerance: 1e-3,
            base_score: BaseScore::Geometric,
        }
    }
}

/// What a gripper box hit.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Obstacle {
    /// A part of the target object.
    Target {
        /// Part name.
        part: String,
    },
    /// Another scene object.
    Other {
        /// Index in the scene.
        object: usize,
        /// Part name.
        part: String,
    },
    /// The table.
    Table,
}

/// One collision of a gripper body.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Collision {
    /// Which gripper body.
    pub body: GripperBody,
    /// With what.
    pub with: Obstacle,
}

/// Where a finger meets the object while closing (object frame).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Contact {
    /// Which finger.
    pub finger: GripperBody,
    /// Contact point (patch centroid), object frame.
    pub point: Vec3,
    /// Outward surface normal at the contact, object frame.
    pub normal: Vec3,
    /// Part name.
    pub part: String,
    /// How far the finger travelled from the open width before touching, metres.
    pub travel: f32,
    /// Whether the contact lies on the finger's pad.
    pub on_pad: bool,
    /// Number of patch rays that touched (0: an edge or point contact found by the sweep only).
    pub patch_rays: usize,
}

/// The result of all checks for one candidate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GraspReport {
    /// Index of the candidate in its batch.
    pub index: usize,
    /// Passed every check.
    pub pass: bool,
    /// Every failed check.
    pub reasons: Vec<Reason>,
    /// Collisions of the open gripper.
    pub collisions: Vec<Collision>,
    /// What blocks the approach corridor.
    pub approach_blocked_by: Vec<Collision>,
    /// Closing contacts (0, 1 or 2).
    pub contacts: Vec<Contact>,
    /// Distance between the two contacts along the closing axis (the closed width), metres.
    pub closed_width: Option<f32>,
    /// Smallest friction coefficient that closes the two contacts.
    pub mu_min: Option<f32>,
    /// Smallest coefficient of the friction list that closes (graspnetAPI-comparable).
    pub mu_graspnet: Option<f32>,
    /// Grasp centre minus centre of mass, in the object's principal axes (long axis first).
    pub com_offset: Option<Vec3>,
    /// Distance from the centre of mass to the contact line, metres.
    pub torque_arm: Option<f32>,
    /// Approach direction in the world frame.
    pub approach_world: Vec3,
    /// Grasp centre in the world frame.
    pub centre_world: Vec3,
    /// Base quality score, see [`BaseScore`].
    pub s_base: f32,
}

impl GraspReport {
    /// One line for people: `pass` or the failed checks in words.
    pub fn summary(&self) -> String {
        if self.pass {
            return format!("pass (μ_min {:.2})", self.mu_min.unwrap_or(f32::NAN));
        }
        let mut parts: Vec<String> = self.reasons.iter().map(|r| r.describe().to_owned()).collect();
        if let Some(c) = self.collisions.first() {
            let what = match &c.with {
                Obstacle::Target { part } => format!("part `{part}`"),
                Obstacle::Other { object, part } => format!("object {object} part `{part}`"),
                Obstacle::Table => "the table".into(),
            };
            parts.push(format!("first collision: {:?} with {what}", c.body));
        }
        parts.join("; ")
    }
}

/// Per-reason counts of a batch.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Candidates checked.
    pub total: usize,
    /// Candidates that passed.
    pub passed: usize,
    /// How many candidates failed each check (a candidate may count under several).
    pub reason_counts: BTreeMap<Reason, usize>,
}

impl Summary {
    /// Counts the reports.
    pub fn of(reports: &[GraspReport]) -> Self {
        let mut s = Self { total: reports.len(), ..Self::default() };
        for r in reports {
            if r.pass {
                s.passed += 1;
            }
            for reason in &r.reasons {
                *s.reason_counts.entry(*reason).or_default() += 1;
            }
        }
        s
    }
}

/// Checks a batch of grasps given in the frame of `scene.objects[target]`.
///
/// With the `parallel` feature (native targets), the candidates are checked on rayon's threads;
/// the reports are the same, in the same order, as one thread gives.
pub fn check_grasps(
    scene: &Scene,
    target: usize,
    gripper: &Gripper,
    grasps: &[Grasp],
    config: &CheckConfig,
) -> Vec<GraspReport> {
    map_in_order(grasps, |i, g| GraspReport { index: i, ..check_grasp(scene, target, gripper, g, config) })
}

/// `items.iter().enumerate().map(f).collect()`, on rayon's threads with the `parallel` feature
/// (native targets only): the same values in the same order either way.
#[cfg(all(feature = "parallel", not(target_arch = "wasm32")))]
pub(crate) fn map_in_order<T: Sync, R: Send>(items: &[T], f: impl Fn(usize, &T) -> R + Sync + Send) -> Vec<R> {
    use rayon::prelude::*;
    items.par_iter().enumerate().map(|(i, x)| f(i, x)).collect()
}

/// `(a(), b())`, on two of rayon's threads with the `parallel` feature (native targets only).
#[cfg(all(feature = "parallel", not(target_arch = "wasm32")))]
pub(crate) fn join<A: Send, B: Send>(a: impl FnOnce() -> A + Send, b: impl FnOnce() -> B + Send) -> (A, B) {
    rayon::join(a, b)
}

/// `(a(), b())` (single-threaded build).
#[cfg(not(all(feature = "parallel", not(target_arch = "wasm32"))))]
pub(crate) fn join<A: Send, B: Send>(a: impl FnOnce() -> A + Send, b: impl FnOnce() -> B + Send) -> (A, B) {
    (a(), b())
}

/// `items.iter().enumerate().map(f).collect()` (single-threaded build).
#[cfg(not(all(feature = "parallel", not(target_arch = "wasm32"))))]
pub(crate) fn map_in_order<T: Sync, R: Send>(items: &[T], f: impl Fn(usize, &T) -> R + Sync + Send) -> Vec<R> {
    items.iter().enumerate().map(|(i, x)| f(i, x)).collect()
}

/// Checks one grasp given in the frame of `scene.objects[target]`.
///
/// # Panics
/// If `target` is not an index of `scene.objects`.
pub fn check_grasp(
    scene: &Scene,
    target: usize,
    gripper: &Gripper,
    grasp: &Grasp,
    config: &CheckConfig,
) -> GraspReport {
    let placed = &scene.objects[target];
    let object = &*placed.model;
    let world_from_grasp = placed.world_from_object * grasp.pose;
    let mut report = GraspReport {
        index: 0,
        pass: false,
        reasons: vec![],
        collisions: vec![],
        approach_blocked_by: vec![],
        contacts: vec![],
        closed_width: None,
        mu_min: None,
        mu_graspnet: None,
        com_offset: None,
        torque_arm: None,
        approach_world: world_from_grasp.rotation * Vec3::Z,
        centre_world: world_from_grasp.translation,
        s_base: 0.0,
    };
    if grasp.validate(0).is_err() {
        report.reasons.push(Reason::InvalidGrasp);
        return report;
    }
    if grasp.width < gripper.min_width {
        report.reasons.push(Reason::WidthTooSmall);
    }
    if grasp.width > gripper.max_width {
        report.reasons.push(Reason::WidthTooLarge);
    }

    let boxes = gripper.boxes(grasp.width, grasp.depth);
    for b in &boxes {
        let cuboid = Cuboid::new(b.half_extents);
        let pose = world_from_grasp * b.pose;
        report.collisions.extend(hits(scene, target, &pose, &cuboid, b.body));
    }
    for c in &report.collisions {
        let reason = match c.with {
            Obstacle::Target { .. } => Reason::CollisionObject,
            Obstacle::Other { .. } => Reason::CollisionScene,
            Obstacle::Table => Reason::CollisionTable,
        };
        if !report.reasons.contains(&reason) {
            report.reasons.push(reason);
        }
    }

    if config.check_approach && config.approach_standoff > 0.0 {
        let s = config.approach_standoff;
        for b in &boxes {
            // The volume a box sweeps when backing off by `s` along −z, minus the box itself.
            let behind = Pose::from_translation(b.pose.translation - Vec3::Z * (b.half_extents.z + s * 0.5));
            let cuboid = Cuboid::new(Vec3::new(b.half_extents.x, b.half_extents.y, s * 0.5));
            report.approach_blocked_by.extend(hits(scene, target, &(world_from_grasp * behind), &cuboid, b.body));
        }
        if !report.approach_blocked_by.is_empty() {
            report.reasons.push(Reason::ApproachBlocked);
        }
    }

    let finger_hit = report.collisions.iter().any(|c| {
        matches!(c.with, Obstacle::Target { .. })
            && matches!(c.body, GripperBody::LeftFinger | GripperBody::RightFinger)
    });
    if !finger_hit {
        for b in boxes.iter().filter(|b| matches!(b.body, GripperBody::LeftFinger | GripperBody::RightFinger)) {
            if let Some(c) = closing_contact(object, gripper, grasp, b, config) {
                report.contacts.push(c);
            }
        }
        match report.contacts.len() {
            0 => report.reasons.push(Reason::Empty),
            1 => report.reasons.push(Reason::SingleContact),
            _ => {}
        }
    }

    if let [c1, c2] = report.contacts.as_slice() {
        let axis = grasp.closing_axis();
        report.closed_width = Some((c2.point - c1.point).dot(axis).abs());
        let mu = closure::min_friction(c1.point, c1.normal, c2.point, c2.normal);
        report.mu_graspnet = closure::smallest_closing(c1.point, c1.normal, c2.point, c2.normal, &config.friction_list);
        report.mu_min = mu.is_finite().then_some(mu);
        if report.mu_graspnet.is_none() {
            report.reasons.push(Reason::NoForceClosure);
        }
        let centre = (c1.point + c2.point) * 0.5;
        let com = object.com();
        report.com_offset = Some(object.principal_axes().transpose() * (centre - com));
        let line = (c2.point - c1.point).normalize_or_zero();
        report.torque_arm = Some((com - c1.point).cross(line).length());
    }

    report.pass = report.reasons.is_empty();
    report.s_base = match config.base_score {
        _ if !report.pass => 0.0,
        BaseScore::Geometric => geometric_score(&report, object, config),
        BaseScore::Detector => grasp.score,
    };
    report
}

/// The geometric base score of a passing candidate, in [0, 1]:
/// `0.75·(1 − μ_min/μ_max) + 0.25·exp(−torque_arm / r)`, where `μ_max` is the largest friction
/// coefficient considered and `r` is half the diagonal of the object's bounding box. Low
/// required friction and a grasp through the centre of mass score high.
pub fn geometric_score(report: &GraspReport, object: &ObjectModel, config: &CheckConfig) -> f32 {
    let mu_max = config.friction_list.last().copied().unwrap_or(1.2);
    let fc = report.mu_min.map_or(0.0, |mu| (1.0 - mu / mu_max).clamp(0.0, 1.0));
    let size = (object.aabb.maxs - object.aabb.mins).length() * 0.5;
    let com = report.torque_arm.map_or(0.0, |arm| (-arm / size.max(1e-6)).exp());
    0.75 * fc + 0.25 * com
}

/// Everything in the scene a box posed at `world_from_box` intersects.
fn hits(scene: &Scene, target: usize, world_from_box: &Pose, cuboid: &Cuboid, body: GripperBody) -> Vec<Collision> {
    let mut out = Vec::new();
    for (oi, placed) in scene.objects.iter().enumerate() {
        let object_from_box = placed.world_from_object.inv_mul(world_from_box);
        if !cuboid.compute_aabb(&object_from_box).intersects(&placed.model.aabb) {
            continue;
        }
        for part in parts_hit(&placed.model, &object_from_box, cuboid) {
            let part = placed.model.part_name(part).to_owned();
            let with = if oi == target { Obstacle::Target { part } } else { Obstacle::Other { object: oi, part } };
            out.push(Collision { body, with });
        }
    }
    if let Some(table) = scene.table {
        let plane = HalfSpace::new(Vec3::Z);
        let table_pose = Pose::from_translation(Vec3::new(0.0, 0.0, table.height));
        if query::intersection_test(&table_pose, &plane, world_from_box, cuboid).is_ok_and(|r| r.intersecting) {
            out.push(Collision { body, with: Obstacle::Table });
        }
    }
    out
}

/// The parts of `object` a box posed at `object_from_box` intersects (each part once).
pub(crate) fn parts_hit(object: &ObjectModel, object_from_box: &Pose, cuboid: &Cuboid) -> Vec<usize> {
    let box_aabb = cuboid.compute_aabb(object_from_box);
    let mut parts = Vec::new();
    for piece in &object.pieces {
        if parts.contains(&piece.part) || !parry3d::bounding_volume::BoundingVolume::intersects(&box_aabb, &piece.aabb)
        {
            continue;
        }
        let surface = box_meets_surface(piece, object_from_box, cuboid);
        // Meshes are hollow to parry's intersection test: also catch a mesh entirely inside
        // the box (a box buried inside a mesh is caught below).
        let solid = !surface
            && piece.shape.as_trimesh().is_some_and(|tm| {
                tm.vertices()
                    .first()
                    .is_some_and(|v| cuboid.contains_point(object_from_box, piece.pose.transform_point(*v)))
            });
        if surface || solid {
            parts.push(piece.part);
        }
    }
    // A box buried inside a mesh meets none of its parts' (open) surfaces: the part it is
    // buried in is the one whose triangles are nearest (the mesh's whole closed volume decides).
    if let Some(p) = object.buried_part(object_from_box.translation)
        && !parts.contains(&p)
    {
        parts.push(p);
    }
    parts
}

/// Whether a box posed at `object_from_box` meets the surface of `piece`: parry's
/// intersection test, the same answer, with a faster walk over a mesh's triangles.
fn box_meets_surface(piece: &Piece, object_from_box: &Pose, cuboid: &Cuboid) -> bool {
    match piece.shape.as_trimesh() {
        Some(mesh) => near::mesh_intersects_box(mesh, &piece.pose.inv_mul(object_from_box), cuboid),
        None => {
            query::intersection_test(&piece.pose, &*piece.shape, object_from_box, cuboid).is_ok_and(|r| r.intersecting)
        }
    }
}

/// Gap below which a sweeping finger counts as touching, metres.
const TOUCH_GAP: f32 = 1e-5;

/// How far around a finger's sweep the triangles of a mesh are gathered, metres. The sweep finds
/// the first touch on them exactly, and at the touch the nearest triangle (the one parry's contact
/// query answers with) is among them; more than that only costs time.
const NEAR_MARGIN: f32 = 0.0001;

/// How far ahead of a sweeping finger its triangles are gathered at a time, metres.
const NEAR_WINDOW: f32 = 0.004;

/// Whether `aabb` (object frame) comes within `margin` of the box of half extents `half` posed
/// at `object_from_box`, swept along its own `y` axis over shifts `[lo, hi]`.
fn sweep_meets_aabb(object_from_box: &Pose, half: Vec3, (lo, hi): (f32, f32), margin: f32, aabb: &Aabb) -> bool {
    let axes = crate::math::Mat3::from_quat(object_from_box.rotation);
    let mid = (lo + hi) * 0.5;
    let h = half + Vec3::new(0.0, (hi - lo) * 0.5, 0.0) + Vec3::splat(margin);
    let centre = object_from_box.translation + axes.y_axis * mid;
    let e = aabb.half_extents();
    let d = centre - aabb.center();
    let (a, b, c) = (axes.x_axis, axes.y_axis, axes.z_axis);
    let radius = a.abs() * h.x + b.abs() * h.y + c.abs() * h.z;
    !d.abs().cmpgt(e + radius).any()
        && a.dot(d).abs() <= h.x + a.abs().dot(e)
        && b.dot(d).abs() <= h.y + b.abs().dot(e)
        && c.dot(d).abs() <= h.z + c.abs().dot(e)
}

/// How far a box posed at `object_from_box` can move along unit `dir` before it touches
/// `piece`, up to `max_travel`: conservative advancement on parry's exact distance (a step of
/// the current gap never overshoots), then the contact point and outward normal on the piece.
fn first_touch(
    object_from_box: &Pose,
    dir: Vec3,
    cuboid: &Cuboid,
    piece: &Piece,
    max_travel: f32,
) -> Option<(f32, Vec3, Vec3)> {
    let mut t = 0.0_f32;
    for _ in 0..64 {
        let pose = Pose::from_parts(object_from_box.translation + dir * t, object_from_box.rotation);
        let gap = query::distance(&pose, cuboid, &piece.pose, &*piece.shape).ok()?.distance;
        if gap <= TOUCH_GAP {
            let c = query::contact(&pose, cuboid, &piece.pose, &*piece.shape, 1e-3).ok()??;
            return Some((t, c.point2, c.normal2));
        }
        t += gap;
        if t > max_travel {
            return None;
        }
    }
    None
}

/// [`first_touch`] for a mesh piece: the triangles near the box ([`NearTriangles`]) are gathered a
/// short window of the travel at a time, and the first touch is found exactly on them by the
/// moving separating-axis test: the travel at which the box meets a triangle (the advancement of
/// other pieces stops up to [`TOUCH_GAP`] short of it; the checks' tolerances are far larger).
/// The contact point and normal are then parry's, at that pose, on the same triangles. The
/// box's own `y` is `sign·dir`; `sweep` its shifts over the whole travel the caller allows.
#[allow(clippy::too_many_arguments)]
fn first_touch_mesh(
    object_from_box: &Pose,
    dir: Vec3,
    sign: f32,
    sweep: (f32, f32),
    cuboid: &Cuboid,
    piece: &Piece,
    mesh: &parry3d::shape::TriMesh,
    max_travel: f32,
) -> Option<(f32, Vec3, Vec3)> {
    let piece_from_box = piece.pose.inv_mul(object_from_box);
    let end = (sweep.1 - sweep.0).min(max_travel);
    // The triangles within the margin of the box swept over travels `[t0, t1]` hold every
    // triangle the box meets there: a touch found at most `t1` is the first.
    let mut t0 = 0.0_f32;
    loop {
        let t1 = (t0 + NEAR_WINDOW).min(end);
        let shifts = if sign > 0.0 { (t0, t1) } else { (-t1, -t0) };
        let mut near = NearTriangles::gather(mesh, &piece_from_box, cuboid.half_extents, shifts, NEAR_MARGIN);
        if let Some(t) = near.time_of_impact(sign, t1) {
            let pose = Pose::from_parts(object_from_box.translation + dir * t, object_from_box.rotation);
            let c = near.contact(&pose, &piece.pose, cuboid, sign * t, 1e-3)?;
            return Some((t, c.point2, c.normal2));
        }
        if t1 >= end {
            return None;
        }
        t0 = t1;
    }
}

/// Patch normals within 2° of their mean make a flat patch.
const PLANAR_COS: f32 = 0.999_39;

/// Sweeps a finger box along its closing direction and samples the contact patch.
fn closing_contact(
    object: &ObjectModel,
    gripper: &Gripper,
    grasp: &Grasp,
    finger: &GripperBox,
    config: &CheckConfig,
) -> Option<Contact> {
    // Left finger (at −y) closes towards +y, right towards −y.
    let dir_grasp = if finger.body == GripperBody::LeftFinger { Vec3::Y } else { -Vec3::Y };
    let max_travel = grasp.width * 0.5;
    let object_from_finger = grasp.pose * finger.pose;
    let dir = grasp.pose.rotation * dir_grasp;
    let cuboid = Cuboid::new(finger.half_extents);

    // The finger's own y is `sign·dir`; its sweep covers shifts `sign·[0, max_travel]` along it.
    let sign = if finger.body == GripperBody::LeftFinger { 1.0 } else { -1.0 };
    let sweep = if sign > 0.0 { (0.0, max_travel) } else { (-max_travel, 0.0) };

    // First touch over all pieces. A piece farther than the touch gap from the whole sweep is
    // never touched.
    let mut first: Option<(f32, Vec3, Vec3, usize)> = None;
    for piece in &object.pieces {
        if !sweep_meets_aabb(&object_from_finger, finger.half_extents, sweep, 1e-4, &piece.aabb) {
            continue;
        }
        let limit = first.map_or(max_travel, |f| f.0);
        let touch = match piece.shape.as_trimesh() {
            Some(mesh) => first_touch_mesh(&object_from_finger, dir, sign, sweep, &cuboid, piece, mesh, limit),
            None => first_touch(&object_from_finger, dir, &cuboid, piece, limit),
        };
        if let Some((t, p, n)) = touch
            && first.is_none_or(|f| t < f.0)
        {
            first = Some((t, p, n, piece.part));
        }
    }
    let (travel, witness, witness_normal, witness_part) = first?;

    // Contact patch: rays from the inner face along the closing direction, kept when they touch
    // within `patch_tolerance` of the first touch.
    let [nx, nz] = config.patch_rays;
    let h = finger.half_extents;
    let inner_y = finger.pose.translation.y + if finger.body == GripperBody::LeftFinger { h.y } else { -h.y };
    let mut hits: Vec<(Vec3, Vec3, usize)> = Vec::new();
    let limit = travel + config.patch_tolerance;
    // Only pieces that meet the volume the rays cover (the inner face swept by `limit`) can be
    // hit.
    let face = Pose::from_parts(
        grasp.pose.transform_point(Vec3::new(0.0, inner_y, finger.pose.translation.z)),
        grasp.pose.rotation,
    );
    let face_sweep = if sign > 0.0 { (0.0, limit) } else { (-limit, 0.0) };
    let face_half = Vec3::new(h.x, 0.0, h.z);
    let ray_pieces: Vec<&Piece> =
        object.pieces.iter().filter(|p| sweep_meets_aabb(&face, face_half, face_sweep, 1e-4, &p.aabb)).collect();
    for i in 0..nx.max(1) {
        for k in 0..nz.max(1) {
            let fx = if nx > 1 { i as f32 / (nx - 1) as f32 * 2.0 - 1.0 } else { 0.0 };
            let fz = if nz > 1 { k as f32 / (nz - 1) as f32 * 2.0 - 1.0 } else { 0.0 };
            // Stay a hair inside the face so rays along an edge still count.
            let local = Vec3::new(fx * h.x * 0.999, inner_y, finger.pose.translation.z + fz * h.z * 0.999);
            let origin = grasp.pose.transform_point(local);
            let ray = Ray::new(origin, dir);
            let mut best: Option<(f32, Vec3, usize)> = None;
            for piece in &ray_pieces {
                if let Some(hit) = piece.shape.cast_ray_and_get_normal(&piece.pose, &ray, limit, true)
                    && best.is_none_or(|b| hit.time_of_impact < b.0)
                {
                    best = Some((hit.time_of_impact, hit.normal, piece.part));
                }
            }
            if let Some((t, n, part)) = best
                && t <= limit
                && n.length() > 1e-6
            {
                hits.push((ray.point_at(t), n.normalize(), part));
            }
        }
    }
    // A flat patch (a face against the pad): its centroid and common normal. Otherwise (curved
    // surface, edge, vertex) the sweep's exact first-touch point and normal.
    let mean_n = hits.iter().fold(Vec3::ZERO, |a, h| a + h.1).normalize_or_zero();
    let flat = hits.len() >= 2 && hits.iter().all(|h| h.1.dot(mean_n) > PLANAR_COS);
    let (point, normal, part) = if flat {
        let mut votes: BTreeMap<usize, usize> = BTreeMap::new();
        for h in &hits {
            *votes.entry(h.2).or_default() += 1;
        }
        let part = votes.iter().max_by_key(|(_, v)| **v).map_or(witness_part, |(p, _)| *p);
        let centroid = hits.iter().fold(Vec3::ZERO, |a, h| a + h.0) / hits.len() as f32;
        (centroid, mean_n, part)
    } else {
        let n = witness_normal.normalize_or_zero();
        (witness, if n == Vec3::ZERO { mean_n } else { n }, witness_part)
    };
    let count = hits.len();
    let z = grasp.pose.inverse_transform_point(point).z;
    let pad = gripper.pad_length();
    let on_pad = z >= grasp.depth - pad - 1e-4 && z <= grasp.depth + 1e-4;
    Some(Contact {
        finger: finger.body,
        point,
        normal,
        part: object.part_name(part).to_owned(),
        travel,
        on_pad,
        patch_rays: count,
    })
}
