"""Hub–beam benchmark (model-reference.md §3.3, §3.6, validation case V1): a flexible beam on a rotating hub.

Coordinates (θ, q): hub angle from the global X axis and the beam's modal coordinates. With the invariants
of `beam_floating.FloatingBeamMatrices` (J(q) = J_hub + J + 2 f_cᵀq + qᵀ(M_soft − D)q, b(q) = S + Wᵀq):

    [ J(q)   b(q)ᵀ ] [θ̈]   [ τ − θ̇ J'(q)·q̇ − q̇ᵀW q̇ − ∂V/∂θ                          ]
    [ b(q)   M     ] [q̈] = [ θ̇²(f_c + (M_soft − D)q) + θ̇(W − Wᵀ)q̇ − K q − C q̇ − ∂V/∂q ]

(reference §3.3 for a plain beam: f_c = W = 0). V is gravity in a vertical plane (global Y up):
V = g(sin θ p̄_x + cos θ p̄_y). With `stiffening=False` D = G = 0 (zero-order model) and the beam loses its
stiffness once θ̇ exceeds the first bending frequency. The spin-up of §3.6 prescribes θ(t) instead.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from .beam import AttachedBody, BeamModes, BeamSectionProperties, Theory, beam_modes
from .beam_floating import FloatingBeamMatrices, floating_frame_matrices


def hong_cai_beam(shear_modulus_ratio: float = 1.0 / 2.6, shear_factor: float = 5.0 / 6.0) -> BeamSectionProperties:
    """The spin-up benchmark beam (reference §3.6): L = 8 m, aluminium-like, slender (r² ≈ 1.8e-6).

    Only E, ρ, A, I are published; G = E/2.6 (ν = 0.3) and κ = 5/6 matter only for `theory="timoshenko"`.
    """
    e = 6.8952e10
    return BeamSectionProperties(length=8.0, youngs_modulus=e, shear_modulus=e * shear_modulus_ratio,
                                 density=2766.67, area=7.2968e-5, inertia=8.2189e-9, shear_factor=shear_factor)


def spin_up_profile(t: float, omega0: float, ramp_time: float = 15.0) -> tuple[float, float, float]:
    """θ, θ̇, θ̈ of θ̇(t) = (Ω0/T)[t − (T/2π) sin(2πt/T)] for t ≤ T, then Ω0 (Kane–Ryan–Banerjee type)."""
    T = ramp_time
    if t <= T:
        w = 2.0 * np.pi / T
        theta = omega0 / T * (0.5 * t * t + (np.cos(w * t) - 1.0) / w ** 2)
        return theta, omega0 / T * (t - np.sin(w * t) / w), omega0 / T * (1.0 - np.cos(w * t))
    return 0.5 * omega0 * T + omega0 * (t - T), omega0, 0.0


@dataclass(frozen=True, eq=False)
class HubBeam:
    """A rigid hub (inertia hub_inertia about its axis) carrying one floating beam."""

    modes: BeamModes
    frame: FloatingBeamMatrices
    hub_inertia: float = 0.0
    gravity: float = 0.0            # > 0: the beam swings in a vertical plane (global Y up)

    @property
    def n_modes(self) -> int:
        return self.frame.n_modes

    def tip_deflection(self, q: np.ndarray) -> np.ndarray:
        """v(L) for q of shape (n,) or (n, k)."""
        return self.modes.v(self.modes.length) @ q

    # --- pieces of the equations of motion
    def _inertia(self, q: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        f = self.frame
        j = self.hub_inertia + f.rotational_inertia + 2.0 * f.centrifugal_load @ q + q @ (f.softening - f.stiffening_centrifugal) @ q
        dj = 2.0 * f.centrifugal_load + 2.0 * (f.softening - f.stiffening_centrifugal) @ q
        return j, dj, f.rotation_coupling + f.gyroscopic.T @ q

    def _gravity(self, theta: float, q: np.ndarray) -> tuple[float, np.ndarray]:
        """∂V/∂θ and ∂V/∂q of V = g (sin θ p̄_x + cos θ p̄_y)."""
        if self.gravity == 0.0:
            return 0.0, np.zeros_like(q)
        f = self.frame
        p = f.first_moment + f.translation_coupling @ q - 0.5 * np.array(
            [q @ f.stiffening_axial @ q, q @ f.stiffening_lateral @ q])
        dp = f.translation_coupling - np.vstack([f.stiffening_axial @ q, f.stiffening_lateral @ q])
        s, c = np.sin(theta), np.cos(theta)
        return self.gravity * (c * p[0] - s * p[1]), self.gravity * (s * dp[0] + c * dp[1])

    def _elastic_force(self, theta: float, theta_dot: float, q: np.ndarray, q_dot: np.ndarray) -> np.ndarray:
        f = self.frame
        _, dv_dq = self._gravity(theta, q)
        return (0.5 * theta_dot ** 2 * self._inertia(q)[1] + theta_dot * (f.gyroscopic - f.gyroscopic.T) @ q_dot
                - f.modal_stiffness @ q - f.modal_damping @ q_dot - dv_dq)

    def rhs_prescribed(self, t: float, y: np.ndarray, motion: Callable[[float], tuple[float, float, float]]) -> np.ndarray:
        """State y = (q, q̇); the hub follows motion(t) -> (θ, θ̇, θ̈)."""
        n = self.n_modes
        q, q_dot = y[:n], y[n:]
        theta, theta_dot, theta_ddot = motion(t)
        _, _, b = self._inertia(q)
        rhs = self._elastic_force(theta, theta_dot, q, q_dot) - b * theta_ddot
        return np.concatenate([q_dot, np.linalg.solve(self.frame.modal_mass, rhs)])

    def rhs_free(self, t: float, y: np.ndarray, torque: Callable[[float, np.ndarray], float] | None = None) -> np.ndarray:
        """State y = (θ, q, θ̇, q̇); the hub is driven by torque(t, y) (default 0)."""
        n = self.n_modes
        theta, q, theta_dot, q_dot = y[0], y[1:n + 1], y[n + 1], y[n + 2:]
        j, dj, b = self._inertia(q)
        dv_dtheta, _ = self._gravity(theta, q)
        tau = 0.0 if torque is None else torque(t, y)
        mass = np.block([[np.array([[j]]), b[None, :]], [b[:, None], self.frame.modal_mass]])
        force = np.concatenate([[tau - theta_dot * dj @ q_dot - q_dot @ self.frame.gyroscopic @ q_dot - dv_dtheta],
                                self._elastic_force(theta, theta_dot, q, q_dot)])
        acc = np.linalg.solve(mass, force)
        return np.concatenate([[theta_dot], q_dot, acc])

    def energy(self, y: np.ndarray) -> float:
        """T + V of the free system, state (θ, q, θ̇, q̇)."""
        n = self.n_modes
        theta, q, theta_dot, q_dot = y[0], y[1:n + 1], y[n + 1], y[n + 2:]
        f = self.frame
        potential = 0.5 * q @ f.modal_stiffness @ q
        if self.gravity:
            p = f.first_moment + f.translation_coupling @ q - 0.5 * np.array(
                [q @ f.stiffening_axial @ q, q @ f.stiffening_lateral @ q])
            potential += self.gravity * (np.sin(theta) * p[0] + np.cos(theta) * p[1])
        return 0.5 * self.hub_inertia * theta_dot ** 2 + f.kinetic_energy(theta_dot, q, q_dot) + potential

    def angular_momentum(self, y: np.ndarray) -> float:
        """∂T/∂θ̇, conserved without torque and gravity."""
        n = self.n_modes
        q, theta_dot, q_dot = y[1:n + 1], y[n + 1], y[n + 2:]
        j, _, b = self._inertia(q)
        return float(j * theta_dot + b @ q_dot)


def hub_beam(properties: BeamSectionProperties, n_modes: int = 3, theory: Theory = "euler_bernoulli",
             stiffening: bool = True, n_elements: int = 16, root_radius: float = 0.0, hub_inertia: float = 0.0,
             tip: AttachedBody | None = None, damping_ratio: float = 0.0, gravity: float = 0.0) -> HubBeam:
    """A hub–beam from a section: cantilever modes, floating-frame matrices, optional tip body."""
    modes = beam_modes(properties, "clamped_free", n_modes, theory, n_elements, bodies=(tip,) if tip else ())
    return HubBeam(modes, floating_frame_matrices(modes, root_radius, stiffening, damping_ratio), hub_inertia, gravity)


@dataclass(frozen=True, eq=False)
class SpinUpResult:
    t: np.ndarray
    q: np.ndarray                 # (n, k)
    tip_deflection: np.ndarray    # (k,) v(L) in the rotating frame [m]
    diverged: bool                # |tip| passed divergence_limit (integration stopped there)
    nfev: int


def simulate_spin_up(model: HubBeam, omega0: float, duration: float, ramp_time: float = 15.0,
                     output_step: float = 0.01, divergence_limit: float = 1.0e3, rtol: float = 1e-8,
                     atol: float = 1e-10) -> SpinUpResult:
    """Prescribed spin-up of reference §3.6 from rest; stops early if |tip| exceeds divergence_limit [m]."""
    n = model.n_modes
    tip_row = model.modes.v(model.modes.length)

    def motion(t: float) -> tuple[float, float, float]:
        return spin_up_profile(t, omega0, ramp_time)

    def blown_up(t, y, *_):
        return divergence_limit - abs(tip_row @ y[:n])

    blown_up.terminal = True
    t_eval = np.arange(0.0, duration + 0.5 * output_step, output_step)
    sol = solve_ivp(model.rhs_prescribed, (0.0, duration), np.zeros(2 * n), method="DOP853", t_eval=t_eval,
                    args=(motion,), events=blown_up, rtol=rtol, atol=atol)
    if sol.status == -1:
        raise RuntimeError(f"spin-up integration failed at t = {sol.t[-1]:.3f} s: {sol.message}")
    t, q = sol.t, sol.y[:n]
    diverged = bool(sol.status == 1)
    if diverged:                      # end the record at the crossing itself
        t = np.append(t, sol.t_events[0][0])
        q = np.column_stack([q, sol.y_events[0][0][:n]])
    return SpinUpResult(t, q, tip_row @ q, diverged, int(sol.nfev))


__all__ = ["HubBeam", "SpinUpResult", "hong_cai_beam", "hub_beam", "simulate_spin_up", "spin_up_profile"]
