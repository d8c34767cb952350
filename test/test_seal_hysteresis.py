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


@pytest.fixture(scope="module")
def gms_run():
    """Three emulated seal sessions (1 and 5 bar fitted, 3 bar held out) with a 4-element Maxwell-slip
    transient of presliding length 1 mm, friction not depending on pressure; refine from a plain Coulomb +
    viscous model on the cylinder_seal rig terms."""
    from shell_manipulator_sim.benchmarks.seal_generator import seal_session, session_signals
    from shell_manipulator_sim.refine import refine_sessions

    def make(bar, seed):
        return session_signals(f"gen_{bar}bar", seal_session(bar, seed, kind="gms", length=1e-3, elements=4))

    return refine_sessions([make(1, 1), make(5, 2)], [make(3, 3)], load_params(), rig_terms="cylinder_seal",
                           calibrate=True, model="coulomb_viscous").result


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
