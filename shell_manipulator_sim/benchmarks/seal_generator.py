"""Emulated seal-bench sessions with a known reversal transient, written outside the model's code.

A pneumatic seal bench like the TU Delft one (msg_configs/imports/cylinder_seal_friction.yaml; rig terms
cylinder_seal): a rod stroked back and forth over `stroke` at one chamber (gauge) pressure per session, a force
cell on the rod. The force balance the data set defines, F_rod = A p + F_f + F_0, with the friction

    F_f = (F_0c + F_p p) * d(t) + k2 v

and d(t) the reversal transient, one of
* "gms": Maxwell-slip elements (N, break-away deflections spread over (0, L], equal weights), each sticking until
  it reaches its break-away deflection (Al-Bender, Lampaert & Swevers 2005, instantaneous slip);
* "lag": a first-order lag of the direction of motion in travel, d' = |v| (sign v - d) / L;
* "none": sign(v).

Everything is computed here in numpy, sample by sample, on a 1 kHz grid, then sampled at `rate` with white
noise on the three channels; nothing of model/ is used, so a refine that names the effect found it in the data.
"""
from __future__ import annotations

import math

import numpy as np

BORE = math.pi * 0.0125 ** 2          # the cylinder_seal rig terms' area


def _motion(duration: float, stroke: float, speed: float, dwell: float, rate: float):
    """Trapezoid-free strokes: constant speed out and back with short dwells (the bench's profile)."""
    t = np.arange(int(round(duration * rate))) / rate
    period = 2.0 * (stroke / speed + dwell)
    phase = np.mod(t, period)
    move = stroke / speed
    v = np.where(phase < move, speed, np.where(phase < move + dwell, 0.0,
                                               np.where(phase < 2 * move + dwell, -speed, 0.0)))
    # a smooth start and stop of each stroke (10 % of it), as a pneumatic drive gives
    ramp = 0.1 * move
    local = np.where(phase < move + dwell, phase, phase - move - dwell)
    shape = np.clip(np.minimum(local, move - local) / ramp, 0.0, 1.0)
    v = v * np.sin(0.5 * np.pi * shape) ** 2
    x = np.cumsum(v) / rate
    return t, x - x.min(), v


def _transient(v: np.ndarray, rate: float, kind: str, length: float, elements: int) -> np.ndarray:
    dx = v / rate
    out = np.empty(v.size)
    if kind == "none":
        return np.sign(v)
    if kind == "lag":
        d = 0.0
        for k in range(v.size):
            if v[k] != 0.0:          # exact for the step: d relaxes toward sign(v) over the travel |dx|
                target = math.copysign(1.0, v[k])
                d = target + (d - target) * math.exp(-abs(dx[k]) / length)
            out[k] = d
        return out
    delta = length * np.arange(1, elements + 1) / elements
    z = np.zeros(elements)
    for k in range(v.size):
        z = np.clip(z + dx[k], -delta, delta)
        out[k] = float(np.mean(z / delta))
    return out


def seal_session(pressure_bar: float, seed: int, kind: str = "gms", length: float = 3e-4, elements: int = 4,
                 coulomb: float = 2.0, pressure_slope: float = 0.0, viscous: float = 60.0, duration: float = 40.0,
                 stroke: float = 0.035, speed: float = 0.01, dwell: float = 0.3, rate: float = 100.0,
                 noise: dict | None = None) -> dict:
    """{signal: (t, values, unit)} of one session at `pressure_bar` gauge (pressure_slope in N/Pa)."""
    noise = {"piston_position": 1e-5, "pressure_rodless": 300.0, "external_force": 0.05, **(noise or {})}
    fine = 1000.0
    t, x, v = _motion(duration, stroke, speed, dwell, fine)
    p = pressure_bar * 1e5 * np.ones(t.size)
    d = _transient(v, fine, kind, length, elements)
    friction = (coulomb + pressure_slope * p) * d + viscous * v
    force = BORE * p + friction
    rng = np.random.default_rng(seed)
    step = int(round(fine / rate))
    ts = t[::step]
    out = {}
    for key, values, unit in (("piston_position", x, "m"), ("pressure_rodless", p, "Pa"),
                              ("external_force", force, "N")):
        sampled = values[::step] + noise[key] * rng.standard_normal(ts.size)
        out[key] = (ts, sampled, unit)
    return out


def session_signals(name: str, session: dict):
    """An in-memory refine session (refine.SessionSignals) of a generated session."""
    from ..io.bags import Series
    from ..refine import SessionSignals

    return SessionSignals(name, {k: Series(t, v, unit, "/" + k) for k, (t, v, unit) in session.items()})
