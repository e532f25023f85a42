//! How an object rests on a table: its lowest point on the table in a given orientation, or its
//! most probable quasi-static resting poses.
//!
//! The stable poses follow the usual quasi-static model of an object dropped on a plane from a
//! random orientation. The object's convex hull is cut into **facets** (coplanar hull
//! triangles); a facet is **stable** when the centre of mass projects inside it. Dropped with
//! a random orientation, the object first lands on the facet that the downward direction from
//! its centre of mass points through, so each facet is hit with probability equal to the solid
//! angle it subtends at the centre of mass over 4π. A facet that is not stable tips the object
//! over the boundary edge nearest to the projected centre of mass onto the neighbouring facet,
//! and so on until a stable facet is reached; each stable facet collects the probability of
//! every facet that ends on it.
//!
//! ```
//! use gtpfa::{assets, rest};
//! use gtpfa::math::Vec3;
//! let cube = assets::object("cube_pick").unwrap();
//! let poses = rest::stable_poses(&cube, 0.0).unwrap();
//! assert_eq!(poses.len(), 6, "a cube rests on any of its faces");
//! for p in &poses {
//!     assert!((p.probability - 1.0 / 6.0).abs() < 1e-3);
//!     // The lowest point is on the table.
//!     assert!(rest::lowest_z(&cube, &p.world_from_object).abs() < 1e-5);
//! }
//! ```

use serde::{Deserialize, Serialize};

use crate::error::{Error, Location, Result};
use crate::math::{Pose, Quat, Vec3};
use crate::object::ObjectModel;

/// One way the object can rest on the table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RestPose {
    /// `world_from_object`: the object on the table (lowest point at the table height, the
    /// object frame's origin above the world origin).
    pub world_from_object: Pose,
    /// Probability of coming to rest this way when dropped from a random orientation (1 for a
    /// pose that was asked for rather than found).
    pub probability: f32,
    /// Outward normal of the facet the object stands on, in the object frame (`None` when the
    /// pose was asked for).
    pub support_normal: Option<Vec3>,
}

/// The lowest world height of the object placed at `world_from_object` (over the vertices of
/// its surface meshes).
pub fn lowest_z(object: &ObjectModel, world_from_object: &Pose) -> f32 {
    object
        .surfaces
        .iter()
        .flat_map(|m| m.vertices.iter())
        .map(|v| world_from_object.transform_point(*v).z)
        .fold(f32::INFINITY, f32::min)
}

/// The object in orientation `rotation` with its lowest point at `table_height`; the object
/// frame's origin keeps `x = y = 0`.
///
/// ```
/// use gtpfa::{assets, rest};
/// use gtpfa::math::Quat;
/// let cube = assets::object("cube_pick").unwrap(); // 4 cm, origin at its centre
/// let p = rest::on_table(&cube, Quat::IDENTITY, 0.0);
/// assert!((p.world_from_object.translation.z - 0.02).abs() < 1e-6);
/// ```
pub fn on_table(object: &ObjectModel, rotation: Quat, table_height: f32) -> RestPose {
    let turned = Pose::from_rotation(rotation);
    let low = lowest_z(object, &turned);
    let shift = if low.is_finite() { table_height - low } else { table_height };
    RestPose {
        world_from_object: Pose::from_parts(Vec3::new(0.0, 0.0, shift), rotation),
        probability: 1.0,
        support_normal: None,
    }
}

/// A facet of the convex hull: coplanar triangles.
#[derive(Debug)]
struct Facet {
    normal: Vec3,
    offset: f32,
    triangles: Vec<[u32; 3]>,
}

/// The object's quasi-static resting poses on a table at `table_height`, most probable first
/// (see the module documentation). Probabilities sum to 1.
///
/// Fails when the object has no volume to stand on (fewer than four non-coplanar vertices).
pub fn stable_poses(object: &ObjectModel, table_height: f32) -> Result<Vec<RestPose>> {
    let points: Vec<Vec3> = object.surfaces.iter().flat_map(|m| m.vertices.iter().copied()).collect();
    let flat = || {
        Error::invalid(
            Location::default(),
            format!("object `{}` is flat or empty: it has no resting face", object.name),
        )
    };
    let (verts, tris) = parry3d::transformation::try_convex_hull(&points).map_err(|_| flat())?;
    if tris.len() < 4 {
        return Err(flat());
    }
    let size = (object.aabb.maxs - object.aabb.mins).length().max(1e-6);
    let com = object.com();
    let facets = facets(&verts, &tris, size, com);
    let edges = edge_facets(&facets);

    // Landing probabilities: solid angle at the centre of mass.
    let landing: Vec<f64> = facets
        .iter()
        .map(|f| f.triangles.iter().map(|t| solid_angle(com, t.map(|i| verts[i as usize]))).sum::<f64>())
        .collect();
    let total: f64 = landing.iter().sum();
    if total.is_nan() || total <= 0.0 {
        return Err(flat());
    }

    // Where each facet tips to.
    let next: Vec<Option<usize>> = facets.iter().enumerate().map(|(k, f)| tips_to(k, f, &verts, com, &edges)).collect();
    let mut mass = vec![0.0_f64; facets.len()];
    for (k, land) in landing.iter().enumerate() {
        let mut at = k;
        let mut steps = 0;
        while let Some(n) = next[at] {
            at = n;
            steps += 1;
            if steps > facets.len() {
                break; // a cycle (numerically flat rim): keep where it stopped
            }
        }
        mass[at] += land / total;
    }
    let mut out: Vec<RestPose> = facets
        .iter()
        .zip(&mass)
        .filter(|(_, m)| **m > 1e-9)
        .map(|(f, m)| {
            let rotation = Quat::from_rotation_arc(f.normal, -Vec3::Z);
            RestPose {
                support_normal: Some(f.normal),
                probability: *m as f32,
                ..on_table(object, rotation, table_height)
            }
        })
        .collect();
    out.sort_by(|a, b| b.probability.total_cmp(&a.probability));
    Ok(out)
}

/// Groups hull triangles by their plane (a convex hull has one facet per plane), each wound
/// counter-clockwise seen from outside (away from `inner`, a point inside the hull).
fn facets(verts: &[Vec3], tris: &[[u32; 3]], size: f32, inner: Vec3) -> Vec<Facet> {
    let mut out: Vec<Facet> = Vec::new();
    for t in tris {
        let [a, b, c] = t.map(|i| verts[i as usize]);
        let mut n = (b - a).cross(c - a);
        if n.length() <= 1e-12 * size * size {
            continue;
        }
        let mut t = *t;
        if n.dot(a - inner) < 0.0 {
            n = -n;
            t.swap(1, 2);
        }
        let n = n.normalize();
        let d = n.dot(a);
        match out.iter_mut().find(|f| f.normal.dot(n) > 0.999_85 && (f.offset - d).abs() < 1e-4 * size) {
            Some(f) => f.triangles.push(t),
            None => out.push(Facet { normal: n, offset: d, triangles: vec![t] }),
        }
    }
    out
}

/// For each directed edge `(a, b)` of a facet's triangles, the facet it belongs to.
fn edge_facets(facets: &[Facet]) -> std::collections::HashMap<(u32, u32), usize> {
    let mut m = std::collections::HashMap::new();
    for (k, f) in facets.iter().enumerate() {
        for t in &f.triangles {
            for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
                m.insert((a, b), k);
            }
        }
    }
    m
}

/// The facet the object tips onto from facet `k`, or `None` when the centre of mass projects
/// inside it (stable).
fn tips_to(
    k: usize,
    f: &Facet,
    verts: &[Vec3],
    com: Vec3,
    edges: &std::collections::HashMap<(u32, u32), usize>,
) -> Option<usize> {
    let q = com - f.normal * (f.normal.dot(com) - f.offset);
    let inside = f.triangles.iter().any(|t| in_triangle(q, t.map(|i| verts[i as usize]), f.normal));
    if inside {
        return None;
    }
    // Boundary edges: their reverse belongs to another facet. Tip over the one nearest to q
    // among those q lies beyond.
    let mut best: Option<(f32, usize)> = None;
    for t in &f.triangles {
        for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
            let Some(&other) = edges.get(&(b, a)) else { continue };
            if other == k {
                continue;
            }
            let (pa, pb) = (verts[a as usize], verts[b as usize]);
            // Outward side of the edge within the facet's plane.
            let out = (pb - pa).cross(f.normal);
            if out.dot(q - pa) <= 0.0 {
                continue;
            }
            let d = distance_to_segment(q, pa, pb);
            if best.is_none_or(|(bd, _)| d < bd) {
                best = Some((d, other));
            }
        }
    }
    best.map(|(_, o)| o)
}

fn in_triangle(q: Vec3, [a, b, c]: [Vec3; 3], n: Vec3) -> bool {
    let tol = -1e-7;
    (b - a).cross(q - a).dot(n) >= tol && (c - b).cross(q - b).dot(n) >= tol && (a - c).cross(q - c).dot(n) >= tol
}

fn distance_to_segment(q: Vec3, a: Vec3, b: Vec3) -> f32 {
    let ab = b - a;
    let t = ((q - a).dot(ab) / ab.length_squared().max(1e-20)).clamp(0.0, 1.0);
    (a + ab * t - q).length()
}

/// The solid angle a triangle subtends at `o` (Van Oosterom and Strackee's formula), steradians.
fn solid_angle(o: Vec3, [a, b, c]: [Vec3; 3]) -> f64 {
    let v = |p: Vec3| {
        let d = p - o;
        [f64::from(d.x), f64::from(d.y), f64::from(d.z)]
    };
    let (a, b, c) = (v(a), v(b), v(c));
    let dot = |x: [f64; 3], y: [f64; 3]| x[0] * y[0] + x[1] * y[1] + x[2] * y[2];
    let len = |x: [f64; 3]| dot(x, x).sqrt();
    let cross =
        |x: [f64; 3], y: [f64; 3]| [x[1] * y[2] - x[2] * y[1], x[2] * y[0] - x[0] * y[2], x[0] * y[1] - x[1] * y[0]];
    let (la, lb, lc) = (len(a), len(b), len(c));
    let num = dot(a, cross(b, c));
    let den = la * lb * lc + dot(a, b) * lc + dot(a, c) * lb + dot(b, c) * la;
    2.0 * num.atan2(den).abs()
}
