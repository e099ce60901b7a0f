"""A log's /robot_description refers to its meshes portably: package:// everywhere, the meshes
of an ament package by that package, the others (pybullet_data's Laikago) copied beside the log
as an ament prefix, so a log directory copied to another machine still shows the robot.
Read back with rosbags, an independent reader."""

from __future__ import annotations

import re
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

from robustness_ros.core.logs.meshes import portable_description
from robustness_ros.core.logs.run_info import make_run_info
from robustness_ros.core.logs.writer import RunLog


def description_in(path: Path) -> str:
    from rosbags.highlevel import AnyReader

    with AnyReader([path]) as reader:
        connections = [c for c in reader.connections if c.topic == "/robot_description"]
        messages = [reader.deserialize(raw, c.msgtype) for c, _t, raw in reader.messages(connections=connections)]
    assert len(messages) == 1
    return messages[0].data


def resolve(uri: str, share_dirs: list[Path]) -> Path | None:
    """A package:// URI as a viewer resolves it against share folders (ROS_PACKAGE_PATH)."""
    package, _, rest = uri.removeprefix("package://").partition("/")
    for share in share_dirs:
        if (share / package / rest).is_file():
            return share / package / rest
    return None


def test_laikago_meshes_travel_with_the_log(tmp_path):
    from robustness_ros.core.model.experiment import load_experiment
    from robustness_ros.core.systems.registry import robot_description

    experiment = load_experiment("laikago_push")
    urdf = robot_description(experiment, experiment.parameters.resolve({}))
    assert "file://" in urdf
    logs = tmp_path / "logs"
    with RunLog(logs / "run.mcap", make_run_info(experiment), mode="trials", robot_description=urdf):
        pass
    text = description_in(logs / "run.mcap")
    uris = [m.get("filename") for m in ET.fromstring(text).iter("mesh")]
    assert uris and all(u.startswith("package://pybullet_data/laikago/") for u in uris), uris
    assert "file://" not in text
    # the log directory copied elsewhere (the machine's own pybullet_data out of reach): every mesh resolves
    moved = tmp_path / "elsewhere"
    shutil.copytree(logs, moved)
    shutil.rmtree(logs)
    share = moved / "meshes" / "share"
    assert all(resolve(u, [share]) for u in uris), [u for u in uris if not resolve(u, [share])]
    assert (share / "ament_index" / "resource_index" / "packages" / "pybullet_data").is_file()
    assert "<name>pybullet_data</name>" in (share / "pybullet_data" / "package.xml").read_text()
    chassis = next(u for u in uris if u.endswith("chassis_zup.obj"))
    mtllib = re.search(r"^mtllib (\S+)", resolve(chassis, [share]).read_text(), re.M).group(1)
    assert (resolve(chassis, [share]).parent / mtllib).is_file()  # the OBJ's material library came along


def test_a_mesh_of_an_ament_package_is_named_by_its_package(tmp_path, monkeypatch):
    prefix = tmp_path / "install"
    mesh = prefix / "share" / "my_robot" / "meshes" / "base.stl"
    mesh.parent.mkdir(parents=True)
    mesh.write_bytes(b"solid base\nendsolid base\n")
    (prefix / "share" / "ament_index" / "resource_index" / "packages").mkdir(parents=True)
    (prefix / "share" / "ament_index" / "resource_index" / "packages" / "my_robot").touch()
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(prefix))
    urdf = (f'<robot name="r"><link name="base"><visual><geometry><mesh filename="{mesh.as_uri()}"/></geometry>'
            '</visual></link></robot>')
    out = portable_description(urdf, tmp_path / "logs")
    assert ET.fromstring(out).find(".//mesh").get("filename") == "package://my_robot/meshes/base.stl"
    assert not (tmp_path / "logs").exists()  # nothing copied: the package is installed wherever the log goes
    assert portable_description('<robot name="r"/>', tmp_path / "logs") == '<robot name="r"/>'
