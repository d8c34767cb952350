"""Craig-Bampton reduction of the frame's FE model (model/flexible_frame_fe.py) to the reduced flexible body,
mean axes, the modes dropped for the step, the quasi-static output correction, and the packed body vector
and initial coordinates of the compiled body (model/flexible_frame.py holds the design note and the
vector's layout).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import eigh

from ..numerics import single_threaded_blas
from . import frame as fr
from .flexible_frame import (CORRECTION_POINTS, FX_HEADER, FX_N, FX_O_CORRECTION, FX_O_DAMP, FX_O_FC, FX_O_GX,
                             FX_O_GY, FX_O_MD, FX_O_OMEGA2, FX_O_POINTS, FX_O_ROTATION, FX_O_STRAIN, FX_O_TILT,
                             FX_O_TIP, FX_STIFFENING, FX_TILT_MODE, FX_TILT_PLAY, FX_TILT_STIFFNESS, N_RIGID,
                             RIGID_NAMES, TILT_FREE_PLAY)
from .flexible_frame_fe import (TILT_COMPONENTS, FrameFE, TiltSprings, axial_forces, centrifugal_field,
                                curvature_row, cylinder_direction, frame_fe, geometric_stiffness, installed_constraints,
                                static_with_tilt_springs, supported_static, tilt_springs)

MODE_STEP_LIMIT = 2.0 * math.pi / 4.0   # drop modes with a period below 4 max steps (see the note of model/flexible_frame.py)
N_ATTACHMENT = 2                 # static modes for forces at B along frame x and y
N_BODY_FORCE = 2                 # static modes for uniform body forces along frame x and y
REFERENCE_COMPONENTS = (0, 1, 2, 5)   # hub 1 held in the Craig-Bampton reduction: ux, uy, uz, rz
INTERFACE_COMPONENTS = (0, 1, 2, 5)   # hub 2: ux, uy, uz, rz

@dataclass(frozen=True, eq=False)
class ReducedFrame:
    """The reduced flexible body: mean-axis modes and the invariants the compiled body needs."""

    fe: FrameFE
    shapes: np.ndarray           # (n_dof, n) mass-normalised, mass-orthogonal to the rigid modes
    frequencies: np.ndarray      # (n,) rad/s
    dropped_hz: tuple[float, ...]
    basis_counts: dict
    centrifugal_load: np.ndarray         # f_c (n,)
    softening: np.ndarray                # M_soft (n, n)
    stiffening_centrifugal: np.ndarray   # D (n, n)
    stiffening_x: np.ndarray             # G_x (n, n)
    stiffening_y: np.ndarray             # G_y (n, n)
    gyroscopic: np.ndarray               # G (n, n), skew: Coriolis force -theta' G eta'
    point_rows: dict                     # name -> (3, n) frame-local displacement per mode
    points: dict                         # name -> (3,) frame-local position
    hub_rotation_rows: np.ndarray        # (2, n) rotation about Z of hubs 1, 2 per mode
    tilt_rows: np.ndarray                # (2, 2, n) tilt (r_x, r_y) of hubs 1, 2 per mode (0 when locked)
    strain_rows: np.ndarray              # (2, n) bending strain at the gauges of beams 1, 2
    tip_row: np.ndarray                  # (n,) tip-of-beam-4 deflection (frame y) relative to hub 1
    output_correction: np.ndarray        # (3, 3, 3): strain 1, strain 2, tip per unit force (frame x, y, z)
                                         # at the CORRECTION_POINTS, through the dropped modes (quasi-static)
    mass_properties: tuple
    damping_ratio: float
    info: dict = field(default_factory=dict)

    @property
    def n_modes(self) -> int:
        return self.frequencies.size


def fixed_interface_count(params) -> int:
    s = params.structure
    return 4 * s.modes_per_beam + s.out_of_plane_modes


def interface_dofs(fe: FrameFE) -> tuple[list[int], list[int]]:
    """Active-DOF indices of the Craig-Bampton reference (hub 1: ux, uy, uz, rz) and interface (hub 2: ux, uy,
    uz, rz; and both hubs' tilts r_x, r_y unless locked)."""
    def dof(name, c):
        cols = fe.transform[6 * fe.node[name] + c]
        return int(np.argmax(cols)) if cols.max() == 1.0 else None

    ref = [dof("journal_left", c) for c in REFERENCE_COMPONENTS]
    gam = [dof("journal_right", c) for c in INTERFACE_COMPONENTS]
    if not fe.tilt.locked:
        gam += [dof(name, c) for name in ("journal_left", "journal_right") for c in TILT_COMPONENTS]
    assert None not in ref + gam
    return ref, gam


def craig_bampton_basis(fe: FrameFE, n_fixed: int) -> tuple[np.ndarray, dict]:
    """[hub-2 (and tilt) constraint modes, 2 attachment modes at B, 2 body-force modes, n_fixed fixed-interface
    modes] with hub 1 held. The body-force modes (static response to uniform loads along frame x, y) make the sag
    under gravity and the frame's acceleration exact, the 165 kg lumped mass on beam 4 above all. The tilt
    constraint modes make the hubs' tilt compliance exact (free tilts: the frame's rigid tilts about X, Y are in
    their span), whatever the bearing tilt spring; the fixed-interface modes are those of the tilt-locked frame."""
    n = fe.n_dof
    ref, gam = interface_dofs(fe)
    inner = np.setdiff1d(np.arange(n), ref + gam)
    kii = fe.stiffness[np.ix_(inner, inner)]
    mii = fe.mass[np.ix_(inner, inner)]
    constraint = np.zeros((n, len(gam)))
    constraint[inner] = -np.linalg.solve(kii, fe.stiffness[np.ix_(inner, gam)])
    constraint[gam, np.arange(len(gam))] = 1.0
    forces = np.hstack([fe.point_rows("cylinder_B")[:N_ATTACHMENT].T,
                        fe.mass @ fe.rigid_modes[:, :N_BODY_FORCE]])
    attachment = np.zeros((n, N_ATTACHMENT + N_BODY_FORCE))
    attachment[inner] = np.linalg.solve(kii, forces[inner])
    n_fixed = min(n_fixed, inner.size)
    _, vectors = eigh(kii, mii, subset_by_index=[0, n_fixed - 1])
    fixed = np.zeros((n, n_fixed))
    fixed[inner] = vectors
    return np.hstack([constraint, attachment, fixed]), {"interface": len(gam), "attachment": N_ATTACHMENT,
                                                        "body_force": N_BODY_FORCE, "fixed_interface": n_fixed}


def _gyroscopic_operator(fe: FrameFE) -> np.ndarray:
    """Translational mass of the beams and the lumped body's centre composed with e_z x (active DOFs)."""
    mx, my = fe.beam_translational_mass[0], fe.beam_translational_mass[1]
    n_all = fe.transform.shape[0]
    rot = np.zeros((n_all, n_all))      # e_z x: (u_x, u_y) -> (-u_y, u_x)
    for i in range(len(fe.nodes)):
        rot[6 * i, 6 * i + 1] = -1.0
        rot[6 * i + 1, 6 * i] = 1.0
    op = fe.transform.T @ (mx @ rot + my @ rot) @ fe.transform
    turn = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    for name, mass in _point_masses(fe):
        u = fe.point_rows(name)
        op += mass * (u.T @ turn @ u)
    return op


def _point_masses(fe: FrameFE) -> tuple[tuple[str, float], ...]:
    """The rigid bodies as point masses at their centres (their rotary inertia is left out of M_soft, G)."""
    return (("left_bearing", fe.hub_mass), ("right_bearing", fe.hub_mass), ("lumped_mass", fe.body[1]))


@single_threaded_blas()      # the same reduced model in every process (numerics.py)
def _reduce(params) -> ReducedFrame:
    fe = frame_fe(params)
    basis, counts = craig_bampton_basis(fe, fixed_interface_count(params))
    psi = fe.rigid_modes
    m_rigid = psi.T @ fe.mass @ psi
    basis = basis - psi @ np.linalg.solve(m_rigid, psi.T @ fe.mass @ basis)
    k_red = basis.T @ fe.stiffness @ basis
    m_red = basis.T @ fe.mass @ basis
    w2, x = eigh(0.5 * (k_red + k_red.T), 0.5 * (m_red + m_red.T))
    omega = np.sqrt(np.maximum(w2, 0.0))
    keep = omega * params.solver.step_limit(flexible_frame=True) <= MODE_STEP_LIMIT
    dropped = tuple(float(w / (2 * np.pi)) for w in omega[~keep])
    dropped_shapes = basis @ x[:, ~keep]
    dropped_omega = omega[~keep]
    shapes = basis @ x[:, keep]
    omega = omega[keep]
    # sign: largest component positive (deterministic shapes)
    for k in range(shapes.shape[1]):
        i = int(np.argmax(np.abs(shapes[:, k])))
        if shapes[i, k] < 0.0:
            shapes[:, k] *= -1.0

    # invariants
    mx, my = fe.beam_translational_mass[0], fe.beam_translational_mass[1]
    t = fe.transform
    soft = shapes.T @ (t.T @ (mx + my) @ t) @ shapes
    for name, mass in _point_masses(fe):
        u = fe.point_rows(name) @ shapes
        soft += mass * (u[:2].T @ u[:2])
    f_c = shapes.T @ centrifugal_field(fe)
    gyro_raw = shapes.T @ _gyroscopic_operator(fe) @ shapes
    gyro = gyro_raw - gyro_raw.T                     # theta' eta'^T X eta gives the force theta' (X - X^T) eta'
    cons = installed_constraints(fe, params)
    stiff = params.effects.dynamic_stiffening
    if stiff:
        # unit load cases (linear: free-play tilt springs left out, they hardly change the axial forces)
        u_c, _ = supported_static(fe, cons, centrifugal_field(fe), free_play=False)
        u_x, _ = supported_static(fe, cons, fe.mass @ psi[:, 0], free_play=False)
        u_y, _ = supported_static(fe, cons, fe.mass @ psi[:, 1], free_play=False)
        d = shapes.T @ geometric_stiffness(fe, axial_forces(fe, u_c)) @ shapes
        g_x = shapes.T @ geometric_stiffness(fe, axial_forces(fe, u_x)) @ shapes
        g_y = shapes.T @ geometric_stiffness(fe, axial_forces(fe, u_y)) @ shapes
    else:
        d = g_x = g_y = np.zeros((omega.size, omega.size))
    sym = lambda a: 0.5 * (a + a.T)                  # noqa: E731
    names = ("left_bearing", "right_bearing", "cylinder_B", "lumped_mass", "tip")
    point_rows = {name: fe.point_rows(name) @ shapes for name in names}
    points = {name: fe.point_position(name) for name in names}
    rot = np.vstack([fe.rotation_rows("left_bearing")[2] @ shapes, fe.rotation_rows("right_bearing")[2] @ shapes])
    tilt_rows = np.stack([fe.tilt_rows("left_bearing") @ shapes, fe.tilt_rows("right_bearing") @ shapes])
    # strains: curvature at the gauge node, mean of both adjacent elements
    fibre = params.structure.strain_gauge.distance
    strain_full = np.zeros((2, fe.n_dof))
    for k, gauge in enumerate(("gauge_1", "gauge_2")):
        g_node = fe.node[gauge]
        rows = []
        for el in fe.elements:
            if el.a == g_node or el.b == g_node:
                xi = 0.0 if el.a == g_node else 1.0
                local = curvature_row(el.length, fe.element_data, xi)
                T = np.kron(np.eye(4), el.axes)
                dofs = np.r_[6 * el.a:6 * el.a + 6, 6 * el.b:6 * el.b + 6]
                rows.append(local @ T @ t[dofs])
        strain_full[k] = -fibre * np.mean(rows, axis=0)
    strain = strain_full @ shapes
    # tip deflection relative to the frame attached to hub 1 (its translation and rotation about Z)
    lever = fe.point_position("tip")[0] - fe.point_position("left_bearing")[0]
    tip_full = fe.point_rows("tip")[1] - fe.point_rows("left_bearing")[1] - fe.rotation_rows("left_bearing")[2] * lever
    tip_row = tip_full @ shapes
    # quasi-static recovery of the dropped modes in these outputs: output_d diag(1/omega^2) U_p,d^T per point
    outputs_d = np.vstack([strain_full, tip_full[None, :]]) @ dropped_shapes / np.maximum(dropped_omega, 1e-9) ** 2
    correction = np.zeros((3, len(CORRECTION_POINTS), 3))
    for k, name in enumerate(CORRECTION_POINTS):
        correction[:, k, :] = outputs_d @ (fe.point_rows(name) @ dropped_shapes).T
    return ReducedFrame(fe, shapes, omega, dropped, counts, f_c, sym(soft), sym(d), sym(g_x), sym(g_y), gyro,
                        point_rows, points, rot, tilt_rows, strain, tip_row, correction, fe.mass_properties,
                        params.structure.modal_damping_ratio,
                        {"frequencies_hz": (omega / (2 * np.pi)).tolist(), "dropped_modes_hz": list(dropped),
                         "basis": counts, "tilt_model": fe.tilt.model, "tilt_stiffness": fe.tilt.stiffness,
                         "tilt_free_play_rad": fe.tilt.free_play})


def _reduction_tilt(params) -> TiltSprings:
    """The bearing tilt model as far as the reduction depends on it: with free play the springs act in the
    right-hand side only (not in the FE stiffness, not in the unit load cases), so the free play 2c/L, i.e.
    the clearance, does not change the reduced body."""
    tilt = tilt_springs(params)
    return dataclasses.replace(tilt, free_play=0.0) if tilt.mode == TILT_FREE_PLAY else tilt


def _cache_key(params) -> str:
    return repr((params.structure, params.hydraulics.rod_attachment, params.hydraulics.support_position,
                 params.motion.initial_angle, params.effects.shell_load, params.effects.dynamic_stiffening,
                 params.solver.flexible_max_step, params.environment.gravity, _reduction_tilt(params)))


_REDUCED: dict = {}


def reduced_frame(params) -> ReducedFrame:
    """The reduced body of these parameters (memoised: the FE model and its reduction take ~0.3 s). Runs that
    differ only in the clearance (a study, a calibration) share one reduction; each gets its own tilt free
    play."""
    key = _cache_key(params)
    out = _REDUCED.get(key)
    if out is None:
        if len(_REDUCED) > 16:
            _REDUCED.clear()
        out = _REDUCED[key] = _reduce(params)
    tilt = tilt_springs(params)
    if out.fe.tilt != tilt:
        out = dataclasses.replace(out, fe=dataclasses.replace(out.fe, tilt=tilt),
                                  info={**out.info, "tilt_free_play_rad": tilt.free_play})
    return out


# ========================================================================================== body vector

POINT_ORDER = ("left_bearing", "right_bearing", "cylinder_B", "lumped_mass", "tip")
assert POINT_ORDER == fr.POINT_NAMES


def flexible_frame_vector(params, reduced: ReducedFrame | None = None) -> np.ndarray:
    """The body vector of the flexible frame: frame.py's header (kind, coordinates, mass moments, points)
    followed by the modal data (layout FX_* of model/flexible_frame.py)."""
    red = reduced or reduced_frame(params)
    n = red.n_modes
    mass, first, second = red.mass_properties
    blocks = [("omega2", red.frequencies ** 2), ("damp", 2.0 * red.damping_ratio * red.frequencies),
              ("fc", red.centrifugal_load), ("md", (red.softening - red.stiffening_centrifugal).ravel()),
              ("gx", red.stiffening_x.ravel()), ("gy", red.stiffening_y.ravel()),
              ("points", np.concatenate([red.point_rows[p].ravel() for p in POINT_ORDER])),
              ("rotation", red.hub_rotation_rows.ravel()), ("strain", red.strain_rows.ravel()), ("tip", red.tip_row),
              ("correction", red.output_correction.ravel()), ("tilt", red.tilt_rows.ravel())]
    size = FX_HEADER + sum(b.size for _, b in blocks)
    v = np.zeros(size)
    v[fr.BODY_KIND] = fr.BODY_FLEXIBLE
    v[fr.N_BODY_COORDINATES] = N_RIGID + n
    v[fr.MASS] = mass
    v[fr.S_X:fr.S_Z + 1] = first
    v[fr.P_XX], v[fr.P_YY], v[fr.P_ZZ] = second[0, 0], second[1, 1], second[2, 2]
    v[fr.P_XY], v[fr.P_XZ], v[fr.P_YZ] = second[0, 1], second[0, 2], second[1, 2]
    v[fr.POINTS:fr.POINTS + 3 * fr.N_POINTS] = np.concatenate([red.points[p] for p in POINT_ORDER])
    v[FX_N] = n
    v[FX_STIFFENING] = 1.0 if params.effects.dynamic_stiffening else 0.0
    tilt = red.fe.tilt
    v[FX_TILT_MODE] = tilt.mode
    v[FX_TILT_STIFFNESS] = tilt.stiffness
    v[FX_TILT_PLAY] = tilt.free_play
    offset = FX_HEADER
    slots = (FX_O_OMEGA2, FX_O_DAMP, FX_O_FC, FX_O_MD, FX_O_GX, FX_O_GY, FX_O_POINTS, FX_O_ROTATION,
             FX_O_STRAIN, FX_O_TIP, FX_O_CORRECTION, FX_O_TILT)
    for slot, (_, data) in zip(slots, blocks):
        v[slot] = offset
        v[offset:offset + data.size] = data
        offset += data.size
    return v


def coordinate_names(n_modes: int) -> tuple[str, ...]:
    return RIGID_NAMES + tuple(f"eta_{k + 1}" for k in range(n_modes))


def initial_coordinates(params, reduced: ReducedFrame | None = None) -> np.ndarray:
    """Frame at rest, elastically in equilibrium with gravity while the journals hold the hub centres on
    the journal centres and the cylinder holds it; hub 2 (the encoder) at motion.initial_angle.

    (Starting the modes from 0 would drop the frame elastically at t = 0 and ring through the actuation:
    1.5 % damping of an 18 Hz mode decays in 0.6 s.) Linear statics of the reduced body at the initial angle.
    """
    red = reduced or reduced_frame(params)
    n = red.n_modes
    nb = N_RIGID + n
    th = params.motion.initial_angle
    c, s = math.cos(th), math.sin(th)
    g = params.environment.gravity if params.effects.gravity else 0.0
    mass, first, _ = red.mass_properties
    sux = c * first[0] - s * first[1]
    q_ext = np.zeros(nb)
    q_ext[1] = -g * mass
    q_ext[3] = -g * sux

    def jac(name):
        pos = red.points[name]
        u = np.array([c * pos[0] - s * pos[1], s * pos[0] + c * pos[1], pos[2]])
        rows = red.point_rows[name]
        j = np.zeros((3, nb))
        j[:, :3] = np.eye(3)
        j[:, 3] = (-u[1], u[0], 0.0)
        j[0, 4:] = c * rows[0] - s * rows[1]
        j[1, 4:] = s * rows[0] + c * rows[1]
        j[2, 4:] = rows[2]
        return j

    j_left, j_right, j_b = jac("left_bearing"), jac("right_bearing"), jac("cylinder_B")
    e_loc = cylinder_direction(params)
    e = np.array([c * e_loc[0] - s * e_loc[1], s * e_loc[0] + c * e_loc[1], e_loc[2]])
    g_b = j_b.T @ e
    reactions = np.vstack([j_left, j_right[:2]])           # 5 force components on the bearings
    rot = np.zeros(nb)
    rot[3] = 1.0
    rot[4:] = red.hub_rotation_rows[1]
    k_q = np.zeros((nb, nb))
    k_q[4:, 4:] = np.diag(red.frequencies ** 2)
    tilt_rows = []
    if red.fe.tilt.mode == TILT_FREE_PLAY:
        for h in range(2):
            rows = np.zeros((2, nb))
            rows[:, 4:] = red.tilt_rows[h]
            tilt_rows.append(rows)
    q, _ = static_with_tilt_springs(k_q, np.column_stack([reactions.T, g_b]), np.vstack([reactions, rot]), q_ext,
                                     tilt_rows, red.fe.tilt)
    q[3] += th
    return q
