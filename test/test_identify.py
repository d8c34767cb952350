"""Friction identification (identify/): conditioning, batch simulator, fit, uncertainty, command, real data."""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from shell_manipulator_sim.errors import ConfigError, DataError
from shell_manipulator_sim.identify import conditioning as cond
from shell_manipulator_sim.identify.batch import batch_errors, batch_errors_numpy, prepare_inputs, simulate_force
from shell_manipulator_sim.identify.data import condition
from shell_manipulator_sim.identify.fit import identify_data
from shell_manipulator_sim.identify.optimizers import learning_probabilities, melpso
from shell_manipulator_sim.identify.problem import build_problem
from shell_manipulator_sim.identify.rig_terms import RigTerms, load_rig_terms, rig_terms_dir
from shell_manipulator_sim.identify.synthetic import (Segment, synthetic_record, true_friction,
                                                      write_record_bag)
from shell_manipulator_sim.model import friction as fr
from shell_manipulator_sim.params import load_params, replace_params
from shell_manipulator_sim.typed_config import build, to_plain

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def params():
    return load_params()


def terms_with(name: str = "shell_cylinder", **changes) -> RigTerms:
    """A shipped rig-terms file with top-level / conditioning changes (conditioning__cutoff=...)."""
    raw = to_plain(load_rig_terms(name))
    for key, value in changes.items():
        if "__" in key:
            section, sub = key.split("__")
            raw[section] = dict(raw[section], **{sub: value})
        else:
            raw[key] = value
    return build(RigTerms, raw, f"<{name} + test changes>")


# ---- conditioning ----------------------------------------------------------------------------------------

def test_fhan_is_odd_and_bounded():
    for x1, x2 in [(0.3, -0.1), (-2.0, 5.0), (1e-4, 1e-3), (0.0, 0.0)]:
        f = cond.fhan(x1, x2, 100.0, 0.01)
        assert cond.fhan(-x1, -x2, 100.0, 0.01) == pytest.approx(-f)
        assert abs(f) <= 100.0 + 1e-12


def test_tracking_differentiator_lag_and_noise_gain():
    # 1 kHz, a 0.7 Hz sine of 0.1 m plus 1 um white noise; h0 = 5 h, 80 Hz zero-phase Butterworth
    h = 1e-3
    t = np.arange(0.0, 10.0, h)
    w = 2 * math.pi * 0.7
    x, v, a = 0.1 * np.sin(w * t), 0.1 * w * np.cos(w * t), -0.1 * w * w * np.sin(w * t)
    raw = cond.DifferentiatorSettings(1e5, 1e8, 5.0, 80.0, 4, compensate_delay=False)
    comp = cond.DifferentiatorSettings(1e5, 1e8, 5.0, 80.0, 4, compensate_delay=True)
    d_raw, d_comp = cond.differentiate(x, h, raw), cond.differentiate(x, h, comp)
    lag_v_raw = cond.estimate_lag(t, d_raw.velocity, v, 0.05)
    lag_a_raw = cond.estimate_lag(t, d_raw.acceleration, a, 0.05)
    # the linear TD lags by its impulse-response delay (about 2 h0 - h/2 for x2): 9.5 ms, 19 ms
    d1, d2 = cond.td_delay_samples(5.0)
    assert lag_v_raw == pytest.approx(d2 * h, abs=2e-4)
    assert lag_a_raw == pytest.approx(2 * d2 * h, abs=4e-4)
    assert lag_v_raw > 2e-3                          # more than the reference's 2 ms: compensation is needed
    assert abs(cond.estimate_lag(t, d_comp.velocity, v, 0.05)) < 1e-4
    assert abs(cond.estimate_lag(t, d_comp.acceleration, a, 0.05)) < 1e-4
    inner = slice(500, -500)
    assert np.max(np.abs(d_comp.velocity - v)[inner]) < 2e-3 * 0.1 * w
    # noise gain: velocity noise per metre of position noise, against the plain finite difference sqrt(2)/h
    sigma = 1e-6
    noise = sigma * np.random.default_rng(0).standard_normal(t.size)
    dn = cond.differentiate(noise, h, comp)
    gain_v = np.std(dn.velocity[inner]) / sigma
    gain_a = np.std(dn.acceleration[inner]) / sigma
    fd_v = np.std(np.diff(noise) / h) / sigma
    assert fd_v == pytest.approx(math.sqrt(2) / h, rel=0.05)
    assert gain_v < fd_v / 20                         # measured ~35 /s against ~1414 /s
    assert gain_a < fd_v ** 2 / 500


def test_lowpass_above_nyquist_is_a_data_error():
    with pytest.raises(DataError, match="Nyquist"):
        cond.lowpass(np.zeros(100), 100.0, 80.0, 4)


# ---- batch simulator ---------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def record(params):
    fp = fr.friction_vector(params)
    return synthetic_record(fp, duration=10.0, mass=30.0, offset=0.0, seed=1)


@pytest.fixture(scope="module")
def conditioned(record):
    terms = terms_with(moving_mass={"value": 30.0, "identify": False})
    return condition(record.signals, terms, "synthetic"), terms


def _exact_inputs(data, record, fp):
    exact = type(data)(data.t, data.x, record.velocity, record.acceleration, data.p_A, data.p_B,
                       data.known_force, data.gravity_factor, data.match)
    return prepare_inputs(exact, fp)


def test_batch_force_matches_fine_integration(params, record, conditioned):
    # with the true motion, the per-sample exact updates at 1 kHz reproduce a 20-substep integration
    data, _ = conditioned
    fp = fr.friction_vector(params)
    inputs = _exact_inputs(data, record, fp)
    F = simulate_force(fp, inputs)
    err = np.abs(F - record.friction)
    assert err.mean() < 0.05 and err.max() < 1.0       # N, against forces of ~500 N


def test_batch_stays_stable_for_stiff_bristles(params, record, conditioned):
    # k0 = 1e8: k0 |v| dt / g ~ 40 at 0.1 m/s, far beyond explicit Euler's limit of 2
    data, _ = conditioned
    stiff = fr.with_parameters(fr.friction_vector(params), {"k0": 1e8})
    inputs = _exact_inputs(data, record, stiff)
    F = simulate_force(stiff, inputs)
    truth = true_friction(stiff, record.t, record.velocity, record.acceleration, substeps=400)
    assert np.all(np.isfinite(F))
    assert np.max(np.abs(F)) < 600.0
    assert np.mean(np.abs(F - truth)) < 0.5
    # explicit Euler of the bristle state at the same step blows up
    z, g, dt = 0.0, 260.0, data.dt
    with np.errstate(over="ignore", invalid="ignore"):
        for v in record.velocity[:4000]:
            z += dt * (v - 1e8 * abs(v) * z / g)
    assert not np.isfinite(z) or abs(z) > 1e3 * g / 1e8


@pytest.mark.parametrize("model", ["lugre_film", "lugre", "stribeck", "coulomb_viscous"])
def test_compiled_batch_equals_numpy_batch(params, conditioned, model):
    data, terms = conditioned
    problem = build_problem(data, terms, params, model)
    u = np.random.default_rng(3).random((6, problem.dim))
    fps, coefs, _ = problem.vectors(u)
    short = prepare_inputs(type(data)(data.t[:3000], data.x[:3000], data.v[:3000], data.a[:3000],
                                      data.p_A[:3000], data.p_B[:3000], data.known_force[:3000],
                                      data.gravity_factor, data.match[:3000]), problem.base_fp,
                           problem.balance_names)
    assert problem.balance_names[2] == "position_stiffness"
    coefs[:, 2] = np.linspace(-100.0, 100.0, coefs.shape[0])       # exercise the stiffness term too
    mae_c, rmse_c = batch_errors(fps, coefs, short)
    mae_n, rmse_n = batch_errors_numpy(fps, coefs, short)
    np.testing.assert_allclose(mae_c, mae_n, rtol=1e-9)
    np.testing.assert_allclose(rmse_c, rmse_n, rtol=1e-9)


# ---- force balance and rig terms ------------------------------------------------------------------------------

def test_force_balance_recovers_the_true_friction(record, conditioned):
    data, _ = conditioned
    measured = data.measured_friction(30.0, 0.0)
    err = np.abs(measured - record.friction)[data.match]
    # only the pressure noise (2 kPa on each chamber, 80 Hz of 500 Hz bandwidth) and the acceleration noise
    assert err.mean() < 3.0
    # the true mass is the one that explains the force best
    errors = [np.abs(data.measured_friction(m, 0.0) - record.friction)[data.match].mean() for m in (20, 30, 40)]
    assert errors[1] < errors[0] and errors[1] < errors[2]


def test_shipped_rig_terms_load():
    names = sorted(p.stem for p in rig_terms_dir().glob("*.yaml"))
    assert {"shell_cylinder", "emps", "cylinder_seal"} <= set(names)
    for name in names:
        terms = load_rig_terms(name)
        assert terms.conditioning.cutoff < 0.5 * (terms.conditioning.resample_rate or 1000.0)


@pytest.mark.parametrize("edit,message", [
    ({"bogus": 1}, "bogus: unknown key"),
    ({"measured_forces": {"torque": 1.0}}, "measured_forces.torque: unknown signal"),
    ({"measured_forces": {"load_torque": 1.0}}, "measured_forces.load_torque: not a linear bench's signal"),
    ({"motion": "spiral"}, "motion: must be one of linear, rotary"),
    ({"bounds": {"F_c": [10.0, 5.0]}}, "bounds.F_c: lower must be < upper"),
    ({"fixed": {"mass": 3.0}}, "fixed.mass: not a friction parameter"),
])
def test_bad_rig_terms_give_one_line_errors(tmp_path, edit, message):
    raw = to_plain(load_rig_terms("emps"))
    raw.update(edit)
    path = tmp_path / "bad.yaml"
    from shell_manipulator_sim.yamlio import dump_yaml

    path.write_text(dump_yaml(raw))
    with pytest.raises(ConfigError) as info:
        load_rig_terms(path)
    assert message in str(info.value) and "\n" not in str(info.value) and str(path) in str(info.value)


# ---- optimisers ---------------------------------------------------------------------------------------------

def test_clpso_learning_probabilities():
    pc = learning_probabilities(50)
    assert pc[0] == pytest.approx(0.05) and pc[-1] == pytest.approx(0.5)
    assert np.all(np.diff(pc) > 0)


def test_melpso_finds_rastrigin_minimum():
    centre = np.array([0.3, 0.7, 0.55, 0.2, 0.45])

    def rastrigin(U):
        z = 10.24 * (U - centre)
        return np.sum(z * z - 10 * np.cos(2 * np.pi * z) + 10, axis=1)

    res = melpso(rastrigin, 5, seed=2)
    assert res.fun < 1e-3
    np.testing.assert_allclose(res.x, centre, atol=1e-3)
    assert len(res.convergence) == 300 and np.all(np.diff(res.convergence) <= 0)


# ---- fits on synthetic data with known truth --------------------------------------------------------------------

def _short_record(params, model, duration, segments=None, identify_mass=True, **friction):
    p = replace_params(params, {"friction.model": model, **{f"friction.{k}": v for k, v in friction.items()}})
    rec = synthetic_record(fr.friction_vector(p), duration=duration, mass=30.0, offset=15.0, seed=4,
                           segments=segments)
    terms = terms_with(moving_mass={"value": 30.0, "identify": identify_mass, "lower": 0.0, "upper": 200.0},
                       offset={"value": 0.0, "identify": True, "lower": -100.0, "upper": 100.0})
    return p, rec, condition(rec.signals, terms, "synthetic"), terms


@pytest.mark.parametrize("method", ["melpso", "de"])
def test_coulomb_viscous_recovery(params, method):
    p, rec, data, terms = _short_record(params, "coulomb_viscous", 6.0)
    result, _ = identify_data(data, terms, p, "coulomb_viscous", method, runs=2, seed=0, particles=30,
                              iterations=60)
    truth = {"F_c": 260.0, "k2": 1200.0, "moving_mass": 30.0, "offset": 15.0}
    for name, value in truth.items():
        tolerance = max(0.02 * abs(value), 3 * result.std_errors[name] if name == "offset" else 0.0)
        assert abs(result.parameters[name] - value) < tolerance, name
        assert result.parameter_statistics[name]["std"] < 0.01 * max(abs(value), 10.0)   # runs agree
    assert result.unidentifiable == []
    # the fitted error is the noise floor: the truth does no better
    truth_problem = build_problem(data, terms, p, "coulomb_viscous")
    floor, _ = truth_problem.errors(truth_problem.to_unit(truth)[None, :])
    assert result.mean_abs_error_N <= floor * 1.01
    assert result.evaluations > 2 * 30 * 60


def test_lugre_recovery_and_identifiability(params):
    p, rec, data, terms = _short_record(params, "lugre", 10.0, identify_mass=False)
    result, problem = identify_data(data, terms, p, "lugre", "melpso", runs=1, seed=1, particles=40,
                                    iterations=120)
    truth = {**{n: getattr(p.friction, n) for n in fr.FRICTION_PARAMETER_NAMES}, "offset": 15.0}
    # the well-excited parameters within 5 %
    for name in ("k0", "k2", "T_c", "F_s", "F_c", "v_str"):
        assert result.parameters[name] == pytest.approx(truth[name], rel=0.05), name
    # every parameter the data identify lies within 3 standard errors of the truth
    for name in result.free:
        if name not in result.unidentifiable:
            assert abs(result.parameters[name] - truth[name]) < 3 * result.std_errors[name] + 0.01 * abs(
                truth[name]), name
    # the bristle damping k1 barely shows in a record this noisy: it must be reported as such
    assert "k1" in result.unidentifiable
    # the fit reaches the noise floor: the true parameters do no better
    floor, _ = problem.errors(problem.to_unit(truth)[None, :])
    assert result.mean_abs_error_N <= floor


def test_stribeck_parameters_unidentifiable_without_stribeck_region(params):
    # truth without a Stribeck drop, driven fast (0.1-0.2 m/s sin^2 segments): the Stribeck fit cannot
    # locate v_str or the shape exponent
    fast = [Segment("sin2", 1.0, 0.2, +1), Segment("sin2", 1.0, 0.2, -1),
            Segment("sin2", 1.0, 0.1, +1), Segment("sin2", 1.0, 0.1, -1)] * 2
    p, rec, data, terms = _short_record(params, "coulomb_viscous", 8.0, segments=fast)
    result, _ = identify_data(data, terms, p, "stribeck", "melpso", runs=1, seed=0, particles=30,
                              iterations=80)
    assert {"v_str", "zeta"} <= set(result.unidentifiable)
    assert "F_c" not in result.unidentifiable and "k2" not in result.unidentifiable
    assert result.parameters["F_c"] == pytest.approx(260.0, rel=0.03)


def test_single_speed_makes_coulomb_and_viscous_collinear(params):
    # one speed level only (as on the seal bench): F_c + k2 v is pinned down, the split is not
    p = replace_params(params, {"friction.model": "coulomb_viscous"})
    # a trapezoid-like profile at +/- 50 mm/s: long constant-speed plateaus between quick reversals
    t = np.arange(0, 8.0, 1e-3)
    v = 0.05 * np.clip(np.sin(2 * np.pi * 0.25 * t) * 6, -1, 1)
    a = np.gradient(v, t)
    x = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1])) * 1e-3])
    F = true_friction(fr.friction_vector(p), t, v, a, x)
    from shell_manipulator_sim.io.bags import Series

    rng = np.random.default_rng(0)
    signals = {"piston_position": Series(t, x + 1e-6 * rng.standard_normal(t.size)),
               "pressure_rodless": Series(t, (F + 30.0 * a + 1.348e-3 * 1e6) / 1.9634954e-3
                                          + 2e3 * rng.standard_normal(t.size)),
               "pressure_rod": Series(t, np.full_like(t, 1e6))}
    terms = terms_with(moving_mass={"value": 30.0, "identify": False})
    data = condition(signals, terms, "trapezoid")
    data.match &= np.abs(data.v) > 0.0495         # matching points on the plateaus only
    result, _ = identify_data(data, terms, p, "coulomb_viscous", "melpso", runs=1, particles=20, iterations=40)
    assert "F_c" in result.unidentifiable or "k2" in result.unidentifiable
    level = result.parameters["F_c"] + result.parameters["k2"] * 0.05
    assert level == pytest.approx(260.0 + 1200.0 * 0.05, rel=0.01)


# ---- the command -------------------------------------------------------------------------------------------------

def _cli(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "shell_manipulator_sim.cli", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=300)


def test_identify_friction_command(tmp_path, params):
    p = replace_params(params, {"friction.model": "coulomb_viscous"})
    rec = synthetic_record(fr.friction_vector(p), duration=5.0, mass=60.0, seed=2)
    bag = tmp_path / "friction_id"
    write_record_bag(bag, rec)
    out, plots = tmp_path / "identified.yaml", tmp_path / "plots"
    proc = _cli("identify-friction", str(bag), "--rig-terms", "shell_cylinder", "--model", "coulomb_viscous",
                "--method", "melpso", "--runs", "2", "--particles", "20", "--iterations", "40", "--out", str(out),
                "--plots", str(plots), "--json")
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    for key in ("parameters", "std_errors", "unidentifiable", "mean_abs_error_N", "rmse_N", "evaluations",
                "wall_time_s", "convergence", "parameter_statistics"):
        assert key in result
    assert result["parameters"]["F_c"] == pytest.approx(260.0, rel=0.02)
    assert len(result["convergence"]) == 2 and len(result["convergence"][0]) == 40
    identified = load_params(out)
    assert identified.friction.model == "coulomb_viscous"
    assert identified.friction.F_c == pytest.approx(result["parameters"]["F_c"])
    assert (plots / "friction_identification.png").stat().st_size > 10_000
    assert not list(tmp_path.glob(".*"))                 # no temporary files left behind


def test_identify_friction_bad_inputs(tmp_path):
    proc = _cli("identify-friction", str(tmp_path / "missing_bag"))
    assert proc.returncode == 2 and "missing_bag" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    bad = tmp_path / "rig.yaml"
    bad.write_text("description: x\n")
    proc = _cli("identify-friction", str(tmp_path), "--rig-terms", str(bad))
    assert proc.returncode == 2 and "rig.yaml" in proc.stderr and "missing key" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    # the old spelling still works, with one warning line before the error
    proc = _cli("identify-friction", str(tmp_path), "--rig", str(bad))
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 2 and "--rig is deprecated" in lines[0] and "rig.yaml" in lines[1]
    # least squares on a model that is not linear in its parameters: one line
    proc = _cli("identify-friction", str(tmp_path), "--model", "lugre", "--method", "ls")
    assert proc.returncode == 2 and "--method ls" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


# ---- real data ----------------------------------------------------------------------------------------------------

def test_emps_coulomb_viscous_against_published(shared_data, tmp_path, params):
    from conftest import require_shared
    from shell_manipulator_sim.identify.data import load_identification_data
    from shell_manipulator_sim.io.importer import import_to_bag

    source = require_shared(shared_data / "emps" / "DATA_EMPS.mat")
    bag = tmp_path / "emps"
    import_to_bag(source, ROOT / "msg_configs" / "imports" / "emps.yaml", bag)
    terms = load_rig_terms("emps")
    data = load_identification_data(bag, terms)
    result, _ = identify_data(data, terms, params, "coulomb_viscous", "melpso", runs=1, particles=30,
                              iterations=60)
    # Janot et al. 2019 (IDIM, least squares): Fc 20.4 N, Fv 203.5 N s/m, M 95.1 kg, offset -3.16 N
    assert result.parameters["F_c"] == pytest.approx(20.4, rel=0.1)
    assert result.parameters["k2"] == pytest.approx(203.5, rel=0.1)
    assert result.parameters["moving_mass"] == pytest.approx(95.1, rel=0.05)
    assert result.parameters["offset"] == pytest.approx(-3.16, abs=1.0)
    assert result.unidentifiable == []


def test_seal_friction_grows_with_pressure(shared_data, tmp_path, params):
    from conftest import require_shared
    from shell_manipulator_sim.identify.data import load_identification_data
    from shell_manipulator_sim.io.importer import import_to_bag

    terms = load_rig_terms("cylinder_seal")
    levels = {}
    for bar in (1, 7):
        source = require_shared(shared_data / "cylinder_seal_friction" / "friction" / f"Kidney_lc_{bar}bar.csv")
        bag = tmp_path / f"kidney_{bar}"
        import_to_bag(source, ROOT / "msg_configs" / "imports" / "cylinder_seal_friction.yaml", bag)
        data = load_identification_data(bag, terms)
        result, _ = identify_data(data, terms, params, "coulomb_viscous", "melpso", particles=20, iterations=40)
        speed = float(np.median(np.abs(data.v[data.match & (np.abs(data.v) > 5e-3)])))
        levels[bar] = result.parameters["F_c"] + result.parameters["k2"] * speed
        assert result.mean_abs_error_N < 0.3 * levels[bar]
    # README: friction grows with chamber pressure (Kidney_lc)
    assert levels[7] > 1.3 * levels[1]


def test_runs_are_a_picklable_map_over_seeds(params, conditioned):
    # a later issue maps the runs onto Dask: the task must survive pickling and give the same result
    import pickle

    from shell_manipulator_sim.identify.fit import RunTask, run_fit

    data, terms = conditioned
    problem = build_problem(data, terms, params, "coulomb_viscous")
    task = RunTask(problem, "melpso", seed=5, particles=10, iterations=5, polish=False)
    direct, remote = run_fit(task), run_fit(pickle.loads(pickle.dumps(task)))
    assert direct.parameters == remote.parameters and direct.convergence == remote.convergence
    assert pickle.loads(pickle.dumps(direct)).mean_abs_error_N == direct.mean_abs_error_N


# ---- inverse-dynamics least squares (--method ls) -----------------------------------------------------------------

def test_least_squares_standard_errors_match_the_spread_over_noise_seeds(params):
    # coulomb_viscous is linear in F_c, k2, m and F_0: one solve; its standard errors (sigma^2 (W^T W)^-1 with the
    # effective sample count) must describe the scatter of the estimates over independent noise realisations
    from shell_manipulator_sim.identify.data import condition

    p = replace_params(params, {"friction.model": "coulomb_viscous"})
    terms = terms_with(moving_mass={"value": 30.0, "identify": True, "lower": 0.0, "upper": 200.0},
                       offset={"value": 0.0, "identify": True, "lower": -100.0, "upper": 100.0})
    truth = {"F_c": 260.0, "k2": 1200.0, "moving_mass": 30.0, "offset": 15.0}
    estimates, errors = [], []
    for seed in range(8):
        rec = synthetic_record(fr.friction_vector(p), duration=6.0, mass=30.0, offset=15.0, seed=seed,
                               pressure_noise=2e4)
        result, _ = identify_data(condition(rec.signals, terms, "synthetic", "central"), terms, p,
                                  "coulomb_viscous", "ls")
        assert result.method == "ls" and result.free == list(truth) and result.unidentifiable == []
        estimates.append([result.parameters[n] for n in truth])
        errors.append([result.std_errors[n] for n in truth])
    estimates, errors = np.array(estimates), np.array(errors)
    spread, mean_error = estimates.std(axis=0, ddof=1), errors.mean(axis=0)
    assert np.all(spread / mean_error > 0.5) and np.all(spread / mean_error < 2.0), (spread, mean_error)
    for i, (name, value) in enumerate(truth.items()):      # unbiased: the mean within 4 standard errors of it
        assert abs(estimates[:, i].mean() - value) < 4 * mean_error[i] / math.sqrt(len(estimates)) + 1e-3 * value, name


def test_auto_method_is_least_squares_for_linear_models_only(params):
    from shell_manipulator_sim.errors import UserError
    from shell_manipulator_sim.identify.fit import resolve_method

    terms = load_rig_terms("shell_cylinder")
    assert resolve_method("auto", "coulomb_viscous", terms) == "ls"
    assert resolve_method("auto", "lugre", terms) == "melpso"
    assert resolve_method("auto", "stribeck", terms) == "melpso"
    fixed_shape = terms_with(fixed={"v_str": 0.01, "zeta": 1.0})
    assert resolve_method("auto", "stribeck", fixed_shape) == "ls"
    with pytest.raises(UserError, match="--method ls: .*lugre_film.*nonlinear"):
        resolve_method("ls", "lugre_film", terms)


def test_stribeck_with_fixed_shape_by_least_squares(params):
    p = replace_params(params, {"friction.model": "stribeck"})
    rec = synthetic_record(fr.friction_vector(p), duration=10.0, mass=30.0, offset=0.0, seed=3)
    terms = terms_with(moving_mass={"value": 30.0, "identify": False},
                       fixed={"v_str": p.friction.v_str, "zeta": p.friction.zeta})
    from shell_manipulator_sim.identify.data import condition

    result, _ = identify_data(condition(rec.signals, terms, "synthetic", "central"), terms, p, "stribeck", "ls")
    assert set(result.free) == {"F_s", "F_c", "k2"}
    for name in result.free:
        assert result.parameters[name] == pytest.approx(getattr(p.friction, name), rel=0.03), name


def test_a_parameter_at_its_bound_is_always_flagged(params):
    # the viscous coefficient capped below its true value 1200: the fit ends at the bound, which is flagged
    # (by least squares and by the search methods alike) although its standard error looks fine
    from shell_manipulator_sim.identify.data import condition

    p = replace_params(params, {"friction.model": "coulomb_viscous"})
    rec = synthetic_record(fr.friction_vector(p), duration=6.0, mass=30.0, seed=2)
    terms = terms_with(moving_mass={"value": 30.0, "identify": False}, bounds={"k2": [10.0, 800.0]})
    for method, differentiator in (("ls", "central"), ("melpso", "td")):
        result, _ = identify_data(condition(rec.signals, terms, "synthetic", differentiator), terms, p,
                                  "coulomb_viscous", method, particles=20, iterations=40)
        assert result.parameters["k2"] == pytest.approx(800.0, rel=1e-3), method
        assert "k2" in result.at_bounds and "k2" in result.unidentifiable, method
        assert "upper bound 800" in result.identifiability["k2"], method


def test_viscous_coefficient_flagged_below_the_speeds_where_it_acts(params):
    # issue 15: a LuGre fit on a record slower than 5.5 mm/s had k2 off by up to 20 % with a relative standard
    # error of 0.49, under the 0.5 threshold. The excitation judgement: at 5.5 mm/s the viscous force k2 v is
    # 1200 * 0.0055 = 6.6 N, 2.5 % of F_c = 260 N, so the record cannot tell k2
    from shell_manipulator_sim.identify.problem import build_problem
    from shell_manipulator_sim.identify.uncertainty import excitation_limits

    slow = [Segment("dwell", 0.3), Segment("sin2", 1.5, 0.0055, +1), Segment("sin2", 1.5, 0.0055, -1),
            Segment("sine", 2.0, 0.004), Segment("sin2", 1.0, 0.003, +1), Segment("sin2", 1.0, 0.003, -1)]
    p, rec, data, terms = _short_record(params, "lugre", 7.3, segments=slow, identify_mass=False)
    problem = build_problem(data, terms, p, "lugre")
    truth = {**{n: getattr(p.friction, n) for n in fr.FRICTION_PARAMETER_NAMES}, "offset": 15.0}
    limits = excitation_limits(problem, problem.to_unit(truth))
    assert "k2" in limits and "reaches only" in limits["k2"], limits
    # the full-speed profile (up to 0.2 m/s) is not flagged
    p, rec, data, terms = _short_record(params, "lugre", 10.0, identify_mass=False)
    problem = build_problem(data, terms, p, "lugre")
    assert "k2" not in excitation_limits(problem, problem.to_unit(truth))


def test_emps_least_squares_within_two_percent_of_published(shared_data, tmp_path, params):
    # the EMPS reference method (Janot, Gautier & Brunot 2019, IDIM-LS): Butterworth on position and force,
    # central differences, regressors [a, v, sign v, 1]; published M = 95.11 kg, Fv = 203.5 N s/m,
    # Fc = 20.39 N, offset -3.16 N. Measured here: 95.11 kg, 204.8 N s/m, 20.26 N, -3.19 N
    from conftest import require_shared
    from shell_manipulator_sim.identify.fit import identify_friction
    from shell_manipulator_sim.io.importer import import_to_bag

    source = require_shared(shared_data / "emps" / "DATA_EMPS.mat")
    bag = tmp_path / "emps"
    import_to_bag(source, ROOT / "msg_configs" / "imports" / "emps.yaml", bag)
    result = identify_friction(bag, "emps", params=params)       # default model and method: coulomb_viscous, ls
    assert result.model == "coulomb_viscous" and result.method == "ls"
    assert result.parameters["F_c"] == pytest.approx(20.39, rel=0.02)
    assert result.parameters["k2"] == pytest.approx(203.5, rel=0.02)
    assert result.parameters["moving_mass"] == pytest.approx(95.11, rel=0.02)
    assert result.parameters["offset"] == pytest.approx(-3.16, abs=0.2)
    assert result.unidentifiable == []
    # every published value within 3 of the reported standard errors
    for name, value in (("F_c", 20.39), ("k2", 203.5), ("moving_mass", 95.11)):
        assert abs(result.parameters[name] - value) < 3 * result.std_errors[name], name
    # the RMSE (2.36 N) is many times its noise floor (0.13 N): structure is left (the description names an
    # asymmetric Coulomb level and flexibility)
    assert result.noise["conditioned"]["ratio"] > 2.0


def test_noise_floor_of_an_identification(tmp_path, params):
    # an exact model with white pressure noise of 20 kPa: each channel's noise is read back from the record, and
    # the fit's RMSE on its compared points (the slow ones, where the sign of v is unsure, left out) sits at the
    # replayed floor (one noise draw: a few per cent either way)
    from shell_manipulator_sim.identify.fit import identify_friction

    p = replace_params(params, {"friction.model": "coulomb_viscous"})
    rec = synthetic_record(fr.friction_vector(p), duration=6.0, mass=60.0, seed=2, pressure_noise=2e4)
    write_record_bag(tmp_path / "bag", rec)
    result = identify_friction(tmp_path / "bag", "shell_cylinder", "coulomb_viscous", params=p)
    noise = result.noise
    assert noise["channels"]["pressure_rodless"] == pytest.approx(2e4, rel=0.05)
    assert noise["channels"]["piston_position"] == pytest.approx(1e-6, rel=0.1)
    c, raw = noise["conditioned"], noise["raw"]
    assert c["rmse"] == pytest.approx(result.rmse_N, rel=1e-6)
    assert 0.85 <= c["ratio"] < 1.2 and 0.85 <= raw["ratio"] < 1.2
    # the unfiltered balance: the pressure noise in full, A_A and A_B x 20 kPa at least
    assert raw["floor"] > 2e4 * math.hypot(1.963e-3, 1.348e-3)
    assert raw["floor"] > c["floor"] and raw["above_band"] > 0
