"""Tests of gtpfa_sapien.obb (ManiSkill's OBB grasp) on real ManiSkill envs, and of the
worker's ``obb_grasp`` request.

The expectations are written from the tasks' geometry, not from ManiSkill's grasp code: a
top-down approach, the closing axis across the narrow side of the object, the solution's
offset along the grasp frame's x axis, and (PickCube) a grasp that really holds the cube.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import unittest

import numpy as np
import sapien

from envs import EnvPerTask
from gtpfa_sapien import tasks
from gtpfa_sapien.episode import pose_from_record
from gtpfa_sapien.obb import NoObbGrasp, maniskill_obb_grasp

PKG_DIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def axes(pose: sapien.Pose) -> np.ndarray:
    """Columns x, y, z of the pose's rotation."""
    return pose.to_transformation_matrix()[:3, :3]


class ObbGraspTest(EnvPerTask, unittest.TestCase):
    def check_frames(self, g: dict, actor) -> tuple[sapien.Pose, sapien.Pose]:
        world_from_tcp = pose_from_record(g["world_from_tcp"])
        object_from_tcp = pose_from_record(g["object_from_tcp"])
        world_from_obj = actor.pose.sp
        # The object-frame grasp is the world grasp seen from the object's pose at that reset.
        back = world_from_obj * object_from_tcp
        np.testing.assert_allclose(back.p, world_from_tcp.p, atol=1e-5)
        self.assertGreater(abs(float(np.dot(back.q, world_from_tcp.q))), 1 - 1e-6)
        # Top-down: the approach axis (z) points straight down.
        np.testing.assert_allclose(axes(world_from_tcp)[:, 2], [0, 0, -1], atol=1e-5)
        self.assertAlmostEqual(g["width"], 0.08)
        return world_from_tcp, world_from_obj

    def test_lift_peg_upright_grasps_across_the_peg_off_centre_by_the_solutions_offset(self):
        env = self.env("lift-peg-upright")
        for seed in (0, 3):
            g = maniskill_obb_grasp(env, "lift-peg-upright", seed)
            u = env.unwrapped
            world_from_tcp, world_from_obj = self.check_frames(g, u.peg)
            peg_axis = axes(world_from_obj)[:, 0]  # the peg lies along its own x axis
            closing = axes(world_from_tcp)[:, 1]
            self.assertLess(abs(float(np.dot(closing, peg_axis))), 1e-4, "closing across the peg")
            # 0.10 m from the peg's centre along the peg (the solution's offset along TCP x).
            d = world_from_tcp.p - world_from_obj.p
            self.assertAlmostEqual(abs(float(np.dot(d, peg_axis))), 0.10, places=4)
            self.assertIn(f"seed {seed}", g["source"])

    def test_pull_cube_tool_grasps_the_handle_near_the_tool_origin(self):
        env = self.env("pull-cube-tool")
        g = maniskill_obb_grasp(env, "pull-cube-tool", 0)
        u = env.unwrapped
        world_from_tcp, world_from_obj = self.check_frames(g, u.l_shape_tool)
        # The TCP sits 2 cm from the tool origin in the table plane, at the origin's height.
        d = world_from_tcp.p - world_from_obj.p
        self.assertAlmostEqual(float(np.linalg.norm(d[:2])), 0.02, places=4)
        self.assertAlmostEqual(float(d[2]), 0.0, places=5)

    def test_pick_cube_grasp_holds_the_cube(self):
        from gtpfa_sapien.episode import Config, driver_defaults
        from gtpfa_sapien.worker import NullChannel, Runner

        env = self.env("pick-cube")
        g = maniskill_obb_grasp(env, "pick-cube", 0)
        world_from_tcp, world_from_obj = self.check_frames(g, env.unwrapped.cube)
        np.testing.assert_allclose(world_from_tcp.p, world_from_obj.p, atol=1e-5)  # at the cube centre

        runner = Runner(NullChannel())
        runner.envs[tasks.get("pick-cube").env_id] = (env, None)
        cfg = Config.from_dict({**driver_defaults(), "object_xy_sigma": 0, "object_yaw_sigma": 0, "grasp_pos_sigma": 0, "grasp_rot_sigma": 0, "action_noise": 0})
        rec = runner.run_episode(tasks.get("pick-cube"), cfg, 0, 0, 0, pose_from_record(g["object_from_tcp"]), g["width"])
        self.assertEqual(rec["status"], "ok")
        self.assertTrue(rec["xi"]["grasped"], rec["xi"])

    def test_tasks_without_a_grasping_solution_have_none(self):
        for task in ("poke-cube", "push-cube"):
            with self.assertRaises(NoObbGrasp) as cm:
                maniskill_obb_grasp(self.env(task), task, 0)
            self.assertIn(task, str(cm.exception))
            self.assertIn("pull-cube-tool", str(cm.exception), "lists the tasks that have one")


class WorkerObbRequestTest(unittest.TestCase):
    def test_worker_answers_obb_requests_and_errors_with_a_code(self):
        reqs = [
            {"v": 1, "type": "obb_grasp", "task": "lift-peg-upright", "seed": 0},
            {"v": 1, "type": "obb_grasp", "task": "poke-cube", "seed": 0},
            {"v": 1, "type": "shutdown"},
        ]
        out = subprocess.run(
            [sys.executable, "-m", "gtpfa_sapien"],
            input="".join(json.dumps(r) + "\n" for r in reqs),
            capture_output=True,
            text=True,
            cwd=PKG_DIR,
            timeout=600,
            check=True,
        ).stdout
        msgs = [json.loads(line) for line in out.splitlines()]
        kinds = [m["type"] for m in msgs]
        self.assertEqual(kinds, ["ready", "obb_grasp", "error"], msgs)
        obb = msgs[1]
        self.assertEqual(obb["task"], "lift-peg-upright")
        self.assertAlmostEqual(float(np.linalg.norm(obb["object_from_tcp"]["p"][:2])), 0.10, places=4)
        self.assertEqual(msgs[2]["code"], "no_obb_grasp")


if __name__ == "__main__":
    unittest.main()
