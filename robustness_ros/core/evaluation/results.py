"""The decided results of an evaluate call, in index order, as the pieces they came in.

Workers return a compiled system's trials as one :class:`~..model.trial_batch.TrialBatch`
per task; :class:`ResultList` keeps those pieces as they are (single results go into a plain
list piece), so a 160,000-trial grid reaches its caller as arrays and a record is built only
where someone reads it (a log, ``on_result``). It is a ``Sequence[TrialResult]`` that also
takes ``append`` and ``extend``, and compares equal to a list of the same records.
"""

from __future__ import annotations

import bisect
from collections.abc import Sequence

from ..model.trial_batch import EqualsItsItems, TrialBatch


class ResultList(EqualsItsItems, Sequence):
    """Results in order, stored as pieces (:class:`TrialBatch` or ``list``)."""

    def __init__(self, items=()):
        self._pieces: list[Sequence] = []
        self._starts: list[int] = []
        self._n = 0
        if items:
            self.extend(items)

    def pieces(self) -> list[Sequence]:
        """The pieces in order (their concatenation is the list)."""
        return list(self._pieces)

    def append(self, result) -> None:
        if self._pieces and type(self._pieces[-1]) is list:
            self._pieces[-1].append(result)
        else:
            self._starts.append(self._n)
            self._pieces.append([result])
        self._n += 1

    def extend(self, results: Sequence) -> None:
        """Add ``results`` at the end: a batch stays one piece, anything else is appended record by record."""
        if isinstance(results, ResultList):
            for piece in results.pieces():
                self.extend(piece)
        elif isinstance(results, TrialBatch):
            if len(results):
                self._starts.append(self._n)
                self._pieces.append(results)
                self._n += len(results)
        else:
            for r in results:
                self.append(r)

    def __len__(self) -> int:
        return self._n

    def __getitem__(self, index):
        if isinstance(index, slice):
            start, stop, step = index.indices(self._n)
            if step != 1:
                return [self[i] for i in range(start, stop, step)]
            out = ResultList()
            for first, piece in zip(self._starts, self._pieces, strict=True):
                lo, hi = max(start, first) - first, min(stop, first + len(piece)) - first
                if lo < hi:
                    out.extend(piece[lo:hi])
            return out
        i = index + self._n if index < 0 else index
        if not 0 <= i < self._n:
            raise IndexError(f"result {index} of {self._n}")
        k = bisect.bisect_right(self._starts, i) - 1
        return self._pieces[k][i - self._starts[k]]

    def __iter__(self):
        for piece in self._pieces:
            yield from piece

    def __repr__(self) -> str:
        return f"ResultList({self._n} results in {len(self._pieces)} pieces)"
