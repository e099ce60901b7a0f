"""Any legged robot from its URDF, engine-neutral (``system.type: legged``; ``laikago`` is its
Laikago preset): what an experiment may say about it (:mod:`.spec`), the URDF's kinematic tree
and the stance solver (:mod:`.kinematics`), which joint and link plays which part (:mod:`.layout`),
the per-step reads of its trial loop (:mod:`.observe`, compiled), the choice of physics engine
(:mod:`.engines`) and the starting file ``robustness new-experiment`` writes (:mod:`.template`).
The engines are :mod:`robustness_ros.core.systems.bullet` (pybullet) and
:mod:`robustness_ros.core.systems.mujoco` (MuJoCo); docs/robots.md and docs/engines.md.
"""
