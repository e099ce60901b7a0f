"""docs/foxglove/robustness_layout.json fits the logs: valid JSON of Foxglove's layout format
(every panel in the mosaic configured), a 3D panel drawing robot_description on /tf from the
world frame, and every topic it names one a run log has."""

from __future__ import annotations

import json
import re
from pathlib import Path

from robustness_ros.core.logs.topics import TOPICS, WORLD

LAYOUT = Path(__file__).resolve().parents[2] / "docs" / "foxglove" / "robustness_layout.json"


def panels(node) -> list[str]:
    if isinstance(node, str):
        return [node]
    return panels(node["first"]) + panels(node["second"])


def test_layout_panels_and_topics():
    layout = json.loads(LAYOUT.read_text())
    config = layout["configById"]
    assert sorted(panels(layout["layout"])) == sorted(config)
    kinds = {panel.split("!")[0] for panel in config}
    assert {"3D", "Plot", "Table"} <= kinds
    three_d = next(v for k, v in config.items() if k.startswith("3D!"))
    urdf = [layer for layer in three_d["layers"].values() if layer["layerId"] == "foxglove.Urdf"]
    assert urdf and urdf[0]["sourceType"] == "topic" and urdf[0]["topic"] == "/robot_description"
    grid = [layer for layer in three_d["layers"].values() if layer["layerId"] == "foxglove.Grid"]
    assert grid and grid[0]["frameId"] == WORLD and three_d["followTf"] == WORLD
    named = set(three_d["topics"])
    for panel in config.values():
        named.update(m.group(0) for path in [panel.get("topicPath", "")] + [p["value"] for p in panel.get("paths", [])]
                     for m in [re.match(r"/\w+", path)] if m)
    assert named and named <= set(TOPICS), named - set(TOPICS)
    assert "/joint_states" in named and "/trial" in named
