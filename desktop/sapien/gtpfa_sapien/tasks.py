"""Grasp-conditioned downstream planners of the eight ManiSkill3 tasks of the paper.

Every planner starts from a grasp that was already executed (:meth:`Skills.execute_grasp`) and
says where the *object or tool* has to go; :meth:`Skills.move_object` turns that into a TCP goal
through the realised grasp. The phases follow the structure of ManiSkill's motion-planning
solutions (reach, grasp, lift, transport, place/act, release); PokeCube, which has none, is our
own (align the peg behind the cube, push along the goal direction).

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
        s.move_object(sapien.Pose(goal, s.object_goal_shifted([0, 0, 0]).q), "transport")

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
        s.move_object(sapien.Pose(b + [0, 0, 0.04 + 0.05], q), "transport")
        s.move_object(sapien.Pose(b + [0, 0, 0.04 + 0.004], q), "place", screw_only=False)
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
        # Prefer standing the peg on the end away from the hand (the hand ends up above the
        # table); any turn about the vertical is as good for the task, so try a few for reach.
        grasp_x = float((s.tcp_from_obj.inv()).p[0])
        ups = [1.0, -1.0] if grasp_x >= 0 else [-1.0, 1.0]
        xy = now.p[:2]
        goals = []
        for up in ups:
            upright = sapien.Pose(q=align_quat(axis, np.array([0, 0, up]))) * sapien.Pose(q=now.q)
            for k in range(8):
                q = (sapien.Pose(q=rot_z(k * math.pi / 4)) * upright).q
                goals.append(sapien.Pose([xy[0], xy[1], self.HALF_LENGTH + 0.03], q))
        g = s.first_reachable_object_goal(goals)
        s.move_object(g, "rotate")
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
        s.move_object(sapien.Pose(rest + [0, 0, 0.06], q), "transport")
        s.move_object(sapien.Pose(rest + [0, 0, 0.003], q), "place")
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
        s.move_object(sapien.Pose([goal[0], goal[1], now.p[2] + 0.002], now.q), "transport")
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
        s.move_object(s.object_goal_shifted([0, 0, 0.06]), "lift")
        now = s.object_goal_shifted([0, 0, 0])
        q = (sapien.Pose(q=rot_z(-yaw_of(now.q))) * sapien.Pose(q=now.q)).q  # tool along world x
        cube = p(u.cube)
        x = cube[0] + 0.03 + 0.01 - self.HOOK_INNER_X
        y = cube[1] - self.HOOK_MID_Y
        z = self.HALF_HEIGHT + 0.004
        s.move_object(sapien.Pose([x, y, z + 0.07], q), "transport")
        s.move_object(sapien.Pose([x, y, z], q), "lower")
        base = u.agent.robot.pose.sp.p
        dy = cube[1] - base[1]
        target_dx = math.sqrt(max((self.REACH - 0.07) ** 2 - dy * dy, 0.0))
        pull = max(0.05, (cube[0] - base[0]) - target_dx)
        s.move_object(sapien.Pose([x - pull, y, z], q), "pull")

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
        s.move_object(s.object_goal_shifted([0, 0, 0.05]), "lift")
        now = s.object_goal_shifted([0, 0, 0])
        q = (sapien.Pose(q=rot_z(-yaw_of(now.q))) * sapien.Pose(q=now.q)).q  # peg along world +x
        cube = p(u.cube)
        goal = p(u.goal_region)
        yaw = yaw_of(u.cube.pose.sp.q)
        reach = self.CUBE_HALF * (abs(math.cos(yaw)) + abs(math.sin(yaw)))  # cube's x half-extent
        y = cube[1]
        z = self.HALF_WIDTH + 0.004
        start_x = cube[0] - reach - 0.03 - self.HEAD_X
        s.move_object(sapien.Pose([start_x, y, z + 0.06], q), "transport")
        s.move_object(sapien.Pose([start_x, y, z], q), "lower")
        end_x = goal[0] - reach - self.HEAD_X
        s.move_object(sapien.Pose([end_x, goal[1], z], q), "poke")

    def goal_error(self, u):
        return float(np.linalg.norm(p(u.cube)[:2] - p(u.goal_region)[:2])), 0.0


TASKS = {t.name: t for t in (PickCube(), StackCube(), LiftPegUpright(), PlaceSphere(), PushCube(), PullCube(), PullCubeTool(), PokeCube())}
BY_ENV_ID = {t.env_id: t for t in TASKS.values()}


def get(name: str) -> Task:
    t = TASKS.get(name) or BY_ENV_ID.get(name)
    if t is None:
        raise KeyError(f"unknown task `{name}` (known: {', '.join(TASKS)})")
    return t
