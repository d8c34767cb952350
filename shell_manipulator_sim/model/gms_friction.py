"""Friction hysteresis with non-local memory: the Generalized Maxwell-Slip model (Al-Bender, Lampaert & Swevers
2005, IEEE TAC 50(11)), as the presliding part of the static friction maps.

Switch: `friction.hysteresis` = "gms" (default "none": the static maps switch with the smooth sign
tanh(v / dwell_velocity)). Parameters: `friction.gms_length` L [m], the presliding length at which the last
element slips, and `friction.gms_elements` N [-].

N massless elements in parallel, element i (1..N) of weight 1/N and break-away deflection delta_i = L i / N, all
driven by the same displacement (v dt per sample). An element sticks (its deflection z_i follows x) until |z_i| reaches delta_i,
then slips at that deflection; its normalised force is w_i = z_i / delta_i in [-1, 1]. The friction is

    F = M(v, x, t, p) * ( g(|v|) * sum_i w_i / N * |tanh(v / dwell_velocity)|  +  k2 v )

with g the sliding level of the static map (coulomb_viscous: F_c; stribeck: the Stribeck curve) and M the
pressure factor and friction extensions of model/friction.py. This is the GMS with instantaneous slip (its
attraction rate C -> infinity) and the element saturation scaled by g(v)/F_c instead of a stiffness that stays
fixed: after a reversal the force follows the virgin curve sum_i min(|x - x_r| / delta_i, 1) / N (concave,
reaching full sliding after L of travel; for large N (s / L)(1 + ln(L / s))); a reversal from full sliding
follows twice it, -1 + 2 F_virgin(s / 2) (Masing's rule: full sliding again after 2 L), a partial reversal
leaves the elements that did not slip at their deflections (the non-local memory: an inner loop closes where it
started), and the loops are rate-independent. N = 1 is the elasto-plastic element (a linear rise over 2 L).

The elements restart undeflected at each session start (`reset`), as the other friction states do.
Vectorised by numba over the samples; one call per parameter set (the friction sessions cache it).
"""
from __future__ import annotations

import math

import numba
import numpy as np

from . import friction as fr
from .kernel_cache import ensure_fresh_kernel_cache

HYSTERESIS_LAWS = ("none", "gms")
MAX_ELEMENTS = 64


@numba.njit(cache=True)
def maxwell_slip_direction(v, dt, reset, length, elements):
    """sum_i w_i / N at every sample: the normalised element force (-1..1) that replaces sign(v). The elements
    are driven by the displacement v dt (the velocity the rest of the friction model sees, so that the sign of
    the drive is the sign of v)."""
    n = v.size
    out = np.empty(n)
    z = np.zeros(elements)
    delta = np.empty(elements)
    for i in range(elements):
        delta[i] = length * (i + 1) / elements
    for k in range(n):
        if reset[k]:
            for i in range(elements):
                z[i] = 0.0
        dx = v[k] * dt
        total = 0.0
        for i in range(elements):
            zi = z[i] + dx
            if zi > delta[i]:
                zi = delta[i]
            elif zi < -delta[i]:
                zi = -delta[i]
            z[i] = zi
            total += zi / delta[i]
        out[k] = total / elements
    return out


@numba.njit(cache=True)
def gms_force(fp, v, dt, reset):
    """F_raw of the static map with GMS presliding (before the multiplier M; see the module text)."""
    w = maxwell_slip_direction(v, dt, reset, fp[fr.GMS_LENGTH], int(fp[fr.GMS_ELEMENTS]))
    out = np.empty(v.size)
    coulomb = fp[fr.MODEL] == fr.MODEL_COULOMB_VISCOUS
    for k in range(v.size):
        level = fp[fr.FC] if coulomb else fr.stribeck_level(abs(v[k]), 0.0, fp)
        # |tanh(v / dwell_velocity)|: the static maps' regularisation near rest, kept so that L -> 0 is the map
        out[k] = level * w[k] * abs(math.tanh(v[k] / fp[fr.DWELL_VELOCITY])) + fp[fr.K2] * v[k]
    return out


def applies(fp: np.ndarray) -> bool:
    """True where the GMS law acts: switched on, on a static map (LuGre's bristles are its own presliding)."""
    return bool(fp[fr.HYSTERESIS] != 0.0 and fp[fr.MODEL] in (fr.MODEL_STRIBECK, fr.MODEL_COULOMB_VISCOUS))


def simulate(fp: np.ndarray, v: np.ndarray, dt: float, reset: np.ndarray | None = None) -> np.ndarray:
    """The friction force F_raw over a measured motion (velocity v on a uniform grid of step dt); `reset` marks
    session starts (default: the first sample)."""
    v = np.ascontiguousarray(v, dtype=float)
    if reset is None:
        reset = np.zeros(v.size, dtype=np.bool_)
        if v.size:
            reset[0] = True
    # the kernels read model/friction.py's slot numbers: a cache compiled against other ones is stale
    ensure_fresh_kernel_cache()
    if not 1 <= int(fp[fr.GMS_ELEMENTS]) <= MAX_ELEMENTS:
        raise ValueError(f"friction.gms_elements must be within 1..{MAX_ELEMENTS}")
    return gms_force(np.ascontiguousarray(fp, dtype=float), v, float(dt), np.ascontiguousarray(reset, dtype=np.bool_))
