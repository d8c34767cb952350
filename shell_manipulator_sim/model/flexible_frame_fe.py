"""The welded frame's 3-D finite-element model (assembly) and its statics: hubs, beams 1-4 as Timoshenko
frame elements, the ramming mass + shell as a node body, the bearing tilt springs, the installed supports,
the journal loads and the geometric stiffness of axial-force fields.

The design and why: the note of model/flexible_frame.py. The reduction to the compiled body is
model/flexible_frame_reduction.py.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .beam import element_shape_functions, rod_element_matrices, shear_parameter, timoshenko_element_matrices
from .flexible_frame import TILT_FREE_PLAY, TILT_LINEAR, TILT_NONE

TILT_COMPONENTS = (3, 4)         # r_x, r_y of a hub: interface coordinates of both hubs unless locked

@dataclass(frozen=True, eq=False)
class Element:
    a: int                       # node indices (all-node numbering)
    b: int
    axes: np.ndarray             # (3, 3) rows e1 (along the element), e2 (tube height), e3
    length: float
    beam: str


@dataclass(frozen=True, eq=False)
class FrameFE:
    """3-D frame FE model of the welded frame, frame-local coordinates (x along the arm, y in-plane, z axis).

    DOFs: 6 per node (u_x, u_y, u_z, r_x, r_y, r_z). `transform` (6 N_all x n) maps the active DOFs to all
    node DOFs: the arm roots are rigid links of the hub nodes; the hub tilts (r_x, r_y) are removed with
    joints.tilt_model locked. `stiffness` holds the linear bearing tilt springs (compliant without free play).
    """

    nodes: np.ndarray            # (N_all, 3)
    elements: tuple[Element, ...]
    transform: np.ndarray        # (6 N_all, n)
    stiffness: np.ndarray        # (n, n) active
    mass: np.ndarray             # (n, n) active: beams + hubs + lumped body
    beam_translational_mass: tuple[np.ndarray, np.ndarray, np.ndarray]   # (6 N_all)^2 per global component x, y, z
    node: dict                   # name -> node index
    points: dict                 # name -> (node index, offset (3,))
    body: tuple                  # lumped body: (node, mass, inertia (3, 3), offset (3,))
    element_data: dict           # beam name -> section data (EA, EI2, EI3, kGA, ...)
    rigid_modes: np.ndarray      # (n, 4): translations X, Y, Z and rotation about the hub axis (Z)
    mass_properties: tuple       # (mass, first moment (3,), second moment (3, 3)) incl. rotary inertia
    hub_mass: float
    tilt: "TiltSprings"

    @property
    def n_dof(self) -> int:
        return self.stiffness.shape[0]

    def tilt_rows(self, name: str) -> np.ndarray:
        """(2, n): the tilt (r_x, r_y) of a hub ('left_bearing' / 'right_bearing'); zero rows when locked."""
        return self.node_rows(self.points[name][0])[3:5]

    def node_rows(self, node: int) -> np.ndarray:
        """(6, n): the 6 DOFs of an (all-numbering) node in terms of the active DOFs."""
        return self.transform[6 * node:6 * node + 6]

    def point_rows(self, name: str) -> np.ndarray:
        """(3, n): displacement of a named point (node + rigid offset): u + r x d."""
        node, offset = self.points[name]
        rows = self.node_rows(node)
        return rows[:3] - _skew(offset) @ rows[3:]

    def rotation_rows(self, name: str) -> np.ndarray:
        return self.node_rows(self.points[name][0])[3:]

    def point_position(self, name: str) -> np.ndarray:
        node, offset = self.points[name]
        return self.nodes[node] + offset


def _skew(v) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _rigid_link(offset) -> np.ndarray:
    """(6, 6): DOFs of a point at `offset` from a node, rigidly attached (u + r x d, r)."""
    t = np.eye(6)
    t[:3, 3:] = -_skew(offset)
    return t


@dataclass(frozen=True)
class TiltSprings:
    """How the bearings hold the hub tilts (joints.tilt_*; see the module note).

    mode: TILT_NONE (locked: no tilt coordinates), TILT_LINEAR (free, or compliant without free play: the spring
    is in the FE stiffness, the RHS only reports the moment) or TILT_FREE_PLAY (the RHS applies
    M = -k (|a| - a0)+ a / |a| to each hub, a the hub's tilt vector, a0 = 2 c / L)."""

    model: str
    mode: int
    stiffness: float             # N m / rad per hub (0: free)
    free_play: float             # rad (a0; 0 unless TILT_FREE_PLAY)

    @property
    def locked(self) -> bool:
        return self.model == "locked"

    @property
    def in_fe_stiffness(self) -> float:
        """The linear spring put into the FE stiffness (N m / rad)."""
        return self.stiffness if self.mode == TILT_LINEAR else 0.0

    def moment(self, tilt: np.ndarray) -> np.ndarray:
        """Moment of the bearing on the hub (2,) for a tilt vector (2,) (any mode but locked)."""
        size = float(np.hypot(tilt[0], tilt[1]))
        if size <= self.free_play:
            return np.zeros(2)
        return -self.stiffness * (1.0 - self.free_play / size) * np.asarray(tilt, float)


def tilt_springs(params) -> TiltSprings:
    j = params.joints
    if j.tilt_model == "locked":
        return TiltSprings("locked", TILT_NONE, 0.0, 0.0)
    if j.tilt_model == "free":
        return TiltSprings("free", TILT_LINEAR, 0.0, 0.0)
    if j.tilt_free_play and j.radial_clearance > 0.0 and j.tilt_stiffness > 0.0:
        return TiltSprings("compliant", TILT_FREE_PLAY, j.tilt_stiffness, 2.0 * j.radial_clearance / j.contact_length)
    return TiltSprings("compliant", TILT_LINEAR, j.tilt_stiffness, 0.0)


def _section(params):
    s = params.structure
    m, sec = s.material, s.section
    return {"EA": m.youngs_modulus * sec.area, "GJ": m.shear_modulus * sec.torsion_constant,
            "EI2": m.youngs_modulus * sec.inertia_in_plane, "EI3": m.youngs_modulus * sec.inertia_out_of_plane,
            "kGA": s.shear_factor * m.shear_modulus * sec.area, "rhoA": m.density * sec.area,
            "rhoI2": m.density * sec.inertia_in_plane, "rhoI3": m.density * sec.inertia_out_of_plane,
            "rhoIp": m.density * (sec.inertia_in_plane + sec.inertia_out_of_plane)}


def element_matrices(length: float, sec: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Local 12 x 12 stiffness, mass, translational mass per local axis (3, 12, 12) and geometric stiffness
    per unit axial force. DOFs (u1, u2, u3, r1, r2, r3) at both ends; bending e1-e2 uses (u2, r3) with the
    tube's height (EI2), bending e1-e3 uses (u3, -r2) (EI3)."""
    k = np.zeros((12, 12))
    m = np.zeros((12, 12))
    mt = np.zeros((3, 12, 12))
    kg = np.zeros((12, 12))
    ka, ma = rod_element_matrices(length, sec["EA"], sec["rhoA"])
    ax = [0, 6]
    k[np.ix_(ax, ax)] += ka
    m[np.ix_(ax, ax)] += ma
    mt[0][np.ix_(ax, ax)] += ma
    kt, mtor = rod_element_matrices(length, sec["GJ"], sec["rhoIp"])
    tor = [3, 9]
    k[np.ix_(tor, tor)] += kt
    m[np.ix_(tor, tor)] += mtor
    x, w = np.polynomial.legendre.leggauss(4)
    x, w = 0.5 * (x + 1.0), 0.5 * w * length
    for axis, dofs, sign, ei, rho_i in ((1, [1, 5, 7, 11], np.ones(4), sec["EI2"], sec["rhoI2"]),
                                        (2, [2, 4, 8, 10], np.array([1.0, -1.0, 1.0, -1.0]), sec["EI3"], sec["rhoI3"])):
        kb, mb = timoshenko_element_matrices(length, ei, sec["kGA"], sec["rhoA"], rho_i)
        _, mb_t = timoshenko_element_matrices(length, ei, sec["kGA"], sec["rhoA"], 0.0)
        dv = element_shape_functions(x, length, shear_parameter(ei, sec["kGA"], length))["dv"]
        g = np.einsum("g,gi,gj->ij", w, dv, dv)
        s2 = np.outer(sign, sign)
        idx = np.ix_(dofs, dofs)
        k[idx] += s2 * kb
        m[idx] += s2 * mb
        mt[axis][idx] += s2 * mb_t
        kg[idx] += s2 * g
    return k, m, mt, kg


def curvature_row(length: float, sec: dict, xi: float) -> np.ndarray:
    """(12,): in-plane (e1-e2) curvature d(psi)/dx at local xi of an element, over its local DOFs."""
    row = np.zeros(12)
    dpsi = element_shape_functions(np.array([xi]), length, shear_parameter(sec["EI2"], sec["kGA"], length))["dpsi"][0]
    row[[1, 5, 7, 11]] = dpsi
    return row


def frame_fe(params) -> FrameFE:
    """Assemble the 3-D frame (see the module note) from params.structure and the point B."""
    s = params.structure
    sec = _section(params)
    b = s.hub_half_span
    x0, x3, l4 = s.arm_root_x, s.cross_beam_x, s.tail_beam_length
    n_el = s.elements_per_beam
    xb, yb = params.hydraulics.rod_attachment
    if not x0 < xb < x3:
        from ..errors import ConfigError
        raise ConfigError("parameters", "hydraulics.rod_attachment",
                          f"point B at x = {xb:g} m must lie on beam 1 ({x0:g} < x < {x3:g} m) for the flexible frame")
    gauge_x = x0 + s.strain_gauge.position_fraction * s.arm_length
    nodes: list[np.ndarray] = []

    def node(pt) -> int:
        pt = np.asarray(pt, float)
        for i, q in enumerate(nodes):
            if np.linalg.norm(q - pt) < 1e-9:
                return i
        nodes.append(pt)
        return len(nodes) - 1

    def line(a, c, extra=()):
        a, c = np.asarray(a, float), np.asarray(c, float)
        ts = sorted(set(np.round(np.linspace(0.0, 1.0, n_el + 1), 12)) | {round(float(e), 12) for e in extra})
        return [node(a + t * (c - a)) for t in ts]

    j1, j2 = node((0.0, 0.0, b)), node((0.0, 0.0, -b))
    beams = {
        "beam1": line((x0, 0, b), (x3, 0, b), extra=[(xb - x0) / (x3 - x0), (gauge_x - x0) / (x3 - x0)]),
        "beam3": line((x3, 0, b), (x3, 0, -b), extra=[0.5]),
        "beam2": line((x0, 0, -b), (x3, 0, -b), extra=[(gauge_x - x0) / (x3 - x0)]),
        "beam4": line((x3, 0, 0), (x3 - l4, 0, 0)),
    }
    X = np.array(nodes)
    n_all = 6 * len(X)
    K = np.zeros((n_all, n_all))
    M = np.zeros((n_all, n_all))
    MT = [np.zeros((n_all, n_all)) for _ in range(3)]
    elements = []
    up = np.array([0.0, 1.0, 0.0])
    for name, chain in beams.items():
        for a, c in zip(chain[:-1], chain[1:]):
            d = X[c] - X[a]
            length = float(np.linalg.norm(d))
            e1 = d / length
            e2 = up - e1 * (up @ e1)
            e2 /= np.linalg.norm(e2)
            axes = np.vstack([e1, e2, np.cross(e1, e2)])
            kl, ml, mtl, _ = element_matrices(length, sec)
            T = np.kron(np.eye(4), axes)
            dofs = np.r_[6 * a:6 * a + 6, 6 * c:6 * c + 6]
            idx = np.ix_(dofs, dofs)
            K[idx] += T.T @ kl @ T
            M[idx] += T.T @ ml @ T
            # translational mass per global component: local axis i maps to the global axis of axes[i]
            for i in range(3):
                g_axis = int(np.argmax(np.abs(axes[i])))
                MT[g_axis][idx] += T.T @ mtl[i] @ T
            elements.append(Element(a, c, axes, length, name))

    def add_body(n, mass, inertia, offset):
        t = _rigid_link(offset)
        mb = np.zeros((6, 6))
        mb[:3, :3] = mass * np.eye(3)
        mb[3:, 3:] = inertia
        dofs = np.r_[6 * n:6 * n + 6]
        M[np.ix_(dofs, dofs)] += t.T @ mb @ t

    hj = s.hub_inertia
    for j in (j1, j2):
        add_body(j, s.hub_mass, np.diag([hj / 2, hj / 2, hj]), np.zeros(3))
    # ramming mass (+ shell): one rigid body on the tip of beam 4; parts isotropic as in the rigid frame
    parts = [s.ramming_mass] + ([s.shell] if params.effects.shell_load else [])
    mass = sum(p.mass for p in parts)
    centre = sum(p.mass * np.array([*p.position, 0.0]) for p in parts) / mass
    inertia = np.zeros((3, 3))
    for p in parts:
        d = np.array([*p.position, 0.0]) - centre
        inertia += p.inertia * np.eye(3) + p.mass * ((d @ d) * np.eye(3) - np.outer(d, d))
    tip = beams["beam4"][-1]
    add_body(tip, mass, inertia, centre - X[tip])

    # bearing tilt springs (linear, grounded: the journals are fixed; isotropic about the hub axis, so the same
    # in the frame's axes at any luffing angle)
    tilt = tilt_springs(params)
    for j in (j1, j2):
        for c in TILT_COMPONENTS:
            K[6 * j + c, 6 * j + c] += tilt.in_fe_stiffness
    # active DOFs: arm roots are rigid links of the hub nodes; hub tilts removed when locked
    slaves = {beams["beam1"][0]: j1, beams["beam2"][0]: j2}
    masters = [i for i in range(len(X)) if i not in slaves]
    locked = {(j, c) for j in (j1, j2) for c in TILT_COMPONENTS} if tilt.locked else set()
    columns = {}
    for i in masters:
        for c in range(6):
            if (i, c) not in locked:
                columns[(i, c)] = len(columns)
    n = len(columns)
    T = np.zeros((n_all, n))
    for i in range(len(X)):
        master = slaves.get(i, i)
        link = _rigid_link(X[i] - X[master]) if i in slaves else np.eye(6)
        for r in range(6):
            for c in range(6):
                if link[r, c] != 0.0 and (master, c) in columns:
                    T[6 * i + r, columns[(master, c)]] += link[r, c]
    Ka, Ma = T.T @ K @ T, T.T @ M @ T
    Ka, Ma = 0.5 * (Ka + Ka.T), 0.5 * (Ma + Ma.T)

    # rigid modes: all nodes, then to active DOFs by least squares (exact: they are admissible)
    psi_all = np.zeros((n_all, 6))
    for i, pt in enumerate(X):
        psi_all[6 * i:6 * i + 3, :3] = np.eye(3)
        psi_all[6 * i:6 * i + 3, 3:] = -_skew(pt)
        psi_all[6 * i + 3:6 * i + 6, 3:] = np.eye(3)
    rigid6 = psi_all.T @ M @ psi_all
    m_total = rigid6[0, 0]
    first = np.array([rigid6[1, 5], rigid6[2, 3], rigid6[0, 4]])   # [[m I, -[S]x^T], ...]: S from the coupling
    inertia_o = rigid6[3:, 3:]
    second = 0.5 * np.trace(inertia_o) * np.eye(3) - inertia_o
    psi4 = np.zeros((n, 4))
    for (i, c), col in columns.items():
        psi4[col] = psi_all[6 * i + c, [0, 1, 2, 5]]
    bn = beams["beam1"][int(np.argmin([abs(X[k][0] - xb) for k in beams["beam1"]]))]
    g1 = beams["beam1"][int(np.argmin([abs(X[k][0] - gauge_x) for k in beams["beam1"]]))]
    g2 = beams["beam2"][int(np.argmin([abs(X[k][0] - gauge_x) for k in beams["beam2"]]))]
    named = {"journal_left": j1, "journal_right": j2, "cylinder_node": bn, "tail_tip": tip,
             "gauge_1": g1, "gauge_2": g2, "beam3_middle": beams["beam3"][len(beams["beam3"]) // 2]}
    points = {"left_bearing": (j1, np.zeros(3)), "right_bearing": (j2, np.zeros(3)),
              "cylinder_B": (bn, np.array([0.0, yb, 0.0])), "lumped_mass": (tip, centre - X[tip]),
              "tip": (tip, np.zeros(3))}
    return FrameFE(X, tuple(elements), T, Ka, Ma, tuple(MT), named, points, (tip, mass, inertia, centre - X[tip]),
                   sec, psi4, (float(m_total), first, second), s.hub_mass, tilt)


# ======================================================================================== static solutions

def cylinder_direction(params) -> np.ndarray:
    """Unit vector A -> B at the initial angle, frame-local (3,). A sits support_axial_offset further out in Z
    than B: the cylinder's small Z component makes a moment about the frame's Y axis (~9 N m at rest), which
    free hub tilts must balance by journal forces along x."""
    h = params.hydraulics
    th = params.motion.initial_angle
    c, s = math.cos(th), math.sin(th)
    xb, yb = h.rod_attachment
    bg = np.array([c * xb - s * yb, s * xb + c * yb])
    d = np.append(bg - np.asarray(h.support_position, float), -h.support_axial_offset)
    d /= np.linalg.norm(d)
    return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], d[2]])


def installed_constraints(fe: FrameFE, params) -> np.ndarray:
    """Rows C (6, n) of the installed frame: journal centres pinned (x, y both, z at the left journal) and
    B held along the cylinder axis. With free hub tilts this support is statically determinate (6 rigid modes,
    6 reactions); tilt springs or locked tilts make it indeterminate (the frame's elasticity splits the load)."""
    left = fe.point_rows("left_bearing")
    right = fe.point_rows("right_bearing")
    along = cylinder_direction(params) @ fe.point_rows("cylinder_B")
    return np.vstack([left, right[:2], along[None, :]])


def supported_static(fe: FrameFE, constraints: np.ndarray, load: np.ndarray,
                     free_play: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Static displacement u and constraint reactions (forces on the frame) of K u = load + C^T lambda + tilt
    moments, C u = 0. The free-play tilt springs (nonlinear) are included unless free_play is False."""
    rows = ([fe.tilt_rows("left_bearing"), fe.tilt_rows("right_bearing")]
            if free_play and fe.tilt.mode == TILT_FREE_PLAY else [])
    return static_with_tilt_springs(fe.stiffness, constraints.T, constraints, load, rows, fe.tilt)


def static_with_tilt_springs(k, forces, constraints, load, tilt_rows, tilt: TiltSprings, iterations: int = 50):
    """Solve k u - forces lam - sum_h R_h^T M(R_h u) = load, constraints u = 0 by Newton (the dead-zone tilt
    springs M of `TiltSprings.moment` are piecewise smooth: a few iterations). Returns (u, lam)."""
    n, m = k.shape[0], constraints.shape[0]
    u = np.zeros(n)
    lam = np.zeros(m)
    for _ in range(iterations):
        kt = k.copy()
        residual = k @ u - forces @ lam - load
        for rows in tilt_rows:
            a = rows @ u
            size = float(np.hypot(a[0], a[1]))
            residual -= rows.T @ tilt.moment(a)
            if size > tilt.free_play:
                unit = a / size
                tangent = tilt.stiffness * ((1.0 - tilt.free_play / size) * np.eye(2)
                                            + tilt.free_play / size * np.outer(unit, unit))
                kt += rows.T @ tangent @ rows
        kkt = np.zeros((n + m, n + m))
        kkt[:n, :n] = kt
        kkt[:n, n:] = -forces
        kkt[n:, :n] = constraints
        step = np.linalg.solve(kkt, -np.concatenate([residual, constraints @ u]))
        u += step[:n]
        lam += step[n:]
        if not tilt_rows or np.abs(step[:n]).max() <= 1e-11 * max(np.abs(u).max(), 1e-30):
            return u, lam
    raise RuntimeError(f"static solution with the free-play tilt springs: Newton did not converge in {iterations} "
                       "iterations")


def gravity_load(fe: FrameFE, params, angle: float | None = None) -> np.ndarray:
    """Nodal load of gravity at the luffing angle (frame-local direction A^T g)."""
    th = params.motion.initial_angle if angle is None else angle
    g = params.environment.gravity
    direction = np.array([-g * math.sin(th), -g * math.cos(th), 0.0])
    return fe.mass @ (fe.rigid_modes[:, :3] @ direction)


def static_journal_loads(params, angle: float | None = None) -> dict:
    """FE static solution of the frame held at the journals and by the cylinder under gravity: forces of the
    journals on the bearings [N] (frame-local), the cylinder force [N] and the tip deflection [m]."""
    fe = frame_fe(params)
    c = installed_constraints(fe, params)
    u, lam = supported_static(fe, c, gravity_load(fe, params, angle))
    return {"left": lam[0:3], "right": np.array([lam[3], lam[4], 0.0]), "cylinder_force": float(lam[5]),
            "displacement": u, "fe": fe}


def axial_forces(fe: FrameFE, u: np.ndarray) -> np.ndarray:
    full = fe.transform @ u
    out = np.empty(len(fe.elements))
    for k, el in enumerate(fe.elements):
        ua = el.axes @ full[6 * el.a:6 * el.a + 3]
        ub = el.axes @ full[6 * el.b:6 * el.b + 3]
        out[k] = fe.element_data["EA"] * (ub[0] - ua[0]) / el.length
    return out


def geometric_stiffness(fe: FrameFE, axial: np.ndarray) -> np.ndarray:
    """Active-DOF geometric stiffness sum_e N_e K_G,e of an axial-force field (tension > 0)."""
    n_all = fe.transform.shape[0]
    kg_all = np.zeros((n_all, n_all))
    for el, force in zip(fe.elements, axial):
        _, _, _, kg = element_matrices(el.length, fe.element_data)
        T = np.kron(np.eye(4), el.axes)
        dofs = np.r_[6 * el.a:6 * el.a + 6, 6 * el.b:6 * el.b + 6]
        kg_all[np.ix_(dofs, dofs)] += force * (T.T @ kg @ T)
    return fe.transform.T @ kg_all @ fe.transform


def centrifugal_field(fe: FrameFE) -> np.ndarray:
    """Nodal load of the centrifugal field (s_x, s_y, 0) per unit theta'^2 (beams consistent, bodies exact)."""
    n_all = fe.transform.shape[0]
    radial = np.zeros(n_all)
    for i, pt in enumerate(fe.nodes):
        radial[6 * i:6 * i + 2] = pt[:2]
    beams = (fe.beam_translational_mass[0] + fe.beam_translational_mass[1]) @ radial
    load = fe.transform.T @ beams                  # the hub centres are on the axis: no load
    node, mass, _, offset = fe.body
    centre = fe.nodes[node] + offset
    load += fe.point_rows("lumped_mass").T @ (mass * np.array([centre[0], centre[1], 0.0]))
    return load

