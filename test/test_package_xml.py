"""package.xml declares every runtime import (issue 23): the imports of the package and of its launch files
(an ast walk; imports under `if TYPE_CHECKING:` are type hints and not counted) and the message packages of
msg_configs (imported by name at run time, nodes/_common.message_class) each map to an exec_depend, every
exec_depend is used, the test suite's imports are test_depends, and every `-pip` key is defined in
rosdep/shell_manipulator_sim.yaml with the pin of constraints.txt.

The keys that are not ROS packages were looked up in the rosdistro's rosdep/python.yaml: python3-numpy, -scipy,
-yaml, -ruamel.yaml, -numba, -matplotlib, -sklearn, -tqdm, -pytest, -hypothesis, -pil, -websocket (the live-view benchmark's client) and
python3-rosbags-pip are defined there; llvmlite, threadpoolctl, distributed and foxglove-sdk have no key, so
they get -pip keys of our own."""
from __future__ import annotations

import ast
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import yaml

from shell_manipulator_sim.topics import load_topics

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = "shell_manipulator_sim"
ROS_PACKAGES = {"rclpy", "rcl_interfaces", "std_msgs", "sensor_msgs", "geometry_msgs", "diagnostic_msgs",
                "rosgraph_msgs", "std_srvs", "ament_index_python", "launch", "launch_ros"}
PYTHON_KEYS = {                    # import name -> rosdep key
    "numpy": "python3-numpy", "scipy": "python3-scipy", "yaml": "python3-yaml", "ruamel": "python3-ruamel.yaml",
    "numba": "python3-numba", "llvmlite": "python3-llvmlite-pip", "matplotlib": "python3-matplotlib",
    "sklearn": "python3-sklearn", "tqdm": "python3-tqdm", "threadpoolctl": "python3-threadpoolctl-pip",
    "distributed": "python3-distributed-pip", "rosbags": "python3-rosbags-pip",
    "foxglove": "python3-foxglove-sdk-pip",
    "pytest": "python3-pytest", "hypothesis": "python3-hypothesis", "PIL": "python3-pil",
    "websocket": "python3-websocket",
}
# keys needed without a Python import: `ros2 launch` (ros2launch) and the XML launch file's parser
EXTRA_EXEC = {"ros2launch", "launch_xml"}


def _type_checking_blocks(tree) -> set[int]:
    skipped = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            skipped.update(id(n) for child in node.body for n in ast.walk(child))
    return skipped


def top_level_imports(paths) -> dict[str, set[str]]:
    """{top-level module: files} of absolute imports outside the standard library and this package."""
    out: dict[str, set[str]] = {}
    local = {p.stem for p in (ROOT / "test").glob("*.py")} | {"conftest"}
    for path in paths:
        tree = ast.parse(path.read_text())
        skipped = _type_checking_blocks(tree)
        for node in ast.walk(tree):
            if id(node) in skipped:
                continue
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.split(".")[0]
                if top not in sys.stdlib_module_names and top != PACKAGE and top not in local:
                    out.setdefault(top, set()).add(str(path.relative_to(ROOT)))
    return out


def key_of(module: str) -> str:
    if module in ROS_PACKAGES:
        return module
    assert module in PYTHON_KEYS, f"import {module}: no rosdep key known (add it to package.xml and here)"
    return PYTHON_KEYS[module]


def declared(kind: str) -> list[str]:
    return [e.text.strip() for e in ET.parse(ROOT / "package.xml").getroot().findall(kind)]


def runtime_imports() -> dict[str, set[str]]:
    files = sorted((ROOT / PACKAGE).rglob("*.py")) + sorted((ROOT / "launch").glob("*.py"))
    imports = top_level_imports(files)
    for spec in load_topics().topics():                     # message classes imported by name
        imports.setdefault(spec.msg_type.split("/")[0], set()).add("msg_configs/topics.yaml")
    return imports


def test_every_runtime_import_is_an_exec_depend_and_every_exec_depend_is_used():
    exec_depends = declared("exec_depend")
    assert len(exec_depends) == len(set(exec_depends))
    imports = runtime_imports()
    needed = {key_of(module) for module in imports}
    missing = {key_of(m): sorted(files)[:2] for m, files in imports.items() if key_of(m) not in exec_depends}
    assert not missing, f"imported but not declared: {missing}"
    unused = set(exec_depends) - needed - EXTRA_EXEC
    assert not unused, f"declared but never imported: {unused}"
    assert EXTRA_EXEC <= set(exec_depends)
    # the list: every one of these is imported and declared
    assert {"numba", "llvmlite", "rosbags", "matplotlib", "sklearn", "tqdm", "threadpoolctl", "ruamel",
            "distributed", "foxglove"} <= set(imports)


def test_the_test_suite_imports_are_test_or_exec_depends():
    imports = top_level_imports(sorted((ROOT / "test").rglob("*.py")))
    known = set(declared("exec_depend")) | set(declared("test_depend"))
    missing = {key_of(m) for m in imports} - known
    assert not missing, missing
    assert "websocket" in imports


def test_pip_keys_are_defined_with_the_pinned_packages():
    rules = yaml.safe_load((ROOT / "rosdep" / f"{PACKAGE}.yaml").read_text())
    pins = {}
    for line in (ROOT / "constraints.txt").read_text().splitlines():
        if "==" in line and not line.startswith("#"):
            name, version = line.split("==")
            pins[name.strip().lower()] = version.strip()
    ours = [k for k in declared("exec_depend") + declared("test_depend") if k.endswith("-pip")
            and k != "python3-rosbags-pip"]                 # rosbags: the rosdistro's own -pip key
    assert sorted(ours) == sorted(rules), (ours, sorted(rules))
    for key in ours:
        for platform in ("debian", "ubuntu"):
            (requirement,) = rules[key][platform]["pip"]["packages"]
            name, version = requirement.split("==")
            assert pins.get(name.lower()) == version, (key, requirement, pins.get(name.lower()))
