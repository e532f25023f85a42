//! Maths types (glam, as re-exported by parry) and validated constructors.
//!
//! Transforms are named after the frames they map between and applied on the left:
//! `world_from_object * p_object` gives the point in the world frame. All lengths are in metres,
//! angles in radians.

pub use parry3d::glamx::Quat;
pub use parry3d::math::{Mat3, Pose, Vec3};

use crate::error::{Error, Location, Result};

/// Largest deviation from orthonormality accepted for a rotation matrix (per entry of `RᵀR − I`).
pub const ROTATION_TOLERANCE: f32 = 1e-3;

/// Checks that `m` is a proper rotation (orthonormal, determinant +1, finite) and returns it as a
/// unit quaternion.
///
/// ```
/// use gtpfa::math::{rotation_from_matrix, Mat3};
/// let q = rotation_from_matrix(&Mat3::IDENTITY, Default::default()).unwrap();
/// assert!((q.w - 1.0).abs() < 1e-6);
/// // A reflection is not a rotation:
/// let flip = Mat3::from_diagonal([1.0, 1.0, -1.0].into());
/// assert!(rotation_from_matrix(&flip, Default::default()).is_err());
/// ```
pub fn rotation_from_matrix(m: &Mat3, location: Location) -> Result<Quat> {
    let cols = m.to_cols_array();
    if cols.iter().any(|v| !v.is_finite()) {
        return Err(Error::invalid(location, "rotation matrix has a NaN or infinite entry"));
    }
    let rtr = m.transpose() * *m;
    let err = (rtr - Mat3::IDENTITY).to_cols_array().iter().fold(0.0_f32, |a, v| a.max(v.abs()));
    if err > ROTATION_TOLERANCE {
        return Err(Error::invalid(
            location,
            format!("matrix is not a rotation: columns are not orthonormal (max |RᵀR − I| = {err:.3e})"),
        ));
    }
    let det = m.determinant();
    if det < 0.0 {
        return Err(Error::invalid(location, format!("matrix is a reflection, not a rotation (determinant {det:.4})")));
    }
    Ok(Quat::from_mat3(m).normalize())
}

/// Checks that every component of `v` is finite.
pub fn finite_vec(v: Vec3, location: Location) -> Result<Vec3> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(Error::invalid(location, format!("vector {v} has a NaN or infinite component")))
    }
}

/// A pose given by an orthonormal frame: the columns are the x, y, z axes in the parent frame.
pub fn pose_from_axes(x: Vec3, y: Vec3, z: Vec3, translation: Vec3) -> Pose {
    Pose::from_parts(translation, Quat::from_mat3(&Mat3::from_cols(x, y, z)).normalize())
}

/// Any unit vector perpendicular to `v` (which must be non-zero).
pub fn any_perpendicular(v: Vec3) -> Vec3 {
    v.any_orthonormal_vector()
}
