"""The learned post-grasp policy of the worker (gtpfa_sapien.policy) and the expert
demonstrations it is trained on, on a real ManiSkill env (PullCubeTool-v1, physx_cpu, ManiSkill's
own OBB grasp of the tool, which the scripted planner executes successfully).

Run: ``.venv-sapien/bin/python -m unittest discover -s desktop/sapien/tests -p 'test_policy.py'``.

Policy files are written here in the shape the Rust side writes them (format
``gtpfa.bc-policy`` version 1: a JSON and a safetensors file of the same stem).
"""

from __future__ import annotations

import collections
import json
import os
import tempfile
import unittest

import numpy as np
import torch
from safetensors.numpy import save_file

from gtpfa_sapien import policy, tasks
from gtpfa_sapien.episode import Config, driver_defaults, pose_from_record
from gtpfa_sapien.obb import maniskill_obb_grasp
from gtpfa_sapien.worker import NullChannel, Runner, make_env

TASK = tasks.get("pull-cube-tool")
GRASP_PHASES = ("start", "reach", "approach", "grasp")  # what execute_grasp steps in


def write_policy(folder, f, hidden=(16,), horizon=20, env_id=TASK.env_id, tensors=None, rng=None, **meta):
    """A ``gtpfa.bc-policy`` in ``folder`` (``policy.json`` + ``policy.safetensors``) with
    ``f`` inputs; random weights from ``rng``, else zeros; ``tensors`` replaces some. Returns
    the JSON's path."""
    dims = [f, *hidden, policy.ACTION_DIM]
    weights = {}
    for i in range(len(dims) - 1):
        for name, shape in ((f"net.{i}.weight", (dims[i + 1], dims[i])), (f"net.{i}.bias", (dims[i + 1],))):
            weights[name] = (rng.normal(0, 0.5, shape) if rng is not None else np.zeros(shape)).astype(np.float32)
    weights.update(tensors or {})
    doc = {
        "format": "gtpfa.bc-policy",
        "version": 1,
        "task": tasks.BY_ENV_ID[env_id].name,
        "env_id": env_id,
        "input_dim": f,
        "action_dim": policy.ACTION_DIM,
        "hidden": list(hidden),
        "horizon": horizon,
        "input_norm": {"mean": [0.0] * f, "std": [1.0] * f},
        "action_norm": {"mean": [0.0] * (policy.ACTION_DIM - 1) + [-1.0], "std": [1.0] * policy.ACTION_DIM},
        "trained_on": "tests",  # other keys are ignored
        **meta,
    }
    path = os.path.join(folder, "policy.json")
    write_json(path, doc)
    save_file(weights, os.path.join(folder, "policy.safetensors"))
    return path


def read_json(path):
    with open(path, encoding="utf-8") as fh:
        return json.load(fh)


def write_json(path, doc):
    with open(path, "w", encoding="utf-8") as fh:
        json.dump(doc, fh)


class PhaseSteps:
    """A Monitor hook counting the control steps made in each phase."""

    def start(self, mon, world_from_grasp):  # noqa: ARG002
        self.steps = collections.Counter()

    def step(self, mon):
        self.steps[mon.phase] += 1

    def finish(self, mon, xi):  # noqa: ARG002
        pass


class Collect:
    """A protocol channel that keeps the messages."""

    def __init__(self):
        self.msgs = []

    def send(self, msg):
        self.msgs.append(msg)


class PolicyTests(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        cls.env = make_env(TASK.env_id)
        cls.runner = Runner(NullChannel())
        cls.runner.envs[TASK.env_id] = (cls.env, None)
        g = maniskill_obb_grasp(cls.env, TASK.name, 0)
        cls.grasp_record, cls.width = g["object_from_tcp"], g["width"]
        cls.grasp = pose_from_record(g["object_from_tcp"])
        cls.d = int(cls.env.observation_space.shape[-1])
        cls.f = policy.input_dim(cls.env)

    @classmethod
    def tearDownClass(cls):
        cls.env.close()
        cls.tmp.cleanup()

    def folder(self):
        return tempfile.mkdtemp(dir=self.tmp.name)

    def simulate(self, trial=0, seed=1000, **config):
        hook = PhaseSteps()
        cfg = Config.from_dict({**driver_defaults(), **config})
        out = self.runner.simulate(TASK, cfg, 7, trial, seed, self.grasp, self.width, hooks=[hook])
        return out, hook.steps

    def test_input_layout(self):
        self.assertEqual(self.f, self.d + 19)
        self.assertEqual(self.d, 39)  # PullCubeTool-v1's state observation
        import sapien

        pose = sapien.Pose([0.1, -0.2, 0.3], [0.5, 0.5, -0.5, 0.5])
        x = policy.features(torch.arange(self.d, dtype=torch.float32)[None], pose, sapien.Pose(), 4)
        self.assertEqual((x.dtype, x.shape), (np.float32, (self.f,)))
        m = pose.to_transformation_matrix()
        np.testing.assert_allclose(x[: self.d], np.arange(self.d))
        np.testing.assert_allclose(x[self.d : self.d + 9], [0.1, -0.2, 0.3, *m[:3, 0], *m[:3, 1]], atol=1e-6)
        np.testing.assert_allclose(x[self.d + 9 :], [0, 0, 0, 1, 0, 0, 0, 1, 0, 4])

    def test_scripted_episode_writes_its_demonstration(self):
        out = self.folder()
        rec, steps = self.simulate(demo_out=out)
        self.assertTrue(rec["success_once"], rec["xi"])
        self.assertEqual(os.listdir(out), ["g00007-t0000.npz"])
        with np.load(os.path.join(out, "g00007-t0000.npz"), allow_pickle=False) as z:
            demo = {k: z[k] for k in z.files}
        self.assertEqual(
            sorted(demo), sorted(["inputs", "actions", "grasp_index", "trial", "seed", "success_once", "success_at_end", "planner_failed"])
        )
        # T is the planner's steps: everything but the grasp phase and the settle hold.
        t = rec["xi"]["steps"] - sum(steps[p] for p in GRASP_PHASES) - steps["settle"]
        self.assertEqual(steps["settle"], driver_defaults()["settle_steps"])
        self.assertEqual(t, sum(n for p, n in steps.items() if p not in (*GRASP_PHASES, "settle")))
        self.assertGreater(t, 50)
        self.assertEqual((demo["inputs"].dtype, demo["inputs"].shape), (np.float32, (t, self.f)))
        self.assertEqual((demo["actions"].dtype, demo["actions"].shape), (np.float32, (t, policy.ACTION_DIM)))
        for k, v in (("grasp_index", 7), ("trial", 0), ("seed", 1000), ("success_once", 1), ("success_at_end", int(rec["success_at_end"])), ("planner_failed", 0)):
            self.assertEqual((demo[k].dtype, demo[k].shape, int(demo[k][0])), (np.int64, (1,), v), k)
        np.testing.assert_array_equal(demo["inputs"][:, -1], np.arange(t))
        d = self.d
        np.testing.assert_allclose(demo["inputs"][:, d : d + 9], np.tile(policy.pose_features(self.grasp), (t, 1)), atol=1e-6)
        realised = policy.pose_features(pose_from_record(rec["x_g"]["tcp_from_object"]))
        np.testing.assert_allclose(demo["inputs"][:, d + 9 : d + 18], np.tile(realised, (t, 1)), atol=1e-6)
        np.testing.assert_array_equal(demo["actions"][:, -1], -1.0)  # the tool is held throughout
        # End-effector deltas in the controller's units: within its bound, and the hand moves.
        arm = demo["actions"][:, :-1]
        self.assertLessEqual(float(np.abs(arm).max()), 1.0)
        self.assertGreater(float(np.abs(arm[:, :3]).max()), 0.05)

        again = self.folder()
        self.simulate(demo_out=again)
        self.assertEqual(os.listdir(again), ["g00007-t0000.npz"])  # no .tmp left either
        with np.load(os.path.join(again, "g00007-t0000.npz")) as z:
            for k, v in demo.items():
                np.testing.assert_array_equal(z[k], v, k)

    def test_an_aborted_planner_still_leaves_its_demonstration(self):
        out = self.folder()
        rec, steps = self.simulate(demo_out=out, max_steps=100)  # the grasp phase takes 72 of them
        grasp = sum(steps[p] for p in GRASP_PHASES)
        self.assertLess(grasp, 100)
        self.assertEqual(rec["xi"]["abort"], "step_budget")
        with np.load(os.path.join(out, "g00007-t0000.npz")) as z:
            self.assertEqual(z["inputs"].shape[0], 100 - grasp)
            self.assertEqual((int(z["success_once"][0]), int(z["planner_failed"][0])), (0, 0))

    def test_forward_matches_an_independent_mlp(self):
        rng = np.random.default_rng(5)
        folder = self.folder()
        path = write_policy(folder, self.f, hidden=(32, 16), rng=rng)
        meta = read_json(path)
        meta["input_norm"] = {"mean": rng.normal(0, 1, self.f).tolist(), "std": rng.uniform(0.5, 2, self.f).tolist()}
        meta["action_norm"] = {"mean": rng.normal(0, 1, policy.ACTION_DIM).tolist(), "std": rng.uniform(0.5, 2, policy.ACTION_DIM).tolist()}
        write_json(path, meta)
        pol = policy.load(path)
        self.assertEqual((pol.horizon, pol.env_id, pol.task, pol.input_dim), (20, TASK.env_id, TASK.name, self.f))
        x = rng.normal(0, 1, (5, self.f)).astype(np.float32)

        from safetensors.torch import load_file

        w = {k: v.double() for k, v in load_file(path.replace(".json", ".safetensors")).items()}
        t = lambda v: torch.tensor(v, dtype=torch.float64)  # noqa: E731
        h = (t(x) - t(meta["input_norm"]["mean"])) / t(meta["input_norm"]["std"])
        h = torch.relu(torch.nn.functional.linear(h, w["net.0.weight"], w["net.0.bias"]))
        h = torch.relu(torch.nn.functional.linear(h, w["net.1.weight"], w["net.1.bias"]))
        y = torch.nn.functional.linear(h, w["net.2.weight"], w["net.2.bias"])
        want = (y * t(meta["action_norm"]["std"]) + t(meta["action_norm"]["mean"])).numpy()
        got = pol.forward(x)
        self.assertEqual((got.dtype, got.shape), (np.float32, (5, policy.ACTION_DIM)))
        self.assertLess(float(np.abs(got - want).max()), 1e-4)
        np.testing.assert_allclose(pol.forward(x[2:3])[0], got[2], rtol=1e-5)  # one row as in a batch

    def test_a_hold_still_policy_keeps_the_tool_in_hand(self):
        path = write_policy(self.folder(), self.f, horizon=20)
        demos = os.path.join(self.folder(), "demos")
        rec, steps = self.simulate(policy=path, demo_out=demos)
        settle = driver_defaults()["settle_steps"]
        self.assertEqual((steps["policy"], steps["settle"]), (20, settle))
        self.assertEqual(rec["xi"]["steps"], sum(steps[p] for p in GRASP_PHASES) + 20 + settle)
        self.assertEqual((rec["xi"]["abort"], rec["xi"]["last_phase"]), (None, "done"))
        self.assertTrue(rec["xi"]["grasped"])
        self.assertFalse(rec["xi"]["dropped"])
        self.assertTrue(self.runner.envs[TASK.env_id][0].unwrapped.agent.is_grasping(TASK.target(self.env.unwrapped))[0])
        self.assertFalse(os.path.exists(demos), "a policy run records no demonstration")

    def test_policies_are_loaded_once_per_version(self):
        folder = self.folder()
        path = write_policy(folder, self.f)
        first = self.runner.policy_for(path)
        self.assertIs(self.runner.policy_for(path), first)
        write_policy(folder, self.f, horizon=5)
        st = os.stat(path)
        os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))
        self.assertEqual(self.runner.policy_for(path).horizon, 5)

    def assertBad(self, path, *needles):
        with self.assertRaises(ValueError) as cm:
            policy.load(path)
        for n in needles:
            self.assertIn(n, str(cm.exception))

    def test_bad_files_give_errors_naming_file_and_field(self):
        folder = self.folder()
        self.assertBad(write_policy(folder, self.f, format="gtpfa.routing"), "policy.json", "`format`", "gtpfa.bc-policy")
        self.assertBad(write_policy(folder, self.f, version=2), "policy.json", "`version`")
        self.assertBad(write_policy(folder, self.f, hidden=(16, 16), tensors={"net.1.weight": np.zeros((16, 15), np.float32)}), "policy.safetensors", "`net.1.weight`", "[16, 15]", "[16, 16]")
        self.assertBad(write_policy(folder, self.f, tensors={"net.1.bias": np.zeros(8, np.float64)}), "`net.1.bias`", "float64")
        self.assertBad(write_policy(folder, self.f, tensors={"net.2.weight": np.zeros((8, 8), np.float32)}), "unexpected", "`net.2.weight`")
        path = write_policy(folder, self.f)
        meta = read_json(path)
        meta["input_norm"]["std"][3] = 0.0
        write_json(path, meta)
        self.assertBad(path, "`input_norm.std`", "entry 3")
        meta = read_json(write_policy(folder, self.f))
        del meta["action_norm"]
        write_json(path, meta)
        self.assertBad(path, "`action_norm.mean`", "missing")
        path = write_policy(folder, self.f)
        from safetensors.numpy import load_file

        w = load_file(os.path.join(folder, "policy.safetensors"))
        del w["net.0.bias"]
        save_file(w, os.path.join(folder, "policy.safetensors"))
        self.assertBad(path, "policy.safetensors", "`net.0.bias` missing")
        os.remove(os.path.join(folder, "policy.safetensors"))
        self.assertBad(path, "policy.safetensors", "missing")
        self.assertBad(os.path.join(folder, "nope.json"), "nope.json", "cannot read")

    def test_a_policy_of_another_env_makes_an_error_record(self):
        other = write_policy(self.folder(), 42 + 19, env_id="PickCube-v1")
        wrong_size = write_policy(self.folder(), self.f + 1)
        chan = Collect()
        runner = Runner(chan)
        runner.envs[TASK.env_id] = (self.env, None)
        for path, needles in ((other, ["PickCube-v1", TASK.env_id]), (wrong_size, [f"{self.f + 1} inputs", f"gives {self.f}"])):
            chan.msgs.clear()
            req = {
                "task": TASK.name,
                "grasp_index": 2,
                "grasp": {"object_from_grasp": self.grasp_record, "width": self.width},
                "trials": [{"trial": 0, "seed": 1000}],
                "config": {**driver_defaults(), "policy": path},
            }
            runner.run_request(req)
            self.assertEqual([m["type"] for m in chan.msgs], ["episode", "done"])
            rec = chan.msgs[0]["record"]
            self.assertEqual(rec["status"], "error")
            for n in needles:
                self.assertIn(n, rec["error"])


if __name__ == "__main__":
    unittest.main()
