"""Episode trajectories: the target object's pose, the TCP pose and the finger opening, sampled
every few control steps (``trajectory_hz``), sent to the driver before the episode's record.

The message's ``trajectory`` is ``gtpfa::trajectory::Trajectory`` of the Rust core (schema
:data:`TRAJECTORY_SCHEMA`): ``{"schema","task","grasp_index","trial","seed","hz","frames":[{"step",
"t","object":{"p","q"},"tcp":{"p","q"},"opening"}]}``, poses in ManiSkill's world frame with
quaternions ``[w, x, y, z]``.
"""

from __future__ import annotations

TRAJECTORY_SCHEMA = 1


class TrajectoryRecorder:
    """A step hook of :class:`gtpfa_sapien.episode.Monitor`: a frame at the start (step 0),
    every ``stride`` control steps, and at the end of the episode."""

    def __init__(self, hz: float):
        self.want_hz = float(hz)
        self.dt, self.stride, self.hz = 0.0, 1, self.want_hz
        self.frames: list[dict] = []

    def _rate(self, control_timestep: float):
        """The stride (whole control steps) nearest ``trajectory_hz``, and the rate it gives."""
        self.dt = float(control_timestep)
        self.stride = max(1, round(1.0 / (self.want_hz * self.dt)))
        self.hz = 1.0 / (self.stride * self.dt)

    def capture(self, mon):
        from .episode import pose_record

        if self.frames and self.frames[-1]["step"] == mon.steps:
            return
        self.frames.append(
            {
                "step": int(mon.steps),
                "t": mon.steps * self.dt,
                "object": pose_record(mon.obj()),
                "tcp": pose_record(mon.tcp()),
                "opening": mon.finger_opening(),
            }
        )

    # -- the hook interface of Monitor --------------------------------------------------------
    def start(self, mon, world_from_grasp):  # noqa: ARG002  (same signature as the live view)
        self._rate(mon.u.control_timestep)
        self.frames = []
        self.capture(mon)

    def step(self, mon):
        if mon.steps % self.stride == 0:
            self.capture(mon)

    def finish(self, mon, outcome=None):  # noqa: ARG002
        self.capture(mon)

    def to_dict(self, task, grasp_index: int, trial: int, seed: int) -> dict:
        return {
            "schema": TRAJECTORY_SCHEMA,
            "task": task.name,
            "grasp_index": int(grasp_index),
            "trial": int(trial),
            "seed": int(seed),
            "hz": self.hz,
            "frames": self.frames,
        }
