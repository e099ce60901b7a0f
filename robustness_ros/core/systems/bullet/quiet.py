"""Silencing what pybullet prints from C: its banner at import and at connect.

``import pybullet`` writes ``pybullet build time: ...`` to stderr and every DIRECT connect
writes ``argv[0]=`` to stdout, from C (Python's ``sys.stdout`` never sees them), in every
node and every pool worker. :func:`quiet_c_output` points file descriptors 1 and 2 at
``/dev/null`` for the duration and flushes C's stdio buffers before restoring them, so
nothing buffered leaks out later. The package imports pybullet through :func:`import_pybullet`
(its ``__init__`` runs before any module that imports pybullet), so the banner is gone
wherever a bullet system is built.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
import threading

_LOCK = threading.Lock()  # the descriptors are process-wide: one silenced section at a time


def _flush_c_stdio() -> None:
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):  # no libc to ask (not on Linux/macOS): nothing buffered by us
        pass


@contextlib.contextmanager
def quiet_c_output():
    """Discard what C code writes to stdout and stderr inside the block (Python's own
    buffers are flushed first, so earlier output is kept)."""
    with _LOCK:
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(Exception):
                stream.flush()
        try:
            saved = [os.dup(1), os.dup(2)]
        except OSError:  # no real descriptors (embedded interpreter): nothing to silence
            yield
            return
        devnull = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(devnull, 1)
            os.dup2(devnull, 2)
            yield
        finally:
            _flush_c_stdio()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in (*saved, devnull):
                os.close(fd)


def import_pybullet():
    """``import pybullet`` without its build-time banner; returns the module."""
    if "pybullet" in sys.modules:
        return sys.modules["pybullet"]
    with quiet_c_output():
        import pybullet
    return pybullet
