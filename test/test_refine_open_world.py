"""refine beyond its catalogue: the noise floor, the search surviving parameter sets the model rejects, and (below)
the new candidate sources and verdicts. The big table of causes lives in the benchmark refine_open_world."""
from __future__ import annotations

import math

import numpy as np
import pytest

from shell_manipulator_sim.compare.noise_floor import NoiseFloor, band_limited_floor, combined, replay_floor, \
    white_noise_std
from shell_manipulator_sim.errors import ConfigError
from shell_manipulator_sim.params import load_params
from shell_manipulator_sim.refine import SessionSignals
from shell_manipulator_sim.rig.sessions import emulate_session

SIGNAL = "cylinder_friction"


# ---- the noise floor ------------------------------------------------------------------------------------------
def test_white_noise_std_of_a_smooth_signal_with_noise():
    rng = np.random.default_rng(0)
    t = np.arange(20000) / 1000.0
    smooth = 5.0 * np.sin(2 * np.pi * 0.3 * t) + 0.2 * t ** 2          # signal far larger than the noise
    for std in (1e-3, 0.1):
        assert white_noise_std(smooth + rng.normal(0.0, std, t.size)) == pytest.approx(std, rel=0.03)
    # a few steps in the signal (transients) do not count as noise: the largest differences are trimmed
    stepped = smooth + np.where(t > 10.0, 3.0, 0.0) + rng.normal(0.0, 0.01, t.size)
    assert white_noise_std(stepped) == pytest.approx(0.01, rel=0.05)
    assert white_noise_std(np.full(100, 2.0)) == 0.0
    assert math.isnan(white_noise_std([1.0, 2.0]))


def test_band_limited_floor_is_the_noise_not_the_signal():
    rng = np.random.default_rng(1)
    t = np.arange(30000) / 1000.0
    raw = 40.0 * np.sin(2 * np.pi * 0.5 * t) + rng.normal(0.0, 2.0, t.size)
    assert band_limited_floor(raw, 1000.0, 20.0) == pytest.approx(2.0, rel=0.03)
    with pytest.raises(ValueError, match="cutoff"):
        band_limited_floor(raw, 1000.0, 600.0)


def test_replay_floor_through_a_filter_and_a_difference():
    """White noise through a pipeline: a moving average of n samples divides the std by sqrt(n) and correlates it
    (n_eff / n about 1 / n); a difference of two independent channels adds the variances."""
    from scipy.ndimage import uniform_filter1d

    rng = np.random.default_rng(2)
    t = np.arange(40000) / 1000.0
    raw = {"a": np.sin(t) + rng.normal(0.0, 1.0, t.size), "b": np.cos(t) + rng.normal(0.0, 2.0, t.size)}
    stds = {k: white_noise_std(v) for k, v in raw.items()}
    floor, sample = replay_floor(lambda s: uniform_filter1d(s["a"], 9), raw, stds, seed=3)
    assert floor.method == "replay" and sample.size == t.size
    assert floor.rms == pytest.approx(1.0 / 3.0, rel=0.05)
    assert floor.effective_fraction == pytest.approx(1.0 / 9.0, rel=0.35)
    diff, _ = replay_floor(lambda s: s["a"] - s["b"], raw, stds, seed=4)
    assert diff.rms == pytest.approx(math.sqrt(5.0), rel=0.03) and diff.effective_fraction > 0.8
    both = combined([floor, NoiseFloor(0.5, "given")])
    assert both.rms == pytest.approx(math.hypot(floor.rms, 0.5))
    assert NoiseFloor(2.0, "given").ratio(6.0) == 3.0


# ---- the search and model-rejected parameter sets ---------------------------------------------------------------
def test_search_survives_parameter_combinations_the_model_rejects():
    """With --calibrate the film parameters K_f and v_b are fitted together; the rig file rejects
    K_f v_b^(2/3) >= 1 (ConfigError). Every search step must take that as a bad point, not stop the run."""
    from shell_manipulator_sim.refine.core import build_session_model
    from shell_manipulator_sim.refine.effects import candidate
    from shell_manipulator_sim.refine.search import CandidateFitter, Scorer, State, evaluate, joint_fit
    from shell_manipulator_sim.refine.session import FIT

    sessions = [SessionSignals(name, emulate_session("friction_id", {}, seed=seed, duration=8.0).signals)
                for name, seed in (("fit", 1), ("holdout", 2))]
    sm = build_session_model(sessions[:1], sessions[1:], load_params(), calibrate=True)
    start = dict(sm.calibration_start)
    dims = {d.key: d for d in sm.calibration_dimensions}
    rejected = dict(start, K_f=dims["K_f"].upper, v_b=dims["v_b"].upper)
    # the friction session keeps K_f v_b^(2/3) < 1 itself (issue 15: calibration valid with every model) ...
    records = sm.predict((), rejected, FIT)
    assert all(np.all(np.isfinite(r.predicted[sm.signals[0]])) for r in records)
    # ... so a model that rejects the combination stands in for one that cannot run it (a diverging simulation)
    plain_predict = sm.predict

    def rejecting(effects, calibration, part):
        if calibration.get("K_f", 0.0) * calibration.get("v_b", 0.0) ** (2.0 / 3.0) >= 1.0:
            raise ConfigError("<test>", "friction.K_f", "K_f * v_b^exponent must be < 1")
        return plain_predict(effects, calibration, part)

    sm.predict = rejecting
    with pytest.raises(ConfigError, match="K_f"):
        sm.predict((), rejected, FIT)
    state = State((), start, evaluate(sm, (), start))
    scorer = Scorer(state.evaluation)
    fitter = CandidateFitter(sm, state, scorer, {})
    cand = candidate("friction_drift")
    u_bad = np.array([cand.dimensions[0].to_unit(0.0)] + [d.to_unit(rejected[d.key])
                                                          for d in sm.calibration_dimensions])
    assert fitter._cost(cand, u_bad) == math.inf
    vec = fitter._vector(cand, u_bad)
    assert np.all(np.isfinite(vec)) and float(vec @ vec) > 100.0 * fitter.base_cost
    # a local fit from a rejected start: no exception, and no "improvement" that is a rejected point
    u, cost = fitter._refine_joint(cand, u_bad, math.inf, True)
    assert math.isfinite(cost) or np.array_equal(u, u_bad)
    effect = cand.effect([0.0])
    result = joint_fit(sm, state, scorer, [(cand, effect)], rejected, 1)
    assert result is None or math.isfinite(result.delta_bic)


# ---- the friction session's fast path is the rig file's physics -----------------------------------------------
def test_friction_vectors_are_the_rig_files():
    """The friction session writes effects into the friction vector directly (no rig-file rebuild per
    evaluation); it must give the vector the rig file with the same effects gives."""
    from shell_manipulator_sim.model import friction as fr
    from shell_manipulator_sim.model.extensions import extension_parameter
    from shell_manipulator_sim.refine.core import build_session_model
    from shell_manipulator_sim.refine.effects import PARAMETER, STRUCTURE, Effect, extended_params

    session = SessionSignals("a", emulate_session("friction_id", {}, seed=1, duration=6.0).signals)
    sm = build_session_model([session], [], load_params())
    effects = [Effect("direction_asymmetric_friction", (("negative_scale", 1.3),)),
               Effect("constant_force_offset", (("force", 80.0),)), Effect("friction_drift", (("rate", 0.01),)),
               Effect("friction.k2", (("friction.k2", 1500.0),), source=PARAMETER),
               Effect("friction.film_form=B", (), source=STRUCTURE, settings=(("friction.film_form", "B"),)),
               Effect("friction.model=lugre", (("friction.F_s", 400.0),), source=STRUCTURE,
                      settings=(("friction.model", "lugre"),))]
    fp, offset = sm._vectors(effects, {"F_c": 250.0})
    params = extended_params(sm.params, effects, {"friction.F_c": 250.0})
    expected = fr.friction_vector(params)
    expected[fr.ENABLED] = 1.0
    np.testing.assert_array_equal(fp, expected)
    assert offset == extension_parameter(params, "constant_force_offset", "force") == 80.0
    # the rig file's cross-check of the film values holds on the fast path too
    with pytest.raises(ConfigError, match="K_f"):
        sm._vectors([Effect("friction.K_f", (("friction.K_f", 19.0),), source=PARAMETER)], {})


# ---- adequacy: the verdict ---------------------------------------------------------------------------------------
def _records(residual_parts, t_step=1e-3):
    from shell_manipulator_sim.refine.session import Record

    out = []
    for i, r in enumerate(residual_parts):
        t = np.arange(r.size) * t_step
        out.append(Record(f"s{i}", t, {"f": np.asarray(r, float)}, {"f": np.zeros(r.size)}))
    return out


def test_verdict_tells_noise_from_structure():
    from shell_manipulator_sim.refine.adequacy import assess, verdict

    rng = np.random.default_rng(5)
    n = 20000
    t = np.arange(n) * 1e-3
    v = np.sin(2 * np.pi * 0.5 * t)
    floor = NoiseFloor(1.0, "given", 1.0, {}, n)
    variables = [{"velocity": v, "elapsed_time": t}]
    noise = assess(_records([rng.normal(0.0, 1.0, n)]), variables, ("f",), {"f": floor})
    big = assess(_records([75.0 * np.sqrt(2.0) * v + rng.normal(0.0, 1.0, n)]), variables, ("f",), {"f": floor})
    small = assess(_records([1.0 * v + rng.normal(0.0, 1.0, n)]), variables, ("f",), {"f": floor})
    assert noise["f"]["ratio"] == pytest.approx(1.0, abs=0.03) and noise["f"]["ljung_box_p"] > 1e-3
    assert verdict(noise, selected=False)["verdict"] == "explained"
    v_big = verdict(big, selected=False)
    assert v_big["verdict"] == "unexplained" and v_big["best_correlate"] == "velocity"
    assert "75" in v_big["text"] and "100 %" in v_big["text"]
    # 1.2x the floor, but all of the excess in one correlate: not noise (a precise floor sees it)
    v_small = verdict(small, selected=True)
    assert v_small["verdict"] == "partly explained" and small["f"]["best_rho"] > 0.5
    assert verdict(noise, False)["text"] != v_big["text"]


def test_verdict_allows_for_an_uncertain_floor():
    """A floor from few effective noise samples (a replay's drift) is itself uncertain: a residual 1.2x such a
    floor is consistent with it; 3x is not."""
    from shell_manipulator_sim.refine.adequacy import assess, verdict

    rng = np.random.default_rng(6)
    n = 4000
    drift = np.cumsum(rng.normal(0.0, 1.0, n))
    drift /= np.sqrt(np.mean(drift ** 2))
    vague = NoiseFloor(1.0, "replay", 0.003, {}, 4 * n)       # ~48 effective samples
    for scale, expected in ((1.2, "explained"), (3.0, "unexplained")):
        a = assess(_records([scale * drift]), [{}], ("f",), {"f": vague})
        assert verdict(a, selected=False)["verdict"] == expected, (scale, a["f"]["excess_significance"])


def test_binned_means_do_not_bridge_an_empty_range():
    from shell_manipulator_sim.refine.diagnostics import binned_curve

    rng = np.random.default_rng(7)
    v = np.r_[rng.uniform(-0.2, -0.02, 5000), rng.uniform(0.02, 0.2, 5000)]     # nothing in |v| < 0.02
    cx, cy = binned_curve(np.sign(v) * 10.0, v)
    breaks = np.nonzero(np.isnan(cx))[0]
    assert breaks.size == 1 and np.isnan(cy[breaks[0]])
    assert cx[breaks[0] - 1] < 0.0 < cx[breaks[0] + 1]
    assert np.all(np.isfinite(binned_curve(v, rng.uniform(0, 1, v.size))[0]))


# ---- plausibility --------------------------------------------------------------------------------------------
def _fit(cand, values, relative_holdout=0.5, delta_bic=-100.0):
    from shell_manipulator_sim.refine.search import CandidateFit

    return CandidateFit(cand, cand.effect(values), {}, object(), delta_bic, -50.0, relative_holdout,
                        relative_holdout, 1)


def test_implausible_sizes_and_bounds_are_flagged():
    from shell_manipulator_sim.refine.effects import candidate
    from shell_manipulator_sim.refine.plausibility import choose, size_flags
    from shell_manipulator_sim.refine.sources.parameters import parameter_candidate, spec_for

    gain = _fit(candidate("sensor_scale", "piston_position"), [0.771])
    flags, implausible = size_flags(gain)
    assert implausible and "-23 %" in flags[0] and "plausible within [0.9, 1.1]" in flags[0]
    assert not size_flags(_fit(candidate("sensor_scale", "piston_position"), [1.03]))[1]
    k2 = spec_for("friction.k2", 1200.0, "N*s/m", "viscous coefficient", "viscous friction")
    at_bound = _fit(parameter_candidate([k2], [k2.upper], []), [k2.upper])
    flags, implausible = size_flags(at_bound)
    assert implausible and any("upper search bound" in f for f in flags)
    # the implausible winner gives way to a plausible candidate with 90 % of its held-out gain ...
    gain.flags, gain.implausible = size_flags(gain)
    plausible = _fit(parameter_candidate([k2], [1560.0], []), [1560.0], relative_holdout=0.54)
    chosen, lines = choose([gain, plausible])
    assert chosen is plausible and "implausible" in lines[0]
    # ... not to one far behind
    behind = _fit(parameter_candidate([k2], [1300.0], []), [1300.0], relative_holdout=0.9)
    chosen, lines = choose([gain, behind])
    assert chosen is gain and "flagged" in lines[0]


# ---- a cause beyond the catalogue, end to end (friction session) ------------------------------------------------
@pytest.fixture(scope="module")
def viscous_run():
    """The rig's viscous coefficient is 1.3x the model's (1560 vs 1200 N s/m): not a catalogue effect; today's
    catalogue named a 23 % laser gain for it."""
    from shell_manipulator_sim.params import replace_params
    from shell_manipulator_sim.refine import refine_sessions

    truth = replace_params(load_params(), {"friction.k2": 1560.0})
    sessions = [SessionSignals(name, emulate_session("friction_id", {}, seed=seed, params=truth,
                                                     duration=20.0).signals) for name, seed in (("fit", 31), ("holdout", 32))]
    return refine_sessions(sessions[:1], sessions[1:], load_params(), max_effects=2)


def test_parameter_source_names_the_viscous_coefficient(viscous_run):
    import json

    r = viscous_run.result
    assert r.selected == ["friction.k2"]
    (effect,) = r.selected_effects
    assert effect["params"]["friction.k2"] == pytest.approx(1560.0, rel=0.02) and effect["units"]["friction.k2"] == "N*s/m"
    assert effect["source"] == "parameters"
    # before: far above the floor and structured; after: at the floor
    assert r.verdict_before["verdict"] == "unexplained" and r.verdict_before["best_correlate"] == "velocity"
    assert r.verdict_after["verdict"] == "explained"
    floor = r.noise_floor["holdout"][SIGNAL]["rms"]
    assert 1.5 < floor < 4.0        # the force balance's noise: a few newtons
    assert r.holdout_error_before[SIGNAL]["rmse"] > 8.0 * floor
    assert r.holdout_error_after[SIGNAL]["rmse"] < 1.15 * floor
    # the residual model names the same cause in one term: ~360 x velocity
    residual = next(s for s in r.sources if s["source"] == "residual_model")["report"]
    v_term = next(t for t in residual["terms"] if t["term"] == "v")
    assert v_term["coefficient"] == pytest.approx(360.0, rel=0.15) and v_term["parameter"] == "friction.k2"
    # the stand-in of the catalogue is still fitted, but flagged
    gain = next(c for c in r.candidates if c["label"] == "sensor_scale@piston_position")
    assert gain["implausible"] and gain["params"]["scale"] < 0.85
    # what the data cannot see is said: the film's dwell time constant acts in the rests, which are not compared
    params = next(s for s in r.sources if s["source"] == "parameters")
    rows = {row["key"]: row for row in params["report"]["rows"]}
    assert not rows["friction.tau_h0"]["visible"] and rows["friction.tau_h0"]["effect_at_plausible"][SIGNAL] < 0.01
    assert rows["friction.k2"]["visible"] and rows["friction.k2"]["explained"] > 0.95
    assert any(n.startswith("not observable in these data") and "friction.tau_h0" in n for n in params["notes"])
    # with k2 the model is explained: the search stops there (--max-effects 2 is a cap), and says so
    assert len(r.rounds) == 1 and r.rounds[0]["stopped"].startswith("stopped: with friction.k2 the model is explained")
    assert r.rounds[0]["stopped"] in r.selection_notes
    json.dumps(r.to_json())


def test_report_figures_show_every_session(viscous_run, tmp_path):
    from PIL import Image

    from shell_manipulator_sim.refine.plots import write_figures

    files = {p.name: p for p in write_figures(viscous_run, tmp_path)}
    assert set(files) == {f"residual_{SIGNAL}.png", f"timeseries_{SIGNAL}.png"}
    # one column per session (fit, held out): twice as wide as one
    width, height = Image.open(files[f"timeseries_{SIGNAL}.png"]).size
    assert width > 1.3 * height


def test_verbose_report_lists_every_candidate_and_round(viscous_run):
    from shell_manipulator_sim.commands.refine import report_text

    r = viscous_run.result
    text = report_text(r, verbose=True)
    for rnd in r.rounds:
        assert f"round {rnd['round']} (on top of" in text
        for c in rnd["candidates"]:
            assert c["label"] in text
    assert "more candidates" not in text and "score = delta_bic + holdout_log_ratio" in text
    assert f"friction.k2={r.selected_effects[0]['params']['friction.k2']:.4g} N*s/m" in text
    assert "N*s/m" in text and "noise floor" in text and "held-out session" in text
    short = report_text(r)
    assert "more candidates, all of them with --verbose" in short


# ---- independence of the fit session's excitation ---------------------------------------------------------------
def test_a_stand_in_tied_to_elapsed_time_fails_on_another_profile():
    """The Coulomb level is 1.2x the model's. Within the catalogue a friction drift (friction growing with elapsed
    time) stands in for it on sessions of the fit profile; a held-out session that starts with a 30 s dwell
    (emulate --variant friction_dwell) shows it wins only on that profile: flagged, not selected."""
    from shell_manipulator_sim.params import replace_params
    from shell_manipulator_sim.refine import refine_sessions
    from shell_manipulator_sim.rig.config import load_emulation_config

    truth = replace_params(load_params(), {"friction.F_c": 312.0})
    fit, same = (SessionSignals(n, emulate_session("friction_id", {}, seed=s, params=truth, duration=20.0).signals)
                 for n, s in (("fit", 31), ("holdout", 32)))
    dwell = SessionSignals("holdout_dwell", emulate_session(
        "friction_id", {}, seed=33, params=truth, duration=50.0,
        config=load_emulation_config(variant="friction_dwell")).signals)
    r = refine_sessions([fit], [same, dwell], load_params(), open_world=False).result
    assert r.holdout_sessions["holdout_dwell"]["profile"] == "other"
    assert r.holdout_sessions["holdout"]["profile"] == "same"
    drift = next(c for c in r.candidates if c["label"] == "friction_drift")
    # the drift halves the error on the fit profile's session and nearly doubles it after the dwell
    per_session = drift["rmse_by_holdout_session"]
    assert per_session["holdout"][SIGNAL] < 0.6 * r.holdout_sessions["holdout"]["rmse_before"][SIGNAL]
    assert per_session["holdout_dwell"][SIGNAL] > 1.5 * r.holdout_sessions["holdout_dwell"]["rmse_before"][SIGNAL]
    assert not drift["passes"] and "friction_drift" not in r.selected


def test_a_candidate_that_wins_only_on_the_fit_profile_is_marked():
    """The check itself: a candidate passing on the pooled held-out data (two sessions of the fit profile)
    that does not improve the session of another profile is marked and not eligible."""
    from types import SimpleNamespace

    from shell_manipulator_sim.refine.effects import candidate
    from shell_manipulator_sim.refine.plausibility import annotate, choose
    from shell_manipulator_sim.refine.search import CandidateFit, Evaluation

    def evaluation(scales):
        recs = _records([np.full(100, scales[name]) for name in ("fit", "same_a", "same_b", "other")])
        for rec, name in zip(recs, ("fit", "same_a", "same_b", "other")):
            rec.name = name
        return Evaluation((), {}, recs[:1], recs[1:], ("f",))

    model = SimpleNamespace(fit_names=["fit"], holdout_names=["same_a", "same_b", "other"], signals=("f",),
                            excitation=lambda: {"fit": {"duration_s": 20.0}, "same_a": {"duration_s": 20.0},
                                                "same_b": {"duration_s": 20.1}, "other": {"duration_s": 50.0}})
    base = SimpleNamespace(evaluation=evaluation({"fit": 1.0, "same_a": 1.0, "same_b": 1.0, "other": 1.0}))
    cand = candidate("friction_drift")

    def fit(other):
        return CandidateFit(cand, cand.effect([0.01]), {}, evaluation({"fit": 0.5, "same_a": 0.5, "same_b": 0.5,
                                                                       "other": other}), -50.0, -30.0, 0.5, 0.7, 1)

    only, general = fit(1.05), fit(0.6)
    annotate([only, general], model, base, None)
    assert only.passes() and only.profile_only and not only.eligible()
    assert any("another profile (other)" in f for f in only.flags)
    assert not general.profile_only and general.eligible()
    assert choose([only])[0] is None and "wins only on the fit sessions' excitation" in choose([only])[1][0]


def test_profile_variants_of_the_emulation_config(tmp_path, capsys):
    from shell_manipulator_sim import cli
    from shell_manipulator_sim.rig.config import emulation_variants, load_emulation_config

    variants = emulation_variants()
    assert {"friction_dwell", "friction_speeds", "luffing_short_swing", "luffing_slow_swing"} <= set(variants)
    base, short = load_emulation_config(), load_emulation_config(variant="luffing_short_swing")
    assert short.sessions.luffing_load.swing_angle == pytest.approx(math.radians(35.0))
    assert short.sessions.luffing_load.swing_duration == 1.0 and base.sessions.luffing_load.swing_duration == 1.2
    # an --emulation-set comes after the variant
    both = load_emulation_config(None, ["sessions.friction_id.profile.initial_dwell=5.0"], "friction_dwell")
    assert both.sessions.friction_id.profile.initial_dwell == 5.0
    with pytest.raises(ConfigError, match="unknown profile variant"):
        load_emulation_config(variant="no_such_variant")
    code = cli.main(["emulate", "--session", "friction_id", "--variant", "no_such_variant", "--out",
                     str(tmp_path / "bag")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "no_such_variant" in err


# ---- blind spots of a luffing replay ---------------------------------------------------------------------------
@pytest.mark.parametrize("drive", ["pressure", "valve"])
def test_hydraulic_parameters_are_blind_under_pressure_drive(drive):
    """A pressure-driven replay bypasses the chambers: the bulk modulus and the leakage move no compared signal
    (exactly: the recorded pressures are the model's), and the report says to use --drive valve; valve-driven,
    both are seen. (Three parameters of the screen, on a 0.6 s swing, to keep it short.)"""
    from shell_manipulator_sim.params import replace_params
    from shell_manipulator_sim.refine.core import build_session_model
    from shell_manipulator_sim.refine.search import SearchContext, State, evaluate
    from shell_manipulator_sim.refine.sources import parameters
    from shell_manipulator_sim.rig.config import load_emulation_config
    from shell_manipulator_sim.rig.profiles import luffing_overrides

    params = replace_params(load_params(), luffing_overrides(load_emulation_config().sessions.luffing_noload))
    sessions = [SessionSignals(n, emulate_session("luffing_noload", {}, seed=s, duration=0.8).signals)
                for n, s in (("fit", 41), ("holdout", 42))]
    sm = build_session_model(sessions[:1], sessions[1:], params, drive=drive)
    keys = {"hydraulics.bulk_modulus", "hydraulics.leakage_coefficient", "structure.ramming_mass.mass"}
    specs = [p for p in sm.parameter_space() if p.key in keys]
    assert {p.key for p in specs} == keys and next(p for p in specs if p.key == "hydraulics.bulk_modulus").log
    sm.parameter_space = lambda: specs
    state = State((), {}, evaluate(sm, (), {}))
    proposal = parameters.propose(sm, state, SearchContext(sm.noise_floors()))
    families = {f["family"]: f for f in proposal.report["families"]}
    assert families["masses and inertias"]["observable"]
    chambers = families["hydraulic chambers"]
    rows = {r["key"]: r for r in proposal.report["rows"]}
    if drive == "pressure":
        assert not chambers["observable"] and chambers["best_effect"] == 0.0
        assert "use --drive valve" in chambers["hint"]
        assert any("blind spot: hydraulic chambers" in n and "--drive valve" in n for n in proposal.notes)
    else:
        assert chambers["observable"]
        assert max(rows["hydraulics.bulk_modulus"]["effect_at_plausible"].values()) > 1.0


# ---- the sources' building blocks ---------------------------------------------------------------------------------
def test_parameter_specs_scale_as_the_physics_does():
    from shell_manipulator_sim.refine.luffing_session import luffing_family
    from shell_manipulator_sim.refine.sources.parameters import rig_file_specs, spec_for

    params = load_params()
    keys = ["hydraulics.bulk_modulus", "structure.ramming_mass.mass", "hydraulics.support_position",
            "joints.radial_clearance", "joints.restitution"]
    specs = {s.key: s for s in rig_file_specs(params, keys, {}, luffing_family)}
    assert set(specs) == {"hydraulics.bulk_modulus", "structure.ramming_mass.mass", "hydraulics.support_position[0]",
                          "hydraulics.support_position[1]", "joints.radial_clearance", "joints.restitution"}
    b_e = specs["hydraulics.bulk_modulus"]
    assert b_e.log and b_e.unit == "Pa" and b_e.family == "hydraulic chambers"
    assert (b_e.lower, b_e.upper) == pytest.approx((7.0e7, 7.0e9)) and b_e.coordinate(3.5e8) == pytest.approx(-math.log(2))
    y = specs["hydraulics.support_position[1]"]
    assert not y.log and y.value == -0.74 and y.probe == pytest.approx(-0.739) and y.family == "geometry"
    assert y.plausible == pytest.approx((-0.75, -0.73))
    c = specs["joints.radial_clearance"]
    assert c.log and c.lower == pytest.approx(2.5e-6) and c.upper == pytest.approx(2.5e-4)
    e = specs["joints.restitution"]
    assert e.upper <= 1.0 and e.lower > 0.0        # the rig file's own range (0, 1]
    mass = specs["structure.ramming_mass.mass"]
    # a mass is plausible within +-30 % of the rig file's (the calibrated default ramming mass: 160 kg)
    m = params.structure.ramming_mass.mass
    assert mass.plausible == pytest.approx((0.7 * m, 1.3 * m)) and mass.family == "masses and inertias"
    # a zero-valued term varies only with a scale; none given: not varied
    assert spec_for("rig_terms.position_stiffness", 0.0, "N/m", "k_x", "force balance") is None
    k_x = spec_for("rig_terms.position_stiffness", 0.0, "N/m", "k_x", "force balance", scale=1000.0)
    assert (k_x.lower, k_x.upper, k_x.probe) == (-1000.0, 1000.0, 20.0)


def test_residual_model_names_a_mass_error_in_one_term_and_unnamed_structure_as_such():
    from shell_manipulator_sim.refine.sources.residual_model import Term, fit_terms

    rng = np.random.default_rng(8)
    t = np.arange(30000) * 1e-3
    v = 0.1 * np.sin(2 * np.pi * 0.5 * t) + 0.05 * np.sin(2 * np.pi * 1.3 * t)
    a = np.gradient(v, t)
    x = np.cumsum(v) * 1e-3
    columns = {"1": np.ones_like(t), "a": a, "v": v, "sign(v)": np.sign(v), "x": x, "|v| v": np.abs(v) * v,
               "x^2": x * x}
    noise = rng.normal(0.0, 2.0, t.size)
    chosen, coef, share = fit_terms(columns, 6.31 * a + noise, thin=1, floor=2.0)
    assert chosen == ["a"] and coef[0] == pytest.approx(6.31, rel=0.05) and share > 0.5
    chosen, coef, share = fit_terms(columns, 3000.0 * np.abs(v) * v + noise, thin=1, floor=2.0)
    assert chosen == ["|v| v"]
    unnamed = Term("|v| v", "velocity squared", "N*s^2/m^2")
    assert "structure without a named effect" in unnamed.describe(coef[0])
    mass = Term("a", "acceleration", "kg", "moving mass error", "rig_terms.moving_mass", "moving mass {v:+.4g} kg")
    assert mass.describe(6.31) == "+6.31 kg x a: moving mass error, moving mass +6.31 kg"
    # noise alone: nothing
    assert fit_terms(columns, noise, thin=1, floor=2.0)[0] == []


def test_structure_source_upgrades_a_too_simple_friction_law():
    """The rig's friction is the rig file's LuGre-film law; the current model a calibrated Coulomb + viscous
    one. The structure source's richer laws (their extra parameters fitted) explain it; today's catalogue
    named sensor delays and gains."""
    from shell_manipulator_sim.refine import refine_sessions

    sessions = [SessionSignals(n, emulate_session("friction_id", {}, seed=s, duration=20.0).signals)
                for n, s in (("fit", 31), ("holdout", 32))]
    r = refine_sessions(sessions[:1], sessions[1:], load_params(), model="coulomb_viscous", calibrate=True).result
    assert len(r.selected) == 1 and r.selected[0].startswith("friction.model=")
    (effect,) = r.selected_effects
    assert effect["source"] == "structure" and effect["settings"]["friction.model"] in ("stribeck", "lugre", "lugre_film")
    floor = r.noise_floor["holdout"][SIGNAL]["rms"]
    assert r.holdout_error_before[SIGNAL]["rmse"] > 5.0 * floor
    assert r.holdout_error_after[SIGNAL]["rmse"] < 2.0 * floor
    structure = next(s for s in r.sources if s["source"] == "structure")
    # the law ladder above Coulomb + viscous, and GMS hysteresis (presliding) on a law without bristles
    assert structure["report"]["options"] == ["friction.model=stribeck", "friction.model=lugre",
                                              "friction.model=lugre_film", "friction.hysteresis=gms"]


def test_quantised_readings_keep_their_rounding_error():
    from shell_manipulator_sim.compare.noise_floor import quantisation_step, sensor_noise_std

    step = 2 * math.pi / 2 ** 17                       # a 17-bit absolute encoder
    t = np.linspace(0.0, 2.0, 4001)
    angle = -math.pi + 0.96 * np.clip(t - 0.2, 0.0, 1.2) / 1.2
    reading = np.round(angle / step) * step
    assert quantisation_step(reading) == pytest.approx(step)
    # the reading error of a noiseless encoder is its rounding: step / sqrt(12), also while it rests
    error = float(np.sqrt(np.mean((reading - angle) ** 2)))
    assert sensor_noise_std(reading) == pytest.approx(error, rel=0.25)
    assert quantisation_step(np.random.default_rng(0).normal(size=100)) == 0.0


def test_a_selected_parameter_is_written_as_the_value_itself(viscous_run, tmp_path):
    from shell_manipulator_sim.refine import write_extended_params

    path = write_extended_params(tmp_path / "refined.yaml", viscous_run)
    params = load_params(path)
    assert params.friction.k2 == pytest.approx(viscous_run.result.selected_effects[0]["params"]["friction.k2"])
    assert params.extensions == {} and params.friction.F_c == load_params().friction.F_c
    text = path.read_text()
    assert "# selected: friction.k2 friction.k2=15" in text and "N*s/m" in text and "# verdict after: explained" in text
