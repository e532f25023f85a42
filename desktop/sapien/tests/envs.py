"""What the tests on real ManiSkill envs share: one env per task for a test class."""

from __future__ import annotations

from gtpfa_sapien import tasks
from gtpfa_sapien.worker import make_env


class EnvPerTask:
    """A mixin for a ``unittest.TestCase``: :meth:`env` builds a task's env once per class
    (building one takes seconds), and the class closes them when it is done."""

    envs: dict

    @classmethod
    def setUpClass(cls):
        super().setUpClass()
        cls.envs = {}

    @classmethod
    def env(cls, task: str):
        env_id = tasks.get(task).env_id
        if env_id not in cls.envs:
            cls.envs[env_id] = make_env(env_id)
        return cls.envs[env_id]

    @classmethod
    def tearDownClass(cls):
        for e in cls.envs.values():
            e.close()
        super().tearDownClass()
