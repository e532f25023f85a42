//! Resting poses: lowest point on the table, and quasi-static stable poses whose probabilities
//! match solid angles computed here independently.

#![allow(clippy::unwrap_used)]

use gtpfa::math::{Quat, Vec3};
use gtpfa::object::ObjectModel;
use gtpfa::rest::{lowest_z, on_table, stable_poses};

fn boxed(half: [f32; 3], offset: [f32; 3]) -> ObjectModel {
    let toml = format!(
        "name = \"b\"\n[[pieces]]\npart = \"body\"\nshape = {{ type = \"box\", half_extents = {half:?} }}\npose = {{ translation = {offset:?} }}\n"
    );
    ObjectModel::from_toml_str(&toml, &mut gtpfa::object::no_files).unwrap()
}

/// Solid angle of an `a × b` rectangle seen from a point at distance `d` above its centre.
fn rectangle_solid_angle(a: f64, b: f64, d: f64) -> f64 {
    4.0 * (a * b / (2.0 * d * (4.0 * d * d + a * a + b * b).sqrt())).atan()
}

#[test]
fn a_box_rests_on_its_faces_with_solid_angle_probabilities() {
    // 10 × 4 × 2 cm, centre of mass at the centre, origin 3 cm off it.
    let (x, y, z) = (0.10_f64, 0.04, 0.02);
    let obj = boxed([0.05, 0.02, 0.01], [0.03, 0.0, 0.0]);
    let poses = stable_poses(&obj, 0.5).unwrap();
    assert_eq!(poses.len(), 3 * 2);
    let expected = |n: Vec3| {
        let w = if n.x.abs() > 0.5 {
            rectangle_solid_angle(y, z, x / 2.0)
        } else if n.y.abs() > 0.5 {
            rectangle_solid_angle(x, z, y / 2.0)
        } else {
            rectangle_solid_angle(x, y, z / 2.0)
        };
        w / (4.0 * std::f64::consts::PI)
    };
    let mut sum = 0.0;
    for p in &poses {
        let n = p.support_normal.unwrap();
        assert!((f64::from(p.probability) - expected(n)).abs() < 1e-4, "{n:?}: {} vs {}", p.probability, expected(n));
        sum += f64::from(p.probability);
        // The support facet faces down and the lowest point is on the table at 0.5 m.
        assert!((p.world_from_object.rotation * n - (-Vec3::Z)).length() < 1e-5);
        assert!((lowest_z(&obj, &p.world_from_object) - 0.5).abs() < 1e-5);
    }
    assert!((sum - 1.0).abs() < 1e-4);
    // Most probable first: the two 10 × 4 cm faces.
    assert!(poses[0].support_normal.unwrap().z.abs() > 0.99);
    assert!(poses[1].support_normal.unwrap().z.abs() > 0.99);
}

#[test]
fn facets_the_centre_of_mass_overhangs_tip_onto_stable_ones() {
    // Two cubes side by side with a heavy tail: an L of a 6 cm bar and a 2 cm block on one end
    // standing up. The tall narrow end face of the bar is stable; facets of the hull that
    // bridge the step (slanted) are not, and their probability moves to stable faces.
    let toml = r#"
name = "step"
[[pieces]]
part = "bar"
shape = { type = "box", half_extents = [0.03, 0.01, 0.01] }
[[pieces]]
part = "post"
shape = { type = "box", half_extents = [0.01, 0.01, 0.03] }
pose = { translation = [0.02, 0.0, 0.02] }
"#;
    let obj = ObjectModel::from_toml_str(toml, &mut gtpfa::object::no_files).unwrap();
    let poses = stable_poses(&obj, 0.0).unwrap();
    let sum: f32 = poses.iter().map(|p| p.probability).sum();
    assert!((sum - 1.0).abs() < 1e-4, "{sum}");
    let com = obj.com();
    // Every reported pose is really stable: the centre of mass lies above the support polygon,
    // checked here on the placed vertices touching the table.
    for p in &poses {
        let touching: Vec<Vec3> = obj.surfaces[0]
            .vertices
            .iter()
            .chain(obj.surfaces[1].vertices.iter())
            .map(|v| p.world_from_object.transform_point(*v))
            .filter(|v| v.z < 1e-5)
            .collect();
        let c = p.world_from_object.transform_point(com);
        let (lo, hi) = touching
            .iter()
            .fold((Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)), |(lo, hi), v| (lo.min(*v), hi.max(*v)));
        assert!(c.x >= lo.x - 1e-5 && c.x <= hi.x + 1e-5 && c.y >= lo.y - 1e-5 && c.y <= hi.y + 1e-5, "{p:?} tips");
    }
    // The slanted hull facet across the step (normal with +x and +z) is not a resting pose.
    assert!(poses.iter().all(|p| {
        let n = p.support_normal.unwrap();
        !(n.x > 0.2 && n.z > 0.2)
    }));
}

#[test]
fn on_table_puts_the_lowest_point_down_in_any_orientation() {
    let obj = boxed([0.05, 0.02, 0.01], [0.0, 0.0, 0.2]);
    for q in [Quat::IDENTITY, Quat::from_rotation_x(0.7), Quat::from_euler(glam::EulerRot::ZYX, 0.3, 1.1, -0.4)] {
        let p = on_table(&obj, q, 0.1);
        assert!((lowest_z(&obj, &p.world_from_object) - 0.1).abs() < 1e-5);
        assert_eq!(p.world_from_object.rotation, q);
        assert_eq!(p.world_from_object.translation.x, 0.0);
    }
}

#[test]
fn a_flat_object_has_no_resting_pose() {
    let mesh = gtpfa::mesh::Mesh::new(vec![Vec3::ZERO, Vec3::X * 0.1, Vec3::Y * 0.1], vec![[0, 1, 2]]);
    // Whether or not an open single triangle is accepted as a mesh, it has no volume to rest on.
    if let Ok(m) = mesh
        && let Ok(obj) = ObjectModel::from_mesh("tri", "body", &m)
    {
        assert!(stable_poses(&obj, 0.0).is_err());
    }
}
