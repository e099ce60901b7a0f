"""robustness_ros: an ament_python package (installable with colcon or pip)."""

import re
from glob import glob
from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "robustness_ros"
VERSION = re.search(r'__version__ = "([^"]+)"', Path(__file__).with_name(PACKAGE).joinpath("core", "version.py").read_text())[1]

# Node executables: installed to lib/robustness_ros so `ros2 run robustness_ros NAME` finds them.
NODES = {
    "simulator_node": "robustness_ros.nodes.simulator_node:main",
    "minrad_server": "robustness_ros.nodes.minrad_server:main",
    "replay_node": "robustness_ros.nodes.replay_node:main",
    "optimizer_node": "robustness_ros.nodes.optimizer_node:main",
}

# Run-time dependencies without a rosdep key (none in ros/rosdistro for Jazzy): pip installs them.
# Everything else is declared in package.xml and installed by rosdep.
PIP_ONLY = ["cma", "mcap", "mcap-ros2-support"]

setup(
    name=PACKAGE,
    version=VERSION,
    packages=find_packages(include=[PACKAGE, f"{PACKAGE}.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", sorted(glob("config/*.yaml"))),
        (f"share/{PACKAGE}/config/ros", sorted(glob("config/ros/*.yaml"))),
        (f"share/{PACKAGE}/urdf", sorted(glob("urdf/*.urdf"))),
        (f"share/{PACKAGE}/launch", sorted(glob("launch/*.launch.py"))),  # ros2 launch robustness_ros NAME
    ],
    install_requires=["setuptools", *PIP_ONLY],
    # colcon test picks pytest when "pytest" is a test extra (setuptools >= 72 drops tests_require,
    # and colcon then falls back to unittest, which finds no test here)
    extras_require={"test": ["pytest", "pytest-timeout", "hypothesis", "rosbags"], "ray": ["ray"]},
    zip_safe=True,
    maintainer="robustness_ros maintainers",
    maintainer_email="maintainers@robustness-ros.dev",
    description="Robustness (minimal radius of the recoverable disturbance set) of simulated robots, and design optimisation for it.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [f"{name} = {target}" for name, target in NODES.items()]
        + ["robustness = robustness_ros.cli:main"],
    },
)
