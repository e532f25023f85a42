"""A learned post-grasp policy (behaviour cloning of the scripted planners) and what it sees.

The expert demonstrations the worker records (``demo_out``, :class:`gtpfa_sapien.episode.DemoRecorder`)
and the policy it runs (``policy``) share :func:`features` and the action convention below, so
what a policy is trained on and what it is given can never differ.

**Input** (float32, ``input_dim = D + 19``): the env's flat state observation after the latest
step (``D`` floats; 39 for PullCubeTool-v1, 54 for PokeCube-v1, 32 for LiftPegUpright-v1 with
``obs_mode="state"``), the requested grasp ``object_from_grasp`` (object frame, before the
trial's perturbation) as p (3) + rot6 (6), the grasp realised after closing
(``tcp_from_object``) as p (3) + rot6 (6), and ``k``, the control steps since the post-grasp
phase began. rot6 is the first two columns of the rotation matrix (R·x̂, then R·ŷ).

**Action** (7 floats, each in [−1, 1]): an end-effector delta pose for ManiSkill's
``pd_ee_delta_pose`` controller, which the policy acts through — the TCP's translation in the
robot's root frame (3) divided by the controller's bound of 0.1 m per control step, and its
rotation as XYZ Euler angles applied on the root side (3) divided by −0.1 rad (the controller
multiplies rotations by its lower bound, −0.1) — then the gripper command
(1 open, −1 closed). The expert acts in joint space (``pd_joint_pos``, mplib's paths); its
demonstration's action is the TCP pose its joint target puts the hand at (forward kinematics)
relative to where the hand is, in the same units, so what the policy learns is what the
controller executes. Actions on a task-space frame are the same for every grasp and arm
configuration, which joint targets are not.

**Policy file** (format ``gtpfa.bc-policy`` version 1, written by the Rust side): ``<stem>.json``
with ``format``, ``version``, ``task``, ``env_id``, ``input_dim``, ``action_dim`` (8), ``hidden``
(layer widths), ``horizon`` (control steps to run), ``input_norm`` and ``action_norm``
(``mean``, ``std``; other keys are ignored), and ``<stem>.safetensors`` beside it with float32
``net.{i}.weight`` (out × in) and ``net.{i}.bias`` for ``i = 0..len(hidden)``: an MLP with ReLU
between layers, on normalised inputs, giving normalised actions.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

FORMAT = "gtpfa.bc-policy"
VERSION = 1
ACTION_DIM = 7
#: ``pd_ee_delta_pose``'s bound of a normalised action of 1: metres and radians per step.
EE_DELTA_BOUND = 0.1
#: The controller the policy acts through, and the one the rest of an episode uses.
POLICY_CONTROL_MODE = "pd_ee_delta_pose"
EPISODE_CONTROL_MODE = "pd_joint_pos"
#: Features after the observation: two grasps (p + rot6 each) and ``k``.
EXTRA_FEATURES = 2 * 9 + 1


def pose_features(pose) -> np.ndarray:
    """``p`` (3) then rot6 (6): the rotation matrix's first two columns, R·x̂ then R·ŷ."""
    m = pose.to_transformation_matrix()
    return np.concatenate([m[:3, 3], m[:3, 0], m[:3, 1]])


def features(obs, object_from_grasp, tcp_from_object, k: int) -> np.ndarray:
    """The policy input at post-grasp step ``k`` (layout: module docstring). ``obs`` is what
    ``env.step`` returned last (a ``(1, D)`` torch tensor for ``obs_mode="state"``)."""
    flat = np.asarray(obs.cpu() if hasattr(obs, "cpu") else obs, dtype=np.float32).reshape(-1)
    return np.concatenate(
        [flat, pose_features(object_from_grasp), pose_features(tcp_from_object), [float(k)]]
    ).astype(np.float32)


def input_dim(env) -> int:
    """The length of :func:`features` for ``env`` (the worker's ``make_env``)."""
    return int(env.observation_space.shape[-1]) + EXTRA_FEATURES


class Kinematics:
    """The TCP's pose in the robot's root frame for a joint configuration (SAPIEN's pinocchio
    model of the arm): the frame ``pd_ee_delta_pose`` acts in."""

    def __init__(self, u):
        robot = u.agent.robot._objs[0]
        self.model = robot.create_pinocchio_model()
        names = [link.name for link in robot.get_links()]
        self.tcp = names.index(u.agent.tcp._objs[0].name)

    def tcp_at(self, qpos) -> "np.ndarray":
        """The TCP's 4×4 pose in the root frame at full joint positions ``qpos``."""
        self.model.compute_forward_kinematics(np.asarray(qpos, dtype=np.float64))
        return self.model.get_link_pose(self.tcp).to_transformation_matrix()


def action_of(kin: Kinematics, qpos, env_action) -> np.ndarray:
    """The policy action of a joint-space ``env_action`` (7 arm joint targets, gripper) taken
    at full joint positions ``qpos``: the TCP's delta pose from where it is to where the joint
    target puts it, in ``pd_ee_delta_pose``'s units (module docstring), then the gripper."""
    from transforms3d import euler

    target = np.array(qpos, dtype=np.float64)
    target[:7] = env_action[:7]
    now, goal = kin.tcp_at(qpos), kin.tcp_at(target)
    dp = goal[:3, 3] - now[:3, 3]
    rot = euler.mat2euler(goal[:3, :3] @ now[:3, :3].T, "rxyz")
    # The controller scales translations by +0.1 and rotations by its `rot_lower`, −0.1.
    arm = np.clip(np.concatenate([dp / EE_DELTA_BOUND, np.asarray(rot) / -EE_DELTA_BOUND]), -1.0, 1.0)
    return np.concatenate([arm, env_action[7:8]]).astype(np.float32)


def env_action_of(action) -> np.ndarray:
    """The ``pd_ee_delta_pose`` action (batch of one) of a policy ``action``, clipped to [−1, 1]."""
    return np.clip(np.asarray(action, dtype=np.float32), -1.0, 1.0)[None]


class Policy:
    """A loaded ``gtpfa.bc-policy``: :meth:`forward` maps input rows to actions."""

    def __init__(self, meta: dict, layers: list[tuple[np.ndarray, np.ndarray]]):
        self.task = meta["task"]
        self.env_id = meta["env_id"]
        self.input_dim = int(meta["input_dim"])
        self.horizon = int(meta["horizon"])
        self.in_mean = np.asarray(meta["input_norm"]["mean"], dtype=np.float32)
        self.in_std = np.asarray(meta["input_norm"]["std"], dtype=np.float32)
        self.act_mean = np.asarray(meta["action_norm"]["mean"], dtype=np.float32)
        self.act_std = np.asarray(meta["action_norm"]["std"], dtype=np.float32)
        self.layers = layers

    def forward(self, x) -> np.ndarray:
        """Actions ``(N, 8)`` of inputs ``(N, input_dim)``, in float32."""
        h = (np.asarray(x, dtype=np.float32) - self.in_mean) / self.in_std
        for i, (w, b) in enumerate(self.layers):
            h = h @ w.T + b
            if i + 1 < len(self.layers):
                h = np.maximum(h, 0.0)
        return h * self.act_std + self.act_mean


def load(path) -> Policy:
    """Reads ``path`` (the JSON) and the ``.safetensors`` of the same stem, and checks both
    against each other. Raises :class:`ValueError` naming the file and the field or tensor."""
    from safetensors import SafetensorError
    from safetensors.numpy import load_file

    path = Path(path)
    try:
        meta = json.loads(path.read_text(encoding="utf-8"))
    except OSError as e:
        raise ValueError(f"{path}: cannot read the policy: {e}") from None
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: not JSON: {e}") from None
    if not isinstance(meta, dict):
        raise ValueError(f"{path}: expected a JSON object")

    def bad(field, msg):
        return ValueError(f"{path}: `{field}`: {msg}")

    def get(field):
        obj = meta
        for key in field.split("."):
            if not isinstance(obj, dict) or key not in obj:
                raise bad(field, "missing")
            obj = obj[key]
        return obj

    def count(field, lo):
        v = get(field)
        if isinstance(v, bool) or not isinstance(v, int) or v < lo:
            raise bad(field, f"expected an integer ≥ {lo}, got {v!r}")
        return v

    def vector(field, n, positive=False):
        v = get(field)
        ok = isinstance(v, list) and all(isinstance(a, (int, float)) and not isinstance(a, bool) and math.isfinite(a) for a in v)
        if not ok:
            raise bad(field, "expected a list of finite numbers")
        if len(v) != n:
            raise bad(field, f"has {len(v)} entries, expected {n}")
        if positive and min(v, default=1.0) <= 0:
            raise bad(field, f"entry {int(np.argmin(v))} is {min(v)}, expected > 0")

    if get("format") != FORMAT:
        raise bad("format", f"expected {FORMAT!r}, got {get('format')!r}")
    if get("version") != VERSION:
        raise bad("version", f"this worker reads version {VERSION}, got {get('version')!r}")
    for field in ("task", "env_id"):
        if not isinstance(get(field), str):
            raise bad(field, f"expected a string, got {get(field)!r}")
    f = count("input_dim", 1)
    if get("action_dim") != ACTION_DIM:
        raise bad("action_dim", f"expected {ACTION_DIM} (an end-effector delta pose and the gripper), got {get('action_dim')!r}")
    count("horizon", 1)
    hidden = get("hidden")
    if not isinstance(hidden, list) or not all(isinstance(n, int) and not isinstance(n, bool) and n >= 1 for n in hidden):
        raise bad("hidden", f"expected a list of layer widths ≥ 1, got {hidden!r}")
    vector("input_norm.mean", f)
    vector("input_norm.std", f, positive=True)
    vector("action_norm.mean", ACTION_DIM)
    vector("action_norm.std", ACTION_DIM, positive=True)

    weights = path.with_suffix(".safetensors")
    try:
        tensors = load_file(str(weights))
    except FileNotFoundError:
        raise ValueError(f"{weights}: missing (the weights of {path.name})") from None
    except (OSError, SafetensorError) as e:
        raise ValueError(f"{weights}: cannot read: {e}") from None
    dims = [f, *hidden, ACTION_DIM]
    layers = []
    expected = set()
    for i in range(len(dims) - 1):
        pair = []
        for name, shape in ((f"net.{i}.weight", (dims[i + 1], dims[i])), (f"net.{i}.bias", (dims[i + 1],))):
            expected.add(name)
            if name not in tensors:
                raise ValueError(f"{weights}: tensor `{name}` missing")
            t = tensors[name]
            if t.dtype != np.float32:
                raise ValueError(f"{weights}: tensor `{name}` is {t.dtype}, expected float32")
            if tuple(t.shape) != shape:
                raise ValueError(f"{weights}: tensor `{name}` has shape {list(t.shape)}, expected {list(shape)} (hidden {hidden}, input_dim {f})")
            pair.append(t)
        layers.append(tuple(pair))
    extra = sorted(set(tensors) - expected)
    if extra:
        raise ValueError(f"{weights}: unexpected tensor(s) {', '.join(f'`{n}`' for n in extra)} for hidden {hidden}")
    return Policy(meta, layers)


def execute(policy: Policy, skills, object_from_grasp):
    """Runs ``policy`` for its horizon from the grasped state (after
    :meth:`gtpfa_sapien.episode.Skills.execute_grasp`), in phase ``policy``, through
    ``pd_ee_delta_pose``; joint control comes back afterwards (the settle hold). A gripper
    command that opens ends the carrying (as :meth:`~gtpfa_sapien.episode.Skills.release`
    does), so an intended release is not counted as a drop; the last command is kept for the
    settle hold."""
    mon = skills.mon
    agent = mon.u.agent
    skills.phase("policy")
    agent.set_control_mode(POLICY_CONTROL_MODE)
    agent.controller.reset()
    try:
        for k in range(policy.horizon):
            x = features(mon.last_obs, object_from_grasp, skills.tcp_from_obj, k)
            action = env_action_of(policy.forward(x[None])[0])
            grip = float(action[0, -1])
            if grip > 0:
                mon.carrying = False
            skills.solver.gripper_state = grip
            mon.step(action)
    finally:
        agent.set_control_mode(EPISODE_CONTROL_MODE)
        agent.controller.reset()
