"""Analytic checks of the beam modes (model/beam.py): Euler–Bernoulli frequencies and mode shapes of uniform
beams (with a tip body), and the Timoshenko frequency equation."""
from __future__ import annotations

from typing import Callable

import numpy as np
from scipy.optimize import brentq

from .beam import BeamSectionProperties, Boundary


def euler_bernoulli_roots(boundary: Boundary, n: int, mass_ratio: float = 0.0,
                          inertia_ratio: float = 0.0) -> np.ndarray:
    """β_k L of a uniform Euler–Bernoulli beam: ω_k = (β_k L)² √(EI/(ρA L⁴)).

    clamped_free with an optional tip body: mass_ratio μ = m_t/(ρAL), inertia_ratio j = J_t/(ρAL³)
    (J_t about the tip). Roots of the 4×4 boundary determinant of C1 cosh + C2 sinh + C3 cos + C4 sin.
    """
    if boundary == "clamped_clamped" and (mass_ratio or inertia_ratio):
        raise ValueError("tip bodies need a free end (clamped_free)")

    def det(lam: float) -> float:
        # dimensionless x ∈ [0, 1]; columns: cosh, sinh, cos, sin and derivatives at ξ = 1 (β = λ)
        ch, sh, c, s = np.cosh(lam), np.sinh(lam), np.cos(lam), np.sin(lam)
        f0 = np.array([ch, sh, c, s])
        f1 = lam * np.array([sh, ch, -s, c])
        f2 = lam ** 2 * np.array([ch, sh, -c, -s])
        f3 = lam ** 3 * np.array([sh, ch, s, -c])
        rows = [np.array([1.0, 0.0, 1.0, 0.0]), np.array([0.0, 1.0, 0.0, 1.0])]   # v(0) = 0, v'(0)/λ = 0
        if boundary == "clamped_free":
            # EI v''(L) = ω² J_t v'(L), EI v'''(L) = −ω² m_t v(L); ω² ρA L⁴/EI = λ⁴
            rows += [f2 - lam ** 4 * inertia_ratio * f1, f3 + lam ** 4 * mass_ratio * f0]
        else:
            rows += [f0, f1]
        a = np.vstack(rows)
        return float(np.linalg.det(a) / (1.0 + ch) ** 2)

    return _scan_roots(det, 0.05, n, step=0.01)


def _scan_roots(func: Callable[[float], float], start: float, n: int, step: float,
                stop: float | None = None) -> np.ndarray:
    """The first n sign changes of func scanned from `start` in steps of `step`, refined by Brent."""
    roots, x, f = [], start, func(start)
    stop = start + 1e5 * step if stop is None else stop
    while len(roots) < n:
        x_next = x + step
        if x_next > stop:
            raise ValueError(f"found only {len(roots)} of {n} roots below {stop:g}")
        f_next = func(x_next)
        if f * f_next < 0.0:
            roots.append(brentq(func, x, x_next, xtol=1e-14 * max(1.0, abs(x)), rtol=1e-14))
        x, f = x_next, f_next
    return np.array(roots)


def euler_bernoulli_mode(boundary: Boundary, beta_l: float, x: np.ndarray, length: float,
                         derivative: int = 0) -> np.ndarray:
    """Classical mode φ = cosh βx − cos βx − σ(sinh βx − sin βx) (reference §3.2) or its derivative."""
    b = beta_l / length
    bl = beta_l
    if boundary == "clamped_free":
        sigma = (np.cosh(bl) + np.cos(bl)) / (np.sinh(bl) + np.sin(bl))
    else:
        sigma = (np.cosh(bl) - np.cos(bl)) / (np.sinh(bl) - np.sin(bl))
    z = b * np.asarray(x, dtype=float)
    d = derivative % 4
    ch, sh, c, s = np.cosh(z), np.sinh(z), np.cos(z), np.sin(z)
    # derivatives of (cosh − cos) and (sinh − sin), cycling with period 4
    first = [ch - c, sh + s, ch + c, sh - s][d]
    second = [sh - s, ch - c, sh + s, ch + c][d]
    return b ** derivative * (first - sigma * second)


def euler_bernoulli_frequencies(properties: BeamSectionProperties, boundary: Boundary, n: int,
                                tip_mass: float = 0.0, tip_inertia: float = 0.0) -> np.ndarray:
    """ω_k [rad/s] of the uniform Euler–Bernoulli beam (tip body: mass and inertia about the tip)."""
    rho_a, length = properties.mass_per_length, properties.length
    roots = euler_bernoulli_roots(boundary, n, tip_mass / (rho_a * length), tip_inertia / (rho_a * length ** 3))
    return roots ** 2 * np.sqrt(properties.bending_stiffness / (rho_a * length ** 4))


# ----------------------------------------------------------------- Timoshenko frequency equation

def timoshenko_frequencies(properties: BeamSectionProperties, boundary: Boundary, n: int) -> np.ndarray:
    """ω_k [rad/s] from the Timoshenko frequency equation (4×4 determinant of the exact solution).

    Below the cut-off ω² < κGA/(ρI): v = C1 cosh px + C2 sinh px + C3 cos sx + C4 sin sx with the
    matching ψ; clamped: v = ψ = 0; free: EI ψ' = 0 and κGA(v' − ψ) = 0.
    """
    ei, kga = properties.bending_stiffness, properties.shear_stiffness
    rho_a, rho_i, length = properties.mass_per_length, properties.rotary_inertia_per_length, properties.length
    cutoff = np.sqrt(kga / rho_i)

    def basis(w: float, x: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        a4, a2, a0 = kga * ei, w ** 2 * (kga * rho_i + rho_a * ei), rho_a * w ** 2 * (rho_i * w ** 2 - kga)
        root = np.sqrt(a2 ** 2 - 4.0 * a4 * a0)
        p = np.sqrt((-a2 + root) / (2.0 * a4))
        s = np.sqrt((a2 + root) / (2.0 * a4))
        rp = (kga * p ** 2 + rho_a * w ** 2) / (kga * p)
        qs = (rho_a * w ** 2 - kga * s ** 2) / (kga * s)
        ch, sh, c, si = np.cosh(p * x), np.sinh(p * x), np.cos(s * x), np.sin(s * x)
        v = np.array([ch, sh, c, si])
        dv = np.array([p * sh, p * ch, -s * si, s * c])
        psi = np.array([rp * sh, rp * ch, qs * si, -qs * c])
        dpsi = np.array([rp * p * ch, rp * p * sh, qs * s * c, qs * s * si])
        return v, dv, psi, dpsi

    def det(w: float) -> float:
        v0, _, psi0, _ = basis(w, 0.0)
        v1, dv1, psi1, dpsi1 = basis(w, length)
        if boundary == "clamped_free":
            rows = [v0, psi0, dpsi1, dv1 - psi1]   # EI ψ' = 0, κGA(v' − ψ) = 0
        else:
            rows = [v0, psi0, v1, psi1]
        scale = np.abs(np.vstack(rows)).max(axis=1, keepdims=True)
        return float(np.linalg.det(np.vstack(rows) / scale))

    w_eb = euler_bernoulli_frequencies(properties, boundary, 1)[0]
    return _scan_roots(det, 0.05 * w_eb, n, step=0.01 * w_eb, stop=cutoff * (1.0 - 1e-9))


__all__ = ["euler_bernoulli_frequencies", "euler_bernoulli_mode", "euler_bernoulli_roots", "timoshenko_frequencies"]
