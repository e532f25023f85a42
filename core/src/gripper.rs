//! Parallel-jaw gripper models: named presets and custom grippers from TOML or JSON.
//!
//! A gripper is described in the [grasp frame](crate::grasp) by a few boxes: two fingers, a palm
//! joining them, and optional extra boxes (a wrist, a camera mount). Everything is in metres.
//!
//! ```text
//!        x (height) out of the page
//!        ┌──┐            ┌──┐   ← finger tips at z = depth
//!        │  │            │  │
//!        │  │   origin   │  │   fingers: `finger.length` along z, `finger.thickness` along y
//!        │  │     ·      │  │
//!        │  └────────────┘  │   ← palm: `palm.thickness` along z, spans both fingers along y
//!        └──────────────────┘
//!   y ←──── width (opening) ────→
//! ```
//!
//! A custom gripper is a short TOML file:
//!
//! ```
//! let toml = r#"
//! name = "my-jaw"
//! min_width = 0.0
//! max_width = 0.11
//! tcp_depth = 0.012
//! [finger]
//! length = 0.05
//! thickness = 0.012
//! height = 0.025
//! [palm]
//! thickness = 0.03
//! height = 0.06
//! "#;
//! let g = gtpfa::gripper::Gripper::from_toml_str(toml).unwrap();
//! assert_eq!(g.name, "my-jaw");
//! assert!(g.palm.extra_width == 0.0);
//! ```

use serde::{Deserialize, Serialize};

use crate::error::{Error, Location, Result};
use crate::math::{Pose, Vec3};

/// A finger's box dimensions.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Finger {
    /// Extent along the approach axis (z), metres.
    pub length: f32,
    /// Extent along the closing axis (y), metres.
    pub thickness: f32,
    /// Extent along the binormal axis (x), metres.
    pub height: f32,
}

/// The palm (hand body behind the fingers).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Palm {
    /// Extent along the approach axis (z), metres.
    pub thickness: f32,
    /// Extent along the binormal axis (x), metres.
    pub height: f32,
    /// Extra extent along y on each side beyond the outer finger faces at maximum opening.
    #[serde(default)]
    pub extra_width: f32,
    /// When true the palm spans the *current* opening plus the fingers (GraspNet's model); when
    /// false it spans the maximum opening (a real hand body does not shrink).
    #[serde(default)]
    pub follows_opening: bool,
}

/// An extra collision box fixed to the palm, given in the grasp frame of a grasp with depth 0.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExtraBox {
    /// A label for reports.
    pub name: Option<String>,
    /// Box centre, metres, relative to the palm's back face centre (z pointing to the tips).
    pub centre: [f32; 3],
    /// Half extents, metres.
    pub half_extents: [f32; 3],
}

/// A parallel-jaw gripper model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gripper {
    /// Name (a preset name or the custom file's `name`).
    pub name: String,
    /// Smallest opening the jaws can hold, metres.
    #[serde(default)]
    pub min_width: f32,
    /// Largest opening, metres.
    pub max_width: f32,
    /// Default reach of the finger tips beyond the grasp centre (the TCP), metres.
    pub tcp_depth: f32,
    /// Finger boxes.
    pub finger: Finger,
    /// Palm box.
    pub palm: Palm,
    /// Contact pad length along z (the part of the finger's inner face that touches), metres;
    /// 0 means the whole finger length.
    #[serde(default)]
    pub pad_length: f32,
    /// Extra boxes (wrist, camera…), behind the palm.
    #[serde(default)]
    pub extras: Vec<ExtraBox>,
}

/// One box of a gripper posed in the grasp frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GripperBox {
    /// Which body this box belongs to.
    pub body: GripperBody,
    /// `grasp_from_box`.
    pub pose: Pose,
    /// Half extents.
    pub half_extents: Vec3,
}

/// The bodies of a gripper, for reports.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GripperBody {
    /// The finger at −y (moves towards +y when closing).
    LeftFinger,
    /// The finger at +y.
    RightFinger,
    /// The palm.
    Palm,
    /// An extra box.
    Extra,
}

/// Names of the built-in presets.
pub const PRESETS: [&str; 3] = ["panda", "robotiq-2f85", "graspnet"];

/// The largest size a gripper file may give any dimension, metres: a bigger number is a unit
/// mistake (millimetres written as metres), not a parallel-jaw gripper.
pub const MAX_DIMENSION: f32 = 1.0;

impl Gripper {
    /// A built-in preset by name: `panda`, `robotiq-2f85` or `graspnet`.
    ///
    /// ```
    /// let g = gtpfa::gripper::Gripper::preset("panda").unwrap();
    /// assert_eq!(g.max_width, 0.08);
    /// assert!(gtpfa::gripper::Gripper::preset("pandas").is_err());
    /// ```
    pub fn preset(name: &str) -> Result<Self> {
        match name {
            "panda" => Ok(Self::panda()),
            "robotiq-2f85" | "robotiq_2f85" | "2f85" => Ok(Self::robotiq_2f85()),
            "graspnet" => Ok(Self::graspnet()),
            _ => Err(Error::unknown("gripper", name, PRESETS)),
        }
    }

    /// Franka/ManiSkill Panda hand. Opening 0–0.08 m; the TCP is 0.1034 m along the hand's z axis,
    /// at the centre of the 18.5 mm long pads, so the tips reach ≈ 9 mm beyond it. Fingers are
    /// modelled as 54 mm long (finger base at 0.0584 m on the hand axis), 20 mm tall and 12 mm
    /// thick; the hand body is 58.4 mm deep, 63 mm tall and 204 mm wide.
    pub fn panda() -> Self {
        Self {
            name: "panda".into(),
            min_width: 0.0,
            max_width: 0.08,
            tcp_depth: 0.00925,
            finger: Finger { length: 0.054, thickness: 0.012, height: 0.02 },
            palm: Palm { thickness: 0.0584, height: 0.063, extra_width: 0.0, follows_opening: false },
            pad_length: 0.0185,
            extras: vec![],
        }
    }

    /// Robotiq 2F-85: opening 0–0.085 m, 22 mm wide pads, ~40 mm fingers beyond a ~75 mm base.
    /// The linkage is approximated by boxes.
    pub fn robotiq_2f85() -> Self {
        Self {
            name: "robotiq-2f85".into(),
            min_width: 0.0,
            max_width: 0.085,
            tcp_depth: 0.015,
            finger: Finger { length: 0.045, thickness: 0.012, height: 0.022 },
            palm: Palm { thickness: 0.08, height: 0.075, extra_width: 0.0, follows_opening: false },
            pad_length: 0.0375,
            extras: vec![],
        }
    }

    /// The gripper graspnet-baseline's model-free collision detector assumes: 60 mm fingers, 10 mm
    /// thick, a 10 mm "bottom" that follows the opening, opening up to 0.1 m, height 0.02 m.
    pub fn graspnet() -> Self {
        Self {
            name: "graspnet".into(),
            min_width: 0.0,
            max_width: 0.1,
            tcp_depth: 0.02,
            finger: Finger { length: 0.06, thickness: 0.01, height: 0.02 },
            palm: Palm { thickness: 0.01, height: 0.02, extra_width: 0.0, follows_opening: true },
            pad_length: 0.0,
            extras: vec![],
        }
    }

    /// Parses a custom gripper from TOML and validates it.
    pub fn from_toml_str(s: &str) -> Result<Self> {
        let g: Self = toml::from_str(crate::io::strip_bom(s)).map_err(|e| Error::parse("TOML", e))?;
        g.validate()?;
        Ok(g)
    }

    /// Parses a custom gripper from JSON and validates it.
    pub fn from_json_str(s: &str) -> Result<Self> {
        let g: Self = serde_json::from_str(crate::io::strip_bom(s)).map_err(|e| Error::parse("JSON", e))?;
        g.validate()?;
        Ok(g)
    }

    /// Checks that all dimensions are finite, positive where they must be and at most
    /// [`MAX_DIMENSION`], that the TCP and the pads lie on the fingers (`tcp_depth` and
    /// `pad_length` at most `finger.length`) and that `min_width <= max_width`.
    pub fn validate(&self) -> Result<()> {
        let dims = [
            ("max_width", self.max_width, true),
            ("min_width", self.min_width, false),
            ("tcp_depth", self.tcp_depth, false),
            ("finger.length", self.finger.length, true),
            ("finger.thickness", self.finger.thickness, true),
            ("finger.height", self.finger.height, true),
            ("palm.thickness", self.palm.thickness, true),
            ("palm.height", self.palm.height, true),
            ("palm.extra_width", self.palm.extra_width, false),
            ("pad_length", self.pad_length, false),
        ];
        let at = |field: &str| Location { row: None, field: Some(field.into()) };
        for (field, v, strictly) in dims {
            let bad = !v.is_finite() || v < 0.0 || (strictly && v == 0.0);
            if bad {
                return Err(Error::invalid(
                    at(field),
                    format!(
                        "gripper `{}`: {field} must be {} (got {v})",
                        self.name,
                        if strictly { "> 0" } else { ">= 0" }
                    ),
                ));
            }
            if v > MAX_DIMENSION {
                return Err(Error::invalid(
                    at(field),
                    format!(
                        "gripper `{}`: {field} = {v} m is larger than {MAX_DIMENSION} m (sizes are in metres, not millimetres)",
                        self.name
                    ),
                ));
            }
        }
        for (field, v) in [("tcp_depth", self.tcp_depth), ("pad_length", self.pad_length)] {
            if v > self.finger.length {
                return Err(Error::invalid(
                    at(field),
                    format!(
                        "gripper `{}`: {field} = {v} m is beyond the finger length (finger.length = {} m); \
                         it must lie on the fingers",
                        self.name, self.finger.length
                    ),
                ));
            }
        }
        if self.min_width > self.max_width {
            return Err(Error::invalid(
                Location { row: None, field: Some("min_width".into()) },
                format!("gripper `{}`: min_width {} exceeds max_width {}", self.name, self.min_width, self.max_width),
            ));
        }
        for (i, e) in self.extras.iter().enumerate() {
            if e.half_extents.iter().chain(&e.centre).any(|v| !v.is_finite())
                || e.half_extents.iter().any(|v| *v <= 0.0)
            {
                return Err(Error::invalid(
                    Location::field(i, "extras.half_extents"),
                    format!("gripper `{}`: extra box {i} needs finite, positive half extents", self.name),
                ));
            }
            for (field, values) in [("extras.half_extents", &e.half_extents), ("extras.centre", &e.centre)] {
                if let Some(v) = values.iter().find(|v| v.abs() > MAX_DIMENSION) {
                    return Err(Error::invalid(
                        Location::field(i, field),
                        format!(
                            "gripper `{}`: extra box {i}: {field} has {v} m, larger than {MAX_DIMENSION} m \
                             (sizes are in metres, not millimetres)",
                            self.name
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Length of the contact pad along z (the whole finger when `pad_length` is 0).
    pub fn pad_length(&self) -> f32 {
        if self.pad_length > 0.0 { self.pad_length.min(self.finger.length) } else { self.finger.length }
    }

    /// The boxes of the gripper in the grasp frame, for an opening `width` and tip `depth`.
    ///
    /// ```
    /// use gtpfa::gripper::{Gripper, GripperBody};
    /// let g = Gripper::panda();
    /// let boxes = g.boxes(0.06, 0.01);
    /// let left = boxes.iter().find(|b| b.body == GripperBody::LeftFinger).unwrap();
    /// // Inner face of the left finger at y = -0.03, tip at z = 0.01.
    /// let inner = left.pose.translation.y + left.half_extents.y;
    /// assert!((inner + 0.03).abs() < 1e-6);
    /// assert!((left.pose.translation.z + left.half_extents.z - 0.01).abs() < 1e-6);
    /// ```
    pub fn boxes(&self, width: f32, depth: f32) -> Vec<GripperBox> {
        let f = self.finger;
        let half_w = width * 0.5;
        let finger_z = depth - f.length * 0.5;
        let finger_half = Vec3::new(f.height * 0.5, f.thickness * 0.5, f.length * 0.5);
        let mut out = vec![
            GripperBox {
                body: GripperBody::LeftFinger,
                pose: Pose::from_translation(Vec3::new(0.0, -(half_w + f.thickness * 0.5), finger_z)),
                half_extents: finger_half,
            },
            GripperBox {
                body: GripperBody::RightFinger,
                pose: Pose::from_translation(Vec3::new(0.0, half_w + f.thickness * 0.5, finger_z)),
                half_extents: finger_half,
            },
        ];
        let palm_span = if self.palm.follows_opening { width } else { self.max_width.max(width) };
        let palm_half_y = palm_span * 0.5 + f.thickness + self.palm.extra_width;
        let palm_back = depth - f.length - self.palm.thickness;
        out.push(GripperBox {
            body: GripperBody::Palm,
            pose: Pose::from_translation(Vec3::new(0.0, 0.0, palm_back + self.palm.thickness * 0.5)),
            half_extents: Vec3::new(self.palm.height * 0.5, palm_half_y, self.palm.thickness * 0.5),
        });
        for e in &self.extras {
            let c = Vec3::from(e.centre);
            out.push(GripperBox {
                body: GripperBody::Extra,
                pose: Pose::from_translation(Vec3::new(c.x, c.y, palm_back + c.z)),
                half_extents: Vec3::from(e.half_extents),
            });
        }
        out
    }
}
