"""gtpfa's SAPIEN / ManiSkill3 rollout worker.

Runs grasp-conditioned episodes of the eight ManiSkill3 tasks of the GTP-FA paper on the CPU
physics backend and reports one episode record per trial over a JSON Lines protocol
(see :mod:`gtpfa_sapien.worker`). The record layout is ``gtpfa::episode::EpisodeRecord`` of
the Rust core, schema version :data:`SCHEMA_VERSION`.
"""

SCHEMA_VERSION = 1
PROTOCOL_VERSION = 1
__version__ = "0.1.0"
