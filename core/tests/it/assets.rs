//! Checks of the built-in assets against an independent source: the numbers below were read from
//! mani_skill 3.0.1 (`mani_skill/envs/tasks/tabletop/*.py`, `utils/building/actors/common.py`),
//! cited per line, and the cup's analytic solid volume.

#![allow(clippy::unwrap_used)] // tests panic on purpose

use std::f32::consts::PI;

use gtpfa::assets;
use gtpfa::math::{Pose, Vec3};
use gtpfa::mesh::{Mesh, MeshFormat};
use gtpfa::object::ObjectModel;
use gtpfa::task::Task;
use parry3d::bounding_volume::Aabb;

const EPS: f32 = 1e-5;

fn close(a: f32, b: f32, tol: f32) -> bool {
    (a - b).abs() <= tol
}

fn assert_vec(name: &str, got: Vec3, want: [f32; 3], tol: f32) {
    let w = Vec3::from(want);
    assert!((got - w).abs().max_element() <= tol, "{name}: got {got:?}, want {w:?} (tol {tol})");
}

fn assert_aabb(name: &str, aabb: &Aabb, mins: [f32; 3], maxs: [f32; 3], tol: f32) {
    assert_vec(&format!("{name} aabb.mins"), aabb.mins, mins, tol);
    assert_vec(&format!("{name} aabb.maxs"), aabb.maxs, maxs, tol);
}

/// World-frame bounding box of a placed object.
fn world_aabb(model: &ObjectModel, world_from_object: &Pose) -> Aabb {
    let mut mins = Vec3::splat(f32::INFINITY);
    let mut maxs = Vec3::splat(f32::NEG_INFINITY);
    for piece in &model.pieces {
        let a = piece.shape.compute_aabb(&(*world_from_object * piece.pose));
        mins = mins.min(a.mins);
        maxs = maxs.max(a.maxs);
    }
    Aabb::new(mins, maxs)
}

fn is_snake_case(s: &str) -> bool {
    let mut chars = s.chars();
    chars.next().is_some_and(|c| c.is_ascii_lowercase())
        && s.chars().all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
        && !s.ends_with('_')
        && !s.contains("__")
}

fn task(name: &str) -> Task {
    assets::task(name).unwrap_or_else(|e| panic!("task {name}: {e}"))
}

fn object(name: &str) -> ObjectModel {
    assets::object(name).unwrap_or_else(|e| panic!("object {name}: {e}"))
}

/// An axis-aligned box given by centre and half extents, as ManiSkill writes them.
struct MsBox {
    centre: [f32; 3],
    half: [f32; 3],
}

impl MsBox {
    fn contains(&self, p: Vec3) -> bool {
        (0..3).all(|k| (p[k] - self.centre[k]).abs() <= self.half[k])
    }
    /// Whether `p` is within `tol` of one of the box's face planes (ambiguous for inside tests).
    fn near_face(&self, p: Vec3, tol: f32) -> bool {
        (0..3).any(|k| {
            let d = (p[k] - self.centre[k]).abs() - self.half[k];
            d.abs() < tol
        })
    }
}

/// The object's solid equals the union of ManiSkill's collision boxes, point by point on a grid.
fn assert_same_solid(name: &str, model: &ObjectModel, boxes: &[MsBox]) {
    let aabb = model.aabb;
    let n = 23;
    let mut inside = 0;
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                let f = |m: usize, lo: f32, hi: f32| lo - 0.01 + (hi - lo + 0.02) * (m as f32 + 0.5) / n as f32;
                let p = Vec3::new(
                    f(i, aabb.mins.x, aabb.maxs.x),
                    f(j, aabb.mins.y, aabb.maxs.y),
                    f(k, aabb.mins.z, aabb.maxs.z),
                );
                if boxes.iter().any(|b| b.near_face(p, 1e-4)) {
                    continue;
                }
                let want = boxes.iter().any(|b| b.contains(p));
                assert_eq!(model.contains_point(p), want, "{name}: point {p:?}");
                inside += usize::from(want);
            }
        }
    }
    assert!(inside > 50, "{name}: grid too coarse ({inside} inside points)");
}

// ---------------------------------------------------------------------------------------------
// Loading, names, parts
// ---------------------------------------------------------------------------------------------

#[test]
fn every_object_loads_under_its_own_name() {
    assert!(assets::OBJECTS.len() >= 14);
    for (name, _) in assets::OBJECTS {
        let m = object(name);
        assert_eq!(&m.name, name, "object file name and `name` field differ");
        assert!(is_snake_case(name), "object name `{name}` is not snake_case");
        for p in m.parts() {
            assert!(is_snake_case(p), "{name}: part name `{p}` is not lowercase snake_case");
        }
        for f in &m.spec.functional_parts {
            assert!(m.parts().contains(f), "{name}: functional part `{f}` is not a part");
        }
        assert!(m.mass.mass() > 0.0, "{name}: zero mass");
    }
}

#[test]
fn every_task_loads_with_the_target_first() {
    let expected = [
        ("stack-cube", "StackCube-v1"),
        ("poke-cube", "PokeCube-v1"),
        ("lift-peg-upright", "LiftPegUpright-v1"),
        ("place-sphere", "PlaceSphere-v1"),
        ("pick-cube", "PickCube-v1"),
        ("push-cube", "PushCube-v1"),
        ("pull-cube", "PullCube-v1"),
        ("pull-cube-tool", "PullCubeTool-v1"),
        ("pour-water", "PourWater-real"),
    ];
    let names: Vec<&str> = assets::task_names().collect();
    assert_eq!(names, expected.map(|(n, _)| n));
    for (name, env_id) in expected {
        let t = task(name);
        assert_eq!(t.spec.name, name);
        assert_eq!(t.spec.env_id, env_id);
        assert!(t.spec.instruction.len() > 20 && t.spec.instruction.ends_with('.'), "{name}: instruction");
        // The scene convention: the target is object 0.
        assert_eq!(t.target, 0, "{name}: the target must be the first object");
        assert_eq!(t.target_object().model.name, t.spec.target);
        assert_eq!(t.scene.table.map(|tb| tb.height), Some(0.0), "{name}: table top at z = 0");
        // Lookup by the ManiSkill id works too.
        assert_eq!(assets::task(env_id).unwrap().spec.name, name);
        // Each object appears once, so the target is unambiguous.
        let mut objs: Vec<&str> = t.spec.objects.iter().map(|o| o.object.as_str()).collect();
        objs.sort_unstable();
        objs.dedup();
        assert_eq!(objs.len(), t.spec.objects.len(), "{name}: an object is placed twice");
    }
}

#[test]
fn parts_and_functional_parts_per_object() {
    // (object, parts in order, functional parts)
    let table: &[(&str, &[&str], &[&str])] = &[
        ("cube_pick", &["body"], &[]),
        ("cube_push", &["body"], &[]),
        ("cube_pull", &["body"], &[]),
        ("cube_stack_a", &["body"], &[]),
        ("cube_stack_b", &["body"], &[]),
        ("cube_poke", &["body"], &[]),
        ("cube_pull_tool", &["body"], &[]),
        ("peg_poke", &["head", "tail"], &["head"]),
        ("peg_lift", &["red_end", "blue_end"], &["red_end"]),
        ("l_tool", &["handle", "hook_root", "hook"], &["hook", "hook_root"]),
        ("sphere_place", &["body"], &[]),
        ("bin_place", &["bottom", "wall"], &[]),
        ("cup", &["body", "rim", "handle"], &["rim"]),
        ("cup_receiver", &["body", "rim"], &[]),
    ];
    assert_eq!(table.len(), assets::OBJECTS.len(), "every built-in object is listed here");
    for (name, parts, functional) in table {
        let m = object(name);
        assert_eq!(m.parts(), *parts, "{name}: parts");
        for p in *parts {
            assert_eq!(m.is_functional(p), functional.contains(p), "{name}: is_functional({p})");
        }
    }
}

#[test]
fn targets_have_functional_parts_where_the_task_has_one() {
    let table: &[(&str, &[&str])] = &[
        ("pull-cube-tool", &["hook", "hook_root"]),
        ("poke-cube", &["head"]),
        ("lift-peg-upright", &["red_end"]),
        ("pour-water", &["rim"]),
        ("stack-cube", &[]),
        ("place-sphere", &[]),
        ("pick-cube", &[]),
        ("push-cube", &[]),
        ("pull-cube", &[]),
    ];
    for (name, functional) in table {
        let t = task(name);
        let model = &t.target_object().model;
        let got: Vec<&str> = model.parts().iter().map(String::as_str).filter(|p| model.is_functional(p)).collect();
        let mut want = functional.to_vec();
        want.sort_unstable();
        let mut got_sorted = got.clone();
        got_sorted.sort_unstable();
        assert_eq!(got_sorted, want, "{name}: functional parts of the target");
        // There is always somewhere left to grasp.
        assert!(got.len() < model.parts().len(), "{name}: every part is functional");
    }
}

// ---------------------------------------------------------------------------------------------
// Geometry against mani_skill 3.0.1
// ---------------------------------------------------------------------------------------------

#[test]
fn cubes_match_maniskill() {
    // Half size 0.02 everywhere:
    // pick_cube_cfgs.py:8 (panda cube_half_size = 0.02), push_cube.py:60, pull_cube.py:38,
    // stack_cube.py:65 and :72 (half_size=0.02), poke_cube.py:41, pull_cube_tool.py:42;
    // build_cube centres one box of [half_size] * 3 at the origin (common.py:82-84).
    for name in ["cube_pick", "cube_push", "cube_pull", "cube_stack_a", "cube_stack_b", "cube_poke", "cube_pull_tool"] {
        let m = object(name);
        assert_aabb(name, &m.aabb, [-0.02; 3], [0.02; 3], EPS);
        assert_same_solid(name, &m, &[MsBox { centre: [0.0; 3], half: [0.02; 3] }]);
        // SAPIEN default density 1000 (sapien 3.0.3 wrapper/actor_builder.py:340): 0.064 kg.
        assert!(close(m.mass.mass(), 0.064, 1e-4), "{name}: mass {}", m.mass.mass());
    }
}

#[test]
fn pegs_match_maniskill() {
    // poke_cube.py:42-43 and lift_peg_upright.py:38-39: peg_half_width = 0.025, peg_half_length = 0.12;
    // build_twocolor_peg: one collision box, half_size [length, width, width] (common.py:244-246).
    let peg = MsBox { centre: [0.0; 3], half: [0.12, 0.025, 0.025] };
    for name in ["peg_poke", "peg_lift"] {
        let m = object(name);
        assert_aabb(name, &m.aabb, [-0.12, -0.025, -0.025], [0.12, 0.025, 0.025], EPS);
        assert_same_solid(name, &m, std::slice::from_ref(&peg));
        assert!(close(m.mass.mass(), 0.6, 1e-3), "{name}: mass {}", m.mass.mass());
        assert_vec(&format!("{name} com"), m.com(), [0.0; 3], 1e-5);
    }
    // PokeCube: the head is the +x end, peg_head_offsets = [peg_half_length, 0, 0] (poke_cube.py:99-101).
    let poke = object("peg_poke");
    assert_eq!(poke.part_name(poke.nearest_part(Vec3::new(0.12, 0.0, 0.0)).0), "head");
    assert_eq!(poke.part_name(poke.nearest_part(Vec3::new(0.10, 0.0, 0.025)).0), "head");
    assert_eq!(poke.part_name(poke.nearest_part(Vec3::new(-0.12, 0.0, 0.0)).0), "tail");
    // LiftPegUpright: color_1 = red (lift_peg_upright.py:69) is the visual half at x = -length/2
    // (common.py:247-253); color_2 = blue (:70) at x = +length/2 (common.py:254-260).
    let lift = object("peg_lift");
    assert_eq!(lift.part_name(lift.nearest_part(Vec3::new(-0.12, 0.0, 0.0)).0), "red_end");
    assert_eq!(lift.part_name(lift.nearest_part(Vec3::new(-0.03, 0.025, 0.0)).0), "red_end");
    assert_eq!(lift.part_name(lift.nearest_part(Vec3::new(0.12, 0.0, 0.0)).0), "blue_end");
    for (m, name) in [(&poke, "head"), (&lift, "blue_end")] {
        let k = m.part_index(name).unwrap();
        for piece in m.pieces.iter().filter(|p| p.part == k) {
            assert!(piece.aabb.mins.x >= -EPS && close(piece.aabb.maxs.x, 0.12, EPS), "{name} is the +x half");
        }
    }
}

#[test]
fn l_tool_matches_maniskill() {
    // pull_cube_tool.py:43-46: handle_length 0.2, hook_length 0.05, width 0.05, height 0.05.
    // :101-105 handle box at [0.1, 0, 0], half [0.1, 0.025, 0.025];
    // :112-115 hook box at [0.175, 0.05, 0], half [0.025, 0.05, 0.025].
    let m = object("l_tool");
    assert_aabb("l_tool", &m.aabb, [0.0, -0.025, -0.025], [0.2, 0.1, 0.025], EPS);
    let boxes = [
        MsBox { centre: [0.1, 0.0, 0.0], half: [0.1, 0.025, 0.025] },
        MsBox { centre: [0.175, 0.05, 0.0], half: [0.025, 0.05, 0.025] },
    ];
    assert_same_solid("l_tool", &m, &boxes);
    // PhysX mass: handle 500 kg/m³ (pull_cube_tool.py:104) × 5e-4 m³ + hook 1000 (SAPIEN default,
    // sapien 3.0.3 wrapper/actor_builder.py:340) × 2.5e-4 m³ = 0.5 kg.
    assert!(close(m.mass.mass(), 0.5, 1e-3), "l_tool mass {}", m.mass.mass());
    // Our uniform-density centre of mass (documented in l_tool.toml; ManiSkill's is (0.1375, 0.025, 0)).
    assert_vec("l_tool com", m.com(), [0.1205, 0.0170, 0.0], 5e-4);
    // The hook tip and the bar under the hook are the hook parts; the rear of the bar is the handle.
    let part_at = |x, y| m.part_name(m.nearest_part(Vec3::new(x, y, 0.025)).0).to_owned();
    assert_eq!(part_at(0.175, 0.09), "hook");
    assert_eq!(part_at(0.175, 0.0), "hook_root");
    assert_eq!(part_at(0.05, 0.0), "handle");
    assert_eq!(part_at(0.14, 0.0), "handle");
}

#[test]
fn sphere_and_bin_match_maniskill() {
    // place_sphere.py:44 radius = 0.02; build_sphere (common.py:157-159).
    let s = object("sphere_place");
    assert_aabb("sphere_place", &s.aabb, [-0.02; 3], [0.02; 3], EPS);
    assert!(close(s.mass.mass(), 1000.0 * 4.0 / 3.0 * PI * 0.02f32.powi(3), 1e-4));
    // place_sphere.py:45-56 and _build_bin :92-128: plate half [0.025, 0.025, 0.0025] at the
    // origin; walls half [0.0025, 0.025, 0.005] at [±0.0225, 0, 0.0075] and
    // half [0.025, 0.0025, 0.005] at [0, ±0.0225, 0.0075].
    let b = object("bin_place");
    assert_aabb("bin_place", &b.aabb, [-0.025, -0.025, -0.0025], [0.025, 0.025, 0.0125], EPS);
    let boxes = [
        MsBox { centre: [0.0, 0.0, 0.0], half: [0.025, 0.025, 0.0025] },
        MsBox { centre: [-0.0225, 0.0, 0.0075], half: [0.0025, 0.025, 0.005] },
        MsBox { centre: [0.0225, 0.0, 0.0075], half: [0.0025, 0.025, 0.005] },
        MsBox { centre: [0.0, -0.0225, 0.0075], half: [0.025, 0.0025, 0.005] },
        MsBox { centre: [0.0, 0.0225, 0.0075], half: [0.025, 0.0025, 0.005] },
    ];
    assert_same_solid("bin_place", &b, &boxes);
    // The cavity fits the sphere: inner half width 0.02 = radius (place_sphere.py:45).
    assert!(!b.contains_point(Vec3::new(0.0199, 0.0, 0.008)));
    assert!(b.contains_point(Vec3::new(0.0201, 0.0, 0.008)));
}

// ---------------------------------------------------------------------------------------------
// Nominal reset poses
// ---------------------------------------------------------------------------------------------

fn placement(t: &Task, object: &str) -> Pose {
    t.scene
        .objects
        .iter()
        .find(|o| o.model.name == object)
        .unwrap_or_else(|| panic!("{}: no object {object}", t.spec.name))
        .world_from_object
}

#[test]
fn nominal_positions_are_the_centres_of_maniskill_ranges() {
    // (task, object, expected translation, source)
    let table: &[(&str, &str, [f32; 3])] = &[
        // pick_cube.py:110-118: xy ~ U(±cube_spawn_half_size) + (0, 0), z = cube_half_size.
        ("pick-cube", "cube_pick", [0.0, 0.0, 0.02]),
        // push_cube.py:155-157, pull_cube.py:87-89: xy ~ U([-0.1, 0.1]²), z = 0.02.
        ("push-cube", "cube_push", [0.0, 0.0, 0.02]),
        ("pull-cube", "cube_pull", [0.0, 0.0, 0.02]),
        // poke_cube.py:116-118: peg xy ~ U([-0.1, 0.1]²), z = 0.025; :123-126 cube x = peg x + 0.12 + 0.1.
        ("poke-cube", "peg_poke", [0.0, 0.0, 0.025]),
        ("poke-cube", "cube_poke", [0.22, 0.0, 0.02]),
        // lift_peg_upright.py:81-83: xy ~ U([-0.1, 0.1]²), z = peg_half_width.
        ("lift-peg-upright", "peg_lift", [0.0, 0.0, 0.025]),
        // place_sphere.py:160-166: sphere x ~ U(-0.1, -0.05), y ~ U(-0.1, 0.1), z = 0.02;
        // :173-179: bin x ~ U(0, 0.1), y ~ U(-0.1, 0.1), z = 0.0025.
        ("place-sphere", "sphere_place", [-0.075, 0.0, 0.02]),
        ("place-sphere", "bin_place", [0.05, 0.0, 0.0025]),
        // pull_cube_tool.py:150-152: tool xy = -U(0, 1)·0.2 - 0.1, z = 0.025;
        // :158-164: cube x = 0.35 + U(0, 1)·0.2 - 0.3, y = U(0, 1)·0.3 - 0.25 (z: resting, not 0.025).
        ("pull-cube-tool", "l_tool", [-0.2, -0.2, 0.025]),
        ("pull-cube-tool", "cube_pull_tool", [0.15, -0.1, 0.02]),
    ];
    for (name, obj, want) in table {
        let t = task(name);
        assert_vec(&format!("{name}/{obj}"), placement(&t, obj).translation, *want, 1e-6);
    }
    // stack_cube.py:83-94: both cubes z = 0.02, within the sampled region x ∈ [-0.2, 0.2],
    // y ∈ [-0.3, 0.3], more than 2·(|(0.02, 0.02)| + 0.001) apart in xy (:90).
    let t = task("stack-cube");
    let a = placement(&t, "cube_stack_a").translation;
    let b = placement(&t, "cube_stack_b").translation;
    assert!(close(a.z, 0.02, 1e-6) && close(b.z, 0.02, 1e-6));
    let min_sep = 2.0 * ((0.02f32 * 0.02 * 2.0).sqrt() + 0.001);
    assert!((a - b).truncate().length() > min_sep);
    for p in [a, b] {
        assert!(p.x.abs() <= 0.2 && p.y.abs() <= 0.3);
    }
}

#[test]
fn lift_peg_rotation_is_maniskills() {
    // lift_peg_upright.py:84: q = euler2quat(pi/2, 0, 0) (transforms3d sxyz): +90° about x.
    let t = task("lift-peg-upright");
    let p = placement(&t, "peg_lift");
    let q = p.rotation;
    let h = std::f32::consts::FRAC_1_SQRT_2;
    assert!(close(q.w, h, 1e-6) && close(q.x, h, 1e-6) && close(q.y, 0.0, 1e-6) && close(q.z, 0.0, 1e-6), "{q:?}");
    // The long axis stays along world x (red end towards -x); local y points up.
    assert_vec("peg x axis", q * Vec3::X, [1.0, 0.0, 0.0], 1e-6);
    assert_vec("peg y axis", q * Vec3::Y, [0.0, 0.0, 1.0], 1e-6);
    for other in ["pick-cube", "push-cube", "pull-cube", "poke-cube", "place-sphere", "pull-cube-tool", "stack-cube"] {
        for o in &task(other).scene.objects {
            assert!(
                o.world_from_object.rotation.angle_between(gtpfa::math::Quat::IDENTITY) < 1e-6,
                "{other}: identity"
            );
        }
    }
}

#[test]
fn every_object_rests_on_the_table_without_overlaps() {
    for name in assets::task_names() {
        let t = task(name);
        let table = t.scene.table.expect("table").height;
        let boxes: Vec<Aabb> = t.scene.objects.iter().map(|o| world_aabb(&o.model, &o.world_from_object)).collect();
        for (o, b) in t.scene.objects.iter().zip(&boxes) {
            assert!(
                close(b.mins.z, table, 1e-5),
                "{name}/{}: min z {} is not the table height",
                o.model.name,
                b.mins.z
            );
        }
        let tb = &boxes[t.target];
        assert!(close(tb.mins.z, table, 1e-5), "{name}: target does not rest on the table");
        for i in 0..boxes.len() {
            for j in i + 1..boxes.len() {
                let (a, b) = (&boxes[i], &boxes[j]);
                let apart = (0..2).any(|k| a.maxs[k] < b.mins[k] - 0.01 || b.maxs[k] < a.mins[k] - 0.01);
                assert!(apart, "{name}: objects {i} and {j} are not at least 1 cm apart in xy");
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The PourWater cup
// ---------------------------------------------------------------------------------------------

// Dimensions chosen in scripts/gen_cup.py.
const R: f32 = 0.040;
const RI: f32 = 0.036;
const H: f32 = 0.090;
const B: f32 = 0.006;
const RIM: f32 = 0.010;

#[test]
fn cup_meshes_are_closed() {
    assert_eq!(assets::MESHES.len(), 3);
    for (name, bytes) in assets::MESHES {
        let m = Mesh::parse(bytes, MeshFormat::from_name(name).unwrap()).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(m.triangles.len() > 100, "{name}: {} triangles", m.triangles.len());
        // Outward orientation: the signed volume is positive.
        let v: f32 = m
            .triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| m.vertices[i as usize]);
                a.dot(b.cross(c)) / 6.0
            })
            .sum();
        assert!(v > 0.0, "{name}: signed volume {v}");
        assert_eq!(assets::mesh_bytes(name).unwrap(), bytes.to_vec());
    }
}

#[test]
fn cup_dimensions_and_handle_contact() {
    let cup = object("cup");
    let [body, rim, handle] = ["body", "rim", "handle"].map(|p| cup.part_index(p).unwrap());
    let piece = |k: usize| cup.pieces.iter().find(|p| p.part == k).unwrap();
    // Polygonal (64-gon) circles: the vertices lie on the radius.
    assert_aabb("cup body", &piece(body).aabb, [-R, -R, 0.0], [R, R, H - RIM], 1e-4);
    assert_aabb("cup rim", &piece(rim).aabb, [-R, -R, H - RIM], [R, R, H], 1e-4);
    let hb = piece(handle).aabb;
    assert!(hb.mins.x < R && hb.mins.x > RI, "handle starts inside the wall: {:?}", hb.mins);
    assert!(hb.maxs.z < H - RIM, "the handle stays below the rim");
    assert!(hb.maxs.x > R + 0.03, "a finger fits between wall and handle");
    // The handle's ends are inside the body's wall, and never in the cavity.
    let surf = &cup.surfaces[cup.pieces.iter().position(|p| p.part == handle).unwrap()];
    let mut in_wall = 0;
    for v in &surf.vertices {
        let r = v.truncate().length();
        assert!(r >= RI + 5e-4, "handle vertex {v:?} in the cavity");
        if r < R - 5e-4 {
            assert!(
                piece(body).shape.contains_point(&piece(body).pose, *v),
                "handle end vertex {v:?} outside the body"
            );
            in_wall += 1;
        }
    }
    assert_eq!(in_wall, 8, "both end sections of the handle lie in the wall");
    // The cavity is empty, the wall is solid.
    assert!(!cup.contains_point(Vec3::new(0.0, 0.0, 0.05)));
    assert!(cup.contains_point(Vec3::new(0.0, 0.0, B / 2.0)));
    assert!(cup.contains_point(Vec3::new(0.0, -(R + RI) / 2.0, 0.05)));
    assert!(cup.contains_point(Vec3::new((R + RI) / 2.0, 0.0, H - RIM / 2.0)));
    assert_eq!(cup.part_name(cup.nearest_part(Vec3::new(0.0, 0.0, H)).0), "rim");
    assert_eq!(cup.part_name(cup.nearest_part(Vec3::new(0.085, 0.0, 0.045)).0), "handle");
}

#[test]
fn cup_volume_and_centre_of_mass_are_plausible() {
    let cup = object("cup");
    let density = cup.spec.density;
    // Hollow cylinder (body + rim): outer cylinder minus the cavity above the bottom.
    let v_outer = PI * R * R * H;
    let v_cavity = PI * RI * RI * (H - B);
    let v_cyl = v_outer - v_cavity;
    let z_cyl = (v_outer * H / 2.0 - v_cavity * (B + (H - B) / 2.0)) / v_cyl;
    // Handle (gen_cup.py): 8 × 12 mm section; two straight stubs x ∈ [0.037, 0.055] and a half
    // circle of radius 0.03 centred at (0.055, 0.045) (Pappus: section area × path length).
    let area = 0.008 * 0.012;
    let v_stubs = 2.0 * area * 0.018;
    let v_arc = area * PI * 0.03;
    let v_handle = v_stubs + v_arc;
    let x_handle = (v_stubs * 0.046 + v_arc * (0.055 + 2.0 * 0.03 / PI)) / v_handle;
    let z_handle = 0.045;
    let v_total = v_cyl + v_handle;
    let com = Vec3::new(v_handle * x_handle / v_total, 0.0, (v_cyl * z_cyl + v_handle * z_handle) / v_total);

    let v_model = cup.mass.mass() / density;
    assert!((v_model / v_total - 1.0).abs() < 0.02, "cup volume {v_model} vs analytic {v_total}");
    // Body + rim alone against the hollow cylinder.
    let v_body_rim: f32 = cup
        .pieces
        .iter()
        .filter(|p| cup.part_name(p.part) != "handle")
        .map(|p| p.shape.mass_properties(1.0).mass())
        .sum();
    assert!((v_body_rim / v_cyl - 1.0).abs() < 0.01, "hollow cylinder {v_body_rim} vs {v_cyl}");
    assert_vec("cup com", cup.com(), com.to_array(), 1.5e-3);
    // A porcelain mug of about 250–350 g.
    assert!((0.2..0.4).contains(&cup.mass.mass()), "cup mass {}", cup.mass.mass());
    // Rests upright: the centre of mass is low and inside the footprint.
    assert!(cup.com().z < H / 2.0 && cup.com().truncate().length() < RI);

    let receiver = object("cup_receiver");
    assert!((receiver.mass.mass() / density / v_cyl - 1.0).abs() < 0.01);
}

#[test]
fn pour_water_scene() {
    let t = task("pour-water");
    let cup = placement(&t, "cup");
    // The handle (local +x) points to -y in the world, away from the receiving cup at +y.
    assert_vec("handle direction", cup.rotation * Vec3::X, [0.0, -1.0, 0.0], 1e-6);
    let recv = placement(&t, "cup_receiver");
    assert!(recv.translation.y > cup.translation.y);
    assert!(t.spec.instruction.contains("handle"));
}
