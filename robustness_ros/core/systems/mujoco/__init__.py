"""The MuJoCo engine of the legged-robot experiments (``system.settings.engine: mujoco``): the
URDF compiled with a free base, a floor, PD servos and contact sensors (:mod:`.model`), batches
of trials rolled out in chunks and decided by compiled code (:mod:`.batch`, :mod:`.kernel`), and
the Laikago system on top (:mod:`.laikago`). docs/engines.md compares it with pybullet.

Nothing here renders: unless ``MUJOCO_GL`` says otherwise, ``mujoco`` is imported without its
OpenGL context (its search for a GL library costs ~0.6 s in every process that imports it).
MuJoCo's warnings (a diverging trial: "the simulation is unstable", which the trial reports
as ``nan``) go to the ``robustness_ros.mujoco`` logger at debug level instead of a
``MUJOCO_LOG.TXT`` in the working directory, unless a handler is already set.
"""

import logging
import os

os.environ.setdefault("MUJOCO_GL", "disable")

import mujoco  # noqa: E402  (after MUJOCO_GL)

if mujoco.get_mju_user_warning() is None:
    mujoco.set_mju_user_warning(logging.getLogger("robustness_ros.mujoco").debug)
