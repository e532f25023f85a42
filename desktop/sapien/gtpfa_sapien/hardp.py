"""Hard-P start resampling for a downstream trainer (paper Sec. 4.4, Appendix A.4).

``gtpfa attribute RECORDS --out DIR`` writes ``DIR/routing.json`` (format ``gtpfa.routing``):
the hard-P grasp conditions, the start pool with ``μ_full``, ``μ_ρ`` and ``ω_ρ = μ_ρ/μ_full``,
and per-sample ``w_P`` weights. Grasp conditions are named by ``grasp_index`` only, so the
grasps themselves come from the records file the routing was made from.

**What a start is.** A start is a grasp condition ``g`` of the pool
(``start_distribution.pool``) together with a scene seed ``s``. Its initial state is what a
rollout trial of ``g`` with seed ``s`` starts from (:func:`gtpfa_sapien.worker.begin_episode`):
``env.reset(seed=s)`` (scene rebuilt, :func:`gtpfa_sapien.worker.reset`), the target's initial pose perturbed with draws from
``numpy.random.default_rng(s)``, and — since in grasp-then-plan the downstream policy begins
after the grasp — ``g``'s grasp phase executed by our motion planner (reach, approach, close),
so the policy's first observation is the grasped state. With ``execute_grasp=False`` the wrapper
stops before the grasp phase and only reports ``g``.

**Sampling** (:class:`HardPResetWrapper`, one seeded ``numpy`` generator, three draws per
reset): with probability ``ρ`` a hard-P start (``g`` uniform over the hard-P set), otherwise a
normal start (``g`` uniform over the whole pool). That is ``μ_ρ = (1−ρ)·μ_full + ρ·μ_hardP``;
a normal draw may land on a hard-P condition too. The scene seed is a fresh draw, or with
``replay_seeds=True`` one of the seeds recorded for ``g`` (the initial states that were
diagnosed). Either way the seed's distribution given ``g`` is the same in both branches, so the
weights below are exact. With ``evaluation=True`` (or no hard-P condition) ``ρ = 0``: every
start is normal and every weight 1.

Each reset's ``info`` carries ``hardp`` (whether the hard-P branch was taken), ``grasp_index``,
``hard_condition`` (whether ``g`` is in the hard-P set), ``scene_seed``, ``rho`` (effective),
``mu_full`` and ``mu_rho`` of ``g``, ``importance_weight = μ_full(g)/μ_ρ(g)`` (multiply a
sample's loss or return by it to estimate under ``μ_full`` from ``μ_ρ`` draws), ``omega =
μ_ρ(g)/μ_full(g)`` (the paper's ``ω_ρ``, routing.json's ``weight``), and after a grasp phase
``grasp_status`` (``held``, ``not_grasped``, ``planner_failed`` or ``step_budget``; the start
is returned either way, the trainer decides what to do with a failed grasp) and ``x_g``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import gymnasium as gym


class RoutingError(ValueError):
    """A routing.json or records file that cannot be used; the message names file and field."""


def _err(path, fld, msg):
    return RoutingError(f"{path}: `{fld}`: {msg}")


def _int(path, fld, v, lo=0):
    if isinstance(v, bool) or not isinstance(v, int) or v < lo:
        raise _err(path, fld, f"expected an integer ≥ {lo}, got {v!r}")
    return v


def _num(path, fld, v, lo=-math.inf, hi=math.inf):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not lo <= v <= hi:
        raise _err(path, fld, f"expected a finite number in [{lo}, {hi}], got {v!r}")
    return float(v)


def _list(path, fld, v, n=None):
    if not isinstance(v, list):
        raise _err(path, fld, f"expected a list, got {type(v).__name__}")
    if n is not None and len(v) != n:
        raise _err(path, fld, f"has {len(v)} entries, expected {n}")
    return v


def _get(path, obj, key, prefix=""):
    if not isinstance(obj, dict):
        raise _err(path, prefix.rstrip(".") or "(top level)", f"expected an object, got {type(obj).__name__}")
    if key not in obj:
        raise _err(path, prefix + key, "missing")
    return obj[key]


def mu_rho(pool_size: int, n_hard: int, rho: float, is_hard: bool) -> float:
    """``μ_ρ(g) = (1−ρ)/N + ρ/H·[g hard]`` (``ρ`` taken as 0 when ``H = 0``)."""
    r = rho if n_hard > 0 else 0.0
    return (1.0 - r) / pool_size + (r / n_hard if is_hard else 0.0)


@dataclass
class HardPStarts:
    """The starts of one routing.json, with the grasps of its conditions from the records."""

    path: str
    task: str
    env_id: str
    pool: list[int]
    hard: list[int]  # highest p̄_P first, as in the file
    rho: float  # the file's ρ
    grasps: dict[int, dict]  # grasp_index → {"object_from_grasp": {"p", "q"}, "width", "depth"}
    seeds: dict[int, list[int]]  # grasp_index → recorded trial seeds (sorted, unique)
    samples: list[dict] = field(default_factory=list)  # {"record", "grasp_index", "trial", "w_g", "w_p"}

    @property
    def hard_set(self) -> set[int]:
        return set(self.hard)

    def mu_full(self, g: int) -> float:
        return 1.0 / len(self.pool)

    def mu_rho(self, g: int, rho: float) -> float:
        return mu_rho(len(self.pool), len(self.hard), rho, g in self.hard_set)

    def w_p(self) -> dict[tuple[int, int], float]:
        """``w_P`` per ``(grasp_index, trial)`` of the diagnosed samples."""
        return {(s["grasp_index"], s["trial"]): s["w_p"] for s in self.samples}

    @classmethod
    def load(cls, routing_path, records_path, task: str | None = None) -> "HardPStarts":
        """Reads and checks ``routing_path`` (a ``gtpfa.routing`` file) and takes the grasp and
        the recorded seeds of each pool condition from ``records_path`` (the JSON Lines records
        it was made from). ``task`` picks one task of a multi-task records file (grasp indices
        are per task). Raises :class:`RoutingError` naming the file and field."""
        rp, qp = str(routing_path), str(records_path)
        try:
            with open(rp, encoding="utf-8") as f:
                doc = json.load(f)
        except OSError as e:
            raise RoutingError(f"{rp}: cannot read: {e.strerror or e}") from None
        except json.JSONDecodeError as e:
            raise RoutingError(f"{rp}: not JSON: {e}") from None
        fmt = _get(rp, doc, "format")
        if fmt != "gtpfa.routing":
            raise _err(rp, "format", f"is {fmt!r}, expected 'gtpfa.routing'")
        sd = _get(rp, doc, "start_distribution")
        pre = "start_distribution."
        pool = [_int(rp, f"{pre}pool[{i}]", g) for i, g in enumerate(_list(rp, pre + "pool", _get(rp, sd, "pool", pre)))]
        if not pool:
            raise _err(rp, pre + "pool", "is empty")
        if len(set(pool)) != len(pool):
            raise _err(rp, pre + "pool", "has repeated grasp indices")
        n = len(pool)
        rho = _num(rp, pre + "rho", _get(rp, sd, "rho", pre), 0.0, 1.0)
        hard_flags = _list(rp, pre + "hard", _get(rp, sd, "hard", pre), n)
        for i, b in enumerate(hard_flags):
            if not isinstance(b, bool):
                raise _err(rp, f"{pre}hard[{i}]", f"expected true or false, got {b!r}")
        cols = {}
        for key in ("mu_full", "mu", "weight"):
            v = _list(rp, pre + key, _get(rp, sd, key, pre), n)
            cols[key] = [_num(rp, f"{pre}{key}[{i}]", x, 0.0) for i, x in enumerate(v)]
        hard = []
        for i, h in enumerate(_list(rp, "hard_p", _get(rp, doc, "hard_p"))):
            g = _int(rp, f"hard_p[{i}].grasp_index", _get(rp, h, "grasp_index", f"hard_p[{i}]."))
            if g not in pool:
                raise _err(rp, f"hard_p[{i}].grasp_index", f"{g} is not in start_distribution.pool")
            hard.append(g)
        if len(set(hard)) != len(hard):
            raise _err(rp, "hard_p", "lists a grasp condition twice")
        flagged = {g for g, b in zip(pool, hard_flags) if b}
        if flagged != set(hard):
            raise _err(rp, pre + "hard", f"marks {sorted(flagged)} hard, but hard_p lists {sorted(hard)}")
        # The file's distribution must be the formula's (the wrapper recomputes it for its ρ).
        for i, g in enumerate(pool):
            want_mu = mu_rho(n, len(hard), rho, hard_flags[i])
            for key, want in (("mu_full", 1.0 / n), ("mu", want_mu), ("weight", want_mu * n)):
                if abs(cols[key][i] - want) > 1e-6 * max(1.0, want):
                    raise _err(rp, f"{pre}{key}[{i}]", f"is {cols[key][i]}, but ρ = {rho} over {n} conditions ({len(hard)} hard) gives {want}")
        samples = []
        for i, s in enumerate(_list(rp, "samples", _get(rp, doc, "samples"))):
            p = f"samples[{i}]."
            samples.append(
                {
                    "record": _int(rp, p + "record", _get(rp, s, "record", p)),
                    "grasp_index": _int(rp, p + "grasp_index", _get(rp, s, "grasp_index", p)),
                    "trial": _int(rp, p + "trial", _get(rp, s, "trial", p)),
                    "w_g": _num(rp, p + "w_g", _get(rp, s, "w_g", p), 0.0, 1.0 + 1e-5),
                    "w_p": _num(rp, p + "w_p", _get(rp, s, "w_p", p), 0.0, 1.0 + 1e-5),
                }
            )
        grasps, seeds, tasks = cls._read_records(qp, set(pool), task)
        missing = [g for g in pool if g not in grasps]
        if missing:
            raise RoutingError(f"{qp}: no record with a grasp for condition(s) {missing[:10]} of {rp}'s start pool")
        if len(tasks) != 1:
            raise RoutingError(f"{qp}: the pool's conditions come from several tasks {sorted(tasks)}; pass task=")
        task_name, env_id = next(iter(tasks.items()))
        return cls(rp, task_name, env_id, pool, hard, rho, grasps, seeds, samples)

    @staticmethod
    def _read_records(qp, pool, task):
        grasps, seeds, tasks = {}, {}, {}
        try:
            f = open(qp, encoding="utf-8")
        except OSError as e:
            raise RoutingError(f"{qp}: cannot read: {e.strerror or e}") from None
        with f:
            for line_no, line in enumerate(f, 1):
                if not line.strip():
                    continue
                try:
                    r = json.loads(line)
                except json.JSONDecodeError as e:
                    raise RoutingError(f"{qp}: line {line_no}: not JSON: {e}") from None
                if not isinstance(r, dict):
                    raise RoutingError(f"{qp}: line {line_no}: expected a record object")
                where = f"line {line_no}"
                name = _get(qp, r, "task", f"{where}: ")
                if task is not None and name != task:
                    continue
                g = _int(qp, f"{where}: grasp_index", _get(qp, r, "grasp_index", f"{where}: "))
                if g not in pool:
                    continue
                tasks[name] = _get(qp, r, "env_id", f"{where}: ")
                seeds.setdefault(g, set()).add(_int(qp, f"{where}: seed", _get(qp, r, "seed", f"{where}: ")))
                gr = r.get("grasp")
                if gr is not None:
                    pose = _get(qp, gr, "object_from_grasp", f"{where}: grasp.")
                    p = _list(qp, f"{where}: grasp.object_from_grasp.p", _get(qp, pose, "p", f"{where}: grasp.object_from_grasp."), 3)
                    q = _list(qp, f"{where}: grasp.object_from_grasp.q", _get(qp, pose, "q", f"{where}: grasp.object_from_grasp."), 4)
                    p = [_num(qp, f"{where}: grasp.object_from_grasp.p", v) for v in p]
                    q = [_num(qp, f"{where}: grasp.object_from_grasp.q", v) for v in q]
                    if math.sqrt(sum(v * v for v in q)) < 1e-9:
                        raise _err(qp, f"{where}: grasp.object_from_grasp.q", "is a zero quaternion")
                    width = _num(qp, f"{where}: grasp.width", gr.get("width", 0.08), 0.0)
                    cond = {"object_from_grasp": {"p": p, "q": q}, "width": width, "depth": gr.get("depth")}
                    if g in grasps and grasps[g][1] != cond:
                        raise _err(qp, f"{where}: grasp", f"differs from line {grasps[g][0]}'s grasp of condition {g}")
                    grasps.setdefault(g, (line_no, cond))
        grasps = {g: c for g, (_, c) in grasps.items()}
        return grasps, {g: sorted(v) for g, v in seeds.items()}, tasks


class HardPResetWrapper(gym.Wrapper):
    """Resets from hard-P starts with probability ``ρ`` (see the module docs).

    ``env``: a ManiSkill env of the starts' task, as :func:`gtpfa_sapien.worker.make_env` builds
    it (``control_mode="pd_joint_pos"``, which the motion planner drives; ``physx_cpu``).
    ``rho``: default the file's ρ. ``seed``: the generator's seed; ``reset(seed=s)`` re-seeds
    it with ``s``, so the same seed gives the same sequence of starts. ``config``: a dict of
    :class:`gtpfa_sapien.episode.Config` fields (perturbations, action noise); the others are
    the rollouts' defaults (:func:`gtpfa_sapien.episode.driver_defaults`).
    """

    def __init__(
        self,
        env,
        starts: HardPStarts,
        rho: float | None = None,
        seed: int = 0,
        evaluation: bool = False,
        execute_grasp: bool = True,
        replay_seeds: bool = False,
        config: dict | None = None,
    ):
        super().__init__(env)
        from . import tasks
        from .episode import Config, driver_defaults

        rho = starts.rho if rho is None else rho
        if isinstance(rho, bool) or not isinstance(rho, (int, float)) or not 0.0 <= rho <= 1.0:
            raise ValueError(f"HardPResetWrapper: rho must be in [0, 1], got {rho!r}")
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ValueError(f"HardPResetWrapper: seed must be a non-negative integer, got {seed!r}")
        u = env.unwrapped
        env_id = getattr(env.spec, "id", None) or getattr(getattr(u, "spec", None), "id", None)
        if env_id is not None and env_id != starts.env_id:
            raise ValueError(f"HardPResetWrapper: env is {env_id}, but {starts.path} is for {starts.env_id} ({starts.task})")
        if execute_grasp and getattr(u, "control_mode", "pd_joint_pos") != "pd_joint_pos":
            raise ValueError(f"HardPResetWrapper: the grasp phase needs control_mode='pd_joint_pos', env has {u.control_mode!r}")
        self.starts = starts
        self.task = tasks.get(starts.task)
        self.cfg = Config.from_dict({**driver_defaults(), **(config or {})})
        self.evaluation = bool(evaluation)
        self.execute_grasp = bool(execute_grasp)
        self.replay_seeds = bool(replay_seeds)
        self.rho = 0.0 if self.evaluation or not starts.hard else float(rho)
        self._seed(seed)

    def _seed(self, seed):
        import numpy as np

        self.rng = np.random.default_rng(seed)

    def draw(self):
        """The next start ``(hardp, grasp_index, scene_seed)``: three draws from the generator."""
        s = self.starts
        u, k, x = self.rng.random(), self.rng.random(), int(self.rng.integers(0, 2**31 - 1))
        hardp = u < self.rho
        cands = s.hard if hardp else s.pool
        g = cands[min(int(k * len(cands)), len(cands) - 1)]
        if self.replay_seeds and s.seeds.get(g):
            seed = s.seeds[g][x % len(s.seeds[g])]
        else:
            seed = x
        return hardp, g, seed

    def reset(self, *, seed=None, options=None):
        from .episode import Abort, PlannerFailed, StepBudget, pose_from_record
        from .worker import begin_episode

        if seed is not None:
            self._seed(seed)
        hardp, g, scene_seed = self.draw()
        s = self.starts
        grasp = s.grasps[g]
        u, mon, skills, world_from_grasp, (dxy, dyaw, dp, dr) = begin_episode(
            self.env, self.task, self.cfg, scene_seed, pose_from_record(grasp["object_from_grasp"]), lambda *a: None
        )
        mon.grasp_index = g
        extra = {
            "hardp": bool(hardp),
            "grasp_index": g,
            "hard_condition": g in s.hard_set,
            "scene_seed": scene_seed,
            "rho": self.rho,
            "mu_full": s.mu_full(g),
            "mu_rho": s.mu_rho(g, self.rho),
            "object_dxy": [float(v) for v in dxy],
            "object_dyaw": float(dyaw),
        }
        extra["importance_weight"] = extra["mu_full"] / extra["mu_rho"]
        extra["omega"] = extra["mu_rho"] / extra["mu_full"]
        if self.execute_grasp:
            status = "held"
            try:
                skills.execute_grasp(world_from_grasp, grasp["width"])
            except PlannerFailed:
                status = "planner_failed"
            except Abort as e:
                status = str(e)
            except StepBudget:
                status = "step_budget"
            extra["grasp_status"] = status
            extra["x_g"] = skills.x_g
            extra["grasp_steps"] = mon.steps
        obs = u.get_obs()
        info = u.get_info()
        info = dict(info) if isinstance(info, dict) else {}
        info.update(extra)
        return obs, info
