"""Grasp-conditioned downstream planners of the eight ManiSkill3 tasks of the paper.

Every planner starts from a grasp that was already executed (:meth:`Skills.execute_grasp`) and
says where the *object or tool* has to go; :meth:`Skills.move_object` turns that into a TCP goal
through the realised grasp. The phases follow the structure of ManiSkill's motion-planning
solutions (reach, grasp, lift, transport, place/act, release); PokeCube, which has none, is our
own (align the peg behind the cube, push along the goal direction).

Closed loop: the in-hand pose is re-read before every motion (:meth:`Skills.reread`), and the
waypoints before a contact (the hover above a place, the tool behind the cube) are corrected
until the object is there (:meth:`Skills.place_object`, bounded by ``max_corrections``): the
planners observe the state the way a state-based policy would, so in-hand drift on the way does
not carry into the contact.

The tools are used by their functional part whatever the grasp: PullCubeTool's hook pulls the
cube, PokeCube's peg head pushes it. The hand keeps out of the cube's box (now, and where the
tool will leave it: :meth:`Skills.avoid`), so a grasp on the working end has no path and fails
because of the grasp (the paper's FM-G1), not succeeds by another strategy.

Each task also defines its terminal goal error (metres, and radians where the goal has an
orientation), recorded in ξ.
"""

from __future__ import annotations

import math

import numpy as np
import sapien

from .episode import Skills, align_quat, rot_z, yaw_of

#: Lift before transporting, metres.
LIFT = 0.10
#: An object frame aligned with the world's: a tool lying flat, its length along +x.
FLAT = np.array([1.0, 0.0, 0.0, 0.0])


class Task:
    name = ""
    env_id = ""
    #: The gripper touching a non-target object means the tool's working end is blocked
    #: (PullCubeTool, PokeCube: the cube should be moved by the tool, not by the hand).
    acts_on_other = False
    #: Whether in-hand rotation counts as slip (not for a sphere).
    rotation_matters = True

    def target(self, u):
        raise NotImplementedError

    def plan(self, s: Skills, u):
        raise NotImplementedError

    def goal_error(self, u) -> tuple[float, float]:
        raise NotImplementedError


def p(actor) -> np.ndarray:
    return actor.pose.sp.p.astype(float)


class PickCube(Task):
    name, env_id = "pick-cube", "PickCube-v1"

    def target(self, u):
        return u.cube

    def plan(self, s, u):
        s.move_object(s.object_goal_shifted([0, 0, LIFT]), "lift")
        goal = p(u.goal_site)
        s.place_object(sapien.Pose(goal, s.object_goal_shifted([0, 0, 0]).q), "transport")

    def goal_error(self, u):
        return float(np.linalg.norm(p(u.goal_site) - p(u.cube))), 0.0


class StackCube(Task):
    name, env_id = "stack-cube", "StackCube-v1"

    def target(self, u):
        return u.cubeA

    def plan(self, s, u):
        s.move_object(s.object_goal_shifted([0, 0, LIFT]), "lift")
        q = s.object_goal_shifted([0, 0, 0]).q
        b = p(u.cubeB)
        s.place_object(sapien.Pose(b + [0, 0, 0.04 + 0.05], q), "transport")
        s.place_object(sapien.Pose(b + [0, 0, 0.04 + 0.004], q), "place")
        s.release()

    def goal_error(self, u):
        return float(np.linalg.norm(p(u.cubeA) - (p(u.cubeB) + [0, 0, 0.04]))), 0.0


class LiftPegUpright(Task):
    name, env_id = "lift-peg-upright", "LiftPegUpright-v1"
    HALF_LENGTH = 0.12

    def target(self, u):
        return u.peg

    def plan(self, s, u):
        s.move_object(s.object_goal_shifted([0, 0, 0.16]), "lift")
        now = s.object_goal_shifted([0, 0, 0])
        axis = now.to_transformation_matrix()[:3, 0]
        # Stood on its red end (local -x), whatever the grasp: the end the task's object model
        # lists as functional, and the one ManiSkill's own solution puts down (it holds the
        # blue end). A hand on the red end then ends at the table and finds no path: a failure
        # of the grasp. Any turn about the vertical is as good for the task; try a few for reach.
        xy = now.p[:2]
        upright = sapien.Pose(q=align_quat(axis, np.array([0.0, 0.0, 1.0]))) * sapien.Pose(q=now.q)
        goals = []
        for k in range(8):
            q = (sapien.Pose(q=rot_z(k * math.pi / 4)) * upright).q
            goals.append(sapien.Pose([xy[0], xy[1], self.HALF_LENGTH + 0.03], q))
        g = s.first_reachable_object_goal(goals)
        s.place_object(g, "rotate")
        s.move_object(sapien.Pose([xy[0], xy[1], self.HALF_LENGTH + 0.003], g.q), "place")
        s.release(retreat=0.06)

    def goal_error(self, u):
        pose = u.peg.pose.sp
        axis = pose.to_transformation_matrix()[:3, 0]
        tilt = math.acos(min(1.0, abs(float(axis[2]))))
        return abs(float(pose.p[2]) - self.HALF_LENGTH), tilt


class PlaceSphere(Task):
    name, env_id = "place-sphere", "PlaceSphere-v1"
    rotation_matters = False
    RADIUS = 0.02
    PLATE = 0.0025

    def target(self, u):
        return u.obj

    def plan(self, s, u):
        s.move_object(s.object_goal_shifted([0, 0, LIFT]), "lift")
        q = s.object_goal_shifted([0, 0, 0]).q
        b = p(u.bin)
        rest = b + [0, 0, self.RADIUS + self.PLATE]
        s.place_object(sapien.Pose(rest + [0, 0, 0.06], q), "transport")
        s.place_object(sapien.Pose(rest + [0, 0, 0.003], q), "place")
        s.release()

    def goal_error(self, u):
        return float(np.linalg.norm(p(u.obj) - (p(u.bin) + [0, 0, self.RADIUS + self.PLATE]))), 0.0


class _SlideToRegion(Task):
    """PushCube / PullCube: hold the cube and slide it over the table into the goal disc."""

    def target(self, u):
        return u.obj

    def plan(self, s, u):
        now = s.object_goal_shifted([0, 0, 0])
        # A millimetre of lift so the cube slides without dragging the table's friction.
        s.move_object(s.object_goal_shifted([0, 0, 0.002]), "lift")
        goal = p(u.goal_region)
        s.place_object(sapien.Pose([goal[0], goal[1], now.p[2] + 0.002], now.q), "transport")
        s.release()

    def goal_error(self, u):
        return float(np.linalg.norm(p(u.obj)[:2] - p(u.goal_region)[:2])), 0.0


class PushCube(_SlideToRegion):
    name, env_id = "push-cube", "PushCube-v1"


class PullCube(_SlideToRegion):
    name, env_id = "pull-cube", "PullCube-v1"


class PullCubeTool(Task):
    """Hold the L-tool, put its hook beyond the cube, pull it back towards the robot."""

    name, env_id = "pull-cube-tool", "PullCubeTool-v1"
    acts_on_other = True
    HOOK_INNER_X = 0.15  # tool frame: the hook's face towards the handle
    HOOK_MID_Y = 0.0625  # tool frame: middle of the hook's protruding part
    HALF_HEIGHT = 0.025
    REACH = 0.6  # success: cube xy within this of the robot base

    def target(self, u):
        return u.l_shape_tool

    def plan(self, s, u):
        # Lift clear of the cube and level the tool first: a tool hanging tilted in the hand
        # would sweep its far end through the cube on the way.
        s.move_object(s.object_goal_shifted([0, 0, 0.10]), "lift")
        s.place_object(sapien.Pose(s.object_goal_shifted([0, 0, 0]).p, FLAT), "level")
        z = self.HALF_HEIGHT + 0.008  # the hook clear of the table, low enough for the cube
        s.avoid("cube", u.cube)
        s.place_object(self.hook_behind(u, z + 0.07), "transport")
        # The cube read again right before the contact (it may have been nudged on the way).
        s.avoid("cube", u.cube)
        at = self.hook_behind(u, z)
        s.move_object(at, "lower")
        cube = p(u.cube)
        base = u.agent.robot.pose.sp.p
        dy = cube[1] - base[1]
        target_dx = math.sqrt(max((self.REACH - 0.07) ** 2 - dy * dy, 0.0))
        pull = max(0.05, (cube[0] - base[0]) - target_dx)
        # The hook drags the cube along at a fixed place relative to the hand, clear of it as at
        # the lowered pose; the hand sweeps through where the cube ends before it gets there.
        s.forget("cube")
        s.move_object(sapien.Pose(at.p - [pull, 0, 0], FLAT), "pull")

    def hook_behind(self, u, z: float) -> sapien.Pose:
        """The tool flat along world +x at height ``z``, its hook 2 cm beyond the cube as it
        is now, the middle of the hook's protruding part in line with it."""
        cube = p(u.cube)
        return sapien.Pose([cube[0] + 0.03 + 0.01 - self.HOOK_INNER_X, cube[1] - self.HOOK_MID_Y, z], FLAT)

    def goal_error(self, u):
        base = u.agent.robot.pose.sp.p
        d = float(np.linalg.norm(p(u.cube)[:2] - base[:2]))
        return max(0.0, d - self.REACH), 0.0


class PokeCube(Task):
    """Hold the peg, put its head behind the cube, push the cube along +x into the goal.

    ManiSkill ships no solution for PokeCube; this one is ours.
    """

    name, env_id = "poke-cube", "PokeCube-v1"
    acts_on_other = True
    HEAD_X = 0.12  # peg frame: the head's face
    HALF_WIDTH = 0.025
    CUBE_HALF = 0.02

    def target(self, u):
        return u.peg

    def plan(self, s, u):
        # Lift clear of the cube and level the peg first (see PullCubeTool).
        s.move_object(s.object_goal_shifted([0, 0, 0.10]), "lift")
        s.place_object(sapien.Pose(s.object_goal_shifted([0, 0, 0]).p, FLAT), "level")
        z = self.HALF_WIDTH + 0.006  # the peg clear of the table, its head level with the cube
        s.avoid("cube", u.cube)
        s.place_object(self.head_behind(u, z + 0.06), "transport")
        s.avoid("cube", u.cube)  # the cube read again right before the contact
        at = self.head_behind(u, z)
        s.move_object(at, "lower")
        goal = p(u.goal_region)
        end_x = goal[0] - self.cube_reach(u) - self.HEAD_X
        # The head pushes the cube ahead of it into the goal: the hand must stay clear of it there.
        cube_pose = u.cube.pose.sp
        s.avoid("cube", u.cube, sapien.Pose([goal[0], goal[1], cube_pose.p[2]], cube_pose.q))
        s.move_object(sapien.Pose([end_x, goal[1], z], FLAT), "poke")

    def cube_reach(self, u) -> float:
        """The cube's half-extent along world x, at its yaw now."""
        yaw = yaw_of(u.cube.pose.sp.q)
        return self.CUBE_HALF * (abs(math.cos(yaw)) + abs(math.sin(yaw)))

    def head_behind(self, u, z: float) -> sapien.Pose:
        """The peg flat along world +x at height ``z``, its head 3 cm behind the cube as it is now."""
        cube = p(u.cube)
        return sapien.Pose([cube[0] - self.cube_reach(u) - 0.03 - self.HEAD_X, cube[1], z], FLAT)

    def goal_error(self, u):
        return float(np.linalg.norm(p(u.cube)[:2] - p(u.goal_region)[:2])), 0.0


TASKS = {t.name: t for t in (PickCube(), StackCube(), LiftPegUpright(), PlaceSphere(), PushCube(), PullCube(), PullCubeTool(), PokeCube())}
BY_ENV_ID = {t.env_id: t for t in TASKS.values()}


def get(name: str) -> Task:
    t = TASKS.get(name) or BY_ENV_ID.get(name)
    if t is None:
        raise KeyError(f"unknown task `{name}` (known: {', '.join(TASKS)})")
    return t
