"""The repository in a ROS 2 workspace, as the README's "Use in a ROS 2 workspace" lays it out.

A scratch workspace gets this repository as src/robustness_ros and the documented link
src/robustness_interfaces -> robustness_ros/robustness_interfaces: colcon and rosdep stop
descending at a package.xml, so the nested interface package is only found through the link.
Then a plain `colcon build` builds both packages and `colcon test` runs pytest (a quick subset).
"""

import ast
import os
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
LINK = ("robustness_interfaces", "robustness_ros/robustness_interfaces")  # src/<name> -> <target>
EXPECTED = {"robustness_ros": "ros.ament_python", "robustness_interfaces": "ros.ament_cmake"}

pytestmark = pytest.mark.slow


def colcon_executable():
    beside = Path(sys.executable).with_name("colcon")
    return str(beside) if beside.exists() else shutil.which("colcon")


def copy_repository(dest):
    """What a clone holds: the tracked files plus new ones not ignored (so local edits are tested)."""
    try:
        listed = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"], cwd=ROOT,
                                capture_output=True, check=True).stdout.decode().split("\0")
    except (OSError, subprocess.CalledProcessError):  # not a git checkout: everything but build output
        shutil.copytree(ROOT, dest, symlinks=True, ignore=shutil.ignore_patterns(
            ".git", ".venv", "build", "install", "log", "out", "__pycache__", "*.egg-info"))
        return
    for name in filter(None, listed):
        source = ROOT / name
        if source.is_file():  # ls-files also lists deleted, not yet committed files
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, dest / name)


class Workspace:
    """A scratch workspace whose src/ holds a copy of this repository, with or without the link."""

    def __init__(self, root, *, link):
        colcon = colcon_executable()
        if colcon is None:
            pytest.skip("colcon is not installed (colcon-common-extensions, pinned in requirements.in)")
        self.root, self.colcon = root, colcon
        copy_repository(root / "src" / "robustness_ros")
        if link:
            (root / "src" / LINK[0]).symlink_to(LINK[1], target_is_directory=True)
        self.env = {k: v for k, v in os.environ.items() if k != "COLCON_DEFAULTS_FILE"}
        self.env["COLCON_HOME"] = str(root / ".colcon")  # no user defaults or mixins

    def colcon_run(self, *args, timeout=600):
        proc = subprocess.run([self.colcon, *args], cwd=self.root, env=self.env, capture_output=True, text=True,
                              timeout=timeout)
        assert proc.returncode == 0, f"colcon {' '.join(args)} failed:\n{proc.stdout[-4000:]}\n{proc.stderr[-4000:]}"
        return proc.stdout


def listed_packages(ws):
    packages = {}
    for line in ws.colcon_run("list").splitlines():  # name, path, (type)
        name, _path, kind = line.split("\t")
        packages[name] = kind.strip("()")
    return packages


def found_by_rosdep(src):
    """The packages `rosdep install --from-paths src` sees (rosdep crawls with catkin_pkg)."""
    from catkin_pkg.packages import find_packages

    return {pkg.name for pkg in find_packages(str(src)).values()}


def test_nested_interface_package_is_not_found_without_the_link(tmp_path):
    ws = Workspace(tmp_path, link=False)
    assert listed_packages(ws) == {"robustness_ros": "ros.ament_python"}
    assert found_by_rosdep(tmp_path / "src") == {"robustness_ros"}


@pytest.mark.timeout(900)  # the interface package's cmake build is ~1 min alone, more on a busy machine
def test_plain_colcon_build_and_test_with_the_link(tmp_path):
    ws = Workspace(tmp_path, link=True)
    assert listed_packages(ws) == EXPECTED
    assert found_by_rosdep(tmp_path / "src") == set(EXPECTED)

    output = ws.colcon_run("build")
    assert "Summary: 2 packages finished" in output, output
    assert "Unknown distribution option" not in output
    install = tmp_path / "install"
    interfaces = install / "robustness_interfaces"
    assert (interfaces / "share" / "robustness_interfaces" / "package.xml").is_file()
    assert list(interfaces.glob("lib/python3*/site-packages/robustness_interfaces/msg/_disturbance.py"))
    assert (interfaces / "lib" / "librobustness_interfaces__rosidl_typesupport_c.so").is_file()
    share = install / "robustness_ros" / "share"
    assert (share / "ament_index" / "resource_index" / "packages" / "robustness_ros").is_file()
    assert (share / "robustness_ros" / "package.xml").is_file()
    assert (share / "robustness_ros" / "config" / "laikago_push.yaml").is_file()
    assert (share / "robustness_ros" / "urdf" / "pendulum.urdf").is_file()
    from test.test_launch_files import find_share_file  # as `ros2 launch robustness_ros FILE` finds it

    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("AMENT_PREFIX_PATH", f"{install / 'robustness_ros'}{os.pathsep}{os.environ['AMENT_PREFIX_PATH']}")
        for launch_file in ("minrad.launch.py", "replay.launch.py", "minrad_server.yaml", "simulator_node.yaml"):
            assert len(find_share_file("robustness_ros", launch_file)) == 1, launch_file
    for node in ("minrad_server", "simulator_node", "replay_node", "optimizer_node", "robustness"):
        assert os.access(install / "robustness_ros" / "lib" / "robustness_ros" / node, os.X_OK), node

    # colcon test: the pytest step (not the unittest fallback, which finds 0 tests here)
    ws.colcon_run("test", "--packages-select", "robustness_ros", "--pytest-args", "test/test_rosdep_keys.py")
    junit = tmp_path / "build" / "robustness_ros" / "pytest.xml"
    assert junit.is_file(), "colcon test did not run pytest"
    suite = ET.parse(junit).getroot()
    suite = suite if suite.tag == "testsuite" else suite.find("testsuite")
    assert int(suite.get("tests")) >= 4 and int(suite.get("failures")) == 0 and int(suite.get("errors")) == 0


def test_setup_py_declares_pytest_as_a_test_extra():
    """colcon finds pytest in extras_require["test"]; setuptools >= 72 ignores tests_require."""
    call = next(node for node in ast.walk(ast.parse((ROOT / "setup.py").read_text()))
                if isinstance(node, ast.Call) and getattr(node.func, "id", "") == "setup")
    keywords = {k.arg: k.value for k in call.keywords}
    assert "tests_require" not in keywords
    assert "pytest" in ast.literal_eval(keywords["extras_require"])["test"]


def test_readme_lays_out_the_tested_workspace():
    """The README's workspace commands are the ones tested here (link, plain build, pip-only requirements)."""
    from test.test_package import setup_py_list

    readme = (ROOT / "README.md").read_text()
    section = readme[readme.index("## Use in a ROS 2 workspace"):]
    section = section[:section.index("\n## ", 1)]
    commands = [line.split("#")[0].strip() for block in section.split("```bash")[1:]
                for line in block.split("```")[0].splitlines()]
    assert f"ln -s {LINK[1]} {LINK[0]}" in commands
    assert "colcon build" in commands
    assert "rosdep install --from-paths src --ignore-src -y" in commands
    assert f"pip install {' '.join(setup_py_list('PIP_ONLY'))}" in commands
    for launch_file in re.findall(r"ros2 launch robustness_ros (\S+)", section):
        assert (ROOT / "launch" / launch_file).is_file(), launch_file
