"""Compiled RKF45 (solver/rkf45.py): tableau, error control, output sampling, advance, events, failures."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm

from shell_manipulator_sim.errors import SimulationError
from shell_manipulator_sim.model import system as sy
from shell_manipulator_sim.model.records import LATCH_AT
from shell_manipulator_sim.model.simulation import PressureInput, Simulator, simulate
from shell_manipulator_sim.params import load_params, replace_params
from shell_manipulator_sim.solver import problems as pb
from shell_manipulator_sim.solver import rkf45


@pytest.mark.parametrize("tab", [rkf45.FEHLBERG45, rkf45.FEHLBERG45_EXTRAPOLATED])
def test_fehlberg_tableau_order_conditions(tab):
    a, c = tab.a, tab.c
    assert np.allclose(a.sum(axis=1), c)
    for b, order in ((tab.b, None), (tab.b_hat, None)):
        assert b.sum() == pytest.approx(1.0)
        assert b @ c == pytest.approx(1 / 2)
        assert b @ c ** 2 == pytest.approx(1 / 3)
        assert b @ (a @ c) == pytest.approx(1 / 6)
        assert b @ c ** 3 == pytest.approx(1 / 4)
        assert b @ (c * (a @ c)) == pytest.approx(1 / 8)
        assert b @ (a @ c ** 2) == pytest.approx(1 / 12)
        assert b @ (a @ (a @ c)) == pytest.approx(1 / 24)
    fifth = tab.b if tab is rkf45.FEHLBERG45_EXTRAPOLATED else tab.b_hat
    assert fifth @ c ** 4 == pytest.approx(1 / 5)
    assert fifth @ (a @ (a @ (a @ c))) == pytest.approx(1 / 120)
    fourth = tab.b_hat if tab is rkf45.FEHLBERG45_EXTRAPOLATED else tab.b
    assert abs(fourth @ c ** 4 - 1 / 5) > 1e-4          # the embedded pair really differs in order


def oscillator(omega=2 * math.pi * 3.0, zeta=0.05):
    return np.array([[0.0, 1.0], [-omega ** 2, -2 * zeta * omega]])


def linear_run(A, y0, t_end, rtol, atol=1e-12, output_rate=100.0, tab=rkf45.FEHLBERG45, max_step=1.0,
               min_step=1e-14, names=None):
    integ = rkf45.Integrator(pb.linear_problem(A), y0, np.full(len(y0), atol), rtol, max_step=max_step,
                             min_step=min_step, initial_step=1e-4, output_rate=output_rate,
                             state_names=names or [f"y{i}" for i in range(len(y0))], workspace=sy.make_workspace(3),
                             tableau=tab)
    t, y, aux = integ.advance(t_end)
    return integ, t, y


@pytest.mark.parametrize("tab", [rkf45.FEHLBERG45, rkf45.FEHLBERG45_EXTRAPOLATED])
def test_error_control_on_a_linear_oscillator(tab):
    A = oscillator()
    y0 = np.array([1.0, 0.0])
    errors, steps = [], []
    for rtol in (1e-5, 1e-7, 1e-9):
        integ, t, y = linear_run(A, y0, 2.0, rtol, tab=tab)
        exact = np.array([expm(A * ti) @ y0 for ti in t])
        errors.append((np.abs(y - exact) / np.abs(exact).max(axis=0)).max())   # relative to each amplitude
        steps.append(integ.stats[pb.ST.steps])
        assert errors[-1] < 100 * rtol                    # global error over 6 periods (~100-900 steps)
    assert errors[0] > 10 * errors[1] > 100 * errors[2]  # and it follows the tolerance
    # 5th-order local error: 100x tighter tolerance costs about 100^(1/5) = 2.5x the steps
    assert 1.8 < steps[1] / steps[0] < 3.5 and 1.8 < steps[2] / steps[1] < 3.5


def test_output_is_sampled_at_the_fixed_rate_and_advance_continues():
    A = oscillator()
    y0 = np.array([1.0, 0.0])
    integ, t, y = linear_run(A, y0, 1.0, 1e-9, output_rate=250.0)
    assert np.allclose(t, np.arange(251) / 250.0, atol=1e-12, rtol=0)
    # the same run in uneven pieces: only new samples each time, same values
    pieces = rkf45.Integrator(pb.linear_problem(A), y0, np.full(2, 1e-12), 1e-9, max_step=1.0, min_step=1e-14,
                              initial_step=1e-4, output_rate=250.0, state_names=["x", "v"],
                              workspace=sy.make_workspace(3))
    chunks = [pieces.advance(to) for to in (0.013, 0.2, 0.2, 0.61, 1.0)]
    tt = np.concatenate([c[0] for c in chunks])
    yy = np.concatenate([c[1] for c in chunks])
    assert np.array_equal(tt, t)
    assert np.abs(yy - y).max() < 20 * 1e-9 * np.abs(y).max()    # within the global error
    assert pieces.t == pytest.approx(1.0)


def test_nan_and_step_underflow_name_the_state_and_time():
    A = np.array([[0.0, 1.0], [-1.0, 0.0]])
    A_nan = A.copy()
    A_nan[1, 0] = np.nan
    with pytest.raises(SimulationError, match=r"t = 0\.0+ s: state velocity became NaN"):
        linear_run(A_nan, np.array([1.0, 0.0]), 1.0, 1e-6, names=["position", "velocity"])
    stiff = np.array([[-1e7, 0.0], [0.0, -1.0]])       # explicit RK needs h < ~3e-7 s
    with pytest.raises(SimulationError, match=r"step size underflow .* state fast"):
        linear_run(stiff, np.array([1.0, 1.0]), 1.0, 1e-6, min_step=1e-5, names=["fast", "slow"])


def free_fall_params(params, **extra):
    return replace_params(params, {"effects.cylinder_friction": False, "effects.cylinder_inertia": False,
                                   "effects.support_compliance": False, **extra})


@pytest.mark.nominal_trajectory      # the analytic onset assumes the exact initial state (no chaos here)
def test_contact_onset_is_located_and_its_rate_latched():
    """Slack cylinder (zero pressures): the frame falls freely from centred hubs onto both journals."""
    params = free_fall_params(load_params())
    c, g = params.joints.radial_clearance, params.environment.gravity
    zero = PressureInput([0.0, 1.0], [0.0, 0.0], [0.0, 0.0])
    sim = Simulator(params, zero)
    sim.advance(math.sqrt(2 * c / g) + 2e-5)      # just after the onset, still in contact
    onset = sim.integrator.stats[pb.ST.onset:pb.ST.onset + 2]
    latched = sim.integrator.latch[LATCH_AT.rate:LATCH_AT.rate + 2]
    assert np.all(sim.integrator.latch[LATCH_AT.flag:LATCH_AT.flag + 2] == 1.0)
    assert onset == pytest.approx(math.sqrt(2 * c / g), rel=1e-5)
    assert latched == pytest.approx(math.sqrt(2 * g * c), rel=1e-4)
    assert sim.integrator.stats[pb.ST.event_rejects] >= 1


def test_penetration_beyond_the_limit_stops_with_the_contact_named():
    params = replace_params(load_params(), {"solver.penetration_limit": 1e-7})
    with pytest.raises(SimulationError, match=r"t = 0\.00\d+ s: (left|right) radial contact penetration .* "
                                              r"solver\.penetration_limit"):
        simulate(params, duration=0.05)


def test_divergence_from_a_nonsense_step_limit_is_reported():
    # a max step far beyond the contact's stability limit with a minimum step that forbids recovery
    params = replace_params(load_params(), {"solver.max_step": 1e-3, "solver.initial_step": 1e-3,
                                            "solver.min_step": 5e-4})
    with pytest.raises(SimulationError, match=r"t = .* s: step size underflow"):
        simulate(params, duration=0.05)


def test_solver_method_selects_the_propagated_order():
    """solver.method: 'auto' is plain Fehlberg for the rigid frame; 'rkf45_extrapolated' propagates the 5th-order
    solution with the same error control: another sequence of steps, the same motion within the tolerances."""
    base = load_params()
    runs = {m: simulate(replace_params(base, {"solver.method": m}), duration=0.1)
            for m in ("auto", "rkf45", "rkf45_extrapolated")}
    np.testing.assert_array_equal(runs["auto"].signals["hub_angle"], runs["rkf45"].signals["hub_angle"])
    assert runs["auto"].stats["steps"] == runs["rkf45"].stats["steps"]
    a, b = runs["rkf45"], runs["rkf45_extrapolated"]
    assert a.stats["steps"] != b.stats["steps"]
    for key in ("hub_angle", "piston_position"):
        scale = np.max(np.abs(a.signals[key] - a.signals[key][0])) + 1e-12
        assert np.max(np.abs(a.signals[key] - b.signals[key])) < 1e-3 * scale, key
    assert np.max(np.abs(a.signals["pressure_rodless"] - b.signals["pressure_rodless"])) < 1e-3 * np.max(
        np.abs(a.signals["pressure_rodless"]))
