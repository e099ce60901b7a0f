"""What an action server lets a goal load and ask for, as read-only node parameters.

A goal comes from anyone who reaches the node's DDS domain (docs/security.md), so the
operator bounds what it may do:

- ``experiment_directories`` and ``allow_custom_systems``: the core's
  :class:`~..core.model.trust.LoadPolicy` of every goal (experiment files only from the
  package's config/ and these directories, ``module:Class`` system types only if allowed,
  ``resume`` only by run id);
- ``limits.<field>``: the largest value a goal's (or a resumed run's) ``<field>`` may have;
  a larger one is refused naming the field (:meth:`GoalLimits.check`);
- ``limits.concurrent_goals``: how many goals run at once (:class:`~.goal_server.GoalServer`
  refuses more).

All are read-only: a node's ``set_parameters`` service is as open as its actions, so no
peer widens them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from ..core.model.minrad_settings import MAX_ITERATIONS, MinRadSettings
from ..core.model.options import RequestError
from ..core.model.trust import CUSTOM_SYSTEMS_PARAMETER, EXPERIMENTS_PARAMETER, LoadPolicy, default_goal_experiment_dirs
from ..core.optimize.settings import OptimizeSettings
from .parameters import Parameters

INT32_MAX = 2**31 - 1
# goal field -> (default limit, what it bounds)
MINRAD_LIMITS = {
    "samples": (4096, "samples per sphere of a MinRad goal"),
    "iterations": (MAX_ITERATIONS, "bisection iterations of a MinRad goal"),
    "refine_budget": (65536, "simulations a MinRad goal may give to refining failures"),
    "verify_samples": (16384, "samples of a MinRad goal's verification sphere"),
}
OPTIMIZE_LIMITS = {
    "samples": (4096, "MinRad samples per candidate of an Optimize goal"),
    "iterations": (MAX_ITERATIONS, "MinRad iterations per candidate of an Optimize goal"),
    "budget": (4096, "evaluations of an Optimize goal"),
    "popsize": (256, "candidates per generation of an Optimize goal"),
    "max_generations": (4096, "generations of an Optimize goal that sets max_generations"),
    "validate_top": (16, "designs an Optimize goal's held-out validation re-measures"),
    "validate_seeds": (64, "seeds of an Optimize goal's held-out validation"),
    "validate_samples": (8192, "MinRad samples per held-out run of an Optimize goal"),
}


def declare_load_policy(params: Parameters) -> LoadPolicy:
    """Declare ``experiment_directories`` and ``allow_custom_systems``; the goals' policy."""
    dirs = params.declare_strings(EXPERIMENTS_PARAMETER, "directories goals may load experiment files from, "
                                  "besides the package's config/ (default: ~/.config/robustness_ros/experiments "
                                  "and the package's examples/)",
                                  default=[str(d) for d in default_goal_experiment_dirs()])
    custom = params.declare(CUSTOM_SYSTEMS_PARAMETER, False, "whether goals may name custom system types "
                            "('module:Class', imported and run in this node)", read_only=True)
    return LoadPolicy.for_goals(dirs, custom_systems=custom)


def declare_concurrent_goals(params: Parameters, default: int) -> int:
    return params.declare("limits.concurrent_goals", default, "goals that run at once; more are refused",
                          integer_range=(1, 1024), read_only=True)


@dataclass(frozen=True)
class GoalLimits:
    """The largest value of each bounded goal field (``limits.<field>``)."""

    largest: Mapping[str, int]

    @classmethod
    def declare(cls, params: Parameters, limits: Mapping[str, tuple[int, str]]) -> GoalLimits:
        return cls({field: params.declare(f"limits.{field}", default, f"largest {what} ({field})",
                                          integer_range=(1, INT32_MAX), read_only=True)
                    for field, (default, what) in limits.items()})

    def check(self, **values: int | None) -> None:
        """Refuse the first value above its limit (None: not set), naming the goal field."""
        for field, value in values.items():
            if value is not None and value > self.largest[field]:
                raise RequestError(field, f"{value} is more than this node allows "
                                          f"(its parameter limits.{field} = {self.largest[field]})")

    def check_minrad(self, s: MinRadSettings) -> None:
        """A goal's settings; a default that follows ``samples`` and ``iterations`` is bounded by theirs."""
        given = {name: None if name in s.derived else getattr(s, name) for name in ("refine_budget", "verify_samples")}
        self.check(samples=s.samples, iterations=s.iterations, **given)

    def check_optimize(self, s: OptimizeSettings) -> None:
        """The settings' candidates in flight at once count as ``popsize`` whether set or not."""
        v = s.validation
        self.check(samples=s.minrad.samples, iterations=s.minrad.iterations, budget=s.budget, popsize=s.in_flight,
                   max_generations=s.max_generations, validate_top=v.top, validate_seeds=v.seeds,
                   validate_samples=v.samples)
