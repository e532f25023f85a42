"""The rollout worker: a JSON Lines protocol over stdin/stdout (version 1).

Run as ``python -m gtpfa_sapien``. Every message is one JSON object on one line with ``"v": 1``
and a ``"type"``. Anything else the libraries print goes to stderr (file descriptor 1 is
redirected there at start-up, so C++ prints cannot corrupt the protocol).

Worker → driver:

- ``ready``: once at start-up, after the simulator imported: ``{"v":1,"type":"ready","pid":..,
  "versions":{..}}``. If the simulator cannot run: ``{"type":"fatal","code":"missing_package" |
  "no_vulkan" | "env_failed","message":..}`` and exit 3.
- ``heartbeat``: at least every ``heartbeat_s`` while an episode runs (from inside the step loop,
  so a hung simulation stops them): ``{"type":"heartbeat","grasp_index":..,"trial":..,"step":..,
  "phase":..}``.
- ``trajectory``: with ``trajectory_hz > 0`` in the config, one per trial just before its
  ``episode``: ``{"type":"trajectory","trajectory":{"schema":1,"task","grasp_index","trial",
  "seed","hz","frames":[{"step","t","object":{"p","q"},"tcp":{"p","q"},"opening"}]}}``
  (``gtpfa::trajectory::Trajectory``; :mod:`gtpfa_sapien.trajectory`).
- ``notice``: ``{"type":"notice","message":..}``: something the user should know that stops
  nothing (the live view cannot start: port in use, viser missing).
- ``episode``: one per trial, ``{"type":"episode","record":{...}}`` with the record of
  ``gtpfa::episode::EpisodeRecord``. An exception inside a trial becomes a record with
  ``status: "error"`` and the reason, not a dead worker.
- ``done``: after the last trial of a request: ``{"type":"done","grasp_index":..}``.
- ``error``: a request that cannot be run at all (bad JSON, unknown task, bad field):
  ``{"type":"error","message":..}``; the worker keeps reading.

Driver → worker:

- ``run``: ``{"v":1,"type":"run","task":"pick-cube","grasp_index":3,
  "grasp":{"object_from_grasp":{"p":[..],"q":[w,x,y,z]},"width":..,"depth":..},
  "trials":[{"trial":0,"seed":123},..],"config":{..}}`` (``config``: every field of
  :class:`gtpfa_sapien.episode.Config`; the worker has no defaults of its own).
- ``obb_grasp``: ``{"v":1,"type":"obb_grasp","task":"pull-cube-tool","seed":0}`` → one
  ``{"type":"obb_grasp","task":..,"seed":..,"object_from_tcp":{"p","q"},"world_from_tcp":..,
  "width":..,"source":..}``: ManiSkill's own scripted grasp at that reset
  (:mod:`gtpfa_sapien.obb`), or an ``error`` with ``"code":"no_obb_grasp"`` for a task that
  has none.
- ``shutdown``: exit 0 (end of input does the same).

A trial is: reset and perturb (:func:`begin_episode`), the grasp phase (reach, approach,
close), then the post-grasp phase: the task's scripted planner (:mod:`gtpfa_sapien.tasks`), or
with ``policy`` in the config a learned policy for its horizon (:mod:`gtpfa_sapien.policy`; a
policy for another env, or whose input size differs from the env's, makes the trial an error
record), then a settle hold. With ``demo_out`` set and the scripted planner running, each trial
whose planner made a step also writes its post-grasp expert demonstration,
``{demo_out}/g{grasp_index:05d}-t{trial:04d}.npz`` (:class:`gtpfa_sapien.episode.DemoRecorder`).

Started as ``python -m gtpfa_sapien --viser HOST:PORT``, the worker publishes its scene to a
viser server on that address (:mod:`gtpfa_sapien.live`), started at the first ``run`` request;
the driver gives the flag to one worker at a time.
"""

from __future__ import annotations

import json
import os
import sys
import time
import traceback

from . import PROTOCOL_VERSION, SCHEMA_VERSION


class Channel:
    """The protocol stream: the original stdout, one flushed line per message."""

    def __init__(self):
        fd = os.dup(1)
        os.dup2(2, 1)  # everything else printed goes to stderr
        sys.stdout = sys.stderr
        self.out = os.fdopen(fd, "w", buffering=1)

    def send(self, msg: dict):
        msg = {"v": PROTOCOL_VERSION, **msg}
        self.out.write(json.dumps(msg, separators=(",", ":")) + "\n")
        self.out.flush()


class NullChannel:
    """A channel that drops every message: for running episodes in-process with a
    :class:`Runner` (``gtpfa_sapien.perturb_ablation``, tests)."""

    def send(self, msg: dict):
        pass


class Runner:
    """Keeps one environment and one motion planner per task; runs episodes."""

    def __init__(self, chan: Channel, viser: str | None = None):
        self.chan = chan
        self.envs: dict[str, tuple] = {}
        self.policies: dict[str, tuple] = {}  # path → (its files' mtimes, gtpfa_sapien.policy.Policy)
        self.viser_address = viser
        self.live = None  # gtpfa_sapien.live.LiveView once started
        self.live_said = None  # the last live-view problem reported

    def live_view(self):
        """The live view, started on first use; ``None`` (after a ``notice``) if it cannot run."""
        if self.viser_address is not None and self.live is None:
            from . import live

            self.live, why = live.start(self.viser_address)
            self.viser_address = None  # one try per process
            if why is not None:
                print(f"[gtpfa] {why}", file=sys.stderr)
                self.chan.send({"type": "notice", "message": why})
        if self.live is not None and self.live.broken is not None and self.live_said != self.live.broken:
            self.live_said = self.live.broken
            self.chan.send({"type": "notice", "message": self.live.broken})
        return self.live

    def policy_for(self, path: str):
        """The policy at ``path`` (:func:`gtpfa_sapien.policy.load`), loaded once per version of
        its files (their modification times)."""
        from pathlib import Path

        from .policy import load

        def mtime(p):
            try:
                return os.stat(p).st_mtime_ns
            except OSError:
                return None

        key = (mtime(path), mtime(Path(path).with_suffix(".safetensors")))
        if path not in self.policies or self.policies[path][0] != key:
            self.policies[path] = (key, load(path))
        return self.policies[path][1]

    def probe(self) -> dict:
        """:func:`gtpfa_sapien.probe.probe`, keeping the env it builds (with :func:`make_env`)
        for the trials of that env."""
        from .probe import probe

        status = probe(build=make_env)
        env = status.pop("env", None)
        if env is not None:
            self.envs[env.spec.id if env.spec is not None else "PickCube-v1"] = (env, None)
            settle_heap()
        return status

    def env_for(self, task):
        if task.env_id not in self.envs:
            self.envs[task.env_id] = (make_env(task.env_id), None)
            settle_heap()
        return self.envs[task.env_id]

    def heartbeat(self, grasp_index, trial, step, phase):
        self.chan.send({"type": "heartbeat", "grasp_index": grasp_index, "trial": trial, "step": step, "phase": phase})

    def obb_grasp(self, req: dict):
        from . import tasks
        from .obb import maniskill_obb_grasp

        task, seed = tasks.get(req["task"]), int(req.get("seed", 0))
        env, _ = self.env_for(task)
        self.chan.send({"type": "obb_grasp", "task": task.name, "seed": seed, **maniskill_obb_grasp(env, task.name, seed)})

    def run_request(self, req: dict):
        from . import tasks
        from .episode import Config, pose_from_record

        task = tasks.get(req["task"])
        cfg = Config.from_dict(req.get("config"))
        gi = int(req["grasp_index"])
        grasp = req["grasp"]
        object_from_grasp = pose_from_record(grasp["object_from_grasp"])
        width = float(grasp.get("width", 0.08))
        trials = req["trials"]
        live = self.live_view()
        for t in trials:
            trial, seed = int(t["trial"]), int(t["seed"])
            start = time.monotonic()
            outcome, error = None, None
            hooks = []
            recorder = None
            if cfg.trajectory_hz > 0:
                from .trajectory import TrajectoryRecorder

                recorder = TrajectoryRecorder(cfg.trajectory_hz)
                hooks.append(recorder)
            if live is not None:
                live.begin(f"{task.name}  grasp {gi}  trial {trial}  seed {seed}")
                hooks.append(live)
            try:
                outcome = self.simulate(task, cfg, gi, trial, seed, object_from_grasp, width, hooks=hooks)
            except Exception as e:  # noqa: BLE001  (an error is a record, the worker lives on)
                traceback.print_exc(file=sys.stderr)
                error = f"worker exception: {type(e).__name__}: {e}"
            if recorder is not None and recorder.frames:
                self.chan.send({"type": "trajectory", "trajectory": recorder.to_dict(task, gi, trial, seed)})
            rec = episode_record(task, gi, trial, seed, outcome, error, grasp=grasp, wall_s=time.monotonic() - start)
            self.chan.send({"type": "episode", "record": rec})
            if live is not None:
                self.live_view()  # reports a view that broke during the trial
        self.chan.send({"type": "done", "grasp_index": gi})

    def simulate_solution(self, task, cfg, gi, trial, seed, env, hooks=()) -> dict:
        """One trial of the task's ManiSkill solution instead of a grasp and our planner
        (``cfg.maniskill_solution``; :mod:`gtpfa_sapien.solution`): the same start, the same
        noise, the same settle hold; ``x_g`` is empty (the grasp is the solution's own)."""
        from . import solution

        mon, _, failed_phase, abort, perturbation = solution.run(env, task, cfg, seed, self.heartbeat, gi, trial, hooks)
        outcome = _solution_outcome(mon, task, failed_phase, abort, perturbation)
        for h in mon.hooks:
            h.finish(mon, outcome["xi"])
        return outcome

    def run_episode(self, task, cfg, gi, trial, seed, object_from_grasp, width) -> dict:
        """One trial's record (status ``ok``; without ``grasp`` and ``wall_s``, which the
        protocol adds): for running episodes in-process (tools, tests)."""
        return episode_record(task, gi, trial, seed, self.simulate(task, cfg, gi, trial, seed, object_from_grasp, width))

    def simulate(self, task, cfg, gi, trial, seed, object_from_grasp, width, hooks=()) -> dict:
        """Runs one trial; returns what it measured (the ``status: "ok"`` part of its record:
        perturbation, success, xi, x_g). After the grasp, ``cfg.policy`` (when set) acts instead
        of the task's planner; with ``cfg.demo_out`` the planner's steps are written as a
        demonstration, whatever the outcome. Raises on a simulator error and on a policy that
        does not fit the task. ``hooks`` watch the episode
        (:attr:`gtpfa_sapien.episode.Monitor.hooks`)."""
        from .episode import Abort, DemoRecorder, PlannerFailed, StepBudget
        from .policy import EXTRA_FEATURES, execute, input_dim

        env, _ = self.env_for(task)
        if cfg.maniskill_solution:
            return self.simulate_solution(task, cfg, gi, trial, seed, env, hooks)
        policy = None
        if cfg.policy:
            policy = self.policy_for(cfg.policy)
            if policy.env_id != task.env_id:
                raise ValueError(f"policy {cfg.policy} is for {policy.env_id} ({policy.task}), this trial runs {task.env_id} ({task.name})")
            if policy.input_dim != input_dim(env):
                raise ValueError(
                    f"policy {cfg.policy} takes {policy.input_dim} inputs, {task.env_id} gives {input_dim(env)}"
                    f" ({env.observation_space.shape[-1]} observed + {EXTRA_FEATURES}: gtpfa_sapien.policy)"
                )
        u, mon, skills, world_from_grasp, (dxy, dyaw, dp, dr) = begin_episode(env, task, cfg, seed, object_from_grasp, self.heartbeat)
        mon.grasp_index, mon.trial = gi, trial
        mon.hooks = list(hooks)
        for h in mon.hooks:
            h.start(mon, world_from_grasp)

        planner_failed, failed_phase, abort = False, None, None
        demo = None
        try:
            skills.execute_grasp(world_from_grasp, width)
            if policy is not None:
                execute(policy, skills, object_from_grasp)
            else:
                if cfg.demo_out:
                    demo = mon.demo = DemoRecorder(object_from_grasp, skills.tcp_from_obj)
                try:
                    task.plan(skills, u)
                finally:
                    mon.demo = None  # the settle hold is not part of the demonstration
            skills.hold(cfg.settle_steps)
            mon.phase = "done"
        except PlannerFailed as e:
            planner_failed, failed_phase, abort = True, e.phase, "planner_failed"
        except Abort as e:
            failed_phase, abort = mon.phase, e.reason
        except StepBudget:
            failed_phase, abort = mon.phase, "step_budget"
        if abort is not None:
            # Let the scene come to rest so the terminal state is physical, not mid-motion.
            try:
                skills.hold(min(cfg.settle_steps, max(0, cfg.max_steps - mon.steps)), mon.phase)
            except StepBudget:
                pass
        xi = execution_summary(mon, task, planner_failed, failed_phase, abort, skills.corrections, skills.correction_steps)
        for h in mon.hooks:
            h.finish(mon, xi)
        if demo is not None and demo.inputs:
            demo.save(cfg.demo_out, gi, trial, seed, mon.success_once, mon.success_now, planner_failed)
        return {
            "perturbation": {
                "object_dxy": [float(v) for v in dxy],
                "object_dyaw": dyaw,
                "grasp_dp": [float(v) for v in dp],
                "grasp_drot": [float(v) for v in dr],
                "action_noise": cfg.action_noise,
            },
            "success_once": bool(mon.success_once),
            "success_at_end": bool(mon.success_now),
            "xi": xi,
            "x_g": skills.x_g,
        }


def _solution_outcome(mon, task, failed_phase, abort, perturbation) -> dict:
    xi = execution_summary(mon, task, abort == "planner_failed", failed_phase, abort, [], 0)
    return {
        "perturbation": perturbation,
        "success_once": bool(mon.success_once),
        "success_at_end": bool(mon.success_now),
        "xi": xi,
        "x_g": None,
    }


def execution_summary(mon, task, planner_failed, failed_phase, abort, corrections, correction_steps) -> dict:
    """The record's ξ from what the monitor saw, how the episode ended, and the closed-loop
    corrections the planner made (:attr:`gtpfa_sapien.episode.Skills.corrections`)."""
    goal_m, goal_rad = task.goal_error(mon.u)
    functional_blocked = bool(mon.gripper_touched_task_object)
    dt = mon.u.control_timestep
    return {
        "grasped": mon.grasped,
        "grasp_step": mon.grasp_step,
        "dropped": mon.dropped,
        "drop_step": mon.drop_step,
        "slipped": mon.slipped,
        "slip_step": mon.slip_step,
        "max_slip_m": mon.max_slip_m,
        "max_slip_rad": mon.max_slip_rad,
        "holding_steps": mon.holding_steps,
        "holding_s": mon.holding_steps * dt,
        "table_contact_steps": mon.table_steps,
        "other_contact_steps": mon.other_steps,
        "other_contacts": sorted(mon.others),
        "functional_blocked": functional_blocked,
        "goal_error": goal_m,
        "goal_angle_error": goal_rad,
        "planner_failed": planner_failed,
        "failed_phase": failed_phase,
        "abort": abort,
        "last_phase": mon.phase,
        "steps": mon.steps,
        "corrections": len(corrections),
        "correction_steps": correction_steps,
        "correction_phases": [c["phase"] for c in corrections],
        "max_correction_m": max((c["error_m"] for c in corrections), default=0.0),
        "max_correction_rad": max((c["error_rad"] for c in corrections), default=0.0),
    }


def episode_record(task, grasp_index, trial, seed, outcome=None, error=None, **extra) -> dict:
    """The one place an episode record (``gtpfa::episode::EpisodeRecord``) is put together: the
    trial's identity, then the ``outcome`` of a finished episode (``status: "ok"``) or the
    ``error`` that stopped it (``status: "error"``), then ``extra`` fields (``grasp``,
    ``wall_s``)."""
    rec = {
        "schema": SCHEMA_VERSION,
        "task": task.name,
        "env_id": task.env_id,
        "grasp_index": grasp_index,
        "trial": trial,
        "seed": seed,
        "status": "ok" if error is None else "error",
    }
    if error is None:
        rec.update(outcome)
    else:
        rec["error"] = error
    rec.update(extra)
    return rec


def settle_heap():
    """Moves everything alive now (the imported libraries, the envs built so far) out of the
    garbage collector's view (``gc.freeze``), after one last collection. Every reset rebuilds
    the scene (:func:`reset`), and ManiSkill's scene teardown calls ``gc.collect()``, which
    otherwise walks the whole heap of torch, SAPIEN and ManiSkill each time: on PickCube that
    was 0.12 s of a 0.67 s episode. The frozen objects live as long as the worker anyway."""
    import gc

    gc.collect()
    gc.freeze()


def make_env(env_id: str):
    """The environment episodes run in: state observations, joint-position control (what the
    motion planner drives), CPU physics, no step limit of its own; reset once."""
    import gymnasium as gym
    import mani_skill.envs  # noqa: F401

    env = gym.make(
        env_id,
        obs_mode="state",
        control_mode="pd_joint_pos",
        sim_backend="physx_cpu",
        render_mode=None,
        max_episode_steps=100_000,
    )
    env.reset(seed=0)
    return env


def reset(env, seed: int):
    """``env.reset(seed=seed)`` with the scene rebuilt (``reconfigure``), so that an episode
    depends on its seed only: a plain reset keeps PhysX's solver state from the episodes before
    it, and the same trial then comes out slightly differently (in-hand drift 0.02504 vs
    0.02493 rad on PullCubeTool) depending on what the worker ran first, i.e. on the number of
    workers and their scheduling. Costs about a tenth more time per episode."""
    return env.reset(seed=seed, options={"reconfigure": True})


def seed_c_rand(seed: int):
    """Seeds the C library's ``rand()`` with the trial's seed. The motion planner's inverse
    kinematics restarts from random joint configurations drawn by pinocchio through Eigen, i.e.
    from ``rand()``, whose state is otherwise whatever the process drew before: a trial that needs
    a restart then comes out differently depending on what its worker ran first (on another
    worker, or in a Ray actor, a different grasp result)."""
    import ctypes

    try:
        ctypes.CDLL(None).srand(ctypes.c_uint(seed & 0xFFFFFFFF))
    except (OSError, AttributeError):  # no C library to seed (not a glibc/musl/macOS process)
        pass


def begin_episode(env, task, cfg, seed, object_from_grasp, heartbeat):
    """The start of a trial, up to (not including) the grasp: resets ``env`` with ``seed``,
    perturbs the target's initial pose in the table plane with draws from
    ``numpy.random.default_rng(seed)``, builds the monitor, the motion planner and the skills,
    and the (perturbed) world grasp pose. The reset rebuilds the scene (:func:`reset`).
    Returns ``(u, monitor, skills, world_from_grasp, (dxy, dyaw, dp, dr))``;
    :meth:`Skills.execute_grasp` with it executes the grasp phase.
    The same seed gives the same start (the rollouts and :mod:`gtpfa_sapien.hardp` share it)."""
    import numpy as np
    import sapien
    from mani_skill.examples.motionplanning.panda.motionplanner import PandaArmMotionPlanningSolver

    from .episode import Monitor, Skills, flip_to_match, perturbation_pose

    rng = np.random.default_rng(seed)
    seed_c_rand(seed)
    reset(env, seed)
    u = env.unwrapped
    mon = Monitor(env, task, cfg, rng, heartbeat)

    dxy, dyaw = perturb_object(u, task, cfg, rng)
    solver = PandaArmMotionPlanningSolver(
        mon,
        debug=False,
        vis=False,
        base_pose=u.agent.robot.pose,
        visualize_target_grasp_pose=False,
        print_env_info=False,
        joint_vel_limits=0.75,
        joint_acc_limits=0.75,
    )
    skills = Skills(mon, solver, cfg)
    dpose, dp, dr = perturbation_pose(rng, cfg.grasp_pos_sigma, cfg.grasp_rot_sigma)
    world_from_grasp = task.target(u).pose.sp * object_from_grasp * dpose
    world_from_grasp = flip_to_match(world_from_grasp, mon.tcp())
    return u, mon, skills, world_from_grasp, (dxy, dyaw, dp, dr)


def perturb_object(u, task, cfg, rng):
    """Shifts the target's initial pose in the table plane (position and yaw, each drawn from a
    normal clipped at two sigmas) with the trial's ``rng``: the first draws of every trial, so
    that a trial's start is the same whoever plans it. Returns ``(dxy, dyaw)``."""
    import numpy as np
    import sapien

    from .episode import rot_z

    target = task.target(u)
    dxy = np.clip(rng.normal(0.0, cfg.object_xy_sigma, 2), -2 * cfg.object_xy_sigma, 2 * cfg.object_xy_sigma) if cfg.object_xy_sigma > 0 else np.zeros(2)
    dyaw = float(np.clip(rng.normal(0.0, cfg.object_yaw_sigma), -2 * cfg.object_yaw_sigma, 2 * cfg.object_yaw_sigma)) if cfg.object_yaw_sigma > 0 else 0.0
    p0 = target.pose.sp
    target.set_pose(sapien.Pose(p0.p + np.array([dxy[0], dxy[1], 0.0]), (sapien.Pose(q=rot_z(dyaw)) * sapien.Pose(q=p0.q)).q))
    return dxy, dyaw


def requests(chan, lines=None):
    """The requests read from ``lines`` (default: stdin), one JSON object a line, until
    ``shutdown`` or the end of input. A line that is not JSON or speaks another protocol
    version gets an ``error`` message and is skipped."""
    for line in sys.stdin if lines is None else lines:
        line = line.strip()
        if not line:
            continue
        try:
            req = json.loads(line)
        except json.JSONDecodeError as e:
            chan.send({"type": "error", "message": f"request is not JSON: {e}"})
            continue
        if not isinstance(req, dict) or req.get("v") != PROTOCOL_VERSION:
            v = req.get("v") if isinstance(req, dict) else None
            chan.send({"type": "error", "message": f"protocol version {v!r}, this worker speaks {PROTOCOL_VERSION}"})
            continue
        if req.get("type") == "shutdown":
            return
        yield req


def handle(runner, req: dict):
    """Runs one request on ``runner``, its messages (and an ``error`` for a request that
    cannot run) sent on ``runner.chan``."""
    from .obb import NoObbGrasp

    chan = runner.chan
    handlers = {"run": runner.run_request, "obb_grasp": runner.obb_grasp}
    kind = req.get("type")
    if kind not in handlers:
        chan.send({"type": "error", "message": f"unknown request type {kind!r}"})
        return
    try:
        handlers[kind](req)
    except NoObbGrasp as e:
        chan.send({"type": "error", "code": "no_obb_grasp", "message": str(e)})
    except (KeyError, ValueError, TypeError) as e:
        chan.send({"type": "error", "grasp_index": req.get("grasp_index"), "message": f"bad request: {type(e).__name__}: {e}"})


def main(argv: list[str] | None = None) -> int:
    import argparse

    parser = argparse.ArgumentParser(prog="python -m gtpfa_sapien", description="gtpfa's rollout worker (JSON Lines on stdin/stdout)")
    parser.add_argument("--viser", metavar="HOST:PORT", help="publish the scene live to a viser server started on HOST:PORT")
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    chan = Channel()

    # Importing and building one env up front turns a missing driver into a clear message; the
    # env is kept for PickCube's trials.
    runner = Runner(chan, viser=args.viser)
    status = runner.probe()
    if not status["ok"]:
        chan.send({"type": "fatal", "code": status["code"], "message": status["message"]})
        return 3
    chan.send({"type": "ready", "pid": os.getpid(), "schema": SCHEMA_VERSION, "versions": {k: v for k, v in status.items() if k != "ok"}})
    for req in requests(chan):
        handle(runner, req)
    if runner.live is not None:
        runner.live.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
