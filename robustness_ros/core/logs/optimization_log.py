"""The logs of an optimisation: one run log per candidate evaluation plus an index.

A directory ``<experiment>-<UTC>-<seed>/`` holding one :class:`~.writer.RunLog` per
candidate (``candidate-0000.mcap`` ...; a held-out validation's runs are ``held-out-0000.mcap``
in a log of their own, its generation -1) and ``index.yaml``, rewritten atomically after each
candidate, listing every candidate's file, generation, parameters and estimated radius.
Each candidate file is a complete run log, so ``robustness inspect``/``plot`` and the
replay node work on it unchanged.
"""

from __future__ import annotations

import math
import os
import threading
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from .files import DEFAULT_MIN_FREE_BYTES, check_writable, log_file_path
from .writer import FORMAT_VERSION, RunLog


class OptimizationLog:
    """The logs of one optimisation (module docstring); ``mode="off"`` writes nothing.
    Thread-safe: candidates of a generation are evaluated concurrently."""

    def __init__(self, directory: str | os.PathLike, run_info: Mapping[str, Any], mode: str = "trials",
                 decimation: int = 1, max_steps: int = 100000, kind: str = "candidate", **kwargs) -> None:
        self.mode = mode
        self.kind = kind
        self.run_info = dict(run_info)
        self._kwargs = dict(kwargs, decimation=decimation, max_steps=max_steps)
        self._lock = threading.Lock()
        self.entries: list[dict] = []
        self.path: Path | None = None
        if mode == "off":
            return
        check_writable(directory, kwargs.get("min_free_bytes", DEFAULT_MIN_FREE_BYTES))
        self.path = log_file_path(directory, self.run_info.get("experiment", "run"), self.run_info.get("seed", 0),
                                  suffix="")
        self._write_index()

    def candidate(self, index: int, parameters: Mapping[str, float], generation: int = 0) -> RunLog:
        """The run log of one candidate evaluation (open it before evaluating, close after)."""
        info = dict(self.run_info, parameters=dict(parameters))
        info["command"] = f"{info.get('command', '')} [{self.kind} {index}, generation {generation}]".strip()
        if self.mode == "off":
            return RunLog(None, info, mode="off")
        path = self.path / f"{self.kind}-{int(index):04d}.mcap"
        run_log = RunLog(path, info, self.mode, **self._kwargs)
        with self._lock:
            self.entries.append({"candidate": int(index), "generation": int(generation), "file": path.name,
                                 "parameters": {k: float(v) for k, v in parameters.items()}, "radius": None})
            self._write_index()
        return run_log

    def record(self, index: int, radius: float, **fields) -> None:
        """Store a candidate's result (estimated radius, anything else) in the index."""
        if self.mode == "off":
            return
        with self._lock:
            for entry in self.entries:
                if entry["candidate"] == int(index):
                    entry["radius"] = None if radius is None or not math.isfinite(radius) else float(radius)
                    entry.update(fields)
            self._write_index()

    def _write_index(self) -> None:
        doc = {"format_version": FORMAT_VERSION, "experiment": self.run_info.get("experiment", ""),
               "seed": self.run_info.get("seed", 0), "log_mode": self.mode, "candidates": self.entries}
        tmp = self.path / ".index.yaml.tmp"
        tmp.write_text(yaml.safe_dump(doc, sort_keys=False))
        os.replace(tmp, self.path / "index.yaml")

