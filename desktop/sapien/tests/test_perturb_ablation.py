"""Tests of gtpfa_sapien.perturb_ablation on a real PullCubeTool env."""

from __future__ import annotations

import unittest

from gtpfa_sapien import perturb_ablation as pa
from gtpfa_sapien.episode import Config, driver_defaults


class PerturbAblationTest(unittest.TestCase):
    def test_settings_switch_exactly_one_kind_of_perturbation_on(self):
        d = Config.from_dict(driver_defaults())
        none = pa._config(pa.SETTINGS["none"])
        self.assertEqual(
            (none.object_xy_sigma, none.object_yaw_sigma, none.grasp_pos_sigma, none.grasp_rot_sigma, none.action_noise),
            (0, 0, 0, 0, 0),
        )
        noise = pa._config(pa.SETTINGS["action noise only"])
        self.assertEqual(noise.action_noise, d.action_noise)
        self.assertEqual((noise.object_xy_sigma, noise.grasp_pos_sigma, noise.grasp_rot_sigma), (0, 0, 0))
        grasp = pa._config(pa.SETTINGS["grasp pose only"])
        self.assertEqual((grasp.grasp_pos_sigma, grasp.grasp_rot_sigma), (d.grasp_pos_sigma, d.grasp_rot_sigma))
        self.assertEqual((grasp.object_xy_sigma, grasp.action_noise), (0, 0))
        self.assertEqual(pa._config(pa.SETTINGS["all (defaults)"]), d)
        open_loop = pa._config(pa.SETTINGS["all, open loop"])
        self.assertEqual(open_loop.max_corrections, 0)
        self.assertEqual(Config.from_dict({**open_loop.__dict__, "max_corrections": d.max_corrections}), d)

    def test_unperturbed_obb_grasp_pulls_the_cube(self):
        rows = pa.ablate("pull-cube-tool", 2, ["none", "action noise only"])
        self.assertEqual([r["setting"] for r in rows], ["none", "action noise only"])
        none = rows[0]
        self.assertEqual((none["trials"], none["errors"], none["successes"], none["slips"]), (2, 0, 2, 0))
        self.assertLess(none["max_slip_rad"], 0.1)
        self.assertEqual(sum(none["last_phases"].values()), 2)

    def test_a_task_whose_solution_does_not_grasp_ablates_the_solution(self):
        rows = pa.ablate("push-cube", 1, ["none"])
        self.assertEqual(rows[0]["subject"], "ManiSkill's solution, its own code")
        # ManiSkill's PushCube solution pushes the cube into the goal from an unperturbed start.
        self.assertEqual((rows[0]["errors"], rows[0]["successes"]), (0, 1))
        self.assertEqual(pa.ablate("pick-cube", 1, ["none"])[0]["subject"], "ManiSkill's OBB grasp, gtpfa's planner")

    def test_json_on_stdout_is_json_whatever_the_planner_prints(self):
        # The motion planner prints ("screw plan failed") on stdout; --json must stay parseable.
        import json
        import os
        import subprocess
        import sys

        pkg = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
        o = subprocess.run(
            [sys.executable, "-m", "gtpfa_sapien.perturb_ablation", "pick-cube", "--trials", "1", "--json"],
            cwd=pkg, capture_output=True, text=True, timeout=600, check=True,
        )
        d = json.loads(o.stdout)
        self.assertEqual(d["task"], "pick-cube")
        self.assertEqual([r["setting"] for r in d["rows"]], list(pa.SETTINGS))

    def test_a_task_without_an_obb_grasp_exits_2(self):
        self.assertEqual(pa.main(["poke-cube", "--trials", "1"]), 2)


if __name__ == "__main__":
    unittest.main()
