"""The launch files, checked without `launch` (not in the Python package index, so not installable here).

Each launch/*.launch.py is imported with stand-ins for launch and launch_ros that keep the
signatures of the Jazzy classes used and record what the file builds. Checked: it defines
generate_launch_description(); every Node is an executable of setup.py's entry points; every
parameter it sets is one that node declares (read from the node's declare(...) calls), of the
declared type, and an argument's default is the node's own default; every LaunchConfiguration
refers to a declared argument, and every argument is used; each node takes the `namespace`
argument. The parameter files in config/ros/ are keyed `/**` (they apply under any namespace)
and set only parameters their node declares. And `ros2 launch robustness_ros NAME` finds each
launch file in the embedded set-up: :func:`find_share_file` does what ros2launch does (the
package's share directory from the ament index, searched with os.walk, which does not follow
linked folders). What is not checked: that `ros2 launch` runs them (no launch here).
"""

import ast
import importlib
import importlib.util
import sys
import types
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
LAUNCH_FILES = sorted((ROOT / "launch").glob("*.launch.py"))
EXPECTED_NODES = {"minrad.launch.py": {"minrad_server", "simulator_node"}, "replay.launch.py": {"replay_node"}}


class Recorded:
    """Base of the stand-ins: keeps the arguments a constructor was called with."""

    def __init__(self, **kwargs):
        self.kwargs = kwargs


class LaunchDescription(Recorded):
    def __init__(self, initial_entities=None, *, deprecated_reason=None):
        super().__init__(entities=list(initial_entities or []))


class DeclareLaunchArgument(Recorded):
    def __init__(self, name, *, default_value=None, description=None, choices=None, **kwargs):
        super().__init__(name=name, default_value=default_value, description=description, choices=choices)


class LaunchConfiguration(Recorded):
    def __init__(self, variable_name, *, default=None):
        super().__init__(variable_name=variable_name, default=default)


class ParameterValue(Recorded):
    def __init__(self, value, *, value_type=None):
        super().__init__(value=value, value_type=value_type)


# the keyword arguments launch_ros.actions.Node takes, its own and ExecuteProcess's / Action's
NODE_KWARGS = {"executable", "package", "name", "namespace", "exec_name", "parameters", "remappings", "ros_arguments",
               "arguments", "output", "emulate_tty", "respawn", "respawn_delay", "sigterm_timeout", "sigkill_timeout",
               "cwd", "env", "additional_env", "prefix", "condition", "on_exit"}


class IfCondition(Recorded):
    def __init__(self, predicate_expression):
        super().__init__(predicate=predicate_expression)


class Node(Recorded):
    def __init__(self, **kwargs):
        unknown = set(kwargs) - NODE_KWARGS
        if unknown:
            raise TypeError(f"Node() got unexpected keyword arguments {sorted(unknown)}")
        if "executable" not in kwargs:
            raise TypeError("Node() missing required keyword argument 'executable'")
        super().__init__(**kwargs)


def stub_modules():
    modules = {}
    for name, members in {
        "launch": {"LaunchDescription": LaunchDescription},
        "launch.actions": {"DeclareLaunchArgument": DeclareLaunchArgument},
        "launch.conditions": {"IfCondition": IfCondition},
        "launch.substitutions": {"LaunchConfiguration": LaunchConfiguration},
        "launch_ros": {},
        "launch_ros.actions": {"Node": Node},
        "launch_ros.parameter_descriptions": {"ParameterValue": ParameterValue},
    }.items():
        module = types.ModuleType(name)
        module.__dict__.update(members)
        modules[name] = module
    return modules


def load_description(path, monkeypatch):
    for name, module in stub_modules().items():
        monkeypatch.setitem(sys.modules, name, module)
    spec = importlib.util.spec_from_file_location(f"launch_file_{path.name.split('.')[0]}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    description = module.generate_launch_description()
    assert isinstance(description, LaunchDescription), type(description)
    return description.kwargs["entities"]


def node_targets():
    """setup.py's NODES: executable -> module path."""
    for node in ast.parse((ROOT / "setup.py").read_text()).body:
        if isinstance(node, ast.Assign) and getattr(node.targets[0], "id", "") == "NODES":
            return {name: target.split(":")[0] for name, target in ast.literal_eval(node.value).items()}
    raise AssertionError("setup.py has no NODES")


IMPLICIT = {"use_sim_time": False}  # what rclpy declares on every node


def declared_parameters(module):
    """name -> type of the default (None when not a literal) for every parameter a node module
    declares, with params.declare(NAME, DEFAULT, ...) or declare_parameter(NAME, DEFAULT), its own
    or in the sibling modules it imports from, and rclpy's own (:data:`IMPLICIT`)."""
    return {name: literal_type(default) for name, default in declarations(module).items()}


def declared_defaults(module):
    """name -> default for every parameter :func:`declared_parameters` finds whose default is a literal."""
    out = {}
    for name, default in declarations(module).items():
        try:
            out[name] = ast.literal_eval(default)
        except ValueError:
            pass
    return out


def declarations(module):
    """name -> the default's expression (an ast node) of every parameter a node module declares."""
    path = ROOT / (module.replace(".", "/") + ".py")
    tree = ast.parse(path.read_text())
    declared = {name: ast.Constant(value) for name, value in IMPLICIT.items()}
    siblings = [n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.level == 1 and n.module]
    for sibling in siblings:
        if (path.parent / f"{sibling}.py").is_file():
            declared.update(declarations(f"{module.rsplit('.', 1)[0]}.{sibling}"))
    for call in ast.walk(tree):
        if not isinstance(call, ast.Call):
            continue
        func = call.func.id if isinstance(call.func, ast.Name) else getattr(call.func, "attr", "")
        if func == "declare" and getattr(getattr(call.func, "value", None), "id", "") == "GoalLimits":  # limits.<field>, ints
            declared.update({f"limits.{field}": ast.Constant(default)
                             for field, (default, _) in constant(module, call.args[1]).items()})
            continue
        if func == "declare":  # params.declare(NAME, DEFAULT, ...), or declare(node, NAME, DEFAULT, ...)
            args = call.args if isinstance(call.func, ast.Attribute) else call.args[1:]
        elif func == "declare_strings":  # params.declare_strings(NAME, DESCRIPTION, default=...): a list
            args = call.args[:1] + [ast.List([])]
        else:
            args = call.args if func == "declare_parameter" else None
        name = constant(module, args[0]) if args else None
        if isinstance(name, str):
            declared[name] = args[1] if len(args) > 1 else ast.Name("unknown")
    return declared


def constant(module, node):
    """The value of a literal, or of a module-level name the module has (imported or its own)."""
    if isinstance(node, ast.Constant):
        return node.value
    if isinstance(node, ast.Name):
        return getattr(importlib.import_module(module), node.id, None)
    return None


def flattened(parameters: dict, prefix: str = "") -> dict:
    """A parameter file's nested keys as the dotted names a node receives (limits: samples: -> limits.samples)."""
    out = {}
    for key, value in parameters.items():
        if isinstance(value, dict):
            out.update(flattened(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def literal_type(node):
    """The type of a literal default (-1 too), None for a name or an expression."""
    try:
        return type(ast.literal_eval(node))
    except ValueError:
        return None


def configurations(value):
    """Names of the LaunchConfigurations inside a parameter value (or a Node's namespace)."""
    if isinstance(value, LaunchConfiguration):
        return [value.kwargs["variable_name"]]
    if isinstance(value, ParameterValue):
        return configurations(value.kwargs["value"])
    if isinstance(value, list | tuple):
        return [name for item in value for name in configurations(item)]
    return []


def test_there_are_launch_files_and_setup_py_installs_them():
    assert {p.name for p in LAUNCH_FILES} == set(EXPECTED_NODES)
    assert 'sorted(glob("launch/*.launch.py"))' in (ROOT / "setup.py").read_text()


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_launch_file(path, monkeypatch):
    tree = ast.parse(path.read_text())  # valid Python
    assert any(isinstance(n, ast.FunctionDef) and n.name == "generate_launch_description" for n in tree.body)
    entities = load_description(path, monkeypatch)
    arguments = {e.kwargs["name"]: e.kwargs for e in entities if isinstance(e, DeclareLaunchArgument)}
    nodes = [e for e in entities if isinstance(e, Node)]
    assert {n.kwargs["executable"] for n in nodes} == EXPECTED_NODES[path.name]

    targets = node_targets()
    used = set()
    for node in nodes:
        executable = node.kwargs["executable"]
        assert node.kwargs.get("package") == "robustness_ros", executable
        assert executable in targets, f"{executable} is not an entry point of setup.py"
        assert configurations(node.kwargs.get("namespace")) == ["namespace"], \
            f"{path.name}: {executable} does not take the namespace argument"
        used.update(configurations(node.kwargs["namespace"]))
        if "condition" in node.kwargs:  # IfCondition(LaunchConfiguration(...)): a true/false argument
            condition = configurations(node.kwargs["condition"].kwargs["predicate"])
            assert condition and arguments[condition[0]]["default_value"] in ("true", "false"), condition
            used.update(condition)
        declared = declared_parameters(targets[executable])
        defaults = declared_defaults(targets[executable])
        assert declared, f"no parameters found in {targets[executable]}"
        for group in node.kwargs.get("parameters") or []:
            assert isinstance(group, dict), f"{executable}: parameter files are not checked here: {group!r}"
            for name, value in group.items():
                assert name in declared, f"{path.name}: {executable} declares no parameter {name!r}"
                kind = value.kwargs["value_type"] if isinstance(value, ParameterValue) else type(value)
                if declared[name] is not None and not isinstance(value, LaunchConfiguration):
                    assert kind is declared[name], f"{executable}.{name}: {kind} given, {declared[name]} declared"
                argument = configurations(value)
                default = arguments[argument[0]]["default_value"] if argument else None
                if default is not None and name in defaults:  # None: a required argument
                    assert typed(default, kind) == defaults[name], \
                        f"{path.name}: argument {argument[0]} defaults to {default!r}, {executable}'s {name} to " \
                        f"{defaults[name]!r}"
                used.update(argument)
    assert used <= set(arguments), f"undeclared launch arguments: {sorted(used - set(arguments))}"
    assert set(arguments) <= used, f"launch arguments no node uses: {sorted(set(arguments) - used)}"
    for name, argument in arguments.items():
        assert argument["description"], f"argument {name} has no description"


def typed(text: str, kind):
    """A launch argument's text as the node receives it through ParameterValue(value_type=kind)."""
    if kind is bool:
        assert text in ("true", "false"), text
        return text == "true"
    return kind(text)


def test_parameter_files_apply_under_any_namespace():
    """config/ros/NODE.yaml is keyed `/**` and sets only what NODE declares, with its types."""
    import yaml

    targets = node_targets()
    files = sorted((ROOT / "config" / "ros").glob("*.yaml"))
    assert files
    for path in files:
        doc = yaml.safe_load(path.read_text())
        assert list(doc) == ["/**"], f"{path.name}: keyed {list(doc)}, not /** (a namespaced node would ignore it)"
        assert path.stem in targets, f"{path.name}: no node {path.stem}"
        declared = declared_parameters(targets[path.stem])
        for name, value in flattened(doc["/**"]["ros__parameters"]).items():
            assert name in declared or name.startswith("design."), f"{path.name}: {path.stem} declares no {name}"
            if declared.get(name) is not None:
                assert type(value) is declared[name], f"{path.name}: {name} is {type(value)}, not {declared[name]}"


def find_share_file(package: str, file_name: str) -> list[Path]:
    """Every file ``file_name`` in ``package``'s share directory, found as ``ros2 launch PACKAGE FILE``
    finds a launch file: the package's prefix is the first one on AMENT_PREFIX_PATH whose ament
    index lists it (share/ament_index/resource_index/packages/PACKAGE), and share/PACKAGE of that
    prefix is walked with os.walk, which lists linked files but does not enter linked folders."""
    import os

    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix and (Path(prefix) / "share" / "ament_index" / "resource_index" / "packages" / package).is_file():
            share = os.path.join(prefix, "share", package)
            return [Path(root, name) for root, _dirs, files in os.walk(share) for name in files if name == file_name]
    raise AssertionError(f"package {package} is not in the ament index of AMENT_PREFIX_PATH")


def test_ros2_launch_finds_the_launch_files_by_package_name(tmp_path):
    """In the embedded set-up (./run.sh installs share/robustness_ros): each launch file and
    parameter file is found exactly once, and is the source tree's file (not a stale copy). The
    finder itself does not see a file behind a linked folder (what hid them before)."""
    for path in [*LAUNCH_FILES, *sorted((ROOT / "config" / "ros").glob("*.yaml"))]:
        found = find_share_file("robustness_ros", path.name)
        assert len(found) == 1, f"{path.name}: found {found} in the share directory"
        assert found[0].read_bytes() == path.read_bytes(), f"{found[0]} differs from {path} (run ./run.sh setup)"
    prefix = tmp_path / "prefix"
    (prefix / "share" / "ament_index" / "resource_index" / "packages").mkdir(parents=True)
    (prefix / "share" / "ament_index" / "resource_index" / "packages" / "linked_pkg").touch()
    (prefix / "share" / "linked_pkg").mkdir()
    (prefix / "share" / "linked_pkg" / "launch").symlink_to(ROOT / "launch", target_is_directory=True)
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("AMENT_PREFIX_PATH", str(prefix))
        assert find_share_file("linked_pkg", "minrad.launch.py") == []


def test_parameter_reader_sees_the_nodes_declarations():
    """The reader the launch test relies on finds what the nodes declare (and their types)."""
    targets = node_targets()
    simulator = declared_parameters(targets["simulator_node"])
    assert simulator["experiment"] is str and simulator["rate"] is float
    replay = declared_parameters(targets["replay_node"])
    assert {"log": str, "trial": int, "rate": float, "loop": bool, "gap": float}.items() <= replay.items()
    assert declared_parameters(targets["minrad_server"])["workers"] is int
    assert declared_defaults(targets["simulator_node"])["rate"] == 50.0
    assert declared_parameters(targets["replay_node"])["use_sim_time"] is bool
