//! The optimised checks (`gtpfa::check`: triangles culled near each box, pieces culled by the
//! finger's sweep, candidates on several threads) against a plain copy of the checks as they were
//! before (every piece and every triangle asked through parry's whole-shape queries): the same
//! reasons, collisions and contacts on thousands of candidates of several built-in tasks and a
//! 10k-triangle mesh, and the same reports from `check_grasps` as from `check_grasp` one by one.
//!
//! parry's GJK distance answers 0 when it does not converge, which made the old sweep stop with
//! a false "touch" on a triangle that is millimetres away; the new sweep steps by the proven
//! separation instead. The copy flags those candidates (its gap says touching while no triangle
//! meets the box grown by the touch gap, by the separating-axis test), and they are left out of
//! the comparison and counted.

use std::collections::BTreeMap;

use gtpfa::check::{CheckConfig, GraspReport, check_grasp, check_grasps};
use gtpfa::grasp::Grasp;
use gtpfa::gripper::Gripper;
use gtpfa::math::{Pose, Vec3};
use gtpfa::sampler::AntipodalSampler;
use gtpfa::scene::Scene;

use crate::support::Rng;

#[path = "../../benches/common/mod.rs"]
#[allow(dead_code)]
mod common;

/// The checks before the speed work, with the current `parts_hit`.
mod reference {
    use std::collections::BTreeMap;

    use gtpfa::check::{BaseScore, CheckConfig};
    use gtpfa::check::{Collision, Contact, GraspReport, Obstacle, Reason, closure, geometric_score};
    use gtpfa::grasp::Grasp;
    use gtpfa::gripper::{Gripper, GripperBody, GripperBox};
    use gtpfa::math::{Pose, Vec3};
    use gtpfa::object::{ObjectModel, Piece};
    use gtpfa::scene::Scene;
    use parry3d::bounding_volume::BoundingVolume;
    use parry3d::query::{self, PointQuery, Ray};
    use parry3d::shape::{Cuboid, HalfSpace, Shape, TriMesh};

    /// The report, and whether parry's distance said "touching" where its closest points say
    /// the shapes are apart (GJK did not converge).
    pub fn check_grasp(
        scene: &Scene,
        target: usize,
        gripper: &Gripper,
        grasp: &Grasp,
        config: &CheckConfig,
    ) -> (GraspReport, bool) {
        let placed = &scene.objects[target];
        let object = &*placed.model;
        let world_from_grasp = placed.world_from_object * grasp.pose;
        let mut unreliable = false;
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
            return (report, false);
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
                if let Some(c) = closing_contact(object, gripper, grasp, b, config, &mut unreliable) {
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
            report.mu_graspnet =
                closure::smallest_closing(c1.point, c1.normal, c2.point, c2.normal, &config.friction_list);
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
        (report, unreliable)
    }

    fn hits(scene: &Scene, target: usize, world_from_box: &Pose, cuboid: &Cuboid, body: GripperBody) -> Vec<Collision> {
        let mut out = Vec::new();
        for (oi, placed) in scene.objects.iter().enumerate() {
            let object_from_box = placed.world_from_object.inv_mul(world_from_box);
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

    fn parts_hit(object: &ObjectModel, object_from_box: &Pose, cuboid: &Cuboid) -> Vec<usize> {
        let box_aabb = cuboid.compute_aabb(object_from_box);
        let mut parts = Vec::new();
        for piece in &object.pieces {
            if parts.contains(&piece.part)
                || !parry3d::bounding_volume::BoundingVolume::intersects(&box_aabb, &piece.aabb)
            {
                continue;
            }
            let surface = query::intersection_test(&piece.pose, &*piece.shape, object_from_box, cuboid)
                .is_ok_and(|r| r.intersecting);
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
        if let Some(p) = object.buried_part(object_from_box.translation)
            && !parts.contains(&p)
        {
            parts.push(p);
        }
        parts
    }

    const TOUCH_GAP: f32 = 1e-5;

    fn first_touch(
        object_from_box: &Pose,
        dir: Vec3,
        cuboid: &Cuboid,
        piece: &Piece,
        max_travel: f32,
        unreliable: &mut bool,
    ) -> Option<(f32, Vec3, Vec3)> {
        let mut t = 0.0_f32;
        for _ in 0..64 {
            let pose = Pose::from_parts(object_from_box.translation + dir * t, object_from_box.rotation);
            let gap = query::distance(&pose, cuboid, &piece.pose, &*piece.shape).ok()?.distance;
            if gap <= TOUCH_GAP {
                if let Some(mesh) = piece.shape.as_trimesh()
                    && !touches_some_triangle(mesh, &piece.pose.inv_mul(&pose), cuboid)
                {
                    *unreliable = true;
                }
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

    /// Whether some triangle of `mesh` meets the box grown by the touch gap (parry's
    /// separating-axis test, triangle by triangle): a real touch.
    fn touches_some_triangle(mesh: &TriMesh, piece_from_box: &Pose, cuboid: &Cuboid) -> bool {
        let grown = Cuboid::new(cuboid.half_extents + Vec3::splat(TOUCH_GAP));
        let near = grown.compute_aabb(piece_from_box).loosened(1e-6);
        (0..mesh.num_triangles() as u32).any(|i| {
            let tri = mesh.triangle(i);
            tri.local_aabb().intersects(&near)
                && query::intersection_test(&Pose::IDENTITY, &tri, piece_from_box, &grown).is_ok_and(|r| r.intersecting)
        })
    }

    const PLANAR_COS: f32 = 0.999_39;

    fn closing_contact(
        object: &ObjectModel,
        gripper: &Gripper,
        grasp: &Grasp,
        finger: &GripperBox,
        config: &CheckConfig,
        unreliable: &mut bool,
    ) -> Option<Contact> {
        let dir_grasp = if finger.body == GripperBody::LeftFinger { Vec3::Y } else { -Vec3::Y };
        let max_travel = grasp.width * 0.5;
        let object_from_finger = grasp.pose * finger.pose;
        let dir = grasp.pose.rotation * dir_grasp;
        let cuboid = Cuboid::new(finger.half_extents);
        let mut first: Option<(f32, Vec3, Vec3, usize)> = None;
        for piece in &object.pieces {
            let limit = first.map_or(max_travel, |f| f.0);
            if let Some((t, p, n)) = first_touch(&object_from_finger, dir, &cuboid, piece, limit, unreliable)
                && first.is_none_or(|f| t < f.0)
            {
                first = Some((t, p, n, piece.part));
            }
        }
        let (travel, witness, witness_normal, witness_part) = first?;
        let [nx, nz] = config.patch_rays;
        let h = finger.half_extents;
        let inner_y = finger.pose.translation.y + if finger.body == GripperBody::LeftFinger { h.y } else { -h.y };
        let mut hits: Vec<(Vec3, Vec3, usize)> = Vec::new();
        let limit = travel + config.patch_tolerance;
        for i in 0..nx.max(1) {
            for k in 0..nz.max(1) {
                let fx = if nx > 1 { i as f32 / (nx - 1) as f32 * 2.0 - 1.0 } else { 0.0 };
                let fz = if nz > 1 { k as f32 / (nz - 1) as f32 * 2.0 - 1.0 } else { 0.0 };
                let local = Vec3::new(fx * h.x * 0.999, inner_y, finger.pose.translation.z + fz * h.z * 0.999);
                let origin = grasp.pose.transform_point(local);
                let ray = Ray::new(origin, dir);
                let mut best: Option<(f32, Vec3, usize)> = None;
                for piece in &object.pieces {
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
}

/// Antipodal candidates plus as many random ones (centre in the object's box grown by 1 cm,
/// any orientation, width up to 9.5 cm, depth up to 4 cm): passes, collisions, misses and
/// single contacts all occur.
fn candidates(scene: &Scene, target: usize, gripper: &Gripper, n: usize, seed: u64) -> Vec<Grasp> {
    let model = &scene.objects[target].model;
    let mut grasps = AntipodalSampler::new(model, gripper).sample(n, seed);
    let mut rng = Rng(seed ^ 0x5eed);
    let (lo, hi) = (model.aabb.mins - Vec3::splat(0.01), model.aabb.maxs + Vec3::splat(0.01));
    for _ in 0..n {
        let c = Vec3::new(rng.range(lo.x, hi.x), rng.range(lo.y, hi.y), rng.range(lo.z, hi.z));
        let pose = Pose::from_parts(c, rng.quat());
        grasps.push(Grasp { depth: rng.range(0.0, 0.04), ..Grasp::new(pose, rng.range(0.0, 0.095)) });
    }
    grasps
}

/// `Err` when a decision differs (pass, reasons, what collides, which fingers touch); `Ok(true)`
/// when the contacts' values agree within tolerance too, `Ok(false)` when only they differ.
fn same(a: &GraspReport, b: &GraspReport) -> Result<bool, String> {
    if a.pass != b.pass || a.reasons != b.reasons || a.collisions != b.collisions {
        return Err("pass, reasons or collisions".into());
    }
    if a.approach_blocked_by != b.approach_blocked_by
        || a.contacts.iter().map(|c| c.finger).ne(b.contacts.iter().map(|c| c.finger))
    {
        return Err("approach or touching fingers".into());
    }
    let close = |x: Vec3, y: Vec3, tol: f32| (x - y).length() <= tol;
    let values = a.contacts.iter().zip(&b.contacts).all(|(x, y)| {
        x.part == y.part
            && x.on_pad == y.on_pad
            && x.patch_rays == y.patch_rays
            && close(x.point, y.point, 2e-4)
            && close(x.normal, y.normal, 2e-3)
            && (x.travel - y.travel).abs() <= 2e-4
    });
    Ok(values && (a.s_base - b.s_base).abs() <= 2e-3)
}

fn compare(label: &str, scene: &Scene, target: usize, gripper: &Gripper, n: usize, seed: u64) -> (usize, usize) {
    let grasps = candidates(scene, target, gripper, n, seed);
    let config = CheckConfig::default();
    let batch = check_grasps(scene, target, gripper, &grasps, &config);
    let model = &scene.objects[target].model;
    // The oracle for moved contacts can fail: a contact 1 mm past its first touch is not one.
    if let Some(r) = batch.iter().find(|r| !r.contacts.is_empty()) {
        assert!(
            first_touches(model, gripper, &grasps[r.index], r),
            "{label}: the contact of #{} is a first touch",
            r.index
        );
        let mut late = r.clone();
        late.contacts[0].travel += 1e-3;
        assert!(
            !first_touches(model, gripper, &grasps[r.index], &late),
            "{label}: a touch 1 mm late passes the oracle"
        );
    }
    let (mut compared, mut flagged, mut passed, mut moved, mut verified, mut unconfirmed) = (0, 0, 0, 0, 0, 0);
    let mut reasons: BTreeMap<String, usize> = BTreeMap::new();
    for (i, g) in grasps.iter().enumerate() {
        let one = GraspReport { index: i, ..check_grasp(scene, target, gripper, g, &config) };
        assert_eq!(batch[i], one, "{label} #{i}: check_grasps differs from check_grasp");
        let (old, unreliable) = reference::check_grasp(scene, target, gripper, g, &config);
        if unreliable {
            // No reference to compare with: the oracle still checks the contacts.
            flagged += 1;
            unconfirmed += usize::from(!first_touches(model, gripper, g, &one));
            continue;
        }
        compared += 1;
        passed += usize::from(one.pass);
        for r in &one.reasons {
            *reasons.entry(format!("{r:?}")).or_default() += 1;
        }
        match same(&GraspReport { index: i, ..old.clone() }, &one) {
            Ok(true) => {}
            Ok(false) if first_touches(model, gripper, g, &one) => verified += 1,
            Ok(false) => moved += 1,
            Err(what) => panic!("{label} #{i} ({g:?}): {what}\nold {old:?}\nnew {one:?}"),
        }
    }
    eprintln!(
        "{label}: {compared} compared ({passed} pass, {reasons:?}), {moved} with contacts moved, {verified} moved to \
         first touches parry confirms, {flagged} left out (parry's GJK; {unconfirmed} of them with contacts parry does \
         not confirm)"
    );
    assert!(moved * 50 <= compared, "{label}: {moved} of {compared} candidates have other contact values");
    (compared, flagged)
}

/// Whether every contact of `report` is a first touch by parry's exact box–triangle tests on the
/// whole object: its finger, moved along the closing direction, meets no piece 20 µm before
/// the contact's travel, meets one 20 µm after it, and the contact point lies on the surface
/// within 20 µm of the finger at that travel (a flat patch's centroid within the patch
/// tolerance). A contact that differs from the plain checks' only where a finger touches an edge
/// along a line (any point of it is a first touch) or where parry's distance overshot a touch
/// (the plain checks stepped past it) passes.
fn first_touches(object: &gtpfa::object::ObjectModel, gripper: &Gripper, grasp: &Grasp, report: &GraspReport) -> bool {
    use gtpfa::gripper::GripperBody;
    use parry3d::query::{self, PointQuery};
    use parry3d::shape::Cuboid;
    const TOL: f32 = 2e-5;
    report.contacts.iter().all(|c| {
        let Some(finger) = gripper.boxes(grasp.width, grasp.depth).into_iter().find(|b| b.body == c.finger) else {
            return false;
        };
        let dir = grasp.closing_axis() * if c.finger == GripperBody::LeftFinger { 1.0 } else { -1.0 };
        let cuboid = Cuboid::new(finger.half_extents);
        let at = |t: f32| {
            let pose = grasp.pose * finger.pose;
            Pose::from_parts(pose.translation + dir * t, pose.rotation)
        };
        let meets = |t: f32| {
            object
                .pieces
                .iter()
                .any(|p| query::intersection_test(&p.pose, &*p.shape, &at(t), &cuboid).is_ok_and(|r| r.intersecting))
        };
        let on_surface = object.pieces.iter().any(|p| p.shape.distance_to_point(&p.pose, c.point, false) <= TOL);
        // A flat patch's centroid lies among ray hits up to the patch tolerance past the touch.
        let reach = if c.patch_rays >= 2 { CheckConfig::default().patch_tolerance } else { 0.0 };
        let by_finger = cuboid.distance_to_point(&at(c.travel), c.point, true) <= TOL + reach;
        !(c.travel > TOL && meets(c.travel - TOL)) && meets(c.travel + TOL) && on_surface && by_finger
    })
}

#[test]
fn check_optimised_matches_the_plain_checks() {
    let (mut compared, mut flagged) = (0, 0);
    let mut add = |(c, f): (usize, usize)| {
        compared += c;
        flagged += f;
    };
    for name in ["pull-cube-tool", "pour-water", "pick-cube", "lift-peg-upright", "place-sphere", "stack-cube"] {
        let task = gtpfa::assets::task(name).expect("built-in task");
        add(compare(name, &task.scene, task.target, &Gripper::panda(), 300, 1));
        add(compare(name, &task.scene, task.target, &Gripper::graspnet(), 150, 2));
    }
    add(compare("bumpy ellipsoid (10k triangles)", &common::bumpy_scene(), 0, &Gripper::panda(), 150, 3));
    assert!(compared >= 4000, "{compared} candidates compared ({flagged} left out)");
}

#[cfg(feature = "parallel")]
#[test]
fn check_grasps_is_the_same_on_one_thread() {
    let task = gtpfa::assets::task("pour-water").expect("built-in task");
    let gripper = Gripper::panda();
    let grasps = candidates(&task.scene, task.target, &gripper, 200, 9);
    let config = CheckConfig::default();
    let many = check_grasps(&task.scene, task.target, &gripper, &grasps, &config);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("a pool");
    let one = pool.install(|| check_grasps(&task.scene, task.target, &gripper, &grasps, &config));
    assert_eq!(many, one);
    assert!(many.iter().enumerate().all(|(i, r)| r.index == i));
}
