"""The launch files (launch/live_comparison.launch.py and .xml), without the launch package (not on PyPI): the
Python one compiles and its nodes are read off its syntax tree, the XML one is read with ElementTree; both start
the same five nodes with the same parameters in the `namespace` argument, every executable is one of setup.py,
every parameter one the node declares, and setup.py installs the launch files and the layout."""
from __future__ import annotations

import ast
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent
PY_LAUNCH = ROOT / "launch" / "live_comparison.launch.py"
XML_LAUNCH = ROOT / "launch" / "live_comparison.launch.xml"
NODES = {"simulator", "comparison", "recorder", "live_view", "bag_player"}


def python_launch() -> tuple[dict[str, str], dict[str, dict]]:
    """(arguments {name: default or '<expr>'}, nodes {executable: {parameter: value}}) of the Python file;
    a parameter given by a launch argument is '$(var name)', as the XML writes it."""
    source = PY_LAUNCH.read_text()
    tree = ast.parse(source)
    compile(source, str(PY_LAUNCH), "exec")
    arguments = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and any(getattr(t, "id", "") == "ARGUMENTS" for t in node.targets):
            for item in node.value.elts:
                name, default = item.elts[0].value, item.elts[1]
                arguments[name] = default.value if isinstance(default, ast.Constant) else "<expr>"
    nodes = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, "id", "") == "node":
            executable, params = node.args[0].value, node.args[1]
            values = {}
            for key, value in zip(params.keys, params.values):
                if isinstance(value, ast.Subscript):          # arg["name"]: a launch argument
                    values[key.value] = f"$(var {value.slice.value})"
                else:
                    values[key.value] = ast.literal_eval(value)
            nodes[executable] = values
    helper = next(n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef) and n.name == "node")
    ros_node = next(n for n in ast.walk(helper) if isinstance(n, ast.Call) and getattr(n.func, "id", "") == "Node")
    keywords = {k.arg: k.value for k in ros_node.keywords}
    assert getattr(keywords["namespace"], "id", "") == "ns"        # every node in the namespace argument
    assert re.search(r'ns = arg\["namespace"\]', source)
    return arguments, nodes


def xml_launch() -> tuple[dict[str, str], dict[str, dict], set[str]]:
    root = ET.parse(XML_LAUNCH).getroot()
    assert root.tag == "launch"
    arguments = {a.get("name"): a.get("default") for a in root.findall("arg")}
    nodes, namespaces = {}, set()
    for node in root.findall("node"):
        assert node.get("pkg") == "shell_manipulator_sim" and node.get("name") == node.get("exec")
        namespaces.add(node.get("namespace"))
        nodes[node.get("exec")] = {p.get("name"): p.get("value") for p in node.findall("param")}
    return arguments, nodes, namespaces


def declared_parameters(executable: str) -> set[str]:
    target = next(line for line in (ROOT / "setup.py").read_text().splitlines() if f'"{executable}":' in line)
    module = re.search(r'nodes\.(\w+):main', target).group(1)
    text = (ROOT / "shell_manipulator_sim" / "nodes" / f"{module}.py").read_text()
    return set(re.findall(r'declare\(\s*self,\s*"(\w+)"', text))


def test_python_launch_file_starts_the_five_nodes_in_the_namespace():
    arguments, nodes = python_launch()
    assert set(nodes) == NODES
    assert arguments["namespace"] == "" and arguments["port"] == "8765" and arguments["host"] == "127.0.0.1"
    assert nodes["live_view"] == {"host": "$(var host)", "port": "$(var port)", "display_rate": "$(var display_rate)"}
    for executable, params in nodes.items():
        unknown = set(params) - declared_parameters(executable)
        assert not unknown, (executable, unknown)
        for value in params.values():
            if isinstance(value, str) and value.startswith("$(var "):
                assert value[6:-1] in arguments, value


def test_xml_launch_file_matches_the_python_one():
    py_arguments, py_nodes = python_launch()
    arguments, nodes, namespaces = xml_launch()
    assert namespaces == {"$(var namespace)"}
    assert set(arguments) == set(py_arguments)
    assert {k: v for k, v in arguments.items() if k != "bag"} == {k: v for k, v in py_arguments.items() if k != "bag"}
    assert arguments["bag"] == "$(find-pkg-share shell_manipulator_sim)/bags/luffing_load_clean"
    assert set(nodes) == NODES
    for executable, params in nodes.items():
        # XML values are YAML, as launch_xml reads them
        parsed = {k: (v if v.startswith("$(") else yaml.safe_load(v)) for k, v in params.items()}
        assert parsed == py_nodes[executable], executable


def test_setup_installs_the_launch_files_and_the_layout():
    tree = ast.parse((ROOT / "setup.py").read_text())
    shared = {n.args[0].value for n in ast.walk(tree)
              if isinstance(n, ast.Call) and getattr(n.func, "id", "") == "share_tree"}
    assert {"launch", "layouts", "bags"} <= shared
    assert (ROOT / "layouts" / "live_comparison.json").is_file()
    executables = re.findall(r'"(\w+)": f"\{PACKAGE\}\.nodes', (ROOT / "setup.py").read_text())
    assert NODES <= set(executables)
