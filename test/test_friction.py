"""Cylinder friction (model/friction.py) against analytic LuGre results, the reference's numbers and the
published stick-slip behaviour (Canudas de Wit et al. 1995)."""
from __future__ import annotations

import math

import numba
import numpy as np
import pytest

from shell_manipulator_sim.model import friction as fr
from shell_manipulator_sim.params import load_params, replace_params


@pytest.fixture(scope="module")
def base():
    return load_params()


def vector(params, **friction):
    """Friction vector of the rig parameters with friction.<key> overrides."""
    if friction:
        params = replace_params(params, {f"friction.{k}": v for k, v in friction.items()})
    return fr.friction_vector(params)


@numba.njit(cache=True)
def integrate_prescribed(v_half, a_half, dt, fp, y0):
    """RK4 of (z, h, F_v) with the motion given at half steps (v_half[2i] at t_i); returns states and F_f."""
    n = (v_half.size - 1) // 2
    y = np.empty((n + 1, 3))
    force = np.empty(n + 1)
    y[0] = y0
    for i in range(n + 1):
        z, h, F_v = y[i, 0], y[i, 1], y[i, 2]
        d1 = fr.friction_rhs(v_half[2 * i], a_half[2 * i], 0.0, 0.0, 0.0, 0.0, z, h, F_v, fp)
        force[i] = d1[3]
        if i == n:
            break
        d2 = fr.friction_rhs(v_half[2 * i + 1], a_half[2 * i + 1], 0.0, 0.0, 0.0, 0.0,
                             z + 0.5 * dt * d1[0], h + 0.5 * dt * d1[1], F_v + 0.5 * dt * d1[2], fp)
        d3 = fr.friction_rhs(v_half[2 * i + 1], a_half[2 * i + 1], 0.0, 0.0, 0.0, 0.0,
                             z + 0.5 * dt * d2[0], h + 0.5 * dt * d2[1], F_v + 0.5 * dt * d2[2], fp)
        d4 = fr.friction_rhs(v_half[2 * i + 2], a_half[2 * i + 2], 0.0, 0.0, 0.0, 0.0,
                             z + dt * d3[0], h + dt * d3[1], F_v + dt * d3[2], fp)
        for k in range(3):
            y[i + 1, k] = y[i, k] + dt / 6.0 * (d1[k] + 2.0 * d2[k] + 2.0 * d3[k] + d4[k])
    return y, force


def prescribed(v_of_t, a_of_t, duration, dt, fp, y0=None):
    t_half = np.arange(0.0, duration + 0.25 * dt, 0.5 * dt)
    y0 = np.zeros(3) if y0 is None else np.asarray(y0, float)
    y, force = integrate_prescribed(v_of_t(t_half), a_of_t(t_half), dt, fp, y0)
    return t_half[::2], y, force


# ---- steady-state friction curve --------------------------------------------------------------------------

def steady_formula(v, p, form, reading):
    """F_ss written out from model-reference §5.1, independently of the module."""
    f = p.friction
    film_exp = f.zeta if reading == "film_exponent" else 2.0 / 3.0
    shape = 2.0 if reading == "film_exponent" else f.zeta
    h = f.K_f * min(abs(v), f.v_b) ** film_exp
    s = math.exp(-(abs(v) / f.v_str) ** shape)
    g = (f.F_c + ((1 - h) * f.F_s - f.F_c) * s) if form == "A" else (1 - h) * (f.F_c + (f.F_s - f.F_c) * s)
    return math.copysign(g, v) + f.k2 * v


def test_steady_state_matches_reference_numbers(base):
    # model-reference §5.2 [C]: 418 N at 0.1 mm/s, 284 N at 20 mm/s, 320 N at 50 mm/s, 500 N at 0.2 m/s for its
    # starting set, which has film form A and K_f = 2.5 (the defaults moved to form B, K_f = 3: see rig.yaml)
    fp = vector(base, film_form="A", K_f=2.5)
    got = fr.steady_state_friction([1e-4, 0.02, 0.05, 0.2], fp)
    np.testing.assert_allclose(got, [418, 284, 320, 500], atol=0.6)


@pytest.mark.parametrize("form,reading", [("A", "stribeck_exponent"), ("B", "stribeck_exponent"),
                                          ("A", "film_exponent"), ("B", "film_exponent")])
def test_simulated_steady_state_equals_formula(base, form, reading):
    zeta = 1.3 if reading == "film_exponent" else 2.0   # keep K_f v_b^zeta < 1 in the film reading
    params = replace_params(base, {"friction.film_form": form, "friction.zeta_reading": reading,
                                   "friction.zeta": zeta, "friction.K_f": 2.0})
    fp = fr.friction_vector(params)
    for v in (-0.15, -0.01, 0.002, 0.03, 0.05, 0.12):
        # long run at constant velocity: the film (tau_hp = 0.02 s), the lag and the bristles settle
        # (the slowest is the bristle relaxation g / (k0 |v|), 0.1 s at 2 mm/s)
        duration = max(0.5, 15 * 500.0 / (params.friction.k0 * abs(v)))
        _, _, force = prescribed(lambda t: np.full_like(t, v), lambda t: np.zeros_like(t), duration, 2e-5, fp)
        expected = steady_formula(v, params, form, reading)
        assert force[-1] == pytest.approx(expected, rel=2e-4, abs=1e-3), (v, form, reading)
        assert fr.steady_state_friction(v, fp)[0] == pytest.approx(expected, rel=1e-12)


def test_form_b_minimum_at_v_b(base):
    # §5.1: with form B the steady-state friction minimum falls at v_b (k2 small against the film slope)
    params = replace_params(base, {"friction.film_form": "B", "friction.k2": 50.0, "friction.v_b": 0.04})
    v = np.linspace(0.005, 0.1, 2000)
    F = fr.steady_state_friction(v, fr.friction_vector(params))
    assert v[np.argmin(F)] == pytest.approx(0.04, abs=1e-4)


# ---- the film's signatures with the default parameters (issue 18) ----------------------------------------------

def test_default_steady_friction_minimum_at_v_b(base):
    # the seed defines v_b as the "velocity of minimum steady-state friction force": below v_b the film thickens
    # (h_ss ~ v^(2/3)) and lowers the whole level (form B) faster than k2 v grows; above, the film is saturated
    f = base.friction
    fp = fr.friction_vector(base)
    v = np.linspace(1e-4, 0.3, 30000)
    F = fr.steady_state_friction(v, fp)
    assert v[np.argmin(F)] == pytest.approx(f.v_b, rel=0.01)
    # a real minimum, not a plateau: well above it at half and twice v_b
    F_b = fr.steady_state_friction(f.v_b, fp)[0]
    assert fr.steady_state_friction(0.5 * f.v_b, fp)[0] > F_b + 5.0
    assert fr.steady_state_friction(2.0 * f.v_b, fp)[0] > F_b + 5.0
    # the condition written out: film slope beats the viscous slope just below v_b
    assert 2.0 / 3.0 * f.K_f * f.v_b ** (-1.0 / 3.0) * f.F_c > f.k2


def sinusoid_branches(fp, omega, v_low=0.005, v_high=0.055, cycles=4):
    """F on the accelerating and decelerating branch of v = v_mid - v_amp cos(omega t), last cycle."""
    v_mid, v_amp = 0.5 * (v_low + v_high), 0.5 * (v_high - v_low)
    period = 2 * math.pi / omega
    t, _, F = prescribed(lambda t: v_mid - v_amp * np.cos(omega * t),
                         lambda t: v_amp * omega * np.sin(omega * t), cycles * period, min(1e-4, period / 2e4), fp)
    last = t >= (cycles - 1) * period
    tl, Fl = t[last] - (cycles - 1) * period, F[last]
    v = v_mid - v_amp * np.cos(omega * tl)
    acc = tl < 0.5 * period

    def difference(at):
        return np.interp(at, v[acc], Fl[acc]) - np.interp(at, v[~acc][::-1], Fl[~acc][::-1])
    return difference


@pytest.mark.parametrize("omega", [0.5, 2.0, 8.0])
def test_default_film_makes_decelerating_friction_lower(base, omega):
    # Yanada-type hysteresis: accelerating, the film lags behind its steady thickness (thinner: more friction);
    # decelerating it squeezes out slowly (tau_hn > tau_hp: thicker, less friction). 5-55 mm/s, below v_b.
    fp = fr.friction_vector(base)
    f = base.friction
    difference = sinusoid_branches(fp, omega)
    for at in (0.015, 0.02, 0.03, 0.04):
        assert difference(at) > 1.0, (omega, at)
    # it is the film: with a quasi-static film only the lags of the fluid friction and the bristles remain,
    # and at 30 mm/s they put the decelerating branch above (F_v ~ k2 (v - T_c a))
    quasi = fr.friction_vector(replace_params(base, {"effects.film_dynamics": False}))
    assert sinusoid_branches(quasi, omega)(0.03) < 0.0
    if omega == 0.5:
        # slow motion: first-order lags, h = h_ss -+ tau dh_ss/dt, so at v_mid (a = v_amp omega) the gap is
        # F_c (tau_hp + tau_hn) dh_ss/dt - 2 k2 T_c a (S(v) ~ 0 there)
        a = 0.025 * omega
        dh_ss = f.K_f * 2.0 / 3.0 * 0.03 ** (-1.0 / 3.0) * a
        estimate = f.F_c * (f.tau_hp + f.tau_hn) * dh_ss - 2 * f.k2 * f.T_c * a
        assert difference(0.03) == pytest.approx(estimate, rel=0.15)


def test_fluid_friction_lag_above_v_b(base):
    # above v_b the film is saturated: the lag of the fluid friction alone (Tran et al. 2012) puts the
    # decelerating branch above the accelerating one by 2 k2 T_c a (slow motion, T_c omega << 1)
    f = base.friction
    omega = 2.0
    difference = sinusoid_branches(fr.friction_vector(base), omega, v_low=0.08, v_high=0.12)
    a = 0.02 * omega
    assert difference(0.1) == pytest.approx(-2 * f.k2 * f.T_c * a, rel=0.05)


def test_fluid_friction_lag_puts_decelerating_branch_above_just_below_v_b(base):
    # issue 26: at 8 rad/s the decelerating branch of the 5-55 mm/s sinusoid rises above the accelerating one
    # just below v_b. That is the seed's model (model-reference §5.1, T_c dF_v/dt = k2 v - F_v, Tran et al.
    # 2012), not a limit of ours: the film's gap F_c (tau_hp + tau_hn) dh_ss/dt closes as h_ss saturates at
    # v_b, the lag of the fluid friction does not. F_v enters the force additively and its state depends on
    # v alone, so the gap with the lag is the gap with a short one (T_c = 0.1 ms, what RK4 at 0.1 ms steps keeps
    # stable) plus the difference of the first-order filters' hysteresis at the same v,
    # lag(T) = -2 k2 v_amp sin(omega t) omega T / (1 + (omega T)^2).
    f = base.friction
    omega, v_mid, v_amp = 8.0, 0.03, 0.025
    with_lag = sinusoid_branches(fr.friction_vector(base), omega)
    short = 1e-4
    no_lag = sinusoid_branches(vector(base, T_c=short), omega)

    def lag(v, T):
        s = math.sqrt(1.0 - ((v - v_mid) / v_amp) ** 2)
        return -2.0 * f.k2 * v_amp * s * omega * T / (1.0 + (omega * T) ** 2)
    for v in (0.02, 0.03, 0.04, 0.045, 0.048, 0.05, 0.052, 0.054):
        assert with_lag(v) - no_lag(v) == pytest.approx(lag(v, f.T_c) - lag(v, short), rel=0.02, abs=0.05), v
        assert no_lag(v) > 0.3, v                        # the film alone: decelerating lower up to 54 mm/s
    # with the lag the branches cross between 45 mm/s and v_b (measured: 48.9 mm/s)
    assert with_lag(0.045) > 1.0 and with_lag(0.05) < -0.5 < 0.0 < with_lag(0.048)


# ---- presliding hysteresis --------------------------------------------------------------------------------

def test_presliding_hysteresis_matches_analytic_loop(base):
    # g constant (F_c = F_s, no film, k1 = k2 = 0): in presliding dz/dx = 1 - k0 z sgn(v) / g, so the steady
    # loop has peak force g tanh(k0 A / g); rising branch F(x) = g - (g + F_peak) exp(-k0 (x + A) / g), the
    # falling branch is its point reflection.
    params = replace_params(base, {"friction.model": "lugre", "friction.F_c": 420.0, "friction.F_s": 420.0,
                                   "friction.k1": 0.0, "friction.k2": 0.0})
    fp = fr.friction_vector(params)
    g, k0 = 420.0, params.friction.k0
    A = 0.8 * g / k0                      # displacement amplitude below the breakaway displacement
    peak = g * math.tanh(k0 * A / g)
    areas = []
    for freq in (1.0, 20.0):
        w = 2 * math.pi * freq
        t, y, F = prescribed(lambda t: A * w * np.cos(w * t), lambda t: -A * w * w * np.sin(w * t),
                             3.25 / freq, 1e-4 / freq, fp, y0=[0.0, 0.0, 0.0])
        x = A * np.sin(w * t)
        last = t >= 2.25 / freq           # one full cycle after the start-up transient
        xs, Fs_ = x[last], F[last]
        assert Fs_.max() == pytest.approx(peak, rel=2e-3)
        assert Fs_.min() == pytest.approx(-peak, rel=2e-3)
        rising = np.gradient(xs) > 0
        analytic_up = g - (g + peak) * np.exp(-k0 * (xs + A) / g)
        np.testing.assert_allclose(Fs_[rising], analytic_up[rising], atol=2e-3 * g)
        area = abs(np.trapezoid(Fs_, xs))                 # loop area = dissipated energy per cycle
        areas.append(area)
    xx = np.linspace(-A, A, 4001)
    up = g - (g + peak) * np.exp(-k0 * (xx + A) / g)
    analytic_area = np.trapezoid(up - (-up[::-1]), xx)
    assert areas[0] > 0.05 * peak * A                    # a real hysteresis loop, not a line
    assert areas[0] == pytest.approx(analytic_area, rel=0.02)
    assert areas[1] == pytest.approx(areas[0], rel=0.02)  # rate independent


# ---- stick-slip on a moving belt ---------------------------------------------------------------------------

@numba.njit(cache=True)
def belt_system(duration, dt, belt_speed, mass, spring, fp):
    """Mass on a spring dragged by a belt; friction acts on the velocity relative to the belt."""
    n = int(duration / dt)
    x, xd, z, h, F_v = 0.0, 0.0, 0.0, 0.0, 0.0
    xs = np.empty(n)
    vs = np.empty(n)
    for i in range(n):
        s = np.array([x, xd, z, h, F_v])
        ks = np.zeros((4, 5))
        for stage in range(4):
            c = 0.0 if stage == 0 else (0.5 if stage < 3 else 1.0)
            y = s + c * dt * ks[stage - 1] if stage > 0 else s
            v_rel = y[1] - belt_speed
            dz, dh, dF, F_f = fr.friction_rhs(v_rel, 0.0, 0.0, 0.0, 0.0, 0.0, y[2], y[3], y[4], fp)
            ks[stage, 0] = y[1]
            ks[stage, 1] = (-spring * y[0] - F_f) / mass
            ks[stage, 2] = dz
            ks[stage, 3] = dh
            ks[stage, 4] = dF
        s = s + dt / 6.0 * (ks[0] + 2 * ks[1] + 2 * ks[2] + ks[3])
        x, xd, z, h, F_v = s[0], s[1], s[2], s[3], s[4]
        xs[i] = x
        vs[i] = xd
    return xs, vs


def test_stick_slip_on_moving_belt(base):
    # Canudas de Wit et al. (1995) example: m = 1 kg, k = 2 N/m, sigma0 = 1e5, sigma1 = sqrt(1e5), sigma2 = 0.4,
    # F_c = 1 N, F_s = 1.5 N, v_s = 1 mm/s, belt 0.1 m/s: periodic stick-slip; during stick the mass moves
    # with the belt and slip starts when the spring force reaches about F_s.
    params = replace_params(base, {"friction.model": "lugre", "friction.k0": 1e5, "friction.k1": math.sqrt(1e5),
                                   "friction.k2": 0.4, "friction.F_c": 1.0, "friction.F_s": 1.5,
                                   "friction.v_str": 1e-3, "friction.zeta": 2.0, "friction.T_c": 1e-4})
    fp = fr.friction_vector(params)
    belt = 0.1
    x, v = belt_system(25.0, 1e-5, belt, 1.0, 2.0, fp)
    late = slice(len(x) // 2, None)
    spring_force = 2.0 * x[late]
    vl = v[late]
    sticking = np.abs(vl - belt) < 1e-3
    assert 0.2 < sticking.mean() < 0.9                       # both phases present
    # slip starts near the static friction level, so the spring force peaks at about F_s (1.5 N), far above F_c
    assert 1.47 < spring_force.max() < 1.53
    # in slip the mass runs back: it reverses relative to the belt (velocity well below the belt's)
    assert vl.min() < 0.0
    # periodic: successive spring-force peaks agree
    peaks = [i for i in range(1, len(spring_force) - 1)
             if spring_force[i] >= spring_force[i - 1] and spring_force[i] > spring_force[i + 1]
             and spring_force[i] > 1.3]
    assert len(peaks) >= 2
    np.testing.assert_allclose(spring_force[peaks], spring_force[peaks[0]], rtol=2e-3)


def test_no_stick_slip_without_stribeck_drop(base):
    # the same system with F_s = F_c slides steadily (stick-slip needs the drop): the mass comes to rest where
    # the spring holds the sliding friction F_c + sigma2 * v_belt
    params = replace_params(base, {"friction.model": "lugre", "friction.k0": 1e5, "friction.k1": math.sqrt(1e5),
                                   "friction.k2": 2.0, "friction.F_c": 1.0, "friction.F_s": 1.0,
                                   "friction.v_str": 1e-3, "friction.T_c": 1e-4})
    x, v = belt_system(25.0, 1e-5, 0.1, 1.0, 2.0, fr.friction_vector(params))
    late = slice(len(v) * 3 // 4, None)
    assert np.all(np.abs(v[late]) < 1e-3)
    assert 2.0 * x[-1] == pytest.approx(1.0 + 2.0 * 0.1, rel=1e-3)


# ---- film dynamics ----------------------------------------------------------------------------------------

def film_run(fp, v, a, duration, h0):
    t, y, _ = prescribed(lambda t: np.full_like(t, v), lambda t: np.full_like(t, a), duration, 1e-4, fp,
                         y0=[0.0, h0, 0.0])
    return t, y[:, 1]


def test_film_time_constant_per_phase(base):
    fp = fr.friction_vector(base)
    f = base.friction
    h_ss = lambda v: f.K_f * min(abs(v), f.v_b) ** (2 / 3)
    # acceleration (v a > 0): builds up to h_ss with tau_hp
    t, h = film_run(fp, 0.03, 1.0, 5 * f.tau_hp, 0.0)
    expected = h_ss(0.03) * (1 - np.exp(-t / f.tau_hp))
    np.testing.assert_allclose(h, expected, atol=1e-6)
    # deceleration (v a < 0): from the film of 0.05 m/s down toward h_ss(0.01) with tau_hn
    t, h = film_run(fp, -0.01, 1.0, 2 * f.tau_hn, h_ss(0.05))
    expected = h_ss(0.01) + (h_ss(0.05) - h_ss(0.01)) * np.exp(-t / f.tau_hn)
    np.testing.assert_allclose(h, expected, atol=1e-6)
    # dwell (|v| < dwell velocity): the film squeezes out with tau_h0
    t, h = film_run(fp, 0.0, 0.0, 2 * f.tau_h0, 0.3)
    np.testing.assert_allclose(h, 0.3 * np.exp(-t / f.tau_h0), atol=1e-6)
    # constant speed (a = 0): grows with tau_hp, thins with tau_hn
    t, h = film_run(fp, 0.02, 0.0, 0.1, 0.0)
    np.testing.assert_allclose(h, h_ss(0.02) * (1 - np.exp(-t / f.tau_hp)), atol=1e-6)
    t, h = film_run(fp, 0.02, 0.0, 0.1, 0.5)
    np.testing.assert_allclose(h, h_ss(0.02) + (0.5 - h_ss(0.02)) * np.exp(-t / f.tau_hn), atol=1e-6)


def test_film_saturates_above_v_b(base):
    fp = fr.friction_vector(base)
    f = base.friction
    _, h = film_run(fp, 0.3, 0.0, 0.5, 0.0)
    assert h[-1] == pytest.approx(f.K_f * f.v_b ** (2 / 3), rel=1e-6)


# ---- switches, nesting, extensions ---------------------------------------------------------------------------

def test_switches_and_nesting(base):
    args = (0.02, 0.5, 0.1, 3.0, 2e6, 1e6, 1e-5, 0.2, 10.0)
    off = fr.friction_vector(replace_params(base, {"effects.cylinder_friction": False}))
    assert fr.friction_rhs(*args, off) == (0.0, 0.0, 0.0, 0.0)
    # lugre_film with K_f = 0 is lugre
    no_film = args[:7] + (0.0,) + args[8:]
    a = fr.friction_rhs(*no_film, vector(base, K_f=0.0))
    b = fr.friction_rhs(*args, vector(base, model="lugre"))
    assert a[0] == pytest.approx(b[0]) and a[3] == pytest.approx(b[3]) and b[1] == 0.0
    # quasi-static film: the force sees h_ss, the state does not move
    quasi = fr.friction_vector(replace_params(base, {"effects.film_dynamics": False}))
    dz, dh, _, _ = fr.friction_rhs(*args[:7], 0.0, args[8], quasi)
    full = fr.friction_rhs(*args[:7], fr.film_steady_state(0.02, quasi), args[8], fr.friction_vector(base))
    assert dh == 0.0 and dz == pytest.approx(full[0])
    # static maps
    cv = vector(base, model="coulomb_viscous")
    assert fr.friction_rhs(*args, cv)[3] == pytest.approx(260.0 + 1200.0 * 0.02, rel=1e-6)
    st = vector(base, model="stribeck")
    assert fr.friction_rhs(0.002, *args[1:], st)[3] == pytest.approx(
        260 + 160 * math.exp(-(0.25 ** 2)) + 1200 * 0.002, rel=1e-6)
    assert fr.friction_rhs(-0.002, *args[1:], st)[3] == pytest.approx(
        -fr.friction_rhs(0.002, *args[1:], st)[3])


def test_extensions_scale_force(base):
    x_p, t, p_A, p_B = 0.1, 3.0, 4e6, 2e6
    base_fp = fr.friction_vector(base)
    z, h, F_v = 1e-4, 0.2, 10.0
    F0p = fr.friction_rhs(0.05, 0.0, x_p, t, p_A, p_B, z, h, F_v, base_fp)[3]
    F0n = fr.friction_rhs(-0.05, 0.0, x_p, t, p_A, p_B, -z, h, -F_v, base_fp)[3]
    ext = {"direction_asymmetric_friction": {"enabled": True, "parameters": {"negative_scale": 1.5}},
           "position_dependent_friction": {"enabled": True, "parameters": {"gradient": 2.0}},
           "pressure_dependent_friction": {"enabled": True, "parameters": {"coefficient": 1e-7}},
           "friction_drift": {"enabled": True, "parameters": {"rate": 0.01}}}
    fp = fr.friction_vector(replace_params(base, {"extensions": ext}))
    common = (1 + 2.0 * x_p) * (1 + 1e-7 * (p_A + p_B - 5e6)) * (1 + 0.01 * t)
    assert fr.friction_rhs(0.05, 0.0, x_p, t, p_A, p_B, z, h, F_v, fp)[3] == pytest.approx(F0p * common, rel=1e-9)
    assert fr.friction_rhs(-0.05, 0.0, x_p, t, p_A, p_B, -z, h, -F_v, fp)[3] == pytest.approx(
        F0n * common * 1.5, rel=1e-9)
    # disabled extensions are neutral
    disabled = {k: {"enabled": False, "parameters": v["parameters"]} for k, v in ext.items()}
    fp_off = fr.friction_vector(replace_params(base, {"extensions": disabled}))
    np.testing.assert_array_equal(fp_off, base_fp)
    # pressure factor: normalised to 1 at the reference pressure sum
    pf = fr.friction_vector(replace_params(base, {"effects.pressure_factor": True,
                                                  "friction.pressure_coefficient": 2e-7}))
    assert fr.force_multiplier(0.05, 0.0, 0.0, 3e6, 2e6, pf) == pytest.approx(1.0)
    assert fr.force_multiplier(0.05, 0.0, 0.0, 6e6, 4e6, pf) == pytest.approx(3.0 / 2.0)


def test_plain_python_equals_compiled(base):
    fp = fr.friction_vector(base)
    args = (-0.013, 0.7, 0.05, 1.0, 3e6, 1e6, -5e-5, 0.1, -3.0, fp)
    np.testing.assert_allclose(fr.friction_rhs.py_func(*args), fr.friction_rhs(*args), rtol=1e-13)
    assert fr.initial_friction_state(fp).shape == (fr.N_FRICTION_STATES,)
    assert len(fr.FRICTION_PARAMETER_NAMES) == 13
