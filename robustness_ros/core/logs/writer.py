"""MCAP trajectory logs of runs (ROS 2 profile, without ROS).

One file per run: a minRad run writes one ``.mcap`` file; an optimisation writes one file
per candidate evaluation plus an ``index.yaml`` (:class:`OptimizationLog`). Files are
``profile="ros2"`` MCAP with ``cdr`` messages and ``ros2msg`` schemas, zstd-compressed
chunks, and the ``offered_qos_profiles`` channel metadata rosbag2 writes, so
``ros2 bag play FILE.mcap``, Foxglove and ``rosbags`` open them. See docs/logging.md.

Topics (every per-trial message has ``header.frame_id = f"trial_{id}"``):

``/run_info``      robustness_interfaces/RunInfo, once, first message (transient local QoS)
``/disturbance``   robustness_interfaces/Disturbance, physical values, at each trial start
``/joint_states``  sensor_msgs/JointState, every recorded step of a logged trajectory
``/base_pose``     geometry_msgs/PoseStamped, every recorded step when the trajectory has one
``/trial``         robustness_interfaces/TrialOutcome, at each trial's end
``/iteration``     robustness_interfaces/IterationRecord, after each bisection iteration

Timeline: log times (and header stamps) start at the wall clock of the run's start and
then follow a *playback timeline* that increases monotonically across trials: trial k
occupies ``[S_k + t_0, S_k + t_end]`` where ``t`` is the trajectory's simulated time, then
``trial_gap`` seconds pass before the next trial. Trials are laid out in the order they
were handed to :meth:`RunLog.trial` (concurrent pool results are serialised by a lock).
``TrialOutcome.header.stamp`` is the trial's start ``S_k`` (the stamp of its
``/disturbance`` and its trajectory's time origin); its MCAP log time is the trial's end.

Modes (``log.mode``): ``off`` writes no file; ``trials`` writes the records only
(run info, disturbances, trial outcomes, iterations); ``failures`` adds the trajectories
of failed trials; ``all`` adds every trajectory. ``decimation`` keeps every n-th
recorded step (with ``dt`` given: one step per ``n * dt`` seconds, so a trajectory the
system already decimated is not decimated twice) and ``max_steps`` caps the steps per trial.

Crash safety: the file is written through to the OS after every chunk (chunks close when
they reach ``chunk_size`` bytes, and at the end of a trial or iteration once
``flush_interval`` seconds passed since the last one), so a process killed with SIGKILL
loses at most the chunk in progress; :func:`recover_log` rebuilds a complete file from
the chunks that made it to disk. ``close()`` (also on leaving the context manager, at
interpreter exit and on SIGTERM when no other handler is installed) finalises the file.
"""

from __future__ import annotations

import atexit
import logging
import math
import os
import re
import shutil
import signal
import sys
import tempfile
import threading
import time
import weakref
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter

from ..model.system import TrialResult
from . import schemas as ros2_schemas

log = logging.getLogger(__name__)

MODES = ("off", "trials", "failures", "all")
FORMAT_VERSION = "1"
LIBRARY = "robustness_ros mcap_log"
DEFAULT_CHUNK_SIZE = 256 * 1024
DEFAULT_MIN_FREE_BYTES = 16 * 1024 * 1024
CDR_LE = b"\x00\x01\x00\x00"  # CDR encapsulation header, little endian

# topic -> message type
TOPICS = {
    "/run_info": "robustness_interfaces/RunInfo",
    "/disturbance": "robustness_interfaces/Disturbance",
    "/joint_states": "sensor_msgs/JointState",
    "/base_pose": "geometry_msgs/PoseStamped",
    "/trial": "robustness_interfaces/TrialOutcome",
    "/iteration": "robustness_interfaces/IterationRecord",
}
RECORD_TOPICS = ("/run_info", "/disturbance", "/trial", "/iteration")
TRAJECTORY_TOPICS = ("/joint_states", "/base_pose")


class LogSetupError(RuntimeError):
    """A log cannot be written (unwritable directory, full disk); raised at the start of a run."""


# ---------------------------------------------------------------------------
# QoS metadata, as rosbag2 (Jazzy, metadata version 9) writes it


def qos_profile_yaml(*, transient_local: bool = False, depth: int = 10) -> str:
    """The ``offered_qos_profiles`` channel metadata value: a YAML list of one profile."""
    infinite = {"sec": 9223372036, "nsec": 854775807}  # RMW_DURATION_INFINITE
    profile = {
        "history": "keep_last",
        "depth": depth,
        "reliability": "reliable",
        "durability": "transient_local" if transient_local else "volatile",
        "deadline": dict(infinite),
        "lifespan": dict(infinite),
        "liveliness": "automatic",
        "liveliness_lease_duration": dict(infinite),
        "avoid_ros_namespace_conventions": False,
    }
    return yaml.safe_dump([profile], sort_keys=False)


def _channel_metadata(topic: str) -> dict[str, str]:
    return {"offered_qos_profiles": qos_profile_yaml(transient_local=topic == "/run_info", depth=1 if topic == "/run_info" else 10)}


# ---------------------------------------------------------------------------
# CDR encoding. Low-rate records use mcap_ros2's generic encoder; the per-step messages
# (JointState, PoseStamped) are laid out once per trial and filled in with numpy.


class _Cdr:
    """Builds a CDR byte template, remembering where the variable parts go."""

    def __init__(self) -> None:
        self.buf = bytearray(CDR_LE)

    @property
    def offset(self) -> int:  # alignment is relative to the end of the encapsulation header
        return len(self.buf) - 4

    def align(self, n: int) -> None:
        pad = -self.offset % n
        self.buf += b"\x00" * pad

    def u32(self, value: int) -> None:
        self.align(4)
        self.buf += int(value).to_bytes(4, "little")

    def string(self, value: str) -> None:
        data = value.encode()
        self.u32(len(data) + 1)
        self.buf += data + b"\x00"

    def reserve(self, nbytes: int, align: int) -> int:
        """Reserve ``nbytes`` aligned to ``align``; returns their start in ``buf``."""
        self.align(align)
        start = len(self.buf)
        self.buf += b"\x00" * nbytes
        return start

    def f64_sequence(self, n: int) -> int:
        self.u32(n)
        if n == 0:
            return len(self.buf)
        return self.reserve(8 * n, 8)


def _stamps(log_times: np.ndarray) -> np.ndarray:
    """(T,) int64 ns -> (T, 8) bytes of builtin_interfaces/Time (int32 sec, uint32 nanosec)."""
    out = np.empty((len(log_times), 2), dtype="<u4")
    out[:, 0] = (log_times // 1_000_000_000).astype("<i4").view("<u4")
    out[:, 1] = log_times % 1_000_000_000
    return out.view(np.uint8).reshape(len(log_times), 8)


def _fill(matrix: np.ndarray, start: int, values: np.ndarray) -> None:
    values = np.ascontiguousarray(values, dtype="<f8")
    matrix[:, start:start + values.shape[1] * 8] = values.view(np.uint8).reshape(len(values), -1)


def encode_joint_states(log_times: np.ndarray, frame_id: str, names: Sequence[str], position: np.ndarray,
                        velocity: np.ndarray, effort: np.ndarray | None) -> list[bytes]:
    """CDR bytes of one ``sensor_msgs/JointState`` per row (header.stamp = log time)."""
    n = len(names)
    n_eff = 0 if effort is None else n
    cdr = _Cdr()
    stamp_at = cdr.reserve(8, 4)
    cdr.string(frame_id)
    cdr.u32(n)
    for name in names:
        cdr.string(name)
    pos_at = cdr.f64_sequence(n)
    vel_at = cdr.f64_sequence(n)
    eff_at = cdr.f64_sequence(n_eff)
    matrix = np.tile(np.frombuffer(bytes(cdr.buf), dtype=np.uint8), (len(log_times), 1))
    matrix[:, stamp_at:stamp_at + 8] = _stamps(log_times)
    if n:
        _fill(matrix, pos_at, position)
        _fill(matrix, vel_at, velocity)
        if n_eff:
            _fill(matrix, eff_at, effort)
    return [row.tobytes() for row in matrix]


def encode_poses(log_times: np.ndarray, frame_id: str, base_pose: np.ndarray) -> list[bytes]:
    """CDR bytes of one ``geometry_msgs/PoseStamped`` per row of ``(x, y, z, qx, qy, qz, qw)``."""
    cdr = _Cdr()
    stamp_at = cdr.reserve(8, 4)
    cdr.string(frame_id)
    pose_at = cdr.reserve(7 * 8, 8)
    matrix = np.tile(np.frombuffer(bytes(cdr.buf), dtype=np.uint8), (len(log_times), 1))
    matrix[:, stamp_at:stamp_at + 8] = _stamps(log_times)
    _fill(matrix, pose_at, base_pose)
    return [row.tobytes() for row in matrix]


_ENCODERS: dict[str, Any] = {}


def encode(type_name: str, message: Mapping[str, Any]) -> bytes:
    """CDR bytes of a message given as nested dicts (generic, for low-rate records)."""
    encoder = _ENCODERS.get(type_name)
    if encoder is None:
        from mcap_ros2._dynamic import serialize_dynamic

        name = ros2_schemas.schema_name(type_name)
        encoder = serialize_dynamic(name, ros2_schemas.schema_text(type_name))[name]
        _ENCODERS[type_name] = encoder
    return encoder(message)


def _header(log_time: int, frame_id: str = "") -> dict:
    return {"stamp": {"sec": int(log_time // 1_000_000_000), "nanosec": int(log_time % 1_000_000_000)}, "frame_id": frame_id}


def _floats(values) -> list[float]:
    return [float(v) for v in np.asarray(values, dtype=float).ravel()] if values is not None else []


# ---------------------------------------------------------------------------
# files


class _WriteThrough:
    """A binary file the MCAP writer writes to; every write reaches the OS at once.

    The MCAP writer only writes whole records outside chunks and whole chunks, so a write
    through to the OS after each of them is what makes finished chunks survive SIGKILL.
    """

    def __init__(self, path: Path) -> None:
        self._fh = open(path, "wb")  # noqa: SIM115 - closed by RunLog.close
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
    a ``-1``, ``-2`` ... suffix is added when the name is taken."""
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


def make_run_info(experiment: Any = None, *, parameters: Mapping[str, float] | None = None, seed: int | None = None,
                  command: str | Sequence[str] | None = None, **extra) -> dict:
    """A run-info dict for :class:`RunLog` from an :class:`~robustness_ros.core.experiment.Experiment`
    (name, resolved YAML, minrad seed) or an experiment name, plus the design parameters and
    the command line (default ``sys.argv``)."""
    from ..version import __version__

    info: dict[str, Any] = {"experiment": "", "experiment_yaml": "", "parameters": {}, "seed": 0,
                            "package_version": __version__, "command": ""}
    if isinstance(experiment, str):
        info["experiment"] = experiment
    elif experiment is not None:
        info["experiment"] = experiment.name
        info["experiment_yaml"] = experiment.to_yaml()
        info["seed"] = experiment.minrad.seed
    if parameters is not None:
        info["parameters"] = dict(parameters)
    if seed is not None:
        info["seed"] = int(seed)
    if command is None:
        command = sys.argv
    info["command"] = command if isinstance(command, str) else " ".join(str(c) for c in command)
    info.update(extra)
    return info


def _run_info_message(info: Mapping[str, Any], log_time: int) -> dict:
    from ..version import __version__

    params = info.get("parameters") or {}
    names = list(info.get("parameter_names") or params.keys())
    values = list(info.get("parameter_values") or [params[k] for k in names])
    if len(names) != len(values):
        raise ValueError(f"run_info: {len(names)} parameter names but {len(values)} values")
    return {
        "header": _header(log_time, "run"),
        "experiment": str(info.get("experiment", "")),
        "experiment_yaml": str(info.get("experiment_yaml", "")),
        "parameter_names": [str(n) for n in names],
        "parameter_values": [float(v) for v in values],
        "seed": int(info.get("seed", 0)),
        "package_version": str(info.get("package_version") or __version__),
        "command": str(info.get("command", "")),
    }


# ---------------------------------------------------------------------------
# closing on exit and SIGTERM

_OPEN: weakref.WeakSet[RunLog] = weakref.WeakSet()
_SIGNAL_LOCK = threading.Lock()
_sigterm_installed = False


def _close_all() -> None:
    for run_log in list(_OPEN):
        try:
            run_log.close()
        except Exception:  # noqa: BLE001 - exiting anyway, never mask the real exit
            log.exception("closing log %s at exit failed", run_log.path)


atexit.register(_close_all)


def _on_sigterm(signum, frame):  # noqa: ARG001
    # unwind the main thread: context managers and finally blocks close their logs,
    # the atexit hook closes the rest; the exit status is the shell's 128 + SIGTERM
    raise SystemExit(128 + signum)


def _install_sigterm() -> None:
    global _sigterm_installed
    with _SIGNAL_LOCK:
        if _sigterm_installed or threading.current_thread() is not threading.main_thread():
            return
        try:
            if signal.getsignal(signal.SIGTERM) is signal.SIG_DFL:
                signal.signal(signal.SIGTERM, _on_sigterm)
                _sigterm_installed = True
        except (ValueError, OSError):  # not the main interpreter thread / unsupported
            pass


def _uninstall_sigterm() -> None:
    """Give SIGTERM its default back once no log is open (only from the main thread)."""
    global _sigterm_installed
    with _SIGNAL_LOCK:
        if not _sigterm_installed or _OPEN or threading.current_thread() is not threading.main_thread():
            return
        try:
            if signal.getsignal(signal.SIGTERM) is _on_sigterm:
                signal.signal(signal.SIGTERM, signal.SIG_DFL)
            _sigterm_installed = False
        except (ValueError, OSError):
            pass


# ---------------------------------------------------------------------------
# the run log


@dataclass
class LogStats:
    trials: int = 0
    trajectories: int = 0
    steps: int = 0
    iterations: int = 0


class RunLog:
    """The MCAP log of one run (see the module docstring for topics, timeline and modes).

    ``RunLog(path, run_info, mode="trials", decimation=1, max_steps=100000)`` opens the file,
    writes the run info and flushes it, raising :class:`LogSetupError` at once if the file
    cannot be written. With ``mode="off"`` nothing is written and every method is a no-op.
    Thread-safe. A write failure later in the run (disk full) does not stop the run: the
    log stops, ``error`` holds the exception and a warning is logged; the file keeps the
    chunks written before and :func:`recover_log` makes it readable.
    """

    def __init__(self, path: str | os.PathLike | None, run_info: Mapping[str, Any] | None = None, mode: str = "trials",
                 decimation: int = 1, max_steps: int = 100000, *, chunk_size: int = DEFAULT_CHUNK_SIZE,
                 flush_interval: float = 2.0, trial_gap: float = 0.25, min_free_bytes: int = DEFAULT_MIN_FREE_BYTES,
                 handle_sigterm: bool = True, start_time_ns: int | None = None, dt: float | None = None) -> None:
        if mode not in MODES:
            raise ValueError(f"log mode {mode!r} is not one of {list(MODES)}")
        if int(decimation) < 1:
            raise ValueError(f"log decimation must be >= 1, got {decimation!r}")
        if int(max_steps) < 1:
            raise ValueError(f"log max_steps must be >= 1, got {max_steps!r}")
        self.mode = mode
        self.decimation = int(decimation)
        self.max_steps = int(max_steps)
        self.dt = None if dt is None else float(dt)
        self.flush_interval = float(flush_interval)
        self.trial_gap_ns = int(round(trial_gap * 1e9))
        self.stats = LogStats()
        self.error: BaseException | None = None
        self.path: Path | None = None
        self._lock = threading.Lock()
        self._closed = mode == "off"
        self._file: _WriteThrough | None = None
        self._writer: McapWriter | None = None
        if mode == "off":
            return
        if path is None:
            raise ValueError("a log path is needed unless mode is 'off'")
        self.path = Path(path)
        check_writable(self.path.parent if str(self.path.parent) else ".", min_free_bytes)
        info = dict(run_info or {})
        self._cursor = int(start_time_ns if start_time_ns is not None else time.time_ns())
        try:
            self._file = _WriteThrough(self.path)
            self._writer = McapWriter(self._file, chunk_size=chunk_size, compression=CompressionType.ZSTD)
            self._writer.start(profile="ros2", library=LIBRARY)
            self._writer.add_metadata("robustness_ros", {
                "format_version": FORMAT_VERSION, "log_mode": mode, "decimation": str(self.decimation),
                "max_steps": str(self.max_steps), "experiment": str(info.get("experiment", "")),
                "seed": str(info.get("seed", 0)), "package_version": str(info.get("package_version", "")),
            })
            self._channels: dict[str, int] = {}
            for topic, type_name in TOPICS.items():
                schema_id = self._writer.register_schema(
                    ros2_schemas.schema_name(type_name), "ros2msg", ros2_schemas.schema_text(type_name).encode())
                self._channels[topic] = self._writer.register_channel(topic, "cdr", schema_id, _channel_metadata(topic))
            self._add("/run_info", self._cursor, encode(TOPICS["/run_info"], _run_info_message(info, self._cursor)))
            self._cursor += 1_000_000
            self._writer.flush()  # schemas, channels and run info on disk before the first trial
        except OSError as exc:
            self._abandon()
            raise LogSetupError(f"log {self.path}: cannot write: {exc.strerror or exc}") from None
        except BaseException:
            self._abandon()
            raise
        self._closed = False
        _OPEN.add(self)
        if handle_sigterm:
            _install_sigterm()

    #: raise :class:`LogSetupError` unless logs can be written to a directory (call it at start)
    check_writable = staticmethod(check_writable)

    # -- helpers

    @property
    def enabled(self) -> bool:
        """True while the log writes (not ``off``, not closed, no write error)."""
        return not self._closed and self.error is None

    @property
    def record_trajectories(self) -> bool:
        """Whether trials should be run with ``record=True`` for this log's mode."""
        return self.mode in ("failures", "all") and self.enabled

    def wants_trajectory(self, recovered: bool) -> bool:
        return self.mode == "all" or (self.mode == "failures" and not recovered)

    def _keep(self, t: np.ndarray) -> np.ndarray:
        """Indices of the recorded steps to log. Without ``dt``: every ``decimation``-th
        record. With ``dt`` (the system's time step): the first record in each interval of
        ``decimation * dt`` seconds, which leaves a trajectory the system already decimated
        (the pybullet systems record every ``log.decimation``-th step themselves) unchanged
        and decimates a full-rate one (the ODE systems) - never both."""
        if self.decimation == 1 or len(t) == 0:
            keep = np.arange(len(t))
        elif self.dt is None:
            keep = np.arange(0, len(t), self.decimation)
        else:
            bins = np.floor((t - t[0]) / (self.decimation * self.dt) + 1e-6).astype(np.int64)
            keep = np.flatnonzero(np.r_[True, bins[1:] != bins[:-1]])
        return keep[: self.max_steps]

    def _add(self, topic: str, log_time: int, data: bytes) -> None:
        self._writer.add_message(self._channels[topic], log_time, data, log_time)

    def _abandon(self) -> None:
        self._closed = True
        if self._file is not None:
            try:
                self._file.close()
            except OSError:
                pass

    def _failed(self, exc: BaseException) -> None:
        self.error = exc
        log.warning("log %s: writing failed (%s); the run continues without logging; "
                    "`robustness recover %s` restores what was written", self.path, exc, self.path)
        self._abandon()
        _OPEN.discard(self)

    def _maybe_flush(self) -> None:
        if time.monotonic() - self._file.last_write >= self.flush_interval:
            self._writer.flush()

    # -- records

    def trial(self, trial_id: int, iteration: int, radius: float, names: Sequence[str], normalized, physical,
              result: TrialResult) -> None:
        """Log one finished trial: its disturbance, its trajectory (when the mode wants it and
        the result has one) and its outcome."""
        if not self.enabled:
            return
        traj = result.trajectory if self.wants_trajectory(result.recovered) else None
        if traj is not None and len(traj) == 0:
            traj = None
        frame = f"trial_{int(trial_id)}"
        if traj is not None:  # validate before taking the lock or writing anything
            t = np.asarray(traj.t, dtype=float)
            keep = self._keep(t)
            n = len(traj.names)
            try:
                pos = np.asarray(traj.position, dtype=float).reshape(len(t), n)[keep]
                vel = np.asarray(traj.velocity, dtype=float).reshape(len(t), n)[keep]
                eff = None if traj.effort is None else np.asarray(traj.effort, dtype=float).reshape(len(t), n)[keep]
                pose = None if traj.base_pose is None else np.asarray(traj.base_pose, dtype=float).reshape(len(t), 7)[keep]
            except ValueError:
                shapes = {k: np.shape(getattr(traj, k)) for k in ("position", "velocity", "effort", "base_pose")}
                raise ValueError(f"trial {trial_id}: trajectory of {len(t)} steps and {n} names has inconsistent "
                                 f"shapes {shapes}") from None
            rel_ns = np.round(t[keep] * 1e9).astype(np.int64)
        with self._lock:
            if not self.enabled:
                return
            try:
                start = self._cursor
                end = start
                if traj is not None:
                    start = self._cursor - min(0, int(rel_ns[0]))
                    times = start + rel_ns
                    end = int(times[-1])
                self._add("/disturbance", start, encode(TOPICS["/disturbance"], {
                    "header": _header(start, frame), "names": [str(x) for x in names], "values": _floats(physical)}))
                if traj is not None:
                    channel = self._channels["/joint_states"]
                    add = self._writer.add_message
                    for ts, data in zip(times.tolist(), encode_joint_states(times, frame, traj.names, pos, vel, eff),
                                        strict=True):
                        add(channel, ts, data, ts)
                    if pose is not None:
                        channel = self._channels["/base_pose"]
                        for ts, data in zip(times.tolist(), encode_poses(times, frame, pose), strict=True):
                            add(channel, ts, data, ts)
                    self.stats.trajectories += 1
                    self.stats.steps += len(times)
                self._add("/trial", end, encode(TOPICS["/trial"], {
                    "header": _header(start, frame), "trial_id": int(trial_id), "iteration": int(iteration),
                    "radius": float(radius), "names": [str(x) for x in names], "normalized": _floats(normalized),
                    "physical": _floats(physical), "recovered": bool(result.recovered), "reason": str(result.reason),
                    "sim_duration": float(result.sim_duration), "wall_duration": float(result.wall_duration)}))
                self._cursor = end + (self.trial_gap_ns if traj is not None else 1_000_000)
                self.stats.trials += 1
                self._maybe_flush()
            except OSError as exc:
                self._failed(exc)

    def iteration(self, iteration: int, radius: float, radius_lower: float, radius_upper: float, samples_done: int,
                  samples_total: int, failures: int, all_recovered: bool | None = None) -> None:
        """Log one finished bisection iteration (the bracket after it)."""
        if not self.enabled:
            return
        with self._lock:
            if not self.enabled:
                return
            try:
                stamp = self._cursor
                self._add("/iteration", stamp, encode(TOPICS["/iteration"], {
                    "header": _header(stamp, f"iteration_{int(iteration)}"), "iteration": int(iteration),
                    "radius": float(radius), "radius_lower": float(radius_lower), "radius_upper": float(radius_upper),
                    "samples_done": int(samples_done), "samples_total": int(samples_total), "failures": int(failures),
                    "all_recovered": bool(failures == 0 if all_recovered is None else all_recovered)}))
                self._cursor += 1_000_000
                self.stats.iterations += 1
                self._writer.flush()  # an iteration is a natural checkpoint
            except OSError as exc:
                self._failed(exc)

    def flush(self) -> None:
        """Close the chunk in progress and write it through to the OS."""
        with self._lock:
            if self.enabled:
                try:
                    self._writer.flush()
                except OSError as exc:
                    self._failed(exc)

    def close(self) -> None:
        """Finalise the file (summary and indexes). Idempotent; never raises on write errors
        (they end up in ``error``)."""
        with self._lock:
            if self._closed:
                return
            try:
                self._writer.finish()
                self._file.close()
            except OSError as exc:
                self._failed(exc)
            self._closed = True
            _OPEN.discard(self)
        _uninstall_sigterm()

    def __enter__(self) -> RunLog:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"RunLog({str(self.path)!r}, mode={self.mode!r}, trials={self.stats.trials})"

    @classmethod
    def create(cls, directory: str | os.PathLike, run_info: Mapping[str, Any], mode: str = "trials",
               decimation: int = 1, max_steps: int = 100000, **kwargs) -> RunLog:
        """A log with a fresh name from :func:`log_file_path` in ``directory`` (checked first);
        ``mode="off"`` creates nothing."""
        if mode == "off":
            return cls(None, run_info, mode="off")
        check_writable(directory, kwargs.get("min_free_bytes", DEFAULT_MIN_FREE_BYTES))
        path = log_file_path(directory, run_info.get("experiment", "run"), run_info.get("seed", 0))
        return cls(path, run_info, mode, decimation, max_steps, **kwargs)

    @classmethod
    def from_config(cls, config, run_info: Mapping[str, Any], directory: str | os.PathLike | None = None,
                    **kwargs) -> RunLog:
        """A log for an experiment's ``log`` section (:class:`~robustness_ros.core.experiment.LogConfig`);
        pass ``dt=experiment.system.dt`` so decimation is by time (see :meth:`_keep`)."""
        return cls.create(directory or config.directory, run_info, config.mode, config.decimation, config.max_steps,
                          **kwargs)

    @classmethod
    def for_experiment(cls, experiment, run_info: Mapping[str, Any] | None = None,
                       directory: str | os.PathLike | None = None, **kwargs) -> RunLog:
        """The log of a run of ``experiment`` as its ``log`` section says (mode, decimation by
        time with the experiment's ``system.dt``, max_steps, directory), named by
        :func:`log_file_path`; ``run_info`` defaults to :func:`make_run_info` of it."""
        kwargs.setdefault("dt", experiment.system.dt)
        info = run_info if run_info is not None else make_run_info(experiment)
        return cls.from_config(experiment.log, info, directory, **kwargs)


# ---------------------------------------------------------------------------
# optimisation: one file per candidate evaluation plus an index


class OptimizationLog:
    """The logs of an optimisation: a directory ``<experiment>-<UTC>-<seed>/`` holding one
    :class:`RunLog` per candidate evaluation (``candidate-0000.mcap`` ...) and ``index.yaml``
    (rewritten atomically after each candidate) listing every candidate's file, generation,
    parameters and estimated radius. Each candidate file is a complete run log, so
    ``robustness inspect``/``plot`` and the replay node work on it unchanged."""

    def __init__(self, directory: str | os.PathLike, run_info: Mapping[str, Any], mode: str = "trials",
                 decimation: int = 1, max_steps: int = 100000, **kwargs) -> None:
        self.mode = mode
        self.run_info = dict(run_info)
        self._kwargs = dict(kwargs, decimation=decimation, max_steps=max_steps)
        self._lock = threading.Lock()
        self.entries: list[dict] = []
        self.path: Path | None = None
        if mode == "off":
            return
        check_writable(directory, kwargs.get("min_free_bytes", DEFAULT_MIN_FREE_BYTES))
        self.path = log_file_path(directory, self.run_info.get("experiment", "run"), self.run_info.get("seed", 0),
                                  suffix="")
        self._write_index()

    def candidate(self, index: int, parameters: Mapping[str, float], generation: int = 0) -> RunLog:
        """The run log of one candidate evaluation (open it before evaluating, close after)."""
        info = dict(self.run_info, parameters=dict(parameters))
        info["command"] = f"{info.get('command', '')} [candidate {index}, generation {generation}]".strip()
        if self.mode == "off":
            return RunLog(None, info, mode="off")
        path = self.path / f"candidate-{int(index):04d}.mcap"
        run_log = RunLog(path, info, self.mode, **self._kwargs)
        with self._lock:
            self.entries.append({"candidate": int(index), "generation": int(generation), "file": path.name,
                                 "parameters": {k: float(v) for k, v in parameters.items()}, "radius": None})
            self._write_index()
        return run_log

    def record(self, index: int, radius: float, **fields) -> None:
        """Store a candidate's result (estimated radius, anything else) in the index."""
        if self.mode == "off":
            return
        with self._lock:
            for entry in self.entries:
                if entry["candidate"] == int(index):
                    entry["radius"] = None if radius is None or not math.isfinite(radius) else float(radius)
                    entry.update(fields)
            self._write_index()

    def _write_index(self) -> None:
        doc = {"format_version": FORMAT_VERSION, "experiment": self.run_info.get("experiment", ""),
               "seed": self.run_info.get("seed", 0), "log_mode": self.mode, "candidates": self.entries}
        tmp = self.path / ".index.yaml.tmp"
        tmp.write_text(yaml.safe_dump(doc, sort_keys=False))
        os.replace(tmp, self.path / "index.yaml")


# ---------------------------------------------------------------------------
# recovery


@dataclass
class RecoverReport:
    path: Path            # the rebuilt file
    chunks: int           # complete chunks recovered
    messages: int
    dropped_bytes: int    # bytes after the last readable record (the lost tail)
    was_complete: bool    # the input already had a footer


def recover_log(path: str | os.PathLike, out: str | os.PathLike | None = None) -> RecoverReport:
    """Rebuild a complete MCAP file (summary, indexes) from the readable part of a truncated
    one, e.g. a log whose writer was killed. Every complete chunk is kept; the torn tail is
    dropped. ``out`` defaults to ``<name>.recovered.mcap`` next to the input; ``out == path``
    replaces the input (through a temporary file). Raises
    :class:`~robustness_ros.core.log_reader.LogReadError` when the input is not MCAP."""
    from mcap.records import Channel, Header, Message, Metadata, Schema

    from .reader import LogReadError, salvage_records

    path = Path(path)
    out = Path(out) if out is not None else path.with_name(path.stem + ".recovered.mcap")
    stats: dict = {}
    records = salvage_records(path, stats)  # checks the input before anything is written
    kept = 0
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp_name = tempfile.mkstemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp")
        os.close(fd)
        tmp = Path(tmp_name)
        try:
            with open(tmp, "wb") as fh:
                writer = McapWriter(fh, chunk_size=DEFAULT_CHUNK_SIZE, compression=CompressionType.ZSTD)
                schema_ids: dict[int, int] = {}
                channel_ids: dict[int, int] = {}
                started = False
                for r in records:  # streamed: schemas and channels come before their messages
                    if isinstance(r, Header):
                        if not started:
                            writer.start(profile=r.profile, library=r.library or LIBRARY)
                            started = True
                    elif isinstance(r, Schema):
                        if r.id not in schema_ids:
                            schema_ids[r.id] = writer.register_schema(r.name, r.encoding, r.data)
                    elif isinstance(r, Channel):
                        if r.id not in channel_ids:
                            channel_ids[r.id] = writer.register_channel(
                                r.topic, r.message_encoding, schema_ids.get(r.schema_id, 0), dict(r.metadata))
                    elif isinstance(r, Message):
                        if r.channel_id in channel_ids:
                            writer.add_message(channel_ids[r.channel_id], r.log_time, r.data, r.publish_time,
                                               r.sequence)
                            kept += 1
                    elif isinstance(r, Metadata):
                        writer.add_metadata(r.name, dict(r.metadata))
                writer.finish()
            os.replace(tmp, out)
        finally:
            if tmp.exists():
                tmp.unlink()
    except OSError as exc:
        raise LogReadError(f"{out}: cannot write the recovered log: {exc.strerror or exc}") from None
    return RecoverReport(out, stats["chunks"], kept, stats["dropped_bytes"], stats["complete"])
