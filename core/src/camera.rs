//! Cameras: how a world point maps to image pixels.
//!
//! [`Camera`] is a look-at camera in the world frame: `forward = normalize(target − eye)`,
//! `right = normalize(forward × up)`, `up' = right × forward`. A world point `p` with
//! `d = p − eye` maps to `(x, y, z) = (d·right, d·up', d·forward)` and then to pixels (origin at
//! the top-left corner, y down):
//! - orthographic: `u = W/2 + s·x`, `v = H/2 − s·y` with `s` = pixels per metre;
//! - perspective: `u = W/2 + f·x/z`, `v = H/2 − f·y/z` with focal length `f` in pixels.
//!
//! [`Camera::fit`] frames a set of points from a [`View`] (azimuth and elevation of the eye
//! around their centre). The Set-of-Mark image ([`crate::som`]) is drawn with such a camera, and
//! the mark file ([`crate::prior::MarkFile`]) records it in the serde form of this module.
//!
//! ```
//! use gtpfa::camera::{Camera, Projection};
//! use gtpfa::math::Vec3;
//! let camera = Camera {
//!     eye: [0.0, 0.0, 1.0],
//!     target: [0.0, 0.0, 0.0],
//!     up: [0.0, 1.0, 0.0],
//!     projection: Projection::Orthographic { pixels_per_metre: 100.0 },
//!     width: 200,
//!     height: 100,
//! };
//! // The target maps to the image centre, one metre in front of the eye.
//! assert_eq!(camera.project(Vec3::ZERO), Some([100.0, 50.0, 1.0]));
//! // +y (the camera's up) is towards the top of the image.
//! assert_eq!(camera.project(Vec3::new(0.0, 0.1, 0.0)), Some([100.0, 40.0, 1.0]));
//! ```
//!
//! Fitting a camera to points keeps every one of them inside the image:
//!
//! ```
//! use gtpfa::camera::{Camera, View};
//! use gtpfa::math::Vec3;
//! let points = [Vec3::new(-0.1, -0.05, 0.0), Vec3::new(0.1, 0.05, 0.08)];
//! for view in [View::default(), View { fov_y_deg: Some(45.0), ..View::default() }] {
//!     let camera = Camera::fit(&view, &points, 320, 240).unwrap();
//!     for p in points {
//!         let [u, v, _] = camera.project(p).unwrap();
//!         assert!((0.0..=320.0).contains(&u) && (0.0..=240.0).contains(&v));
//!     }
//! }
//! assert!(Camera::fit(&View::default(), &[], 320, 240).is_err());
//! ```

use serde::{Deserialize, Serialize};

use crate::error::{Error, Location, Result};
use crate::math::Vec3;

/// How 3D maps to the image plane.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Projection {
    /// Parallel projection.
    Orthographic {
        /// Image scale, pixels per metre.
        pixels_per_metre: f32,
    },
    /// Pinhole projection.
    Perspective {
        /// Focal length, pixels.
        focal_px: f32,
    },
}

/// A look-at camera in the world frame (see the module docs for the maths).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Camera {
    /// Eye position, world frame, metres.
    pub eye: [f32; 3],
    /// The point looked at; it maps to the image centre.
    pub target: [f32; 3],
    /// World direction that appears upwards (need not be orthogonal to the view direction).
    pub up: [f32; 3],
    /// Orthographic or perspective.
    pub projection: Projection,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
}

/// Where the camera looks from, for [`Camera::fit`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct View {
    /// Direction of the eye from the scene centre, measured in the world xy plane from +x
    /// towards +y, degrees.
    pub azimuth_deg: f32,
    /// Height of the eye above the horizon, degrees (90 = straight down).
    pub elevation_deg: f32,
    /// `None`: orthographic; `Some(fov)`: perspective with this vertical field of view, degrees.
    pub fov_y_deg: Option<f32>,
    /// Empty border on each side, as a fraction of the image size.
    pub margin: f32,
}

impl Default for View {
    /// Oblique from above: from the front-left (−x, −y), 40° above the table, orthographic.
    fn default() -> Self {
        Self { azimuth_deg: -125.0, elevation_deg: 40.0, fov_y_deg: None, margin: 0.08 }
    }
}

impl Camera {
    /// The camera's orthonormal axes in the world frame: (right, up, forward).
    pub fn axes(&self) -> (Vec3, Vec3, Vec3) {
        let f = (Vec3::from(self.target) - Vec3::from(self.eye)).normalize_or_zero();
        let mut up = Vec3::from(self.up).normalize_or_zero();
        if f.cross(up).length_squared() < 1e-8 {
            up = if f.y.abs() < 0.9 { Vec3::Y } else { Vec3::X };
        }
        let r = f.cross(up).normalize();
        (r, r.cross(f), f)
    }

    /// Pixel coordinates `[u, v]` (top-left origin, y down) and depth along the view direction of
    /// a world point; `None` behind a perspective camera.
    pub fn project(&self, p_world: Vec3) -> Option<[f32; 3]> {
        let (r, u, f) = self.axes();
        let d = p_world - Vec3::from(self.eye);
        let (x, y, z) = (d.dot(r), d.dot(u), d.dot(f));
        let (w2, h2) = (self.width as f32 * 0.5, self.height as f32 * 0.5);
        match self.projection {
            Projection::Orthographic { pixels_per_metre: s } => Some([w2 + s * x, h2 - s * y, z]),
            Projection::Perspective { focal_px } => {
                (z > 1e-6).then(|| [w2 + focal_px * x / z, h2 - focal_px * y / z, z])
            }
        }
    }

    /// A camera of `width × height` pixels that sees every point of `points` from `view`.
    ///
    /// # Errors
    /// When the size is outside 16..=4096 pixels, `points` is empty or not finite, or the view's
    /// numbers are out of range.
    pub fn fit(view: &View, points: &[Vec3], width: u32, height: u32) -> Result<Self> {
        let field = |f: &str| Location { row: None, field: Some(f.into()) };
        check_image_size(width, height)?;
        if points.is_empty() || points.iter().any(|p| !p.is_finite()) {
            return Err(Error::invalid(field("points"), "nothing finite to frame"));
        }
        if !(view.margin.is_finite() && (0.0..0.45).contains(&view.margin)) {
            return Err(Error::invalid(field("margin"), format!("margin must be in [0, 0.45) (got {})", view.margin)));
        }
        if !view.azimuth_deg.is_finite() {
            return Err(Error::invalid(
                field("azimuth_deg"),
                format!("azimuth must be a finite number of degrees (got {})", view.azimuth_deg),
            ));
        }
        if !(view.elevation_deg.is_finite() && view.elevation_deg.abs() <= 90.0) {
            return Err(Error::invalid(
                field("elevation_deg"),
                format!("elevation must be finite and within ±90° (got {})", view.elevation_deg),
            ));
        }
        let (lo, hi) = points.iter().fold((points[0], points[0]), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
        let centre = (lo + hi) * 0.5;
        let radius = points.iter().map(|p| p.distance(centre)).fold(0.0_f32, f32::max).max(1e-3);
        let (az, el) = (view.azimuth_deg.to_radians(), view.elevation_deg.to_radians());
        let towards_eye = Vec3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
        let usable = |n: u32| n as f32 * (1.0 - 2.0 * view.margin);
        match view.fov_y_deg {
            None => {
                let mut cam = Self {
                    eye: (centre + towards_eye * (4.0 * radius)).to_array(),
                    target: centre.to_array(),
                    up: [0.0, 0.0, 1.0],
                    projection: Projection::Orthographic { pixels_per_metre: 1.0 },
                    width,
                    height,
                };
                let (r, u, _) = cam.axes();
                let (mut x0, mut x1, mut y0, mut y1) = (f32::MAX, f32::MIN, f32::MAX, f32::MIN);
                for p in points {
                    let d = *p - centre;
                    x0 = x0.min(d.dot(r));
                    x1 = x1.max(d.dot(r));
                    y0 = y0.min(d.dot(u));
                    y1 = y1.max(d.dot(u));
                }
                let s = (usable(width) / (x1 - x0).max(1e-4)).min(usable(height) / (y1 - y0).max(1e-4));
                let shift = r * ((x0 + x1) * 0.5) + u * ((y0 + y1) * 0.5);
                cam.target = (centre + shift).to_array();
                cam.eye = (centre + shift + towards_eye * (4.0 * radius)).to_array();
                cam.projection = Projection::Orthographic { pixels_per_metre: s };
                Ok(cam)
            }
            Some(fov) => {
                if !(fov.is_finite() && (1.0..=170.0).contains(&fov)) {
                    return Err(Error::invalid(
                        field("fov_y_deg"),
                        format!("field of view must be in [1, 170]° (got {fov})"),
                    ));
                }
                let half = (fov.to_radians() * 0.5).tan();
                let focal_px = height as f32 * 0.5 / half;
                // Distance at which the bounding sphere fits the shorter usable side.
                let fit_half = (usable(width).min(usable(height)) * 0.5) / focal_px;
                let dist = radius * (1.0 + fit_half * fit_half).sqrt() / fit_half;
                Ok(Self {
                    eye: (centre + towards_eye * dist).to_array(),
                    target: centre.to_array(),
                    up: [0.0, 0.0, 1.0],
                    projection: Projection::Perspective { focal_px },
                    width,
                    height,
                })
            }
        }
    }
}

/// Checks an image size: each side must be 16..=4096 pixels.
pub(crate) fn check_image_size(width: u32, height: u32) -> Result<()> {
    if !(16..=4096).contains(&width) || !(16..=4096).contains(&height) {
        return Err(Error::invalid(
            Location { row: None, field: Some("size".into()) },
            format!("image size {width}×{height}: each side must be 16..=4096 pixels"),
        ));
    }
    Ok(())
}
