"""Tests of gtpfa_sapien.hardp on a real ManiSkill env (PickCube-v1, physx_cpu).

Run: ``.venv-sapien/bin/python -m unittest discover -s desktop/sapien/tests``.

The routing.json is written here in the shape ``gtpfa attribute --out`` gives it
(``gtpfa::attribution::routing::RoutingExport``); the records carry the fields the loader reads.
"""

from __future__ import annotations

import copy
import json
import os
import tempfile
import unittest

import numpy as np

from gtpfa_sapien.hardp import HardPResetWrapper, HardPStarts, RoutingError

POOL = [0, 1, 2, 3, 4]
HARD = [3, 1]  # highest p̄_P first
RHO = 0.2


def expected_mu(g, rho, pool=POOL, hard=HARD):
    """μ_ρ(g), written out independently of the module: (1−ρ)·1/N + ρ·1/H on hard-P."""
    n, h = len(pool), len(hard)
    return (1 - rho) / n + (rho / h if g in hard else 0.0)


def routing_doc():
    n = len(POOL)
    risk = lambda g, p_p: {"grasp_index": g, "n": 6, "p_g1": 0.05, "p_g2": 0.1, "p_p": p_p}  # noqa: E731
    mu = [expected_mu(g, RHO) for g in POOL]
    return {
        "format": "gtpfa.routing",
        "hard_p_config": {"delta_p": 0.65, "delta_g1": 0.2, "delta_g2": 0.25, "n_min": 5, "max_starts": 200},
        "hard_p": [risk(3, 0.9), risk(1, 0.8)],
        "per_grasp": [risk(g, 0.3) for g in POOL],
        "start_distribution": {
            "pool": list(POOL),
            "rho": RHO,
            "mu_full": [1 / n] * n,
            "mu": mu,
            "weight": [m * n for m in mu],
            "hard": [g in HARD for g in POOL],
        },
        "samples": [
            {"record": 2 * g + t, "grasp_index": g, "trial": t, "w_g": 0.25, "w_p": 0.75} for g in POOL for t in range(2)
        ],
    }


def records_lines():
    # A centred top-down grasp of the cube (approach −z, closing along y), shifted a little per
    # condition; quaternion w x y z of the frame (x, y, z) = (−X, Y, −Z).
    out = []
    for g in POOL:
        for t in range(2):
            out.append(
                {
                    "schema": 1,
                    "task": "pick-cube",
                    "env_id": "PickCube-v1",
                    "grasp_index": g,
                    "trial": t,
                    "seed": 1000 + 10 * g + t,
                    "status": "ok",
                    "grasp": {"object_from_grasp": {"p": [0.002 * (g - 2), 0.0, 0.0], "q": [0.0, 0.0, 1.0, 0.0]}, "width": 0.06, "depth": 0.02},
                }
            )
    return out


TMP = None


def setUpModule():
    global TMP
    TMP = tempfile.TemporaryDirectory()


def tearDownModule():
    TMP.cleanup()


class Files:
    """A routing.json and its records file in a fresh folder under the module's temp dir."""

    def __init__(self, doc=None, lines=None):
        self.dir = tempfile.mkdtemp(dir=TMP.name)
        self.routing = os.path.join(self.dir, "routing.json")
        self.records = os.path.join(self.dir, "records.jsonl")
        with open(self.routing, "w") as f:
            f.write(doc if isinstance(doc, str) else json.dumps(routing_doc() if doc is None else doc))
        with open(self.records, "w") as f:
            for r in records_lines() if lines is None else lines:
                f.write(json.dumps(r) + "\n\n")  # blank lines are skipped, as the core does

    def load(self):
        return HardPStarts.load(self.routing, self.records)


class LoaderTests(unittest.TestCase):
    def test_loads_starts_grasps_and_seeds(self):
        s = Files().load()
        self.assertEqual((s.task, s.env_id, s.pool, s.hard, s.rho), ("pick-cube", "PickCube-v1", POOL, HARD, RHO))
        self.assertEqual(s.seeds[3], [1030, 1031])
        self.assertAlmostEqual(s.grasps[4]["object_from_grasp"]["p"][0], 0.004)
        self.assertEqual(s.w_p()[(2, 1)], 0.75)

    def assertBad(self, files, *needles):
        with self.assertRaises(RoutingError) as cm:
            files.load()
        msg = str(cm.exception)
        for n in needles:
            self.assertIn(n, msg)

    def test_malformed_files_give_errors_naming_file_and_field(self):
        self.assertBad(Files(doc="{not json"), "routing.json", "not JSON")
        d = routing_doc()
        d["format"] = "gtpfa.grasps"
        self.assertBad(Files(d), "routing.json", "`format`", "gtpfa.routing")
        d = routing_doc()
        del d["start_distribution"]["pool"]
        self.assertBad(Files(d), "routing.json", "`start_distribution.pool`", "missing")
        d = routing_doc()
        d["start_distribution"]["pool"][2] = "two"
        self.assertBad(Files(d), "`start_distribution.pool[2]`", "integer")
        d = routing_doc()
        d["start_distribution"]["hard"][0] = True
        self.assertBad(Files(d), "`start_distribution.hard`", "hard_p lists [1, 3]")
        d = routing_doc()
        d["start_distribution"]["weight"][1] = 1.0
        self.assertBad(Files(d), "`start_distribution.weight[1]`", "1.3")
        d = routing_doc()
        d["start_distribution"]["mu"] = d["start_distribution"]["mu"][:3]
        self.assertBad(Files(d), "`start_distribution.mu`", "has 3 entries, expected 5")
        d = routing_doc()
        d["hard_p"][0]["grasp_index"] = 9
        self.assertBad(Files(d), "`hard_p[0].grasp_index`", "not in start_distribution.pool")
        d = routing_doc()
        d["samples"][4]["w_p"] = float("nan")
        self.assertBad(Files(json.dumps(d)), "`samples[4].w_p`")
        lines = [r for r in records_lines() if r["grasp_index"] != 2]
        self.assertBad(Files(lines=lines), "records.jsonl", "[2]")
        lines = records_lines()
        lines[1]["grasp"]["object_from_grasp"]["q"] = [0, 0]  # the 2nd record, on line 3
        self.assertBad(Files(lines=lines), "records.jsonl", "line 3: grasp.object_from_grasp.q", "expected 4")
        f = Files()
        os.remove(f.records)
        self.assertBad(f, "records.jsonl", "cannot read")


class WrapperTests(unittest.TestCase):
    """One PickCube-v1 env, built as the rollout worker builds it, shared by the tests."""

    @classmethod
    def setUpClass(cls):
        from gtpfa_sapien.worker import make_env

        cls.files = Files()
        cls.starts = cls.files.load()
        cls.env = make_env("PickCube-v1")

    @classmethod
    def tearDownClass(cls):
        cls.env.close()

    def cube_pose(self):
        p = self.env.unwrapped.cube.pose
        return np.concatenate([p.p[0].cpu().numpy(), p.q[0].cpu().numpy()])

    def run_resets(self, n, **kw):
        w = HardPResetWrapper(self.env, self.starts, execute_grasp=False, **kw)
        out = []
        for _ in range(n):
            _, info = w.reset()
            out.append((info, self.cube_pose()))
        return out

    def check_weights(self, info, rho):
        g = info["grasp_index"]
        mu_full = 1 / len(POOL)
        mu = expected_mu(g, rho)
        self.assertAlmostEqual(info["mu_rho"], mu, places=12)
        self.assertAlmostEqual(info["importance_weight"], mu_full / mu, places=12)
        self.assertAlmostEqual(info["omega"], mu / mu_full, places=12)

    def test_rho_zero_never_rho_one_always_evaluation_never(self):
        for info, _ in self.run_resets(10, rho=0.0, seed=1):
            self.assertFalse(info["hardp"])
            self.check_weights(info, 0.0)
            self.assertEqual(info["importance_weight"], 1.0)
        for info, _ in self.run_resets(10, rho=1.0, seed=1):
            self.assertTrue(info["hardp"])
            self.assertIn(info["grasp_index"], HARD)
            self.check_weights(info, 1.0)
        for info, _ in self.run_resets(10, rho=1.0, seed=1, evaluation=True):
            self.assertFalse(info["hardp"])
            self.assertEqual((info["rho"], info["importance_weight"], info["omega"]), (0.0, 1.0, 1.0))

    def test_default_rho_is_the_files_and_weights_match_the_formula(self):
        runs = self.run_resets(12, seed=5)
        for info, _ in runs:
            self.assertEqual(info["rho"], RHO)
            self.check_weights(info, RHO)
        # ω of a hard-P condition, as in routing.json: 1 − ρ + ρ·N/H.
        w = HardPResetWrapper(self.env, self.starts, execute_grasp=False)
        self.assertAlmostEqual(self.starts.mu_rho(3, RHO) * len(POOL), 1 - RHO + RHO * 5 / 2)
        self.assertEqual(w.rho, RHO)

    def test_same_seed_same_starts_and_initial_poses(self):
        a = self.run_resets(8, rho=0.5, seed=11)
        b = self.run_resets(8, rho=0.5, seed=11)
        key = lambda r: (r[0]["hardp"], r[0]["grasp_index"], r[0]["scene_seed"])  # noqa: E731
        self.assertEqual([key(r) for r in a], [key(r) for r in b])
        for (_, pa), (_, pb) in zip(a, b):
            np.testing.assert_allclose(pa, pb, atol=1e-7)
        self.assertEqual({r[0]["hardp"] for r in a}, {True, False}, "seed 11 should draw both kinds in 8 resets")
        self.assertGreater(np.abs(a[0][1] - a[1][1]).max(), 1e-4, "different scene seeds, different cube poses")
        # reset(seed=) re-seeds the draws.
        w = HardPResetWrapper(self.env, self.starts, rho=0.5, seed=999, execute_grasp=False)
        _, info = w.reset(seed=11)
        self.assertEqual(key((info, None)), key(a[0]))
        c = self.run_resets(8, rho=0.5, seed=12)
        self.assertNotEqual([key(r) for r in a], [key(r) for r in c])

    def test_grasp_phase_starts_from_the_grasped_state(self):
        poses = []
        for _ in range(2):
            w = HardPResetWrapper(self.env, self.starts, rho=1.0, seed=3, replay_seeds=True)
            obs, info = w.reset()
            self.assertTrue(info["hardp"])
            self.assertIn(info["scene_seed"], self.starts.seeds[info["grasp_index"]])
            self.assertEqual(info["grasp_status"], "held", info)
            self.assertGreater(info["grasp_steps"], 0)
            self.assertIsNotNone(info["x_g"])
            u = self.env.unwrapped
            self.assertTrue(bool(u.agent.is_grasping(u.cube)[0]))
            self.assertEqual(tuple(obs.shape)[-1], self.env.observation_space.shape[-1])
            poses.append(self.cube_pose())
        np.testing.assert_allclose(poses[0], poses[1], atol=1e-5)

    def test_replayed_start_is_the_rollouts_post_grasp_state(self):
        # A rollout trial of the condition with a recorded seed, run by the worker itself ...
        from gtpfa_sapien import tasks
        from gtpfa_sapien.episode import Config, driver_defaults, pose_from_record
        from gtpfa_sapien.worker import Runner

        class Sink:  # the protocol channel; the episode's heartbeats go nowhere
            def send(self, msg):
                pass

        w = HardPResetWrapper(self.env, self.starts, rho=1.0, seed=3, replay_seeds=True)
        hardp, g, seed = w.draw()
        grasp = self.starts.grasps[g]
        runner = Runner(Sink())
        runner.envs["PickCube-v1"] = (self.env, None)
        rec = runner.run_episode(
            tasks.get("pick-cube"), Config.from_dict(driver_defaults()), g, 0, seed, pose_from_record(grasp["object_from_grasp"]), grasp["width"]
        )
        # ... and the wrapper's start for the same draw: the same post-grasp features x_g.
        _, info = w.reset(seed=3)
        self.assertEqual((info["grasp_index"], info["scene_seed"]), (g, seed))
        self.assertEqual(json.dumps(info["x_g"], sort_keys=True), json.dumps(rec["x_g"], sort_keys=True))
        self.assertEqual(info["object_dxy"], rec["perturbation"]["object_dxy"])

    def test_bad_arguments(self):
        with self.assertRaisesRegex(ValueError, "rho must be in"):
            HardPResetWrapper(self.env, self.starts, rho=1.5)
        other = copy.copy(self.starts)
        other.env_id, other.task = "StackCube-v1", "stack-cube"
        with self.assertRaisesRegex(ValueError, "env is PickCube-v1"):
            HardPResetWrapper(self.env, other)


if __name__ == "__main__":
    unittest.main()
