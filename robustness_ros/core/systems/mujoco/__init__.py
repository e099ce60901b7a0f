"""The MuJoCo engine of the legged-robot experiments (``system.settings.engine: mujoco``): the
URDF compiled with a free base, a floor, PD servos and contact sensors (:mod:`.model`), batches
of trials rolled out in chunks and decided by compiled code (:mod:`.batch`, :mod:`.kernel`), and
the Laikago system on top (:mod:`.laikago`). docs/engines.md compares it with pybullet.
"""
