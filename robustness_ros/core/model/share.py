"""The package's shared folders: where experiments (``config/``), robot models (``urdf/``) and
examples are found, in the source tree and in an install."""

from __future__ import annotations

import os
from pathlib import Path

CONFIG_DIR = Path(__file__).resolve().parents[3] / "config"


def share_dirs(name: str) -> list[Path]:
    """Existing folders named ``name`` (``config``, ``urdf``) of this package: the source
    tree's first, then ``share/robustness_ros/<name>`` of every prefix on
    ``AMENT_PREFIX_PATH`` (a colcon or pip install)."""
    dirs = [CONFIG_DIR.parent / name]
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            dirs.append(Path(prefix) / "share" / "robustness_ros" / name)
    return [d for d in dict.fromkeys(dirs) if d.is_dir()]


def config_dirs() -> list[Path]:
    """Where experiments are looked up (see :func:`share_dirs`)."""
    return share_dirs("config")
