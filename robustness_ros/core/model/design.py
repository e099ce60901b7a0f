"""Design parameters and the system settings of the same name: which value a run uses.

A design parameter ``X`` of P is a system setting too, and the experiment files write its
value in both places (``system.settings.X`` mirrors ``parameters.X.default``). A setting that
differs from the parameter's default is an *explicit value* for ``X`` (written in the file, or
given by ``--set system.settings.X=v``), never silently replaced by the default:

- minRad measures the design with ``X`` at that value (outside X's bounds it is measured as
  given, with a warning);
- a design value for ``X`` that differs from it is refused, naming both;
- an optimisation (which would vary ``X``) is refused, naming both.

``--set parameters.X.default=v`` moves a mirroring setting along (:func:`follow_default`),
so changing the default does not turn the file's mirror into an explicit value.
"""

from __future__ import annotations

from collections.abc import Mapping

from .options import ExperimentError, RequestError
from .spaces import ParameterSpace


def explicit_settings(settings: Mapping, parameters: ParameterSpace) -> dict[str, float]:
    """Design parameter name -> the value its ``system.settings`` entry gives it, for every
    setting that differs from the parameter's default."""
    out = {}
    for p in parameters.parameters:
        if p.name not in settings:
            continue
        value = settings[p.name]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ExperimentError(f"system.settings.{p.name}: expected a number (it is design parameter "
                                  f"parameters.{p.name}), got {value!r}")
        if float(value) != p.default:
            out[p.name] = float(value)
    return out


def _both(name: str, value: float) -> str:
    return f"system.settings.{name} = {value:g} (an explicit value of design parameter parameters.{name})"


def resolve_design(parameters: ParameterSpace, explicit: Mapping[str, float],
                   given: Mapping[str, float] | None = None) -> dict[str, float]:
    """Every design parameter: the defaults, the ``explicit`` settings, then ``given`` (physical
    units; bounds checked). A given value that differs from an explicit setting is a
    :class:`RequestError` naming both; so are unknown names and values out of bounds."""
    given = dict(given or {})
    for name, value in given.items():
        if name in explicit and value != explicit[name]:
            raise RequestError("parameters", f"{name} = {value} conflicts with {_both(name, explicit[name])}; "
                                             "give the value in one place")
    try:
        values = parameters.resolve({k: v for k, v in given.items() if k not in explicit})
    except Exception as exc:  # SpaceError, or not a name -> number mapping
        raise RequestError("parameters", str(exc)) from None
    return {**values, **explicit}


def design_warnings(parameters: ParameterSpace, explicit: Mapping[str, float]) -> list[str]:
    """One warning per explicit setting outside its parameter's bounds (measured as given)."""
    out = []
    for p in parameters.parameters:
        if p.name in explicit and not p.lower <= explicit[p.name] <= p.upper:
            out.append(f"{_both(p.name, explicit[p.name])} is outside its bounds [{p.lower:g}, {p.upper:g}]: "
                       "measured as given")
    return out


def refuse_optimisation(explicit: Mapping[str, float]) -> None:
    """An optimisation varies every design parameter: refuse one with an explicit setting."""
    if explicit:
        name, value = next(iter(explicit.items()))
        raise RequestError("experiment", f"{_both(name, value)} would be varied by an optimisation; remove "
                                         f"system.settings.{name} or parameters.{name} (or make them agree)")


def follow_default(doc: dict, name: str, old, new, explicit: set[str]) -> None:
    """After ``parameters.<name>.default`` changed from ``old`` to ``new``: a setting that
    mirrored ``old`` (and was not itself given in these overrides, ``explicit``) follows."""
    settings = (doc.get("system") or {}).get("settings")
    if isinstance(settings, dict) and name not in explicit and old is not None and settings.get(name) == old:
        settings[name] = new
