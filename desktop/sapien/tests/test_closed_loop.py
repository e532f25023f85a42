"""Tests of the planners' closed loop (:meth:`Skills.reread`, :meth:`Skills.place_object`), of
the hand keeping out of what a tool acts on (:meth:`Skills.avoid`), and of ManiSkill's own
solution run through its own code (:mod:`gtpfa_sapien.solution`), on real ManiSkill envs.

Expectations come from geometry and from the worker's contract (bounds, the start a seed
gives), not from earlier outputs.
"""

from __future__ import annotations

import os
import re
import unittest

import numpy as np
import sapien

from envs import EnvPerTask
from gtpfa_sapien import solution, tasks
from gtpfa_sapien.episode import Config, PlannerFailed, box_surface_points, driver_defaults, pose_from_record
from gtpfa_sapien.obb import maniskill_obb_grasp
from gtpfa_sapien.worker import NullChannel, Runner, begin_episode, make_env

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))


def config(**over) -> Config:
    return Config.from_dict({**driver_defaults(), **over})


class BoxPointsTest(unittest.TestCase):
    def test_points_lie_on_the_surface_and_cover_every_face(self):
        ext = np.array([0.04, 0.06, 0.02])
        pose = sapien.Pose([0.3, -0.1, 0.02], [np.cos(np.pi / 8), 0, 0, np.sin(np.pi / 8)])  # 45° about z
        pts = box_surface_points(ext, pose.to_transformation_matrix(), spacing=0.005)
        local = (pts - pose.p) @ pose.to_transformation_matrix()[:3, :3]
        h = ext / 2
        # Inside the box or on it, and on at least one face each.
        self.assertTrue(np.all(np.abs(local) <= h + 1e-9))
        on_face = np.isclose(np.abs(local), h, atol=1e-9).any(axis=1)
        self.assertTrue(on_face.all())
        # Every face has points, no farther apart than the spacing along each edge.
        for axis in range(3):
            for side in (-1, 1):
                face = local[np.isclose(local[:, axis], side * h[axis], atol=1e-9)]
                self.assertGreater(len(face), 0)
                for other in (i for i in range(3) if i != axis):
                    steps = np.diff(np.unique(np.round(face[:, other], 9)))
                    self.assertLessEqual(steps.max(), 0.005 + 1e-9)
        # Deterministic: the same call, the same points.
        np.testing.assert_array_equal(pts, box_surface_points(ext, pose.to_transformation_matrix(), spacing=0.005))


class ClosedLoopTest(EnvPerTask, unittest.TestCase):
    def start(self, task_name: str, seed: int, **over):
        """A trial of ManiSkill's OBB grasp, up to the end of the grasp phase."""
        task = tasks.get(task_name)
        env = self.env(task_name)
        g = maniskill_obb_grasp(env, task.name, 0)
        cfg = config(**over)
        u, mon, skills, world_from_grasp, _ = begin_episode(env, task, cfg, seed, pose_from_record(g["object_from_tcp"]), lambda *a: None)
        skills.execute_grasp(world_from_grasp, g["width"])
        return task, u, mon, skills

    def test_the_hand_keeps_out_of_an_avoided_box(self):
        # Straight down onto the cube PullCubeTool's hook should pull: a path exists while the
        # cube is nothing to the planner, none once the hand must keep out of its box.
        _, u, mon, skills = self.start("pull-cube-tool", 3, **{k: 0 for k in ("object_xy_sigma", "object_yaw_sigma", "grasp_pos_sigma", "grasp_rot_sigma", "action_noise")})
        skills.move_object(skills.object_goal_shifted([0, 0, 0.08]), "lift")
        cube = u.cube.pose.sp.p
        tcp = mon.tcp()
        above = sapien.Pose(cube + [0, 0, 0.10], tcp.q)
        into = sapien.Pose(cube + [0, 0, 0.01], tcp.q)  # the fingertips inside the cube
        skills.move_tcp(above, "probe")
        statuses: list = []
        self.assertIsNotNone(skills._plan(skills.solver.move_to_pose_with_screw, into, statuses, "screw"), statuses)
        skills.avoid("cube", u.cube)
        with self.assertRaises(PlannerFailed):
            skills.move_tcp(into, "probe")
        # Moved out of the way (where the tool will leave it), the path is there again.
        skills.avoid("cube", u.cube, sapien.Pose(cube + [0.0, 0.3, 0.0], u.cube.pose.sp.q))
        self.assertIsNotNone(skills._plan(skills.solver.move_to_pose_with_screw, into, [], "screw"))
        skills.forget("cube")
        self.assertFalse(skills.solver.use_point_cloud)

    def test_corrections_are_bounded_recorded_and_reach_the_waypoint(self):
        # The L-tool sags in the arm: a waypoint 15 cm away is missed by millimetres (more
        # than the tolerance), and the corrections bring the tool within it.
        off = {k: 0 for k in ("object_xy_sigma", "object_yaw_sigma", "grasp_pos_sigma", "grasp_rot_sigma", "action_noise")}
        _, u, mon, skills = self.start("pull-cube-tool", 1000, **off)
        skills.move_object(skills.object_goal_shifted([0, 0, 0.10]), "lift")
        goal = skills.object_goal_shifted([0.15, -0.05, 0.0])
        skills.place_object(goal, "transport")
        dm, dr = skills.object_error(goal)
        tol = skills.cfg.correction_tol_m, skills.cfg.correction_tol_rad
        c = skills.corrections
        self.assertGreaterEqual(len(c), 1, "the first motion missed the waypoint")
        self.assertLessEqual(len(c), skills.cfg.max_corrections)
        self.assertLessEqual(dm, tol[0], c)
        self.assertLessEqual(dr, tol[1], c)
        self.assertLess(dm, c[0]["error_m"], "the corrections brought the tool closer")
        self.assertTrue(all(x["phase"] == "transport" for x in c))
        self.assertTrue(all(x["error_m"] > tol[0] or x["error_rad"] > tol[1] for x in c), "each one was needed")
        self.assertGreater(skills.correction_steps, 0)
        # One correction allowed: exactly one made, the miss then left as it is.
        _, u, mon, skills = self.start("pull-cube-tool", 1000, max_corrections=1, **off)
        skills.move_object(skills.object_goal_shifted([0, 0, 0.10]), "lift")
        goal = skills.object_goal_shifted([0.15, -0.05, 0.0])
        skills.place_object(goal, "transport")
        self.assertEqual(len(skills.corrections), 1)

    def test_open_loop_never_rereads_the_grasp(self):
        _, u, mon, skills = self.start("pick-cube", 7, max_corrections=0)
        closing = skills.tcp_from_obj
        skills.place_object(skills.object_goal_shifted([0, 0, 0.10]), "lift")
        self.assertIs(skills.tcp_from_obj, closing)
        self.assertEqual(skills.corrections, [])
        # With corrections on, the in-hand pose is measured again: a new pose, the one now.
        _, u, mon, skills = self.start("pick-cube", 7)
        closing = skills.tcp_from_obj
        skills.move_object(skills.object_goal_shifted([0, 0, 0.10]), "lift")
        self.assertIsNot(skills.tcp_from_obj, closing)
        skills.reread()
        now = mon.tcp_from_obj()
        np.testing.assert_allclose(skills.tcp_from_obj.p, now.p, atol=1e-6)
        np.testing.assert_allclose(abs(float(np.dot(skills.tcp_from_obj.q, now.q))), 1.0, atol=1e-6)

    def test_the_peg_is_stood_on_its_red_end_whatever_the_grasp(self):
        # ManiSkill's grasp holds the blue (+x) half; mirrored, the same grasp holds the red
        # half. Either way the planner aims the peg's +x axis up (red end down): the blue-end
        # grasp stands it, the red-end grasp never ends with the blue end down.
        task = tasks.get("lift-peg-upright")
        env = self.env("lift-peg-upright")
        g = maniskill_obb_grasp(env, task.name, 0)
        blue = pose_from_record(g["object_from_tcp"])
        red = sapien.Pose(blue.p * np.array([-1.0, 1.0, 1.0]), blue.q)
        runner = Runner(NullChannel())
        runner.envs[task.env_id] = (env, None)
        off = {k: 0 for k in ("object_xy_sigma", "object_yaw_sigma", "grasp_pos_sigma", "grasp_rot_sigma", "action_noise")}
        stood = 0
        for name, grasp in (("blue", blue), ("red", red)):
            for seed in (1000, 1001):
                rec = runner.run_episode(task, config(**off), 0, 0, seed, grasp, g["width"])
                axis_z = float(env.unwrapped.peg.pose.sp.to_transformation_matrix()[2, 0])
                self.assertGreater(axis_z, -0.9, f"{name}: stood on its blue end: {rec['xi']}")
                if rec["success_at_end"]:
                    self.assertGreater(axis_z, 0.95)
                    stood += name == "blue"
        self.assertGreater(stood, 0, "ManiSkill's grasp stands the peg")

    def test_a_sphere_is_reread_by_where_it_sits_not_how_it_is_turned(self):
        _, u, mon, skills = self.start("place-sphere", 4)
        closing = skills.tcp_from_obj
        skills.move_object(skills.object_goal_shifted([0, 0, 0.10]), "lift")
        np.testing.assert_array_equal(skills.tcp_from_obj.q, closing.q)
        np.testing.assert_allclose(skills.tcp_from_obj.p, mon.tcp_from_obj().p, atol=2e-3)

    def test_records_carry_the_corrections(self):
        task = tasks.get("pick-cube")
        env = self.env("pick-cube")
        g = maniskill_obb_grasp(env, task.name, 0)
        runner = Runner(NullChannel())
        runner.envs[task.env_id] = (env, None)
        rec = runner.run_episode(task, config(), 0, 0, 11, pose_from_record(g["object_from_tcp"]), g["width"])
        xi = rec["xi"]
        self.assertLessEqual(xi["corrections"], driver_defaults()["max_corrections"])
        self.assertEqual(len(xi["correction_phases"]), xi["corrections"])
        self.assertEqual(xi["corrections"] == 0, xi["max_correction_m"] == 0.0 and xi["correction_steps"] == 0)


class SolutionTest(unittest.TestCase):
    def test_every_solution_is_listed_where_the_loop_looks(self):
        with open(os.path.join(REPO, "desktop", "src", "closed_loop", "mod.rs"), encoding="utf-8") as f:
            src = f.read()
        m = re.search(r"MANISKILL_SOLUTIONS: &\[&str\] =\s*&\[([^\]]*)\]", src)
        self.assertIsNotNone(m)
        self.assertEqual(sorted(re.findall(r'"([a-z-]+)"', m.group(1))), sorted(solution.SOLUTIONS))
        # Every task but PokeCube, and each module has a `solve`.
        self.assertEqual(set(tasks.TASKS) - set(solution.SOLUTIONS), {"poke-cube"})
        for name in solution.SOLUTIONS:
            self.assertTrue(callable(solution.solver_of(name)))
        with self.assertRaises(solution.NoSolution):
            solution.solver_of("poke-cube")

    def test_the_solution_starts_where_our_trial_of_the_seed_starts(self):
        task = tasks.get("pick-cube")
        env = make_env(task.env_id)
        try:
            cfg = config()
            seeds = (21, 22)
            ours = []
            for seed in seeds:
                u, *_ = begin_episode(env, task, cfg, seed, sapien.Pose(), lambda *a: None)
                ours.append(task.target(u).pose.sp)
            runner = Runner(NullChannel())
            runner.envs[task.env_id] = (env, None)
            for seed, start in zip(seeds, ours):
                # Where the target is when the solution makes its first step: the start of our
                # trial of that seed, not ManiSkill's own reset (which would undo the shift).
                first = FirstStep()
                _, _, _, _, _ = solution.run(env, task, config(), seed, lambda *a: None, 0, 0, [first])
                np.testing.assert_allclose(first.target.p, start.p, atol=1e-5)
                self.assertGreater(abs(float(np.dot(first.target.q, start.q))), 1 - 1e-9)
                rec = runner.run_episode(task, config(maniskill_solution=True), 0, 0, seed, sapien.Pose(), 0.08)
                self.assertEqual(rec["status"], "ok")
                self.assertIsNone(rec["x_g"])
                self.assertEqual(rec["xi"]["last_phase"], "done")
                # Its perturbation is the one our trial of that seed applied.
                dxy = np.array(rec["perturbation"]["object_dxy"])
                self.assertGreater(np.linalg.norm(dxy), 0)
                base = make_reset_pose(env, task, seed)
                np.testing.assert_allclose(base.p[:2] + dxy, start.p[:2], atol=1e-6)
                # ManiSkill's PickCube solution lifts the cube to the goal (the success flag is
                # ManiSkill's own).
                self.assertTrue(rec["success_once"])
        finally:
            env.close()


class FirstStep:
    """A monitor hook that keeps the target's pose at the first step."""

    def __init__(self):
        self.target = None

    def start(self, mon, world_from_grasp):
        pass

    def step(self, mon):
        if self.target is None:
            self.target = mon.obj()

    def finish(self, mon, xi):
        pass


def make_reset_pose(env, task, seed) -> sapien.Pose:
    """The target's pose right after the reset of ``seed``, before any perturbation."""
    from gtpfa_sapien.worker import reset

    reset(env, seed)
    return task.target(env.unwrapped).pose.sp


if __name__ == "__main__":
    unittest.main()
