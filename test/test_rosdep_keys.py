"""rosdep can resolve every dependency both package.xml files declare.

`rosdep install --from-paths src --ignore-src` fails on the first key it cannot resolve, so each
key must be a rosdep key for Jazzy (test/data/rosdep-keys-jazzy.txt, derived from ros/rosdistro
by test/data/make_rosdep_keys.py) or a package of this repository (found in the workspace).
"""

import re
from pathlib import Path

import pytest

from test.test_package import setup_py_list

ROOT = Path(__file__).resolve().parent.parent
KEYS_FILE = ROOT / "test" / "data" / "rosdep-keys-jazzy.txt"
MANIFESTS = [ROOT / "package.xml", ROOT / "robustness_interfaces" / "package.xml"]
DEPENDENCY_KINDS = ("build_depends", "buildtool_depends", "build_export_depends", "buildtool_export_depends",
                    "exec_depends", "test_depends", "doc_depends")


def rosdep_keys():
    lines = KEYS_FILE.read_text().splitlines()
    return {line.strip() for line in lines if line.strip() and not line.startswith("#")}


def own_packages():
    from catkin_pkg.package import parse_package

    return {parse_package(str(path)).name for path in MANIFESTS}


def dependencies(path):
    """Every dependency key of a manifest (<depend> counts as build, build_export and exec)."""
    from catkin_pkg.package import parse_package

    pkg = parse_package(str(path))
    return {dep.name for kind in DEPENDENCY_KINDS for dep in getattr(pkg, kind)}


def test_key_list_names_its_source_and_is_a_jazzy_list():
    header = [line for line in KEYS_FILE.read_text().splitlines() if line.startswith("#")]
    assert re.search(r"github\.com/ros/rosdistro at commit [0-9a-f]{40}\b", "\n".join(header)), header
    keys = rosdep_keys()
    # a real Jazzy list: thousands of keys, the core ROS 2 packages and the system keys we use
    assert len(keys) > 3000
    assert {"rclpy", "launch_ros", "rosidl_default_generators", "python3-numpy", "python3-pybullet-pip"} <= keys
    # and not a list of guesses: keys that ros/rosdistro does not define are absent
    assert not {"python3-cma-pip", "python3-mcap-pip", "python3-mcap-ros2-support-pip"} & keys


@pytest.mark.parametrize("manifest", MANIFESTS, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_dependency_is_a_rosdep_key_or_a_workspace_package(manifest):
    deps = dependencies(manifest)
    assert deps, "no dependencies parsed"
    unknown = sorted(deps - rosdep_keys() - own_packages())
    assert not unknown, f"{manifest.relative_to(ROOT)}: rosdep cannot resolve {unknown}; " \
                        "a pip-only dependency belongs in setup.py PIP_ONLY"


def test_pip_only_requirements_have_no_rosdep_key():
    """A pip requirement that rosdep knows belongs in package.xml instead (checked on a key-list refresh)."""
    keys = rosdep_keys()
    pip_only = setup_py_list("PIP_ONLY")
    assert pip_only
    for name in pip_only:
        candidates = {f"python3-{name}", f"python3-{name}-pip", f"python3-{name.replace('-', '_')}-pip"}
        assert not candidates & keys, f"{name} has a rosdep key now: {sorted(candidates & keys)}"
