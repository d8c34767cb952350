"""Flexible beams: Timoshenko elements and modes, strain recovery.

The floating-frame modal matrices (arc-length term, dynamic stiffening) and the rig's beams are
model/beam_floating.py, the analytic Euler–Bernoulli / Timoshenko checks model/beam_analytic.py.

Design note (model-reference.md §3, §7.1, §9.3)
================================================

*Modes.* Each beam is a planar shear-deformable finite-element model (Przemieniecki / Friedman–Kosmatka
"interdependent interpolation" element, φ_s = 12EI/(κGAl²), exact static stiffness, consistent mass with
rotary inertia ρI). The nodal unknowns are the deflection v and the cross-section rotation ψ; for
Euler–Bernoulli (`theory="euler_bernoulli"`, the slender limit) φ_s = 0, ψ = v' and ρI is dropped. Boundary
conditions: `clamped_free` (cantilever) and `clamped_clamped`; rigid bodies (mass, inertia about their own
centre of mass, centre-of-mass offset from the beam axis) ride on beam sections, e.g. a tip mass. The lowest
2–4 modes are kept. Normalisation: `"mass"` (default, ΦᵀMΦ = I with the full mass: beam, rotary inertia and
attached bodies; sign: tip (cantilever) or largest |v| positive) or `"tip"` (cantilever only: v(L) = 1).
Fields and derivatives at any x come from the element shape functions (`BeamModes.v/dv/d2v/psi/dpsi`).

*Strain.* ε(x) = −y_f · ∂ψ/∂x (Timoshenko) = −y_f · Φ''q (Euler–Bernoulli), with y_f the local y of the
gauge fibre measured from the neutral axis; ε > 0 is tension. The seed's ε = d·Φ''q is the fibre on the
−y face (y_f = −d). At the rig's initial angle θ₀ = −180° the local +y axis points down, so the seed's
"lower side" gauge is the fibre y_f = +d: ε = −d·Φ''q there (compression when the arm sags under gravity).
Within this element ∂ψ/∂x equals v'' exactly (the shear strain is constant per element).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable, Literal

import numpy as np
from scipy.linalg import eigh

if TYPE_CHECKING:
    from ..params import Structure

Theory = Literal["timoshenko", "euler_bernoulli"]
Boundary = Literal["clamped_free", "clamped_clamped"]
Normalization = Literal["mass", "tip"]

# 4-point Gauss–Legendre on [0, 1]: exact to degree 7 (mass ∝ ξ⁶, N_c Φ'Φ' ∝ ξ⁶, (a+x)H ∝ ξ⁶)
GAUSS_X, GAUSS_W = np.polynomial.legendre.leggauss(4)
GAUSS_X = 0.5 * (GAUSS_X + 1.0)
GAUSS_W = 0.5 * GAUSS_W


@dataclass(frozen=True)
class BeamSectionProperties:
    """A uniform beam: length and the section/material numbers of one bending plane (SI)."""

    length: float
    youngs_modulus: float
    shear_modulus: float
    density: float
    area: float
    inertia: float          # second moment of area for this bending plane
    shear_factor: float     # Timoshenko κ for this bending plane

    @property
    def bending_stiffness(self) -> float:
        return self.youngs_modulus * self.inertia

    @property
    def shear_stiffness(self) -> float:
        return self.shear_factor * self.shear_modulus * self.area

    @property
    def mass_per_length(self) -> float:
        return self.density * self.area

    @property
    def rotary_inertia_per_length(self) -> float:
        return self.density * self.inertia

    @property
    def shear_flexibility(self) -> float:
        """s² = EI/(κGAL²) of reference §3.2."""
        return self.bending_stiffness / (self.shear_stiffness * self.length ** 2)

    @property
    def rotary_ratio(self) -> float:
        """r² = I/(AL²) of reference §3.2."""
        return self.inertia / (self.area * self.length ** 2)

    @classmethod
    def from_structure(cls, structure: Structure, length: float,
                       plane: Literal["in_plane", "out_of_plane"] = "in_plane") -> BeamSectionProperties:
        """The rig tube (params.structure) for deflection in the luffing plane (I_z) or out of it (I_y)."""
        section, material = structure.section, structure.material
        inertia = section.inertia_in_plane if plane == "in_plane" else section.inertia_out_of_plane
        return cls(length=length, youngs_modulus=material.youngs_modulus,
                   shear_modulus=material.shear_modulus, density=material.density, area=section.area,
                   inertia=inertia, shear_factor=structure.shear_factor)


@dataclass(frozen=True)
class AttachedBody:
    """A rigid body welded to the beam section at x: it moves with v(x) and rotates with ψ(x).

    `offset` is its centre of mass relative to the section centre, in beam coordinates (along the beam,
    along v); `inertia` is about its own centre of mass, axis normal to the bending plane.
    """

    position: float
    mass: float
    inertia: float = 0.0
    offset: tuple[float, float] = (0.0, 0.0)


def combine_bodies(position: float, bodies: list[tuple[float, float, tuple[float, float]]]) -> AttachedBody:
    """One body from several (mass, inertia about own centre, offset) riding on the same section."""
    masses = np.array([b[0] for b in bodies], dtype=float)
    offsets = np.array([b[2] for b in bodies], dtype=float)
    total = float(masses.sum())
    centre = (masses[:, None] * offsets).sum(axis=0) / total if total > 0.0 else np.zeros(2)
    inertia = sum(b[1] for b in bodies) + float((masses * ((offsets - centre) ** 2).sum(axis=1)).sum())
    return AttachedBody(position, total, inertia, (float(centre[0]), float(centre[1])))


# ------------------------------------------------------------------------------------------- element

def shear_parameter(bending_stiffness: float, shear_stiffness: float, element_length: float) -> float:
    """φ_s = 12 EI / (κGA l²); 0 is the Euler–Bernoulli element."""
    return 12.0 * bending_stiffness / (shear_stiffness * element_length ** 2)


def element_shape_functions(xi: np.ndarray, length: float, phi: float) -> dict[str, np.ndarray]:
    """Interdependent Timoshenko shape functions at ξ = (x − x_e)/l ∈ [0, 1], element DOFs (v1, ψ1, v2, ψ2).

    Returns arrays (..., 4): v, dv (= ∂v/∂x), d2v, psi, dpsi (= ∂ψ/∂x). With φ = 0 they are the cubic
    Hermite functions and psi = dv.
    """
    x = np.asarray(xi, dtype=float)[..., None]
    l, c = length, 1.0 / (1.0 + phi)
    one = np.ones_like(x)
    v = c * np.concatenate([1 - 3 * x ** 2 + 2 * x ** 3 + phi * (1 - x),
                            l * (x - 2 * x ** 2 + x ** 3 + 0.5 * phi * (x - x ** 2)),
                            3 * x ** 2 - 2 * x ** 3 + phi * x,
                            l * (-x ** 2 + x ** 3 + 0.5 * phi * (x ** 2 - x))], axis=-1)
    dv = c / l * np.concatenate([-6 * x + 6 * x ** 2 - phi * one,
                                 l * (1 - 4 * x + 3 * x ** 2 + 0.5 * phi * (1 - 2 * x)),
                                 6 * x - 6 * x ** 2 + phi * one,
                                 l * (-2 * x + 3 * x ** 2 + 0.5 * phi * (2 * x - 1))], axis=-1)
    d2v = c / l ** 2 * np.concatenate([-6 + 12 * x, l * (-4 + 6 * x - phi * one),
                                       6 - 12 * x, l * (-2 + 6 * x + phi * one)], axis=-1)
    psi = c * np.concatenate([6 * (x ** 2 - x) / l, 3 * x ** 2 - (4 + phi) * x + (1 + phi) * one,
                              -6 * (x ** 2 - x) / l, 3 * x ** 2 - (2 - phi) * x], axis=-1)
    dpsi = c / l * np.concatenate([6 * (2 * x - 1) / l, 6 * x - (4 + phi) * one,
                                   -6 * (2 * x - 1) / l, 6 * x - (2 - phi) * one], axis=-1)
    return {"v": v, "dv": dv, "d2v": d2v, "psi": psi, "dpsi": dpsi}


def timoshenko_element_matrices(length: float, bending_stiffness: float, shear_stiffness: float,
                                mass_per_length: float, rotary_inertia_per_length: float,
                                shear_deformable: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Stiffness and consistent mass (translational + rotary) of one element, DOFs (v1, ψ1, v2, ψ2).

    K = ∫ EI ψ'ᵀψ' + κGA (v' − ψ)ᵀ(v' − ψ) dx (equals Przemieniecki's closed form),
    M = ∫ ρA NᵥᵀNᵥ + ρI N_ψᵀN_ψ dx, both by exact Gauss quadrature.
    """
    phi = shear_parameter(bending_stiffness, shear_stiffness, length) if shear_deformable else 0.0
    n = element_shape_functions(GAUSS_X, length, phi)
    w = GAUSS_W * length
    gamma = n["dv"] - n["psi"]
    k = bending_stiffness * np.einsum("g,gi,gj->ij", w, n["dpsi"], n["dpsi"])
    if shear_deformable:
        k += shear_stiffness * np.einsum("g,gi,gj->ij", w, gamma, gamma)
    m = (mass_per_length * np.einsum("g,gi,gj->ij", w, n["v"], n["v"])
         + rotary_inertia_per_length * np.einsum("g,gi,gj->ij", w, n["psi"], n["psi"]))
    return k, m


def rod_element_matrices(length: float, stiffness: float, inertia_per_length: float) -> tuple[np.ndarray, np.ndarray]:
    """Two-node rod element, DOFs (u1, u2): axial (EA, ρA) or St-Venant torsion (GJ, ρ I_p) of a 3-D frame."""
    k = stiffness / length * np.array([[1.0, -1.0], [-1.0, 1.0]])
    m = inertia_per_length * length / 6.0 * np.array([[2.0, 1.0], [1.0, 2.0]])
    return k, m


def przemieniecki_stiffness(length: float, bending_stiffness: float, phi: float) -> np.ndarray:
    """Closed-form shear-deformable element stiffness (Przemieniecki 1968), for checking the quadrature."""
    l = length
    return bending_stiffness / ((1.0 + phi) * l ** 3) * np.array([
        [12.0, 6 * l, -12.0, 6 * l],
        [6 * l, (4 + phi) * l ** 2, -6 * l, (2 - phi) * l ** 2],
        [-12.0, -6 * l, 12.0, -6 * l],
        [6 * l, (2 - phi) * l ** 2, -6 * l, (4 + phi) * l ** 2]])


# ------------------------------------------------------------------------------------ beam FE model

@dataclass(frozen=True, eq=False)
class BeamFE:
    """Assembled planar beam FE model. Global DOFs per node (v, ψ); matrices are full size."""

    properties: BeamSectionProperties
    boundary: Boundary
    theory: Theory
    bodies: tuple[AttachedBody, ...]
    nodes: np.ndarray                 # (n_nodes,) x positions from the root
    phi: np.ndarray                   # (n_elements,) shear parameters (0 for Euler–Bernoulli)
    stiffness: np.ndarray             # (n_dof, n_dof)
    mass: np.ndarray                  # beam (translational + rotary) and bodies
    translational_mass: np.ndarray    # ∫ρA NᵥᵀNᵥ + bodies' translation (no rotary inertia): centrifugal softening
    free: np.ndarray                  # indices of unconstrained DOFs

    @property
    def n_elements(self) -> int:
        return len(self.nodes) - 1

    @property
    def n_dof(self) -> int:
        return 2 * len(self.nodes)

    @property
    def rotary_inertia_per_length(self) -> float:
        return self.properties.rotary_inertia_per_length if self.theory == "timoshenko" else 0.0

    def locate(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Element index and local ξ ∈ [0, 1] of each x (clipped to the beam)."""
        x = np.clip(np.asarray(x, dtype=float), 0.0, self.nodes[-1])
        element = np.clip(np.searchsorted(self.nodes, x, side="right") - 1, 0, self.n_elements - 1)
        lengths = np.diff(self.nodes)
        return element, (x - self.nodes[element]) / lengths[element]

    def shape_rows(self, x: np.ndarray | float, field: str) -> np.ndarray:
        """Rows (…, n_dof) mapping the global DOF vector to `field` (v, dv, d2v, psi, dpsi) at x.

        At an interior node the curvature fields jump between elements; there the rows are the mean of
        both sides (the usual nodal recovery; the gauges at mid-span sit on a node for even meshes).
        """
        x = np.asarray(x, dtype=float)
        flat = np.clip(np.atleast_1d(x).ravel(), 0.0, self.nodes[-1])
        element, xi = self.locate(flat)
        rows = self._rows(element, xi, field)
        if field in ("d2v", "dpsi") and self.n_elements > 1:
            nearest = np.argmin(np.abs(flat[:, None] - self.nodes[None, :]), axis=1)
            on_node = ((np.abs(flat - self.nodes[nearest]) < 1e-12 * self.nodes[-1])
                       & (nearest > 0) & (nearest < self.n_elements))
            if np.any(on_node):
                k = nearest[on_node]
                rows[on_node] = 0.5 * (self._rows(k, np.zeros(k.size), field)
                                       + self._rows(k - 1, np.ones(k.size), field))
        return rows.reshape(x.shape + (self.n_dof,))

    def _rows(self, element: np.ndarray, xi: np.ndarray, field: str) -> np.ndarray:
        lengths = np.diff(self.nodes)
        rows = np.zeros((element.size, self.n_dof))
        for e in np.unique(element):
            sel = element == e
            local = element_shape_functions(xi[sel], lengths[e], self.phi[e])[field]
            rows[np.ix_(sel, np.arange(2 * e, 2 * e + 4))] = local
        return rows

    def gauss_points(self) -> tuple[np.ndarray, np.ndarray]:
        """Quadrature points x and weights over the whole beam (4 per element)."""
        lengths = np.diff(self.nodes)
        x = (self.nodes[:-1, None] + lengths[:, None] * GAUSS_X[None, :]).ravel()
        w = (lengths[:, None] * GAUSS_W[None, :]).ravel()
        return x, w

    def geometric_stiffness(self, axial_force: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
        """∫ N(x) Nᵥ'ᵀNᵥ' dx over the beam for an axial force field N(x) [N] (tension > 0).

        N may jump at nodes (bodies sit on nodes); each element sees it from inside. Exact for N of
        degree ≤ 3 in x within an element.
        """
        x, w = self.gauss_points()
        slopes = self.shape_rows(x, "dv")
        return np.einsum("g,gi,gj->ij", w * axial_force(x), slopes, slopes)

    def axial_force_per_unit_load(self, root_radius: float, load: Literal["centrifugal", "axial"]) -> \
            Callable[[np.ndarray], np.ndarray]:
        """N(x) per unit θ̇² (`centrifugal`, root at radius a) or per unit axial body force (`axial`, m/s²).

        N_c(x) = ρA[a(L−x) + (L²−x²)/2] + Σ_bodies beyond x m_b(a + x_b + e_x);
        N_a(x) = ρA(L−x) + Σ_bodies beyond x m_b.
        """
        rho_a, length = self.properties.mass_per_length, self.nodes[-1]

        def force(x: np.ndarray) -> np.ndarray:
            x = np.asarray(x, dtype=float)
            if load == "centrifugal":
                n = rho_a * (root_radius * (length - x) + 0.5 * (length ** 2 - x ** 2))
            else:
                n = rho_a * (length - x)
            for body in self.bodies:
                outboard = x < body.position
                n = n + outboard * body.mass * (
                    (root_radius + body.position + body.offset[0]) if load == "centrifugal" else 1.0)
            return n

        return force


def beam_fe(properties: BeamSectionProperties, boundary: Boundary = "clamped_free",
            theory: Theory = "timoshenko", n_elements: int = 20,
            bodies: tuple[AttachedBody, ...] | list[AttachedBody] = ()) -> BeamFE:
    """Assemble the FE model: `n_elements` equal elements, plus nodes at the bodies' positions."""
    if n_elements < 1:
        raise ValueError("n_elements: must be >= 1")
    bodies = tuple(bodies)
    length = properties.length
    for body in bodies:
        if not 0.0 <= body.position <= length:
            raise ValueError(f"attached body at x = {body.position:g} m lies outside the beam [0, {length:g}]")
    nodes = np.linspace(0.0, length, n_elements + 1)
    extra = [b.position for b in bodies if np.min(np.abs(nodes - b.position)) > 1e-9 * length]
    nodes = np.unique(np.concatenate([nodes, extra]))
    timoshenko = theory == "timoshenko"
    ei, kga = properties.bending_stiffness, properties.shear_stiffness
    rho_a = properties.mass_per_length
    rho_i = properties.rotary_inertia_per_length if timoshenko else 0.0
    n_dof = 2 * len(nodes)
    k, m, mt = np.zeros((n_dof, n_dof)), np.zeros((n_dof, n_dof)), np.zeros((n_dof, n_dof))
    phis = np.zeros(len(nodes) - 1)
    for e, l in enumerate(np.diff(nodes)):
        ke, me = timoshenko_element_matrices(l, ei, kga, rho_a, rho_i, shear_deformable=timoshenko)
        _, mte = timoshenko_element_matrices(l, ei, kga, rho_a, 0.0, shear_deformable=timoshenko)
        dofs = np.arange(2 * e, 2 * e + 4)
        k[np.ix_(dofs, dofs)] += ke
        m[np.ix_(dofs, dofs)] += me
        mt[np.ix_(dofs, dofs)] += mte
        phis[e] = shear_parameter(ei, kga, l) if timoshenko else 0.0
    for body in bodies:
        node = int(np.argmin(np.abs(nodes - body.position)))
        ex, ey = body.offset
        dofs = [2 * node, 2 * node + 1]
        # section motion (v, ψ) moves the centre of mass by (−e_y ψ, v + e_x ψ); the body turns by ψ
        m[np.ix_(dofs, dofs)] += body.mass * np.array([[1.0, ex], [ex, ex ** 2 + ey ** 2]])
        m[dofs[1], dofs[1]] += body.inertia
        mt[np.ix_(dofs, dofs)] += body.mass * np.array([[1.0, ex], [ex, ex ** 2 + ey ** 2]])
    fixed = [0, 1] + ([n_dof - 2, n_dof - 1] if boundary == "clamped_clamped" else [])
    if boundary not in ("clamped_free", "clamped_clamped"):
        raise ValueError(f"boundary: unknown {boundary!r} (clamped_free | clamped_clamped)")
    free = np.setdiff1d(np.arange(n_dof), fixed)
    return BeamFE(properties, boundary, theory, bodies, nodes, phis, k, m, mt, free)


# --------------------------------------------------------------------------------------------- modes

@dataclass(frozen=True, eq=False)
class BeamModes:
    """The kept modes of a beam: frequencies and nodal shapes, with field evaluation at any x."""

    fe: BeamFE
    frequencies: np.ndarray       # (n,) rad/s, non-rotating
    shapes: np.ndarray            # (n_dof, n) full nodal vectors (zeros at clamped DOFs)
    normalization: Normalization

    @property
    def n_modes(self) -> int:
        return self.shapes.shape[1]

    @property
    def length(self) -> float:
        return float(self.fe.nodes[-1])

    def field(self, x: np.ndarray | float, name: str) -> np.ndarray:
        """Mode values of `name` (v, dv, d2v, psi, dpsi) at x: shape x.shape + (n_modes,)."""
        return self.fe.shape_rows(x, name) @ self.shapes

    def v(self, x):
        return self.field(x, "v")

    def dv(self, x):
        return self.field(x, "dv")

    def d2v(self, x):
        return self.field(x, "d2v")

    def psi(self, x):
        return self.field(x, "psi")

    def dpsi(self, x):
        return self.field(x, "dpsi")

    def arc_length_matrix(self, x: float) -> np.ndarray:
        """H(x) = ∫₀ˣ Φ_v'ᵀ Φ_v' dξ, (n, n): u_x(x) = −½ qᵀH(x)q."""
        x = float(np.clip(x, 0.0, self.length))
        nodes = self.fe.nodes
        edges = np.concatenate([nodes[nodes < x], [x]])
        if len(edges) < 2:
            return np.zeros((self.n_modes, self.n_modes))
        lengths = np.diff(edges)
        pts = (edges[:-1, None] + lengths[:, None] * GAUSS_X[None, :]).ravel()
        w = (lengths[:, None] * GAUSS_W[None, :]).ravel()
        slopes = self.dv(pts)
        return np.einsum("g,gi,gj->ij", w, slopes, slopes)

    def strain_row(self, x: float, fibre_y: float) -> np.ndarray:
        """Row r with ε = r·q at x for the fibre at local y = fibre_y: ε = −y_f ∂ψ/∂x (tension > 0)."""
        curvature = self.dpsi(x) if self.fe.theory == "timoshenko" else self.d2v(x)
        return -fibre_y * curvature

    def damping_matrix(self, damping_ratio: float) -> np.ndarray:
        """Modal damping C = diag(2 ζ ω_k m_k)."""
        modal_mass = np.diag(self.shapes.T @ self.fe.mass @ self.shapes)
        return np.diag(2.0 * damping_ratio * self.frequencies * modal_mass)

    def static_response(self, load: np.ndarray) -> np.ndarray:
        """Modal coordinates of the static deflection under a global nodal load vector (n_dof,)."""
        k = self.shapes.T @ self.fe.stiffness @ self.shapes
        return np.linalg.solve(k, self.shapes.T @ load)


def beam_modes(properties: BeamSectionProperties, boundary: Boundary = "clamped_free", n_modes: int = 2,
               theory: Theory = "timoshenko", n_elements: int = 20,
               bodies: tuple[AttachedBody, ...] | list[AttachedBody] = (),
               normalization: Normalization = "mass") -> BeamModes:
    """Lowest `n_modes` modes of a beam (see the design note for the normalisation)."""
    if n_modes < 1:
        raise ValueError("n_modes: must be >= 1")
    fe = beam_fe(properties, boundary, theory, n_elements, bodies)
    free = fe.free
    if n_modes > len(free):
        raise ValueError(f"n_modes: {n_modes} exceeds the {len(free)} free DOFs; use more elements")
    eigenvalues, vectors = eigh(fe.stiffness[np.ix_(free, free)], fe.mass[np.ix_(free, free)],
                                subset_by_index=[0, n_modes - 1])
    shapes = np.zeros((fe.n_dof, n_modes))
    shapes[free] = vectors                            # eigh: mass-normalised
    v_nodes = shapes[0::2]
    if normalization == "tip":
        if boundary != "clamped_free":
            raise ValueError("normalization 'tip' needs a free end (clamped_free); use 'mass'")
        tip = v_nodes[-1]
        if np.any(np.abs(tip) < 1e-12 * np.abs(v_nodes).max(axis=0)):
            raise ValueError("normalization 'tip': a mode has a node at the tip")
        shapes = shapes / tip
    elif normalization == "mass":
        ref = v_nodes[-1] if boundary == "clamped_free" else v_nodes[np.argmax(np.abs(v_nodes), axis=0),
                                                                      np.arange(n_modes)]
        shapes = shapes * np.where(ref < 0.0, -1.0, 1.0)
    else:
        raise ValueError(f"normalization: unknown {normalization!r} (mass | tip)")
    return BeamModes(fe, np.sqrt(np.maximum(eigenvalues, 0.0)), shapes, normalization)


__all__ = [
    "AttachedBody", "BeamFE", "BeamModes", "BeamSectionProperties", "beam_fe", "beam_modes", "combine_bodies",
    "element_shape_functions", "przemieniecki_stiffness", "rod_element_matrices", "shear_parameter",
    "timoshenko_element_matrices",
]
