"""Which trial perturbation makes a grasp fail: ManiSkill's OBB grasp of a task rolled out with
no perturbation, with each perturbation alone, and with all of them (the worker's defaults).
A task whose ManiSkill solution does not grasp (PushCube, PullCube) has its solution run
instead, through its own code (:mod:`gtpfa_sapien.solution`; the grasp perturbation then has
nothing to act on). PokeCube has neither.

    python -m gtpfa_sapien.perturb_ablation pull-cube-tool --trials 8

prints one line per setting: successes, mean and max in-hand rotation drift (rad), slips, and
the phases episodes ended in; ``--json`` prints the same as one JSON object. Trial ``t`` uses
seed ``1000 + t`` under every setting, so the settings differ only in their perturbations.
"""

from __future__ import annotations

import argparse
import json
import sys

#: Setting name → the worker config overrides (``None`` and everything not named: the driver's
#: defaults, :func:`gtpfa_sapien.episode.driver_defaults`).
_OFF = {"object_xy_sigma": 0, "object_yaw_sigma": 0, "grasp_pos_sigma": 0, "grasp_rot_sigma": 0, "action_noise": 0}
SETTINGS = {
    "none": dict(_OFF),
    "object pose only": {**_OFF, "object_xy_sigma": None, "object_yaw_sigma": None},
    "grasp pose only": {**_OFF, "grasp_pos_sigma": None, "grasp_rot_sigma": None},
    "action noise only": {**_OFF, "action_noise": None},
    "all (defaults)": {},
    # The same perturbations with the planner open-loop: what the closed-loop corrections buy.
    "all, open loop": {"max_corrections": 0},
}


def _config(overrides: dict):
    from .episode import Config, driver_defaults

    return Config.from_dict({**driver_defaults(), **{k: v for k, v in overrides.items() if v is not None}})


def ablate(task_name: str, trials: int, settings: list[str] | None = None, env=None) -> list[dict]:
    """Rolls out ManiSkill's OBB grasp of ``task_name`` ``trials`` times per setting."""
    from . import tasks
    from .episode import pose_from_record
    from .obb import maniskill_obb_grasp
    from .worker import NullChannel, Runner, make_env

    import sapien

    from .obb import OBB_TASKS, NoObbGrasp
    from .solution import SOLUTIONS

    task = tasks.get(task_name)
    use_solution = task.name not in OBB_TASKS and task.name in SOLUTIONS
    if task.name not in OBB_TASKS and not use_solution:
        raise NoObbGrasp(f"task `{task.name}` has neither a ManiSkill OBB grasp nor a ManiSkill solution")
    env = env or make_env(task.env_id)
    if use_solution:
        object_from_grasp, width = sapien.Pose(), 0.08
    else:
        grasp = maniskill_obb_grasp(env, task.name, 0)
        object_from_grasp, width = pose_from_record(grasp["object_from_tcp"]), grasp["width"]
    runner = Runner(NullChannel())
    runner.envs[task.env_id] = (env, None)
    out = []
    names = settings or list(SETTINGS)
    if use_solution:
        # The solution has no corrections of ours to switch off.
        names = [n for n in names if "max_corrections" not in SETTINGS[n]]
    for name in names:
        cfg = _config({**SETTINGS[name], "maniskill_solution": use_solution})
        recs = [runner.run_episode(task, cfg, 0, t, 1000 + t, object_from_grasp, width) for t in range(trials)]
        ok = [r for r in recs if r["status"] == "ok"]
        drift = [r["xi"]["max_slip_rad"] for r in ok]
        phases: dict[str, int] = {}
        for r in ok:
            phases[r["xi"]["last_phase"]] = phases.get(r["xi"]["last_phase"], 0) + 1
        out.append(
            {
                "setting": name,
                "subject": subject(task.name, use_solution),
                "trials": trials,
                "errors": len(recs) - len(ok),
                "successes": sum(bool(r["success_at_end"]) for r in ok),
                "slips": sum(bool(r["xi"]["slipped"]) for r in ok),
                "mean_max_slip_rad": sum(drift) / len(drift) if drift else None,
                "max_slip_rad": max(drift) if drift else None,
                "last_phases": phases,
            }
        )
    return out


def subject(task_name: str, use_solution: bool) -> str:
    """What was rolled out, in words."""
    return "ManiSkill's solution, its own code" if use_solution else "ManiSkill's OBB grasp, gtpfa's planner"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m gtpfa_sapien.perturb_ablation", description=__doc__.split("\n\n")[0])
    ap.add_argument("task", help="a task with a ManiSkill OBB grasp (pull-cube-tool, lift-peg-upright, ...) or solution (push-cube, pull-cube)")
    ap.add_argument("--trials", type=int, default=8, help="trials per setting (default 8)")
    ap.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    a = ap.parse_args(argv)
    if a.trials < 1:
        ap.error("--trials: need at least 1")
    import os

    # The table or JSON goes to the original stdout; everything the libraries print (the motion
    # planner's "screw plan failed", C++ warnings) to stderr meanwhile, so that `--json` stays
    # JSON. Restored afterwards (main may run inside another program, a test).
    sys.stdout.flush()
    saved = os.dup(1)
    os.dup2(2, 1)
    sys.stdout = sys.stderr
    try:
        with os.fdopen(os.dup(saved), "w") as out:
            return _report(a, out)
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)
        sys.stdout = sys.__stdout__


def _report(a, out) -> int:
    from .obb import NoObbGrasp

    try:
        rows = ablate(a.task, a.trials)
    except (NoObbGrasp, KeyError) as e:
        print(f"perturb_ablation: {e}", file=sys.stderr)
        return 2
    if a.json:
        out.write(json.dumps({"task": a.task, "rows": rows}) + "\n")
        return 0
    out.write(f"{a.task}: {rows[0]['subject'] if rows else ''}, {a.trials} trials per setting (seeds 1000..)\n")
    out.write("| setting | success | slips | mean / max in-hand drift (rad) | ended in |\n|---|---:|---:|---:|---|\n")
    for r in rows:
        drift = "—" if r["max_slip_rad"] is None else f"{r['mean_max_slip_rad']:.3f} / {r['max_slip_rad']:.3f}"
        phases = ", ".join(f"{k} {v}" for k, v in sorted(r["last_phases"].items()))
        out.write(f"| {r['setting']} | {r['successes']}/{r['trials']} | {r['slips']} | {drift} | {phases} |\n")
    return 0

if __name__ == "__main__":
    sys.exit(main())
