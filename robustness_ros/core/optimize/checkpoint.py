"""Checkpoints of an optimisation run, so an interrupted run resumes where it stopped.

A run directory holds ``checkpoint.json`` (settings, every evaluated candidate, the
per-generation history, counters) and ``search-<generation>.pkl`` (the pickled search: grid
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


def save(run_dir: str | os.PathLike, state: dict[str, Any], search: Any) -> None:
    """Write the state after generation ``state["generations"]`` and the search with it."""
    run_dir = Path(run_dir)
    generation = int(state["generations"])
    name = f"search-{generation:05d}.pkl"
    _atomic_write(run_dir / name, pickle.dumps({"generations": generation, "search": search}))
    _atomic_write(run_dir / CHECKPOINT, json.dumps({"format": FORMAT, **state, "search_file": name},
                                                   indent=1).encode())
    for old in run_dir.glob("search-*.pkl"):
        if old.name != name:
            old.unlink(missing_ok=True)


def load(run_dir: str | os.PathLike) -> tuple[dict[str, Any], Any]:
    """The saved state and search of a run directory; :class:`CheckpointError` if unusable."""
    run_dir = Path(run_dir)
    try:
        state = json.loads((run_dir / CHECKPOINT).read_text())
    except FileNotFoundError:
        raise CheckpointError(f"{run_dir}: no {CHECKPOINT} (not an optimisation run directory)") from None
    except (OSError, ValueError) as exc:
        raise CheckpointError(f"{run_dir / CHECKPOINT}: unreadable: {exc}") from None
    if state.get("format") != FORMAT:
        raise CheckpointError(f"{run_dir / CHECKPOINT}: format {state.get('format')!r}, expected {FORMAT}")
    path = run_dir / str(state.get("search_file", ""))
    try:
        with open(path, "rb") as fh:
            saved = pickle.load(fh)  # noqa: S301 - our own file in the run directory
    except (OSError, pickle.UnpicklingError, EOFError, AttributeError) as exc:
        raise CheckpointError(f"{path}: unreadable: {exc}") from None
    if saved.get("generations") != state.get("generations"):
        raise CheckpointError(f"{path} is from generation {saved.get('generations')} but {CHECKPOINT} from "
                              f"{state.get('generations')}")
    return state, saved["search"]
