"""The ``critical`` strategy against systems whose R* is known exactly.

Systems are built here (half-spaces, a rotated thin ellipsoid, a folded half-space): R* is
a closed form, so every check compares with the truth, never with a recorded run. What is
tested is what the result promises: the upper end is a simulated failure (certified), the
lower end a sphere whose uniform samples all recovered, the budgets, determinism for any
parallelism, cancellation, the corner cases and the failing-fraction profile.
"""


import numpy as np

from robustness_ros import Dimension, DisturbanceSpace, estimate_min_radius

CAP = 2 * 16 * 8  # the run's hard budget at the defaults: 2 * samples * iterations
REFINE_PHASES = ("ray", "normal", "step", "es")


def unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def space_of(d, scales=None, one_sided=()):
    """Physical bound ``scales[i]`` per dimension (``[0, s]`` on ``one_sided`` dimensions)."""
    scales = [1.0] * d if scales is None else scales
    return DisturbanceSpace([Dimension(f"x{i}", 0.0 if i in one_sided else -s, s) for i, s in enumerate(scales)])


class HalfSpace:
    """Fails iff ``(s / scale) . normal >= c`` (normalised coordinates ``s / scale``): R* = c."""

    def __init__(self, normal, c, scales=1.0):
        self.normal, self.c, self.scales = unit(normal), float(c), np.asarray(scales, dtype=float)

    def __call__(self, S):
        return (np.asarray(S, dtype=float) / self.scales) @ self.normal < self.c


class Ellipsoid:
    """Recovers inside the ellipsoid with semi-axes ``axes`` along the columns of ``rotation``: R* = min(axes)."""

    def __init__(self, axes, rotation):
        self.axes, self.rotation = np.asarray(axes, dtype=float), np.asarray(rotation, dtype=float)

    def __call__(self, S):
        return np.sum((np.asarray(S, dtype=float) @ self.rotation / self.axes) ** 2, axis=1) < 1.0


def rotation(d, rng):
    q, r = np.linalg.qr(rng.standard_normal((d, d)))
    return q * np.sign(np.diag(r))


HALFSPACE_4D = unit([0.3, -0.5, 0.7, 0.4])


def halfspace_4d(S):
    """Module level, so worker processes can import it: a 4-D half-space with R* = 0.45."""
    return np.asarray(S, dtype=float) @ HALFSPACE_4D < 0.45


def critical(system, space, **kw):
    return estimate_min_radius(batch=system, space=space, strategy="critical", **kw)


def halfspace_case(d, seed, c=0.45):
    return HalfSpace(np.random.default_rng([11, d, seed]).standard_normal(d), c), space_of(d), c


def thin_cap_case(seed):
    rng = np.random.default_rng([12, seed])
    return Ellipsoid([0.45, 1.5, 2.0, 2.5], rotation(4, rng)), space_of(4), 0.45


# ---------------------------------------------------------------- fixes in core/minrad
def test_refinement_status_is_reported_when_it_finds_nothing_closer():
    # a ball of radius 0.4999: the search's failure at |u| = 0.5 is already within the
    # resolution, so the refinement from it finds nothing closer; its status is still the run's
    ball = critical(lambda S: np.linalg.norm(S, axis=1) < 0.4999, space_of(2), seed=0)
    assert ball.refinement == "converged" and 0.4999 <= ball.radius_upper <= 0.4999 + ball.resolution
    # a refine_budget too small for the first ray search: the result must say so
    system, space, _ = halfspace_case(6, 0)
    starved = critical(system, space, seed=0, refine_budget=1)
    assert starved.phase_simulations["ray"] == 1
    assert starved.refinement == "budget" and any("refine_budget ran out" in w for w in starved.warnings)


def test_trial_records_follow_the_record_conventions():
    # TrialRecord (and the logged TrialOutcome) number the zero-disturbance check -1, as the
    # bisection loop does; every other trial carries the number of its batch's IterationRecord
    system, space, _ = halfspace_case(4, 1)
    trials, batches = [], []
    res = critical(system, space, seed=1, on_trial=trials.append, on_iteration=batches.append)
    assert [t.trial_id for t in trials] == list(range(res.simulations))
    assert (trials[0].iteration, trials[0].phase) == (-1, "origin") and np.all(trials[0].normalized == 0)
    by_batch = {b.iteration: b for b in batches}
    assert all(by_batch[t.iteration].phase == t.phase for t in trials[1:])
    assert sum(b.samples_done for b in batches[1:]) == len(trials) - 1 and batches == res.history
