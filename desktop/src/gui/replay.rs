//! Replay of a recorded trajectory in the inspector's 3D view: at time t, the target object at
//! its recorded pose and the gripper at the recorded TCP pose with the recorded finger opening.

use gtpfa::trajectory::Trajectory;
use gtpfa_inspector::Inspector;
use gtpfa_inspector::view3d::Overlay;

/// Shows `traj` at `t` seconds in the 3D view.
pub fn show(inspector: &mut Inspector, traj: &Trajectory, t: f32) {
    let Some(f) = traj.frame_at(t) else {
        clear(inspector);
        return;
    };
    // The TCP frame of ManiSkill's Panda is the grasp frame (z approach, y closing, origin
    // between the pads), so the recorded TCP pose places the gripper directly.
    inspector.view.overlay = Some(Overlay {
        world_from_object: Some(f.object.to_pose()),
        gripper: Some((f.tcp.to_pose(), f.opening)),
        label: format!("grasp #{} trial {} · step {} · {:.2} s", traj.grasp_index, traj.trial, f.step, f.t),
    });
}

/// Leaves replay: the scene as it is.
pub fn clear(inspector: &mut Inspector) {
    inspector.view.overlay = None;
}
