//! Reason codes: why a candidate failed a check.

use serde::{Deserialize, Serialize};

/// Why a grasp candidate failed a geometry check. Every failed check adds its code, so a batch
/// can be summarised by counts (like MoveIt Grasps' filter codes).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Reason {
    /// The grasp has NaN/inf values or a bad rotation.
    InvalidGrasp,
    /// Opening width below the gripper's minimum.
    WidthTooSmall,
    /// Opening width above the gripper's maximum.
    WidthTooLarge,
    /// The open gripper intersects the target object.
    CollisionObject,
    /// The open gripper intersects another object of the scene.
    CollisionScene,
    /// The open gripper intersects the table.
    CollisionTable,
    /// Something lies in the approach corridor behind the gripper.
    ApproachBlocked,
    /// Neither finger meets the object while closing.
    Empty,
    /// Only one finger meets the object while closing.
    SingleContact,
    /// The two contacts are not in force closure at the largest friction coefficient considered.
    NoForceClosure,
}

impl Reason {
    /// All codes, in report order.
    pub const ALL: [Self; 10] = [
        Self::InvalidGrasp,
        Self::WidthTooSmall,
        Self::WidthTooLarge,
        Self::CollisionObject,
        Self::CollisionScene,
        Self::CollisionTable,
        Self::ApproachBlocked,
        Self::Empty,
        Self::SingleContact,
        Self::NoForceClosure,
    ];

    /// The snake-case code used in files.
    pub fn code(self) -> &'static str {
        match self {
            Self::InvalidGrasp => "invalid_grasp",
            Self::WidthTooSmall => "width_too_small",
            Self::WidthTooLarge => "width_too_large",
            Self::CollisionObject => "collision_object",
            Self::CollisionScene => "collision_scene",
            Self::CollisionTable => "collision_table",
            Self::ApproachBlocked => "approach_blocked",
            Self::Empty => "empty",
            Self::SingleContact => "single_contact",
            Self::NoForceClosure => "no_force_closure",
        }
    }

    /// A sentence for people.
    pub fn describe(self) -> &'static str {
        match self {
            Self::InvalidGrasp => "grasp pose or width is not valid",
            Self::WidthTooSmall => "opening is narrower than the gripper's minimum",
            Self::WidthTooLarge => "opening is wider than the gripper can open",
            Self::CollisionObject => "open gripper collides with the object",
            Self::CollisionScene => "open gripper collides with another object",
            Self::CollisionTable => "open gripper collides with the table",
            Self::ApproachBlocked => "approach corridor is blocked",
            Self::Empty => "fingers close on nothing",
            Self::SingleContact => "only one finger touches the object",
            Self::NoForceClosure => "contacts are not in force closure",
        }
    }
}

impl std::fmt::Display for Reason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.code())
    }
}
