"""`shell-manipulator compare`: numbers against known injected differences, outputs, and bad input."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from shell_manipulator_sim import cli
from shell_manipulator_sim.io.bags import SignalBagWriter

WALL = 1.7e9        # rig stamped with calendar time
LAG = 0.013         # the rig responds 13 ms after the simulation
T = 3.0


def _angle(t):
    return 0.15 * (1.0 - np.cos(np.clip(t, 0.0, 2.0) * np.pi / 2.0)) + 0.02 * np.sin(7.0 * t)


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    root = tmp_path_factory.mktemp("compare")
    ts = np.arange(0.0, T + 1e-9, 1e-3)
    sim = root / "sim"
    with SignalBagWriter(sim) as bag:
        bag.write_topic("sim", "hub_joint", ts, {"hub_angle": _angle(ts), "hub_rate": np.gradient(_angle(ts), ts)})
        bag.write_topic("sim", "strain_beam1", ts, {"strain_beam1": 1e-4 * np.sin(5 * ts)})
        bag.write_topic("sim", "pressure_rod", ts, {"pressure_rod": 3e6 + 1e5 * np.sin(ts)})
        bag.write_topic("sim", "contact_left", ts, {"contact_left_x": np.sin(9 * ts), "contact_left_y": 2e3 + ts})
        bag.write_topic("sim", "contact_right", ts, {"contact_right_x": np.cos(9 * ts), "contact_right_y": 1e3 + ts})
        for side in ("left", "right"):
            bag.write_topic("sim", f"eccentricity_{side}", ts, {f"eccentricity_{side}_x": 2e-5 * np.cos(3 * ts),
                                                               f"eccentricity_{side}_y": -2e-5 + 0 * ts})
        bag.write_clock(ts)
    tr = np.arange(0.0, T, 5e-4)
    rig = root / "rig"
    with SignalBagWriter(rig) as bag:
        bag.write_topic("rig", "hub_joint", WALL + tr, {"hub_angle": _angle(tr - LAG)})
        bag.write_topic("rig", "strain_beam1", WALL + tr, {"strain_beam1": 1e-4 * np.sin(5 * (tr - LAG)) + 2e-6})
        bag.write_topic("rig", "pressure_rod", WALL + tr, {"pressure_rod": 3e6 + 1e5 * np.sin(tr - LAG) - 1e3})
    return root, sim, rig


def _run(capsys, *args):
    code = cli.main(["compare", *map(str, args)])
    out, err = capsys.readouterr()
    return code, out, err


def test_compare_numbers_csv_and_figures(bags, capsys, tmp_path):
    _, sim, rig = bags
    csv, plots = tmp_path / "cmp.csv", tmp_path / "figs"
    code, out, err = _run(capsys, rig, "--sim", sim, "--json", "--csv", csv, "--plots", plots)
    assert code == 0, err
    result = json.loads(out.strip().splitlines()[-1])
    assert result["offset_source"] == "auto"
    assert result["offset_s"] == pytest.approx(WALL + LAG, abs=2e-5)          # found: calendar offset + delay
    signals = result["signals"]
    assert set(signals) == {"hub_angle", "strain_beam1", "pressure_rod"}
    # after alignment the only differences are the injected biases (sim - rig = -2e-6 and +1000 Pa)
    assert signals["strain_beam1"]["mean"] == pytest.approx(-2e-6, rel=1e-2)
    assert signals["strain_beam1"]["std"] < 2e-7
    assert signals["pressure_rod"]["rmse"] == pytest.approx(1e3, rel=1e-3)
    assert signals["pressure_rod"]["mae"] == pytest.approx(1e3, rel=1e-3)
    assert signals["hub_angle"]["max_abs"] < 2e-5 and abs(signals["hub_angle"]["lag_s"]) < 1e-4
    # the first 0.2 s of the simulation are not compared
    assert signals["hub_angle"]["t_start"] - result["offset_s"] >= 0.2 - 1e-6
    assert signals["hub_angle"]["count"] + signals["hub_angle"]["skipped"] + signals["hub_angle"]["dropped_outside"] \
        == signals["hub_angle"]["rig_samples"]
    # CSV: one time base, every column in every row
    data = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert data.shape == (result["csv_rows"], 2 + 3 * 3)
    np.testing.assert_allclose(np.diff(data[:, 0]), 5e-4, atol=2e-6)       # 2 kHz: the rig rate
    header = csv.read_text().splitlines()[0].split(",")
    col = header.index("pressure_rod_error [Pa]")
    np.testing.assert_allclose(data[:, col], 1e3, rtol=2e-3)
    names = {p.rsplit("/", 1)[-1] for p in result["plots"]}
    assert names == {"angle.png", "strain.png", "pressure_rod.png", "bearing_locus.png", "contact_forces.png"}
    assert all((plots / n).stat().st_size > 10_000 for n in names)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cmp.csv", "figs"]   # no temporary leftovers


def test_given_offset_and_nearest(bags, capsys):
    _, sim, rig = bags
    code, out, err = _run(capsys, rig, "--sim", sim, "--json", "--offset", WALL, "--interp", "nearest",
                          "--signals", "pressure_rod", "--skip-before", "0.5")
    assert code == 0, err
    result = json.loads(out.strip().splitlines()[-1])
    p = result["signals"]["pressure_rod"]
    assert result["offset_source"] == "given" and set(result["signals"]) == {"pressure_rod"}
    assert p["lag_s"] == pytest.approx(LAG, abs=1e-4)      # the delay, not removed by the offset, shows as lag
    # error = 1e3 + 1e5 (sin(t) - sin(t - lag)) ~ 1e3 + 1e5 lag cos(t): mean over the compared window
    t = np.arange(0.5, T, 5e-4)
    assert p["mean"] == pytest.approx(np.mean(1e3 + 1e5 * (np.sin(t) - np.sin(t - LAG))), rel=2e-3)
    assert p["t_start"] - WALL >= 0.5 - 1e-6
    code, out, _ = _run(capsys, rig, "--sim", sim, "--offset", WALL)
    assert code == 0 and "hub_angle" in out and "rmse" in out


@pytest.mark.parametrize("args,message", [
    (["--offset", "100"], "signal hub_angle: no overlap"),
    (["--signals", "tip_deflection"], "tip_deflection is not a rig signal"),
    (["--signals", "hub_rate"], "signal hub_rate: not in the rig data"),
    (["--tolerance", "-1"], "--tolerance '-1': must be a finite number >= 0"),
    (["--offset", "soon"], "--offset 'soon': give seconds or 'auto'"),
])
def test_bad_arguments_leave_nothing(bags, capsys, tmp_path, args, message):
    _, sim, rig = bags
    code, out, err = _run(capsys, rig, "--sim", sim, "--csv", tmp_path / "x.csv", "--plots", tmp_path / "p", *args)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and message in lines[0], err
    assert list(tmp_path.iterdir()) == []


def test_missing_bag(bags, capsys, tmp_path):
    _, sim, _ = bags
    code, _, err = _run(capsys, tmp_path / "nothere", "--sim", sim)
    assert code == 2 and "nothere: no such bag" in err


def _rig_with(tmp_path, name, t, values, key="pressure_rod"):
    path = tmp_path / name
    with SignalBagWriter(path) as bag:
        bag.write_topic("rig", key, t, {key: values}, log_times_ns=np.arange(t.size) * 500_000)
    return path


@pytest.mark.parametrize("kind", ["nan", "inf", "backwards"])
def test_bad_samples(bags, capsys, tmp_path, kind):
    _, sim, _ = bags
    t = np.arange(0.0, 2.0, 5e-4)
    v = 3e6 + np.zeros_like(t)
    if kind == "nan":
        v[1500] = math.nan
    elif kind == "inf":
        v[1500] = math.inf
    else:
        t[1500] = t[1400]
    rig = _rig_with(tmp_path, kind, t, v)
    code, _, err = _run(capsys, rig, "--sim", sim, "--csv", tmp_path / "out.csv")
    expected = {"nan": "/rig/pressure_rod: signal pressure_rod has 1 NaN samples (first at t = 0.750000 s)",
                "inf": "/rig/pressure_rod: non-finite value inf at t = 0.750000 s",
                "backwards": "/rig/pressure_rod: stamps not monotonic: t = 0.700000000 s goes back"}[kind]
    assert code == 2 and len(err.strip().splitlines()) == 1 and expected in err, err
    assert not (tmp_path / "out.csv").exists()


def test_wrong_type(bags, capsys, tmp_path):
    import dataclasses

    from shell_manipulator_sim.io.bags import default_message
    from shell_manipulator_sim.topics import load_topics

    _, sim, _ = bags
    catalog = load_topics()
    spec = dataclasses.replace(catalog.topic("rig", "strain_beam1"), name=catalog.topic("rig", "pressure_rod").name)
    path = tmp_path / "wrong"
    with SignalBagWriter(path) as bag:
        bag.write_message(spec, 0, default_message(spec.msg_type))
    code, _, err = _run(capsys, path, "--sim", sim)
    assert code == 2 and "topic /rig/pressure_rod has type geometry_msgs/msg/Vector3Stamped" in err


def test_simulate_with_rig_pressures(capsys, tmp_path):
    t = np.arange(0.0, 0.6, 5e-4)
    path = tmp_path / "rig"
    with SignalBagWriter(path) as bag:
        bag.write_topic("rig", "pressure_rodless", t, {"pressure_rodless": np.full(t.size, 2.0e6)})
        bag.write_topic("rig", "pressure_rod", t, {"pressure_rod": np.full(t.size, 1.0e6)})
        bag.write_topic("rig", "hub_joint", t, {"hub_angle": np.zeros(t.size)})
    code, out, err = _run(capsys, path, "--simulate", "--json", "--signals", "hub_angle")
    assert code == 0, err
    result = json.loads(out.strip().splitlines()[-1])
    assert result["offset_source"] == "given" and result["offset_s"] == 0.0
    assert result["simulate"]["duration_s"] == pytest.approx(t[-1])
    assert result["signals"]["hub_angle"]["count"] > 0


def test_progress_bars_on_stderr_only(bags, capsys, monkeypatch):
    from shell_manipulator_sim import progress

    _, sim, rig = bags
    monkeypatch.delenv(progress.ENV, raising=False)
    assert not progress.enabled()                      # pytest's stderr is not a terminal
    assert not progress.enabled(quiet=True)
    monkeypatch.setenv(progress.ENV, "1")              # forced on, as on a terminal
    assert progress.enabled() and not progress.enabled(quiet=True)
    code, out, err = _run(capsys, rig, "--sim", sim, "--json", "--offset", WALL)
    assert code == 0 and "read" in err and "compare" in err
    assert json.loads(out.strip().splitlines()[-1])["offset_s"] == WALL
    code, out, err = _run(capsys, rig, "--sim", sim, "--json", "--offset", WALL, "--quiet")
    assert code == 0 and err == ""


def test_empty_rig_bag(bags, capsys, tmp_path):
    from shell_manipulator_sim.topics import load_topics

    _, sim, _ = bags
    path = tmp_path / "empty"
    with SignalBagWriter(path) as bag:
        bag.connection(load_topics().topic("rig", "hub_joint"))
    code, _, err = _run(capsys, path, "--sim", sim)
    assert code == 2 and "empty: no rig signals (topics: /rig/hub_joint)" in err


def test_parser_defaults_match_the_core_and_stay_light():
    import subprocess
    import sys

    from shell_manipulator_sim.commands import compare as command
    from shell_manipulator_sim.compare import report

    assert (command.DEFAULT_SKIP_BEFORE, command.DEFAULT_MAX_LAG) == (report.DEFAULT_SKIP_BEFORE,
                                                                      report.DEFAULT_MAX_LAG)
    code = ("import sys; from shell_manipulator_sim import cli; cli.build_parser(); "
            "print(sorted(m for m in ('numba', 'scipy', 'matplotlib', 'rosbags') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120).stdout
    assert "numba" not in out and "matplotlib" not in out, out
