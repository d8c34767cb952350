"""Model-form effects (issue 21): sensor lag and long delays, a friction periodic along the stroke, the stop at the
noise floor, and candidates that are one term on these data. Sessions from the benchmark's own seal generator
(benchmarks/seal_sessions.py: a plain numpy LuGre seal, outside the model's code) with a known effect."""
from __future__ import annotations

import math

import numpy as np
import pytest

from shell_manipulator_sim.benchmarks.seal_sessions import RIPPLE_PERIOD, Seal, seal_session
from shell_manipulator_sim.params import load_params
from shell_manipulator_sim.refine import refine_sessions

LAW_KEYS = ("friction.model", "friction.film_form", "friction.zeta_reading", "effects.film_dynamics",
            "friction.hysteresis")
DURATION = 40.0         # s per session, as the benchmark's seal cases


def _run(effect: str, magnitude: float, levels=(3.0,), max_effects: int = 3, seal: Seal | None = None, **options):
    fit = [seal_session(f"fit_{p:g}", p, 100 + i, effect, magnitude, DURATION, seal) for i, p in enumerate(levels)]
    hold = [seal_session(f"hold_{p:g}", p, 200 + i, effect, magnitude, DURATION, seal) for i, p in enumerate(levels)]
    hold += [seal_session(f"slow_{p:g}", p, 300 + i, effect, magnitude, DURATION, seal, speed_factor=0.6)
             for i, p in enumerate(levels)]
    return refine_sessions(fit, hold, load_params(), rig_terms="cylinder_seal", max_effects=max_effects, **options)


def _beyond_law(run):
    """The selected effects that are not a friction-law upgrade."""
    return [e for e in run.final.effects
            if not (e.source == "structure" and any(k in LAW_KEYS for k, _ in e.settings))]


# ---- the transforms and the model term, against their analytic forms --------------------------------------------
def test_first_order_lag_of_a_ramp_lags_by_its_time_constant_and_inverts():
    from shell_manipulator_sim.measure.transforms import MeasurementEffect, to_measured, to_true

    t = np.arange(0.0, 5.0, 1e-3)
    ramp = 2.0 * t
    lagged = to_measured(t, ramp, MeasurementEffect(lag=0.1))
    steady = t > 1.0                     # ten time constants: the transient exp(-t / tau) is gone
    assert np.max(np.abs(lagged[steady] - 2.0 * (t[steady] - 0.1))) < 1e-3
    # a sine: gain 1 / sqrt(1 + (w tau)^2)
    w = 2.0 * np.pi * 2.0
    sine = to_measured(t, np.sin(w * t), MeasurementEffect(lag=0.05))
    assert np.ptp(sine[t > 1.0]) / 2.0 == pytest.approx(1.0 / math.sqrt(1.0 + (w * 0.05) ** 2), rel=2e-3)
    back = to_true(t, lagged, MeasurementEffect(lag=0.1))
    assert np.max(np.abs(back[10:-10] - ramp[10:-10])) < 1e-5      # (central differences of the start transient)


def test_periodic_friction_multiplier_and_emulator_injection():
    from shell_manipulator_sim.model import friction as fr
    from shell_manipulator_sim.rig.effects import apply_to_params, resolve_effects

    fp = fr.friction_vector(load_params())
    fp[fr.RIPPLE_SINE], fp[fr.RIPPLE_COSINE], fp[fr.RIPPLE_PERIOD] = 0.1, -0.05, 0.006
    for x in (0.0, 0.0015, 0.004):
        w = 2 * math.pi * x / 0.006
        assert fr.force_multiplier.py_func(0.01, x, 0.0, 0.0, 0.0, fp) == pytest.approx(
            1.0 + 0.1 * math.sin(w) - 0.05 * math.cos(w))
    (effect,) = resolve_effects({"position_periodic_friction": 0.2}, "friction_id", (), {})
    params = apply_to_params(load_params(), (effect,))
    vec = fr.friction_vector(params)
    assert vec[fr.RIPPLE_SINE] == 0.2 and vec[fr.RIPPLE_PERIOD] == 0.01     # the registry's default period


def test_period_scan_finds_a_ripple_period_and_amplitude():
    from shell_manipulator_sim.refine.sources.periodic import scan_periods

    rng = np.random.default_rng(3)
    x = np.tile(np.r_[np.linspace(0, 0.035, 3000), np.linspace(0.035, 0, 3000)], 3)
    base = np.tile(3.0 * np.r_[np.ones(3000), -np.ones(3000)], 3)     # a Coulomb friction of 3 N, both ways
    r = base * (0.08 * np.sin(2 * np.pi * x / 0.0045) + 0.03 * np.cos(2 * np.pi * x / 0.0045))
    r += rng.normal(0.0, 0.05, r.size)
    found = scan_periods(x, r, base, float(np.median(np.abs(np.diff(x)))))
    assert found["period"] == pytest.approx(0.0045, rel=0.005)
    assert found["sine"] == pytest.approx(0.08, abs=0.005) and found["cosine"] == pytest.approx(0.03, abs=0.005)


# ---- each source finds its effect in a generated session with a known magnitude ----------------------------------
def test_friction_ripple_is_named_by_its_period():
    run = _run("ripple", 0.10)
    (first, *_) = _beyond_law(run)
    assert first.name == "position_periodic_friction"
    values = dict(first.values)
    assert values["period"] == pytest.approx(RIPPLE_PERIOD, rel=0.03)                 # 6 mm
    assert math.hypot(values["sine"], values["cosine"]) == pytest.approx(0.10, rel=0.25)
    assert run.result.verdict_after["verdict"] == "explained"
    assert any("period 6" in c["title"] for r in run.result.rounds for c in r["candidates"]
               if c["name"] == "position_periodic_friction")


def test_long_force_channel_delay_is_found_beyond_50_ms():
    """A 100 ms late force channel (the search used to end at 50 ms). Fitted beside the Coulomb law of the defaults
    and then the law upgrade, the delay also takes up part of the seal's reversal transient, which the model's
    LuGre-film law reproduces differently: measured 0.16 s, and 0.204 s once the GMS law and the rig-scaled
    plausibility joined the ladder (the bias is open in issue 21: the delay is not refitted with the final law).
    Stated tolerance 0.08-0.25 s: beyond the old 50 ms end, and not the 1 s end of the new search range."""
    run = _run("delay", 0.10)
    (first, *_) = _beyond_law(run)
    assert (first.name, first.signal) == ("sensor_delay", "external_force")
    assert 0.08 <= first.value("delay") <= 0.25


def test_force_channel_low_pass_is_a_sensor_lag():
    """A 50 ms first-order low-pass of the force channel: named a sensor lag (measured 66 ms beside the law
    upgrade, 71 ms once the GMS law and the rig-scaled plausibility joined, 47 ms with --model lugre: like the
    delay it takes up part of the reversal transient, open in issue 21); stated tolerance 50 %."""
    run = _run("filter", 0.05)
    (first, *_) = _beyond_law(run)
    assert (first.name, first.signal) == ("sensor_lag", "external_force")
    assert first.value("time_constant") == pytest.approx(0.05, rel=0.5)


# ---- stop at the floor, and one term on these data -----------------------------------------------------------------
def test_clean_session_with_three_effects_allowed_selects_nothing_beyond_a_law_upgrade():
    run = _run("clean", 0.0, max_effects=3)
    assert _beyond_law(run) == []
    assert len(run.final.effects) <= 1
    r = run.result
    if r.verdict_after["verdict"] == "explained" and run.final.effects:
        # stopped at the floor, and said so
        assert any(n.startswith("stopped:") for n in r.selection_notes)
    else:
        # near the floor: what the best candidate would have fitted is said, and not selected
        assert r.rounds[-1]["selected"] is None and r.rounds[-1]["selection_notes"]


def test_one_pressure_level_asymmetry_reports_the_pressure_term_it_equals():
    run = _run("asymmetry", 1.3)
    pairs = run.result.same_term
    assert pairs, "no equivalence reported"
    text = " ".join(p["text"] for p in pairs)
    assert "a session at a second pressure level" in text
    assert any("direction_asymmetric_friction" in " ".join(p["candidates"]) for p in pairs)
    assert all(p["pressure_levels"] == 1 for p in pairs)
