"""ManiSkill's own motion-planning solution loop, for the overhead comparison in
``scripts/bench-rollout.sh``.

``python -m gtpfa_sapien.bench_maniskill ENV_ID SEED...`` runs ManiSkill's solution for each seed
in one process (same env settings as the worker: physx_cpu, state observations,
pd_joint_pos) and prints one JSON line: episodes, successes, wall seconds (process start to end,
imports included, like a ``gtpfa rollout`` run).
"""

import json
import sys
import time

T0 = time.monotonic()


def main() -> int:
    env_id, seeds = sys.argv[1], [int(s) for s in sys.argv[2:]]
    import gymnasium as gym
    import mani_skill.envs  # noqa: F401
    from mani_skill.examples.motionplanning.panda import solutions as S

    solve = {
        "PickCube-v1": S.solvePickCube,
        "StackCube-v1": S.solveStackCube,
        "PullCubeTool-v1": S.solvePullCubeTool,
        "LiftPegUpright-v1": S.solveLiftPegUpright,
        "PlaceSphere-v1": S.solvePlaceSphere,
        "PushCube-v1": S.solvePushCube,
        "PullCube-v1": S.solvePullCube,
    }[env_id]
    env = gym.make(env_id, obs_mode="state", control_mode="pd_joint_pos", sim_backend="physx_cpu", render_mode=None)
    ok = 0
    t_loop = time.monotonic()
    for seed in seeds:
        res = solve(env, seed=seed, debug=False, vis=False)
        if not isinstance(res, int):
            info = res[-1]
            ok += int(bool(info["success"].reshape(-1)[0]))
    end = time.monotonic()
    env.close()
    sys.__stdout__.write(json.dumps({"env_id": env_id, "episodes": len(seeds), "successes": ok, "wall_s": end - T0, "loop_s": end - t_loop}) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
