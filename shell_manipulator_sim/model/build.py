"""Building the compiled manipulator model from the rig parameters: the packed vectors, the initial state and
the tolerances (`build_model`), and the energy check of a state (`energy_terms`)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigError
from ..numerics import single_threaded_blas
from ..params import apply_parameter_extensions
from . import contact as ct
from . import flexible_frame as ff
from . import flexible_frame_reduction as ffr
from . import frame as fr
from . import hydraulics as hy
from . import reference as rf
from .friction import friction_vector, initial_friction_state
from .kernel_cache import ensure_fresh_kernel_cache
from .records import (DRIVE_PRESSURE, DRIVE_VALVE, FEEDBACK_ENCODER, FEEDBACK_PISTON, HEADER, KIND_MANIPULATOR,
                      N_CONTACTS, OTHER_STATES, H, X, state_names)
from .system import (ACCELERATION_FILTER_TIME, gravity_moment_and_lever, make_workspace, nominal_pin_length,
                     system_energy)


@dataclass
class Model:
    """The packed model: header, module vectors, initial state, tolerances and names (`build_model`)."""

    params: object
    P: np.ndarray
    bv: np.ndarray
    jp: np.ndarray
    hv: np.ndarray
    rv: np.ndarray
    fp: np.ndarray
    y0: np.ndarray
    atol: np.ndarray
    names: list[str]
    n_body: int
    pressure_driven: bool
    holding_force: float
    pin_length: float
    info: dict = field(default_factory=dict)

    @property
    def n_q(self) -> int:
        return self.n_body + 3

    @property
    def blocks(self) -> tuple[np.ndarray, ...]:
        return self.bv, self.jp, self.hv, self.rv, self.fp

    def index(self, name: str) -> int:
        return self.names.index(name)


@single_threaded_blas()      # the model's numbers must not depend on the BLAS threads (numerics.py)
def build_model(params, initial_pressures: tuple[float, float] | None = None,
                pressure_driven: bool | None = None, source: str = "parameters") -> Model:
    """Pack the rig parameters into the compiled model and find the initial state.

    Parameter-kind extensions are folded in first (`apply_parameter_extensions`). Initial state (seed §5.2):
    hub centres on the journal centres, frame at rest at motion.initial_angle, the support pre-deflected by
    the holding force, chamber pressures holding the frame (valve mode; `initial_pressures` overrides, and
    in pressure mode they are the first input samples), friction states after a long dwell.
    """
    ensure_fresh_kernel_cache()      # before the first compiled call of this process
    params = apply_parameter_extensions(params)
    if pressure_driven is None:
        pressure_driven = params.motion.drive_mode == "pressure"
    h = params.hydraulics
    reduced = None
    if params.effects.flexible_frame:
        reduced = ffr.reduced_frame(params)
        bv = ffr.flexible_frame_vector(params, reduced)
        body_names = ffr.coordinate_names(reduced.n_modes)
    else:
        bv = fr.frame_vector(params)
        body_names = fr.COORDINATE_NAMES
    nb = int(bv[fr.N_BODY_COORDINATES])
    nq = nb + 3
    jp = ct.joint_vector(params, source)
    rv = rf.reference_vector(params)
    fp = friction_vector(params)
    P = np.zeros(HEADER.size)
    P[H.kind] = KIND_MANIPULATOR
    P[H.drive] = DRIVE_PRESSURE if pressure_driven else DRIVE_VALVE
    P[H.gravity] = params.environment.gravity if params.effects.gravity else 0.0
    P[H.n_body] = nb
    P[H.acceleration_filter] = ACCELERATION_FILTER_TIME
    P[H.settle_time] = params.motion.settle_time
    P[H.feedback] = FEEDBACK_PISTON if params.effects.flexible_frame else FEEDBACK_ENCODER
    P[H.n_contacts] = N_CONTACTS

    names = state_names(body_names)
    y0 = np.zeros(2 * nq + OTHER_STATES.size)
    y0[:nb] = (ffr.initial_coordinates(params, reduced) if reduced is not None
               else fr.initial_body_coordinates(params))
    o = 2 * nq
    y0[o + X.friction_z:o + X.friction_F_v + 1] = initial_friction_state(fp)
    W, S = make_workspace(nq)
    z_b = bv[fr.POINTS + 3 * fr.POINT_CYLINDER_B + 2]
    support_z = z_b + h.support_axial_offset
    P[H.pin_nominal] = nominal_pin_length.py_func(params.motion.initial_angle, bv,
                                                  hy.hydraulic_vector(params, 1.0, support_z))[0]
    stiffness = np.asarray(h.support_stiffness, float)

    # holding force: fixed point over the support pre-deflection (it moves A, so the lever, a little)
    u_a = np.zeros(3)
    force = 0.0
    pin_length = 1.0
    for _ in range(3):
        hv = hy.hydraulic_vector(params, pin_length, support_z)
        y0[nb:nq] = u_a
        q_rot, lever, e0, e1, e2, length = gravity_moment_and_lever(y0, P, bv, hv, W, S)
        if abs(lever) < 1e-9:
            raise ConfigError(source, "hydraulics.rod_attachment", "the cylinder has no lever arm about the hub axis")
        force = -q_rot / lever
        pin_length = length
        support_force = force
        if pressure_driven and initial_pressures is not None:   # the measured pressures load the support
            support_force = (initial_pressures[0] * h.area_rodless - initial_pressures[1] * h.area_rod_side
                             + hv[hy.F_OFFSET])
        if params.effects.support_compliance:
            u_a = -support_force * np.array([e0, e1, e2]) / stiffness
    hv = hy.hydraulic_vector(params, pin_length, support_z)
    y0[nb:nq] = u_a
    pressure_force = force - hv[hy.F_OFFSET]       # p_A s_A - p_B s_B holding the frame
    if initial_pressures is None:
        initial_pressures = hy.holding_pressures(pressure_force, params)
    y0[o + X.p_A], y0[o + X.p_B] = initial_pressures

    s = params.solver
    atol = np.empty_like(y0)
    atol[:nq] = s.atol_position
    atol[nq:2 * nq] = s.atol_velocity
    atol[o:] = s.atol_other
    atol[o + X.p_A] = atol[o + X.p_B] = s.atol_pressure
    atol[o + X.friction_z] = s.atol_position          # bristle deflection [m]
    atol[o + X.piston_velocity_filter] = s.atol_velocity
    info = {"mass": float(bv[fr.MASS]), "support_deflection": u_a.tolist(),
            "holding_pressures": tuple(float(v) for v in initial_pressures),
            "frame": "flexible" if reduced is not None else "rigid"}
    if reduced is not None:
        # a modal coordinate's tolerance: the value that moves an attachment point or the tip by atol; the rates'
        # own (looser) one: the rate of the 21 Hz mode during the axial-stop rattling bounded most rejected steps
        reach = np.max(np.abs(np.vstack([reduced.point_rows[p] for p in ffr.POINT_ORDER])), axis=0)
        reach = np.maximum(reach, 1e-12)
        atol[ff.N_RIGID:nb] = s.atol_position / reach
        atol[nq + ff.N_RIGID:nq + nb] = s.atol_modal_velocity / reach
        info.update(reduced.info)
    return Model(params, P, bv, jp, hv, rv, fp, y0, atol, names, nb, bool(pressure_driven), float(force),
                 float(pin_length), info)


def energy_terms(model: Model, t: float, y: np.ndarray, inputs=(np.zeros(0), np.zeros(0), np.zeros(0))) -> np.ndarray:
    """(kinetic, gravity, joint elastic, support spring, oil, frame elastic) energies [J] of state y (plain
    call, for checks). The frame's elastic energy holds the gravity part of the geometric stiffness."""
    out = np.zeros(6)
    W, S = make_workspace(model.n_q)
    system_energy(float(t), np.ascontiguousarray(y, dtype=float), model.P, model.bv, model.jp, model.hv,
                  *inputs, W, S, out)
    return out
