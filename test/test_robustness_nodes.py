"""Robustness of the node executables (setup.py NODE_EXECUTABLES) and `shell-manipulator play` against bad
input: run as processes through shell_manipulator_sim.testing.NodeProcess (loopback discovery, this
worker's domain id), each must log exactly one error line naming what is wrong and exit with code 2 - no
traceback, no other stderr text - and leave the output directory as it was.

To add a node or a case: an entry in NODE_CASES. All processes start at once (each spends its first
second importing rclpy), so the whole matrix costs a few seconds.
"""
from __future__ import annotations

import re
import sys

import pytest

import robustness_cases as rc
from node_testing import error_lines, start_node, wait_exit
from shell_manipulator_sim import testing

ROOT = rc.ROOT


@pytest.fixture(scope="module")
def bags(tmp_path_factory) -> dict:
    base = tmp_path_factory.mktemp("node_robustness")
    out = {name: make(base)[0] for name, make in rc.BAG_CASES.items()}
    out["good"] = rc.write_rig_bag(base / "good", signals=["piston_position", "pressure_rodless", "pressure_rod"])
    data = rc.load_yaml(ROOT / "config" / "rig.yaml")
    rc.set_dotted(data, "joints.restitutoin", 0.9)
    out["params_unknown"] = base / "rig_unknown.yaml"
    out["params_unknown"].write_text(rc.dump_yaml(data))
    data = rc.load_yaml(ROOT / "config" / "rig.yaml")
    rc.set_dotted(data, "joints.radial_clearance", "0.025 mm")
    out["params_unit"] = base / "rig_unit.yaml"
    out["params_unit"].write_text(rc.dump_yaml(data))
    return out


# node module -> list of (case name, parameters(bags, out), text of the error line (regular expression))
NODE_CASES: dict[str, list] = {
    "bag_player": [
        ("no metadata", lambda b, out: {"bag_path": b["no_metadata"]}, r"no_metadata.*metadata"),
        ("overwritten", lambda b, out: {"bag_path": b["overwritten"]}, r"overwritten_rig: cannot (open|read) bag"),
        ("garbage metadata", lambda b, out: {"bag_path": b["garbage_metadata"]}, r"cannot open bag.*metadata\.yaml"),
        ("wrong type", lambda b, out: {"bag_path": b["wrong_type"]},
         r"/rig/pressure_rod has type sensor_msgs/msg/JointState"),
        ("empty", lambda b, out: {"bag_path": b["empty"]}, r"empty_rig: the bag has no topics"),
    ],
    "recorder": [
        ("bag_path is a file", lambda b, out: {"bag_path": out / "keep.txt", "overwrite": True},
         r"keep\.txt: exists and is not a bag directory"),
        ("no such directory", lambda b, out: {"bag_path": out / "none" / "bag"},
         r"parent directory .*none does not exist"),
        ("unknown topic", lambda b, out: {"bag_path": out / "bag", "topics": ["/rig/nope"]}, r"/rig/nope"),
    ],
    "comparison": [
        ("report in no directory", lambda b, out: {"report_path": out / "none" / "r.json"},
         r"parameter report_path: directory .*none does not exist"),
        ("csv rate", lambda b, out: {"csv_path": out / "c.csv", "csv_rate": -1.0}, r"parameter csv_rate"),
        ("realtime priority", lambda b, out: {"realtime_priority": 120}, r"parameter realtime_priority=120"),
    ],
    "simulator": [
        ("missing params file", lambda b, out: {"params_file": out / "nope.yaml"}, r"nope\.yaml.*file not found"),
        ("unknown key", lambda b, out: {"params_file": b["params_unknown"]}, r"joints\.restitutoin: unknown key"),
        ("override out of range", lambda b, out: {"overrides": ["joints.restitution=1.5"]},
         r"joints\.restitution: must be <= 1"),
    ],
    "friction_identification": [
        ("NaN sample", lambda b, out: {"bag_path": b["nan"]}, r"pressure_rodless has 1 NaN sample"),
        ("inf sample", lambda b, out: {"bag_path": b["inf"]}, r"non-finite value inf"),
        ("stamps going back", lambda b, out: {"bag_path": b["clock_back"]}, r"stamps not monotonic"),
        ("garbage metadata", lambda b, out: {"bag_path": b["garbage_metadata"]}, r"cannot open bag"),
        ("value with a unit", lambda b, out: {"bag_path": b["good"], "params_file": b["params_unit"]},
         r"radial_clearance: must be a number in m"),
        ("output in no directory", lambda b, out: {"bag_path": b["good"], "out_path": out / "none" / "p.yaml"},
         r"parameter out_path: directory .*none does not exist"),
    ],
}


def _log_lines_only(output: str) -> list[str]:
    """Lines that are not ROS log records (a traceback, a warning, a message spilling over lines)."""
    return [line for line in output.splitlines() if line.strip() and not re.match(r"^\[(INFO|WARN|ERROR|DEBUG)\]", line)]


def test_nodes_reject_bad_input(bags, tmp_path, domain_id):
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("an earlier result\n")
    before = rc.snapshot(tmp_path)
    procs = {}
    try:
        for module, cases in NODE_CASES.items():
            for name, params, _ in cases:
                procs[(module, name)] = start_node(module, params(bags, out), domain_id)
        play_bag = bags["no_metadata"]
        procs[("cli play", "no metadata")] = testing.NodeProcess(
            [sys.executable, "-m", "shell_manipulator_sim.cli", "play", str(play_bag)], domain_id=domain_id)
        for key, proc in procs.items():
            assert wait_exit(proc, 60.0) == 2, (key, proc.output)
    finally:
        for proc in procs.values():
            proc.close()
    expected = {(module, name): text for module, cases in NODE_CASES.items() for name, _, text in cases}
    expected[("cli play", "no metadata")] = r"no_metadata.*metadata"
    problems = []
    for key, proc in procs.items():
        errors = error_lines(proc.output)
        if not (len(errors) == 1 and re.search(expected[key], errors[0])) or _log_lines_only(proc.output):
            problems.append(f"{key}:\n{proc.output}")
    assert not problems, "\n".join(problems)
    assert rc.snapshot(tmp_path) == before, "a node left output behind"
