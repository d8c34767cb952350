"""The assembled model (model/simulation.py) and `shell-manipulator simulate`: behaviour of the seed, API."""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from shell_manipulator_sim.errors import ConfigError
from shell_manipulator_sim.io.bags import read_signals
from shell_manipulator_sim.model.simulation import PressureInput, SIGNAL_COLUMNS, Simulator, simulate
from shell_manipulator_sim.params import load_params, replace_params
from shell_manipulator_sim.topics import load_topics

ROOT = Path(__file__).resolve().parent.parent
CLEARANCES_MM = (0.025, 0.1, 0.5)


@pytest.fixture(scope="module")
def params():
    # the rigid frame (issue 3); the flexible frame's behaviour is in test_flexible_frame.py
    return replace_params(load_params(), {"effects.flexible_frame": False})


@pytest.fixture(scope="module")
def luffing(params):
    """The loaded 2 s valve-driven luffing at the three clearances of the seed's §6.1."""
    return {c: simulate(replace_params(params, {"joints.radial_clearance": c * 1e-3})) for c in CLEARANCES_MM}


def test_signals_are_the_sim_signal_keys(luffing):
    r = luffing[0.025]
    assert set(r.signals) == set(load_topics().signal_keys("sim")) == set(SIGNAL_COLUMNS)
    assert np.allclose(np.diff(r.t), 1e-3) and r.t[0] == 0.0 and r.t[-1] == pytest.approx(2.0)
    # rigid frame: no elastic coordinates, so strains and the elastic tip motion are 0
    for key in ("strain_beam1", "strain_beam2", "tip_deflection", "tip_velocity"):
        assert np.all(r.signals[key] == 0.0)
    assert set(np.unique(r.contact_state["left"])) <= {0, 1, 2, 3}
    assert r.series("hub_angle").unit == "rad" and r.series("hub_angle").topic == "/sim/hub_joint"


def test_paper_trends(luffing):
    """Seed §6.1: peak radial force grows with the clearance on both joints, left > right at the design
    clearance, axial << radial, the left joint stays in contact once the cylinder moves."""
    st = {c: luffing[c].stats for c in CLEARANCES_MM}
    # the growth with the clearance on the reconstruction (config/rig_reconstruction.yaml), where it was
    # measured: the whole-run peaks are the settling impacts of the first 0.2 s, and with the seed-calibrated
    # defaults the rigid frame's right one is 14.8 / 22.3 / 20.4 kN (the reconstruction 15.3 / 23.4 / 38.8 kN);
    # the seed's flexible frame keeps the trend after actuation on the defaults (test_seed_calibration.py)
    reconstruction = load_params(Path(__file__).resolve().parent.parent / "config" / "rig_reconstruction.yaml",
                                 [("effects.flexible_frame", False)])
    whole = {c: simulate(replace_params(reconstruction, {"joints.radial_clearance": c * 1e-3})).stats
             for c in CLEARANCES_MM}
    for side in ("left", "right"):
        peaks = [whole[c]["max_radial_force_whole_run_N"][side] for c in CLEARANCES_MM]
        assert peaks[0] < peaks[1] < peaks[2], (side, peaks)          # impact speed ~ sqrt(2 g c) grows
    design = st[0.025]
    left, right = design["max_radial_force_N"]["left"], design["max_radial_force_N"]["right"]
    assert left > 1.8 * right                                     # seed: 3253 vs 1283 N
    assert 2500 < left < 4000 and 1000 < right < 1800             # the seed's magnitudes
    r = luffing[0.025]
    after = r.t >= r.stats["settle_time_s"]
    for side in ("left", "right"):
        radial = np.hypot(r.signals[f"contact_{side}_x"], r.signals[f"contact_{side}_y"])[after]
        axial = np.abs(r.signals[f"contact_{side}_z"])[after]
        assert design["max_axial_force_N"][side] < 0.25 * design["max_radial_force_N"][side]
        assert axial.mean() < 0.05 * radial.mean()                # value and duration far below
    for c in CLEARANCES_MM:
        assert st[c]["left_contact_fraction_after_actuation"] == 1.0
        assert np.all(luffing[c].contact_state["left"][after] & 1)


def test_valve_driven_luffing_follows_the_reference(luffing, params):
    r = luffing[0.025]
    theta, ref = r.signals["hub_angle"], r.column("theta_ref")
    assert np.degrees(np.abs(theta - ref)).max() < 0.5            # seed: 0.5 deg error with load
    final = params.motion.initial_angle - params.motion.swing_angle
    assert math.degrees(theta[-1] - final) == pytest.approx(0.0, abs=0.05)
    # model-reference §7.4: peak rate ~1.5 rad/s, piston speed ~0.5 m/s, the valve not saturated
    assert np.abs(r.signals["hub_rate"]).max() == pytest.approx(1.875 * params.motion.swing_angle /
                                                                params.motion.swing_duration, rel=0.03)
    assert r.signals["piston_velocity"].max() == pytest.approx(0.5, rel=0.1)
    assert np.abs(r.column("spool")).max() < 0.9
    # smooth: after the swing the hub rate rings below 0.05 rad/s
    assert np.abs(r.signals["hub_rate"][r.t > 1.6]).max() < 0.05


def test_pressure_driven_replay_reproduces_the_motion(luffing, params):
    """The seed's set-up: drive the model by (here: the valve run's) chamber pressures."""
    r = luffing[0.025]
    replay = simulate(params, pressure_input=PressureInput(r.t, r.signals["pressure_rodless"],
                                                           r.signals["pressure_rod"]))
    assert np.degrees(np.abs(replay.signals["hub_angle"] - r.signals["hub_angle"])).max() < 0.05
    assert np.array_equal(replay.signals["pressure_rodless"], r.signals["pressure_rodless"])
    with pytest.raises(ConfigError, match="motion.drive_mode: pressure-driven simulation needs"):
        Simulator(replace_params(params, {"motion.drive_mode": "pressure"}))


def test_advance_returns_only_new_samples(luffing, params):
    sim = Simulator(params)
    chunks = [sim.advance(to) for to in (0.05, 0.3, 0.3, 0.77, 1.0)]
    t = np.concatenate([c.t for c in chunks])
    angle = np.concatenate([c.signals["hub_angle"] for c in chunks])
    whole = luffing[0.025]
    n = t.size
    assert np.array_equal(t, whole.t[:n]) and sim.t == pytest.approx(1.0)
    assert np.abs(angle - whole.signals["hub_angle"][:n]).max() < 1e-6
    assert chunks[2].t.size == 0
    assert chunks[-1].stats["sim_time_s"] == pytest.approx(1.0)
    # live pressure input: extend() appends, time must increase
    live = PressureInput([0.0, 0.1], [4e6, 4e6], [3.9e6, 3.9e6])
    live.extend([0.2], [4.1e6], [3.9e6])
    assert len(live) == 3 and live.at(0.15) == pytest.approx((4.05e6, 3.9e6))
    with pytest.raises(Exception, match="time not increasing at t = 0.1"):
        live.extend([0.1], [4e6], [4e6])


def test_parameter_extensions_are_applied(params):
    ext = replace_params(params, {"extensions": {"clearance_change": {"enabled": True, "parameters": {"scale": 4.0}}}})
    direct = replace_params(params, {"joints.radial_clearance": 4 * params.joints.radial_clearance})
    a, b = simulate(ext, 0.2), simulate(direct, 0.2)
    assert np.allclose(a.signals["eccentricity_left_y"], b.signals["eccentricity_left_y"], atol=1e-9)
    assert np.abs(a.signals["eccentricity_left_y"]).max() > 2 * params.joints.radial_clearance
    offset = replace_params(params, {"extensions": {"constant_force_offset": {"enabled": True,
                                                                             "parameters": {"force": 300.0}}}})
    # the holding pressures absorb the offset: the same cylinder force holds the frame
    assert simulate(offset, 0.05).signals["pressure_rodless"][0] < simulate(params, 0.05).signals["pressure_rodless"][0]


EFFECT_CHECKS = {
    # effect -> (signal that must change when it is switched off)
    "gravity": "contact_right_y", "radial_contact": "eccentricity_left_y", "axial_contact": "contact_right_z",
    "joint_friction": "contact_left_torque", "cylinder_friction": "cylinder_friction",
    "support_compliance": "cylinder_force", "cylinder_inertia": "contact_left_y",
    "varying_oil_mass": "contact_left_y", "valve_dynamics": "pressure_rodless", "shell_load": "contact_right_y",
    "film_dynamics": "cylinder_friction",
}


def test_every_effect_switch_changes_the_model(params):
    p = replace_params(params, {"motion.settle_time": 0.02})
    base = simulate(p, 0.3)
    for effect, signal in EFFECT_CHECKS.items():
        off = simulate(replace_params(p, {f"effects.{effect}": False}), 0.3)
        assert np.abs(off.signals[signal] - base.signals[signal]).max() > 0, effect


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "shell_manipulator_sim.cli", "simulate", *args],
                          capture_output=True, text=True, timeout=300, cwd=ROOT)


def test_cli_json_and_bag(tmp_path):
    bag = tmp_path / "sim.mcap"
    result = run_cli("--duration", "0.3", "--out", str(bag), "--json", "--set", "joints.radial_clearance=1e-4")
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout.strip().splitlines()[-1])
    for key in ("sim_time_s", "wall_time_s", "real_time_factor", "steps", "max_radial_force_N", "max_axial_force_N",
                "max_penetration_m", "left_contact_fraction_after_actuation", "right_permanent_contact_time_s",
                "final_angle_deg"):
        assert key in data, key
    assert data["sim_time_s"] == pytest.approx(0.3) and set(data["max_radial_force_N"]) == {"left", "right"}
    assert 0 < data["max_penetration_m"]["left"] < 1e-4
    signals = read_signals(bag, "sim", ["hub_angle", "contact_left_y", "pressure_rod"], required=True)
    assert len(signals["hub_angle"]) == 301
    assert signals["hub_angle"].values[0] == pytest.approx(-math.pi)


def test_cli_ensemble_reports_the_spread_of_every_figure(tmp_path):
    """--ensemble 4: the nominal run's summary (and bag) plus median and 5-95 % range of each figure over 4 runs
    perturbed at the integration tolerance; robust figures (contact fraction, final angle) hardly spread."""
    bag = tmp_path / "sim.mcap"
    result = run_cli("--duration", "0.4", "--json", "--ensemble", "4", "--out", str(bag))
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout.strip().splitlines()[-1])
    ens = data["ensemble"]
    assert ens["members"] == 4 and ens["range"] == "5-95 %"
    peak = ens["figures"]["max_radial_force_whole_run_N.left"]
    assert peak["nominal"] == data["max_radial_force_whole_run_N"]["left"] and peak["members"] == 4
    assert peak["min"] <= peak["p05"] <= peak["median"] <= peak["p95"] <= peak["max"]
    assert ens["figures"]["steps"]["max"] > ens["figures"]["steps"]["min"]          # other step sequences
    assert abs(ens["figures"]["final_angle_deg"]["max"] - ens["figures"]["final_angle_deg"]["min"]) < 0.01
    assert len(read_signals(bag, "sim", ["hub_angle"])["hub_angle"]) == 401         # the nominal run
    text = run_cli("--duration", "0.2", "--ensemble", "3")
    assert text.returncode == 0 and "ensemble of 3 runs" in text.stdout and "max radial force" in text.stdout
    bad = run_cli("--duration", "0.1", "--ensemble", "0")
    assert bad.returncode == 2 and "--ensemble: must be an integer >= 1" in bad.stderr


def test_cli_bad_parameters_stop_with_one_line():
    result = run_cli("--set", "joints.restitution=0", "--duration", "0.01")
    assert result.returncode == 2
    assert result.stderr.strip().count("\n") == 0
    assert "joints.restitution: must be > 0" in result.stderr
    result = run_cli("--duration", "-1")
    assert result.returncode == 2 and "--duration: must be > 0" in result.stderr
    result = run_cli("--set", "solver.penetration_limit=1e-8", "--duration", "0.05")
    assert result.returncode == 1
    assert result.stderr.startswith("error: simulation failed: t = ") and "penetration" in result.stderr
    assert result.stderr.strip().count("\n") == 0


def test_rod_attachment_off_beam_1_is_refused_for_the_flexible_frame(params):
    with pytest.raises(ConfigError, match="hydraulics.rod_attachment: point B at x = 0.95 m must lie on beam 1"):
        Simulator(replace_params(params, {"effects.flexible_frame": True, "hydraulics.rod_attachment": [0.95, 0.09]}))


def test_cli_drives_the_model_by_the_pressures_of_a_rig_bag(tmp_path, luffing):
    from shell_manipulator_sim.io.bags import SignalBagWriter

    r = luffing[0.025]
    keep = r.t <= 0.5
    bag = tmp_path / "rig_pressures"
    with SignalBagWriter(bag) as writer:
        writer.write_topic("rig", "pressure_rodless", r.t[keep], {"pressure_rodless": r.signals["pressure_rodless"][keep]})
        writer.write_topic("rig", "pressure_rod", r.t[keep], {"pressure_rod": r.signals["pressure_rod"][keep]})
    result = run_cli("--pressures", str(bag), "--duration", "0.5", "--json", "--set", "effects.flexible_frame=false")
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout.strip().splitlines()[-1])
    assert data["final_angle_deg"] == pytest.approx(math.degrees(r.signals["hub_angle"][500]), abs=0.05)
