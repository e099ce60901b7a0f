"""Progress with an estimate of the time left, on stderr, for the long commands.

On a terminal it is tqdm's bar (its ETA is the work left at the rate so far). Elsewhere (a
log file, CI, a pipe) there is no bar, so a line is printed every ``interval`` seconds
(``ROBUSTNESS_PROGRESS_INTERVAL``, default 10; a run shorter than that prints none):
``optimize ellipsoid (cmaes): 12/40 eval, 10.2 s elapsed, ETA 23.8 s``. Work is counted in
units of similar cost (evaluations; simulations for ``variance``, whose total is refined as
runs finish: :meth:`Progress.set_total`), so the estimate holds when runs differ in size.
"""

from __future__ import annotations

import os
import sys
import threading
import time


def _seconds(s: float) -> str:
    return f"{s:.1f} s" if s < 120 else f"{s / 60:.1f} min"


class Progress:
    """``update(n)`` as work is done (``n`` its units), ``set_postfix_str`` for what a bar shows
    after the count; a context manager. ``total=None``: no estimate (a bar counts up). Safe to
    update from several threads (the concurrent runs of a variance study or a generation)."""

    def __init__(self, total: float | None, desc: str, quiet: bool = False, unit: str = "sim", *,
                 interval: float | None = None, stream=None, clock=time.monotonic):
        self.total, self.desc, self.unit = total, desc, unit
        self.n = 0
        self._lock = threading.Lock()
        self.stream = stream if stream is not None else sys.stderr
        self.clock = clock
        self.start = clock()
        self.interval = float(os.environ.get("ROBUSTNESS_PROGRESS_INTERVAL", 10.0)) if interval is None else interval
        self._last_line = self.start
        self._printed = False
        tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.bar = None
        if tty and not quiet:
            from tqdm import tqdm

            self.bar = tqdm(total=total, desc=desc, file=self.stream, leave=False, unit=unit, dynamic_ncols=True)
        self.lines = not tty and not quiet and total is not None

    def eta(self) -> float | None:
        """Seconds left at the rate so far (None before any work or without a total)."""
        if not self.total or self.n <= 0:
            return None
        return (self.clock() - self.start) / self.n * max(0.0, self.total - self.n)

    def line(self) -> str:
        elapsed = self.clock() - self.start
        eta = self.eta()
        return (f"{self.desc}: {self.n:g}/{self.total:g} {self.unit}, {_seconds(elapsed)} elapsed, "
                + ("ETA ?" if eta is None else f"ETA {_seconds(eta)}"))

    def update(self, n: float = 1) -> None:
        with self._lock:
            self.n += n
            if self.bar is not None:
                self.bar.update(n)
            if self.lines and self.clock() - self._last_line >= self.interval:
                self._print()

    def _print(self) -> None:
        self._last_line = self.clock()
        self._printed = True
        print(self.line(), file=self.stream, flush=True)

    def set_total(self, total: float) -> None:
        """A better estimate of the whole work (e.g. once part of it showed its real size)."""
        self.total = total
        if self.bar is not None:
            self.bar.total = total
            self.bar.refresh()

    def set_postfix_str(self, text: str, refresh: bool = True) -> None:
        if self.bar is not None:
            self.bar.set_postfix_str(text, refresh=refresh)

    def close(self) -> None:
        """End the bar; after progress lines, one last line with the final count."""
        if self.bar is not None:
            self.bar.close()
        if self.lines and self._printed and self._last_line != self.clock():
            self._print()

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
