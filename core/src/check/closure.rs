//! Antipodal / force-closure test of a two-contact grasp under Coulomb friction.

use crate::math::Vec3;

/// graspnetAPI's list of friction coefficients; the smallest one that closes is the grasp's
/// GraspNet-comparable quality (lower is better).
pub const GRASPNET_FRICTION_LIST: [f32; 6] = [0.2, 0.4, 0.6, 0.8, 1.0, 1.2];

/// Angle between the contact normal (either sign, as graspnetAPI does with `use_abs_value`)
/// and the line to the other contact, radians.
pub fn cone_angle(point: Vec3, normal: Vec3, other: Vec3) -> f32 {
    let diff = other - point;
    let d = diff.length();
    let n = normal.length();
    if d <= f32::EPSILON || n <= f32::EPSILON {
        return std::f32::consts::FRAC_PI_2;
    }
    let c = (normal.dot(diff).abs() / (n * d)).clamp(0.0, 1.0);
    c.acos()
}

/// The smallest friction coefficient `μ` for which both contacts lie in each other's friction
/// cone: `max(tan α₁, tan α₂)`. Two coincident contacts never close (`INFINITY`).
///
/// ```
/// use gtpfa::check::closure::min_friction;
/// use gtpfa::math::Vec3;
/// // Face-to-face on a box: normals along the contact line → μ = 0.
/// let mu = min_friction(Vec3::new(0.0, -0.02, 0.0), -Vec3::Y, Vec3::new(0.0, 0.02, 0.0), Vec3::Y);
/// assert!(mu.abs() < 1e-6);
/// // One normal tilted by 30°: μ = tan 30°.
/// let tilted = Vec3::new(0.5, -(3.0f32).sqrt() / 2.0, 0.0);
/// let mu = min_friction(Vec3::new(0.0, -0.02, 0.0), tilted, Vec3::new(0.0, 0.02, 0.0), Vec3::Y);
/// assert!((mu - 30f32.to_radians().tan()).abs() < 1e-4);
/// ```
pub fn min_friction(p1: Vec3, n1: Vec3, p2: Vec3, n2: Vec3) -> f32 {
    if (p2 - p1).length() <= f32::EPSILON {
        return f32::INFINITY;
    }
    let a1 = cone_angle(p1, n1, p2);
    let a2 = cone_angle(p2, n2, p1);
    let a = a1.max(a2);
    if a >= std::f32::consts::FRAC_PI_2 - 1e-6 { f32::INFINITY } else { a.tan() }
}

/// Whether the contacts are in force closure at friction `mu` (graspnetAPI's per-μ test:
/// `α ≤ atan μ` at both contacts).
pub fn force_closure(p1: Vec3, n1: Vec3, p2: Vec3, n2: Vec3, mu: f32) -> bool {
    if (p2 - p1).length() <= f32::EPSILON {
        return false;
    }
    let limit = mu.atan();
    cone_angle(p1, n1, p2) <= limit && cone_angle(p2, n2, p1) <= limit
}

/// The smallest coefficient of `list` (ascending) at which the contacts close, or `None`.
pub fn smallest_closing(p1: Vec3, n1: Vec3, p2: Vec3, n2: Vec3, list: &[f32]) -> Option<f32> {
    list.iter().copied().find(|&mu| force_closure(p1, n1, p2, n2, mu))
}
