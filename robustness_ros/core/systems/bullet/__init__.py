"""pybullet systems: one DIRECT world per process, settled once and reset by restoreState.

``legged`` (any legged robot under PD pose control, :mod:`.legged`) and ``bullet_pendulum``
(a damped pendulum URDF, :mod:`.pendulum`), on shared machinery: :mod:`.world`,
:mod:`.robot`, :mod:`.controller`, :mod:`.disturbances`, :mod:`.base_system`.
"""

from .quiet import import_pybullet

import_pybullet()  # before any submodule imports it: no build-time banner on stderr
