"""The legged robot, engine-neutral: what an experiment may say about it (:mod:`.spec`), which
joint and link plays which part (:mod:`.layout`), the per-step reads of its trial loop
(:mod:`.observe`, compiled) and the choice of physics engine (:mod:`.engines`). The engines
are :mod:`robustness_ros.core.systems.bullet` (pybullet) and
:mod:`robustness_ros.core.systems.mujoco` (MuJoCo); docs/engines.md compares them.
"""
