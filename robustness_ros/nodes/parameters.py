"""Node parameters that are either applied when set or refused: :class:`Parameters`.

rclpy answers every ``set_parameters`` request (``ros2 param set``) that passes the
descriptor's type and range checks with "successful", whether or not the node ever reads
the value again. Here every parameter a node declares is one of two kinds:

- **read-only** (``read_only=True``): fixed at start (``--ros-args -p``, a params file, a
  launch argument); rclpy refuses a set with "Trying to set a read-only parameter".
- **live**: declared with an ``apply`` callback (and optionally a ``check`` that returns a
  reason to refuse); a set is validated first (a refused set changes nothing and its reason
  is the answer's ``reason``), then applied at once, after rclpy stored the value.

:meth:`Parameters.live` lists the live ones, so a test can check that no parameter is
neither.
"""

from __future__ import annotations

from collections.abc import Callable

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node

Check = Callable[[object], str | None]  # value -> None (accepted) or the reason it is refused


class Parameters:
    """Declares a node's parameters and routes each set through its check and apply."""

    def __init__(self, node: Node):
        self.node = node
        self._checks: dict[str, Check] = {}
        self._apply: dict[str, Callable[[object], None]] = {}
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._applied)

    def declare(self, name: str, default, description: str, *, apply: Callable[[object], None] | None = None,
                check: Check | None = None, integer_range=None, float_range=None, read_only: bool = False):
        """Declare ``name`` and return its start value; a live parameter (not ``read_only``)
        needs ``apply``, called with the start value now and with every accepted new value."""
        if not read_only and apply is None:
            raise TypeError(f"parameter {name}: a parameter that can be set needs apply= (or read_only=True)")
        descriptor = ParameterDescriptor(description=description, read_only=read_only)
        if integer_range is not None:
            descriptor.integer_range = [IntegerRange(from_value=integer_range[0], to_value=integer_range[1], step=1)]
        if float_range is not None:
            descriptor.floating_point_range = [FloatingPointRange(from_value=float_range[0], to_value=float_range[1])]
        value = self.node.declare_parameter(name, default, descriptor).value
        if check is not None:
            reason = check(value)
            if reason:
                raise ValueError(f"parameter {name}: {reason}")
            self._checks[name] = check
        if apply is not None:
            apply(value)
            self._apply[name] = apply
        return value

    def declare_strings(self, name: str, description: str, *, default=(), read_only: bool = True) -> list[str]:
        """A string-array parameter (default: the empty list): ``-p name:="['/a', '/b']"``.
        rclpy types ``[]`` as a byte array, so the type is left dynamic and checked here."""
        descriptor = ParameterDescriptor(description=description, read_only=read_only, dynamic_typing=True)
        value = self.node.declare_parameter(name, list(default), descriptor).value
        if isinstance(value, str) or not all(isinstance(v, str) for v in list(value or [])):  # a str: not its chars
            raise ValueError(f"parameter {name}: expected a list of strings, got {value!r}")
        return list(value or [])

    def live(self) -> list[str]:
        """The parameters this node applies when set."""
        return sorted(self._apply)

    def _validate(self, params) -> SetParametersResult:
        for param in params:
            check = self._checks.get(param.name)
            reason = check(param.value) if check is not None else None
            if reason:
                return SetParametersResult(successful=False, reason=f"{param.name}: {reason}")
        return SetParametersResult(successful=True)

    def _applied(self, params) -> None:
        for param in params:
            apply = self._apply.get(param.name)
            if apply is not None:
                apply(param.value)
                self.node.get_logger().info(f"parameter {param.name} set to {param.value!r}")


def one_of(choices, empty: str = "") -> Check:
    """A check that the value is one of ``choices`` (or "" when ``empty`` says what it means)."""
    def check(value) -> str | None:
        if value in choices or (empty and value == ""):
            return None
        also = f" or '' ({empty})" if empty else ""
        return f"{value!r} is not one of {list(choices)}{also}"
    return check


def writable_directory(value) -> str | None:
    """A check that ``value`` is "" or a directory logs can be written to (created if missing)."""
    from ..core.logs.files import LogSetupError, check_writable

    if value == "":
        return None
    try:
        check_writable(value)
    except LogSetupError as exc:
        return str(exc)
    return None
