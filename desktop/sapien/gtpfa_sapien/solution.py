"""ManiSkill's own hand-written motion-planning solution of a task, run through its own code, on
gtpfa's trial seeds and perturbations: the reference the grasp-side methods are measured against.

The solution's ``solve(env, seed)`` resets the environment itself and then plans and grasps its
own way. Here the trial's start is made first, the way every gtpfa trial starts (the rebuilt
scene of :func:`gtpfa_sapien.worker.reset`, the target's pose perturbed with the trial's first
draws), and the solution's own reset is answered with that start (:class:`TrialStart`). Its
actions go through :class:`gtpfa_sapien.episode.Monitor`, so they get the same arm-command noise
and the same success bookkeeping as ours; the grasp perturbation has nothing to act on (the
solution chooses its grasp), but it is still drawn, so that the noise that follows is the same
stream. After the solution returns, the scene settles for ``settle_steps`` like every trial.

PokeCube has no ManiSkill solution.
"""

from __future__ import annotations

import importlib

import gymnasium as gym
import numpy as np

#: Task name → module of ``mani_skill.examples.motionplanning.panda.solutions``.
SOLUTIONS = {
    "pick-cube": "pick_cube",
    "stack-cube": "stack_cube",
    "lift-peg-upright": "lift_peg_upright",
    "place-sphere": "place_sphere",
    "push-cube": "push_cube",
    "pull-cube": "pull_cube",
    "pull-cube-tool": "pull_cube_tool",
}


class NoSolution(ValueError):
    """The task has no ManiSkill solution."""


def solver_of(task_name: str):
    """The ``solve`` function of the task's ManiSkill solution."""
    if task_name not in SOLUTIONS:
        raise NoSolution(f"task `{task_name}` has no ManiSkill motion-planning solution (tasks with one: {', '.join(sorted(SOLUTIONS))})")
    mod = importlib.import_module(f"mani_skill.examples.motionplanning.panda.solutions.{SOLUTIONS[task_name]}")
    return mod.solve


class TrialStart(gym.Wrapper):
    """Answers ``reset`` with the trial's start, already made: the observation and info of the
    reset that built it. A solution's ``env.reset(seed=...)`` then starts where every gtpfa
    trial of that seed starts, instead of from ManiSkill's unperturbed reset."""

    def __init__(self, env, obs, info):
        super().__init__(env)
        self.start = (obs, info)

    def reset(self, *, seed=None, options=None):
        return self.start


class GraspWatch(gym.Wrapper):
    """Between the solution and the monitor: remembers the last action (its gripper command
    holds the hand as the solution left it during the settle hold), and tells the monitor when
    the solution holds the target and when it lets go, so that ξ's slips and drops are measured
    as for our planner. The hold starts at the first step the closed hand holds the target and
    ends when the hand is commanded open (Panda: a gripper command above 0)."""

    def __init__(self, mon):
        super().__init__(mon)
        self.mon = mon
        self.last = None

    def step(self, action):
        self.last = np.array(action, dtype=np.float32, copy=True)
        opening = float(self.last.reshape(-1)[-1]) > 0
        if opening:
            self.mon.carrying = False
        out = self.env.step(action)
        mon = self.mon
        if not opening and not mon.carrying and mon.is_held():
            mon.carrying = mon.lifted = True
            mon.ref_tcp_from_obj = mon.tcp_from_obj()
        return out


def run(env, task, cfg, seed, heartbeat, grasp_index=None, trial=None, hooks=()):
    """One trial of the task's ManiSkill solution. Returns ``(monitor, result, failed_phase,
    abort, perturbation)``: ``result`` is what ``solve`` returned (``-1``: its planner found no
    path), ``perturbation`` the record's (no grasp perturbation: the grasp is the solution's).
    ``hooks`` watch it as they watch every trial, started at the TCP's pose (there is no grasp
    to show)."""
    from .episode import Monitor, StepBudget, perturbation_pose
    from .worker import perturb_object, reset, seed_c_rand

    solve = solver_of(task.name)
    rng = np.random.default_rng(seed)
    seed_c_rand(seed)
    obs, info = reset(env, seed)
    u = env.unwrapped
    dxy, dyaw = perturb_object(u, task, cfg, rng)
    perturbation_pose(rng, cfg.grasp_pos_sigma, cfg.grasp_rot_sigma)  # drawn, unused: see above
    mon = Monitor(TrialStart(env, obs, info), task, cfg, rng, heartbeat)
    mon.phase = "solution"
    mon.grasp_index, mon.trial = grasp_index, trial
    mon.hooks = list(hooks)
    for h in mon.hooks:
        h.start(mon, mon.tcp())
    watch = GraspWatch(mon)
    result, failed_phase, abort = None, None, None
    try:
        result = solve(watch, seed=seed, debug=False, vis=False)
        planned = not (isinstance(result, int) and result == -1)
        if not planned:
            failed_phase, abort = "solution", "planner_failed"
        settle(watch, cfg.settle_steps)
        if planned:
            mon.phase = "done"
    except StepBudget:
        failed_phase, abort = mon.phase, "step_budget"
    perturbation = {
        "object_dxy": [float(v) for v in dxy],
        "object_dyaw": dyaw,
        "grasp_dp": [0.0, 0.0, 0.0],
        "grasp_drot": [0.0, 0.0, 0.0],
        "action_noise": cfg.action_noise,
    }
    return mon, result, failed_phase, abort, perturbation


def settle(env: GraspWatch, steps: int):
    """Holds the arm where it is, the gripper as last commanded, for ``steps`` steps (a step
    past ``max_steps`` raises :class:`gtpfa_sapien.episode.StepBudget`, as in our trials)."""
    u = env.unwrapped
    gripper = float(env.last.reshape(-1)[-1]) if env.last is not None else 1.0
    qpos = u.agent.robot.get_qpos()[0, :7].cpu().numpy()
    for _ in range(steps):
        env.step(np.hstack([qpos, [gripper]]))
