"""CDR (little endian, as ROS 2 writes it) encoding and decoding of the logged messages.

Low-rate records (run info, disturbances, outcomes, iterations) go through mcap_ros2's
generic encoder (:func:`encode`). The per-step messages (``sensor_msgs/JointState``,
``geometry_msgs/PoseStamped``, ``tf2_msgs/TFMessage``) are the bulk of a log: their byte
layout is built once per trial and filled in with numpy (:func:`encode_joint_states`,
:func:`encode_poses`, :func:`encode_tf`), and the reader decodes them with the matching fast
decoders (:func:`decode_joint_state`, :func:`decode_pose_stamped`, :func:`decode_tf`). The schema tests check every fast path byte for byte
against the generic encoder.
"""

from __future__ import annotations

import struct
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from . import schemas as ros2_schemas

CDR_LE = b"\x00\x01\x00\x00"  # CDR encapsulation header, little endian


# ---------------------------------------------------------------------------
# encoding


class _Template:
    """Builds a CDR byte template, remembering where the variable parts go."""

    def __init__(self) -> None:
        self.buf = bytearray(CDR_LE)

    @property
    def offset(self) -> int:  # alignment is relative to the end of the encapsulation header
        return len(self.buf) - 4

    def align(self, n: int) -> None:
        self.buf += b"\x00" * (-self.offset % n)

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

    def rows(self, count: int) -> np.ndarray:
        """``count`` copies of the template, one message per row, to fill in."""
        return np.tile(np.frombuffer(bytes(self.buf), dtype=np.uint8), (count, 1))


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
    cdr = _Template()
    stamp_at = cdr.reserve(8, 4)
    cdr.string(frame_id)
    cdr.u32(n)
    for name in names:
        cdr.string(name)
    pos_at = cdr.f64_sequence(n)
    vel_at = cdr.f64_sequence(n)
    eff_at = cdr.f64_sequence(n_eff)
    matrix = cdr.rows(len(log_times))
    matrix[:, stamp_at:stamp_at + 8] = _stamps(log_times)
    if n:
        _fill(matrix, pos_at, position)
        _fill(matrix, vel_at, velocity)
        if n_eff:
            _fill(matrix, eff_at, effort)
    return [row.tobytes() for row in matrix]


def encode_poses(log_times: np.ndarray, frame_id: str, base_pose: np.ndarray) -> list[bytes]:
    """CDR bytes of one ``geometry_msgs/PoseStamped`` per row of ``(x, y, z, qx, qy, qz, qw)``."""
    cdr = _Template()
    stamp_at = cdr.reserve(8, 4)
    cdr.string(frame_id)
    pose_at = cdr.reserve(7 * 8, 8)
    matrix = cdr.rows(len(log_times))
    matrix[:, stamp_at:stamp_at + 8] = _stamps(log_times)
    _fill(matrix, pose_at, base_pose)
    return [row.tobytes() for row in matrix]


def encode_tf(log_times: np.ndarray, parents: Sequence[str], children: Sequence[str],
              transforms: np.ndarray) -> list[bytes]:
    """CDR bytes of one ``tf2_msgs/TFMessage`` per row: transform ``k`` of row ``i`` is
    ``children[k]`` in ``parents[k]`` at ``log_times[i]``, ``transforms[i, k]`` its
    ``(x, y, z, qx, qy, qz, qw)``."""
    cdr = _Template()
    cdr.u32(len(children))
    stamps, values = [], []
    for parent, child in zip(parents, children, strict=True):
        stamps.append(cdr.reserve(8, 4))
        cdr.string(parent)
        cdr.string(child)
        values.append(cdr.reserve(7 * 8, 8))
    matrix = cdr.rows(len(log_times))
    stamp = _stamps(log_times)
    for k, (at_stamp, at_values) in enumerate(zip(stamps, values, strict=True)):
        matrix[:, at_stamp:at_stamp + 8] = stamp
        _fill(matrix, at_values, transforms[:, k])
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


def header(log_time: int, frame_id: str = "") -> dict:
    """A ``std_msgs/Header`` dict stamped ``log_time`` (ns)."""
    return {"stamp": {"sec": int(log_time // 1_000_000_000), "nanosec": int(log_time % 1_000_000_000)},
            "frame_id": frame_id}


def floats(values) -> list[float]:
    """A ``float64[]`` field from any array-like (``None``: empty)."""
    return [float(v) for v in np.asarray(values, dtype=float).ravel()] if values is not None else []


# ---------------------------------------------------------------------------
# decoding of the per-step messages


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


def decode_tf(data: bytes) -> tuple[int, list[str], list[str], np.ndarray]:
    """CDR ``tf2_msgs/TFMessage`` -> (stamp ns of the first transform, parent frames, child
    frames, (L, 7) transforms)."""
    c = _Cursor(data)
    stamp, parents, children, rows = 0, [], [], []
    for k in range(c.u32()):
        t = c.stamp_ns()
        stamp = t if k == 0 else stamp
        parents.append(c.string())
        children.append(c.string())
        rows.append(c.f64s(7))
    return stamp, parents, children, np.array(rows).reshape(len(rows), 7)
