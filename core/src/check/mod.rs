//! Geometry checks of parallel-jaw grasps against objects and the table (placeholder).
use crate::grasp::Grasp;
use crate::gripper::Gripper;
use crate::scene::Scene;

/// Check settings.
#[derive(Clone, Debug, Default)]
pub struct CheckConfig {}

/// A report.
#[derive(Clone, Debug)]
pub struct GraspReport {
    /// Pass.
    pub pass: bool,
}

/// Checks grasps.
pub fn check_grasps(_scene: &Scene, _target: usize, _gripper: &Gripper, grasps: &[Grasp], _c: &CheckConfig) -> Vec<GraspReport> {
    grasps.iter().map(|_| GraspReport { pass: true }).collect()
}
