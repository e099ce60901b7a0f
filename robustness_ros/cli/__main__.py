"""``python -m robustness_ros.cli``: the same as the ``robustness`` command."""

import sys

from .main import main

sys.exit(main())
