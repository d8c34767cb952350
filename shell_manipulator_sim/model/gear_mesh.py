"""Gear-mesh ripple: a torque (force) that repeats with every tooth along the travel.

A gear between an actuator and its load transmits a torque whose meshing stiffness and friction change as each
tooth pair engages; a damaged or worn tooth makes that change large. Along the travel x (a shaft angle [rad], or
a rack's position [m]) with the travel per tooth P (the mesh period), the first harmonic is

    T_ripple(x) = a_s sin(2 pi x / P) + a_c cos(2 pi x / P)

(amplitude hypot(a_s, a_c), phase atan2(a_c, a_s)), an additional resisting torque in the actuator's balance,
read there like friction. The extension `gear_mesh_ripple` (model/extensions.py) holds a_s, a_c and P.
"""
from __future__ import annotations

import math

import numpy as np


def mesh_ripple(x: np.ndarray, period: float, sine: float, cosine: float) -> np.ndarray:
    """The ripple at travel x [rad or m]; zero without a gear (period 0)."""
    x = np.asarray(x, dtype=float)
    if period <= 0.0 or (sine == 0.0 and cosine == 0.0):
        return np.zeros_like(x)
    phase = 2.0 * math.pi * x / period
    return sine * np.sin(phase) + cosine * np.cos(phase)


def ripple_amplitude(sine: float, cosine: float) -> float:
    return math.hypot(sine, cosine)
