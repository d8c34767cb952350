"""Synthetic seal-bench sessions written outside the model's code: a plain numpy LuGre seal, one effect added.

The sessions look like the TU Delft seal bench (../shared/data/cylinder_seal_friction, rig terms
`cylinder_seal`): a rod stroked between 0 and 35 mm at about 12 mm/s with smooth reversals, one gauge chamber
pressure held by a regulator (a small pressure swing with the direction of motion), the rod force
F_rod = F_f + A p recorded at 100 Hz with white noise on every channel. The friction F_f is a LuGre seal
(Canudas de Wit et al. 1995) integrated here at 1 kHz,

    g(v) = F_c(p) + (F_s(p) - F_c(p)) exp(-(v / v_s)^2),   dz/dt = v - sigma0 |v| z / g(v),
    F_f = sigma0 z + sigma1 dz/dt + sigma2 v,              F_c(p) = F_c0 + c_p p  (F_s scales alike),

so that refine (which knows none of this code) meets the structure of a real seal. One effect at a time
(`EFFECTS`): a friction ripple along the stroke, a delay or a first-order low-pass of the force channel,
friction that differs between the directions, friction drifting over the session, and Generalized
Maxwell-Slip hysteresis (Al-Bender, Lampaert & Swevers 2005: N elastoplastic elements in parallel, here in
place of the LuGre bristle).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

AREA = math.pi * 0.0125 ** 2          # the bench's bore (cylinder_seal rig terms: area_rodless = -A)
RATE_HZ = 100.0                       # the logger's rate
SIM_HZ = 1000.0                       # the seal's integration rate
STROKE = 0.035                        # m
SPEED = 0.012                         # m/s
REVERSAL_S = 0.6                      # duration of a smooth reversal (raised-cosine velocity)
NOISE = {"piston_position": 1.0e-6, "pressure_rodless": 150.0, "external_force": 0.03}   # SI, white


@dataclass(frozen=True)
class Seal:
    """LuGre seal parameters (SI) at gauge pressure p: F_c = F_c0 + c_p p, F_s = ratio_s F_c."""

    F_c0: float = 1.5
    c_p: float = 5.0e-6          # N/Pa: 0.5 N per bar
    ratio_s: float = 1.35
    v_s: float = 2.0e-3
    sigma0: float = 2.0e4
    sigma1: float = 20.0
    sigma2: float = 60.0


EFFECTS = ("clean", "ripple", "delay", "filter", "asymmetry", "drift", "gms")


def motion(duration: float, rng: np.random.Generator, speed_factor: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """(t, v) at SIM_HZ: strokes at speed_factor x SPEED (+-8 % per stroke) with raised-cosine reversals, x within
    [0, STROKE]."""
    t = np.arange(0.0, duration, 1.0 / SIM_HZ)
    v = np.zeros_like(t)
    k, direction = 0, 1.0
    while k < t.size:
        speed = speed_factor * SPEED * (1.0 + rng.uniform(-0.08, 0.08))
        ramp = int(REVERSAL_S / 2 * SIM_HZ)
        travel = int((STROKE / speed - REVERSAL_S / 2) * SIM_HZ)
        shape = np.r_[0.5 - 0.5 * np.cos(np.linspace(0, np.pi, ramp)), np.ones(travel),
                      0.5 + 0.5 * np.cos(np.linspace(0, np.pi, ramp))]
        n = min(shape.size, t.size - k)
        v[k:k + n] = direction * speed * shape[:n]
        k += n
        direction = -direction
    return t, v


def lugre(v: np.ndarray, p: np.ndarray, seal: Seal, dt: float) -> np.ndarray:
    """LuGre friction force over the motion (explicit Euler at dt; the bristle's time constant g / (sigma0 |v|)
    is 10 ms or more here)."""
    out = np.empty_like(v)
    z = 0.0
    for k in range(v.size):
        f_c = seal.F_c0 + seal.c_p * p[k]
        g = f_c + (seal.ratio_s - 1.0) * f_c * math.exp(-(v[k] / seal.v_s) ** 2)
        dz = v[k] - seal.sigma0 * abs(v[k]) * z / g
        z += dz * dt
        out[k] = seal.sigma0 * z + seal.sigma1 * dz + seal.sigma2 * v[k]
    return out


def gms(v: np.ndarray, p: np.ndarray, seal: Seal, dt: float, elements: int = 4) -> np.ndarray:
    """Generalized Maxwell-Slip friction: `elements` elastoplastic elements (stiffness k_i, slip level W_i g(v)
    share) sliding when their spring force reaches their level, plus the viscous term; non-local memory
    (nested loops) that a single LuGre bristle lacks."""
    shares = np.linspace(1.0, 2.0, elements)
    shares /= shares.sum()
    stiff = seal.sigma0 * np.geomspace(0.3, 3.0, elements) / elements * 2.0
    z = np.zeros(elements)
    out = np.empty_like(v)
    for k in range(v.size):
        f_c = seal.F_c0 + seal.c_p * p[k]
        g = f_c + (seal.ratio_s - 1.0) * f_c * math.exp(-(v[k] / seal.v_s) ** 2)
        z += v[k] * dt
        limit = shares * g / stiff
        z = np.clip(z, -limit, limit)
        out[k] = float(np.sum(stiff * z)) + seal.sigma2 * v[k]
    return out


def _lowpass(x: np.ndarray, tau: float, dt: float) -> np.ndarray:
    a = dt / (tau + dt)
    y = np.empty_like(x)
    acc = x[0]
    for k in range(x.size):
        acc += a * (x[k] - acc)
        y[k] = acc
    return y


def seal_session(name: str, pressure_bar: float, seed: int, effect: str = "clean", magnitude: float = 0.0,
                 duration: float = 40.0, seal: Seal | None = None, speed_factor: float = 1.0):
    """One session as refine.SessionSignals (piston_position [m], pressure_rodless [Pa], external_force [N]).
    `effect` of EFFECTS with its magnitude: ripple (relative amplitude; period 6 mm), delay [s], filter (time
    constant [s]), asymmetry (retraction friction / extension friction), drift [1/s], gms (ignored);
    `speed_factor` scales the stroke speed (another profile)."""
    from ..io.bags import Series
    from ..refine import SessionSignals

    if effect not in EFFECTS:
        raise ValueError(f"effect {effect!r}: one of {', '.join(EFFECTS)}")
    seal = seal or Seal()
    rng = np.random.default_rng(seed)
    dt = 1.0 / SIM_HZ
    t, v = motion(duration, rng, speed_factor)
    x = np.cumsum(v) * dt
    p0 = pressure_bar * 1e5
    # the regulator holds the pressure; the chamber volume change with the motion swings it a little
    p = p0 * (1.0 - 0.004 * v / SPEED) + _lowpass(rng.normal(0.0, 0.002 * p0, t.size), 0.5, dt)
    friction = gms(v, p, seal, dt) if effect == "gms" else lugre(v, p, seal, dt)
    if effect == "ripple":
        friction = friction * (1.0 + magnitude * np.sin(2.0 * np.pi * x / RIPPLE_PERIOD + 0.7))
    elif effect == "asymmetry":
        friction = friction * (1.0 + (magnitude - 1.0) * 0.5 * (1.0 - np.tanh(v / 1e-3)))
    elif effect == "drift":
        friction = friction * (1.0 + magnitude * t)
    force = friction + AREA * p
    if effect == "delay":
        force = np.interp(t - magnitude, t, force)
    elif effect == "filter":
        force = _lowpass(force, magnitude, dt)
    step = int(round(SIM_HZ / RATE_HZ))
    ts = t[::step]
    series = {}
    for key, values in (("piston_position", x), ("pressure_rodless", p), ("external_force", force)):
        recorded = values[::step] + rng.normal(0.0, NOISE[key], ts.size)
        series[key] = Series(ts.copy(), recorded, {"piston_position": "m", "pressure_rodless": "Pa"}.get(key, "N"))
    return SessionSignals(name, series)


RIPPLE_PERIOD = 0.006          # m: a groove pitch of the seal housing
