"""An episode depends on its seed only, not on what the worker simulated before it.

With a plain ``env.reset(seed)`` PhysX keeps solver state from earlier episodes, and the same
trial came out slightly differently after a different history (so records depended on the
number of workers and their scheduling). :func:`gtpfa_sapien.worker.reset` rebuilds the scene.
"""

from __future__ import annotations

import unittest

from gtpfa_sapien import tasks
from gtpfa_sapien.episode import Config, driver_defaults, pose_from_record
from gtpfa_sapien.obb import maniskill_obb_grasp
from gtpfa_sapien.worker import NullChannel, Runner, make_env


class DeterminismTest(unittest.TestCase):
    def test_same_trial_gives_the_same_record_after_a_different_history(self):
        task = tasks.get("pull-cube-tool")
        env = make_env(task.env_id)
        runner = Runner(NullChannel())
        runner.envs[task.env_id] = (env, None)
        g = maniskill_obb_grasp(env, task.name, 0)
        grasp = pose_from_record(g["object_from_tcp"])
        cfg = Config.from_dict(driver_defaults())  # the default perturbations, action noise included

        def run(seed):
            rec = runner.run_episode(task, cfg, 0, 0, seed, grasp, g["width"])
            rec.pop("wall_s", None)
            return rec

        first = run(1000)
        run(1001)  # something else in between
        again = run(1000)
        self.assertEqual(first["status"], "ok")
        self.assertEqual(first, again)
        env.close()


if __name__ == "__main__":
    unittest.main()
