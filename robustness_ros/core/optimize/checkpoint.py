"""Checkpoints of an optimisation run, so an interrupted run resumes where it stopped.

A run directory holds ``checkpoint.json``: the :class:`~.settings.OptimizeSettings` and the
:class:`~.records.OptimizationState` (counters, every evaluated candidate with the point the
search proposed and the score it was told, the per-generation history). Nothing else: the
search is not saved but rebuilt on resume by replaying the run, generation by generation,
from the saved settings (the same seed asks the same points, the same scores told make the
same state: grid and pycma are deterministic). A replay that does not ask the saved points
is refused (a changed file, or one from another version of pycma). Loading parses JSON and
nothing else, so a checkpoint cannot run code; under a goal's :class:`~..model.trust.LoadPolicy`
the file must be this user's plain file, its experiment may name no custom system type and
its pycma options no string (pycma evaluates those).

The JSON is written through a temporary file and ``os.replace`` after every generation, so
a crash at any point leaves the previous or the new checkpoint. Format 1 (a pickled search
beside the JSON) is refused: unpickling a file can run any code.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from ..model.options import ExperimentError
from ..model.trust import FULL_TRUST, LoadPolicy
from ..systems.registry import check_system
from .records import OptimizationState
from .search import new_search
from .settings import OptimizeSettings

FORMAT = 2
CHECKPOINT = "checkpoint.json"


class CheckpointError(ValueError):
    """A run directory that cannot be resumed; the message says why."""


def _atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def has_checkpoint(run_dir: str | os.PathLike) -> bool:
    return (Path(run_dir) / CHECKPOINT).exists()


def save(run_dir: str | os.PathLike, settings: OptimizeSettings, state: OptimizationState) -> None:
    """Write the settings and the state after generation ``state.generations``."""
    doc = {"format": FORMAT, "settings": settings.to_dict(), **state.to_dict()}
    _atomic_write(Path(run_dir) / CHECKPOINT, json.dumps(doc, indent=1).encode())


def _read(path: Path, policy: LoadPolicy) -> dict:
    try:
        policy.check_own_file(path)
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise CheckpointError(f"{path.parent}: no {CHECKPOINT} (not an optimisation run directory)") from None
    except ExperimentError as exc:  # the policy's refusal
        raise CheckpointError(f"{path}: {exc}") from None
    except (OSError, ValueError) as exc:
        raise CheckpointError(f"{path}: unreadable: {exc}") from None
    found = doc.get("format") if isinstance(doc, dict) else None
    if found == 1:
        raise CheckpointError(f"{path}: format 1 (a pickled search, from an earlier version) is not resumed: "
                              "unpickling a file can run any code; start a new run")
    if found != FORMAT:
        raise CheckpointError(f"{path}: format {found!r}, expected {FORMAT}")
    return doc


def load(run_dir: str | os.PathLike, policy: LoadPolicy = FULL_TRUST):
    """The saved settings, state and (replayed) search of a run directory, as ``policy``
    allows; :class:`CheckpointError` if unusable."""
    path = Path(run_dir) / CHECKPOINT
    doc = _read(path, policy)
    try:
        settings_doc = doc["settings"]
        policy.check_document(settings_doc["experiment_raw"])  # before anything imports its system
        for other in settings_doc.get("also", []):  # the other experiments of a multi-experiment score
            policy.check_document(other["raw"])
        policy.check_options(settings_doc.get("cma_options"), "settings.cma_options")
        settings, state = OptimizeSettings.from_dict(settings_doc), OptimizationState.from_dict(doc)
        for experiment in settings.experiments:  # their systems' own options, as a new run's are checked
            check_system(experiment)
    except (KeyError, TypeError, ValueError) as exc:  # ExperimentError and RequestError are ValueErrors
        raise CheckpointError(f"{path}: not a complete checkpoint: {exc!r}") from None
    return settings, state, replay(settings, state, where=str(path))


def replay(settings: OptimizeSettings, state: OptimizationState, where: str = CHECKPOINT):
    """The search after the saved generations: a new one from ``settings``, asked and told
    generation by generation as the run did (the calls the run makes before each ``ask``
    included); :class:`CheckpointError` when it asks other points than the saved ones."""
    search = new_search(settings)
    generations: dict[int, list] = {}
    for c in state.candidates:
        generations.setdefault(c.generation, []).append(c)
    if sorted(generations) != list(range(state.generations)):
        raise CheckpointError(f"{where}: candidates of generations {sorted(generations)} for "
                              f"{state.generations} generations")
    for g in range(state.generations):
        search.stop()  # the calls Optimization.run makes before each ask, in case they touch pycma's state
        search.mean()
        xs = search.ask()
        saved = generations[g]
        if len(xs) != len(saved) or any([float(v) for v in x] != c.x for x, c in zip(xs, saved, strict=True)):
            raise CheckpointError(f"{where}: generation {g}'s candidates are not the points the search proposes "
                                  "from the saved settings and scores (a changed file, or another pycma version)")
        search.tell(xs, [float(c.score) for c in saved])
    return search
