"""ROS 2 message definitions for MCAP logs, without ROS.

MCAP files of the ``ros2`` profile carry each channel's schema as ``ros2msg`` text: the
message's own ``.msg`` definition followed by every type it depends on, each after a
separator line of 80 ``=`` and a ``MSG: pkg/Type`` line (the format rosbag2 writes and
rosbags, Foxglove and ``ros2 bag`` read).

Two sources, one of truth each:

* the standard types (``sensor_msgs/JointState``, ``geometry_msgs/PoseStamped``,
  ``tf2_msgs/TFMessage``, ``std_msgs/String`` and their dependencies) are embedded below
  verbatim as the ROS 2 Jazzy definitions (a test compares them with the installed
  ``share/<pkg>/msg/*.msg`` files when those are present);
* this project's own types (``robustness_interfaces/*``) are read at run time from the
  ``robustness_interfaces/msg/*.msg`` files of the source tree, or, in an installed
  package, from ``share/robustness_interfaces/msg`` of a prefix on ``AMENT_PREFIX_PATH``.
"""

from __future__ import annotations

import os
import re
import sys
from functools import cache
from pathlib import Path

SEPARATOR = "=" * 80
INTERFACES_PACKAGE = "robustness_interfaces"
SOURCE_MSG_DIR = Path(__file__).resolve().parents[3] / INTERFACES_PACKAGE / "msg"

PRIMITIVES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
})

# Verbatim ROS 2 Jazzy definitions (common_interfaces, rcl_interfaces, geometry2's tf2_msgs), keyed "pkg/Type".
STANDARD_DEFINITIONS: dict[str, str] = {
    "builtin_interfaces/Time": """\
# This message communicates ROS Time defined here:
# https://design.ros2.org/articles/clock_and_time.html

# The seconds component, valid over all int32 values.
int32 sec

# The nanoseconds component, valid in the range [0, 1e9), to be added to the seconds component.\x20
# e.g.
# The time -1.7 seconds is represented as {sec: -2, nanosec: 3e8}
# The time 1.7 seconds is represented as {sec: 1, nanosec: 7e8}
uint32 nanosec
""",
    "std_msgs/Header": """\
# Standard metadata for higher-level stamped data types.
# This is generally used to communicate timestamped data
# in a particular coordinate frame.

# Two-integer timestamp that is expressed as seconds and nanoseconds.
builtin_interfaces/Time stamp

# Transform frame with which this data is associated.
string frame_id
""",
    "sensor_msgs/JointState": """\
# This is a message that holds data to describe the state of a set of torque controlled joints.
#
# The state of each joint (revolute or prismatic) is defined by:
#  * the position of the joint (rad or m),
#  * the velocity of the joint (rad/s or m/s) and
#  * the effort that is applied in the joint (Nm or N).
#
# Each joint is uniquely identified by its name
# The header specifies the time at which the joint states were recorded. All the joint states
# in one message have to be recorded at the same time.
#
# This message consists of a multiple arrays, one for each part of the joint state.
# The goal is to make each of the fields optional. When e.g. your joints have no
# effort associated with them, you can leave the effort array empty.
#
# All arrays in this message should have the same size, or be empty.
# This is the only way to uniquely associate the joint name with the correct
# states.

std_msgs/Header header

string[] name
float64[] position
float64[] velocity
float64[] effort
""",
    "geometry_msgs/Point": """\
# This contains the position of a point in free space
float64 x
float64 y
float64 z
""",
    "geometry_msgs/Quaternion": """\
# This represents an orientation in free space in quaternion form.

float64 x 0
float64 y 0
float64 z 0
float64 w 1
""",
    "geometry_msgs/Pose": """\
# A representation of pose in free space, composed of position and orientation.

Point position
Quaternion orientation
""",
    "geometry_msgs/PoseStamped": """\
# A Pose with reference coordinate frame and timestamp

std_msgs/Header header
Pose pose
""",
    "geometry_msgs/Vector3": """\
# This represents a vector in free space.

# This is semantically different than a point.
# A vector is always anchored at the origin.
# When a transform is applied to a vector, only the rotational component is applied.

float64 x
float64 y
float64 z
""",
    "geometry_msgs/Transform": """\
# This represents the transform between two coordinate frames in free space.

Vector3 translation
Quaternion rotation
""",
    "geometry_msgs/TransformStamped": """\
# This expresses a transform from coordinate frame header.frame_id
# to the coordinate frame child_frame_id at the time of header.stamp
#
# This message is mostly used by the
# <a href="https://docs.ros.org/en/rolling/p/tf2/">tf2</a> package.
# See its documentation for more information.
#
# The child_frame_id is necessary in addition to the frame_id
# in the Header to communicate the full reference for the transform
# in a self contained message.

# The frame id in the header is used as the reference frame of this transform.
std_msgs/Header header

# The frame id of the child frame to which this transform points.
string child_frame_id

# Translation and rotation in 3-dimensions of child_frame_id from header.frame_id.
Transform transform
""",
    "tf2_msgs/TFMessage": """\
geometry_msgs/TransformStamped[] transforms
""",
    "std_msgs/String": """\
# This was originally provided as an example message.
# It is deprecated as of Foxy
# It is recommended to create your own semantically meaningful message.
# However if you would like to continue using this please use the equivalent in example_msgs.

string data
""",
}


class SchemaError(RuntimeError):
    """A message definition could not be found or parsed; the message says which and where."""


def _split(type_name: str) -> tuple[str, str]:
    """``pkg/msg/Type`` or ``pkg/Type`` -> (pkg, Type)."""
    parts = type_name.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise SchemaError(f"message type {type_name!r}: expected 'pkg/Type' or 'pkg/msg/Type'")


def interface_msg_dirs() -> list[Path]:
    """Where this project's ``.msg`` files are looked up, in order."""
    dirs = [SOURCE_MSG_DIR]
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes.append(sys.prefix)
    dirs += [Path(p) / "share" / INTERFACES_PACKAGE / "msg" for p in prefixes]
    return list(dict.fromkeys(dirs))


@cache
def definition(type_name: str) -> str:
    """The ``.msg`` text of one type (no dependencies)."""
    pkg, name = _split(type_name)
    key = f"{pkg}/{name}"
    if key in STANDARD_DEFINITIONS:
        return STANDARD_DEFINITIONS[key]
    if pkg == INTERFACES_PACKAGE:
        for d in interface_msg_dirs():
            path = d / f"{name}.msg"
            if path.is_file():
                return path.read_text()
        where = ", ".join(str(d) for d in interface_msg_dirs())
        raise SchemaError(f"message definition {key}.msg not found (looked in {where})")
    raise SchemaError(f"no message definition known for {key!r}")


_FIELD = re.compile(r"^\s*([A-Za-z_][\w/]*)(?:<=\d+)?(?:\[[^\]]*\])?\s+([A-Za-z_]\w*)(.*)$")


def dependencies(type_name: str) -> list[str]:
    """The complex field types of one type, as ``pkg/Type``, in order of appearance."""
    pkg, _ = _split(type_name)
    found: list[str] = []
    for line in definition(type_name).splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        m = _FIELD.match(line)
        if not m:
            raise SchemaError(f"{type_name}: cannot parse the line {line!r}")
        base, rest = m.group(1), m.group(3).strip()
        if base in PRIMITIVES or rest.startswith("="):
            continue
        if base == "Header":  # ROS 1 shorthand, still accepted by the tools
            base = "std_msgs/Header"
        full = base if "/" in base else f"{pkg}/{base}"
        if full not in found:
            found.append(full)
    return found


@cache
def schema_text(type_name: str) -> str:
    """The concatenated ``ros2msg`` schema of ``type_name`` with all its dependencies."""
    pkg, name = _split(type_name)
    order: list[str] = []
    stack = [f"{pkg}/{name}"]
    seen = {stack[0]}
    while stack:  # breadth first, each dependency once
        current = stack.pop(0)
        for dep in dependencies(current):
            if dep not in seen:
                seen.add(dep)
                order.append(dep)
                stack.append(dep)
    text = definition(type_name)
    for dep in order:
        text = text.rstrip("\n") + f"\n{SEPARATOR}\nMSG: {dep}\n" + definition(dep)
    return text


def schema_name(type_name: str) -> str:
    """The ROS 2 schema name, ``pkg/msg/Type``."""
    pkg, name = _split(type_name)
    return f"{pkg}/msg/{name}"
