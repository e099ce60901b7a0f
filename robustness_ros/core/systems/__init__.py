"""The reference systems: vectorised ODE systems (:mod:`.ode`), the legged robot
(:mod:`.legged`) on pybullet (:mod:`.bullet`) or MuJoCo (:mod:`.mujoco`), a closed-form test
system (:mod:`.analytic`) and the ``ros`` type (:mod:`.external`). Each is a class named in
:data:`.registry.SYSTEM_TYPES`."""

from .registry import SYSTEM_TYPES, build_system, check_system, register_system

__all__ = ["SYSTEM_TYPES", "build_system", "check_system", "register_system"]
