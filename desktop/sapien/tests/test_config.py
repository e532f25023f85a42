"""The worker's Config: every field comes from the request; the defaults live in defaults.json
(which the Rust driver compiles in and sends); records are put together in one place."""

from __future__ import annotations

import dataclasses
import json
import unittest

from gtpfa_sapien import SCHEMA_VERSION, tasks
from gtpfa_sapien.episode import DEFAULTS_FILE, Config, driver_defaults
from gtpfa_sapien.worker import NullChannel, Runner, episode_record


class ConfigTest(unittest.TestCase):
    def test_fields_are_the_defaults_file_and_have_no_defaults_here(self):
        with open(DEFAULTS_FILE, encoding="utf-8") as f:
            file = json.load(f)
        names = [f.name for f in dataclasses.fields(Config)]
        self.assertEqual(sorted(names), sorted(file))
        for f in dataclasses.fields(Config):
            self.assertIs(f.default, dataclasses.MISSING, f.name)
        with self.assertRaises(TypeError):
            Config()  # pylint: disable=no-value-for-parameter
        cfg = Config.from_dict(driver_defaults())
        self.assertEqual(dataclasses.asdict(cfg), file)
        for f in dataclasses.fields(Config):
            self.assertEqual(type(getattr(cfg, f.name)).__name__, f.type, f.name)

    def test_missing_unknown_and_absent_fields_are_errors(self):
        d = driver_defaults()
        del d["drop_steps"], d["fault_kind"]
        with self.assertRaisesRegex(ValueError, "missing config field\\(s\\) `drop_steps`, `fault_kind`"):
            Config.from_dict(d)
        with self.assertRaisesRegex(ValueError, "unknown config field `drop_stpes`"):
            Config.from_dict({**driver_defaults(), "drop_stpes": 4})
        with self.assertRaisesRegex(ValueError, "no `config`"):
            Config.from_dict(None)

    def test_values_are_cast_to_the_field_types(self):
        cfg = Config.from_dict({**driver_defaults(), "drop_steps": 4.0, "slip_rotation": 1, "use_rrt": False})
        self.assertEqual((cfg.drop_steps, cfg.slip_rotation, cfg.use_rrt), (4, 1.0, False))
        self.assertIsInstance(cfg.slip_rotation, float)

    def test_a_request_without_every_field_is_rejected_before_simulating(self):
        req = {
            "v": 1,
            "type": "run",
            "task": "pick-cube",
            "grasp_index": 0,
            "grasp": {"object_from_grasp": {"p": [0, 0, 0], "q": [1, 0, 0, 0]}, "width": 0.08},
            "trials": [{"trial": 0, "seed": 0}],
            "config": {"object_xy_sigma": 0.0},
        }
        runner = Runner(NullChannel())
        with self.assertRaisesRegex(ValueError, "missing config field\\(s\\) `object_yaw_sigma`"):
            runner.run_request(req)
        self.assertEqual(runner.envs, {})


class EpisodeRecordTest(unittest.TestCase):
    def test_ok_and_error_records_share_their_head(self):
        task = tasks.get("pick-cube")
        ok = episode_record(task, 3, 1, 42, {"success_once": True, "xi": {}}, grasp={"width": 0.08}, wall_s=1.5)
        err = episode_record(task, 3, 1, 42, None, "worker exception: boom", grasp={"width": 0.08}, wall_s=0.5)
        head = {"schema": SCHEMA_VERSION, "task": "pick-cube", "env_id": task.env_id, "grasp_index": 3, "trial": 1, "seed": 42}
        self.assertEqual({k: ok[k] for k in head}, head)
        self.assertEqual({k: err[k] for k in head}, head)
        self.assertEqual((ok["status"], err["status"], err["error"]), ("ok", "error", "worker exception: boom"))
        self.assertEqual(list(ok), [*head, "status", "success_once", "xi", "grasp", "wall_s"])
        self.assertEqual(list(err), [*head, "status", "error", "grasp", "wall_s"])


if __name__ == "__main__":
    unittest.main()
