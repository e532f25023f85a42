"""One grasp-conditioned episode: environment, monitor (ξ, x_g), shared motion skills.

The downstream planners in :mod:`gtpfa_sapien.tasks` see only a :class:`Skills` object: they
execute the given grasp, then say where the *object* (or tool) must go; :meth:`Skills.move_object`
maps that through the grasp realised after closing (``tcp_from_object``) to a TCP goal. Nothing
in a planner assumes a particular grasp, so a grasp changes the outcome only through physics and
reachability.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from dataclasses import dataclass, fields
from pathlib import Path

import gymnasium as gym
import numpy as np
import sapien
from transforms3d import euler, quaternions

DEBUG = bool(os.environ.get("GTPFA_DEBUG"))

#: Gripper links whose contacts count as "the gripper touched something".
GRIPPER_LINKS = (
    "panda_hand",
    "panda_leftfinger",
    "panda_rightfinger",
    "panda_leftfinger_pad",
    "panda_rightfinger_pad",
)
FINGER_LINKS = ("panda_leftfinger", "panda_rightfinger", "panda_leftfinger_pad", "panda_rightfinger_pad")


#: The driver's defaults, what ``gtpfa rollout`` / ``gtpfa loop`` send when no option changes
#: them. The Rust driver compiles this file in (``desktop/src/rollout/settings.rs``); the worker
#: itself uses only what a request sends.
DEFAULTS_FILE = Path(__file__).with_name("defaults.json")


def driver_defaults() -> dict:
    """Every :class:`Config` field at the driver's default (:data:`DEFAULTS_FILE`): the start
    for running episodes without the driver (tests, hard-P starts, the perturbation ablation)."""
    with open(DEFAULTS_FILE, encoding="utf-8") as f:
        return json.load(f)


@dataclass
class Config:
    """Per-request settings. Every field comes with the request (the driver sends them all);
    there are no defaults here: see :func:`driver_defaults`."""

    object_xy_sigma: float  # m, target object's initial position in the table plane
    object_yaw_sigma: float  # rad
    grasp_pos_sigma: float  # m, grasp centre, grasp frame
    grasp_rot_sigma: float  # rad, grasp frame
    action_noise: float  # rad, std of noise on each arm joint target
    slip_translation: float  # m, in-hand drift that counts as a slip
    slip_rotation: float  # rad
    drop_steps: int  # consecutive not-held steps (between closing and release) that count as a drop
    settle_steps: int  # steps holding still at the end (success needs a static robot/object)
    max_steps: int  # hard cap on control steps per episode
    use_rrt: bool  # fall back to RRTConnect when screw motion fails
    max_path_steps: int  # a longer planned path counts as no plan
    heartbeat_s: float  # s between heartbeats while an episode runs
    # Fault injection for the driver's recovery tests: at step 5 of trial `fault_trial` the
    # process exits hard (`crash`) or stops responding (`hang`). -1 = off.
    fault_trial: int
    fault_kind: str
    trajectory_hz: float  # Hz of the trajectory sent before each record (gtpfa_sapien.trajectory); 0 = none
    # A learned post-grasp policy (gtpfa_sapien.policy): the path of its JSON file, run instead
    # of the task's scripted planner; "" = the scripted planner.
    policy: str
    # A folder for the scripted planner's post-grasp expert demonstrations, one .npz per trial
    # (DemoRecorder); "" = none. Nothing is recorded while a policy runs.
    demo_out: str
    # Closed-loop correction of the scripted planners (Skills.place_object): at most this many
    # re-plans per episode after the held object missed a waypoint; 0 = plan once, never look again.
    max_corrections: int
    correction_tol_m: float  # m, a waypoint missed by more than this is corrected
    correction_tol_rad: float  # rad (where the object's orientation matters)
    # Run the task's ManiSkill motion-planning solution through its own code instead of the
    # grasp and our planner (gtpfa_sapien.solution): the reference on the same seeds and noise.
    maniskill_solution: bool

    @classmethod
    def from_dict(cls, d: dict | None) -> "Config":
        """The config of a request: ``d`` must have every field (and no other)."""
        if d is None:
            raise ValueError("the request has no `config` (the driver sends every Config field)")
        names = [f.name for f in fields(cls)]
        for k in d:
            if k not in names:
                raise ValueError(f"unknown config field `{k}`")
        missing = [k for k in names if k not in d]
        if missing:
            raise ValueError(
                "missing config field(s) " + ", ".join(f"`{k}`" for k in missing)
                + " (the driver sends every field; without it, start from episode.driver_defaults())"
            )
        return cls(**{f.name: _CAST[f.type](d[f.name]) for f in fields(cls)})


#: How a request's value is made the field's type (the annotations are strings here).
_CAST = {"float": float, "int": int, "bool": bool, "str": str}


class PlannerFailed(Exception):
    """The motion planner found no path for a phase."""

    def __init__(self, phase: str, status: str = ""):
        super().__init__(f"no plan for phase `{phase}` {status}".strip())
        self.phase = phase


class Abort(Exception):
    """The downstream planner stops early (e.g. the object is not held after closing)."""

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


class StepBudget(Exception):
    """The episode hit ``max_steps``."""


def pose_angle(a: sapien.Pose, b: sapien.Pose) -> float:
    """Rotation angle between two poses, radians."""
    w = abs(float(np.dot(a.q, b.q)))
    return 2.0 * math.acos(min(1.0, w))


def yaw_of(q) -> float:
    """Rotation about world z of a quaternion (wxyz), assuming it is mostly a yaw."""
    return float(euler.quat2euler(q, "sxyz")[2])


def rot_z(angle: float) -> np.ndarray:
    return quaternions.axangle2quat([0, 0, 1], angle)


def align_quat(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Smallest rotation (wxyz) taking unit vector ``a`` to unit vector ``b``."""
    a = a / np.linalg.norm(a)
    b = b / np.linalg.norm(b)
    axis = np.cross(a, b)
    s = np.linalg.norm(axis)
    c = float(np.dot(a, b))
    if s < 1e-9:
        if c > 0:
            return np.array([1.0, 0, 0, 0])
        perp = np.cross(a, [1.0, 0, 0])
        if np.linalg.norm(perp) < 1e-6:
            perp = np.cross(a, [0, 1.0, 0])
        return quaternions.axangle2quat(perp / np.linalg.norm(perp), math.pi)
    return quaternions.axangle2quat(axis / s, math.atan2(s, c))


class Monitor(gym.Wrapper):
    """Steps the env for the motion planner and watches every step.

    Adds action noise to the arm joint targets, tracks success (ManiSkill's ``success_once`` /
    ``success_at_end``), whether the target is held, in-hand drift, drops, gripper contacts, and
    emits heartbeats.
    """

    def __init__(self, env, task, cfg: Config, rng: np.random.Generator, heartbeat):
        super().__init__(env)
        self.task = task
        self.cfg = cfg
        self.rng = rng
        self.heartbeat = heartbeat
        u = env.unwrapped
        self.u = u
        self.target = task.target(u)
        self.target_name = self.target._objs[0].name
        links = u.agent.robot.links_map
        self.gripper_names = {links[n]._objs[0].entity.name: n for n in GRIPPER_LINKS if n in links}
        self.table_names = {a._objs[0].name for k, a in u.scene.actors.items() if k in ("table-workspace", "ground")}
        self.other_names = {
            a._objs[0].name: k
            for k, a in u.scene.actors.items()
            if k not in ("table-workspace", "ground") and a._objs[0].name != self.target_name
        }
        # Watchers of the episode (trajectory recorder, live view): ``start(mon, world_from_grasp)``
        # before the first step, ``step(mon)`` after each, ``finish(mon, xi)`` at the end.
        self.hooks: list = []
        # Records each step's input and clean action while the scripted planner runs (demo_out).
        self.demo: DemoRecorder | None = None
        self.reset_state()

    def reset_state(self):
        self.steps = 0
        self.last_obs = None  # what the latest env.step observed: the policy input's start
        self.success_once = False
        self.success_now = False
        self.phase = "start"
        self.carrying = False  # between closing and the planned release
        self.lifted = False  # the object has been moved since closing
        self.ref_tcp_from_obj: sapien.Pose | None = None
        self.grasped = False
        self.grasp_step = None
        self.holding_steps = 0
        self.not_held_run = 0
        self.dropped = False
        self.drop_step = None
        self.slipped = False
        self.slip_step = None
        self.max_slip_m = 0.0
        self.max_slip_rad = 0.0
        self.table_steps = 0
        self.other_steps = 0
        self.others: set[str] = set()
        self.gripper_touched_task_object = False
        self.last_beat = time.monotonic()
        self.grasp_index = None
        self.trial = None

    # -- measurements --------------------------------------------------------------------
    def is_held(self) -> bool:
        return bool(self.u.agent.is_grasping(self.target)[0])

    def tcp(self) -> sapien.Pose:
        return self.u.agent.tcp.pose.sp

    def obj(self) -> sapien.Pose:
        return self.target.pose.sp

    def tcp_from_obj(self) -> sapien.Pose:
        return self.tcp().inv() * self.obj()

    def finger_opening(self) -> float:
        q = self.u.agent.robot.get_qpos()[0].cpu().numpy()
        return float(q[-1] + q[-2])

    def contacts(self):
        return self.u.scene.px.get_contacts()

    def contact_features(self, max_per_link: int = 2) -> list[dict]:
        """Finger/hand–target contacts now, in the object frame."""
        obj_from_world = self.obj().inv()
        rot = obj_from_world.to_transformation_matrix()[:3, :3]
        dt = self.u.sim_timestep
        per_link: dict[str, list] = {}
        for c in self.contacts():
            n0, n1 = c.bodies[0].entity.name, c.bodies[1].entity.name
            if n0 in self.gripper_names and n1 == self.target_name:
                link, sign = self.gripper_names[n0], 1.0
            elif n1 in self.gripper_names and n0 == self.target_name:
                link, sign = self.gripper_names[n1], -1.0
            else:
                continue
            for p in c.points:
                f = float(np.linalg.norm(p.impulse)) / dt
                if f <= 1e-6 and p.separation > 1e-3:
                    continue
                # PhysX's normal points from body 1 to body 0; we report gripper -> object.
                normal = -sign * np.asarray(p.normal, dtype=float)
                per_link.setdefault(link, []).append(
                    {
                        "link": link,
                        "point_object": [float(v) for v in (obj_from_world * sapien.Pose(p.position)).p],
                        "normal_object": [float(v) for v in rot @ normal],
                        "force": f,
                        "part": None,
                    }
                )
        out = []
        for link in sorted(per_link):
            out += sorted(per_link[link], key=lambda d: -d["force"])[:max_per_link]
        return out

    # -- the step -------------------------------------------------------------------------
    def step(self, action):
        if self.steps >= self.cfg.max_steps:
            raise StepBudget()
        action = np.array(action, dtype=np.float32, copy=True)
        if self.demo is not None:
            self.demo.record(self, action)
        if self.cfg.action_noise > 0:
            # On every arm dimension (the last one is the gripper): seven joint targets, or the
            # six of an end-effector delta pose while a learned policy acts.
            flat = action.reshape(-1)
            flat[:-1] += self.rng.normal(0.0, self.cfg.action_noise, flat.size - 1).astype(np.float32)
        obs, rew, term, trunc, info = self.env.step(action)
        self.steps += 1
        self.last_obs = obs
        if self.trial == self.cfg.fault_trial and self.steps == 5:
            if self.cfg.fault_kind == "hang":
                time.sleep(3600)
            os._exit(70)
        self.observe(info)
        for h in self.hooks:
            h.step(self)
        now = time.monotonic()
        if now - self.last_beat >= self.cfg.heartbeat_s:
            self.last_beat = now
            self.heartbeat(self.grasp_index, self.trial, self.steps, self.phase)
        return obs, rew, term, trunc, info

    def observe(self, info):
        s = bool(np.asarray(info["success"]).reshape(-1)[0])
        self.success_now = s
        self.success_once |= s
        held = self.is_held()
        if held:
            self.holding_steps += 1
            if not self.grasped:
                self.grasped = True
                self.grasp_step = self.steps
        if self.carrying:
            if held:
                self.not_held_run = 0
                if self.ref_tcp_from_obj is not None:
                    now = self.tcp_from_obj()
                    dm = float(np.linalg.norm(now.p - self.ref_tcp_from_obj.p))
                    dr = pose_angle(now, self.ref_tcp_from_obj) if self.task.rotation_matters else 0.0
                    self.max_slip_m = max(self.max_slip_m, dm)
                    self.max_slip_rad = max(self.max_slip_rad, dr)
                    if not self.slipped and (dm > self.cfg.slip_translation or dr > self.cfg.slip_rotation):
                        self.slipped = True
                        self.slip_step = self.steps
            elif self.lifted and self.grasped:
                self.not_held_run += 1
                if self.not_held_run >= self.cfg.drop_steps and not self.dropped:
                    self.dropped = True
                    self.drop_step = self.steps - self.not_held_run + 1
        table = other = False
        for c in self.contacts():
            n0, n1 = c.bodies[0].entity.name, c.bodies[1].entity.name
            for a, b in ((n0, n1), (n1, n0)):
                if a not in self.gripper_names:
                    continue
                if not any(np.linalg.norm(p.impulse) > 0 for p in c.points):
                    continue
                if b in self.table_names:
                    table = True
                elif b in self.other_names:
                    other = True
                    self.others.add(self.other_names[b])
        self.table_steps += table
        self.other_steps += other
        if other and self.task.acts_on_other:
            self.gripper_touched_task_object = True


class DemoRecorder:
    """One trial's post-grasp expert demonstration: for every step the scripted planner makes
    (while it is :attr:`Monitor.demo`), the policy input before the step and the clean action
    (before action noise), in the layout of :mod:`gtpfa_sapien.policy`."""

    def __init__(self, object_from_grasp: sapien.Pose, tcp_from_object: sapien.Pose):
        self.object_from_grasp = object_from_grasp
        self.tcp_from_object = tcp_from_object
        self.inputs: list[np.ndarray] = []
        self.actions: list[np.ndarray] = []
        self.kin = None  # gtpfa_sapien.policy.Kinematics, made at the first step

    def record(self, mon: Monitor, action: np.ndarray):
        from .policy import Kinematics, action_of, features

        if self.kin is None:
            self.kin = Kinematics(mon.u)
        qpos = mon.u.agent.robot.get_qpos()[0].cpu().numpy()
        self.inputs.append(features(mon.last_obs, self.object_from_grasp, self.tcp_from_object, len(self.inputs)))
        self.actions.append(action_of(self.kin, qpos, action))

    def save(self, folder: str, grasp_index: int, trial: int, seed: int, success_once: bool, success_at_end: bool, planner_failed: bool):
        """Writes ``{folder}/g{grasp_index:05d}-t{trial:04d}.npz`` (made in a ``.tmp`` file beside
        it, then renamed, so a reader never sees half a file): ``inputs`` (T×F float32),
        ``actions`` (T×7 float32) and the trial's identity and outcome as int64 arrays of
        shape (1,)."""
        os.makedirs(folder, exist_ok=True)
        path = os.path.join(folder, f"g{grasp_index:05d}-t{trial:04d}.npz")
        tmp = f"{path}.{os.getpid()}.tmp"
        one = lambda v: np.array([int(v)], dtype=np.int64)  # noqa: E731
        arrays = {
            "inputs": np.stack(self.inputs).astype(np.float32),
            "actions": np.stack(self.actions).astype(np.float32),
            "grasp_index": one(grasp_index),
            "trial": one(trial),
            "seed": one(seed),
            "success_once": one(success_once),
            "success_at_end": one(success_at_end),
            "planner_failed": one(planner_failed),
        }
        try:
            with open(tmp, "wb") as f:  # a file object: np.savez appends no ".npz"
                np.savez(f, **arrays)
            os.replace(tmp, path)
        except BaseException:
            if os.path.exists(tmp):
                os.remove(tmp)
            raise


class Skills:
    """Motion skills for the downstream planners, on top of ManiSkill's mplib-based solver."""

    def __init__(self, mon: Monitor, solver, cfg: Config):
        self.mon = mon
        self.solver = solver
        self.cfg = cfg
        self.tcp_from_obj: sapien.Pose | None = None
        self.x_g: dict | None = None
        # Closed-loop corrections made (Skills.place_object): phase, the error that caused it.
        self.corrections: list[dict] = []
        self.correction_steps = 0  # control steps the corrective motions took
        self.obstacles: dict[str, np.ndarray] = {}  # name → surface points the planner avoids
        self.arm_target: np.ndarray | None = None  # the joint target the last path ended on
        self.tcp_target: sapien.Pose | None = None  # the TCP pose the last path was planned to

    @property
    def u(self):
        return self.mon.u

    def phase(self, name: str):
        self.mon.phase = name

    def move_tcp(self, pose: sapien.Pose, phase: str, screw_only: bool = False):
        """Moves the TCP to ``pose``: a screw motion; if there is none, or it is absurdly long
        (near a singularity), an RRTConnect path when allowed. Raises :class:`PlannerFailed`."""
        self.phase(phase)
        statuses = []
        plan = self._plan(self.solver.move_to_pose_with_screw, pose, statuses, "screw")
        if plan is None and self.cfg.use_rrt and not screw_only:
            plan = self._plan(self.solver.move_to_pose_with_RRTConnect, pose, statuses, "rrt")
        if DEBUG:
            print(f"[gtpfa] phase {phase}: {statuses}", file=sys.stderr)
        if plan is None:
            raise PlannerFailed(phase, "; ".join(statuses))
        self.solver.follow_path(plan)
        self.arm_target = np.asarray(plan["position"][-1], dtype=float)
        self.tcp_target = pose

    def reachable(self, tcp_goal: sapien.Pose) -> bool:
        """Whether inverse kinematics finds the arm a configuration for ``tcp_goal``."""
        base = self.u.agent.robot.pose.sp
        goal = base.inv() * tcp_goal
        qpos = self.u.agent.robot.get_qpos()[0].cpu().numpy()
        status, _ = self.solver.planner.IK(np.concatenate([goal.p, goal.q]), qpos)
        return status == "Success"

    def first_reachable_object_goal(self, goals: list[sapien.Pose]) -> sapien.Pose:
        """The first object goal whose TCP goal (through the realised grasp) has an IK
        solution; the first goal when none has (the planner then reports the failure)."""
        for g in goals:
            if self.reachable(self.tcp_for_object(g)):
                return g
        return goals[0]

    def _plan(self, method, pose, statuses, name):
        res = method(pose, dry_run=True)
        if isinstance(res, int):
            statuses.append(f"{name}: no plan")
            return None
        n = int(res["position"].shape[0])
        if n > self.cfg.max_path_steps:
            statuses.append(f"{name}: {n} steps > max_path_steps")
            return None
        statuses.append(f"{name}: {n} steps")
        return res

    def execute_grasp(self, world_from_grasp: sapien.Pose, width: float):
        """Approach along the grasp's +z, close, and record the realised grasp (x_g)."""
        self.solver.open_gripper(t=3)
        pre = world_from_grasp * sapien.Pose([0, 0, -0.06])
        self.move_tcp(pre, "reach")
        self.move_tcp(world_from_grasp, "approach")
        self.phase("grasp")
        self.solver.close_gripper(t=10)
        self.mon.carrying = True
        self.tcp_from_obj = self.mon.tcp_from_obj()
        self.mon.ref_tcp_from_obj = self.tcp_from_obj
        self.x_g = {
            "tcp_from_object": pose_record(self.tcp_from_obj),
            "finger_opening": self.mon.finger_opening(),
            "contacts": self.mon.contact_features(),
        }
        if not self.mon.is_held():
            raise Abort("not_grasped")
        self.mon.lifted = True

    def tcp_for_object(self, world_from_obj_goal: sapien.Pose) -> sapien.Pose:
        """TCP pose that puts the held object at ``world_from_obj_goal`` (realised grasp)."""
        return world_from_obj_goal * self.tcp_from_obj.inv()

    def reread(self):
        """Re-reads where the object sits in the hand (the state a state-based policy
        observes), so that the next motion is planned through the grasp as it is now, not as it
        was right after closing. Nothing changes while the object is not held, or with
        ``max_corrections`` 0 (the open-loop planner)."""
        if self.cfg.max_corrections > 0 and self.tcp_from_obj is not None and self.mon.is_held():
            now = self.mon.tcp_from_obj()
            if not self.mon.task.rotation_matters:
                # A sphere turns in the fingers without the task minding: where it sits counts,
                # not how it is turned (reading that would swing the hand round it).
                now = sapien.Pose(now.p, self.tcp_from_obj.q)
            self.tcp_from_obj = now

    def move_object(self, world_from_obj_goal: sapien.Pose, phase: str, screw_only: bool = False):
        """Moves the held object to ``world_from_obj_goal``, planned through the in-hand pose
        re-read now (:meth:`reread`)."""
        self.reread()
        self.move_tcp(self.tcp_for_object(world_from_obj_goal), phase, screw_only)

    def object_error(self, world_from_obj_goal: sapien.Pose) -> tuple[float, float]:
        """How far the object is from ``world_from_obj_goal``: metres, and radians where its
        orientation matters to the task (else 0)."""
        now = self.mon.obj()
        dm = float(np.linalg.norm(now.p - world_from_obj_goal.p))
        dr = pose_angle(now, world_from_obj_goal) if self.mon.task.rotation_matters else 0.0
        return dm, dr

    def place_object(self, world_from_obj_goal: sapien.Pose, phase: str, screw_only: bool = False):
        """:meth:`move_object`, then closed-loop correction: while the object misses the goal by
        more than ``correction_tol_m`` / ``correction_tol_rad`` (the in-hand pose drifted on the
        way, the arm sags under the load or lags), re-read the in-hand pose and move again,
        aiming past the goal by what was missed (the arm's steady-state error repeats), within
        the episode's ``max_corrections`` (each correction is one more planned motion, at most
        ``max_path_steps`` long; one without a path ends the correcting). Used for the
        waypoints before a contact (the hover above the place, the tool's pose behind the
        cube), where an error would carry into it."""
        goal = world_from_obj_goal
        self.move_object(goal, phase, screw_only)
        while len(self.corrections) < self.cfg.max_corrections and self.mon.is_held():
            self.settle_arm()
            dm, dr = self.object_error(goal)
            if dm <= self.cfg.correction_tol_m and dr <= self.cfg.correction_tol_rad:
                return
            # Where the arm ended against where it was sent: its steady-state error, which the
            # next motion repeats, so aim past the goal by it. The in-hand drift is the other
            # part of the miss, and re-reading the in-hand pose takes it out.
            lag = self.tcp_target * self.mon.tcp().inv()
            self.reread()
            aim = lag * self.tcp_for_object(goal)
            before = self.mon.steps
            try:
                self.move_tcp(aim, phase, screw_only)
            except PlannerFailed:
                return  # no corrective path: go on from where the object is
            finally:
                self.correction_steps += self.mon.steps - before
            # Counted once made (a correction with no path is no correction).
            self.corrections.append({"phase": phase, "error_m": dm, "error_rad": dr})

    def settle_arm(self, steps: int = 5):
        """A few steps on the last planned joint target, so that the arm's tracking lag at the
        end of a path is not mistaken for a missed waypoint."""
        if self.arm_target is None:
            return
        before = self.mon.steps
        for _ in range(steps):
            self.mon.step(np.hstack([self.arm_target, self.solver.gripper_state]))
        self.correction_steps += self.mon.steps - before

    def avoid(self, name: str, actor, world_from_obj: sapien.Pose | None = None, margin: float = 0.005):
        """Makes the motion planner keep the arm and hand out of ``actor``'s oriented bounding
        box (at its pose now, or at ``world_from_obj``: where it will be), grown by ``margin``:
        the object a tool acts on is the tool's to touch, not the hand's. The held object is
        not part of the planner's model, so the tool itself may go anywhere. Replaces what was
        avoided under ``name``."""
        from mani_skill.examples.motionplanning.base_motionplanner.utils import get_actor_obb

        obb = get_actor_obb(actor)
        pts = box_surface_points(np.asarray(obb.primitive.extents, dtype=float), np.asarray(obb.primitive.transform, dtype=float))
        if world_from_obj is not None:
            move = (world_from_obj * actor.pose.sp.inv()).to_transformation_matrix()
            pts = pts @ move[:3, :3].T + move[:3, 3]
        self.obstacles[name] = pts
        self._update_obstacles(margin)

    def forget(self, name: str):
        """Stops avoiding what :meth:`avoid` put under ``name``."""
        self.obstacles.pop(name, None)
        self._update_obstacles(0.005)

    def _update_obstacles(self, margin: float):
        s = self.solver
        if not self.obstacles:
            s.clear_collisions()  # the planner stops using its point cloud
            return
        s.all_collision_pts = np.vstack(list(self.obstacles.values()))
        s.use_point_cloud = True
        s.planner.update_point_cloud(s.all_collision_pts, radius=margin)

    def object_goal_shifted(self, dp, q=None) -> sapien.Pose:
        """Where the object would be if it moved by ``dp`` (world) from where the hand holds it
        now, with orientation ``q`` (default: unchanged). The in-hand pose is re-read first
        (:meth:`reread`)."""
        self.reread()
        now = self.mon.tcp() * self.tcp_from_obj
        return sapien.Pose(now.p + np.asarray(dp, dtype=float), now.q if q is None else q)

    def release(self, retreat: float = 0.08):
        self.phase("release")
        self.mon.carrying = False
        self.solver.open_gripper(t=8)
        # Best effort: back out along the approach, else straight up. The task is decided by
        # now; a retreat without a plan just leaves the hand where it is.
        tcp = self.mon.tcp()
        for goal in (tcp * sapien.Pose([0, 0, -retreat]), sapien.Pose(tcp.p + [0, 0, retreat], tcp.q)):
            try:
                self.move_tcp(goal, "retreat")
                return
            except PlannerFailed:
                continue

    def hold(self, n: int, phase: str = "settle"):
        """Keeps the current joint targets for ``n`` steps."""
        self.phase(phase)
        qpos = self.u.agent.robot.get_qpos()[0, :7].cpu().numpy()
        for _ in range(n):
            self.mon.step(np.hstack([qpos, self.solver.gripper_state]))


def box_surface_points(extents: np.ndarray, world_from_box: np.ndarray, spacing: float = 0.005) -> np.ndarray:
    """Points on the surface of a box (full ``extents``, centred at ``world_from_box``), on a
    grid no coarser than ``spacing`` on every face: a deterministic stand-in for the box in the
    motion planner's point-cloud collision model (ManiSkill's ``add_box_collision`` samples at
    random, with NumPy's global generator)."""
    h = np.asarray(extents, dtype=float) / 2.0
    faces = []
    for axis in range(3):
        a, b = [i for i in range(3) if i != axis]
        na, nb = (max(2, int(math.ceil(2 * h[i] / spacing)) + 1) for i in (a, b))
        ga, gb = np.meshgrid(np.linspace(-h[a], h[a], na), np.linspace(-h[b], h[b], nb), indexing="ij")
        for side in (-1.0, 1.0):
            f = np.zeros((ga.size, 3))
            f[:, a], f[:, b], f[:, axis] = ga.ravel(), gb.ravel(), side * h[axis]
            faces.append(f)
    local = np.vstack(faces)
    return local @ world_from_box[:3, :3].T + world_from_box[:3, 3]


def pose_record(p: sapien.Pose) -> dict:
    return {"p": [float(v) for v in p.p], "q": [float(v) for v in p.q]}


def pose_from_record(d: dict) -> sapien.Pose:
    q = np.asarray(d["q"], dtype=float)
    return sapien.Pose(np.asarray(d["p"], dtype=float), q / np.linalg.norm(q))


def perturbation_pose(rng: np.random.Generator, pos_sigma: float, rot_sigma: float):
    dp = np.clip(rng.normal(0.0, pos_sigma, 3), -2 * pos_sigma, 2 * pos_sigma) if pos_sigma > 0 else np.zeros(3)
    dr = np.clip(rng.normal(0.0, rot_sigma, 3), -2 * rot_sigma, 2 * rot_sigma) if rot_sigma > 0 else np.zeros(3)
    angle = float(np.linalg.norm(dr))
    q = quaternions.axangle2quat(dr / angle, angle) if angle > 1e-12 else np.array([1.0, 0, 0, 0])
    return sapien.Pose(dp, q), dp, dr


def flip_to_match(world_from_grasp: sapien.Pose, tcp_now: sapien.Pose) -> sapien.Pose:
    """The same parallel-jaw grasp turned 180° about its approach axis when its closing axis
    points against the current TCP's (a flipped wrist makes planning from rest fail)."""
    y_g = world_from_grasp.to_transformation_matrix()[:3, 1]
    y_t = tcp_now.to_transformation_matrix()[:3, 1]
    if float(np.dot(y_g, y_t)) < 0:
        return world_from_grasp * sapien.Pose([0, 0, 0], [0, 0, 0, 1])
    return world_from_grasp

