"""Settling an ODE system onto its attractor, through its compiled entry points.

The part of :class:`~.base.OdeSystem` that finds the undisturbed attractor (a fixed point,
a driven limit cycle pinned to the forcing's phase 0, or an autonomous cycle on a Poincare
section) and the start state of each disturbed phase; see :mod:`.base` for the attractors.
"""

from __future__ import annotations

import math

import numpy as np

from ...dynamics.attractors import Attractor, check_expected, find_limit_cycle
from ...dynamics.recovery import RecoveryRule
from ...model.experiment import ExperimentError


class Settling:
    """Mixin of :class:`~.base.OdeSystem`: ``settle`` and what it sets (``attractor``,
    ``start_state``, ``start_time``, ``ref``, ``rule``, ``phase_starts``)."""

    @property
    def window_steps(self) -> int:
        return max(1, int(round(self.experiment.attractor.window / self.dt)))

    def _angular_mask(self) -> np.ndarray | None:
        mask = np.array([c in self.angular for c in self.coordinates])
        return mask if mask.any() else None

    def settle(self) -> None:
        """Find the undisturbed attractor; sets ``attractor``, ``start_state`` (full state at
        phase 0) and ``start_time``; ``warnings`` says (for this design only) if it is not the
        expected one."""
        self.warnings = []
        if self.attractor_kind() == "fixed_point":
            self._settle_fixed_point()
        elif self.section is not None:
            self._settle_on_section()
        else:
            self._settle_driven_cycle()
        cfg = self.experiment.attractor
        self.ref, self.angular_mask, self.phase_free = self.attractor.target()
        self.rule = RecoveryRule(cfg.eps, self.window_steps, self.max_steps).params()
        self._phase_starts()
        warning = check_expected(self.attractor, cfg.expected, cfg.expected_tolerance)
        if warning:
            self.warnings.append(f"{self.experiment.name}: {warning} (parameters {self._describe_values()})")

    def _phase_starts(self) -> None:
        """``phase_starts``: per phase of ``attractor.phases`` (rounded to a whole step of the
        period; ``phase_fractions`` the rounded values) the start state, its absolute time and
        the reference cycle rotated to begin there. Phase 0 is ``start_state``."""
        if self.attractor.kind != "limit_cycle":
            self.phase_fractions, self.phase_starts = [0.0], [(self.start_state, self.start_time, self.ref)]
            return
        m = self.attractor.period_steps
        offsets = [int(round(f * m)) % m for f in self.experiment.attractor.phases]
        if len(set(offsets)) != len(offsets):
            raise ExperimentError(f"attractor.phases: {list(self.experiment.attractor.phases)} fall on the same steps "
                                  f"{offsets} of the {m}-step period")
        self.phase_fractions = [k / m for k in offsets]
        self.phase_starts = []
        for k in offsets:
            y = self._cycle_states[k].copy()
            t0 = self.start_time + (0.0 if self.phase_free else k * self.dt)
            ref = self.ref if self.phase_free else np.ascontiguousarray(np.roll(self.ref, -k, axis=0))
            self.phase_starts.append((y, t0, ref))

    def _describe_values(self) -> str:
        return ", ".join(f"{p}={self.values[p]:.4g}" for p in self.experiment.parameters.names) or "defaults"

    def _settle_steps(self) -> int:
        return int(round(self.experiment.attractor.settle_time / self.dt))

    def _initial(self) -> np.ndarray:
        return np.ascontiguousarray(self.initial_state(), dtype=np.float64)

    def _settle_fixed_point(self) -> None:
        cfg = self.experiment.attractor
        y, found = self.kernels.settle_fixed_point(self._initial(), self.p, float(self.dt), self._settle_steps(),
                                                   float(cfg.eps), self.window_steps)
        if found < 0:
            raise ExperimentError(f"attractor.settle_time: no fixed point found within {cfg.settle_time} s "
                                  f"(eps {cfg.eps}, window {cfg.window} s) for {self._describe_values()}")
        self.attractor = Attractor("fixed_point", list(self.coordinates), y[self.tracked_index][None, :],
                                   found_at=found * self.dt, angular=self._angular_mask())
        self.start_state = y.copy()
        self.start_time = 0.0

    def _settle_driven_cycle(self) -> None:
        cfg = self.experiment.attractor
        m = int(round(cfg.period / self.dt))
        states = self.kernels.integrate(self._initial(), self.p, 0.0, float(self.dt), self._settle_steps())
        tracked = states[:, self.tracked_index]
        n = find_limit_cycle(tracked, m, cfg.eps, self._angular_mask())
        # the reference is the last whole period recorded, starting at the forcing's phase 0
        # (t = 0 mod T): the most settled one, at a phase that does not move with dt or eps
        ref = m * ((states.shape[0] - 1 - m) // m)
        if n is None or ref < n:
            raise ExperimentError(f"attractor.settle_time: no limit cycle of period {cfg.period} s found within "
                                  f"{cfg.settle_time} s (eps {cfg.eps}; a whole period at the forcing's phase 0 "
                                  f"must follow its detection) for {self._describe_values()}")
        self.attractor = Attractor("limit_cycle", list(self.coordinates), tracked[ref:ref + m], period_steps=m,
                                   found_at=n * self.dt, angular=self._angular_mask(),
                                   info={"reference_at": ref * self.dt})
        self.start_state = states[ref].copy()
        self.start_time = ref * self.dt
        self._cycle_states = states[ref:ref + m]

    def _settle_on_section(self) -> None:
        cfg = self.experiment.attractor
        start, period, k, settled = self.kernels.settle_section(
            self._initial(), self.p, float(self.dt), self._settle_steps(), float(cfg.eps),
            self.state_names.index(self.section))
        if not settled:
            raise ExperimentError(f"attractor.settle_time: the cycle did not settle on the section "
                                  f"{self.section} = 0 within {cfg.settle_time} s (eps {cfg.eps}) for "
                                  f"{self._describe_values()}")
        m = int(math.ceil(period / self.dt))
        cycle = self.kernels.integrate(start, self.p, 0.0, float(self.dt), m - 1)
        self.attractor = Attractor("limit_cycle", list(self.coordinates), cycle[:, self.tracked_index],
                                   period_steps=m, found_at=(k + 1) * self.dt, phase_free=True,
                                   angular=self._angular_mask(), info={"period": period, "nominal_period": cfg.period})
        self.start_state = start
        self.start_time = 0.0
        self._cycle_states = cycle
