"""With --json every command prints exactly one JSON document on standard output, everything else on standard
error (issue 21 item 5): each command with --json on small inputs (the shipped bags, emulated sessions), the
whole stdout through json.loads."""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
BAGS = ROOT / "bags"


def run_json(*args: str, cwd: Path) -> dict | list:
    result = subprocess.run([sys.executable, "-m", "shell_manipulator_sim.cli", *args, "--json"],
                            capture_output=True, text=True, timeout=900, cwd=cwd)
    assert result.returncode == 0, result.stderr[-3000:]
    return json.loads(result.stdout)          # the whole output: one document, nothing before or after


@pytest.fixture(scope="module")
def rotary_logs(tmp_path_factory):
    from shell_manipulator_sim.identify.synthetic import rotary_bench_logs

    folder = tmp_path_factory.mktemp("json") / "unit_a"
    rotary_bench_logs(str(folder), 0)
    return folder


COMMANDS = {
    "topics": lambda tmp, logs: ("topics", "--namespace", "rig"),
    "params": lambda tmp, logs: ("params", "--set", "joints.restitution=0.7"),
    "import": lambda tmp, logs: ("import", str(logs), "--map", "rotary_bench", "--out", str(tmp / "imported")),
    "emulate": lambda tmp, logs: ("emulate", "--session", "friction_id", "--duration", "0.5", "--seed", "3",
                                  "--out", str(tmp / "emulated")),
    "info": lambda tmp, logs: ("info", str(BAGS / "friction_id_a")),
    "compare": lambda tmp, logs: ("compare", str(BAGS / "luffing_load_clean"), "--simulate", "--quiet"),
    "compare-friction": lambda tmp, logs: ("compare", str(BAGS / "friction_id_a"), "--simulate", "--quiet"),
    "identify-friction": lambda tmp, logs: ("identify-friction", str(BAGS / "friction_id_a"), "--model",
                                            "coulomb_viscous", "--out", str(tmp / "id.yaml")),
    "simulate": lambda tmp, logs: ("simulate", "--duration", "0.05", "--ensemble", "1", "--out", str(tmp / "sim")),
    "study": lambda tmp, logs: ("study", "clearance", "--values", "0.1e-3", "--duration", "0.1", "--frame",
                                "rigid", "--ensemble", "1", "--quiet"),
    "refine": lambda tmp, logs: ("refine", str(BAGS / "friction_id_a"), "--holdout", str(BAGS / "friction_id_b"),
                                 "--model", "coulomb_viscous", "--out", str(tmp / "refined.yaml"), "--quiet"),
    "reindex": lambda tmp, logs: ("reindex", str(tmp / "copy")),
}


# commands whose --json output is parsed whole by another test (its inputs are built there)
ELSEWHERE = {"diagnose": "test_diagnose.py::test_healthy_like_the_baseline_and_the_gear_tooth_named"}


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_json_is_the_whole_stdout(name, tmp_path, rotary_logs):
    if name == "reindex":
        shutil.copytree(BAGS / "friction_id_a", tmp_path / "copy")
    data = run_json(*COMMANDS[name](tmp_path, rotary_logs), cwd=tmp_path)
    assert isinstance(data, (dict, list)) and data
    if name == "compare-friction":
        assert data["kind"] == "friction" and data["signals"]["cylinder_friction"]["count"] > 100


def test_every_json_command_is_run():
    """Every command with a --json option is in the table above (play has none)."""
    from shell_manipulator_sim import cli

    with_json = set()
    for command, module_name in cli.COMMANDS.items():
        text = subprocess.run([sys.executable, "-m", "shell_manipulator_sim.cli", command, "--help"],
                              capture_output=True, text=True, timeout=120, cwd=ROOT).stdout
        if "--json" in text:
            with_json.add(command)
    covered = {n.split("-friction")[0] if n == "compare-friction" else n for n in COMMANDS} | set(ELSEWHERE)
    assert with_json and with_json <= covered, f"--json commands not run here: {sorted(with_json - covered)}"
