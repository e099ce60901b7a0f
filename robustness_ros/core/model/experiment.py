"""Experiments: a YAML file in ``config/`` naming a system, its time step and horizon,
attractor and failure criteria, the disturbance space D, the parameter space P and the
algorithm defaults. Loading validates every field; errors name the field (``minrad.samples``,
``disturbances[1].lower``) and the file. The ``minrad`` section is the settings table's
(:mod:`.minrad_settings`); what a system reads (``system.settings``, ``failure``) its class
checks (``core/systems/registry.check_system``), when a run's system is first made.

Overrides (goal fields, ``--set key=value`` flags) use the same dotted paths, so
``minrad.samples=32`` or ``system.dt=0.002`` change a loaded experiment before validation.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from .design import design_warnings, explicit_settings, follow_default, resolve_design
from .minrad_settings import LOG_MODES, SETTINGS, MinRadSettings, settings_from_file
from .options import ExperimentError, RequestError, read_field, reject_unknown
from .share import config_dirs
from .spaces import Dimension, DisturbanceSpace, Parameter, ParameterSpace, SpaceError
from .validation_settings import VALIDATION_SETTINGS, check_file_section

if TYPE_CHECKING:
    from .trust import LoadPolicy

ATTRACTOR_TYPES = ("fixed_point", "limit_cycle")


def available_experiments() -> dict[str, Path]:
    """Experiment name -> YAML path, first config dir wins."""
    found: dict[str, Path] = {}
    for d in config_dirs():
        for path in sorted(d.glob("*.yaml")):
            try:
                with path.open() as fh:
                    doc = yaml.safe_load(fh)
            except yaml.YAMLError:
                continue
            if isinstance(doc, dict) and "system" in doc and "disturbances" in doc:
                found.setdefault(str(doc.get("name", path.stem)), path)
    return found


# ---------------------------------------------------------------------------
# sections


@dataclass(frozen=True)
class SystemConfig:
    """``system``: which system type, fixed time step ``dt`` and trial horizon ``t_max``
    (simulated seconds after the disturbance), plus type-specific ``settings``. ``refine``
    (an integer >= 1, default 1) divides the file's ``dt``: ``dt`` here is the step used, so a
    user tightens a measured time step without breaking the multiples of it the experiment
    relies on (period, window, horizon)."""

    type: str
    dt: float
    t_max: float
    settings: dict = field(default_factory=dict)
    refine: int = 1


@dataclass(frozen=True)
class AttractorConfig:
    """``attractor``: how the undisturbed system's attractor is found and recognised."""

    type: str = "fixed_point"
    eps: float = 1e-3          # RMSE tolerance over the tracked coordinates
    window: float = 1.0        # s, how long a state must stay within eps
    settle_time: float = 30.0  # s, longest undisturbed run to find the attractor
    period: float | None = None  # s, forcing period of a limit cycle (a multiple of dt)
    coordinates: tuple[str, ...] = ()  # tracked subset, empty = all
    expected: tuple[float, ...] | None = None  # expected attractor state (checked)
    expected_tolerance: float = 0.1
    stability_check: bool = True      # refuse a run whose settled state is not an attractor
    stability_radius: float = 1e-3    # normalised radius of the check's disturbances
    stability_samples: int = 8        # how many (directions), none may grow
    stability_horizon: float = 60.0   # s, how long the check's probes run (a file without it: 2 * system.t_max)
    phases: tuple[float, ...] = (0.0,)  # limit cycle: phases (fractions of the period) disturbed; a
                                        # disturbance recovers only if it does at every one of them


@dataclass(frozen=True)
class OptimizeConfig:
    """``optimize``: design optimisation defaults."""

    method: str = "cmaes"
    budget: int = 40
    resolution: int = 5
    sigma0: float = 0.3
    popsize: int | None = None
    seed: int = 0
    # held-out validation (validation_settings.VALIDATION_SETTINGS; None: the table's default)
    validate_top: int | None = None
    validate_seeds: int | None = None
    validate_samples: int | None = None
    validate_iterations: int | None = None


@dataclass(frozen=True)
class LogConfig:
    """``log``: what goes into the MCAP log of a run."""

    mode: str = SETTINGS["log_mode"].default  # off | trials | failures | all (every trajectory)
    decimation: int = 1        # record every n-th step of a trajectory
    max_steps: int = 100000    # cap on recorded steps per trial
    directory: str = "logs"


@dataclass(frozen=True)
class Experiment:
    """A validated experiment. ``raw`` keeps the resolved document for logs."""

    name: str
    description: str
    system: SystemConfig
    attractor: AttractorConfig
    failure: dict
    space: DisturbanceSpace
    parameters: ParameterSpace
    minrad: MinRadSettings  # its minRad settings: the minrad section and log.mode, defaults resolved
    optimize: OptimizeConfig
    log: LogConfig
    raw: dict
    source: str = ""
    explicit: dict = field(default_factory=dict)  # design parameter -> the differing setting that fixes it (.design)

    def to_yaml(self) -> str:
        return yaml.safe_dump(self.raw, sort_keys=False)

    def design(self, parameters: Mapping[str, float] | None = None) -> dict[str, float]:
        """Every design parameter: the defaults, a ``system.settings`` value that differs from
        its default (:mod:`.design`), then ``parameters`` (physical units); unknown names, values
        out of bounds and values that contradict such a setting are a :class:`RequestError`
        naming ``parameters``."""
        try:
            given = dict(parameters or {})
        except (TypeError, ValueError) as exc:
            raise RequestError("parameters", f"expected a name -> number mapping, got {parameters!r} ({exc})") from None
        return resolve_design(self.parameters, self.explicit, given)

    @property
    def design_warnings(self) -> list[str]:
        """Explicit settings of design parameters outside their bounds (measured as given)."""
        return design_warnings(self.parameters, self.explicit)

    def with_overrides(self, overrides: Mapping[str, Any]) -> Experiment:
        """A new experiment with dotted-path overrides applied and validated."""
        return parse_experiment(apply_overrides(self.raw, overrides), source=self.source)


def _parse_system(doc) -> SystemConfig:
    doc = read_field({"system": doc}, "system", "", dict)
    reject_unknown(doc, {"type", "dt", "t_max", "settings", "refine"}, "system")
    refine = read_field(doc, "refine", "system", int, 1, positive=True)
    return SystemConfig(
        type=read_field(doc, "type", "system", str),
        dt=read_field(doc, "dt", "system", float, positive=True) / refine,
        t_max=read_field(doc, "t_max", "system", float, positive=True),
        settings=dict(read_field(doc, "settings", "system", dict, {})),
        refine=refine,
    )


def _parse_attractor(doc, dt: float, t_max: float) -> AttractorConfig:
    doc = read_field({"attractor": doc}, "attractor", "", dict, {})
    reject_unknown(doc, set(AttractorConfig.__dataclass_fields__), "attractor")
    kind = read_field(doc, "type", "attractor", str, "fixed_point")
    if kind not in ATTRACTOR_TYPES:
        raise ExperimentError(f"attractor.type: {kind!r} is not one of {list(ATTRACTOR_TYPES)}")
    period = read_field(doc, "period", "attractor", float, None, positive=True)
    if kind == "limit_cycle":
        if period is None:
            raise ExperimentError("attractor.period: required for a limit_cycle attractor")
        steps = period / dt
        if abs(steps - round(steps)) > 1e-6 * max(1.0, steps):
            raise ExperimentError(f"attractor.period: {period} s is not a whole multiple of system.dt = {dt} s")
    coords = read_field(doc, "coordinates", "attractor", list, [])
    if not all(isinstance(c, str) for c in coords):
        raise ExperimentError(f"attractor.coordinates: expected a list of coordinate names, got {coords!r}")
    expected = read_field(doc, "expected", "attractor", list, None)
    if expected is not None:
        try:
            expected = tuple(float(v) for v in expected)
        except (TypeError, ValueError):
            raise ExperimentError(f"attractor.expected: expected a list of numbers, got {expected!r}") from None
    phases = _parse_phases(read_field(doc, "phases", "attractor", list, [0.0]), kind)
    return AttractorConfig(
        type=kind,
        eps=read_field(doc, "eps", "attractor", float, 1e-3, positive=True),
        window=read_field(doc, "window", "attractor", float, 1.0, positive=True),
        settle_time=read_field(doc, "settle_time", "attractor", float, 30.0, positive=True),
        period=period,
        coordinates=tuple(coords),
        expected=expected,
        expected_tolerance=read_field(doc, "expected_tolerance", "attractor", float, 0.1, positive=True),
        stability_check=read_field(doc, "stability_check", "attractor", bool, True),
        stability_radius=read_field(doc, "stability_radius", "attractor", float, 1e-3, positive=True),
        stability_samples=read_field(doc, "stability_samples", "attractor", int, 8, positive=True),
        stability_horizon=_stability_horizon(doc, dt, t_max),
        phases=phases,
    )


def _stability_horizon(doc: dict, dt: float, t_max: float) -> float:
    """``attractor.stability_horizon``: seconds the check's probes run, default 2 * ``system.t_max``;
    at least 8 steps (its quarters are whole steps apart)."""
    horizon = read_field(doc, "stability_horizon", "attractor", float, None, positive=True)
    horizon = 2.0 * t_max if horizon is None else horizon
    if horizon < 8 * dt:
        raise ExperimentError(f"attractor.stability_horizon: {horizon} s is shorter than 8 steps of system.dt = {dt} s")
    return horizon


def _parse_phases(items: list, kind: str) -> tuple[float, ...]:
    """``attractor.phases``: distinct numbers in [0, 1), at least one; a fixed point has phase 0 only."""
    try:
        phases = tuple(float(v) for v in items)
    except (TypeError, ValueError):
        raise ExperimentError(f"attractor.phases: expected a list of numbers in [0, 1), got {items!r}") from None
    if not phases or any(not 0.0 <= v < 1.0 for v in phases) or len(set(phases)) != len(phases):
        raise ExperimentError(f"attractor.phases: expected distinct numbers in [0, 1) (fractions of the period), "
                              f"got {list(items)!r}")
    if kind != "limit_cycle" and phases != (0.0,):
        raise ExperimentError(f"attractor.phases: a {kind} has no phase (only [0.0]), got {list(items)!r}")
    return phases


def _parse_dimensions(items, section: str, make):
    if not isinstance(items, list) or not items:
        raise ExperimentError(f"{section}: expected a non-empty list")
    out = []
    for i, item in enumerate(items):
        where = f"{section}[{i}]"
        if not isinstance(item, dict):
            raise ExperimentError(f"{where}: expected a mapping with name, lower, upper")
        try:
            out.append(make(item, where))
        except SpaceError as exc:
            raise ExperimentError(f"{where}: {exc}") from None
    return out


def _make_dimension(item, where):
    reject_unknown(item, {"name", "lower", "upper", "unit", "kind"}, where)
    return Dimension(
        name=read_field(item, "name", where, str),
        lower=read_field(item, "lower", where, float),
        upper=read_field(item, "upper", where, float),
        unit=read_field(item, "unit", where, str, ""),
        kind=read_field(item, "kind", where, str, ""),
    )


def _make_parameter(item, where):
    reject_unknown(item, {"name", "lower", "upper", "default", "unit"}, where)
    return Parameter(
        name=read_field(item, "name", where, str),
        lower=read_field(item, "lower", where, float),
        upper=read_field(item, "upper", where, float),
        default=read_field(item, "default", where, float, None),
        unit=read_field(item, "unit", where, str, ""),
    )


def _parse_section(doc, key: str, cls, checks: dict):
    doc = read_field({key: doc}, key, "", dict, {})
    reject_unknown(doc, set(cls.__dataclass_fields__), key)
    values = {}
    for name, f in cls.__dataclass_fields__.items():
        kind, opts = checks.get(name, (type(f.default), {}))
        values[name] = read_field(doc, name, key, kind, f.default, **opts)
    return cls(**values)


def parse_experiment(doc: Any, source: str = "") -> Experiment:
    """Validate an experiment document (a parsed YAML mapping)."""
    if not isinstance(doc, dict):
        raise ExperimentError(f"{source or 'experiment'}: expected a mapping at the top level")
    reject_unknown(doc, {"name", "description", "system", "attractor", "failure", "disturbances",
                      "parameters", "minrad", "optimize", "log"}, "")
    name = read_field(doc, "name", "", str)
    system = _parse_system(doc.get("system"))
    attractor = _parse_attractor(doc.get("attractor"), system.dt, system.t_max)
    if attractor.window < system.dt:
        raise ExperimentError(f"attractor.window: {attractor.window} s is shorter than system.dt = {system.dt} s")
    dims = _parse_dimensions(doc.get("disturbances"), "disturbances", _make_dimension)
    params = _parse_dimensions(doc["parameters"], "parameters", _make_parameter) if doc.get("parameters") else []
    try:
        space = DisturbanceSpace(dims)
        pspace = ParameterSpace(params)
    except SpaceError as exc:
        section = "disturbances" if "disturbance" in str(exc) else "parameters"
        raise ExperimentError(f"{section}: {exc}") from None
    optimize = _parse_section(doc.get("optimize"), "optimize", OptimizeConfig, {
        "method": (str, {}), "budget": (int, {"positive": True}),
        "resolution": (int, {"positive": True}), "sigma0": (float, {"positive": True}),
        "popsize": (int, {"positive": True}), "seed": (int, {"nonneg": True}),
        **{name: (int, {}) for name in VALIDATION_SETTINGS},
    })
    check_file_section(vars(optimize))
    if optimize.method not in ("cmaes", "grid"):
        raise ExperimentError(f"optimize.method: {optimize.method!r} is not one of ['cmaes', 'grid']")
    log = _parse_section(doc.get("log"), "log", LogConfig, {
        "mode": (str, {}), "decimation": (int, {"positive": True}),
        "max_steps": (int, {"positive": True}), "directory": (str, {}),
    })
    if log.mode not in LOG_MODES:
        raise ExperimentError(f"log.mode: {log.mode!r} is not one of {list(LOG_MODES)}")
    minrad = settings_from_file(doc.get("minrad"), log.mode)
    failure = dict(read_field(doc, "failure", "", dict, {}))
    return Experiment(
        name=name,
        description=read_field(doc, "description", "", str, ""),
        system=system,
        attractor=attractor,
        failure=failure,
        space=space,
        parameters=pspace,
        minrad=minrad,
        optimize=optimize,
        log=log,
        raw=copy.deepcopy(doc),
        source=source,
        explicit=explicit_settings(system.settings, pspace),
    )


def apply_overrides(doc: Mapping, overrides: Mapping[str, Any]) -> dict:
    """Apply dotted-path overrides (``minrad.samples``, ``system.settings.length``) to a copy
    of ``doc``. Disturbance and parameter entries are addressed by name:
    ``parameters.damping.default=0.4`` (a setting that mirrored the old default follows it:
    :mod:`.design`). Values given as strings are parsed as YAML scalars
    (``on``/``off``/``yes``/``no`` stay strings)."""
    doc = copy.deepcopy(dict(doc))
    settings_given = {k.split(".")[2] for k in overrides if k.startswith("system.settings.") and k.count(".") == 2}
    for key, value in overrides.items():
        if isinstance(value, str):
            try:
                parsed = yaml.safe_load(value)
            except yaml.YAMLError:
                parsed = value
            # YAML 1.1 reads on/off/yes/no as booleans; only true/false mean that here
            if not (isinstance(parsed, bool) and value.strip().lower() not in ("true", "false")):
                value = parsed
        parts = key.split(".")
        node: Any = doc
        for i, part in enumerate(parts[:-1]):
            where = ".".join(parts[: i + 1])
            if isinstance(node, list):
                match = [item for item in node if isinstance(item, dict) and item.get("name") == part]
                if not match:
                    names = [item.get("name") for item in node if isinstance(item, dict)]
                    raise ExperimentError(f"override {key!r}: no entry named {part!r} in {'.'.join(parts[:i])} (have {names})")
                node = match[0]
            elif isinstance(node, dict):
                if part not in node or node[part] is None:
                    node[part] = {}
                node = node[part]
                if not isinstance(node, (dict, list)):
                    raise ExperimentError(f"override {key!r}: {where} is a value, not a section")
            else:
                raise ExperimentError(f"override {key!r}: {where} is a value, not a section")
        if not isinstance(node, dict):
            raise ExperimentError(f"override {key!r}: cannot set a field of a list")
        old = node.get(parts[-1])
        node[parts[-1]] = value
        if len(parts) == 3 and parts[0] == "parameters" and parts[2] == "default":
            follow_default(doc, parts[1], old, value, settings_given)
    return doc


def load_experiment(name_or_path: str | Path, overrides: Mapping[str, Any] | None = None,
                    policy: LoadPolicy | None = None) -> Experiment:
    """Load an experiment by name (from :func:`config_dirs`) or path, apply overrides, validate;
    ``policy`` (:mod:`.trust`, default: any file, any system type) says what may be loaded."""
    path = Path(name_or_path)
    is_path = path.suffix in (".yaml", ".yml")
    if policy is not None and is_path:
        policy.check_file(path)  # before the file is looked at
    if not (is_path and path.exists()):
        known = available_experiments()
        if str(name_or_path) not in known:
            raise ExperimentError(f"unknown experiment {str(name_or_path)!r}; available: {sorted(known)}")
        path = known[str(name_or_path)]
        if policy is not None:
            policy.check_file(path)
    try:
        with path.open() as fh:
            doc = yaml.safe_load(fh)
    except yaml.YAMLError as exc:
        raise ExperimentError(f"{path}: not valid YAML: {exc}") from None
    except UnicodeDecodeError as exc:
        raise ExperimentError(f"{path}: not a text (UTF-8) file: {exc.reason} at byte {exc.start}") from None
    except OSError as exc:
        raise ExperimentError(f"{path}: cannot read: {exc.strerror or exc}") from None
    if overrides:
        doc = apply_overrides(doc if isinstance(doc, dict) else {}, overrides)
    try:
        if policy is not None:
            policy.check_document(doc)  # before anything imports the system's class
        return parse_experiment(doc, source=str(path))
    except ExperimentError as exc:
        raise ExperimentError(f"{path.name}: {exc}") from None
