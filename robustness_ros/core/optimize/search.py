"""The two searches of design optimisation over normalised P = [0, 1]^m: grid and CMA-ES.

A search proposes a generation of candidates (``ask``), is told their scores (``tell``,
larger is better) and says when it has nothing more to propose (``stop``). It holds all of
its state, random stream included, and is deterministic: a new search from the same
settings, asked and told the saved scores, is the saved run's search again (how a
checkpoint resumes, :mod:`.checkpoint`).

- :class:`GridSearch`: every node of a ``resolution[0] x ... x resolution[m-1]`` grid
  (``linspace(0, 1, r)`` per dimension; ``r = 1`` keeps that parameter at its default), in
  batches of ``batch`` nodes.
- :class:`CmaesSearch`: pycma's ``CMAEvolutionStrategy`` with its documented defaults
  (popsize ``4 + floor(3 ln m)`` unless set, bounds ``[0, 1]`` by pycma's boundary
  handling). pycma's ``seed`` option seeds numpy's *global* generator (and 0 means "from
  the clock"): that stream is shared by every optimisation in a process. So the strategy
  gets its own ``RandomState(seed)`` through pycma's ``randn`` option instead, and a replay
  from the same seed draws the same points.
  Flat fitness: R* is quantised (steps of ``max_radius 2^-n_i``), so a generation whose
  candidates share one value is a plateau of the estimate, not convergence; pycma's default
  ``tolflatfitness = 1`` ends the run after two such generations. Here ``tolflatfitness``
  is :data:`TOLFLATFITNESS` (10) so the step-size adaptation gets a chance to leave the
  plateau within the budget; ``tolfun`` etc. stay pycma's.
  For a 1-D P, pycma 4.6 raises in ``tell`` when the step size exceeds its default cap
  (``maxstd_boundrange`` = 1/3 of the bound range: ``DiagonalDecoding.set_i`` cannot
  initialise a 1-element scaling); there the cap is applied here instead (the same
  limit, by rescaling sigma after ``tell``) and pycma's is switched off.
"""

from __future__ import annotations

import itertools
import math
import warnings

import numpy as np

GRID_BATCH = 16  # grid nodes evaluated together (one "generation") unless popsize is set
TOLFLATFITNESS = 10  # flat generations tolerated (pycma's default 1 ends a run on a quantisation plateau)
MAXSTD_BOUNDRANGE = 1 / 3  # pycma's default step-size cap relative to the bound range


def default_popsize(dim: int) -> int:
    """pycma's default population size ``4 + floor(3 ln dim)``."""
    return 4 + int(3 * math.log(dim))


def new_search(settings):
    """The search an optimisation's settings (:class:`~.settings.OptimizeSettings`) start with."""
    s = settings
    if s.method == "grid":
        return GridSearch(list(s.resolution), s.x0, batch=s.popsize or GRID_BATCH)
    return CmaesSearch(s.x0, s.sigma0, s.seed, popsize=s.popsize, maxfevals=s.budget, options=s.cma_options)


class GridSearch:
    """Every node of a grid over normalised P, ``batch`` nodes per generation."""

    method = "grid"

    def __init__(self, resolution: list[int], x_default: np.ndarray, batch: int = GRID_BATCH):
        self.resolution = [int(r) for r in resolution]
        self.axes = [np.linspace(0.0, 1.0, r) if r > 1 else np.array([float(x_default[i])])
                     for i, r in enumerate(self.resolution)]
        self.nodes = [np.array(p, dtype=float) for p in itertools.product(*self.axes)]
        self.batch = int(batch)
        self.scores: list[float | None] = [None] * len(self.nodes)
        self.next = 0
        self.popsize = self.batch
        self.sigma = 0.0

    @property
    def size(self) -> int:
        return len(self.nodes)

    @property
    def next_size(self) -> int:
        """Candidates the next ``ask`` returns."""
        return min(self.batch, len(self.nodes) - self.next)

    def ask(self) -> list[np.ndarray]:
        return [x.copy() for x in self.nodes[self.next:self.next + self.batch]]

    def tell(self, xs: list[np.ndarray], scores: list[float]) -> None:
        for i, score in enumerate(scores):
            self.scores[self.next + i] = float(score)
        self.next += len(xs)

    def stop(self) -> list[str]:
        return ["grid complete"] if self.next >= len(self.nodes) else []

    def mean(self) -> np.ndarray | None:
        return None


class CmaesSearch:
    """pycma's CMA-ES maximising the score (pycma minimises ``-score``)."""

    method = "cmaes"

    def __init__(self, x0: np.ndarray, sigma0: float, seed: int, popsize: int | None = None,
                 maxfevals: int | None = None, options: dict | None = None):
        import cma

        opts = {"bounds": [0.0, 1.0], "randn": np.random.RandomState(int(seed)).randn, "seed": np.nan,
                "tolflatfitness": TOLFLATFITNESS, "verbose": -9, "verb_log": 0, "verb_disp": 0}
        if popsize is not None:
            opts["popsize"] = int(popsize)
        if maxfevals is not None:
            opts["maxfevals"] = int(maxfevals)
        opts.update(options or {})
        self.maxstd_1d = None
        if len(x0) == 1 and opts.get("maxstd") is None:
            self.maxstd_1d, opts["maxstd"] = MAXSTD_BOUNDRANGE, np.inf
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # pycma's note that 1-D optimisation is less tested
            self.es = cma.CMAEvolutionStrategy(np.asarray(x0, dtype=float).tolist(), float(sigma0), opts)
        self.popsize = int(self.es.popsize)

    @property
    def sigma(self) -> float:
        return float(self.es.sigma)

    @property
    def next_size(self) -> int:
        return self.popsize

    def ask(self) -> list[np.ndarray]:
        return [np.asarray(x, dtype=float) for x in self.es.ask()]  # inside [0, 1]: pycma's BoundTransform

    def tell(self, xs: list[np.ndarray], scores: list[float]) -> None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self.es.tell(xs, [-float(s) for s in scores])
        if self.maxstd_1d is not None and self.es.stds[0] > self.maxstd_1d:
            self.es.sigma *= self.maxstd_1d / float(self.es.stds[0])

    def stop(self) -> list[str]:
        return [f"cma {key}" for key in self.es.stop()]

    def mean(self) -> np.ndarray:
        """The distribution mean in normalised P (pycma's ``xfavorite``, inside the bounds)."""
        return np.clip(np.asarray(self.es.result.xfavorite, dtype=float), 0.0, 1.0)
