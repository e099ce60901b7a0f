"""Reading MCAP run logs written by :mod:`robustness_ros.core.mcap_log` (no ROS needed).

``open_log(path)`` checks the file and reads its records (run info, trials, iterations);
``LogFile.trajectory(k)`` reads trial ``k``'s trajectory back as a
:class:`~robustness_ros.core.system.Trajectory`; ``LogFile.joint_states(k)`` yields
``(t, names, position, velocity, effort)`` per recorded step with ``t`` the simulated time
since the disturbance (what a replay node publishes, at that pace).

Every problem with the input (missing file, not MCAP, truncated, corrupt, not a
robustness_ros log) raises :class:`LogReadError`, a ``ValueError`` whose message names the
file and says what is wrong (and, for a truncated file, to run ``robustness recover``).
"""

from __future__ import annotations

import bisect
import os
import struct
import zlib
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..model.system import Trajectory
from .writer import RECORD_TOPICS

MAGIC = b"\x89MCAP0\r\n"


class LogReadError(ValueError):
    """A log file cannot be read; the message names the file and the problem."""


@dataclass
class RunInfo:
    experiment: str = ""
    experiment_yaml: str = ""
    parameters: dict[str, float] = field(default_factory=dict)
    seed: int = 0
    package_version: str = ""
    command: str = ""
    start_ns: int = 0


@dataclass
class TrialInfo:
    trial_id: int
    iteration: int
    radius: float
    names: list[str]
    normalized: np.ndarray
    physical: np.ndarray
    recovered: bool
    reason: str
    sim_duration: float
    wall_duration: float
    start_ns: int  # the trial's time origin on the log timeline (header.stamp)
    end_ns: int    # log time of the outcome, the trial's last instant

    @property
    def outcome(self) -> str:
        return "recovered" if self.recovered else (self.reason or "failed")


@dataclass
class IterationInfo:
    iteration: int
    radius: float
    radius_lower: float
    radius_upper: float
    samples_done: int
    samples_total: int
    failures: int
    all_recovered: bool


# ---------------------------------------------------------------------------
# fast CDR decoding of the per-step messages (little-endian CDR, as written)


class _Cursor:
    __slots__ = ("data", "pos")

    def __init__(self, data: bytes) -> None:
        if data[:2] not in (b"\x00\x01", b"\x00\x03"):
            raise ValueError("not little-endian CDR")
        self.data = data
        self.pos = 4

    def align(self, n: int) -> None:
        self.pos += -(self.pos - 4) % n

    def u32(self) -> int:
        self.align(4)
        (value,) = struct.unpack_from("<I", self.data, self.pos)
        self.pos += 4
        return value

    def i32(self) -> int:
        self.align(4)
        (value,) = struct.unpack_from("<i", self.data, self.pos)
        self.pos += 4
        return value

    def string(self) -> str:
        n = self.u32()
        value = self.data[self.pos:self.pos + n - 1].decode()
        self.pos += n
        return value

    def f64s(self, n: int | None = None) -> np.ndarray:
        if n is None:
            n = self.u32()
        if n == 0:
            return np.empty(0)
        self.align(8)
        values = np.frombuffer(self.data, dtype="<f8", count=n, offset=self.pos)
        self.pos += 8 * n
        return values

    def stamp_ns(self) -> int:
        sec = self.i32()
        nanosec = self.u32()
        return sec * 1_000_000_000 + nanosec


def decode_joint_state(data: bytes) -> tuple[int, str, list[str], np.ndarray, np.ndarray, np.ndarray]:
    """CDR ``sensor_msgs/JointState`` -> (stamp ns, frame_id, names, position, velocity, effort)."""
    c = _Cursor(data)
    stamp = c.stamp_ns()
    frame = c.string()
    names = [c.string() for _ in range(c.u32())]
    return stamp, frame, names, c.f64s(), c.f64s(), c.f64s()


def decode_pose_stamped(data: bytes) -> tuple[int, str, np.ndarray]:
    """CDR ``geometry_msgs/PoseStamped`` -> (stamp ns, frame_id, (x, y, z, qx, qy, qz, qw))."""
    c = _Cursor(data)
    stamp = c.stamp_ns()
    frame = c.string()
    return stamp, frame, c.f64s(7)


# ---------------------------------------------------------------------------
# opening


def _check_file(path: Path) -> None:
    if not path.exists():
        raise LogReadError(f"{path}: no such file")
    if path.is_dir():
        if (path / "index.yaml").is_file():
            raise LogReadError(f"{path}: is an optimisation log directory; give one of its candidate-*.mcap files")
        raise LogReadError(f"{path}: is a directory, not an MCAP log file")
    size = path.stat().st_size
    with path.open("rb") as fh:
        head = fh.read(len(MAGIC))
        if head != MAGIC:
            what = "it is empty" if size == 0 else f"it starts with {head[:8]!r}"
            raise LogReadError(f"{path}: not an MCAP file ({what})")
        fh.seek(max(0, size - len(MAGIC)))
        tail = fh.read(len(MAGIC))
    if size < 2 * len(MAGIC) + 20 or tail != MAGIC:
        raise LogReadError(
            f"{path}: truncated MCAP file (no footer: its writer did not finish, e.g. it was killed); "
            f"run `robustness recover {path}` to rebuild it from its complete chunks")


def _corrupt(path: Path, exc: BaseException) -> LogReadError:
    return LogReadError(f"{path}: corrupt MCAP file ({type(exc).__name__}: {exc}); "
                        f"`robustness recover {path}` may save the readable part")


_READ_ERRORS = (ValueError, KeyError, IndexError, struct.error, EOFError, zlib.error, UnicodeDecodeError,
                RuntimeError, AssertionError, TypeError, OSError)


def _mcap_errors():
    from mcap.exceptions import McapError

    try:
        import zstandard

        return (McapError, zstandard.ZstdError, *_READ_ERRORS)
    except ImportError:  # pragma: no cover
        return (McapError, *_READ_ERRORS)


def open_log(path: str | os.PathLike) -> LogFile:
    """Open and check a run log; raises :class:`LogReadError` for any bad input."""
    return LogFile(path)


class LogFile:
    """A run log opened for reading (a context manager; reads the records on open)."""

    def __init__(self, path: str | os.PathLike) -> None:
        from mcap.reader import make_reader
        from mcap_ros2.decoder import DecoderFactory

        self.path = Path(path)
        _check_file(self.path)
        self._fh = self.path.open("rb")
        errors = _mcap_errors()
        try:
            self._reader = make_reader(self._fh, validate_crcs=True, decoder_factories=[DecoderFactory()])
            self.header = self._reader.get_header()
            summary = self._reader.get_summary()
            if summary is None:
                raise LogReadError(f"{self.path}: MCAP file without a summary section; "
                                   f"run `robustness recover {self.path}` to rebuild one")
            self.summary = summary
            self.topics = {c.topic: summary.schemas[c.schema_id].name if c.schema_id else ""
                           for c in summary.channels.values()}
            self.metadata: dict[str, str] = {}
            for record in self._reader.iter_metadata():
                if record.name == "robustness_ros":
                    self.metadata = dict(record.metadata)
            if "/run_info" not in self.topics:
                raise LogReadError(f"{self.path}: not a robustness_ros run log (no /run_info topic; "
                                   f"topics: {sorted(self.topics) or 'none'})")
            self._read_records()
        except LogReadError:
            self.close()
            raise
        except errors as exc:
            self.close()
            raise _corrupt(self.path, exc) from None

    def _read_records(self) -> None:
        self.run_info = RunInfo()
        self.trials: list[TrialInfo] = []
        self.iterations: list[IterationInfo] = []
        topics = [t for t in RECORD_TOPICS if t in self.topics and t != "/disturbance"]
        for _, channel, message, m in self._reader.iter_decoded_messages(topics=topics):
            if channel.topic == "/run_info":
                self.run_info = RunInfo(
                    experiment=m.experiment, experiment_yaml=m.experiment_yaml,
                    parameters=dict(zip(m.parameter_names, (float(v) for v in m.parameter_values), strict=False)),
                    seed=int(m.seed), package_version=m.package_version, command=m.command,
                    start_ns=message.log_time)
            elif channel.topic == "/trial":
                stamp = m.header.stamp
                self.trials.append(TrialInfo(
                    trial_id=int(m.trial_id), iteration=int(m.iteration), radius=float(m.radius), names=list(m.names),
                    normalized=np.asarray(m.normalized, dtype=float), physical=np.asarray(m.physical, dtype=float),
                    recovered=bool(m.recovered), reason=m.reason, sim_duration=float(m.sim_duration),
                    wall_duration=float(m.wall_duration), start_ns=stamp.sec * 1_000_000_000 + stamp.nanosec,
                    end_ns=message.log_time))
            elif channel.topic == "/iteration":
                self.iterations.append(IterationInfo(
                    iteration=int(m.iteration), radius=float(m.radius), radius_lower=float(m.radius_lower),
                    radius_upper=float(m.radius_upper), samples_done=int(m.samples_done),
                    samples_total=int(m.samples_total), failures=int(m.failures), all_recovered=bool(m.all_recovered)))
        self.trials.sort(key=lambda t: t.end_ns)
        self._ends = [t.end_ns for t in self.trials]
        self._by_id = {t.trial_id: i for i, t in enumerate(self.trials)}
        self._traj_counts: dict[int, int] | None = None

    # -- summaries

    @property
    def mode(self) -> str:
        return self.metadata.get("log_mode", "")

    @property
    def decimation(self) -> int:
        return int(self.metadata.get("decimation", 1))

    def message_counts(self) -> dict[str, int]:
        stats = self.summary.statistics
        counts = stats.channel_message_counts if stats else {}
        return {c.topic: int(counts.get(cid, 0)) for cid, c in self.summary.channels.items()}

    def outcomes_by_reason(self) -> Counter:
        return Counter(t.outcome for t in self.trials)

    def radius_history(self) -> list[IterationInfo]:
        return list(self.iterations)

    def trial(self, trial_id: int) -> TrialInfo:
        try:
            return self.trials[self._by_id[int(trial_id)]]
        except (KeyError, ValueError, TypeError):
            ids = sorted(self._by_id)
            shown = f"{ids[0]}..{ids[-1]}" if ids else "none"
            raise LogReadError(f"{self.path}: no trial {trial_id!r} in this log (trial ids: {shown})") from None

    def trajectory_steps(self) -> dict[int, int]:
        """trial id -> number of recorded /joint_states steps (trials without a trajectory: 0)."""
        if self._traj_counts is None:
            counts = dict.fromkeys(self._by_id, 0)
            if "/joint_states" in self.topics:
                try:
                    for _, _, message in self._reader.iter_messages(topics=["/joint_states"], log_time_order=False):
                        i = bisect.bisect_left(self._ends, message.log_time)
                        if i < len(self.trials):
                            counts[self.trials[i].trial_id] += 1
                except _mcap_errors() as exc:
                    raise _corrupt(self.path, exc) from None
            self._traj_counts = counts
        return self._traj_counts

    # -- trajectories

    def _window(self, trial_id: int) -> tuple[TrialInfo, int, int]:
        info = self.trial(trial_id)
        i = self._by_id[info.trial_id]
        lo = self.trials[i - 1].end_ns + 1 if i > 0 else 0
        return info, lo, info.end_ns + 1

    def _iter_topic(self, topic: str, trial_id: int):
        info, lo, hi = self._window(trial_id)
        if topic not in self.topics:
            return
        try:
            for _, _, message in self._reader.iter_messages(topics=[topic], starting_at=lo, ending_before=hi):
                yield info, message
        except _mcap_errors() as exc:
            raise _corrupt(self.path, exc) from None

    def joint_states(self, trial_id: int) -> Iterator[tuple[float, list[str], np.ndarray, np.ndarray, np.ndarray]]:
        """Yield ``(t, names, position, velocity, effort)`` for each recorded step of a trial,
        ``t`` in simulated seconds since the disturbance (effort is empty when not logged)."""
        frame = None
        for info, message in self._iter_topic("/joint_states", trial_id):
            frame = frame or f"trial_{info.trial_id}"
            try:
                stamp, frame_id, names, pos, vel, eff = decode_joint_state(message.data)
            except _READ_ERRORS as exc:
                raise _corrupt(self.path, exc) from None
            if frame_id == frame:
                yield (stamp - info.start_ns) / 1e9, names, pos, vel, eff

    def base_poses(self, trial_id: int) -> Iterator[tuple[float, np.ndarray]]:
        """Yield ``(t, (x, y, z, qx, qy, qz, qw))`` for each recorded step with a base pose."""
        for info, message in self._iter_topic("/base_pose", trial_id):
            try:
                stamp, frame_id, pose = decode_pose_stamped(message.data)
            except _READ_ERRORS as exc:
                raise _corrupt(self.path, exc) from None
            if frame_id == f"trial_{info.trial_id}":
                yield (stamp - info.start_ns) / 1e9, pose

    def trajectory(self, trial_id: int) -> Trajectory:
        """Trial ``trial_id``'s recorded trajectory. Raises :class:`LogReadError` when the log
        has none for it (say why: the log mode, or a trial that recovered in mode failures)."""
        info = self.trial(trial_id)
        steps = list(self.joint_states(trial_id))
        if not steps:
            why = ""
            if self.mode == "trials":
                why = " (the log mode 'trials' records no trajectories)"
            elif self.mode == "failures" and info.recovered:
                why = " (the trial recovered and the log mode 'failures' keeps failed trials only)"
            raise LogReadError(f"{self.path}: trial {trial_id} has no recorded trajectory{why}")
        names = steps[0][1]
        t = np.array([s[0] for s in steps])
        position = np.array([s[2] for s in steps]).reshape(len(t), len(names))
        velocity = np.array([s[3] for s in steps]).reshape(len(t), len(names))
        effort = None
        if all(len(s[4]) == len(names) for s in steps) and names:
            effort = np.array([s[4] for s in steps]).reshape(len(t), len(names))
        poses = dict(self.base_poses(trial_id))
        base_pose = np.array([poses[x] for x in t]) if poses and all(x in poses for x in t) else None
        return Trajectory(t=t, names=list(names), position=position, velocity=velocity, base_pose=base_pose,
                          effort=effort)

    # -- lifecycle

    def close(self) -> None:
        fh = getattr(self, "_fh", None)
        if fh is not None and not fh.closed:
            fh.close()

    def __enter__(self) -> LogFile:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# ---------------------------------------------------------------------------
# salvage (for recover_log)


def salvage_records(path: str | os.PathLike, stats: dict | None = None) -> Iterator:
    """Stream every complete record of a possibly truncated MCAP file, in file order.

    Yields ``Header``, ``Schema``, ``Channel``, ``Message`` and ``Metadata`` records (those
    inside chunks unpacked), stopping quietly at the torn tail or at the first damaged
    chunk. ``stats``, when given, is filled with ``chunks`` (complete chunks read),
    ``dropped_bytes`` (after the last good record) and ``complete`` (the file had its
    footer). Raises :class:`LogReadError` at once when the file is missing or not MCAP."""
    from mcap.records import Chunk, DataEnd, Footer, Header, Message, Metadata
    from mcap.stream_reader import StreamReader, breakup_chunk

    path = Path(path)
    if not path.exists():
        raise LogReadError(f"{path}: no such file")
    if path.is_dir():
        raise LogReadError(f"{path}: is a directory, not an MCAP log file")
    size = path.stat().st_size
    with path.open("rb") as fh:
        head = fh.read(len(MAGIC))
        if head != MAGIC:
            what = "it is empty" if size == 0 else f"it starts with {head[:8]!r}"
            raise LogReadError(f"{path}: not an MCAP file ({what}), nothing to recover")
    stats = {} if stats is None else stats
    stats.update(chunks=0, dropped_bytes=0, complete=False)
    return _salvage(path, size, stats, (Chunk, DataEnd, Footer, Header, Message, Metadata), StreamReader, breakup_chunk)


def _salvage(path, size, stats, kinds, StreamReader, breakup_chunk):  # noqa: N803 - classes passed in
    Chunk, DataEnd, Footer, Header, Message, Metadata = kinds  # noqa: N806
    from mcap.records import Channel, Schema

    errors = _mcap_errors()
    with path.open("rb") as fh:
        records = StreamReader(fh, emit_chunks=True, record_size_limit=size).records
        good_end = len(MAGIC)
        seen_header = False
        while True:
            try:
                record = next(records)
            except StopIteration:
                break
            except errors:  # the torn tail
                break
            if isinstance(record, Header):
                seen_header = True
                yield record
            elif isinstance(record, Chunk):
                try:
                    inner = breakup_chunk(record, validate_crc=True)
                except errors:
                    break  # a damaged chunk: keep what came before it
                stats["chunks"] += 1
                yield from (r for r in inner if isinstance(r, (Schema, Channel, Message)))
            elif isinstance(record, (Schema, Channel, Message, Metadata)):
                yield record
            elif isinstance(record, DataEnd):
                good_end = fh.tell()
                fh.seek(0, os.SEEK_END)
                tail_ok = size >= good_end + len(MAGIC)
                fh.seek(size - len(MAGIC))
                stats["complete"] = tail_ok and fh.read(len(MAGIC)) == MAGIC
                if stats["complete"]:
                    good_end = size
                break  # the summary only repeats what the data section had
            elif isinstance(record, Footer):
                stats["complete"] = True
                good_end = size
                break
            good_end = fh.tell()
        if not seen_header:
            raise LogReadError(f"{path}: MCAP file without a readable header, nothing to recover")
        stats["dropped_bytes"] = max(0, size - good_end)
