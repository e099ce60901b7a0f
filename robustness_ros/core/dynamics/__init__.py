"""How a disturbed trial is decided and how an undisturbed system settles, for every system.

- :mod:`.distance`     compiled distances to an attractor (phase-aligned or set distance)
- :mod:`.recovery`     the recovery rule, one compiled step function (:func:`~.recovery.decide`)
- :mod:`.fixed_point`  fixed-point detection and polish while settling (compiled)
- :mod:`.attractors`   the :class:`~.attractors.Attractor`, limit-cycle detection, the expected-state check
- :mod:`.loop`         the trial and settling loops of systems stepped from Python (pybullet)

The compiled ODE kernel (:mod:`robustness_ros.core.systems.ode.kernel`) runs the same rule and
detector inside its own compiled loop.
"""
