"""Packaging checks: package.xml is valid and matches setup.py, the code is lint-clean,
and the core stays free of ROS."""

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _setup_py():
    return (ROOT / "setup.py").read_text()


def test_package_xml_is_valid_format3_ament_python():
    from catkin_pkg.package import parse_package

    pkg = parse_package(str(ROOT / "package.xml"))
    pkg.validate()
    assert pkg.package_format == 3
    assert pkg.name == "robustness_ros"
    assert pkg.get_build_type() == "ament_python"
    version_py = (ROOT / "robustness_ros" / "core" / "version.py").read_text()  # setup.py reads the version there
    assert re.search(rf'__version__ = "{re.escape(pkg.version)}"', version_py), "version.py and package.xml differ"
    exec_deps = {d.name for d in pkg.exec_depends}
    assert {"rclpy", "sensor_msgs", "geometry_msgs", "robustness_interfaces", "launch", "launch_ros"} <= exec_deps
    import robustness_ros

    assert robustness_ros.__version__ == pkg.version


def test_interface_package_is_valid_ament_cmake():
    from catkin_pkg.package import parse_package

    pkg = parse_package(str(ROOT / "robustness_interfaces" / "package.xml"))
    pkg.validate()
    assert pkg.get_build_type() == "ament_cmake"
    assert "rosidl_interface_packages" in {g.name for g in pkg.member_of_groups}
    listed = re.findall(r'"((?:msg|srv|action)/\w+\.\w+)"', (ROOT / "robustness_interfaces" / "CMakeLists.txt").read_text())
    on_disk = sorted(str(p.relative_to(ROOT / "robustness_interfaces"))
                     for p in (ROOT / "robustness_interfaces").glob("*/*") if p.suffix in (".msg", ".srv", ".action"))
    assert sorted(listed) == on_disk, "CMakeLists.txt must list every interface file"


def test_setup_py_installs_marker_config_urdf_and_package_xml():
    tree = ast.parse(_setup_py())
    text = _setup_py()
    assert '"share/ament_index/resource_index/packages"' in text and (ROOT / "resource" / "robustness_ros").is_file()
    for share in ("config", "urdf", "launch"):
        assert f'share/{{PACKAGE}}/{share}' in text
    assert (ROOT / "setup.cfg").read_text().count("$base/lib/robustness_ros") == 2
    # every console script points at an importable module with a main()
    targets = re.findall(r'"([\w.]+):main"', text)
    assert targets, "no console scripts declared"
    for module in targets:
        path = ROOT / (module.replace(".", "/") + ".py")
        assert path.is_file(), f"console script target {module} does not exist"
        assert any(isinstance(n, ast.FunctionDef) and n.name == "main" for n in ast.parse(path.read_text()).body), module
    assert tree is not None


def test_ruff_lint_is_clean():
    ruff = Path(sys.executable).with_name("ruff")
    if not ruff.exists():
        pytest.skip("ruff is not installed in this environment")
    proc = subprocess.run([str(ruff), "check", "robustness_ros", "test", "bench", "launch"], cwd=ROOT,
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_core_imports_no_ros():
    """Importing the whole core must not pull in rclpy or any message package."""
    core = ROOT / "robustness_ros" / "core"
    modules = ["robustness_ros"] + sorted(
        "robustness_ros." + str(p.relative_to(ROOT / "robustness_ros")).removesuffix(".py").replace("/", ".")
        .removesuffix(".__init__")
        for p in core.rglob("*.py")
        if "bullet" not in p.parts  # pybullet is heavy but ROS-free; checked statically below
    )
    code = ("import importlib, sys\n"
            f"for m in {modules!r}: importlib.import_module(m)\n"
            "bad = sorted(m for m in sys.modules if m == 'rclpy' or m.startswith('rclpy.') or m.endswith('_msgs')"
            " or m.startswith('robustness_interfaces'))\n"
            "print(','.join(bad))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "", f"core imported ROS modules: {proc.stdout}"
    for path in core.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else (
                [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            for name in names:
                assert not (name.startswith("rclpy") or name.endswith("_msgs") or name.startswith("robustness_interfaces")), \
                    f"{path.relative_to(ROOT)} imports {name}"


# top-level import name -> the package.xml (rosdep) key that provides it
IMPORT_KEYS = {
    "numpy": "python3-numpy", "yaml": "python3-yaml", "matplotlib": "python3-matplotlib", "tqdm": "python3-tqdm",
    "numba": "python3-numba",  # rosdep has no -pip key for it; requirements.lock pins the tested 0.68.1
    "pybullet": "python3-pybullet-pip", "pybullet_data": "python3-pybullet-pip",
    "pybullet_utils": "python3-pybullet-pip", "mujoco": "python3-mujoco-pip",
}
# imports with no rosdep key -> the pip requirement of setup.py (PIP_ONLY, install_requires) that provides them
PIP_IMPORTS = {"cma": "cma", "mcap": "mcap", "mcap_ros2": "mcap-ros2-support",
               "zstandard": "mcap"}  # zstandard: mcap's zstd dependency
OPTIONAL_IMPORTS = {"ray"}  # the Ray backend: an optional extra, imported only when selected


def setup_py_list(name):
    """The list literal assigned to NAME at the top of setup.py (read without running it)."""
    for node in ast.parse(_setup_py()).body:
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == name for t in node.targets):
            return ast.literal_eval(node.value)
    raise AssertionError(f"setup.py assigns no {name}")


def test_every_third_party_import_is_declared():
    """What the code imports at run time is a package.xml key or a pip-only requirement of setup.py
    (and requirements.in pins it)."""
    from catkin_pkg.package import parse_package

    pkg = parse_package(str(ROOT / "package.xml"))
    declared = {d.name for d in pkg.exec_depends}
    pip_only = setup_py_list("PIP_ONLY")
    assert "install_requires=[\"setuptools\", *PIP_ONLY]" in _setup_py()
    stdlib = set(sys.stdlib_module_names)
    missing = {}
    for path in (ROOT / "robustness_ros").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [a.name.split(".")[0] for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module.split(".")[0]]
            else:
                continue
            for name in names:
                if name in stdlib or name == "robustness_ros" or name in OPTIONAL_IMPORTS:
                    continue
                if name in PIP_IMPORTS:
                    if PIP_IMPORTS[name] not in pip_only:
                        missing.setdefault(f"setup.py PIP_ONLY: {PIP_IMPORTS[name]}", str(path.relative_to(ROOT)))
                elif IMPORT_KEYS.get(name, name) not in declared:
                    missing.setdefault(f"package.xml: {IMPORT_KEYS.get(name, name)}", str(path.relative_to(ROOT)))
    assert not missing, f"imports not declared: {missing}"
    requirements = (ROOT / "requirements.in").read_text()
    for pip_name in ("pybullet", "mujoco", "numpy", "numba", "pyyaml", "matplotlib", "tqdm", *pip_only):
        assert re.search(rf"^{re.escape(pip_name)}\b", requirements, re.M), f"{pip_name} missing from requirements.in"
