"""Robustness of every `shell-manipulator` command against bad input (issue 9).

Each bad input (robustness_cases.py: damaged bags, damaged YAML files, bad option values and output
locations) must give one line on stderr naming the thing that is wrong, exit code 2, and no output: the
directory the outputs were asked for (with an earlier bag and a file already in it) is unchanged, temporary
names included. The commands run in this process (`cli.main`), so an exception that escapes is a test
failure with its traceback; a few run as real processes to check what a user sees.

To add a command: an entry in BAG_ENTRIES (it reads a bag), YAML_ENTRIES (it loads a YAML file) and/or
OPTION_CASES (its options), with the cases it accepts on purpose and why. The node executables are in
test_robustness_nodes.py.
"""
from __future__ import annotations

import json
import re
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import pytest

import robustness_cases as rc
from shell_manipulator_sim import cli

ROOT = rc.ROOT


class ReachedTheWork(Exception):
    """Raised in place of the expensive part of a command: every input check before it has passed."""


# --------------------------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> dict:
    """The good inputs and every damaged bag (rig and sim namespace), made once for the module."""
    base = tmp_path_factory.mktemp("robustness_inputs")
    good = rc.write_rig_bag(base / "good")
    friction = rc.write_rig_bag(base / "friction", signals=["piston_position", "pressure_rodless", "pressure_rod"])
    sim = rc.write_sim_bag(base / "sim")
    csv = base / "log.csv"
    t = rc.stamps(0.2)
    csv.write_text("t,qm,vir\n" + "".join(f"{ti:.6f},{0.01 * ti:.9f},{1.0 + ti:.6f}\n" for ti in t))
    import_map = base / "map.yaml"
    import_map.write_text("time: {column: t, unit: s}\nheader: true\nsignals:\n"
                          "  piston_position: {expression: qm, unit: m}\n  drive_force: {expression: vir, unit: N}\n")
    bad = {(ns, name): make(base / ns if (base / ns).is_dir() else _mkdir(base / ns), ns)
           for ns in ("rig", "sim") for name, make in rc.BAG_CASES.items()}
    return {"good": good, "friction": friction, "sim": sim, "csv": csv, "map": import_map, "bad": bad,
            "dir": base}


def _mkdir(path: Path) -> Path:
    path.mkdir()
    return path


@pytest.fixture
def out(tmp_path, monkeypatch) -> Path:
    """The output directory of a test: an earlier bag and a file are already there. The test runs in
    tmp_path, so a default output path cannot land in the repository."""
    monkeypatch.chdir(tmp_path)
    directory = tmp_path / "out"
    directory.mkdir()
    (directory / "keep.txt").write_text("an earlier result\n")
    with rc.SignalBagWriter(directory / "previous") as bag:
        bag.write_topic("rig", "piston", rc.stamps(0.01), {"piston_position": rc.stamps(0.01)})
    return directory


def run_cli(capsys, argv: list) -> tuple[int, str, str]:
    code = cli.main([str(a) for a in argv])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def assert_one_error_line(code: int, err: str, expected: str, argv) -> str:
    """Exit code 2 and exactly one stderr line, `error: ...`, matching the regular expression `expected`."""
    lines = err.strip().splitlines()
    assert code == 2, (argv, code, err)
    assert len(lines) == 1 and lines[0].startswith("error: "), (argv, err)
    assert re.search(expected, lines[0]), (argv, expected, lines[0])
    return lines[0]


def guard(monkeypatch, targets: tuple[str, ...]) -> None:
    """Replace the expensive steps of a command (module:attribute) by ReachedTheWork."""
    import importlib

    def reached(*args, **kwargs):
        raise ReachedTheWork()

    for target in targets:
        module, _, attribute = target.partition(":")
        owner = importlib.import_module(module)
        for part in attribute.split(".")[:-1]:
            owner = getattr(owner, part)
        monkeypatch.setattr(owner, attribute.split(".")[-1], reached)


# ------------------------------------------------------------------------------------- bag entry points
@dataclass
class BagEntry:
    """A command that reads a bag: `argv(bag, out, inputs)` is its command line with the input at `bag` and
    every output it can write inside `out`."""

    argv: Callable[[Path, Path, dict], list]
    namespace: str = "rig"
    accepts: dict[str, str] = field(default_factory=dict)   # bag case -> why it is no error here
    guard: tuple[str, ...] = ()                            # the work after the input checks (see guard())
    xfail: dict[str, pytest.MarkDecorator] = field(default_factory=dict)


TINY_FIT = ["--model", "coulomb_viscous", "--particles", "4", "--iterations", "2", "--no-polish"]
RIGID = ["--set", "effects.flexible_frame=false"]

BAG_ENTRIES: dict[str, BagEntry] = {
    "info": BagEntry(
        lambda bag, out, i: ["info", bag, "--json"],
        accepts={"empty": "it reports no topics", "missing_topic": "it lists what is there",
                 "wrong_type": "it notes the type (test_info_reports_what_is_wrong)",
                 "nan": "it does not read values", "inf": "it does not read values",
                 "non_monotonic": "it counts stamps going back", "clock_back": "it counts the clock's jumps"}),
    "compare rig bag": BagEntry(
        lambda bag, out, i: ["compare", bag, "--sim", i["sim"], "--csv", out / "c.csv", "--json"],
        accepts={"missing_topic": "it compares the signals both bags have"}),
    "compare sim bag": BagEntry(
        lambda bag, out, i: ["compare", i["good"], "--sim", bag, "--csv", out / "c.csv", "--json"],
        namespace="sim", accepts={"missing_topic": "it compares the signals both bags have"}),
    "compare --simulate": BagEntry(
        lambda bag, out, i: ["compare", bag, "--simulate", *RIGID, "--csv", out / "c.csv", "--json"]),
    "identify-friction": BagEntry(
        lambda bag, out, i: ["identify-friction", bag, *TINY_FIT, "--out", out / "p.yaml", "--plots",
                             out / "figures", "--json"],
        # the synthetic session identifies nothing, which is refused after every input check (issue 22)
        guard=("shell_manipulator_sim.identify.plots:write_figures",
               "shell_manipulator_sim.commands.identify_friction:refuse_if_nothing_identified")),
    "identify-friction --validate": BagEntry(
        lambda bag, out, i: ["identify-friction", i["good"], "--validate", bag, *TINY_FIT, "--out",
                             out / "p.yaml", "--json"],
        guard=("shell_manipulator_sim.commands.identify_friction:refuse_if_nothing_identified",)),
    "simulate --pressures": BagEntry(
        lambda bag, out, i: ["simulate", "--pressures", bag, "--duration", "0.05", *RIGID, "--out",
                             out / "previous", "--json"]),
    "study --pressures": BagEntry(
        lambda bag, out, i: ["study", "clearance", "--pressures", bag, "--duration", "0.02", "--values",
                             "0.1e-3", "--frame", "rigid", "--plots", out / "figures", "--json"],
        guard=("shell_manipulator_sim.studies.parameter_studies:StudyResult.plot",)),
    "refine": BagEntry(
        lambda bag, out, i: ["refine", bag, "--out", out / "r.yaml", "--report", out / "report", "--json"],
        guard=("shell_manipulator_sim.refine.core:run_search",
               "shell_manipulator_sim.refine.luffing_session:LuffingSessionModel._compared_signals")),
}


def _bag_params():
    for entry_name, entry in BAG_ENTRIES.items():
        for case in rc.BAG_CASES:
            marks = [entry.xfail[case]] if case in entry.xfail else []
            yield pytest.param(entry_name, case, marks=marks, id=f"{entry_name}-{case}")


@pytest.mark.parametrize("entry_name,case", list(_bag_params()))
def test_bad_bag(inputs, out, capsys, monkeypatch, entry_name, case):
    entry = BAG_ENTRIES[entry_name]
    bag, expected = inputs["bad"][(entry.namespace, case)]
    guard(monkeypatch, entry.guard)
    argv = entry.argv(bag, out, inputs)
    before = rc.snapshot(out.parent)
    try:
        code, stdout, err = run_cli(capsys, argv)
    except ReachedTheWork:
        pytest.fail(f"{argv}: the {case} input passed every check and reached the work")
    if case in entry.accepts:
        assert code == 0, (argv, err)
        return
    line = assert_one_error_line(code, err, expected, argv)
    if case in ("missing", "truncated", "overwritten", "empty"):
        assert str(bag) in line, line                      # the bag is named
    assert rc.snapshot(out.parent) == before, f"{argv} left output behind"


@pytest.mark.parametrize("entry_name", list(BAG_ENTRIES))
def test_good_bag_passes(inputs, out, capsys, monkeypatch, entry_name):
    """The undamaged session passes every check (the bad cases fail because of the damage)."""
    entry = BAG_ENTRIES[entry_name]
    good = inputs["sim"] if entry.namespace == "sim" else inputs["good"]
    guard(monkeypatch, entry.guard)
    argv = entry.argv(good, out, inputs)
    try:
        code, stdout, err = run_cli(capsys, argv)
    except ReachedTheWork:
        return
    assert code == 0, (argv, err)
    json.loads(stdout.strip().splitlines()[-1])


def test_info_reports_what_is_wrong(inputs, capsys):
    """info accepts damaged sessions that can still be read and says what is odd about them."""
    def info(case):
        code, stdout, err = run_cli(capsys, ["info", inputs["bad"][("rig", case)][0], "--json"])
        assert code == 0, err
        return json.loads(stdout.strip().splitlines()[-1])

    def topic(data, name):
        return next(t for t in data["topics"] if t["name"] == name)

    assert info("empty")["messages"] == 0 and info("empty")["topics"] == []
    pressure = rc.CATALOG.topic("rig", "pressure_rodless").name
    assert pressure not in {t["name"] for t in info("missing_topic")["topics"]}
    wrong = topic(info("wrong_type"), rc.CATALOG.topic("rig", "pressure_rod").name)
    assert any("type differs from msg_configs" in n for n in wrong["notes"]), wrong
    shuffled = topic(info("non_monotonic"), pressure)
    assert shuffled["stamps_back"] == 1, shuffled
    restarted = info("clock_back")
    assert restarted["clock"]["jumps_back"] == 1 and restarted["clock"]["largest_jump_back_s"] == pytest.approx(0.399)
    assert topic(restarted, pressure)["stamps_back"] == 1


# ------------------------------------------------------------------------------------ YAML entry points
LOADERS: dict[str, tuple[Path, dict]] = {
    # loader -> (the good file, {case: (dotted key, bad value, text of the error)})
    "rig parameters": (ROOT / "config" / "rig.yaml", {
        "unknown_key": ("joints.restitutoin", 0.9, r"joints\.restitutoin: unknown key"),
        "wrong_unit": ("joints.radial_clearance", "0.025 mm", r"joints\.radial_clearance: must be a number in m"),
        "out_of_range": ("joints.restitution", 1.5, r"joints\.restitution: must be <= 1, got 1\.5"),
        "nan": ("hydraulics.supply_pressure", float("nan"), r"hydraulics\.supply_pressure: must be finite")}),
    "emulation config": (ROOT / "config" / "emulation.yaml", {
        "unknown_key": ("sensors.hub_angle.bitz", 17, r"sensors\.hub_angle\.bitz: unknown key"),
        "wrong_unit": ("sensors.piston_position.resolution", "10 um", r"resolution: must be a number in m"),
        "out_of_range": ("sensors.pressure_rodless.adc_bits", 64, r"adc_bits: must be <= 32, got 64")}),
    "rig terms": (ROOT / "config" / "identification" / "shell_cylinder.yaml", {
        "unknown_key": ("inclinaton", 0.0, r"inclinaton: unknown key"),
        "wrong_unit": ("gravity", "9.81 m/s^2", r"gravity: must be a number in m/s\^2"),
        "out_of_range": ("conditioning.td_filter_factor", 500.0, r"td_filter_factor: must be <= 50")}),
    "import map": (None, {      # the module's own map (inputs["map"])
        "unknown_key": ("headr", True, r"headr: unknown key"),
        "wrong_unit": ("time.unit", "parsec", r"time\.unit: unknown unit 'parsec'"),
        "out_of_range": ("signals.piston_position.unit", "N", r"cannot convert N to m")}),
    "msg_configs": (ROOT / "msg_configs" / "topics.yaml", {
        "unknown_key": ("vesion", 1, r"vesion: unknown key"),
        "wrong_unit": ("topics.0.signals.hub_angle.unit", "furlong", r"unknown unit 'furlong'"),
        "out_of_range": ("topics.0.rate_hz.sim", -1000.0, r"rate_hz\.sim: must be a number >= 0")}),
}

YAML_ENTRIES: dict[str, tuple[str, Callable[[Path, Path, dict], list]]] = {
    # name -> (loader, argv(file, out, inputs))
    "params --params": ("rig parameters", lambda f, out, i: ["params", "--params", f]),
    "simulate --params": ("rig parameters", lambda f, out, i: ["simulate", "--params", f, "--duration", "0.01",
                                                               "--out", out / "previous"]),
    "study --params": ("rig parameters", lambda f, out, i: ["study", "clearance", "--params", f, "--plots",
                                                            out / "figures"]),
    "emulate --params": ("rig parameters", lambda f, out, i: ["emulate", "--session", "friction_id", "--params", f,
                                                              "--out", out / "previous"]),
    "compare --params": ("rig parameters", lambda f, out, i: ["compare", i["good"], "--sim", i["sim"], "--params",
                                                              f, "--csv", out / "c.csv"]),
    "identify-friction --params": ("rig parameters", lambda f, out, i: ["identify-friction", i["good"], "--params",
                                                                        f, "--out", out / "p.yaml"]),
    "identify-friction --truth": ("rig parameters", lambda f, out, i: ["identify-friction", i["good"], "--truth", f,
                                                                       *TINY_FIT, "--out", out / "p.yaml"]),
    "refine --params": ("rig parameters", lambda f, out, i: ["refine", i["good"], "--params", f, "--out",
                                                             out / "r.yaml"]),
    "emulate --config": ("emulation config", lambda f, out, i: ["emulate", "--session", "friction_id", "--config",
                                                                f, "--out", out / "previous"]),
    "identify-friction --rig-terms": ("rig terms", lambda f, out, i: ["identify-friction", i["good"], "--rig-terms",
                                                                      f, "--out", out / "p.yaml"]),
    "refine --rig-terms": ("rig terms", lambda f, out, i: ["refine", i["friction"], "--rig-terms", f, "--out",
                                                           out / "r.yaml"]),
    "import --map": ("import map", lambda f, out, i: ["import", i["csv"], "--map", f, "--out", out / "previous"]),
    "topics --file": ("msg_configs", lambda f, out, i: ["topics", "--file", f]),
}


@pytest.fixture(scope="module")
def yaml_files(inputs) -> dict:
    files = {}
    for loader, (source, edits) in LOADERS.items():
        source = source or inputs["map"]
        folder = inputs["dir"] / "yaml" / loader.replace(" ", "_")
        files[loader] = rc.yaml_cases(source, folder, edits)
    return files


def _yaml_params():
    for entry_name, (loader, _) in YAML_ENTRIES.items():
        cases = list(LOADERS[loader][1]) + ["syntax", "truncated", "missing", "empty", "not_mapping", "binary"]
        for case in cases:
            yield pytest.param(entry_name, case, id=f"{entry_name}-{case}")


@pytest.mark.parametrize("entry_name,case", list(_yaml_params()))
def test_bad_yaml(inputs, yaml_files, out, capsys, entry_name, case):
    loader, make = YAML_ENTRIES[entry_name]
    path, expected = yaml_files[loader][case]
    argv = make(path, out, inputs)
    before = rc.snapshot(out.parent)
    code, _, err = run_cli(capsys, argv)
    if case == "truncated" and code == 0:
        # the first half of a file can be a valid file of its own (msg_configs with fewer topics)
        assert loader == "msg_configs", (argv, err)
        return
    line = assert_one_error_line(code, err, expected, argv)
    assert str(path) in line, line                         # the file is named
    assert rc.snapshot(out.parent) == before, f"{argv} left output behind"


# ------------------------------------------------------------------------------ options and output paths
OPTION_CASES: dict[str, tuple[Callable[[Path, dict], list], str]] = {
    # name -> (argv(out, inputs), text of the error)
    "set unknown key": (lambda out, i: ["params", "--set", "joints.nope=1"], r"--set: joints\.nope: unknown key"),
    "set with a unit": (lambda out, i: ["simulate", "--set", "joints.radial_clearance=0.025mm", "--out",
                                        out / "previous"], r"radial_clearance: must be a number in m"),
    "set out of range": (lambda out, i: ["study", "clearance", "--set", "joints.restitution=1.5"],
                         r"joints\.restitution: must be <= 1"),
    "set nan": (lambda out, i: ["emulate", "--session", "friction_id", "--set", "joints.restitution=.nan", "--out",
                                out / "e"], r"joints\.restitution: must be finite"),
    "set no value": (lambda out, i: ["params", "--set", "joints.restitution"], r"expected dotted\.key=value"),
    "set bad yaml": (lambda out, i: ["params", "--set", "joints=[1"], r"invalid YAML"),
    "emulation-set": (lambda out, i: ["emulate", "--session", "friction_id", "--emulation-set",
                                      "daq.clock_offset=soon", "--out", out / "e"], r"daq\.clock_offset: must be"),
    "simulate duration inf": (lambda out, i: ["simulate", "--duration", "inf", "--out", out / "previous"],
                              r"--duration: must be > 0 and finite, got inf"),
    "simulate duration nan": (lambda out, i: ["simulate", "--duration", "nan"], r"--duration: must be > 0"),
    "simulate output rate inf": (lambda out, i: ["simulate", "--output-rate", "inf"], r"--output-rate: must be"),
    "study duration inf": (lambda out, i: ["study", "stiffness", "--duration", "inf"], r"--duration: must be"),
    "study values": (lambda out, i: ["study", "clearance", "--values", "0.1mm"], r"--values: .*comma-separated"),
    "study values nan": (lambda out, i: ["study", "clearance", "--values", "nan,1e-4"], r"values must be positive"),
    "emulate duration inf": (lambda out, i: ["emulate", "--session", "luffing_load", "--duration", "inf", "--out",
                                             out / "e"], r"--duration must be > 0 and finite"),
    "emulate effect": (lambda out, i: ["emulate", "--session", "friction_id", "--effect", "nope=1", "--out",
                                       out / "e"], r"--effect nope: unknown effect"),
    "emulate effect nan": (lambda out, i: ["emulate", "--session", "friction_id", "--effect", "friction_drift=nan",
                                           "--out", out / "e"], r"must be a finite number"),
    "identify runs": (lambda out, i: ["identify-friction", i["good"], "--runs", "0"], r"--runs: must be >= 1"),
    "compare offset": (lambda out, i: ["compare", i["good"], "--sim", i["sim"], "--offset", "nan"], r"--offset"),
    "compare tolerance": (lambda out, i: ["compare", i["good"], "--sim", i["sim"], "--tolerance", "-1"],
                          r"--tolerance"),
    "compare signals": (lambda out, i: ["compare", i["good"], "--sim", i["sim"], "--signals", "nope"],
                        r"--signals: nope"),
    "compare csv rate": (lambda out, i: ["compare", i["good"], "--sim", i["sim"], "--csv", out / "c.csv",
                                         "--csv-rate", "1e12"], r"rows \(at most \d+\): use a lower rate"),
    "refine split": (lambda out, i: ["refine", i["good"], "--split", "1.5", "--out", out / "r.yaml"], r"--split"),
    "topics namespace": (lambda out, i: ["topics", "--namespace", "nope"], r"--namespace nope: not in"),
    "import missing file": (lambda out, i: ["import", i["dir"] / "nope.csv", "--map", i["map"], "--out",
                                            out / "previous"], r"nope\.csv: no such file"),
    "import unknown map": (lambda out, i: ["import", i["csv"], "--map", "no_such_map", "--out", out / "b"],
                           r"no_such_map: file not found"),
    # output locations: found out before the work, and nothing is replaced that is not ours to replace
    "simulate out is a file": (lambda out, i: ["simulate", "--duration", "0.01", "--out", out / "keep.txt"],
                               r"--out .*keep\.txt: exists and is not a bag directory"),
    "simulate out not a dir": (lambda out, i: ["simulate", "--out", out / "none" / "bag"],
                               r"--out .*: directory .*none does not exist"),
    "emulate out is a file": (lambda out, i: ["emulate", "--session", "friction_id", "--out", out / "keep.txt"],
                              r"exists and is not a bag directory"),
    "emulate out is a folder": (lambda out, i: ["emulate", "--session", "friction_id", "--out", out],
                                r"exists and is not a bag directory"),
    "import out is a file": (lambda out, i: ["import", i["csv"], "--map", i["map"], "--out", out / "keep.txt"],
                             r"exists and is not a bag directory"),
    "identify out is a folder": (lambda out, i: ["identify-friction", i["good"], *TINY_FIT, "--out", out],
                                 r"--out .*: is a directory"),
    "identify plots is a file": (lambda out, i: ["identify-friction", i["good"], *TINY_FIT, "--out", out / "p.yaml",
                                                 "--plots", out / "keep.txt"], r"--plots .*: exists and is not a dir"),
    "study plots is a file": (lambda out, i: ["study", "clearance", "--plots", out / "keep.txt"],
                              r"--plots .*: exists and is not a directory"),
    "compare plots is a file": (lambda out, i: ["compare", i["good"], "--sim", i["sim"], "--csv", out / "c.csv",
                                                "--plots", out / "keep.txt"], r"--plots .*: exists and is not a dir"),
    "compare csv is a folder": (lambda out, i: ["compare", i["good"], "--sim", i["sim"], "--csv", out],
                                r"--csv .*: is a directory"),
    "refine out is a folder": (lambda out, i: ["refine", i["good"], "--out", out], r"--out .*: is a directory"),
    "refine report is a file": (lambda out, i: ["refine", i["good"], "--out", out / "r.yaml", "--report",
                                                out / "keep.txt"], r"--report .*: exists and is not a directory"),
}


@pytest.mark.parametrize("name", list(OPTION_CASES))
def test_bad_option(inputs, out, capsys, name):
    make, expected = OPTION_CASES[name]
    argv = make(out, inputs)
    before = rc.snapshot(out.parent)
    code, _, err = run_cli(capsys, argv)
    assert_one_error_line(code, err, expected, argv)
    assert rc.snapshot(out.parent) == before, f"{argv} left output behind"


def test_late_failure_leaves_no_partial_output(inputs, out, capsys, monkeypatch):
    """A failure after some outputs are written (the figures fail after the parameter file) leaves none:
    identify-friction writes its file and figures under temporary names and moves them into place together."""
    from shell_manipulator_sim.errors import UserError

    def failing_figures(directory, result, problem):
        (Path(directory) / "fig_a.png").write_bytes(b"half a figure")
        raise UserError("figures: failed on purpose")

    monkeypatch.setattr("shell_manipulator_sim.identify.plots.write_figures", failing_figures)
    before = rc.snapshot(out.parent)
    # a friction session that identifies something (the synthetic "good" bag of the other cases identifies nothing,
    # so identify-friction now refuses it before any output)
    from shell_manipulator_sim.resources import bags_dir

    argv = ["identify-friction", bags_dir() / "friction_id_a", *TINY_FIT, "--out", out / "p.yaml",
            "--plots", out / "figures"]
    code, _, err = run_cli(capsys, argv)
    assert_one_error_line(code, err, "figures: failed on purpose", argv)
    assert rc.snapshot(out.parent) == before
    monkeypatch.undo()
    code, _, err = run_cli(capsys, argv)                  # and without the failure both appear
    assert code == 0, err
    assert (out / "p.yaml").is_file() and sorted(p.suffix for p in (out / "figures").iterdir()) == [".png"] * 5


def test_output_replaced_only_on_success(inputs, out, capsys):
    """An earlier bag at --out survives a failed run and is replaced by a successful one."""
    previous = rc.snapshot(out / "previous")
    nan_bag = inputs["bad"][("rig", "nan")][0]
    code, _, err = run_cli(capsys, ["simulate", "--pressures", nan_bag, *RIGID, "--out", out / "previous"])
    assert code == 2 and rc.snapshot(out / "previous") == previous, err
    code, _, err = run_cli(capsys, ["simulate", "--pressures", inputs["good"], "--duration", "0.02", *RIGID,
                                    "--out", out / "previous"])
    assert code == 0, err
    from shell_manipulator_sim.io.bags import bag_contents

    assert rc.CATALOG.topic("sim", "piston").name in bag_contents(out / "previous").topics


# ----------------------------------------------------------------------------------- as a user sees it
PROCESS_CASES = {
    # name -> (argv(inputs, tmp), text of the error)
    "compare, NaN in the rig bag": (lambda i, tmp: ["compare", i["bad"][("rig", "nan")][0], "--sim", i["sim"]],
                                    "has 1 NaN samples"),
    "identify-friction, garbage metadata": (lambda i, tmp: ["identify-friction",
                                                            i["bad"][("rig", "garbage_metadata")][0]],
                                            "cannot open bag"),
    "simulate, stamps going back": (lambda i, tmp: ["simulate", "--pressures", i["bad"][("rig", "clock_back")][0]],
                                    "stamps not monotonic"),
    "params, value with a unit": (lambda i, tmp: ["params", "--set", "joints.radial_clearance=25um"],
                                  "must be a number in m"),
}


def test_as_processes(inputs, tmp_path):
    """Real processes: stderr is the one error line (no traceback, no warnings), exit code 2."""
    procs = {name: subprocess.Popen([sys.executable, "-m", "shell_manipulator_sim.cli", *map(str, make(inputs, tmp_path))],
                                    cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for name, (make, _) in PROCESS_CASES.items()}
    for name, proc in procs.items():
        stdout, stderr = proc.communicate(timeout=120)
        lines = stderr.strip().splitlines()
        assert proc.returncode == 2, (name, stderr)
        assert len(lines) == 1 and lines[0].startswith("error: ") and PROCESS_CASES[name][1] in lines[0], (name, stderr)
    assert list(tmp_path.iterdir()) == []
