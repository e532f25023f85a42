"""ManiSkill's own scripted grasp for a task, as a grasp condition gtpfa can evaluate.

ManiSkill's motion-planning solutions grasp from a top-down approach built from the target's
oriented bounding box (``compute_grasp_info_by_obb``: closing along the box's shorter horizontal
axis, the one nearer the TCP's current closing axis when the two are equal), centred where each
solution centres it and shifted by the solution's own offset. :func:`maniskill_obb_grasp`
builds that grasp with ManiSkill's functions at the reset of a seed and returns it in the
target's frame, so the closed loop can run it through *our* grasp-conditioned planner on the
same seeds as the other methods (the "ManiSkill OBB grasp" baseline of the paper's evaluation).

Tasks whose solution does not grasp (PushCube, PullCube) or that have no solution (PokeCube)
have no such grasp.

Per task (the solutions of the pinned ManiSkill 3.0.1): the grasp centre, the ``depth`` passed to
``compute_grasp_info_by_obb`` and the offset applied in the grasp frame. StackCube and
PlaceSphere also search rotations about the approach axis for a reachable pose; that search
needs the arm's planner and only matters when the first pose is unreachable, so the first
candidate of it (no rotation) is used — our planner flips the grasp about its approach axis
when that brings it closer to the hand, as for every other grasp.
"""

from __future__ import annotations

#: task name -> (actor attribute, centre: "obb" (the OBB surface point) or "origin" (the actor's
#: origin), depth, offset in the grasp frame).
OBB_TASKS = {
    "pick-cube": ("cube", "origin", 0.025, (0.0, 0.0, 0.0)),
    "stack-cube": ("cubeA", "obb", 0.025, (0.0, 0.0, 0.0)),
    "place-sphere": ("obj", "obb", 0.025, (0.0, 0.0, 0.0)),
    "lift-peg-upright": ("peg", "obb", 0.025, (0.10, 0.0, 0.0)),
    "pull-cube-tool": ("l_shape_tool", "origin", 0.03, (0.02, 0.0, 0.0)),
}

#: Opening before closing: ManiSkill's solutions close from the fully open Panda hand.
PANDA_OPEN_WIDTH = 0.08


class NoObbGrasp(ValueError):
    """The task's ManiSkill solution has no OBB grasp."""


def maniskill_obb_grasp(env, task_name: str, seed: int) -> dict:
    """Resets ``env`` with ``seed`` and returns ManiSkill's OBB grasp for ``task_name``:
    ``{"object_from_tcp": {"p", "q"}, "width", "world_from_tcp": {"p", "q"}, "source"}``
    (quaternions w, x, y, z; the TCP frame is gtpfa's grasp frame)."""
    import numpy as np
    import sapien
    from mani_skill.examples.motionplanning.base_motionplanner.utils import compute_grasp_info_by_obb, get_actor_obb

    from .episode import pose_record
    from .worker import reset

    if task_name not in OBB_TASKS:
        have = ", ".join(sorted(OBB_TASKS))
        raise NoObbGrasp(f"task `{task_name}` has no ManiSkill OBB grasp (its solution does not grasp, or it has none); tasks with one: {have}")
    attr, centre, depth, offset = OBB_TASKS[task_name]
    reset(env, seed)
    u = env.unwrapped
    actor = getattr(u, attr)
    approaching = np.array([0.0, 0.0, -1.0])
    target_closing = u.agent.tcp.pose.to_transformation_matrix()[0, :3, 1].cpu().numpy()
    info = compute_grasp_info_by_obb(get_actor_obb(actor), approaching=approaching, target_closing=target_closing, depth=depth)
    world_from_obj = actor.pose.sp
    at = info["center"] if centre == "obb" else world_from_obj.p
    world_from_tcp = u.agent.build_grasp_pose(approaching, info["closing"], at) * sapien.Pose(list(offset))
    object_from_tcp = world_from_obj.inv() * world_from_tcp
    return {
        "object_from_tcp": pose_record(object_from_tcp),
        "world_from_tcp": pose_record(world_from_tcp),
        "width": PANDA_OPEN_WIDTH,
        "source": f"ManiSkill {u.__class__.__name__} motion-planning solution: OBB grasp of `{attr}` at reset seed {seed}",
    }
