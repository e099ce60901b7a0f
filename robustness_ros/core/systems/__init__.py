"""The reference systems: vectorised ODE systems (:mod:`.ode`), the legged robot
(:mod:`.legged`) on pybullet (:mod:`.bullet`) or MuJoCo (:mod:`.mujoco`), and a closed-form
test system (:mod:`.analytic`). Each is a class named in
:data:`robustness_ros.core.model.registry.SYSTEM_TYPES`."""

from ..model.registry import SYSTEM_TYPES, build_system, register_system

__all__ = ["SYSTEM_TYPES", "build_system", "register_system"]
