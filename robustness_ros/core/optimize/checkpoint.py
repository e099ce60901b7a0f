"""Checkpoints of an optimisation run, so an interrupted run resumes where it stopped.

A run directory holds ``checkpoint.json`` (the :class:`~.settings.OptimizeSettings` and
the :class:`~.records.OptimizationState`: counters, every evaluated candidate, the
per-generation history) and ``search-<generation>.pkl`` (the pickled search: grid
position or the pycma strategy with its random stream). After every generation the new
pickle is written, then the JSON (through a temporary file and ``os.replace``) naming it,
then older pickles are removed: a crash at any point leaves a consistent pair.
"""

from __future__ import annotations

import json
import os
import pickle
from pathlib import Path
from typing import Any

from .records import OptimizationState
from .settings import OptimizeSettings

FORMAT = 1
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


def save(run_dir: str | os.PathLike, settings: OptimizeSettings, state: OptimizationState, search: Any) -> None:
    """Write the settings and the state after generation ``state.generations``, and the search with it."""
    run_dir = Path(run_dir)
    generation = state.generations
    name = f"search-{generation:05d}.pkl"
    _atomic_write(run_dir / name, pickle.dumps({"generations": generation, "search": search}))
    doc = {"format": FORMAT, "settings": settings.to_dict(), **state.to_dict(), "search_file": name}
    _atomic_write(run_dir / CHECKPOINT, json.dumps(doc, indent=1).encode())
    for old in run_dir.glob("search-*.pkl"):
        if old.name != name:
            old.unlink(missing_ok=True)


def load(run_dir: str | os.PathLike) -> tuple[OptimizeSettings, OptimizationState, Any]:
    """The saved settings, state and search of a run directory; :class:`CheckpointError` if unusable."""
    run_dir = Path(run_dir)
    try:
        doc = json.loads((run_dir / CHECKPOINT).read_text())
    except FileNotFoundError:
        raise CheckpointError(f"{run_dir}: no {CHECKPOINT} (not an optimisation run directory)") from None
    except (OSError, ValueError) as exc:
        raise CheckpointError(f"{run_dir / CHECKPOINT}: unreadable: {exc}") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        found = doc.get("format") if isinstance(doc, dict) else None
        raise CheckpointError(f"{run_dir / CHECKPOINT}: format {found!r}, expected {FORMAT}")
    try:
        settings, state = OptimizeSettings.from_dict(doc["settings"]), OptimizationState.from_dict(doc)
    except (KeyError, TypeError, ValueError) as exc:  # ExperimentError and RequestError are ValueErrors
        raise CheckpointError(f"{run_dir / CHECKPOINT}: not a complete checkpoint: {exc!r}") from None
    path = run_dir / str(doc.get("search_file", ""))
    try:
        with open(path, "rb") as fh:
            saved = pickle.load(fh)  # noqa: S301 - our own file in the run directory
    except (OSError, pickle.UnpicklingError, EOFError, AttributeError) as exc:
        raise CheckpointError(f"{path}: unreadable: {exc}") from None
    if saved.get("generations") != state.generations:
        raise CheckpointError(f"{path} is from generation {saved.get('generations')} but {CHECKPOINT} from "
                              f"{state.generations}")
    return settings, state, saved["search"]
