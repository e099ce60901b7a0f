"""The MCAP log of one run: :class:`RunLog` (ROS 2 profile, written without ROS).

One file per run, ``profile="ros2"`` MCAP with ``cdr`` messages and ``ros2msg`` schemas,
zstd-compressed chunks and the ``offered_qos_profiles`` channel metadata rosbag2 writes, so
``ros2 bag play FILE.mcap``, Foxglove and ``rosbags`` open it. See docs/logging.md.

What is written when: :mod:`.topics`.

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
loses at most the chunk in progress; :func:`~.recover.recover_log` rebuilds a complete file
from the chunks that made it to disk. ``close()`` (also on leaving the context manager and
at interpreter exit) finalises the file.

Exit and signals: an ``atexit`` hook closes the logs still open when the interpreter exits
(``sys.exit``, a script that never closed its log, the unwinding after a signal). It stays
in the library because it touches only files this module opened and changes nothing else
about the process. What a signal does is the application's decision, so the library
installs no signal handler: the ``robustness`` command makes SIGTERM unwind
(:mod:`robustness_ros.cli.sigterm`), the nodes wind down (nodes/runtime.py). It only holds
SIGINT and SIGTERM back while the main thread writes, so their exception lands between writes.
"""

from __future__ import annotations

import atexit
import contextlib
import logging
import os
import signal
import threading
import time
import weakref
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter

from ..model.minrad_settings import LOG_MODES as MODES  # the settings table's, one list
from ..model.records import IterationRecord, TrialRecord
from . import schemas as ros2_schemas
from .cdr import encode, encode_joint_states, encode_poses, encode_tf, floats, header
from .files import DEFAULT_MIN_FREE_BYTES, LogSetupError, WriteThroughFile, check_writable, log_file_path
from .run_info import make_run_info, run_info_message
from .steps import logged_steps
from .topics import TOPICS, WORLD, channel_metadata

log = logging.getLogger(__name__)
HELD_SIGNALS = {signal.SIGINT, signal.SIGTERM}  # held back while the main thread writes (RunLog._writing)

FORMAT_VERSION = "3"  # 2: /tf, /robot_description, /base_pose in frame world; 3: /trial counted
LIBRARY = "robustness_ros mcap_log"
DEFAULT_CHUNK_SIZE = 256 * 1024

# ---------------------------------------------------------------------------
# closing at interpreter exit (module docstring: why here and no signal handler)

_OPEN: weakref.WeakSet[RunLog] = weakref.WeakSet()


def _close_all() -> None:
    for run_log in list(_OPEN):
        try:
            run_log.close()
        except Exception:  # noqa: BLE001 - exiting anyway, never mask the real exit
            log.exception("closing log %s at exit failed", run_log.path)


atexit.register(_close_all)


# ---------------------------------------------------------------------------
# the run log


@dataclass
class LogStats:
    trials: int = 0
    uncounted: int = 0  # of them, trials that ran past a deciding failure (TrialOutcome.counted false)
    trajectories: int = 0
    steps: int = 0
    iterations: int = 0


class RunLog:
    """The MCAP log of one run (see the module docstring for topics, timeline and modes).

    ``RunLog(path, run_info, mode="trials", decimation=1, max_steps=100000)`` opens the file,
    writes the run info and flushes it, raising :class:`LogSetupError` at once if the file
    cannot be written. With ``mode="off"`` nothing is written and every method is a no-op.
    ``names`` are the disturbance dimensions every trial is logged with (default: the run
    info's ``disturbance_names``, which :func:`make_run_info` of an experiment fills in).
    Thread-safe. A write failure later in the run (disk full) does not stop the run: the
    log stops, ``error`` holds the exception and a warning is logged; the file keeps the
    chunks written before and :func:`~.recover.recover_log` makes it readable.
    """

    def __init__(self, path: str | os.PathLike | None, run_info: Mapping[str, Any] | None = None, mode: str = "trials",
                 decimation: int = 1, max_steps: int = 100000, *, chunk_size: int = DEFAULT_CHUNK_SIZE,
                 flush_interval: float = 2.0, trial_gap: float = 0.25, min_free_bytes: int = DEFAULT_MIN_FREE_BYTES,
                 start_time_ns: int | None = None, dt: float | None = None,
                 names: Sequence[str] | None = None, robot_description: str | None = None) -> None:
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
        self.names = [str(n) for n in (names if names is not None else (run_info or {}).get("disturbance_names", ()))]
        self.flush_interval = float(flush_interval)
        self.trial_gap_ns = int(round(trial_gap * 1e9))
        self.stats = LogStats()
        self.error: BaseException | None = None
        self.path: Path | None = None
        self._lock = threading.Lock()
        self._closed = mode == "off"
        self._file: WriteThroughFile | None = None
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
            self._file = WriteThroughFile(self.path)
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
                self._channels[topic] = self._writer.register_channel(topic, "cdr", schema_id, channel_metadata(topic))
            self._add("/run_info", self._cursor, encode(TOPICS["/run_info"], run_info_message(info, self._cursor)))
            self._cursor += 1_000_000
            if robot_description:
                self._add("/robot_description", self._cursor,
                          encode(TOPICS["/robot_description"], {"data": self._portable(robot_description)}))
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

    @contextlib.contextmanager
    def _writing(self):
        """The writer's lock, with SIGINT and SIGTERM held back meanwhile in the main thread (where
        Python raises KeyboardInterrupt, or a SIGTERM handler's SystemExit, at any bytecode: one
        landing inside the MCAP writer leaves a message half-added, and the finished file torn)."""
        main = threading.current_thread() is threading.main_thread()
        previous = signal.pthread_sigmask(signal.SIG_BLOCK, HELD_SIGNALS) if main else None
        try:
            with self._lock:
                yield
        finally:
            if main:
                signal.pthread_sigmask(signal.SIG_SETMASK, previous)

    def _portable(self, urdf: str) -> str:
        """The URDF with its meshes as package:// URIs, the meshes in no ament package copied
        beside the log (:mod:`.meshes`); as it was when that fails (the log goes on)."""
        from xml.etree.ElementTree import ParseError

        from .meshes import portable_description

        try:
            return portable_description(urdf, self.path.parent)
        except (OSError, ParseError) as exc:
            log.warning("log %s: meshes left as they were (%s)", self.path, exc)
            return urdf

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

    def trial(self, record: TrialRecord) -> None:
        """Log one finished trial: its disturbance, its trajectory (when the mode wants it and
        the result has one) and its outcome, with ``counted`` from the record (False for a
        trial that ran past its batch's deciding failure)."""
        if not self.enabled:
            return
        trial_id, result = int(record.trial_id), record.result
        normalized, physical = floats(record.normalized), floats(record.disturbance)
        if not len(normalized) == len(physical) == len(self.names):  # validate before writing anything
            raise ValueError(f"trial {trial_id}: {len(normalized)} normalised and {len(physical)} physical "
                             f"disturbance values, but the log has {len(self.names)} dimension names "
                             f"{self.names} (give RunLog names=, or run info made from the experiment)")
        traj = result.trajectory if self.wants_trajectory(result.recovered) else None
        if traj is not None and len(traj) == 0:
            traj = None
        frame = f"trial_{trial_id}"
        steps = None if traj is None else logged_steps(traj, trial_id, self.decimation, self.max_steps, self.dt)
        with self._writing():
            if not self.enabled:
                return
            try:
                start = self._cursor
                end = start
                if steps is not None:
                    start = self._cursor - min(0, int(steps.rel_ns[0]))
                    times = start + steps.rel_ns
                    end = int(times[-1])
                self._add("/disturbance", start, encode(TOPICS["/disturbance"], {
                    "header": header(start, frame), "names": self.names, "values": physical}))
                if steps is not None:
                    channel = self._channels["/joint_states"]
                    add = self._writer.add_message
                    joint_states = encode_joint_states(times, frame, steps.names, steps.position, steps.velocity,
                                                       steps.effort)
                    for ts, data in zip(times.tolist(), joint_states, strict=True):
                        add(channel, ts, data, ts)
                    if steps.base_pose is not None:
                        channel = self._channels["/base_pose"]
                        for ts, data in zip(times.tolist(), encode_poses(times, WORLD, steps.base_pose), strict=True):
                            add(channel, ts, data, ts)
                    if steps.link_transforms is not None:
                        channel = self._channels["/tf"]
                        tf = encode_tf(times, steps.link_parents, steps.links, steps.link_transforms)
                        for ts, data in zip(times.tolist(), tf, strict=True):
                            add(channel, ts, data, ts)
                    self.stats.trajectories += 1
                    self.stats.steps += len(times)
                self._add("/trial", end, encode(TOPICS["/trial"], {
                    "header": header(start, frame), "trial_id": trial_id, "iteration": int(record.iteration),
                    "radius": float(record.radius), "names": self.names, "normalized": normalized,
                    "physical": physical, "recovered": bool(result.recovered), "reason": str(result.reason),
                    "sim_duration": float(result.sim_duration), "wall_duration": float(result.wall_duration),
                    "phase": str(record.phase), "counted": bool(record.counted)}))
                self._cursor = end + (self.trial_gap_ns if steps is not None else 1_000_000)
                self.stats.trials += 1
                self.stats.uncounted += not record.counted
                self._maybe_flush()
            except OSError as exc:
                self._failed(exc)

    def iteration(self, record: IterationRecord) -> None:
        """Log one finished bisection iteration (the bracket after it)."""
        it = int(record.iteration)
        if self._record("/iteration", f"iteration_{it}", {
                "iteration": it, "radius": float(record.radius), "radius_lower": float(record.radius_lower),
                "radius_upper": float(record.radius_upper), "samples_done": int(record.samples_done),
                "samples_total": int(record.samples_total), "failures": int(record.failures),
                "all_recovered": bool(record.all_recovered), "phase": str(record.phase)}):
            self.stats.iterations += 1

    def summary(self, fields: Mapping[str, Any]) -> None:
        """Log the run's result once, at its end: ``fields`` of ``robustness_interfaces/MinRadSummary``
        (all but the header)."""
        self._record("/summary", "run", fields)

    def _record(self, topic: str, frame: str, fields: Mapping[str, Any]) -> bool:
        """Write one record message now and flush (a record is a natural checkpoint); False
        when the log is off, closed or failed."""
        if not self.enabled:
            return False
        with self._writing():
            if not self.enabled:
                return False
            try:
                stamp = self._cursor
                self._add(topic, stamp, encode(TOPICS[topic], {"header": header(stamp, frame), **fields}))
                self._cursor += 1_000_000
                self._writer.flush()
                return True
            except OSError as exc:
                self._failed(exc)
                return False

    def flush(self) -> None:
        """Close the chunk in progress and write it through to the OS."""
        with self._writing():
            if self.enabled:
                try:
                    self._writer.flush()
                except OSError as exc:
                    self._failed(exc)

    def close(self) -> None:
        """Finalise the file (summary and indexes). Idempotent; never raises on write errors
        (they end up in ``error``)."""
        with self._writing():
            if self._closed:
                return
            try:
                self._writer.finish()
                self._file.close()
            except OSError as exc:
                self._failed(exc)
            self._closed = True
            _OPEN.discard(self)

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
        """A log for an experiment's ``log`` section (:class:`~robustness_ros.core.model.experiment.LogConfig`);
        pass ``dt=experiment.system.dt`` so decimation is by time (:func:`~.steps.kept_indices`)."""
        return cls.create(directory or config.directory, run_info, config.mode, config.decimation, config.max_steps,
                          **kwargs)

    @classmethod
    def for_experiment(cls, experiment, run_info: Mapping[str, Any] | None = None,
                       directory: str | os.PathLike | None = None, **kwargs) -> RunLog:
        """The log of a run of ``experiment`` as its ``log`` section says (mode, decimation by
        time with the experiment's ``system.dt``, max_steps, directory), named by
        :func:`log_file_path`, its trials named by the experiment's disturbance space;
        ``run_info`` defaults to :func:`make_run_info` of it."""
        kwargs.setdefault("dt", experiment.system.dt)
        kwargs.setdefault("names", experiment.space.names)
        info = run_info if run_info is not None else make_run_info(experiment)
        return cls.from_config(experiment.log, info, directory, **kwargs)

