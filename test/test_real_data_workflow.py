"""The real-data workflow (issue 15): several sessions pooled into one identification (per-session offsets where
they differ, an effective-area error from two pressure levels), the parameter file carrying everything
identified into refine, and refine's defaults taken from the data (model, calibration, speed window, pressure
reference, the session kind), each said in one line at the start."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from shell_manipulator_sim.identify.data import condition, pool
from shell_manipulator_sim.identify.fit import identified_params, identify_data
from shell_manipulator_sim.identify.rig_terms import FreeValue, load_rig_terms
from shell_manipulator_sim.identify.synthetic import synthetic_record
from shell_manipulator_sim.io.bags import Series
from shell_manipulator_sim.model import friction as fr
from shell_manipulator_sim.params import load_params, params_from_dict, replace_params
from shell_manipulator_sim.refine import SessionSignals
from shell_manipulator_sim.refine.core import build_session_model
from shell_manipulator_sim.typed_config import to_plain

A_ROD = 1.348e-3          # the synthetic record's rod-side area (identify/synthetic.py)


@pytest.fixture(scope="module")
def params():
    return replace_params(load_params(), {"friction.model": "coulomb_viscous"})


def _terms(**changes):
    base = load_rig_terms("shell_cylinder")
    fields = {"moving_mass": FreeValue(30.0), "offset": FreeValue(0.0, True, -200.0, 200.0)}
    fields.update(changes)
    return dataclasses.replace(base, **fields)


def _record(params, offset: float, seed: int, rod_pressure: float = 1.0e6, area_error: float = 0.0):
    """A synthetic session; with an area error, the rodless pressure is what a chamber of area A + dA needs."""
    rec = synthetic_record(fr.friction_vector(params), duration=6.0, mass=30.0, offset=offset, seed=seed,
                           rod_pressure=rod_pressure)
    if area_error:
        p_A = rec.signals["pressure_rodless"]
        A = 1.963e-3
        rec.signals["pressure_rodless"] = Series(p_A.t, p_A.values * A / (A + area_error), "Pa")
    return rec


def test_pooled_sessions_with_their_own_offsets(params):
    # two sessions of one friction, their force sensors zeroed differently (15 N and 60 N): pooled, the offsets
    # are found to differ and each is identified; the friction is that of either session alone
    terms = _terms()
    sessions = [condition(_record(params, off, seed).signals, terms, f"run_{seed}", "central")
                for off, seed in ((15.0, 1), (60.0, 2))]
    pooled = pool(sessions)
    assert pooled.sessions == ["run_1", "run_2"] and pooled.session_starts().sum() == 2
    result, _ = identify_data(pooled, terms, params, "coulomb_viscous", "ls")
    assert result.data["offsets"] == "per_session"
    assert result.parameters["offset@run_1"] == pytest.approx(15.0, abs=1.5)
    assert result.parameters["offset@run_2"] == pytest.approx(60.0, abs=1.5)
    assert result.parameters["F_c"] == pytest.approx(260.0, rel=0.01)
    assert result.parameters["k2"] == pytest.approx(1200.0, rel=0.02)
    assert any("offsets: per_session" in n for n in result.notes)
    # equal zeros: one shared offset (the per-session ones do not pay for themselves)
    same = pool([condition(_record(params, 15.0, seed).signals, terms, f"run_{seed}", "central") for seed in (1, 2)])
    result, _ = identify_data(same, terms, params, "coulomb_viscous", "ls")
    assert result.data["offsets"] == "shared" and result.parameters["offset"] == pytest.approx(15.0, abs=1.5)
    # the parameter file carries them all
    p = identified_params(params, result, "shell_cylinder")
    assert p.force_balance.rig_terms == "shell_cylinder" and p.force_balance.sessions == ("run_1", "run_2")
    assert p.force_balance.values["offset"] == pytest.approx(result.parameters["offset"])
    assert p.friction.reference_pressure_sum == pytest.approx(result.data["pressure_sum_Pa"])


def test_an_area_error_needs_two_pressure_levels(params):
    # the rodless area is 1 % larger than the rig terms say: at one pressure level that is an offset (held, said),
    # at two levels it is identified (the friction and the offset with it)
    dA = 0.01 * 1.963e-3
    terms = _terms(area_rodless_error=FreeValue(0.0, True, -1e-4, 1e-4))
    one = condition(_record(params, 15.0, 1, area_error=dA).signals, terms, "one", "central")
    result, _ = identify_data(one, terms, params, "coulomb_viscous", "ls")
    assert "area_rodless_error" not in result.free
    assert any("area_rodless_error held" in n for n in result.notes)
    levels = pool([condition(_record(params, 15.0, s, rod_pressure=p, area_error=dA).signals, terms, f"p{s}", "central")
                   for s, p in ((1, 1.0e6), (2, 4.0e6))])
    result, _ = identify_data(levels, terms, params, "coulomb_viscous", "ls", offsets="shared")
    assert result.parameters["area_rodless_error"] == pytest.approx(dA, rel=0.05)
    assert result.parameters["offset"] == pytest.approx(15.0, abs=3.0)
    assert result.parameters["F_c"] == pytest.approx(260.0, rel=0.02)


def test_force_balance_section_round_trips_and_is_checked(tmp_path):
    raw = to_plain(load_params())
    raw["force_balance"] = {"rig_terms": "emps", "values": {"moving_mass": 95.1, "offset": -3.2},
                            "session_offsets": {"a": 1.0}, "sessions": ["a"]}
    p = params_from_dict(raw)
    assert p.force_balance.values["moving_mass"] == 95.1
    raw["force_balance"]["values"]["mass"] = 1.0
    from shell_manipulator_sim.errors import ConfigError

    with pytest.raises(ConfigError, match="force_balance.values.mass: not a force-balance term"):
        params_from_dict(raw, "f.yaml")


def _seal_like_session(name: str, pressure: float, seed: int, friction_per_bar: float = 0.0) -> SessionSignals:
    """A slow pneumatic stroke (+-12 mm/s) at one gauge pressure; friction 4 N + 150 N s/m v, growing by
    friction_per_bar per bar, measured as rod force = friction + A p (the seal bench's balance)."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 30.0, 0.01)
    v = 0.012 * np.clip(4.0 * np.sin(2 * np.pi * t / 7.5), -1.0, 1.0)
    x = np.cumsum(v) * 0.01
    level = 1.0 + friction_per_bar * (pressure / 1e5 - 3.0) / 4.0
    F = level * (4.0 * np.tanh(v / 1e-4) + 150.0 * v)
    A = 4.9087385e-4
    p = np.full(t.size, pressure) + 50.0 * rng.standard_normal(t.size)
    signals = {"piston_position": Series(t, x + 2e-6 * rng.standard_normal(t.size), "m"),
               "pressure_rodless": Series(t, p, "Pa"),
               "external_force": Series(t, F + A * pressure + 0.05 * rng.standard_normal(t.size), "N")}
    return SessionSignals(name, signals)


def test_refine_defaults_come_from_the_data():
    # config/rig.yaml's friction is the shell cylinder's (LuGre-film, F_c 260 N); on seal-bench sessions refine
    # must not use it: the rig terms' model, calibrated to the fit sessions, a speed window from the sessions'
    # velocity noise (not the LuGre model's 15.8 mm/s, above these strokes), the pressure effect referred to the
    # fit sessions' mean pressure
    fit = [_seal_like_session("s1", 1e5, 1), _seal_like_session("s5", 5e5, 2)]
    hold = [_seal_like_session("s3", 3e5, 3)]
    sm = build_session_model(fit, hold, load_params(), rig_terms="cylinder_seal")
    assert sm.kind == "friction" and sm.model == "coulomb_viscous"
    assert {d.key for d in sm.calibration_dimensions} >= {"F_c", "k2", "offset"}
    assert sm.min_speed < 0.005
    assert sm.reference_pressure == pytest.approx(3e5, rel=0.01)
    line = sm.plan
    assert line.startswith("friction session(s) (guessed")
    assert "model coulomb_viscous (the rig terms' default_model)" in line
    assert "calibrated to the fit sessions (the parameter file's friction is for rig terms shell_cylinder" in line
    assert "compared speeds >= " in line and "p_A + p_B = 3 bar (the fit sessions' mean" in line
    # the pressure effect's bounds follow the sessions' pressures: its factor stays within [0.05, 20] on 1-5 bar
    cand = next(c for c in sm.candidates() if c.name == "pressure_dependent_friction")
    (dim,) = cand.dimensions
    assert dim.upper == pytest.approx(0.95 / 2e5, rel=0.01) and dim.lower == pytest.approx(-0.95 / 2e5, rel=0.01)
    assert dict(cand.settings) == {"reference_pressure": sm.reference_pressure}
    # --kind overrides the guess; a kind that does not exist is one error
    from shell_manipulator_sim.errors import UserError

    assert "(--kind)" in build_session_model(fit, hold, load_params(), rig_terms="cylinder_seal",
                                             kind="friction").plan
    with pytest.raises(UserError, match="--kind swing"):
        build_session_model(fit, hold, load_params(), kind="swing")


def test_calibration_of_every_model_respects_its_constraints():
    # lugre_film with --calibrate: K_f and v_b roam their bounds, where K_f v_b^(2/3) >= 1 is no valid friction;
    # the session model keeps the film thickness below 1 instead of failing the parameter file's check
    fit = [_seal_like_session("s1", 1e5, 1)]
    sm = build_session_model(fit, [], load_params(), rig_terms="cylinder_seal", calibrate=True, model="lugre_film")
    assert {"K_f", "v_b"} <= {d.key for d in sm.calibration_dimensions}
    start = dict(sm.calibration_start)
    extreme = {**start, "K_f": 20.0, "v_b": 0.2}        # 20 * 0.2^(2/3) = 6.8
    records = sm.predict((), extreme, "fit")
    assert all(np.all(np.isfinite(r.predicted["cylinder_friction"])) for r in records)
    p = sm.extended_params((), extreme)
    assert p.friction.K_f * p.friction.v_b ** (2 / 3) == pytest.approx(0.95)


def test_refine_continues_from_the_parameter_file():
    # a file identified with these rig terms: its model, its force balance, no recalibration (other sessions)
    fit = [_seal_like_session("s1", 1e5, 1)]
    raw = to_plain(load_params())
    raw["friction"].update({"model": "coulomb_viscous", "F_c": 4.0, "k2": 150.0, "reference_pressure_sum": 2e5})
    raw["force_balance"] = {"rig_terms": "cylinder_seal", "values": {"offset": 0.3, "position_stiffness": 5.0},
                            "sessions": ["earlier"]}
    sm = build_session_model(fit, [], params_from_dict(raw))
    assert sm.model == "coulomb_viscous" and not sm.calibration_dimensions
    assert sm.balance["offset"] == 0.3 and sm.balance["position_stiffness"] == 5.0
    assert "rig terms cylinder_seal (the parameter file's force_balance.rig_terms)" in sm.plan
    assert sm.reference_pressure == 2e5          # where the file's friction holds
    # identified on these very sessions: refitted with each candidate
    raw["force_balance"]["sessions"] = ["s1"]
    sm = build_session_model(fit, [], params_from_dict(raw))
    assert sm.calibration_dimensions and "identified on these fit sessions" in sm.plan
    # the refined file names the rig terms and the calibrated force balance
    p = sm.extended_params((), {**sm.calibration_start, "offset": 0.7})
    assert p.force_balance.rig_terms == "cylinder_seal" and p.force_balance.values["offset"] == 0.7
    assert math.isclose(p.friction.F_c, sm.calibration_start["F_c"])


def test_rotary_bench_import_identify_refine(tmp_path, capsys):
    # a rotary hydraulic actuator bench in its logger's format (raw counts, sample-index time, text columns, one
    # stroke per file, eight files per unit): import each unit's folder, identify on one unit, refine from the
    # identified file with the other unit held out -- in angle / torque units (rad, N m, kg m^2, m^3/rad). The
    # bench's seals are worn along the stroke (friction x (1 + 0.4 theta)): refine finds it
    import json

    from shell_manipulator_sim import cli
    from shell_manipulator_sim.identify.synthetic import rotary_bench_logs

    bags = {}
    for unit, seed in (("unit_a", 0), ("unit_b", 1)):
        truth = rotary_bench_logs(tmp_path / unit, seed=seed)
        bags[unit] = str(tmp_path / f"{unit}_bag")
        assert cli.main(["import", str(tmp_path / unit), "--map", "rotary_bench", "--out", bags[unit], "--json"]) == 0
        summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
        assert len(summary["files"]) == 8 and summary["skipped_columns"] == ["F_Names", "Unit"]
    identified = tmp_path / "identified.yaml"
    assert cli.main(["identify-friction", bags["unit_a"], "--rig-terms", "rotary_bench", "--out", str(identified)]) == 0
    text = capsys.readouterr().out
    assert "kg*m^2" in text and "N*m*s/rad" in text and "mrad/s" in text
    p = load_params(identified)
    assert p.force_balance.rig_terms == "rotary_bench"
    assert p.force_balance.values["moving_mass"] == pytest.approx(truth["inertia"], rel=0.1)
    assert cli.main(["refine", bags["unit_a"], "--holdout", bags["unit_b"], "--params", str(identified), "--out",
                     str(tmp_path / "refined.yaml"), "--json", "-q"]) == 0
    captured = capsys.readouterr()
    plan = captured.err                        # --json: the plan line on stderr, the document alone on stdout
    assert "rig terms rotary_bench" in plan and "mrad/s" in plan
    r = json.loads(captured.out)
    assert r["signals"] == ["actuator_friction"]
    assert r["selected"] == ["position_dependent_friction"]
    assert r["selected_effects"][0]["params"]["gradient"] == pytest.approx(truth["gradient"], rel=0.1)
    before = r["holdout_error_before"]["actuator_friction"]["rmse"]
    after = r["holdout_error_after"]["actuator_friction"]["rmse"]
    # compared as identified (central differences, |v| >= 5 velocity-noise deviations): -44 %; the rest sits in
    # the 0.6 % of the compared points just after the reversals (presliding, which coulomb_viscous lacks:
    # under the tracking differentiator, whose lag follows the friction's flip, it read -78 %)
    assert after <= 0.6 * before, (before, after)
