"""Beams in a floating frame: the modal invariants with the arc-length term (dynamic stiffening), point
kinematics to second order, and the rig's four beams as the seed's component modes.

Design note (model-reference.md §3, §7.1, §9.3; the modes: model/beam.py)
=========================================================================

*Floating frame.* A beam lies along the x axis of a planar frame that rotates by θ about the frame origin
(the hub axis) and translates with velocity V (frame components); the beam root sits at signed radius a on
that axis. A point of the beam at x moves to (a + x + u_x, v) with the arc-length shortening
u_x = −½ qᵀH(x)q, H(x) = ∫₀ˣ Φ_v'ᵀΦ_v' dξ (slope of the centre line, also for Timoshenko). An attached
body at x_A with offset e rotates with the section (ψ) to second order. To second order in (q, q̇):

    T = ½m|V|² + Vᵀ[L̄ q̇ − (qᵀG_x q̇, qᵀG_y q̇)] + θ̇ (V_y p̄_x − V_x p̄_y)
        + ½θ̇² [J + 2 f_cᵀq + qᵀ(M_soft − D) q] + θ̇ (Sᵀq̇ + qᵀW q̇) + ½ q̇ᵀM q̇
    p̄ = first_moment + L̄ q − ½(qᵀG_x q, qᵀG_y q)          (mass-weighted position, Σ m p)
    U = ½ qᵀK q − (body force f per unit mass, frame components): − fᵀ p̄

so the geometric stiffness of reference §3.3 is K_geo = θ̇² D + f_x G_x + f_y G_y, with
f = Aᵀg − (frame acceleration) and, for a plain beam with a tip mass, D = ∫N_c Φ'ᵀΦ' dx and
G_x = ∫[ρA(L−x) + m_t] Φ'ᵀΦ' dx. `FloatingBeamMatrices` holds every invariant as a plain numpy array
(M, K, C, S, W, f_c, M_soft, D, G_x, G_y, L̄, m, first moment, J). `stiffening=False` drops the arc-length
term (H ≡ 0: D, G_x and the H part of W vanish), i.e. the zero-order model of `effects.dynamic_stiffening`.
W and f_c are non-zero only for bodies offset sideways from the beam axis.
A beam that points toward the axis (beam 4) is described in its mirror frame: root radius a = −x_root and
angle θ' = −θ (generalised force on θ changes sign); v stays along the frame y axis.

*Rig frame as one reduced flexible body (§9.3 "Better"; for the integration).* The welds Φ1–Φ5 disappear if
the welded frame (hubs, beams 1–4, ramming mass and shell) is one body:
1. Floating frame = hub 1 (X, Y, Z, θ). Build a 3-D frame FE from the element matrices here, 6 DOF per node:
   `timoshenko_element_matrices` in both bending planes (I_z for deflection along frame y; I_y for deflection
   along x of beam 3 and along z of beams 1, 2, 4), `rod_element_matrices` for the axial rod (EA, ρA) and
   St-Venant torsion (GJ, ρI_p; the 100×60×5 tube has J ≈ 1.8e-6 m⁴ by Bredt, not yet a rig parameter).
   Hubs are rigid links from the journal centre to the arm root; the ramming mass + shell is a node body
   with its offset and inertia on the tip of beam 4 (`combine_bodies`).
2. Reduce by Craig–Bampton: hub 1 fixed; interface = hub 2 (3 translations + rotation about the journal
   axis; its tilts stay locked to hub 1's, which is the seed's "misalignment neglected"). The 4 constraint
   modes make hub 2's displacement relative to hub 1 a coordinate of its own, so the two journals get
   different eccentricities through the real frame compliance (it is soft: the torsion of beams 1, 2 and the
   bending of beam 3 give roughly 1e5–1e6 N/m between the hubs, far below the contact stiffness), and the
   right hub can fly free inside its clearance. Keep 6–10 fixed-interface modes plus one static attachment
   mode for the cylinder force at B (large and concentrated), orthogonalised. Rigid tilts of the whole
   frame are then not needed.
3. Invariants: the same sums as `floating_frame_matrices` forms, over mass points (element Gauss points and bodies),
   each with reference position P, linear displacement L, second-order terms Q (arc length and turning
   offsets) and rotation R, now in 3-D; K_geo element by element from the axial forces of the rigid-body
   load cases (θ̇², f_x, f_y), as `BeamFE.geometric_stiffness` does for one beam. With θ̇ ≤ 2.5 rad/s and
   structural modes above 50 Hz the stiffening and qᵀ(M − D)q are small, so M can be frozen.
Needed from the body at run time: the displacement, Jacobian and rotation (`point_kinematics` form) of the
journal centres (hub 1: rigid; hub 2: its interface coordinates), of B (beam 1, frame-local (0.34, 0.09):
beam coordinate 0.34 − arm_root_x, offset 0.09), of the lumped mass (tip of beam 4) and the strain rows at
mid-span of beams 1 and 2 (`BeamModes.strain_row`). The 3-D frame and its reduction are built in
model/flexible_frame.py (from the element matrices here; hub tilts locked, see its note); `rig_beams` still
gives the seed's per-beam component modes (beams 1, 2, 4 cantilevers, beam 3 clamped–clamped in both bending
planes) with their floating-frame matrices, for comparison.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .beam import GAUSS_W, GAUSS_X, AttachedBody, BeamModes, BeamSectionProperties, Theory, beam_modes, combine_bodies

if TYPE_CHECKING:
    from ..params import RigParams


@dataclass(frozen=True, eq=False)
class PointKinematics:
    """A material point of the beam (or a body on it) in the floating frame, to second order in q.

    position p = P + L q + ½(qᵀQx q, qᵀQy q); rotation of its section = R q. The Jacobian ∂p/∂q is
    L + [qᵀQx; qᵀQy]; a force F (frame components) gives the generalised force (∂p/∂q)ᵀF.
    """

    P: np.ndarray       # (2,)
    L: np.ndarray       # (2, n)
    Qx: np.ndarray      # (n, n)
    Qy: np.ndarray      # (n, n)
    R: np.ndarray       # (n,)

    def position(self, q: np.ndarray) -> np.ndarray:
        return self.P + self.L @ q + 0.5 * np.array([q @ self.Qx @ q, q @ self.Qy @ q])

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        return self.L + np.vstack([self.Qx @ q, self.Qy @ q])


def point_kinematics(modes: BeamModes, x: float, offset: tuple[float, float] = (0.0, 0.0),
                     root_radius: float = 0.0, stiffening: bool = True) -> PointKinematics:
    """Kinematics of the point at beam coordinate x and offset (e_x, e_y) from the section centre.

    The offset turns with the section: (e_x cos ψ − e_y sin ψ, e_x sin ψ + e_y cos ψ) to second order.
    """
    ex, ey = offset
    phi_v, psi = modes.v(x), modes.psi(x)
    h = modes.arc_length_matrix(x) if stiffening else np.zeros((modes.n_modes,) * 2)
    pp = np.outer(psi, psi)
    return PointKinematics(P=np.array([root_radius + x + ex, ey]),
                           L=np.vstack([-ey * psi, phi_v + ex * psi]),
                           Qx=-h - ex * pp, Qy=-ey * pp, R=psi)


@dataclass(frozen=True, eq=False)
class FloatingBeamMatrices:
    """Invariants of one beam (with its bodies) in a rotating, translating planar frame (design note).

    All arrays are plain float64 numpy (n = number of modes) for use in a compiled RHS.
    """

    n_modes: int
    root_radius: float
    stiffening: bool
    frequencies: np.ndarray         # (n,) rad/s, non-rotating
    mass: float                     # m: beam + bodies
    first_moment: np.ndarray        # (2,) Σ m P (frame components, about the rotation axis)
    rotational_inertia: float       # J: about the rotation axis, incl. rotary inertia and body inertias
    modal_mass: np.ndarray          # M (n, n), incl. rotary inertia
    modal_stiffness: np.ndarray     # K (n, n)
    modal_damping: np.ndarray       # C (n, n)
    translation_coupling: np.ndarray   # L̄ (2, n) = Σ m L: first moment of the modes (gravity load L̄ᵀf)
    rotation_coupling: np.ndarray      # S (n,)
    gyroscopic: np.ndarray             # W (n, n), T ∋ θ̇ qᵀW q̇ (0 without sideways body offsets)
    centrifugal_load: np.ndarray       # f_c (n,), T ∋ θ̇² f_cᵀq (0 without sideways body offsets)
    softening: np.ndarray              # M_soft (n, n) = Σ m LᵀL: centrifugal softening
    stiffening_centrifugal: np.ndarray  # D (n, n) = ∫N_c Φ'ᵀΦ' dx (+ body terms), per unit θ̇²
    stiffening_axial: np.ndarray       # G_x (n, n) = ∫[ρA(L−x)+m_t] Φ'ᵀΦ' dx, per unit axial body force
    stiffening_lateral: np.ndarray     # G_y (n, n), per unit lateral body force (bodies with offsets only)

    def geometric_stiffness(self, theta_dot: float, body_force: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
        """K_geo = θ̇² D + f_x G_x + f_y G_y; f = gravity − frame acceleration, frame components [m/s²]."""
        return (theta_dot ** 2 * self.stiffening_centrifugal + body_force[0] * self.stiffening_axial
                + body_force[1] * self.stiffening_lateral)

    def tangent_stiffness(self, theta_dot: float, body_force: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
        """Stiffness of the q equation: K + K_geo − θ̇² M_soft."""
        return self.modal_stiffness + self.geometric_stiffness(theta_dot, body_force) - theta_dot ** 2 * self.softening

    def rotating_frequencies(self, theta_dot: float) -> np.ndarray:
        """Natural frequencies [rad/s] of the q equation at constant spin rate (prescribed hub)."""
        k = self.tangent_stiffness(theta_dot)
        g = theta_dot * (self.gyroscopic.T - self.gyroscopic)
        n = self.n_modes
        a = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(self.modal_mass, k),
                                                      -np.linalg.solve(self.modal_mass, g)]])
        lam = np.linalg.eigvals(a)
        return np.sort(np.abs(lam.imag[lam.imag > 0.0]))

    def kinetic_energy(self, theta_dot: float, q: np.ndarray, q_dot: np.ndarray,
                       velocity: tuple[float, float] = (0.0, 0.0)) -> float:
        """T of the design note (frame velocity V in frame components)."""
        vx, vy = velocity
        gx, gy = self.stiffening_axial, self.stiffening_lateral
        p_bar = self.first_moment + self.translation_coupling @ q - 0.5 * np.array([q @ gx @ q, q @ gy @ q])
        moving = self.translation_coupling @ q_dot - np.array([q @ gx @ q_dot, q @ gy @ q_dot])
        return float(0.5 * self.mass * (vx ** 2 + vy ** 2) + vx * moving[0] + vy * moving[1]
                     + theta_dot * (vy * p_bar[0] - vx * p_bar[1])
                     + 0.5 * theta_dot ** 2 * (self.rotational_inertia + 2.0 * self.centrifugal_load @ q
                                               + q @ (self.softening - self.stiffening_centrifugal) @ q)
                     + theta_dot * (self.rotation_coupling @ q_dot + q @ self.gyroscopic @ q_dot)
                     + 0.5 * q_dot @ self.modal_mass @ q_dot)

    def arrays(self) -> dict[str, np.ndarray]:
        """All invariants as a flat dict of float64 arrays (scalars as 0-d arrays) for compiled code."""
        out = {}
        for name in ("frequencies", "first_moment", "modal_mass", "modal_stiffness", "modal_damping",
                     "translation_coupling", "rotation_coupling", "gyroscopic", "centrifugal_load", "softening",
                     "stiffening_centrifugal", "stiffening_axial", "stiffening_lateral"):
            out[name] = np.ascontiguousarray(getattr(self, name), dtype=np.float64)
        for name in ("mass", "rotational_inertia", "root_radius"):
            out[name] = np.array(getattr(self, name), dtype=np.float64)
        return out


@dataclass(frozen=True, eq=False)
class _MassPoints:
    m: np.ndarray    # (N,) translational mass
    j: np.ndarray    # (N,) rotary inertia
    P: np.ndarray    # (N, 2)
    L: np.ndarray    # (N, 2, n)
    Qx: np.ndarray   # (N, n, n)
    Qy: np.ndarray   # (N, n, n)
    R: np.ndarray    # (N, n)


def _mass_points(modes: BeamModes, root_radius: float, stiffening: bool) -> _MassPoints:
    """The beam as Gauss-point masses (ρA w, ρI w) plus its attached bodies, each with its kinematics."""
    fe, n = modes.fe, modes.n_modes
    x, w = fe.gauss_points()
    phi_v, psi = modes.v(x), modes.psi(x)
    if stiffening:
        # H at every Gauss point: cumulative element integrals plus the partial integral in the element
        lengths = np.diff(fe.nodes)
        element, xi = fe.locate(x)
        h_elem = np.zeros((fe.n_elements + 1, n, n))
        for e, l in enumerate(lengths):
            pts = fe.nodes[e] + l * GAUSS_X
            s = modes.dv(pts)
            h_elem[e + 1] = h_elem[e] + np.einsum("g,gi,gj->ij", GAUSS_W * l, s, s)
        h = np.empty((x.size, n, n))
        for g in range(x.size):
            e, l = element[g], lengths[element[g]]
            pts = fe.nodes[e] + xi[g] * l * GAUSS_X
            s = modes.dv(pts)
            h[g] = h_elem[e] + np.einsum("k,ki,kj->ij", GAUSS_W * xi[g] * l, s, s)
    else:
        h = np.zeros((x.size, n, n))
    points = [_MassPoints(m=fe.properties.mass_per_length * w, j=fe.rotary_inertia_per_length * w,
                          P=np.column_stack([root_radius + x, np.zeros_like(x)]),
                          L=np.stack([np.zeros_like(phi_v), phi_v], axis=1),
                          Qx=-h, Qy=np.zeros_like(h), R=psi)]
    for body in fe.bodies:
        k = point_kinematics(modes, body.position, body.offset, root_radius, stiffening)
        points.append(_MassPoints(m=np.array([body.mass]), j=np.array([body.inertia]), P=k.P[None],
                                  L=k.L[None], Qx=k.Qx[None], Qy=k.Qy[None], R=k.R[None]))
    return _MassPoints(*(np.concatenate([getattr(p, f) for p in points])
                         for f in ("m", "j", "P", "L", "Qx", "Qy", "R")))


def floating_frame_matrices(modes: BeamModes, root_radius: float = 0.0, stiffening: bool = True,
                            damping_ratio: float = 0.0) -> FloatingBeamMatrices:
    """Modal invariants of a beam in a floating frame; `stiffening=False` is the zero-order model."""
    p = _mass_points(modes, root_radius, stiffening)
    m, j, P, L, Qx, Qy, R = p.m, p.j, p.P, p.L, p.Qx, p.Qy, p.R
    Lx, Ly = L[:, 0, :], L[:, 1, :]
    modal_mass = (np.einsum("p,pki,pkj->ij", m, L, L) + np.einsum("p,pi,pj->ij", j, R, R))
    modal_mass = 0.5 * (modal_mass + modal_mass.T)
    stiffness = modes.shapes.T @ modes.fe.stiffness @ modes.shapes
    stiffness = 0.5 * (stiffness + stiffness.T)
    softening = np.einsum("p,pki,pkj->ij", m, L, L)
    d = -(np.einsum("p,p,pij->ij", m, P[:, 0], Qx) + np.einsum("p,p,pij->ij", m, P[:, 1], Qy))
    gyro = (np.einsum("p,pi,pj->ij", m, Lx, Ly) - np.einsum("p,pi,pj->ij", m, Ly, Lx)
            + np.einsum("p,p,pij->ij", m, P[:, 0], Qy) - np.einsum("p,p,pij->ij", m, P[:, 1], Qx))
    return FloatingBeamMatrices(
        n_modes=modes.n_modes, root_radius=root_radius, stiffening=stiffening,
        frequencies=modes.frequencies.copy(), mass=float(m.sum()),
        first_moment=(m[:, None] * P).sum(axis=0),
        rotational_inertia=float((m * (P ** 2).sum(axis=1)).sum() + j.sum()),
        modal_mass=modal_mass, modal_stiffness=stiffness,
        modal_damping=np.diag(2.0 * damping_ratio * modes.frequencies * np.diag(modal_mass)),
        translation_coupling=np.einsum("p,pki->ki", m, L),
        rotation_coupling=np.einsum("p,p,pi->i", m, P[:, 0], Ly) - np.einsum("p,p,pi->i", m, P[:, 1], Lx)
        + np.einsum("p,pi->i", j, R),
        gyroscopic=gyro,
        centrifugal_load=np.einsum("p,pk,pki->i", m, P, L),
        softening=0.5 * (softening + softening.T),
        stiffening_centrifugal=0.5 * (d + d.T),
        stiffening_axial=-np.einsum("p,pij->ij", m, Qx),
        stiffening_lateral=-np.einsum("p,pij->ij", m, Qy))


# ------------------------------------------------------------------------------ rig beams (§0, §7.1)

@dataclass(frozen=True, eq=False)
class RigBeams:
    """Component modes of the rig's four beams (seed form, reference §0/§3.8) from params.structure.

    Beam coordinates: beams 1, 2 from the hub rim (x = arm_root_x) outward; beam 3 from z = +b to −b;
    beam 4 from the middle of beam 3 (x = cross_beam_x) toward the axis, described in its mirror frame
    (root radius −cross_beam_x, v along the frame y axis). The ramming mass (and the shell when
    effects.shell_load) is one body on the tip of beam 4.
    """

    arm: BeamModes                       # beams 1 and 2, in-plane (deflection along y, I_z)
    cross_vertical: BeamModes            # beam 3, deflection along y (I_z: the tube's height is along y)
    cross_horizontal: BeamModes | None   # beam 3, deflection along x (I_y); None when out_of_plane_modes = 0
    tail: BeamModes                      # beam 4 with the lumped mass at its tip
    arm_frame: FloatingBeamMatrices      # beams 1, 2 about the hub axis
    tail_frame: FloatingBeamMatrices     # beam 4 in its mirror frame
    tail_body: AttachedBody
    gauge_position: float                # beam coordinate of the strain gauges on beams 1 and 2
    rod_attachment: tuple[float, float]  # point B: beam-1 coordinate and offset from the beam axis

    def frequency_table(self) -> dict[str, list[float]]:
        """Natural frequencies [Hz] per beam."""
        table = {"beams_1_2": self.arm.frequencies, "beam_3_vertical": self.cross_vertical.frequencies,
                 "beam_4_with_mass": self.tail.frequencies}
        if self.cross_horizontal is not None:
            table["beam_3_horizontal"] = self.cross_horizontal.frequencies
        return {k: [float(f) / (2.0 * np.pi) for f in v] for k, v in table.items()}


def rig_beams(params: RigParams, n_modes: int | None = None, theory: Theory = "timoshenko") -> RigBeams:
    """Build the rig's beams from the rig parameters (modes_per_beam, out_of_plane_modes, elements_per_beam)."""
    s = params.structure
    n = n_modes or s.modes_per_beam
    n_out = s.out_of_plane_modes
    elements = s.elements_per_beam
    stiffening = params.effects.dynamic_stiffening
    zeta = s.modal_damping_ratio
    arm_props = BeamSectionProperties.from_structure(s, s.arm_length)
    arm = beam_modes(arm_props, "clamped_free", n, theory, elements)
    cross_props = BeamSectionProperties.from_structure(s, s.cross_beam_length)
    cross_v = beam_modes(cross_props, "clamped_clamped", n, theory, elements)
    cross_h = None
    if n_out > 0:
        cross_h = beam_modes(BeamSectionProperties.from_structure(s, s.cross_beam_length, "out_of_plane"),
                             "clamped_clamped", n_out, theory, elements)
    # the lumped masses in beam-4 mirror coordinates: ξ = cross_beam_x − x, v = y
    x_root, length = s.cross_beam_x, s.tail_beam_length
    lumps = [s.ramming_mass] + ([s.shell] if params.effects.shell_load else [])
    body = combine_bodies(length, [(lm.mass, lm.inertia, (x_root - lm.position[0] - length, lm.position[1]))
                                   for lm in lumps])
    tail = beam_modes(BeamSectionProperties.from_structure(s, length), "clamped_free", n, theory, elements,
                      bodies=(body,))
    bx, by = params.hydraulics.rod_attachment
    return RigBeams(arm=arm, cross_vertical=cross_v, cross_horizontal=cross_h, tail=tail,
                    arm_frame=floating_frame_matrices(arm, s.arm_root_x, stiffening, zeta),
                    tail_frame=floating_frame_matrices(tail, -x_root, stiffening, zeta),
                    tail_body=body, gauge_position=s.strain_gauge.position_fraction * s.arm_length,
                    rod_attachment=(bx - s.arm_root_x, by))


__all__ = ["FloatingBeamMatrices", "PointKinematics", "RigBeams", "floating_frame_matrices", "point_kinematics",
           "rig_beams"]
