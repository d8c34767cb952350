"""Parameter studies (studies/parameter_studies.py, `shell-manipulator study`): cases, errors, trends, figures, CLI."""
from __future__ import annotations

import json
import pickle
import subprocess
import sys
from pathlib import Path

import pytest

from shell_manipulator_sim.errors import ConfigError
from shell_manipulator_sim.studies import parameter_studies as st
from shell_manipulator_sim.params import load_params, replace_params

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def params():
    return replace_params(load_params(), {"effects.flexible_frame": True})


def test_cases_are_independent_and_picklable_with_the_design_case_added(params):
    cases = st.study_cases("stiffness", [6.4e5, 6.4e8], params, duration=0.3)
    assert [c.value for c in cases] == [6.4e5, 6.4e8, 6.4e7] and [c.design for c in cases] == [False, False, True]
    # only the Y stiffness changes (the seed's §6.2)
    assert [c.parameters["hydraulics"]["support_stiffness"] for c in cases] == [
        [6.4e7, 6.4e5, 6.4e7], [6.4e7, 6.4e8, 6.4e7], [6.4e7, 6.4e7, 6.4e7]]
    assert pickle.loads(pickle.dumps(cases[0])) == cases[0]      # a later issue maps them on Dask
    pickle.dumps(st.run_case)
    clearance = st.study_cases("clearance", None, params)
    assert [c.value for c in clearance] == [0.025e-3, 0.1e-3, 0.5e-3] and clearance[0].design
    assert clearance[2].parameters["joints"]["radial_clearance"] == 0.5e-3
    with pytest.raises(ConfigError, match="--values"):
        st.study_cases("clearance", [-1.0], params)
    with pytest.raises(ConfigError, match="unknown study"):
        st.study_cases("damping", None, params)


@pytest.fixture(scope="module")
def stiffness_study(params):
    """Short stiffness study: 0.2 s settling + 0.6 s of the swing, through a custom map (records the order)."""
    seen = []

    def recording_map(function, cases):
        for case in cases:
            seen.append(case.value)
            yield function(case)

    result = st.run_study("stiffness", [6.4e5, 6.4e6, 6.4e8], params, duration=0.8, map_function=recording_map)
    return result, seen


def test_stiffness_study_reproduces_the_seeds_trend(stiffness_study):
    """Seed §6.2: a softer support than the design degrades the response strongly, a stiffer one hardly.
    Model: the support is in series with the oil column (k_h ~ 1.3e7 N/m), so 6.4e8 changes the drive stiffness
    by a few per cent and 6.4e5 by a factor ~20."""
    result, seen = stiffness_study
    assert seen == [6.4e5, 6.4e6, 6.4e8, 6.4e7]
    rows = {r["value"]: r for r in result.table()}
    design = rows[6.4e7]
    assert design["design"] and design["max_tip_displacement_error_m"] == 0.0 and design["max_tip_velocity_error_m_s"] == 0.0
    vel = {k: rows[k]["max_tip_velocity_error_m_s"] for k in rows}
    disp = {k: rows[k]["max_tip_displacement_error_m"] for k in rows}
    assert vel[6.4e5] > vel[6.4e6] > vel[6.4e8] > 0.0
    assert vel[6.4e5] > 5 * vel[6.4e8] and disp[6.4e5] > 20 * disp[6.4e8]
    trends = result.trends()
    assert trends["max_tip_velocity_error_below_design_m_s"] > 5 * trends["max_tip_velocity_error_above_design_m_s"]
    for r in rows.values():
        assert set(r["peak_radial_force_after_actuation_N"]) == {"left", "right"}
        assert r["contact_fraction_after_actuation"]["left"] == 1.0          # the left joint stays in contact


def test_study_figures_and_json(stiffness_study, tmp_path):
    result, _ = stiffness_study
    paths = result.plot(tmp_path / "figs")
    assert [p.name for p in paths] == ["stiffness_tip.png", "stiffness_contact_forces.png"]
    assert all(p.stat().st_size > 10_000 for p in paths)
    data = json.loads(json.dumps(result.to_json(), default=float))
    assert data["study"] == "stiffness" and data["frame"] == "flexible" and len(data["cases"]) == 4
    assert [c["value"] for c in data["cases"]] == sorted(c["value"] for c in data["cases"])


def test_cli_clearance_json(tmp_path):
    result = subprocess.run([sys.executable, "-m", "shell_manipulator_sim.cli", "study", "clearance",
                             "--values", "0.025e-3,0.5e-3", "--duration", "0.4", "--json", "--plots", str(tmp_path),
                             "--frame", "rigid"], capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout.strip().splitlines()[-1])
    assert data["frame"] == "rigid" and [c["value"] for c in data["cases"]] == [0.025e-3, 0.5e-3]
    small, large = data["cases"]
    assert small["paper_peak_radial_force_N"] == {"left": 3253.0, "right": 1283.0}
    # larger clearance: harder settling impacts (impact speed ~ sqrt(2 g c)) and the hubs sink further
    for side in ("left", "right"):
        assert large["peak_radial_force_whole_run_N"][side] > small["peak_radial_force_whole_run_N"][side]
    assert large["max_tip_displacement_error_m"] > 0.2e-3
    assert (tmp_path / "clearance_contact_forces.png").is_file()
    bad = subprocess.run([sys.executable, "-m", "shell_manipulator_sim.cli", "study", "clearance", "--values", "a,b"],
                         capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert bad.returncode == 2 and "--values" in bad.stderr and bad.stderr.strip().count("\n") == 0


def test_cli_ensemble_table_with_the_papers_values_beside_it(tmp_path):
    """--ensemble 4 (the default is 8): per case and figure the median and 5-95 % range over runs perturbed at
    the integration tolerance, the seed's peaks marked inside or outside that range, trends from the medians,
    the band in the figures."""
    result = subprocess.run([sys.executable, "-m", "shell_manipulator_sim.cli", "study", "clearance", "--values",
                             "0.025e-3,0.5e-3", "--duration", "0.4", "--frame", "rigid", "--ensemble", "4", "--json",
                             "--plots", str(tmp_path)], capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout.strip().splitlines()[-1])
    assert data["ensemble"]["members"] == 4 and data["trends"]["trends_from"] == "ensemble medians (4 members)"
    for case in data["cases"]:
        for side in ("left", "right"):
            e = case["ensemble"][f"peak_radial_force_after_actuation_N.{side}"]
            assert e["members"] == 4 and e["p05"] <= e["median"] <= e["p95"]
            assert e["nominal"] == case["peak_radial_force_after_actuation_N"][side]
            inside = case["paper_peak_radial_force_inside_range"][side]
            assert inside == (e["p05"] <= case["paper_peak_radial_force_N"][side] <= e["p95"])
        assert case["ensemble"]["contact_fraction_after_actuation.left"]["members"] == 4
    design = data["cases"][0]
    assert design["design"] and design["max_tip_displacement_error_m"] == 0.0
    assert design["ensemble"]["max_tip_displacement_error_m"]["max"] > 0.0      # the members: the noise floor
    assert (tmp_path / "clearance_contact_forces.png").stat().st_size > 10_000
    text = subprocess.run([sys.executable, "-m", "shell_manipulator_sim.cli", "study", "clearance", "--values",
                           "0.1e-3", "--duration", "0.3", "--frame", "rigid", "--ensemble", "3", "-q"],
                          capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert text.returncode == 0, text.stderr
    assert "ensemble of 3 runs per case" in text.stdout and "3650" in text.stdout


def test_cli_pressure_driven_study_uses_the_bags_pressures(tmp_path):
    """The seed's set-up: every case driven by the same measured chamber pressures (sample rig session)."""
    bag = ROOT / "bags" / "luffing_load_clean"
    assert bag.is_dir(), f"{bag} missing (bags/ is part of the repository)"
    result = subprocess.run([sys.executable, "-m", "shell_manipulator_sim.cli", "study", "stiffness", "--values",
                             "6.4e6", "--pressures", str(bag), "--duration", "0.3", "--frame", "rigid", "--json"],
                            capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout.strip().splitlines()[-1])
    assert data["drive"] == "pressure" and data["duration_s"] == pytest.approx(0.3)
    assert [c["value"] for c in data["cases"]] == [6.4e6, 6.4e7]
    # same pressures, softer support: the support gives way and the tip lags (positive error is not required)
    assert data["cases"][0]["max_tip_displacement_error_m"] > 0.0


def test_study_pressures_follow_the_replay_time_origin(monkeypatch):
    """`study --pressures` drives the cases by the same time-origin rule as `simulate --pressures` and the
    simulator node (measure/replay.py): a recording whose clock starts at 1000 s gives the same drive and
    duration as one starting at 0, and the duration is capped at the measured span, not at the last stamp."""
    import argparse

    import numpy as np

    from shell_manipulator_sim.commands.study import study_pressures
    from shell_manipulator_sim.io import fastread
    from shell_manipulator_sim.io.bags import Series

    bag = ROOT / "bags" / "luffing_load_clean"
    params = load_params()
    rig = fastread.read_input_signals(bag, "rig", ["pressure_rodless", "pressure_rod"], strictly_increasing=True)
    args = argparse.Namespace(pressures=str(bag), duration=None)
    (t, p_a, p_b), duration = study_pressures(args, params)
    first = max(float(rig["pressure_rodless"].t[0]), float(rig["pressure_rod"].t[0]))
    span = min(float(rig["pressure_rodless"].t[-1]), float(rig["pressure_rod"].t[-1])) - first
    assert abs(float(t[0])) < 1e-12 and duration == pytest.approx(min(params.motion.duration, span))
    late = {k: Series(s.t + 1000.0, s.values, s.unit, s.topic) for k, s in rig.items()}
    monkeypatch.setattr(fastread, "read_input_signals", lambda *a, **k: late)
    (t2, p_a2, p_b2), duration2 = study_pressures(args, params)
    assert duration2 == pytest.approx(duration, abs=1e-9)
    np.testing.assert_allclose(t2, t, atol=1e-9)
    np.testing.assert_array_equal(p_a2, p_a)
    np.testing.assert_array_equal(p_b2, p_b)
