"""The seed-reproduction study (studies/seed_study.py, `shell-manipulator study seed`): cases, figure extraction
against constructed records with known answers, the Sec. 5.1 stiffness check against its closed form, and one
short run through the command whose peaks must equal the simulator's own statistics."""
from __future__ import annotations

import json
import math
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from shell_manipulator_sim.studies import seed_study as ss
from shell_manipulator_sim.params import load_params, replace_params

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def params():
    return load_params()


def test_cases_follow_the_seeds_set_up(params):
    cases = ss.seed_cases(replace_params(params, {"joints.radial_clearance": 0.3e-3}), duration=0.5)
    names = [c.name for c in cases]
    assert names == ["noload", "load", "c=0.1mm", "c=0.5mm", "Ky=6.4e+05", "Ky=6.4e+06", "Ky=6.4e+08"]
    by = {c.name: c.parameters for c in cases}
    # the seed's clearances (Sec. 5.2 / 6.1), whatever the given file says; flexible frame; the shell only with load
    assert by["load"]["joints"]["radial_clearance"] == 0.025e-3 and by["c=0.5mm"]["joints"]["radial_clearance"] == 0.5e-3
    assert all(p["joints"]["axial_clearance"] == 0.1e-3 and p["effects"]["flexible_frame"] for p in by.values())
    assert not by["noload"]["effects"]["shell_load"] and by["load"]["effects"]["shell_load"]
    # Sec. 6.2 changes the Y stiffness only
    assert by["Ky=6.4e+05"]["hydraulics"]["support_stiffness"] == [6.4e7, 6.4e5, 6.4e7]
    assert pickle.loads(pickle.dumps(cases[0])) == cases[0]
    pickle.dumps(ss.run_seed_case)
    with pytest.raises(ss.ConfigError, match="--duration"):
        ss.seed_cases(params, duration=0.1)                 # shorter than the 0.2 s settling


def test_sec_5_1_stiffness_ratio_matches_the_closed_form(params):
    # conformal (Liu) law with L over Lankarani-Nikravesh (Hertz): (pi/2) L / sqrt(2 (c + d)) / ((4/3) sqrt(R_B R_J / c))
    check = ss.contact_stiffness_check(params)
    R_J, c, L = 9.5e-3, 0.5e-3, 10e-3
    for d, ratio in zip(check["deltas_m"], check["conformal_over_ln"]):
        closed = (math.pi / 2 * L / math.sqrt(2 * (c + d))) / (4 / 3 * math.sqrt((R_J + c) * R_J / c))
        assert ratio == pytest.approx(closed, rel=1e-12)
    # model-reference §2.2 [C]: Liu x L gives 0.81-0.85 of LN at delta = 2-50 um
    assert 0.81 < check["min"] < check["max"] < 0.86


def _record(name, right_contact, t, settle=0.2, motion_end=1.4, penetration=(2e-6, 1e-6), axial=(0.0, 300.0),
            radial_peak=(3000.0, 1200.0), tip_scale=1.0, clearance=25e-6):
    """A CaseRecord with known content: the right joint in contact where right_contact(t) is true."""
    n = t.size
    force = {}
    for k, s in enumerate(("left", "right")):
        f = np.zeros((n, 3))
        f[:, 0] = 100.0 * np.sin(7 * t)                    # horizontal: +-100 N
        f[:, 1] = -radial_peak[k] + 400.0 * np.sin(3 * t)  # vertical: +-400 N around the load
        f[:, 2] = np.where(t > 0.5, axial[k], 0.0)
        force[s] = f
    gap = {"left": np.full(n, penetration[0]), "right": np.where(right_contact(t), penetration[1], -1e-6)}
    state = {s: (gap[s] > 0).astype(np.int8) for s in gap}
    state["left"][(t < 0.01) | ((t > 0.05) & (t < 0.06))] = 0   # starts free, one early separation: two onsets
    axial_gap = {s: np.where(force[s][:, 2] != 0.0, 1e-7, -1e-5) for s in force}
    after = t >= settle
    contact_time = {s: float(np.mean(gap[s][after] > 0)) for s in gap}
    onset = float(t[np.argmax(right_contact(t) & (t > 0.6))]) if right_contact(t[-1:])[0] else None
    stats = {"max_radial_force_N": {"left": radial_peak[0] + 400.0, "right": radial_peak[1] + 400.0},
             "max_axial_force_N": {"left": axial[0], "right": axial[1]},
             "contact_fraction_after_actuation": contact_time,
             "permanent_contact_time_s": {"left": 0.0, "right": onset}, "frame": "flexible"}
    return ss.CaseRecord(name, t, settle, motion_end, clearance, -np.pi + 0.01 * t, -np.pi + 0.01 * t + 1e-3,
                         tip_scale * t, tip_scale * np.ones(n), np.zeros(n), force,
                         {s: np.zeros((n, 2)) for s in force}, gap, axial_gap, state, stats)


def test_figures_of_constructed_records():
    t = np.linspace(0.0, 2.0, 2001)
    flies = lambda t: (t < 0.3) | (t >= 0.7) | ((t >= 0.4) & (t < 0.5))   # free 0.3-0.4 and 0.5-0.7 s
    load = _record("load", flies, t, penetration=(3e-6, 1.5e-6))
    records = {"noload": _record("noload", lambda t: t >= 0.0, t), "load": load,
               "c=0.1mm": _record("c=0.1mm", flies, t, radial_peak=(3200, 1300), tip_scale=1.1),
               "c=0.5mm": _record("c=0.5mm", flies, t, radial_peak=(3400, 4000), tip_scale=1.5),
               "Ky=6.4e+05": _record("Ky=6.4e+05", flies, t, radial_peak=(3100, 1000), tip_scale=2.0),
               "Ky=6.4e+06": _record("Ky=6.4e+06", flies, t, tip_scale=1.2),
               "Ky=6.4e+08": _record("Ky=6.4e+08", flies, t, tip_scale=1.01)}
    f = ss.member_figures(records)
    assert set(f) >= {spec.key for spec in ss.FIGURES}
    assert f["angle_error_deg.load"] == pytest.approx(math.degrees(1e-3))
    assert f["left_transitions_before_actuation.load"] == 2
    assert f["right_free_flight_after_actuation.load"] == pytest.approx(0.3 / 1.8, abs=2e-3)
    assert f["right_free_flight_after_actuation.noload"] == 0.0
    assert f["right_permanent_contact_s.load"] == pytest.approx(0.7, abs=1e-3)
    assert f["penetration_left_um.load"] == pytest.approx(3.0) and f["left_penetrates_more.load"] is True
    assert f["left_penetrates_more_with_load"] is True
    assert f["axial_over_radial.right.load"] == pytest.approx(300.0 / 1600.0)
    assert f["axial_over_radial.left.load"] == 0.0
    # vertical range 800 N against a horizontal range of 200 N
    assert f["vertical_over_horizontal_variation.left.load"] == pytest.approx(4.0, rel=1e-3)
    assert f["peak_radial_N.right.c0.5"] == 4400.0
    assert f["right_peak_ratio_0.5_over_0.025"] == pytest.approx(4400.0 / 1600.0)
    # tip errors against the design case: displacement (scale - 1) * 2 s, velocity (scale - 1)
    assert f["tip_displacement_error_mm.c0.5"] == pytest.approx(1e3 * 0.5 * 2.0)
    assert f["tip_velocity_error_m_s.Ky6.4e5"] == pytest.approx(1.0)
    assert f["tip_errors_grow_with_clearance"] is True and f["softer_support_larger_errors"] is True
    assert f["stiffer_support_slight_effect"] is True          # 0.01 against 0.2 of the design
    # peaks at K_y = 6.4e5: 3500 > 3400 N on the left, 1400 < 1600 N on the right
    assert f["softer_support_higher_peak.left"] is True and f["softer_support_higher_peak.right"] is False
    result = ss.SeedStudyResult([], [[r] for r in records.values()], [f])
    rows = {r["key"]: r for r in result.rows()}
    assert rows["peak_radial_N.left.c0.025"]["seed"] == 3253.0 and rows["peak_radial_N.right.c0.5"]["seed"] == 4478.0
    assert rows["right_permanent_contact_s.load"]["verdict"] == "1.00 x seed"
    assert rows["right_free_flight_after_actuation.load"]["verdict"] == "flies free"
    assert rows["axial_over_radial.right.load"]["verdict"] == "far less"


def test_command_runs_the_cases_and_its_peaks_are_the_simulators(tmp_path):
    """A short study (0.45 s per case, rigid frame: no frame reductions) through the command: every figure row
    present, the seed's numbers beside ours, and the design case's peaks equal to `simulate`'s statistics of the
    same parameters (one simulation path)."""
    cmd = [sys.executable, "-m", "shell_manipulator_sim.cli", "study", "seed", "--frame", "rigid", "--duration", "0.45",
           "--no-friction", "--ensemble", "1", "--json", "-q", "--plots", str(tmp_path / "plots")]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    rows = {r["key"]: r for r in out["rows"]}
    assert {spec.key for spec in ss.FIGURES} <= set(rows)
    assert out["frame"] == "rigid" and out["members"] == 1 and len(out["cases"]) == 7
    sim = subprocess.run([sys.executable, "-m", "shell_manipulator_sim.cli", "simulate", "--set",
                          "effects.flexible_frame=false", "--duration", "0.45", "--json"],
                         capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert sim.returncode == 0, sim.stderr
    summary = json.loads(sim.stdout.strip().splitlines()[-1])
    for side in ("left", "right"):
        assert rows[f"peak_radial_N.{side}.c0.025"]["ours"] == pytest.approx(summary["max_radial_force_N"][side],
                                                                             rel=1e-9)
    assert rows["contact_stiffness_L10mm_over_ln"]["ours"] == pytest.approx(0.853, abs=1e-3)
    assert "not run" in rows["friction_mean_abs_error_N"]["verdict"]
    assert sorted(p.name for p in (tmp_path / "plots").iterdir()) == sorted(
        ["seed_fig16_locus_noload.png", "seed_fig17_locus_load.png", "seed_fig18_forces_noload.png",
         "seed_fig19_forces_load.png", "clearance_tip.png", "clearance_contact_forces.png", "stiffness_tip.png",
         "stiffness_contact_forces.png"])
    bad = subprocess.run([sys.executable, "-m", "shell_manipulator_sim.cli", "study", "seed", "--values", "1e-4"],
                         capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert bad.returncode == 2 and "--values" in bad.stderr and len(bad.stderr.strip().splitlines()) == 1
