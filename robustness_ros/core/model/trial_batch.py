"""Trial outcomes of a compiled batch kept as arrays, read as :class:`TrialResult` records.

A compiled batch decides thousands of trials in milliseconds; building, pickling and
unpickling one ``TrialResult`` (with its ``info`` dict) per trial cost about as much as the
simulation itself and was paid again per worker and in the caller. A :class:`TrialBatch`
carries the same outcomes as a few arrays (a 80,000-trial pendulum chunk pickles to ~3 MB in
milliseconds) and is a ``Sequence[TrialResult]``: a record is built on first access (and then
kept, so it is the same object every time), with exactly the values the per-trial list had.
Who only needs the outcomes reads :attr:`recovered` / :meth:`reasons` without building any.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from .system import TrialResult


class EqualsItsItems:
    """A read-only sequence of results equal to any sequence (a list) of equal items in order."""

    def __eq__(self, other) -> bool:
        if not isinstance(other, Sequence) or isinstance(other, str):
            return NotImplemented
        return len(self) == len(other) and all(a == b for a, b in zip(self, other, strict=True))

    __hash__ = None


class TrialBatch(EqualsItsItems, Sequence):
    """``n`` outcomes: ``recovered`` (bool), ``codes`` (int) indexing the reason ``words``,
    ``sim_duration`` (s), one ``wall`` per trial (s: the batch's time over ``n``), ``columns``
    (info entries that differ per trial, name -> ``(n,)`` array) and ``shared`` (info entries
    every trial has, e.g. the system's warnings). A record's ``info`` is the columns' values
    (Python scalars) in order, then ``shared``."""

    __slots__ = ("recovered", "codes", "words", "sim_duration", "wall", "columns", "shared", "_made")

    def __init__(self, recovered, codes, words: Sequence[str], sim_duration, wall: float = 0.0,
                 columns: Mapping[str, np.ndarray] | None = None, shared: Mapping | None = None):
        self.recovered = np.asarray(recovered, dtype=bool)
        self.codes = np.asarray(codes, dtype=np.int64)
        self.words = tuple(words)
        self.sim_duration = np.asarray(sim_duration, dtype=np.float64)
        self.wall = float(wall)
        self.columns = dict(columns or {})
        self.shared = dict(shared or {})
        self._made: list | None = None      # records built so far (None entries: not yet)
        n = self.recovered.shape[0]
        for name, arr in (("codes", self.codes), ("sim_duration", self.sim_duration), *self.columns.items()):
            if arr.shape[:1] != (n,):
                raise ValueError(f"TrialBatch: {name} has shape {arr.shape}, expected ({n},)")

    def __len__(self) -> int:
        return self.recovered.shape[0]

    def __getitem__(self, index):
        if isinstance(index, slice):
            return self._slice(index)
        n = len(self)
        i = index + n if index < 0 else index
        if not 0 <= i < n:
            raise IndexError(f"trial {index} of a batch of {n}")
        made = self._made if self._made is not None else self._start_made()
        r = made[i]
        if r is None:
            info = {name: col[i].item() for name, col in self.columns.items()}
            info.update(self.shared)
            r = made[i] = TrialResult(bool(self.recovered[i]), self.words[self.codes[i]], float(self.sim_duration[i]),
                                      self.wall, None, info)
        return r

    def __iter__(self):
        """Every record, built in one pass over the arrays (what a log of all trials costs)."""
        made = self._made if self._made is not None else self._start_made()
        if any(r is None for r in made):
            words, wall, shared = self.words, self.wall, self.shared
            names = list(self.columns)
            values = [col.tolist() for col in self.columns.values()]
            for i, (ok, code, sim) in enumerate(zip(self.recovered.tolist(), self.codes.tolist(),
                                                    self.sim_duration.tolist(), strict=True)):
                if made[i] is None:
                    info = dict(zip(names, (v[i] for v in values), strict=True))
                    info.update(shared)
                    made[i] = TrialResult(ok, words[code], sim, wall, None, info)
        return iter(list(made))

    def __repr__(self) -> str:
        return f"TrialBatch({len(self)} trials, {int(self.recovered.sum())} recovered)"

    def __getstate__(self):
        """The arrays only: records are rebuilt on the other side (edit a batch through
        :meth:`set_wall` and :meth:`share`, not through its records, before sending it)."""
        return {name: getattr(self, name) for name in self.__slots__ if name != "_made"}

    def __setstate__(self, state) -> None:
        for name, value in state.items():
            setattr(self, name, value)
        self._made = None

    def reasons(self) -> list[str]:
        """Every trial's reason word ("" when it recovered), without building records."""
        return np.asarray(self.words, dtype=object)[self.codes].tolist() if len(self) else []

    def set_wall(self, wall: float) -> None:
        """Give the trials a wall time if they have none (the batch's time over ``n``)."""
        if not self.wall:
            self.wall = float(wall)
            for r in self._made or ():
                if r is not None and not r.wall_duration:
                    r.wall_duration = self.wall

    def share(self, name: str, value) -> None:
        """Add an info entry every trial has (records built already get it too)."""
        self.shared[name] = value
        for r in self._made or ():
            if r is not None:
                r.info[name] = value

    def _start_made(self) -> list:
        self._made = [None] * len(self)
        return self._made

    def _slice(self, index: slice) -> TrialBatch:
        out = TrialBatch(self.recovered[index], self.codes[index], self.words, self.sim_duration[index], self.wall,
                         {name: col[index] for name, col in self.columns.items()}, self.shared)
        if self._made is not None:
            out._made = self._made[index]
        return out


def outcomes(results: Sequence) -> np.ndarray:
    """``recovered`` of every result as a bool array (no records built for a batch's part)."""
    pieces = getattr(results, "pieces", None)
    if pieces is not None:
        parts = [outcomes(p) for p in pieces()]
        return np.concatenate(parts) if parts else np.zeros(0, dtype=bool)
    if isinstance(results, TrialBatch):
        return results.recovered.copy()
    return np.array([bool(r.recovered) for r in results], dtype=bool)


def reasons(results: Sequence) -> list[str]:
    """The reason word of every result (no records built for a batch's part)."""
    pieces = getattr(results, "pieces", None)
    if pieces is not None:
        return [w for p in pieces() for w in reasons(p)]
    if isinstance(results, TrialBatch):
        return results.reasons()
    return [r.reason for r in results]


def total_wall(results: Sequence) -> float:
    """The summed wall time of the results' trials (s)."""
    pieces = getattr(results, "pieces", None)
    if pieces is not None:
        return sum(total_wall(p) for p in pieces())
    if isinstance(results, TrialBatch):
        return results.wall * len(results)
    return sum(r.wall_duration or 0.0 for r in results)
