//! Bench objects shared by the benchmarks (and the equivalence test, through `#[path]`).

use std::sync::Arc;

use gtpfa::math::{Pose, Vec3};
use gtpfa::mesh::Mesh;
use gtpfa::object::ObjectModel;
use gtpfa::scene::Scene;

/// Triangles of [`bumpy_ellipsoid`]: `2 · SLICES · (STACKS − 1)`.
pub const SLICES: u32 = 100;
/// Latitude bands of [`bumpy_ellipsoid`].
pub const STACKS: u32 = 51;

/// A closed, outward-oriented 10 000-triangle mesh: a latitude–longitude sphere (51 bands ×
/// 100 slices) stretched to an 8 × 6 × 10 cm ellipsoid, with ±6 % bumps
/// (`1 + 0.06·sin 5φ·sin 3θ`) so that neither its normals nor its contacts are those of a
/// quadric. The origin is its centre.
pub fn bumpy_ellipsoid() -> Mesh {
    let radii = Vec3::new(0.04, 0.03, 0.05);
    let at = |theta: f32, phi: f32| {
        let bump = 1.0 + 0.06 * (5.0 * phi).sin() * (3.0 * theta).sin();
        Vec3::new(theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos()) * radii * bump
    };
    let mut vertices = vec![at(0.0, 0.0)];
    for i in 1..STACKS {
        let theta = std::f32::consts::PI * i as f32 / STACKS as f32;
        for j in 0..SLICES {
            vertices.push(at(theta, std::f32::consts::TAU * j as f32 / SLICES as f32));
        }
    }
    let south = vertices.len() as u32;
    vertices.push(at(std::f32::consts::PI, 0.0));
    let ring = |i: u32, j: u32| 1 + (i - 1) * SLICES + j % SLICES;
    let mut triangles = Vec::new();
    for j in 0..SLICES {
        triangles.push([0, ring(1, j), ring(1, j + 1)]);
    }
    for i in 1..STACKS - 1 {
        for j in 0..SLICES {
            let (a, b, c, d) = (ring(i, j), ring(i, j + 1), ring(i + 1, j), ring(i + 1, j + 1));
            triangles.push([a, c, d]);
            triangles.push([a, d, b]);
        }
    }
    for j in 0..SLICES {
        triangles.push([south, ring(STACKS - 1, j + 1), ring(STACKS - 1, j)]);
    }
    Mesh::new(vertices, triangles).expect("a closed mesh")
}

/// The bumpy ellipsoid as one-part object `bumpy` resting 1 mm above a table at z = 0.
pub fn bumpy_scene() -> Scene {
    let model = ObjectModel::from_mesh("bumpy_ellipsoid", "body", &bumpy_ellipsoid()).expect("a valid object");
    let lift = -model.aabb.mins.z + 0.001;
    Scene::single(Arc::new(model), Pose::from_translation(Vec3::new(0.0, 0.0, lift)))
}
