"""Friction hysteresis on seal benches: the Generalized Maxwell-Slip law (model/gms_friction.py) against its
analytic loops, named and fitted by refine on emulated seal sessions of a generator of our own
(benchmarks/seal_generator.py), and plausible ranges that scale with the rig (refine/plausibility.py)."""
from __future__ import annotations

import numpy as np
import pytest

from shell_manipulator_sim.model import friction as fr
from shell_manipulator_sim.model import gms_friction as gms
from shell_manipulator_sim.params import load_params, replace_params

SIGNAL = "cylinder_friction"


def _direction(travel_steps, length, elements, dx=1e-6):
    """sum_i w_i / N after moving by each entry of travel_steps (m, signed) in steps of dx."""
    v = np.concatenate([np.full(int(round(abs(s) / dx)), np.sign(s) * dx) for s in travel_steps])
    reset = np.zeros(v.size, dtype=bool)
    reset[0] = True
    return gms.maxwell_slip_direction(v, 1.0, reset, length, elements)


def test_maxwell_slip_virgin_curve_reversal_and_memory():
    length, n = 4e-4, 4
    delta = length * np.arange(1, n + 1) / n

    def virgin(s):
        return float(np.mean(np.minimum(s / delta, 1.0)))

    w = _direction([1e-3], length, n)
    # the virgin curve: sum_i min(s / delta_i, 1) / N, full sliding (1) from s = L on
    for s in (5e-5, 1.5e-4, 3e-4, 4e-4, 8e-4):
        assert w[int(round(s / 1e-6)) - 1] == pytest.approx(virgin(s), abs=1e-9)
    # a reversal from full sliding follows twice the virgin curve (Masing): -1 + ... reached after 2 L
    w = _direction([1e-3, -1e-3], length, n)
    for s in (1e-4, 3e-4, 8e-4):
        assert w[1000 + int(round(s / 1e-6)) - 1] == pytest.approx(1.0 - 2.0 * virgin(s / 2.0), abs=1e-9)
    # non-local memory: an inner loop (forward 0.2 mm, back 0.2 mm, after 0.3 mm of the descending branch)
    # closes where it started, and the descending branch then continues as if the loop had not been there
    plain = _direction([1e-3, -5e-4], length, n)
    looped = _direction([1e-3, -3e-4, 2e-4, -4e-4], length, n)
    assert looped[1000 + 300 + 200 + 200 - 1] == pytest.approx(plain[1000 + 300 - 1], abs=1e-9)
    assert looped[-1] == pytest.approx(plain[-1], abs=1e-9)
    # the inner loop's rising branch is not the descending one (a hysteresis loop, not a curve)
    assert looped[1000 + 300 + 100 - 1] > plain[1000 + 200 - 1] + 0.1


def test_gms_law_is_nested_in_the_static_map_and_switched_by_the_rig_file():
    params = replace_params(load_params(), {"friction.model": "coulomb_viscous", "friction.F_c": 5.0,
                                            "friction.k2": 100.0})
    assert params.friction.hysteresis == "none"
    fp = fr.friction_vector(params)
    assert not gms.applies(fp)
    on = fr.friction_vector(replace_params(params, {"friction.hysteresis": "gms", "friction.gms_length": 1e-9}))
    assert gms.applies(on)
    t = np.arange(2000) * 1e-3
    v = 0.01 * np.sin(2 * np.pi * t)
    # a presliding length far below a sample's travel: the static map F_c sign(v) + k2 v
    static = 5.0 * np.tanh(v / params.friction.dwell_velocity) + 100.0 * v
    assert np.allclose(gms.simulate(on, v, 1e-3), static, atol=1e-9)
    # LuGre has its own presliding (bristles): the switch acts on the static maps only
    assert not gms.applies(fr.with_model(on, "lugre"))


def _generated_run(kind, length):
    """Three emulated seal sessions (1 and 5 bar fitted, 3 bar held out) with a reversal transient of the
    generator's own (benchmarks/seal_generator.py), friction not depending on pressure; refine from a plain
    Coulomb + viscous model on the cylinder_seal rig terms."""
    from shell_manipulator_sim.benchmarks.seal_generator import seal_session, session_signals
    from shell_manipulator_sim.refine import refine_sessions

    def make(bar, seed):
        return session_signals(f"gen_{bar}bar", seal_session(bar, seed, kind=kind, length=length, elements=4))

    return refine_sessions([make(1, 1), make(5, 2)], [make(3, 3)], load_params(), rig_terms="cylinder_seal",
                           calibrate=True, model="coulomb_viscous").result


@pytest.fixture(scope="module")
def gms_run():
    return _generated_run("gms", 1e-3)          # 4 Maxwell-slip elements, presliding length 1 mm


def test_generated_lag_transient_is_named_gms_presliding():
    # a first-order lag of the direction in travel (x_c = 0.15 mm), not the model's form: named the GMS
    # presliding all the same, the residual at the floor; its length comes out about 2 x_c (measured 1.93 x_c:
    # a Masing reversal of uniformly spread elements spans 2 L, the lag's settles over ~3 x_c)
    r = _generated_run("lag", 1.5e-4)
    assert r.selected == ["friction.hysteresis=gms"], r.selected
    assert 1.5 * 1.5e-4 <= r.selected_effects[0]["params"]["friction.gms_length"] <= 2.5 * 1.5e-4
    before, after = r.holdout_error_before[SIGNAL]["rmse"], r.holdout_error_after[SIGNAL]["rmse"]
    assert after < 0.3 * before, (before, after)
    assert r.verdict_after["verdict"] == "explained", r.verdict_after["text"]


def test_generated_gms_seal_session_is_named_and_fitted(gms_run):
    r = gms_run
    # named first and fitted: the presliding length within 15 % (measured +8 %: the 10 Hz conditioning smooths
    # the reversal)
    assert r.selected == ["friction.hysteresis=gms"], r.selected
    (effect,) = r.selected_effects
    assert effect["params"]["friction.gms_length"] == pytest.approx(1e-3, rel=0.15)
    first = r.rounds[0]["candidates"][0]
    assert first["label"] == "friction.hysteresis=gms" and not first["implausible"]
    before, after = r.holdout_error_before[SIGNAL]["rmse"], r.holdout_error_after[SIGNAL]["rmse"]
    assert after < 0.3 * before, (before, after)
    assert r.verdict_after["verdict"] == "explained", r.verdict_after["text"]


# ---- plausibility scaled to the rig ------------------------------------------------------------------------------
class _Sessions:
    """The scales rig_scales reads off a session model: excitation, pressure reference and range, friction."""

    def __init__(self, reference, low, high, stroke, speed, duration, friction):
        self.reference_pressure, self.pressure_range = reference, (low, high)
        self._sig = {"s": {"duration_s": duration, "speed_p90": speed, "position_range_m": stroke}}
        self._friction = friction

    def excitation(self):
        return self._sig

    def _force_scale(self):
        return self._friction


def _flagged(name, key, value, sessions):
    from shell_manipulator_sim.refine.effects import candidate
    from shell_manipulator_sim.refine.plausibility import rig_scales, size_flags
    from shell_manipulator_sim.refine.search import CandidateFit

    cand = candidate(name)
    fit = CandidateFit(cand, cand.effect([value]), {}, object(), -100.0, -50.0, 0.5, 0.5, 1)
    return size_flags(fit, rig_scales(sessions))


def test_plausibility_scales_from_a_seven_bar_bench_to_a_200_bar_rig():
    from shell_manipulator_sim.refine.plausibility import plausible_range, rig_scales
    from shell_manipulator_sim.refine.effects import candidate

    bench = _Sessions(3.4e5, 0.95e5, 7.1e5, 0.04, 0.013, 90.0, 4.0)       # the TU Delft seal bench, 1 + 5 bar
    rig = _Sessions(2.0e7, 1.0e6, 3.8e7, 0.3, 0.3, 20.0, 2000.0)          # a 200-bar hydraulic cylinder
    pressure = candidate("pressure_dependent_friction")
    lo_b, hi_b = plausible_range(pressure, "coefficient", rig_scales(bench))
    lo_r, hi_r = plausible_range(pressure, "coefficient", rig_scales(rig))
    # one dimensionless range: the bounds scale with the reference pressure exactly
    assert hi_b * 3.4e5 == pytest.approx(hi_r * 2.0e7) and lo_b * 3.4e5 == pytest.approx(lo_r * 2.0e7)
    # NAP310's fitted coefficient (2.27e-6 1/Pa: friction x2.4 over 1 ... 7 bar) is plausible on the bench ...
    flags, implausible = _flagged("pressure_dependent_friction", "coefficient", 2.27e-6, bench)
    assert not implausible, flags
    # ... and far beyond on the 200-bar rig, where the friction would change 80-fold over its pressure range
    flags, implausible = _flagged("pressure_dependent_friction", "coefficient", 2.27e-6, rig)
    assert implausible and any("x the reference pressure sum" in f and "pressure range" in f for f in flags), flags
    # a delay: 120 ms is 4 % of the bench's 3-s stroke, 12 % of the rig's 1-s stroke
    assert not _flagged("sensor_delay", "delay", 0.12, bench)[1]
    assert _flagged("sensor_delay", "delay", 0.12, rig)[1]
    # a friction gradient of 10 /m: +40 % over the bench's 40 mm, +300 % over the rig's 0.3 m
    assert not _flagged("position_dependent_friction", "gradient", 10.0, bench)[1]
    assert _flagged("position_dependent_friction", "gradient", 10.0, rig)[1]
    # a constant force of 50 N: 12x the bench's friction, 2.5 % of the rig's
    assert _flagged("constant_force_offset", "force", 50.0, bench)[1]
    assert not _flagged("constant_force_offset", "force", 50.0, rig)[1]
    # a scale the sessions cannot tell leaves its range unchecked (no other rig's constant stands in)
    assert plausible_range(pressure, "coefficient", {}) is None


def test_known_constants_are_tight():
    from shell_manipulator_sim.refine.sources.parameters import spec_for

    density = spec_for("structure.material.density", 7850.0, "kg/m^3", "steel density", "structure")
    lo, hi = density.plausible
    assert lo <= 7900.0 <= hi and not lo <= 8963.0 <= hi         # +14 %: flagged
    assert density.upper >= 8963.0                               # ... but searched, so that it can be
    modulus = spec_for("structure.material.youngs_modulus", 206e9, "Pa", "Young's modulus", "structure")
    assert not modulus.plausible[0] <= 1.2 * 206e9 <= modulus.plausible[1]
    # an ordinary positive parameter keeps its wide relative range
    k = spec_for("hydraulics.leakage_coefficient", 1e-12, "m^3/(s*Pa)", "leakage", "hydraulics")
    assert k.plausible[1] == pytest.approx(3e-12)


# ---- held-out levels the fit pressures do not determine ---------------------------------------------------------
def test_held_out_level_outside_the_fit_pressures_is_reported():
    """Fit sessions at 1 and 5 bar, held out 3 and 7 bar: the model's friction level is linear in the pressure
    (2 + 1 N/bar), the 7-bar session's measured level is 2 N above its extrapolation; the 3-bar one on it."""
    from types import SimpleNamespace

    from shell_manipulator_sim.refine.extrapolation import held_out_levels
    from shell_manipulator_sim.refine.session import Record

    rng = np.random.default_rng(0)

    def record(name, bar, extra_level):
        sign = np.where(np.arange(2000) % 400 < 200, 1.0, -1.0)
        model_level = 2.0 + bar
        predicted = model_level * sign
        measured = (model_level + extra_level) * sign + rng.normal(0.0, 0.05, sign.size)
        return Record(name, np.arange(sign.size) * 0.01, {SIGNAL: measured}, {SIGNAL: predicted}), \
            {"velocity_sign": sign, "pressure_sum": np.full(sign.size, bar * 1e5)}

    fit = [record("s1", 1.0, 0.0), record("s5", 5.0, 0.0)]
    hold = [record("s3", 3.0, 0.1), record("s7", 7.0, 2.0)]
    model = SimpleNamespace(holdout_source="sessions", signals=(SIGNAL,), units={SIGNAL: "N"},
                            variables=lambda part, recs: [v for _, v in (fit if part == "fit" else hold)])
    state = SimpleNamespace(evaluation=SimpleNamespace(records=lambda part: [r for r, _ in (fit if part == "fit"
                                                                                              else hold)]))
    levels = held_out_levels(model, state, floor=0.05)
    assert not levels["s3"]["flagged"] and levels["s3"]["inside_fit_range"]
    s7 = levels["s7"]
    assert s7["flagged"] and not s7["inside_fit_range"]
    assert s7["level_off"] == pytest.approx(2.0, abs=0.02) and s7["level_model"] == pytest.approx(9.0)
    assert "outside the fit sessions' pressures (1 ... 5 bar)" in s7["text"] and "not noise" in s7["text"]
    # a time split (no held-out sessions) says nothing
    assert held_out_levels(SimpleNamespace(holdout_source="time split at 0.7"), state) == {}
