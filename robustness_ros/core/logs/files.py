"""Where logs go and how their bytes reach the disk.

:func:`check_writable` runs before a run starts, so an unwritable directory or a full disk
is an error then (:class:`LogSetupError`) and not a lost log at the end;
:func:`log_file_path` picks a new, unique name per run; :class:`WriteThroughFile` is the
file the MCAP writer writes to, handing every write to the OS at once so the chunks
already written survive SIGKILL.
"""

from __future__ import annotations

import os
import re
import shutil
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

DEFAULT_MIN_FREE_BYTES = 16 * 1024 * 1024


class LogSetupError(RuntimeError):
    """A log cannot be written (unwritable directory, full disk); raised at the start of a run."""


def check_writable(directory: str | os.PathLike, min_free_bytes: int = DEFAULT_MIN_FREE_BYTES) -> Path:
    """Make sure logs can be written to ``directory`` (created if missing) before a run
    starts: it is a writable directory with at least ``min_free_bytes`` free.
    Raises :class:`LogSetupError` with a message naming the directory and the problem."""
    path = Path(directory)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise LogSetupError(f"log directory {path}: exists and is not a directory") from None
    except OSError as exc:
        raise LogSetupError(f"log directory {path}: cannot create it: {exc.strerror or exc}") from None
    if not path.is_dir():
        raise LogSetupError(f"log directory {path}: exists and is not a directory")
    try:
        with tempfile.NamedTemporaryFile(dir=path, prefix=".write-test-") as fh:
            fh.write(b"x" * 4096)
            fh.flush()
            os.fsync(fh.fileno())
    except OSError as exc:
        raise LogSetupError(f"log directory {path}: not writable: {exc.strerror or exc}") from None
    free = shutil.disk_usage(path).free
    if free < min_free_bytes:
        raise LogSetupError(
            f"log directory {path}: only {free / 2**20:.1f} MiB free, a log needs at least "
            f"{min_free_bytes / 2**20:.0f} MiB (free space or set log.directory / log.mode=off)")
    return path


def _safe(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", str(text)).strip("_") or "run"


def log_file_path(directory: str | os.PathLike, experiment: str, seed: int, now: datetime | None = None,
                  suffix: str = ".mcap") -> Path:
    """A new, unique log file name ``<directory>/<experiment>-<UTC timestamp>-<seed>.mcap``.

    The file is created empty (exclusively, so concurrent runs never pick the same name);
    a ``-1``, ``-2`` ... suffix is added when the name is taken. ``suffix=""`` creates a
    directory instead (an optimisation's logs)."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    stamp = (now or datetime.now(UTC)).astimezone(UTC).strftime("%Y%m%dT%H%M%SZ")
    stem = f"{_safe(experiment)}-{stamp}-{int(seed)}"
    for i in range(10000):
        candidate = directory / (f"{stem}{suffix}" if i == 0 else f"{stem}-{i}{suffix}")
        try:
            if suffix:
                fd = os.open(candidate, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
                os.close(fd)
            else:
                candidate.mkdir()
            return candidate
        except FileExistsError:
            continue
    raise LogSetupError(f"log directory {directory}: no free file name for {stem}")


class WriteThroughFile:
    """A binary file the MCAP writer writes to; every write reaches the OS at once.

    The MCAP writer only writes whole records outside chunks and whole chunks, so a write
    through to the OS after each of them is what makes finished chunks survive SIGKILL.
    ``last_write`` (monotonic s) tells the writer when it last wrote, for its flush interval.
    """

    def __init__(self, path: Path) -> None:
        self._fh = open(path, "wb")  # noqa: SIM115 - closed by the owner's close()
        self.last_write = time.monotonic()
        self.bytes_written = 0

    def write(self, data) -> int:
        n = self._fh.write(data)
        self._fh.flush()
        self.last_write = time.monotonic()
        self.bytes_written += len(data)
        return n

    def tell(self) -> int:
        return self._fh.tell()

    def flush(self) -> None:
        self._fh.flush()

    def close(self) -> None:
        self._fh.close()
