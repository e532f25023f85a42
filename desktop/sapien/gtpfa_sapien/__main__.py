"""``python -m gtpfa_sapien``: the rollout worker (see :mod:`gtpfa_sapien.worker`)."""

import sys

from .worker import main

sys.exit(main())
