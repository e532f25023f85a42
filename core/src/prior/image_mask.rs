//! 2D image masks: the paper's real-robot path. A label image from a camera (Set-of-Mark
//! segments), the camera's intrinsics and pose, and a role per label; candidates' contacts are
//! projected into the image and looked up.
//!
//! The camera follows the OpenCV convention: `+x` right, `+y` down, `+z` forward (optical
//! axis); a point `p_camera` projects to `u = fx·x/z + cx`, `v = fy·y/z + cy` (pixels, origin at
//! the top-left corner of the top-left pixel, so pixel `(i, j)` covers `u ∈ [i, i+1)`).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::mask::{PriorVerdict, Verdict};
use crate::error::{Error, Location, Result};
use crate::math::{Pose, Vec3};

/// Pinhole intrinsics and image size.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CameraIntrinsics {
    /// Focal length along x, pixels.
    pub fx: f32,
    /// Focal length along y, pixels.
    pub fy: f32,
    /// Principal point x, pixels.
    pub cx: f32,
    /// Principal point y, pixels.
    pub cy: f32,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
}

/// What a label of the mask means for grasping.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MaskRole {
    /// Grasp here.
    Preferred,
    /// Never touch.
    Forbidden,
    /// Kept with a penalty.
    Buffer,
    /// No opinion (background, other objects).
    Ignore,
}

/// A label image with roles, seen by a posed camera.
#[derive(Clone, Debug, PartialEq)]
pub struct ImageMaskPrior {
    camera: CameraIntrinsics,
    world_from_camera: Pose,
    labels: Vec<u32>,
    roles: BTreeMap<u32, MaskRole>,
}

impl ImageMaskPrior {
    /// Checks that the label image has `width × height` entries and the intrinsics are sane.
    /// Labels without a role are [`MaskRole::Ignore`].
    pub fn new(
        camera: CameraIntrinsics,
        world_from_camera: Pose,
        labels: Vec<u32>,
        label_size: (u32, u32),
        roles: BTreeMap<u32, MaskRole>,
    ) -> Result<Self> {
        let field = |f: &str| Location { row: None, field: Some(f.into()) };
        if label_size != (camera.width, camera.height) {
            return Err(Error::invalid(
                field("mask"),
                format!(
                    "mask image is {}×{} but the camera is {}×{}",
                    label_size.0, label_size.1, camera.width, camera.height
                ),
            ));
        }
        if labels.len() != camera.width as usize * camera.height as usize {
            return Err(Error::invalid(
                field("mask"),
                format!("mask has {} labels, expected {}×{}", labels.len(), camera.width, camera.height),
            ));
        }
        let ok = [camera.fx, camera.fy, camera.cx, camera.cy].iter().all(|v| v.is_finite())
            && camera.fx > 0.0
            && camera.fy > 0.0;
        if !ok {
            return Err(Error::invalid(field("intrinsics"), "intrinsics must be finite with positive focal lengths"));
        }
        if !world_from_camera.is_finite() {
            return Err(Error::invalid(field("extrinsics"), "camera pose is not finite"));
        }
        Ok(Self { camera, world_from_camera, labels, roles })
    }

    /// Pixel coordinates `(u, v)` of a world point, or `None` behind the camera.
    ///
    /// ```
    /// use gtpfa::prior::{CameraIntrinsics, ImageMaskPrior};
    /// use gtpfa::math::{Pose, Vec3};
    /// let cam = CameraIntrinsics { fx: 100.0, fy: 100.0, cx: 50.0, cy: 40.0, width: 100, height: 80 };
    /// let m = ImageMaskPrior::new(cam, Pose::IDENTITY, vec![0; 8000], (100, 80), Default::default()).unwrap();
    /// assert_eq!(m.project(Vec3::new(0.1, -0.2, 1.0)), Some((60.0, 20.0)));
    /// ```
    pub fn project(&self, p_world: Vec3) -> Option<(f32, f32)> {
        let p = self.world_from_camera.inverse_transform_point(p_world);
        if p.z <= 1e-6 {
            return None;
        }
        let c = &self.camera;
        Some((c.fx * p.x / p.z + c.cx, c.fy * p.y / p.z + c.cy))
    }

    /// The label under a world point, `None` outside the image or behind the camera.
    pub fn label_at(&self, p_world: Vec3) -> Option<u32> {
        let (u, v) = self.project(p_world)?;
        if u < 0.0 || v < 0.0 {
            return None;
        }
        let (i, j) = (u.floor() as u64, v.floor() as u64);
        if i >= u64::from(self.camera.width) || j >= u64::from(self.camera.height) {
            return None;
        }
        self.labels.get(j as usize * self.camera.width as usize + i as usize).copied()
    }

    /// The role of a label.
    pub fn role(&self, label: u32) -> MaskRole {
        self.roles.get(&label).copied().unwrap_or(MaskRole::Ignore)
    }

    /// Verdict for a candidate from its contact points in the world frame. A contact outside
    /// the image cannot be judged: the candidate becomes `buffer` (documented fallback, never a
    /// silent keep).
    pub fn evaluate(&self, contacts_world: &[Vec3]) -> PriorVerdict {
        let mut preferred = 0;
        let mut buffer: Option<String> = None;
        for (k, p) in contacts_world.iter().enumerate() {
            match self.label_at(*p) {
                None => {
                    buffer.get_or_insert(format!("buffer: contact {k} projects outside the mask image"));
                }
                Some(l) => match self.role(l) {
                    MaskRole::Forbidden => {
                        return PriorVerdict {
                            verdict: Verdict::Drop,
                            s_prior: -1.0,
                            code: "forbidden_region".into(),
                            reason: format!("dropped: contact {k} on mask label {l} (forbidden)"),
                        };
                    }
                    MaskRole::Buffer => {
                        buffer.get_or_insert(format!("buffer: contact {k} on mask label {l} (buffer)"));
                    }
                    MaskRole::Preferred => preferred += 1,
                    MaskRole::Ignore => {}
                },
            }
        }
        if let Some(reason) = buffer {
            return PriorVerdict { verdict: Verdict::Buffer, s_prior: -0.5, code: "buffer_region".into(), reason };
        }
        let n = contacts_world.len().max(2);
        PriorVerdict {
            verdict: Verdict::Keep,
            s_prior: if contacts_world.is_empty() { 0.0 } else { preferred as f32 / n as f32 },
            code: if preferred > 0 { "preferred".into() } else { "neutral".into() },
            reason: format!("kept: {preferred} contact(s) on preferred labels"),
        }
    }
}
