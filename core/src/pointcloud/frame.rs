//! The grasp frame in double precision, as the point-cloud rules see it.

use parry3d::glamx::{DMat3, DVec3};

use crate::grasp::Grasp;

/// A grasp frame in `f64`: the grasp centre and the three axes of [`crate::grasp`]'s convention
/// (`x` binormal, `y` closing, `z` approach), in the point cloud's frame.
///
/// Both point-cloud rules classify points by their coordinates in this frame. The axes come from
/// the grasp's `f32` quaternion `(x, y, z, w)`, widened to `f64`, normalised with
/// `n = sqrt(((x·x + y·y) + z·z) + w·w)`, and turned into a matrix with the usual formula
/// (`x2 = x + x`, `xx = x·x2`, `wz = w·z2`, …; column 0 = `(1 − (yy + zz), xy + wz, xz − wy)`,
/// column 1 = `(xy − wz, 1 − (xx + zz), yz + wx)`, column 2 = `(xz + wy, yz − wx, 1 − (xx + yy))`),
/// each operation rounded once, so a peer can build the bit-identical matrix.
///
/// A point `p` has grasp coordinates `[d·x, d·y, d·z]` with `d = p − centre`, each dot product
/// summed left to right (`d.x·a.x + d.y·a.y + d.z·a.z`), which is what numpy's
/// `(p − t) @ R` computes for GraspNet's `R = [z, y, −x]` (GraspNet `x` = our `z`, GraspNet `y`
/// = our `y`, GraspNet `z` = our `−x`).
///
/// ```
/// use gtpfa::grasp::Grasp;
/// use gtpfa::math::{Pose, Vec3};
/// use gtpfa::pointcloud::GraspFrame;
/// use parry3d::glamx::DVec3;
/// let g = Grasp::new(Pose::from_translation(Vec3::new(0.0, 0.0, 1.0)), 0.05);
/// let f = GraspFrame::from_grasp(&g);
/// assert_eq!(f.to_local(DVec3::new(0.25, -0.5, 1.5)), DVec3::new(0.25, -0.5, 0.5));
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GraspFrame {
    /// The grasp centre.
    pub centre: DVec3,
    /// Columns: binormal (`x`), closing (`y`) and approach (`z`) axes.
    pub axes: DMat3,
}

impl GraspFrame {
    /// The frame of `grasp` (see the type's docs for the exact arithmetic).
    pub fn from_grasp(grasp: &Grasp) -> Self {
        let q = grasp.pose.rotation;
        let t = grasp.pose.translation;
        let (mut x, mut y, mut z, mut w) = (f64::from(q.x), f64::from(q.y), f64::from(q.z), f64::from(q.w));
        let n = (x * x + y * y + z * z + w * w).sqrt();
        x /= n;
        y /= n;
        z /= n;
        w /= n;
        let (x2, y2, z2) = (x + x, y + y, z + z);
        let (xx, xy, xz) = (x * x2, x * y2, x * z2);
        let (yy, yz, zz) = (y * y2, y * z2, z * z2);
        let (wx, wy, wz) = (w * x2, w * y2, w * z2);
        let axes = DMat3::from_cols(
            DVec3::new(1.0 - (yy + zz), xy + wz, xz - wy),
            DVec3::new(xy - wz, 1.0 - (xx + zz), yz + wx),
            DVec3::new(xz + wy, yz - wx, 1.0 - (xx + yy)),
        );
        Self { centre: DVec3::new(f64::from(t.x), f64::from(t.y), f64::from(t.z)), axes }
    }

    /// Coordinates of the point `p` (cloud frame) in this grasp frame.
    #[inline]
    pub fn to_local(&self, p: DVec3) -> DVec3 {
        let d = p - self.centre;
        DVec3::new(dot(d, self.axes.x_axis), dot(d, self.axes.y_axis), dot(d, self.axes.z_axis))
    }

    /// The point with grasp-frame coordinates `local`, in the cloud frame.
    pub fn to_cloud(&self, local: DVec3) -> DVec3 {
        self.centre + self.axes.x_axis * local.x + self.axes.y_axis * local.y + self.axes.z_axis * local.z
    }
}

/// Left-to-right dot product (kept explicit so the rounding order is documented and stable).
#[inline]
pub(crate) fn dot(a: DVec3, b: DVec3) -> f64 {
    a.x * b.x + a.y * b.y + a.z * b.z
}

/// An axis-aligned box in grasp coordinates, `lo ≤ local ≤ hi`, used to find candidate points.
#[derive(Clone, Copy, Debug)]
pub(crate) struct LocalBox {
    pub lo: DVec3,
    pub hi: DVec3,
}

impl LocalBox {
    /// Whether the box has no volume worth querying (some `hi < lo`, or NaN).
    pub fn is_empty(&self) -> bool {
        !(self.lo.x <= self.hi.x && self.lo.y <= self.hi.y && self.lo.z <= self.hi.z)
    }
}
