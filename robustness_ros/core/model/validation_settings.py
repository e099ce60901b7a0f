"""The held-out validation of an optimisation in one table: each setting's default, check and doc.

The best designs of an optimisation are the maximum of many noisy estimates, so their in-run
radii are optimistic (winner's curse). At the end of every optimisation the best
``validate_top`` designs and the default design are measured again with ``validate_seeds``
fresh seeds (derived from the run's seed, independent of the in-run ones) and
``validate_samples`` samples per radius (:mod:`..optimize.validation`).

As :data:`~.minrad_settings.SETTINGS` does for minRad, :data:`VALIDATION_SETTINGS` is the one
place these settings are declared: an experiment file's ``optimize.validate_*`` fields, the
optimisation request's keywords, the Optimize goal's fields and the CLI's flags are its names.
A default given as None follows the run's minRad settings (``validate_samples`` is
``2 * samples``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from .minrad_settings import MinRadSettings, Setting, iterations, natural, positive_integer
from .options import ExperimentError, RequestError

VALIDATION_SETTINGS: dict[str, Setting] = {s.name: s for s in (
    Setting("validate_top", 3, natural, "best designs re-measured with fresh seeds at the end (0: no validation)",
            file="optimize.validate_top"),
    Setting("validate_seeds", 3, positive_integer, "fresh seeds each re-measured design is measured with",
            file="optimize.validate_seeds"),
    Setting("validate_samples", None, positive_integer, "samples per radius of the re-measurements",
            derive=lambda minrad: 2 * minrad.samples, default_text="2 * samples", file="optimize.validate_samples"),
    Setting("validate_iterations", None, iterations, "bisection iterations of the re-measurements",
            derive=lambda minrad: minrad.iterations, default_text="iterations", file="optimize.validate_iterations"),
)}


@dataclass(frozen=True)
class ValidationSettings:
    """How an optimisation's held-out validation measures (every default resolved)."""

    top: int
    seeds: int
    samples: int
    iterations: int

    @classmethod
    def resolve(cls, minrad: MinRadSettings, given: Mapping[str, object], file: Mapping[str, object] | None = None
                ) -> ValidationSettings:
        """The ``given`` request fields (None: not given), else the experiment ``file``'s
        ``optimize.validate_*`` values, else the table's defaults (a None default follows
        ``minrad``, the run's candidates' settings). A :class:`RequestError` names the field."""
        values = {}
        for name, row in VALIDATION_SETTINGS.items():
            value = given.get(name)
            if value is None and file is not None:
                value = file.get(name)
            if value is None:
                value = row.default if row.derive is None else row.derive(minrad)
            values[name.removeprefix("validate_")] = row.validate(value)
        return cls(**values)

    def to_dict(self) -> dict:
        """The request fields these settings are (``validate_top`` ...)."""
        return {f"validate_{k}": v for k, v in vars(self).items()}

    def minrad(self, run: MinRadSettings, seed: int) -> MinRadSettings:
        """The settings of one held-out run: the run's candidates' with these samples and
        iterations at ``seed`` (defaults that follow the samples follow them again)."""
        return run.replace(samples=self.samples, iterations=self.iterations, seed=int(seed))


def check_file_section(section: Mapping[str, object]) -> None:
    """An experiment file's ``optimize.validate_*`` values that are given, checked; an
    :class:`ExperimentError` names the field (``optimize.validate_top``)."""
    for name, row in VALIDATION_SETTINGS.items():
        if section.get(name) is not None:
            try:
                row.validate(section[name])
            except RequestError as exc:
                raise ExperimentError(f"{row.file}: {exc.reason}") from None
