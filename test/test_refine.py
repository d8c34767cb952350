"""refine on friction sessions with an undeclared effect: each effect the emulator can inject into a friction
session is named first, its parameter recovered, the held-out error cut to what the true model reaches; a
clean session selects nothing; the extended parameter file is what load_params / simulate accept; the
command's JSON, files and one-line errors."""
from __future__ import annotations

import json
import re
import math

import numpy as np
import pytest

from shell_manipulator_sim import cli
from shell_manipulator_sim.model import friction as fr
from shell_manipulator_sim.params import load_params, replace_params
from shell_manipulator_sim.refine import SessionSignals, refine_sessions, write_extended_params
from shell_manipulator_sim.refine.effects import Effect
from shell_manipulator_sim.refine.friction_session import multiplier_series
from shell_manipulator_sim.measure.transforms import to_measured, to_true
from shell_manipulator_sim.refine.search import HOLDOUT_MARGIN, CandidateFit, evaluate, rank_key
from shell_manipulator_sim.refine.session import HOLDOUT
from shell_manipulator_sim.rig.sensors import MeasurementEffect
from shell_manipulator_sim.rig.sessions import emulate_session

DURATION = 20.0          # s of the identification profile: four segments, all three back-pressure levels
FIT_SEED, HOLDOUT_SEED = 31, 32
SIGNAL = "cylinder_friction"

# injected effect (NAME or NAME@SIGNAL) -> magnitude; each at least doubles the held-out error of the base model
EFFECTS = {
    "direction_asymmetric_friction": 1.3,
    "position_dependent_friction": 2.0,
    "pressure_dependent_friction": 1.0e-7,
    "friction_drift": 0.01,
    "constant_force_offset": 80.0,
    "sensor_delay@pressure_rodless": 0.02,
    "sensor_scale@pressure_rodless": 1.03,
    "measurement_offset@pressure_rodless": 5.0e4,
    "sensor_delay@piston_position": 0.02,
    "sensor_scale@piston_position": 1.08,
}


def _session(effects: dict, seed: int, name: str) -> SessionSignals:
    return SessionSignals(name, emulate_session("friction_id", effects, seed=seed, duration=DURATION).signals)


def _true_effect(label: str, magnitude: float) -> Effect:
    name, _, signal = label.partition("@")
    from shell_manipulator_sim.model.extensions import EXTENSIONS

    return Effect(name, ((EXTENSIONS[name].parameters[0].key, magnitude),), signal)


@pytest.fixture(scope="module")
def clean_run():
    return refine_sessions([_session({}, FIT_SEED, "clean_fit")], [_session({}, HOLDOUT_SEED, "clean_holdout")])


# ---- the physics refine uses is the model's ---------------------------------------------------------------------
def test_multiplier_is_the_models_force_multiplier():
    params = replace_params(load_params(), {"extensions": {
        "direction_asymmetric_friction": {"enabled": True, "parameters": {"negative_scale": 1.4}},
        "position_dependent_friction": {"enabled": True, "parameters": {"gradient": 3.0}},
        "pressure_dependent_friction": {"enabled": True, "parameters": {"coefficient": 1e-7}},
        "friction_drift": {"enabled": True, "parameters": {"rate": 0.02}}}})
    fp = fr.friction_vector(params)
    rng = np.random.default_rng(0)
    v, x, t = rng.normal(0, 1e-3, 200), rng.uniform(0, 0.3, 200), rng.uniform(0, 40, 200)
    p_a, p_b = rng.uniform(1e6, 8e6, 200), rng.uniform(1e6, 8e6, 200)
    expected = [fr.force_multiplier.py_func(*args, fp) for args in zip(v, x, t, p_a, p_b)]
    np.testing.assert_allclose(multiplier_series(v, x, t, p_a, p_b, fp), expected, rtol=1e-14)
    # the product of the four factors (friction.py's definition)
    s = 0.5 * (1.0 - np.tanh(v / params.friction.dwell_velocity))
    pressure = 1 + 1e-7 * (p_a + p_b - params.friction.reference_pressure_sum)
    product = (1 + 0.4 * s) * (1 + 3.0 * x) * pressure * (1 + 0.02 * t)
    np.testing.assert_allclose(expected, product, rtol=1e-12)


def test_sensor_transforms_are_the_emulators_and_invert():
    t = np.linspace(0.0, 1.0, 2001)
    true = np.sin(2 * np.pi * 3 * t)
    effect = MeasurementEffect(delay=0.01, scale=1.05, offset=0.2)
    measured = to_measured(t, true, effect)
    inner = (t > 0.02) & (t < 0.98)
    # measured(t) = scale * true(t - delay) + offset (rig/sensors.py)
    np.testing.assert_allclose(measured[inner], 1.05 * np.sin(2 * np.pi * 3 * (t[inner] - 0.01)) + 0.2, atol=2e-4)
    np.testing.assert_allclose(to_true(t, measured, effect)[inner], true[inner], atol=2e-4)


# ---- emulated sessions with an undeclared effect -------------------------------------------------------------
@pytest.mark.parametrize("label", list(EFFECTS))
def test_refine_names_the_injected_friction_session_effect(label):
    magnitude = EFFECTS[label]
    run = refine_sessions([_session({label: magnitude}, FIT_SEED, "fit")],
                          [_session({label: magnitude}, HOLDOUT_SEED, "holdout")])
    r = run.result
    top = r.candidates[0]
    # named first (or in the group of candidates the data cannot tell apart from the first: a pressure sensor's
    # offset and a constant force offset give the same force balance)
    assert label in [top["label"], *top["equivalent_to"]], [c["label"] for c in r.candidates[:3]]
    assert len(r.selected) == 1 and r.selected[0] in [top["label"], *top["equivalent_to"]]
    # its parameter recovered (an equivalent candidate has its own parameter: compare the true one only)
    if top["label"] == label:
        (value,) = top["params"].values()
        assert value == pytest.approx(magnitude, rel=0.06)
    # the held-out error falls at least by half and to within 5 % of what the true extended model reaches
    before = r.holdout_error_before[SIGNAL]["rmse"]
    after = r.holdout_error_after[SIGNAL]["rmse"]
    truth = evaluate(run.model, (_true_effect(label, magnitude),), {}).errors(HOLDOUT)[SIGNAL]["rmse"]
    assert before > 2.0 * truth
    assert after <= 0.5 * before
    assert after <= 1.05 * truth
    # and the fit error too
    assert r.error_after[SIGNAL]["rmse"] <= 0.5 * r.error_before[SIGNAL]["rmse"]


def test_clean_session_selects_nothing(clean_run):
    r = clean_run.result
    assert r.selected == []
    assert r.error_after == r.error_before and r.holdout_error_after == r.holdout_error_before
    # no candidate reaches the held-out margin: the base model is the truth up to the sensors
    assert all(c["relative_holdout"] > 1.0 - HOLDOUT_MARGIN for c in r.candidates)
    # the base error is the measurement noise of the force balance: a few newtons on ~300 N forces
    assert r.holdout_error_before[SIGNAL]["rmse"] < 4.0


def test_extended_parameter_file_is_accepted(tmp_path):
    # (simulate and compare with an extended file: test_refine_luffing.py, where the model is compiled anyway)
    label, magnitude = "direction_asymmetric_friction", 1.3
    run = refine_sessions([_session({label: magnitude}, FIT_SEED, "fit")],
                          [_session({label: magnitude}, HOLDOUT_SEED, "holdout")])
    path = write_extended_params(tmp_path / "refined.yaml", run)
    params = load_params(path)
    ext = params.extensions[label]
    assert ext.enabled and ext.parameters["negative_scale"] == pytest.approx(magnitude, rel=0.06)
    # everything else is the base file
    base = load_params()
    assert params.friction == base.friction and params.joints == base.joints
    # the model reads the extension (friction.py)
    assert fr.friction_vector(params)[fr.NEGATIVE_SCALE] == ext.parameters["negative_scale"]
    # a sensor-side effect is written with its signal and loads as well
    delay = Effect("sensor_delay", (("delay", 0.004),), "pressure_rodless")
    from shell_manipulator_sim.refine.effects import extended_params
    from shell_manipulator_sim.params import params_to_yaml

    (tmp_path / "sensor.yaml").write_text(params_to_yaml(extended_params(base, [delay])))
    loaded = load_params(tmp_path / "sensor.yaml").extensions["sensor_delay"]
    assert loaded.signal == "pressure_rodless" and loaded.parameters["delay"] == 0.004


# ---- the command ---------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def asym_bags(tmp_path_factory):
    root = tmp_path_factory.mktemp("refine_bags")
    bags = {}
    for name, seed in (("fit", FIT_SEED), ("holdout", HOLDOUT_SEED)):
        emulate_session("friction_id", {"direction_asymmetric_friction": 1.3}, seed=seed,
                        duration=DURATION).write_bag(root / name)
        bags[name] = root / name
    return bags


def test_command_json_files_and_report(asym_bags, tmp_path, capsys):
    report = tmp_path / "report"
    code = cli.main(["refine", str(asym_bags["fit"]), "--holdout", str(asym_bags["holdout"]), "--report", str(report),
                     "--json", "-q"])
    out = capsys.readouterr().out.strip().splitlines()
    assert code == 0
    result = json.loads(out[-1])
    assert result["selected"] == ["direction_asymmetric_friction"]
    first = result["candidates"][0]
    assert {"name", "n_params", "params", "score", "rmse_fit", "rmse_holdout"} <= set(first)
    assert first["name"] == "direction_asymmetric_friction" and first["n_params"] == 1
    # best first: ranked by score, ties (scores equal to SCORE_DECIMALS: round-off, which differs between
    # machines) by label, so the order is the same everywhere
    keys = [rank_key(c["score"], c["label"]) for c in result["candidates"] if not c["skipped"]]
    assert keys == sorted(keys)
    for key in ("error_before", "error_after", "holdout_error_before", "holdout_error_after"):
        assert set(result[key][SIGNAL]) >= {"rmse", "max_abs"}
    assert result["holdout_error_after"][SIGNAL]["rmse"] < 0.1 * result["holdout_error_before"][SIGNAL]["rmse"]
    model_out = result["model_out"]
    assert model_out == str(report / "refined_params.yaml")
    assert load_params(model_out).extensions["direction_asymmetric_friction"].enabled
    assert sorted(p.name for p in report.iterdir()) == ["refined_params.yaml", "residual_cylinder_friction.png",
                                                         "timeseries_cylinder_friction.png"]
    assert all((report / p).stat().st_size > 10000 for p in ("residual_cylinder_friction.png",))


def test_scores_equal_but_for_round_off_rank_by_label():
    """Two candidates whose scores agree to 14 digits (on another CPU they came out the other way round): the
    ranking is by the rounded score, then the label, so it does not depend on the machine's round-off."""
    from shell_manipulator_sim.refine.effects import Candidate, dimensions_of

    def fit(name, score):
        cand = Candidate(name=name, dimensions=dimensions_of(name))
        return CandidateFit(cand, cand.neutral_effect(), {}, object(), score, 0.0, 1.0, 1.0, 1)

    low, high = -11.264777024052394, -11.2647770240524      # high < low in the last digits
    assert high < low
    for a, b in ((low, high), (high, low)):
        ranked = sorted([fit("sensor_scale", a), fit("measurement_offset", b)], key=CandidateFit.sort_key)
        assert [f.label for f in ranked] == ["measurement_offset", "sensor_scale"]
    ranked = sorted([fit("sensor_scale", -12.0), fit("measurement_offset", -11.0)], key=CandidateFit.sort_key)
    assert [f.label for f in ranked] == ["sensor_scale", "measurement_offset"]      # a real difference counts


def test_command_without_holdout_splits_in_time(asym_bags, tmp_path, capsys):
    out = tmp_path / "p.yaml"
    code = cli.main(["refine", str(asym_bags["fit"]), "--out", str(out), "-q"])
    text = capsys.readouterr().out
    assert code == 0
    assert "time split at 0.7" in text
    fitted = re.search(r"selected: direction_asymmetric_friction \(negative_scale=([0-9.]+)\)", text)
    assert fitted and float(fitted.group(1)) == pytest.approx(1.3, rel=0.01)   # the injected 1.3
    assert load_params(out).extensions["direction_asymmetric_friction"].enabled


@pytest.mark.parametrize("args, message", [
    (["{missing}"], "no such bag"),
    (["{fit}", "--holdout", "{fit}"], "also a fit bag"),
    (["{fit}", "--max-effects", "0"], "--max-effects"),
    (["{fit}", "--split", "0.99"], "--split"),
    (["{fit}", "--params", "{missing}.yaml"], "missing.yaml"),
    (["{fit}", "--set", "friction.k0=-1"], "friction.k0"),
    (["{fit}", "--rig-terms", "no_such_terms"], "no_such_terms"),
    (["{fit}", "--report", "{missing}/sub/dir"], "--report"),
    (["{fit}", "--calibrate", "--model", "coulomb_viscous", "--min-speed", "-1"], "--min-speed"),
])
def test_bad_input_is_one_line_exit_2_nothing_written(asym_bags, tmp_path, capsys, monkeypatch, args, message):
    monkeypatch.chdir(tmp_path)
    subs = {"fit": str(asym_bags["fit"]), "missing": str(tmp_path / "missing")}
    code = cli.main(["refine", *[a.format(**subs) for a in args], "-q"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and message in err, err
    assert list(tmp_path.iterdir()) == []


def test_luffing_and_friction_bags_do_not_mix(asym_bags, capsys):
    from pathlib import Path

    luffing = Path(__file__).resolve().parent.parent / "bags" / "luffing_noload_clean"
    code = cli.main(["refine", str(asym_bags["fit"]), "--holdout", str(luffing), "-q"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "not all one kind of session" in err and len(err.splitlines()) == 1


def test_diagnostics_point_to_the_effect():
    run = refine_sessions([_session({"friction_drift": 0.01}, FIT_SEED, "fit")],
                          [_session({"friction_drift": 0.01}, HOLDOUT_SEED, "holdout")])
    d = run.result.diagnostics_before[SIGNAL]
    # friction growing with time: the residual is explained by the elapsed time far better than by chance
    assert d["explained"]["elapsed_time"] > 0.3
    after = run.result.diagnostics_after[SIGNAL]
    assert after["explained"]["elapsed_time"] < 0.05
    assert math.isfinite(d["lag_s"])


def test_measured_view_applies_the_files_sensor_extensions():
    from shell_manipulator_sim.refine import measured_view
    from shell_manipulator_sim.refine.effects import extended_params

    params = extended_params(load_params(), [Effect("sensor_scale", (("scale", 1.1),), "pressure_rodless"),
                                             Effect("sensor_delay", (("delay", 0.01),), "pressure_rodless")])
    t = np.linspace(0.0, 1.0, 1001)
    view = measured_view(params, t, {"pressure_rodless": 1e6 * t, "pressure_rod": 2e6 * t})
    inner = t > 0.02
    # measured = 1.1 * true(t - 0.01) on the named signal; the other signal as the model gives it
    np.testing.assert_allclose(view["pressure_rodless"][inner], 1.1e6 * (t[inner] - 0.01), rtol=1e-9)
    np.testing.assert_array_equal(view["pressure_rod"], 2e6 * t)


def test_parameter_file_is_an_ordinary_file(clean_run, tmp_path):
    import os
    import stat

    path = write_extended_params(tmp_path / "p.yaml", clean_run)
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask
    assert [p.name for p in tmp_path.iterdir()] == ["p.yaml"]
