"""Experiment files for the fault-injection system (``system.type: test.faulty_system:FaultySystem``), written to a
test's tmp_path and passed by absolute path (experiments, goals and the CLI accept one)."""

from __future__ import annotations

from pathlib import Path

import yaml

# analytic_ball's ellipsoid (R* = 0.4) with faults from |u| = 0.3 on: R* = 0.3
FAULT_FROM = 0.3


def faulty_document(fault: str, fault_from: float = FAULT_FROM, **settings) -> dict:
    return {
        "name": f"faulty_{fault}",
        "description": f"fault injection ({fault} from |u| = {fault_from})",
        "system": {"type": "test.faulty_system:FaultySystem", "dt": 0.01, "t_max": 1.0,
                   "settings": {"semi_axes": [80.0, 60.0], "fault": fault, "fault_from": fault_from, **settings}},
        "disturbances": [{"name": "push_x", "lower": -200.0, "upper": 200.0, "unit": "N"},
                         {"name": "push_y", "lower": -100.0, "upper": 100.0, "unit": "N"}],
        "minrad": {"samples": 6, "iterations": 5, "seed": 4},
        "log": {"mode": "off"},
    }


def write_faulty(directory: Path, fault: str, fault_from: float = FAULT_FROM, **settings) -> Path:
    """Write ``faulty_<fault>.yaml`` into ``directory`` and return its absolute path."""
    path = Path(directory).resolve() / f"faulty_{fault}.yaml"
    path.write_text(yaml.safe_dump(faulty_document(fault, fault_from, **settings), sort_keys=False))
    return path
