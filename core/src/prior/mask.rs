//! Region masks: a grounded prior evaluated on candidates → keep / drop / buffer.
//!
//! A candidate is judged by **probes**: its closing contacts (point + part) and the volumes
//! its fingers sweep while closing (from the open width to the contact, or to the centre when
//! a finger meets nothing). A probe is *in* a region when the point lies in it (for part
//! regions: the contact is on that part), or when the swept finger volume intersects it.
//!
//! The decision, in order:
//! 1. any probe in a forbidden region → **drop** (`s_prior = −1`);
//! 2. any geometric rule violated → **drop** (`s_prior = −1`);
//! 3. `require_preferred` and no contact in a preferred region → **drop**;
//! 4. any probe in a buffer region (or within `buffer_margin` of a forbidden one) →
//!    **buffer** (`s_prior = −0.5`);
//! 5. otherwise **keep**, with `s_prior` = the fraction of contacts in a preferred region
//!    (1 when both are, 0.5 for one, 0 for none or when no region is preferred).

use parry3d::bounding_volume::{Aabb, BoundingVolume};
use parry3d::query::{self, PointQuery};
use parry3d::shape::{Ball, Cuboid, HalfSpace, Shape};
use serde::{Deserialize, Serialize};

use std::collections::BTreeMap;

use super::region::{GeometricRule, GroundedPrior, Region, SurfaceSide};
use crate::check::GraspReport;
use crate::error::{Error, Location, Result};
use crate::grasp::Grasp;
use crate::gripper::{Gripper, GripperBody};
use crate::math::{Pose, Vec3};
use crate::object::ObjectModel;
use crate::scene::Table;

/// The decision for one candidate.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// Task-compatible.
    Keep,
    /// Near a forbidden region: kept with a penalty.
    Buffer,
    /// Task-incompatible.
    Drop,
}

/// A candidate's prior verdict, score and the rule that decided, in words.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PriorVerdict {
    /// Keep, buffer or drop.
    pub verdict: Verdict,
    /// Prior score in [−1, 1].
    pub s_prior: f32,
    /// Short code of the deciding rule (`forbidden_region`, `approach_cone`, …, `preferred`,
    /// `neutral`).
    pub code: String,
    /// Sentence for people: `dropped: left contact on part \`hook\` (forbidden region part \`hook\`)`.
    pub reason: String,
}

/// The object a prior is evaluated on: the model, its pose and the table.
#[derive(Clone, Copy, Debug)]
pub struct PriorScene<'a> {
    /// The object.
    pub object: &'a ObjectModel,
    /// `world_from_object`.
    pub world_from_object: Pose,
    /// The table, if any.
    pub table: Option<Table>,
}

/// A grounded prior checked against an object: every part and mark exists.
#[derive(Clone, Debug)]
pub struct CompiledPrior {
    prior: GroundedPrior,
    /// Convex-hull planes of the parts that [`Region::Surface`] regions name.
    hulls: BTreeMap<usize, Vec<(Vec3, f32)>>,
    /// Per-rule enable switches (same order as `prior.rules`).
    pub rule_enabled: Vec<bool>,
}

impl CompiledPrior {
    /// Validates `prior` against `object`: part names, mark ids, intervals, margins.
    pub fn new(prior: GroundedPrior, object: &ObjectModel) -> Result<Self> {
        let check_region = |r: &Region, field: &str| validate_region(r, object, &prior, field, 0);
        for r in &prior.preferred {
            check_region(r, "preferred")?;
        }
        for r in &prior.forbidden {
            check_region(r, "forbidden")?;
        }
        for r in &prior.buffer {
            check_region(r, "buffer")?;
        }
        for r in prior.marks.values() {
            check_region(r, "marks")?;
        }
        for rule in &prior.rules {
            if let GeometricRule::ContactsNotOn { part } = rule {
                object.part_index(part)?;
            }
            if let GeometricRule::ApproachCone { axis, max_angle_deg } = rule
                && (Vec3::from(*axis).length() < 1e-6 || !max_angle_deg.is_finite())
            {
                return Err(Error::invalid(loc("rules"), "approach_cone needs a non-zero axis and a finite angle"));
            }
        }
        if !(prior.buffer_margin.is_finite() && prior.buffer_margin >= 0.0) {
            return Err(Error::invalid(loc("buffer_margin"), "buffer_margin must be finite and >= 0"));
        }
        let n = prior.rules.len();
        let mut hulls = BTreeMap::new();
        let mut surface_parts = Vec::new();
        for r in prior.preferred.iter().chain(&prior.forbidden).chain(&prior.buffer).chain(prior.marks.values()) {
            surface_parts_of(r, &mut surface_parts);
        }
        for name in surface_parts {
            let k = object.part_index(&name)?;
            hulls.entry(k).or_insert_with(|| super::parts::hull_planes(object, k));
        }
        Ok(Self { prior, hulls, rule_enabled: vec![true; n] })
    }

    /// Whether a point of the object (object frame) lies in `region`; `part` is the part the
    /// point lies on (`None`: on no part, e.g. a grasp centre). The same test the verdicts use
    /// for contacts; `region` may be any region of this prior (or one built from the same parts).
    ///
    /// ```
    /// use gtpfa::prior::{CompiledPrior, GroundedPrior, Region};
    /// use gtpfa::object::Axis;
    /// use gtpfa::math::Vec3;
    /// let tool = gtpfa::assets::object("l_tool").unwrap();
    /// let prior = CompiledPrior::new(GroundedPrior::default(), &tool).unwrap();
    /// let rear = Region::part_along("handle", Axis::X, 0.0, 0.5);
    /// let handle = tool.part_index("handle").ok();
    /// assert!(prior.region_contains_point(&tool, &rear, Vec3::new(0.02, 0.025, 0.0), handle));
    /// assert!(!prior.region_contains_point(&tool, &rear, Vec3::new(0.12, 0.025, 0.0), handle));
    /// ```
    pub fn region_contains_point(&self, object: &ObjectModel, region: &Region, p: Vec3, part: Option<usize>) -> bool {
        let mut hulls = std::borrow::Cow::Borrowed(&self.hulls);
        let mut names = Vec::new();
        surface_parts_of(region, &mut names);
        for name in names {
            if let Ok(k) = object.part_index(&name)
                && !hulls.contains_key(&k)
            {
                hulls.to_mut().insert(k, super::parts::hull_planes(object, k));
            }
        }
        let ctx = Ctx { object, prior: &self.prior, hulls: &hulls };
        contains(&ctx, region, Target::Point(p, part), 0.0, 0)
    }

    /// The grounded prior.
    pub fn prior(&self) -> &GroundedPrior {
        &self.prior
    }

    /// Evaluates one candidate (object frame) with its geometry report.
    pub fn evaluate(
        &self,
        scene: &PriorScene<'_>,
        gripper: &Gripper,
        grasp: &Grasp,
        report: &GraspReport,
    ) -> PriorVerdict {
        let object = scene.object;
        let probes = probes(object, gripper, grasp, report);
        let p = &self.prior;

        for region in &p.forbidden {
            if let Some(what) = probes.iter().find(|pr| self.probe_in(object, region, pr, 0.0)) {
                return drop(
                    "forbidden_region",
                    format!("{} in forbidden region {}", what.describe(), region.describe()),
                );
            }
        }
        for (rule, on) in p.rules.iter().zip(&self.rule_enabled) {
            if *on && let Some(why) = rule_violation(rule, scene, grasp, report) {
                return drop(rule.code(), why);
            }
        }
        let contacts: Vec<&Probe> = probes.iter().filter(|p| matches!(p.point, Some((_, Some(_))))).collect();
        let preferred_hits =
            contacts.iter().filter(|pr| p.preferred.iter().any(|r| self.probe_in(object, r, pr, 0.0))).count();
        if p.require_preferred && !p.preferred.is_empty() && preferred_hits == 0 {
            return drop("not_preferred", "no contact in a preferred region".into());
        }
        let buffered = probes.iter().find_map(|pr| {
            p.buffer.iter().find(|r| self.probe_in(object, r, pr, 0.0)).map(|r| (pr, r.describe())).or_else(|| {
                (p.buffer_margin > 0.0)
                    .then(|| p.forbidden.iter().find(|r| self.probe_in(object, r, pr, p.buffer_margin)))
                    .flatten()
                    .map(|r| (pr, format!("within {:.0} mm of {}", p.buffer_margin * 1e3, r.describe())))
            })
        });
        if let Some((pr, what)) = buffered {
            return PriorVerdict {
                verdict: Verdict::Buffer,
                s_prior: -0.5,
                code: "buffer_region".into(),
                reason: format!("buffer: {} in buffer region {what}", pr.describe()),
            };
        }
        let s_prior = if p.preferred.is_empty() || contacts.is_empty() {
            0.0
        } else {
            preferred_hits as f32 / contacts.len().max(2) as f32
        };
        let (code, reason) = if preferred_hits > 0 {
            ("preferred", format!("kept: {preferred_hits} contact(s) in a preferred region"))
        } else {
            ("neutral", "kept: no rule applies".to_owned())
        };
        PriorVerdict { verdict: Verdict::Keep, s_prior, code: code.into(), reason }
    }

    fn probe_in(&self, object: &ObjectModel, region: &Region, probe: &Probe, margin: f32) -> bool {
        let ctx = Ctx { object, prior: &self.prior, hulls: &self.hulls };
        probe.target().is_some_and(|t| contains(&ctx, region, t, margin, 0))
    }
}

fn drop(code: &str, why: String) -> PriorVerdict {
    PriorVerdict { verdict: Verdict::Drop, s_prior: -1.0, code: code.into(), reason: format!("dropped: {why}") }
}

fn loc(field: &str) -> Location {
    Location { row: None, field: Some(field.into()) }
}

const MAX_DEPTH: usize = 16;

/// How far a point's projection onto a region's box may land from a point inside it by
/// rounding, metres.
const SURFACE_TOLERANCE: f32 = 1e-6;

fn validate_region(r: &Region, object: &ObjectModel, prior: &GroundedPrior, field: &str, depth: usize) -> Result<()> {
    if depth > MAX_DEPTH {
        return Err(Error::invalid(loc(field), "regions nest too deeply (or a mark refers to itself)"));
    }
    let finite = |v: &[f32]| v.iter().all(|x| x.is_finite());
    match r {
        Region::Part { part, along } => {
            object.part_index(part)?;
            if let Some(a) = along
                && !(finite(&[a.from, a.to]) && 0.0 <= a.from && a.from <= a.to && a.to <= 1.0)
            {
                return Err(Error::invalid(
                    loc(field),
                    format!("part `{part}`: interval {}..{} must satisfy 0 <= from <= to <= 1", a.from, a.to),
                ));
            }
        }
        Region::Mark { id } => match prior.marks.get(id) {
            Some(inner) => validate_region(inner, object, prior, field, depth + 1)?,
            None => {
                let known: Vec<String> = prior.marks.keys().map(u32::to_string).collect();
                return Err(Error::unknown(
                    "mark",
                    &id.to_string(),
                    if known.is_empty() { vec!["(no marks)".to_owned()] } else { known },
                ));
            }
        },
        Region::Box { centre, half_extents } => {
            if !(finite(centre) && finite(half_extents) && half_extents.iter().all(|h| *h > 0.0)) {
                return Err(Error::invalid(loc(field), "box region needs finite centre and positive half extents"));
            }
        }
        Region::Sphere { centre, radius } => {
            if !(finite(centre) && radius.is_finite() && *radius > 0.0) {
                return Err(Error::invalid(loc(field), "sphere region needs a finite centre and a positive radius"));
            }
        }
        Region::HalfSpace { normal, offset } => {
            if !(finite(normal) && offset.is_finite() && Vec3::from(*normal).length() > 1e-6) {
                return Err(Error::invalid(loc(field), "half-space region needs a finite, non-zero normal"));
            }
        }
        Region::Union { of } | Region::Intersection { of } => {
            for x in of {
                validate_region(x, object, prior, field, depth + 1)?;
            }
        }
        Region::Surface { part, .. } => {
            object.part_index(part)?;
        }
        Region::Difference { base, minus } => {
            validate_region(base, object, prior, field, depth + 1)?;
            for x in minus {
                validate_region(x, object, prior, field, depth + 1)?;
            }
        }
        Region::Margin { around, margin } => {
            if !(margin.is_finite() && *margin >= 0.0) {
                return Err(Error::invalid(loc(field), "margin must be finite and >= 0"));
            }
            validate_region(around, object, prior, field, depth + 1)?;
        }
    }
    Ok(())
}

/// What a candidate is judged by.
#[derive(Clone, Debug)]
struct Probe {
    finger: GripperBody,
    /// A point (object frame) and the part it lies on (`None` for the grasp centre, which only
    /// geometric regions — marks, boxes, spheres, half-spaces — can contain).
    point: Option<(Vec3, Option<usize>)>,
    /// A swept finger volume (object frame).
    volume: Option<(Pose, Cuboid)>,
    part_name: String,
}

impl Probe {
    fn describe(&self) -> String {
        let side = match self.finger {
            GripperBody::LeftFinger => "left",
            GripperBody::RightFinger => "right",
            _ => "gripper",
        };
        if let Some((_, None)) = self.point {
            "grasp centre".to_owned()
        } else if self.point.is_some() {
            format!("{side} contact on part `{}`", self.part_name)
        } else {
            format!("{side} finger's closing sweep")
        }
    }
}

fn probes(object: &ObjectModel, gripper: &Gripper, grasp: &Grasp, report: &GraspReport) -> Vec<Probe> {
    let mut out = Vec::new();
    for c in &report.contacts {
        let part = object.part_index(&c.part).unwrap_or(0);
        out.push(Probe {
            finger: c.finger,
            point: Some((c.point, Some(part))),
            volume: None,
            part_name: c.part.clone(),
        });
    }
    out.push(Probe {
        finger: GripperBody::Palm,
        point: Some((grasp.centre(), None)),
        volume: None,
        part_name: String::new(),
    });
    for b in gripper.boxes(grasp.width, grasp.depth) {
        let (sign, body) = match b.body {
            GripperBody::LeftFinger => (1.0, b.body),
            GripperBody::RightFinger => (-1.0, b.body),
            _ => continue,
        };
        let travel = report.contacts.iter().find(|c| c.finger == body).map_or(grasp.width * 0.5, |c| c.travel);
        // Box stretched along its closing direction by the travel (the swept volume), shrunk
        // by a hair so that merely touching a neighbouring part does not count.
        let mut h = b.half_extents;
        h.y += travel * 0.5;
        let shrink = 1e-4;
        let h = (h - Vec3::splat(shrink)).max(Vec3::splat(1e-5));
        let centre = b.pose.translation + Vec3::Y * (sign * travel * 0.5);
        let pose = grasp.pose * Pose::from_translation(centre);
        out.push(Probe { finger: body, point: None, volume: Some((pose, Cuboid::new(h))), part_name: String::new() });
    }
    out
}

/// The slab box of a part interval, in the object frame.
pub(crate) fn part_slab(object: &ObjectModel, part: usize, along: &super::region::Along) -> Aabb {
    let mut aabb = Aabb::new_invalid();
    for piece in object.pieces.iter().filter(|p| p.part == part) {
        aabb.merge(&piece.aabb);
    }
    let k = match along.axis {
        crate::object::Axis::X => 0,
        crate::object::Axis::Y => 1,
        crate::object::Axis::Z => 2,
    };
    let (lo, hi) = (aabb.mins[k], aabb.maxs[k]);
    let mut mins = aabb.mins;
    let mut maxs = aabb.maxs;
    mins[k] = lo + (hi - lo) * along.from;
    maxs[k] = lo + (hi - lo) * along.to;
    Aabb::new(mins - Vec3::splat(1e-5), maxs + Vec3::splat(1e-5))
}

fn aabb_shape(a: &Aabb) -> (Pose, Cuboid) {
    (Pose::from_translation(a.center()), Cuboid::new(a.half_extents()))
}

/// What a region is tested against: a point or a swept finger volume (object frame).
#[derive(Clone, Copy, Debug)]
enum Target<'a> {
    /// A point and the part it lies on (`None`: on no part).
    Point(Vec3, Option<usize>),
    /// A cuboid at a pose.
    Volume(&'a Pose, &'a Cuboid),
}

impl Target<'_> {
    /// What the subtracted regions of a [`Region::Difference`] are tested against: the point
    /// itself; for a volume, its centre (a volume partly outside the subtracted regions counts,
    /// approximated by its centre).
    fn for_minus(self) -> Self {
        match self {
            Self::Point(..) => self,
            Self::Volume(pose, _) => Self::Point(pose.translation, None),
        }
    }

    /// Within `margin` of part `k` (optionally only of its interval `along`).
    fn near_part(self, object: &ObjectModel, k: usize, along: Option<&super::region::Along>, margin: f32) -> bool {
        match self {
            Self::Point(p, part) => {
                let on_part = if margin == 0.0 {
                    part == Some(k)
                } else {
                    object.pieces.iter().filter(|pc| pc.part == k).any(|pc| {
                        let proj = pc.shape.project_point(&pc.pose, p, true);
                        (proj.point - p).length() <= margin
                    })
                };
                // A point inside the slab projects onto itself, but through the slab's frame and
                // back, which rounds: the distance comes out a few nanometres instead of 0 for
                // some points (which ones depends on the platform's float code), so compare with
                // a tolerance far below any region's size.
                on_part
                    && along.is_none_or(|a| {
                        let slab = part_slab(object, k, a);
                        let (pose, c) = aabb_shape(&slab);
                        let proj = c.project_point(&pose, p, true);
                        (proj.point - p).length() <= margin + SURFACE_TOLERANCE
                    })
            }
            Self::Volume(pose, c) => {
                let slab_ok = along.is_none_or(|a| {
                    let (sp, sc) = aabb_shape(&part_slab(object, k, a));
                    shape_near(pose, c, &sp, &sc, margin)
                });
                slab_ok
                    && object
                        .pieces
                        .iter()
                        .filter(|pc| pc.part == k)
                        .any(|pc| shape_near(pose, c, &pc.pose, &*pc.shape, margin))
            }
        }
    }

    /// On the `side` of part `k`'s surface (the hull `planes` of the part), within `margin`. A
    /// swept volume is on the outer side when it meets the part, on the inner side when its
    /// centre lies deeper inside the hull than [`SurfaceSide::DEPTH`].
    fn on_side(self, object: &ObjectModel, k: usize, planes: &[(Vec3, f32)], side: SurfaceSide, margin: f32) -> bool {
        if planes.is_empty() {
            // A flat part has no inside: all of it is outer.
            return side == SurfaceSide::Outer && self.near_part(object, k, None, margin);
        }
        match self {
            Self::Point(p, _) => {
                let depth = super::parts::hull_depth(planes, p);
                self.near_part(object, k, None, margin)
                    && match side {
                        SurfaceSide::Outer => depth <= SurfaceSide::DEPTH + margin,
                        SurfaceSide::Inner => depth > SurfaceSide::DEPTH - margin,
                    }
            }
            Self::Volume(pose, _) => {
                let depth = super::parts::hull_depth(planes, pose.translation);
                self.near_part(object, k, None, margin)
                    && match side {
                        SurfaceSide::Outer => true,
                        SurfaceSide::Inner => depth > SurfaceSide::DEPTH - margin,
                    }
            }
        }
    }

    /// Within `margin` of the box `centre ± half_extents`.
    fn near_box(self, centre: Vec3, half_extents: Vec3, margin: f32) -> bool {
        match self {
            Self::Point(p, _) => ((p - centre).abs() - half_extents).max(Vec3::ZERO).length() <= margin,
            Self::Volume(pose, c) => {
                shape_near(pose, c, &Pose::from_translation(centre), &Cuboid::new(half_extents), margin)
            }
        }
    }

    /// Within `margin` of the ball of `radius` around `centre`.
    fn near_sphere(self, centre: Vec3, radius: f32, margin: f32) -> bool {
        match self {
            Self::Point(p, _) => (p - centre).length() <= radius + margin,
            Self::Volume(pose, c) => shape_near(pose, c, &Pose::from_translation(centre), &Ball::new(radius), margin),
        }
    }

    /// Within `margin` of the half-space `n·x <= offset` (`n` of unit length).
    fn near_half_space(self, n: Vec3, offset: f32, margin: f32) -> bool {
        match self {
            Self::Point(p, _) => n.dot(p) <= offset + margin,
            Self::Volume(pose, c) => {
                shape_near(pose, c, &Pose::from_translation(n * offset), &HalfSpace::new(n), margin)
            }
        }
    }
}

impl Probe {
    /// What this probe tests regions with: its point, else its volume.
    fn target(&self) -> Option<Target<'_>> {
        if let Some((p, part)) = self.point {
            return Some(Target::Point(p, part));
        }
        self.volume.as_ref().map(|(pose, cuboid)| Target::Volume(pose, cuboid))
    }
}

/// The parts that [`Region::Surface`] regions in `r` name.
fn surface_parts_of(r: &Region, out: &mut Vec<String>) {
    match r {
        Region::Surface { part, .. } => out.push(part.clone()),
        Region::Union { of } | Region::Intersection { of } => of.iter().for_each(|x| surface_parts_of(x, out)),
        Region::Difference { base, minus } => {
            surface_parts_of(base, out);
            minus.iter().for_each(|x| surface_parts_of(x, out));
        }
        Region::Margin { around, .. } => surface_parts_of(around, out),
        _ => {}
    }
}

/// What the walk over a region tree needs.
struct Ctx<'a> {
    object: &'a ObjectModel,
    prior: &'a GroundedPrior,
    hulls: &'a BTreeMap<usize, Vec<(Vec3, f32)>>,
}

/// Whether `t` lies in `r` grown by `margin`: the one walk over the region tree. Marks resolve
/// through `prior.marks`; nesting deeper than [`MAX_DEPTH`] (a mark cycle) contains nothing.
fn contains(ctx: &Ctx<'_>, r: &Region, t: Target<'_>, margin: f32, depth: usize) -> bool {
    if depth > MAX_DEPTH {
        return false;
    }
    let (object, prior) = (ctx.object, ctx.prior);
    let inner = |r: &Region, t: Target<'_>, margin: f32| contains(ctx, r, t, margin, depth + 1);
    match r {
        Region::Part { part: name, along } => {
            let Ok(k) = object.part_index(name) else { return false };
            t.near_part(object, k, along.as_ref(), margin)
        }
        Region::Mark { id } => prior.marks.get(id).is_some_and(|m| inner(m, t, margin)),
        Region::Box { centre, half_extents } => t.near_box(Vec3::from(*centre), Vec3::from(*half_extents), margin),
        Region::Sphere { centre, radius } => t.near_sphere(Vec3::from(*centre), *radius, margin),
        Region::HalfSpace { normal, offset } => t.near_half_space(Vec3::from(*normal).normalize(), *offset, margin),
        Region::Union { of } => of.iter().any(|x| inner(x, t, margin)),
        Region::Intersection { of } => !of.is_empty() && of.iter().all(|x| inner(x, t, margin)),
        Region::Surface { part, side } => {
            let Ok(k) = object.part_index(part) else { return false };
            let planes = ctx.hulls.get(&k).map_or(&[][..], Vec::as_slice);
            t.on_side(object, k, planes, *side, margin)
        }
        Region::Difference { base, minus } => {
            inner(base, t, margin) && !minus.iter().any(|x| inner(x, t.for_minus(), 0.0))
        }
        Region::Margin { around, margin: m } => inner(around, t, margin + m),
    }
}

fn shape_near(pose: &Pose, c: &Cuboid, other_pose: &Pose, other: &dyn Shape, margin: f32) -> bool {
    if margin == 0.0 {
        query::intersection_test(pose, c, other_pose, other).is_ok_and(|r| r.intersecting)
    } else {
        query::distance(pose, c, other_pose, other).is_ok_and(|d| d.distance <= margin)
    }
}

fn rule_violation(rule: &GeometricRule, scene: &PriorScene<'_>, grasp: &Grasp, report: &GraspReport) -> Option<String> {
    let approach = (scene.world_from_object.rotation * grasp.approach()).normalize();
    let centre_obj = match report.contacts.as_slice() {
        [a, b] => (a.point + b.point) * 0.5,
        _ => grasp.centre(),
    };
    match rule {
        GeometricRule::ApproachCone { axis, max_angle_deg } => {
            let a = Vec3::from(*axis).normalize();
            let angle = approach.dot(a).clamp(-1.0, 1.0).acos().to_degrees();
            (angle > *max_angle_deg)
                .then(|| format!("approach is {angle:.0}° from {axis:?} (cone {max_angle_deg:.0}°)"))
        }
        GeometricRule::NoApproachFromBelow { max_up } => {
            (approach.z > *max_up).then(|| format!("approaches from below (approach z = {:+.2})", approach.z))
        }
        GeometricRule::CentreInsideBody => (!scene.object.contains_point(centre_obj))
            .then(|| format!("grasp centre {centre_obj:.3?} lies outside the object's body")),
        GeometricRule::AwayFromEdges { min_distance } => {
            closing_line_points(scene.object, grasp).into_iter().find_map(|(name, p)| {
                let d = edge_distance(scene.object, p)?;
                (d < *min_distance).then(|| {
                    format!(
                        "the closing line meets the surface {:.1} mm from an edge on the {name} side (min {:.1} mm)",
                        d * 1e3,
                        min_distance * 1e3
                    )
                })
            })
        }
        GeometricRule::ContactsNotOn { part } => report
            .contacts
            .iter()
            .find(|c| &c.part == part)
            .map(|c| format!("{} contact on part `{part}` (rule: contacts not on `{part}`)", side(c.finger))),
        GeometricRule::MinCentreHeight { height } => {
            let z = scene.world_from_object.transform_point(centre_obj).z - scene.table.map_or(0.0, |t| t.height);
            (z < *height)
                .then(|| format!("grasp centre is {:.1} mm above the table (min {:.1} mm)", z * 1e3, height * 1e3))
        }
    }
}

fn side(f: GripperBody) -> &'static str {
    match f {
        GripperBody::LeftFinger => "left",
        GripperBody::RightFinger => "right",
        _ => "a",
    }
}

/// Where the closing line (through the grasp centre along the closing axis) first meets the
/// object from each side, within the opening. A flat pad on a slightly tilted axis touches a box
/// at an edge even for a centred grasp; the closing line says where on the face the grasp is.
fn closing_line_points(object: &ObjectModel, grasp: &Grasp) -> Vec<(&'static str, Vec3)> {
    let axis = grasp.closing_axis();
    let half = grasp.width * 0.5;
    let mut out = Vec::new();
    for (name, dir) in [("left", axis), ("right", -axis)] {
        let origin = grasp.centre() - dir * half;
        let ray = parry3d::query::Ray::new(origin, dir);
        let mut best: Option<f32> = None;
        for piece in &object.pieces {
            if let Some(t) = parry3d::query::RayCast::cast_ray(&*piece.shape, &piece.pose, &ray, half, true) {
                best = Some(best.map_or(t, |b| b.min(t)));
            }
        }
        if let Some(t) = best {
            out.push((name, ray.point_at(t)));
        }
    }
    out
}

/// Distance from a surface point to the nearest edge of the box piece it lies on (`None` when
/// it lies on no box piece).
fn edge_distance(object: &ObjectModel, p: Vec3) -> Option<f32> {
    let mut best: Option<f32> = None;
    for piece in &object.pieces {
        let Some(cuboid) = piece.shape.as_cuboid() else { continue };
        let local = piece.pose.inverse_transform_point(p);
        let h = cuboid.half_extents;
        let slack = h - local.abs();
        if slack.min_element() < -1e-4 {
            continue; // not on this piece
        }
        // On a face: the axis with the smallest slack is the face normal; the edge distance is
        // the smaller slack of the two other axes.
        let mut s = slack.to_array();
        s.sort_by(f32::total_cmp);
        let d = s[1].max(0.0);
        best = Some(best.map_or(d, |b: f32| b.min(d)));
    }
    best
}
