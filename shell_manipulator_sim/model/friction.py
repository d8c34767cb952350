"""Cylinder friction: modified LuGre with lubricant-film dynamics (model-reference.md §5).

States (all start at 0 after a long dwell): z bristle deflection [m], h dimensionless film thickness [-],
F_v lagged viscous force [N]. Inputs: piston velocity v, acceleration a, position x_p, time t, chamber
pressures p_A, p_B [Pa].

    z' = v - k0 |v| z / g(v, h)
    g  = F_c + ((1 - h) F_s - F_c) S(v)          form A   (S = exp(-(|v|/v_str)^zeta_s))
       = (1 - h) (F_c + (F_s - F_c) S(v))        form B
    h' = (h_ss(v) - h) / tau_h,   h_ss = K_f min(|v|, v_b)^e
    F_v' = (k2 v - F_v) / T_c
    F_f = m(v, x_p, t, p) * f_p(p) * (k0 z + k1 z' + F_v)

`zeta_reading`: "stribeck_exponent" -> zeta_s = zeta, e = 2/3; "film_exponent" -> zeta_s = 2 (Yanada's shape),
e = zeta. tau_h = tau_h0 in dwell (|v| < dwell_velocity), tau_hp when accelerating (v a > 0), tau_hn when
decelerating (v a < 0); with a = 0 exactly, tau_hp if the film grows, else tau_hn.

Nested models (`friction.model`): lugre_film (all of it); lugre (h = 0); stribeck (static map
sgn(v) g(v, 0) + k2 v); coulomb_viscous (static map F_c sgn(v) + k2 v). The static maps use a smooth sign
tanh(v / dwell_velocity) so an ODE solver sees a continuous right-hand side; their states stay constant.
`effects.film_dynamics = false` makes the film quasi-static (h = h_ss(v), state h unused).
`friction.hysteresis = gms` gives the static maps Generalized Maxwell-Slip presliding (model/gms_friction.py);
it acts where the friction is simulated over a measured motion (friction sessions of refine), not in this
module's ODE right-hand side, whose state vector holds no slip elements.

The friction extensions of model/extensions.py multiply F_f: direction_asymmetric_friction (retraction
scale, blended with the same smooth sign), position_dependent_friction (1 + gradient x_p),
pressure_dependent_friction (1 + c (p_A + p_B - p_ref), p_ref its reference_pressure, else
friction.reference_pressure_sum), friction_drift (1 + rate t).

Everything the compiled code needs is packed in one float64 vector (`friction_vector`); its layout is
private to this module.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from .extensions import extension_parameter, pressure_effect_reference

FRICTION_PARAMETER_NAMES = ("k0", "k1", "k2", "K_f", "T_c", "F_s", "F_c", "v_str", "v_b", "zeta",
                            "tau_hp", "tau_hn", "tau_h0")
N_FRICTION_STATES = 3

MODELS = ("lugre_film", "lugre", "stribeck", "coulomb_viscous")
FILM_FORMS = ("A", "B")
ZETA_READINGS = ("stribeck_exponent", "film_exponent")

# ---- layout of the friction vector ---------------------------------------------------------------------
(K0, K1, K2, KF, TC, FS, FC, VSTR, VB, ZETA, TAU_HP, TAU_HN, TAU_H0) = range(13)
MODEL = 13            # index into MODELS
FILM_FORM = 14        # 0 form A, 1 form B
ZETA_READING = 15     # 0 stribeck exponent, 1 film exponent
DWELL_VELOCITY = 16
ENABLED = 17          # effects.cylinder_friction
FILM_DYNAMICS = 18    # effects.film_dynamics
PRESSURE_FACTOR = 19  # effects.pressure_factor
KAPPA_P = 20
REFERENCE_PRESSURE_SUM = 21
NEGATIVE_SCALE = 22   # extension direction_asymmetric_friction
POSITION_GRADIENT = 23  # extension position_dependent_friction
PRESSURE_COEFFICIENT = 24  # extension pressure_dependent_friction
DRIFT_RATE = 25       # extension friction_drift
PRESSURE_EFFECT_REFERENCE = 26  # extension pressure_dependent_friction: p_A + p_B where its factor is 1
RIPPLE_SINE = 27      # extension position_periodic_friction: relative amplitudes of sin and cos of 2 pi x / period
RIPPLE_COSINE = 28
RIPPLE_PERIOD = 29    # ... its period along the stroke [m]
HYSTERESIS = 30       # friction.hysteresis: 0 none, 1 gms (model/gms_friction.py, static maps only)
GMS_LENGTH = 31       # friction.gms_length
GMS_ELEMENTS = 32     # friction.gms_elements
VECTOR_LENGTH = 33

MODEL_LUGRE_FILM, MODEL_LUGRE, MODEL_STRIBECK, MODEL_COULOMB_VISCOUS = range(4)

# Stribeck shape exponent when zeta is read as the film exponent (Yanada & Sekikawa 2008 used 2)
FIXED_STRIBECK_EXPONENT = 2.0
FILM_EXPONENT = 2.0 / 3.0
# g must stay positive (form B with h -> 1); a floor far below any physical friction level
G_FLOOR = 1e-6


def friction_vector(params) -> np.ndarray:
    """Everything the compiled friction code needs from the rig parameters, as one float64 vector."""
    f = params.friction
    fp = np.zeros(VECTOR_LENGTH)
    for i, name in enumerate(FRICTION_PARAMETER_NAMES):
        fp[i] = float(getattr(f, name))
    fp[MODEL] = MODELS.index(f.model)
    fp[FILM_FORM] = FILM_FORMS.index(f.film_form)
    fp[ZETA_READING] = ZETA_READINGS.index(f.zeta_reading)
    fp[DWELL_VELOCITY] = f.dwell_velocity
    fp[ENABLED] = 1.0 if params.effects.cylinder_friction else 0.0
    fp[FILM_DYNAMICS] = 1.0 if params.effects.film_dynamics else 0.0
    fp[PRESSURE_FACTOR] = 1.0 if params.effects.pressure_factor else 0.0
    fp[KAPPA_P] = f.pressure_coefficient
    fp[REFERENCE_PRESSURE_SUM] = f.reference_pressure_sum
    fp[NEGATIVE_SCALE] = extension_parameter(params, "direction_asymmetric_friction", "negative_scale")
    fp[POSITION_GRADIENT] = extension_parameter(params, "position_dependent_friction", "gradient")
    fp[PRESSURE_COEFFICIENT] = extension_parameter(params, "pressure_dependent_friction", "coefficient")
    fp[DRIFT_RATE] = extension_parameter(params, "friction_drift", "rate")
    fp[PRESSURE_EFFECT_REFERENCE] = pressure_effect_reference(params)
    fp[RIPPLE_SINE] = extension_parameter(params, "position_periodic_friction", "sine")
    fp[RIPPLE_COSINE] = extension_parameter(params, "position_periodic_friction", "cosine")
    fp[RIPPLE_PERIOD] = extension_parameter(params, "position_periodic_friction", "period")
    fp[HYSTERESIS] = 1.0 if f.hysteresis == "gms" else 0.0
    fp[GMS_LENGTH] = f.gms_length
    fp[GMS_ELEMENTS] = f.gms_elements
    return fp


def with_parameters(fp: np.ndarray, values: dict[str, float]) -> np.ndarray:
    """A copy of a friction vector with some of the 13 parameters replaced (by name)."""
    out = np.array(fp, dtype=float, copy=True)
    for name, value in values.items():
        out[FRICTION_PARAMETER_NAMES.index(name)] = float(value)
    return out


def with_model(fp: np.ndarray, model: str | None = None, film_form: str | None = None,
               zeta_reading: str | None = None) -> np.ndarray:
    """A copy of a friction vector with another model choice."""
    out = np.array(fp, dtype=float, copy=True)
    if model is not None:
        out[MODEL] = MODELS.index(model)
    if film_form is not None:
        out[FILM_FORM] = FILM_FORMS.index(film_form)
    if zeta_reading is not None:
        out[ZETA_READING] = ZETA_READINGS.index(zeta_reading)
    return out


def initial_friction_state(fp: np.ndarray) -> np.ndarray:
    """(z, h, F_v) after a long dwell: no bristle deflection, no film, no viscous force."""
    return np.zeros(N_FRICTION_STATES)


# ---- compiled building blocks (shared by friction_rhs and the identification's batch simulator) ---------

@numba.njit(cache=True)
def film_steady_state(abs_v, fp):
    """h_ss(|v|) = K_f min(|v|, v_b)^e."""
    if fp[MODEL] != MODEL_LUGRE_FILM:
        return 0.0
    exponent = fp[ZETA] if fp[ZETA_READING] == 1.0 else FILM_EXPONENT
    vv = abs_v if abs_v < fp[VB] else fp[VB]
    if vv <= 0.0:
        return 0.0
    return fp[KF] * vv ** exponent


@numba.njit(cache=True)
def stribeck_level(abs_v, h, fp):
    """g(|v|, h): the sliding friction level the bristles relax to [N]."""
    shape = fp[ZETA] if fp[ZETA_READING] == 0.0 else FIXED_STRIBECK_EXPONENT
    s = math.exp(-((abs_v / fp[VSTR]) ** shape)) if abs_v > 0.0 else 1.0
    if fp[FILM_FORM] == 0.0:
        g = fp[FC] + ((1.0 - h) * fp[FS] - fp[FC]) * s
    else:
        g = (1.0 - h) * (fp[FC] + (fp[FS] - fp[FC]) * s)
    return g if g > G_FLOOR else G_FLOOR


@numba.njit(cache=True)
def film_time_constant(v, a, h, h_ss, fp):
    if abs(v) < fp[DWELL_VELOCITY]:
        return fp[TAU_H0]
    va = v * a
    if va > 0.0:
        return fp[TAU_HP]
    if va < 0.0:
        return fp[TAU_HN]
    return fp[TAU_HP] if h_ss >= h else fp[TAU_HN]


@numba.njit(cache=True)
def force_multiplier(v, x_p, t, p_A, p_B, fp):
    """Pressure factor times the friction extensions (1 when all are off)."""
    m = 1.0
    p_sum = p_A + p_B
    if fp[PRESSURE_FACTOR] != 0.0:
        m *= (1.0 + fp[KAPPA_P] * p_sum) / (1.0 + fp[KAPPA_P] * fp[REFERENCE_PRESSURE_SUM])
    if fp[NEGATIVE_SCALE] != 1.0:
        # smooth switch between extension (1) and retraction (negative_scale)
        m *= 1.0 + (fp[NEGATIVE_SCALE] - 1.0) * 0.5 * (1.0 - math.tanh(v / fp[DWELL_VELOCITY]))
    if fp[POSITION_GRADIENT] != 0.0:
        m *= 1.0 + fp[POSITION_GRADIENT] * x_p
    if fp[PRESSURE_COEFFICIENT] != 0.0:
        m *= 1.0 + fp[PRESSURE_COEFFICIENT] * (p_sum - fp[PRESSURE_EFFECT_REFERENCE])
    if fp[DRIFT_RATE] != 0.0:
        m *= 1.0 + fp[DRIFT_RATE] * t
    if fp[RIPPLE_SINE] != 0.0 or fp[RIPPLE_COSINE] != 0.0:
        # grooves, a gear mesh, cogging: friction periodic along the stroke
        w = 2.0 * math.pi * x_p / fp[RIPPLE_PERIOD]
        m *= 1.0 + fp[RIPPLE_SINE] * math.sin(w) + fp[RIPPLE_COSINE] * math.cos(w)
    return m


@numba.njit(cache=True)
def effective_film(v, h, fp):
    """The film thickness the friction level sees: the state, or h_ss when the film is quasi-static."""
    if fp[MODEL] != MODEL_LUGRE_FILM:
        return 0.0
    if fp[FILM_DYNAMICS] == 0.0:
        return film_steady_state(abs(v), fp)
    return h


@numba.njit(cache=True)
def static_friction(v, fp):
    """Static maps (stribeck, coulomb_viscous) before the multiplier."""
    sgn = math.tanh(v / fp[DWELL_VELOCITY])
    if fp[MODEL] == MODEL_COULOMB_VISCOUS:
        return fp[FC] * sgn + fp[K2] * v
    return stribeck_level(abs(v), 0.0, fp) * sgn + fp[K2] * v


@numba.njit(cache=True)
def friction_rhs(v, a, x_p, t, p_A, p_B, z, h, F_v, fp):
    """State derivatives and friction force: (dz, dh, dF_v, F_f); F_f resists positive velocity."""
    if fp[ENABLED] == 0.0:
        return 0.0, 0.0, 0.0, 0.0
    m = force_multiplier(v, x_p, t, p_A, p_B, fp)
    model = fp[MODEL]
    if model == MODEL_STRIBECK or model == MODEL_COULOMB_VISCOUS:
        return 0.0, 0.0, 0.0, m * static_friction(v, fp)
    abs_v = abs(v)
    dh = 0.0
    if model == MODEL_LUGRE_FILM and fp[FILM_DYNAMICS] != 0.0:
        h_ss = film_steady_state(abs_v, fp)
        dh = (h_ss - h) / film_time_constant(v, a, h, h_ss, fp)
    g = stribeck_level(abs_v, effective_film(v, h, fp), fp)
    dz = v - fp[K0] * abs_v * z / g
    dF_v = (fp[K2] * v - F_v) / fp[TC]
    return dz, dh, dF_v, m * (fp[K0] * z + fp[K1] * dz + F_v)


@numba.njit(cache=True)
def friction_step_exact(v, a, z, h, F_v, dt, fp):
    """Advance (z, h, F_v) over dt with the inputs frozen, exactly for each linear first-order ODE.

    For frozen v, each state obeys y' = (y_ss - y) / tau, so y(dt) = y_ss + (y - y_ss) exp(-dt / tau): stable
    for any k0 |v| / g * dt, where explicit Euler would diverge. h is advanced first and z sees the new film.
    """
    if fp[ENABLED] == 0.0 or fp[MODEL] == MODEL_STRIBECK or fp[MODEL] == MODEL_COULOMB_VISCOUS:
        return z, h, F_v
    abs_v = abs(v)
    if fp[MODEL] == MODEL_LUGRE_FILM and fp[FILM_DYNAMICS] != 0.0:
        h_ss = film_steady_state(abs_v, fp)
        tau = film_time_constant(v, a, h, h_ss, fp)
        h = h_ss + (h - h_ss) * math.exp(-dt / tau)
    if abs_v > 0.0:
        g = stribeck_level(abs_v, effective_film(v, h, fp), fp)
        rate = fp[K0] * abs_v / g
        z_ss = v / rate
        z = z_ss + (z - z_ss) * math.exp(-rate * dt)
    F_ss = fp[K2] * v
    F_v = F_ss + (F_v - F_ss) * math.exp(-dt / fp[TC])
    return z, h, F_v


def steady_state_friction(v: np.ndarray | float, fp: np.ndarray, x_p: float = 0.0, t: float = 0.0,
                          p_A: float = 0.0, p_B: float = 0.0) -> np.ndarray:
    """F_ss(v): the friction force after a long run at constant velocity v (the Stribeck curve)."""
    v = np.atleast_1d(np.asarray(v, dtype=float))
    out = np.empty_like(v)
    for i, vi in enumerate(v):
        out[i] = _steady_state(vi, fp, x_p, t, p_A, p_B)
    return out


def _steady_state(v: float, fp: np.ndarray, x_p: float, t: float, p_A: float, p_B: float) -> float:
    if fp[ENABLED] == 0.0:
        return 0.0
    m = force_multiplier.py_func(v, x_p, t, p_A, p_B, fp)
    if fp[MODEL] in (MODEL_STRIBECK, MODEL_COULOMB_VISCOUS):
        return m * static_friction.py_func(v, fp)
    if v == 0.0:
        return 0.0
    h = film_steady_state.py_func(abs(v), fp)
    g = stribeck_level.py_func(abs(v), h, fp)
    return m * (math.copysign(g, v) + fp[K2] * v)
