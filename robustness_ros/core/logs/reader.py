"""Reading MCAP run logs (no ROS needed): :func:`open_log` and :class:`LogFile`.

``open_log(path)`` checks the file and reads its records (run info, trials, iterations);
``LogFile.trajectory(k)`` reads trial ``k``'s trajectory back as a
:class:`~robustness_ros.core.model.system.Trajectory`; ``LogFile.joint_states(k)`` yields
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
from .cdr import decode_joint_state, decode_pose_stamped, decode_tf
from .topics import RECORD_TOPICS, WORLD

MAGIC = b"\x89MCAP0\r\n"


def _plain(value):
    """A decoded message field as plain Python (lists of floats, ints, strings)."""
    if isinstance(value, (str, bool, int, float)):
        return value
    return [_plain(v) for v in value]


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
    warnings: list[str] = field(default_factory=list)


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
    phase: str = ""  # the step of the run that simulated it (empty in logs written before phases)
    counted: bool = True  # False: run past its batch's deciding failure, in no count or radius (format 3)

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
    phase: str = ""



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


READ_ERRORS = (ValueError, KeyError, IndexError, struct.error, EOFError, zlib.error, UnicodeDecodeError,
                RuntimeError, AssertionError, TypeError, OSError)


def mcap_errors() -> tuple[type[BaseException], ...]:
    """Every exception reading a damaged MCAP file can raise (mcap, zstd, the CDR decoders)."""
    from mcap.exceptions import McapError

    try:
        import zstandard

        return (McapError, zstandard.ZstdError, *READ_ERRORS)
    except ImportError:  # pragma: no cover
        return (McapError, *READ_ERRORS)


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
        errors = mcap_errors()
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
        self.result: dict | None = None  # the run's /summary (None: the run did not finish, or an older log)
        self.robot_description = ""  # the simulated robot's URDF ("" for systems without one, older logs)
        topics = [t for t in RECORD_TOPICS if t in self.topics and t != "/disturbance"]
        for _, channel, message, m in self._reader.iter_decoded_messages(topics=topics):
            if channel.topic == "/run_info":
                self.run_info = RunInfo(
                    experiment=m.experiment, experiment_yaml=m.experiment_yaml,
                    parameters=dict(zip(m.parameter_names, (float(v) for v in m.parameter_values), strict=False)),
                    seed=int(m.seed), package_version=m.package_version, command=m.command,
                    start_ns=message.log_time, warnings=list(getattr(m, "warnings", [])))
            elif channel.topic == "/trial":
                stamp = m.header.stamp
                self.trials.append(TrialInfo(
                    trial_id=int(m.trial_id), iteration=int(m.iteration), radius=float(m.radius), names=list(m.names),
                    normalized=np.asarray(m.normalized, dtype=float), physical=np.asarray(m.physical, dtype=float),
                    recovered=bool(m.recovered), reason=m.reason, sim_duration=float(m.sim_duration),
                    wall_duration=float(m.wall_duration), start_ns=stamp.sec * 1_000_000_000 + stamp.nanosec,
                    end_ns=message.log_time, phase=str(getattr(m, "phase", "")),
                    counted=bool(getattr(m, "counted", True))))
            elif channel.topic == "/iteration":
                self.iterations.append(IterationInfo(
                    iteration=int(m.iteration), radius=float(m.radius), radius_lower=float(m.radius_lower),
                    radius_upper=float(m.radius_upper), samples_done=int(m.samples_done),
                    samples_total=int(m.samples_total), failures=int(m.failures), all_recovered=bool(m.all_recovered),
                    phase=str(getattr(m, "phase", ""))))
            elif channel.topic == "/robot_description":
                self.robot_description = m.data
            elif channel.topic == "/summary":
                self.result = {k: _plain(getattr(m, k)) for k in m.__slots__ if k != "header"}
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
                except mcap_errors() as exc:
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
        except mcap_errors() as exc:
            raise _corrupt(self.path, exc) from None

    def joint_states(self, trial_id: int) -> Iterator[tuple[float, list[str], np.ndarray, np.ndarray, np.ndarray]]:
        """Yield ``(t, names, position, velocity, effort)`` for each recorded step of a trial,
        ``t`` in simulated seconds since the disturbance (effort is empty when not logged)."""
        frame = None
        for info, message in self._iter_topic("/joint_states", trial_id):
            frame = frame or f"trial_{info.trial_id}"
            try:
                stamp, frame_id, names, pos, vel, eff = decode_joint_state(message.data)
            except READ_ERRORS as exc:
                raise _corrupt(self.path, exc) from None
            if frame_id == frame:
                yield (stamp - info.start_ns) / 1e9, names, pos, vel, eff

    def base_poses(self, trial_id: int) -> Iterator[tuple[float, np.ndarray]]:
        """Yield ``(t, (x, y, z, qx, qy, qz, qw))`` for each recorded step with a base pose."""
        for info, message in self._iter_topic("/base_pose", trial_id):
            try:
                stamp, frame_id, pose = decode_pose_stamped(message.data)
            except READ_ERRORS as exc:
                raise _corrupt(self.path, exc) from None
            if frame_id in (WORLD, f"trial_{info.trial_id}"):  # logs before format 2 named the trial
                yield (stamp - info.start_ns) / 1e9, pose

    def transforms(self, trial_id: int) -> Iterator[tuple[float, list[str], list[str], np.ndarray]]:
        """Yield ``(t, parent frames, child frames, (L, 7) transforms)`` for each recorded
        step of a trial that has link frames (``/tf``)."""
        for info, message in self._iter_topic("/tf", trial_id):
            try:
                stamp, parents, children, transforms = decode_tf(message.data)
            except READ_ERRORS as exc:
                raise _corrupt(self.path, exc) from None
            yield (stamp - info.start_ns) / 1e9, parents, children, transforms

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
        frames = {x: step for x, *step in self.transforms(trial_id)}
        links = parents = transforms = None
        if frames and all(x in frames for x in t):
            parents, links = frames[t[0]][0], frames[t[0]][1]
            transforms = np.array([frames[x][2] for x in t])
        return Trajectory(t=t, names=list(names), position=position, velocity=velocity, base_pose=base_pose,
                          effort=effort, links=links, link_parents=parents, link_transforms=transforms)

    # -- lifecycle

    def close(self) -> None:
        fh = getattr(self, "_fh", None)
        if fh is not None and not fh.closed:
            fh.close()

    def __enter__(self) -> LogFile:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

