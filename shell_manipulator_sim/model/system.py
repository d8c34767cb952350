"""Assembly of the manipulator model into one compiled state derivative (model-reference §9.1).

State vector y (n_q = n_body + 3 generalised coordinates: the structural body's, then the support
displacement u_A of point A):

    [ q (n_q), q' (n_q), p_A, p_B, x_v, x_v', z, h, F_v, v_filter, e_integral ]

The generalised accelerations come from M(q) q'' = Q, with M the body's mass matrix plus the cylinder point
masses (mapped from the (r_A, r_B) space by the Jacobian of B) plus the support mass, and Q gravity,
quadratic-velocity terms, joint forces and torques (model/contact.py), the cylinder force +F_C e on B and
-F_C e on A (model/hydraulics.py, friction from model/friction.py) and the support spring.

Structural body (`effects.flexible_frame`): the rigid frame (model/frame.py, 6 coordinates, dense Cholesky)
or the reduced flexible frame (model/flexible_frame.py, X, Y, Z, theta + n modal coordinates). The flexible
body's mass matrix is block diagonal (4 x 4 rigid block, identity on the mean-axis modes); the cylinder and
support add J_B^T (c1 I + c2 e e^T) J_B, a rank-3 term, so M x = b is solved by Woodbury (`woodbury_solve`):
a closed-form 4 x 4 solve and a 3 x 3 system instead of a (4 + n)^3 / 6 dense factorisation. Joint torques act
through the hub's rotation Jacobian (for the flexible frame the hubs turn elastically too, and the joint loads
go straight into modal form: no Jacobian rows are written for the hubs).

Cylinder friction needs the piston acceleration a, which is only known once the dynamics are solved.
Explicit choice: a is the derivative of a first-order filter on the piston velocity,
v_filter' = (v - v_filter) / tau_a, a = (v - v_filter) / tau_a (tau_a = ACCELERATION_FILTER_TIME); friction
uses a only for the sign of v a (accelerating or decelerating film phase), where a 2 ms lag is harmless.

The compiled code gets a header vector P (`records.HEADER`) and one float64 vector per module (frame.py,
contact.py, hydraulics.py, reference.py, friction.py), each laid out by its own module. Outputs (forces,
gaps, ...) are written into an `aux` vector at every evaluation (`records.OUTPUTS`); the solver uses the gaps
of the four contacts (radial/axial, left/right) for event latching. The linear solves are
model/linear_solve.py, building the model from the parameters model/build.py.

Speed: the hot path creates no array views and unpacks no tuples of arrays (numba reference-counts each,
with atomic operations that cost more than the arithmetic); matrices live in rows of one work array W
(`make_workspace`), small vectors are passed as scalars.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from . import contact as ct
from . import flexible_frame as ff
from . import frame as fr
from . import hydraulics as hy
from . import reference as rf
from .friction import N_FRICTION_STATES, friction_rhs
from .linear_solve import cholesky_solve, woodbury_solve
from .records import DRIVE_PRESSURE, FEEDBACK_PISTON, LATCH_AT, OUT, H, X

ACCELERATION_FILTER_TIME = 2e-3     # s, tau_a of the piston-acceleration estimate for friction
assert N_FRICTION_STATES == 3 and X.friction_F_v - X.friction_z == 2

# ---- work arrays: W (n_q + W_EXTRA_ROWS, n_q) rows and the small vector S -------------------------------
W_EXTRA_ROWS = 15                 # rows after the n_q x n_q mass matrix
ROW_Q, ROW_JP, ROW_JB, ROW_G = 0, 1, 4, 7   # offsets from n_q: forces, joint-point Jacobian, J_B, g = J_B^T e
ROW_ROT = 8                       # rotation Jacobian row of a hub
ROW_MD, ROW_GX, ROW_GY = 9, 10, 11   # flexible body: (M_soft - D) eta, G_x eta, G_y eta
ROW_Z = 12                        # 3 scratch rows of the Woodbury solve
S_CACHE = 0                       # body cache (frame.CACHE_LENGTH)
S_FAB = 16                        # cylinder point-mass forces on A and B (6)
S_LENGTH = 32


def make_workspace(n_q: int) -> tuple[np.ndarray, np.ndarray]:
    """Scratch of the compiled derivative (allocated once per simulator): W and S."""
    assert fr.CACHE_LENGTH <= S_FAB
    return np.zeros((n_q + W_EXTRA_ROWS, max(n_q, 6))), np.zeros(S_LENGTH)


# ---- compiled derivative ---------------------------------------------------------------------------------

@numba.njit(cache=True, error_model="numpy")
def interpolate_input(t, tin, values):
    """Linear interpolation of a measured input, held constant outside its time range."""
    n = tin.size
    if n == 0:
        return 0.0
    if t <= tin[0]:
        return values[0]
    if t >= tin[n - 1]:
        return values[n - 1]
    i = np.searchsorted(tin, t) - 1
    w = (t - tin[i]) / (tin[i + 1] - tin[i])
    return values[i] + w * (values[i + 1] - values[i])



# ---- structural body dispatch (rigid: frame.py, flexible: flexible_frame.py) ----------------------------

@numba.njit(cache=True, error_model="numpy")
def body_setup(y, nq, bv, S, gravity, W, row):
    """Prepare the body, write its mass matrix (flexible: the rigid block only) and add its forces to W[row]."""
    if bv[fr.BODY_KIND] == fr.BODY_FLEXIBLE:
        ff.flex_prepare(y, bv, S, W, nq + ROW_MD)
        ff.flex_rigid_mass_matrix(y, bv, S, W)
        ff.flex_forces(y, nq, bv, S, gravity, W, row, nq + ROW_MD, nq + ROW_GX, nq + ROW_GY)
    else:
        fr.body_prepare(y, bv, S)
        fr.body_mass_matrix(y, bv, S, W)
        fr.body_forces(y, nq, bv, S, gravity, W, row)


@numba.njit(cache=True, error_model="numpy")
def body_point(y, nq, bv, S, k, W, row):
    if bv[fr.BODY_KIND] == fr.BODY_FLEXIBLE:
        return ff.flex_point(y, nq, bv, S, k, W, row)
    return fr.body_point(y, nq, bv, S, k, W, row)


@numba.njit(cache=True, error_model="numpy")
def hub_rotation(y, nq, bv, side, W, row):
    """(angle, rate) of hub `side` about Z; its Jacobian row into W[row, :n_body]."""
    if bv[fr.BODY_KIND] == fr.BODY_FLEXIBLE:
        return ff.flex_hub_rotation(y, nq, bv, side, W, row)
    for j in range(fr.N_RIGID):
        W[row, j] = 0.0
    W[row, fr.I_THETA] = 1.0
    return y[fr.I_THETA], y[nq + fr.I_THETA]


@numba.njit(cache=True, error_model="numpy")
def point_history(Y, nq, bv, k, W, S, out):
    """Global position and velocity (6 columns of out) of attachment point k at every row of the states Y."""
    for i in range(Y.shape[0]):
        y = Y[i]
        fr.body_prepare(y, bv, S)
        r0, r1, r2, v0, v1, v2, c0, c1, c2 = body_point(y, nq, bv, S, k, W, nq + ROW_JP)
        out[i, 0] = r0
        out[i, 1] = r1
        out[i, 2] = r2
        out[i, 3] = v0
        out[i, 4] = v1
        out[i, 5] = v2


@numba.njit(cache=True, error_model="numpy")
def hub_angle_history(Y, nq, bv, side, W, out):
    for i in range(Y.shape[0]):
        angle, rate = hub_rotation(Y[i], nq, bv, side, W, nq + ROW_ROT)
        out[i] = angle


@numba.njit(cache=True, error_model="numpy")
def elastic_outputs(y, nq, bv):
    if bv[fr.BODY_KIND] == fr.BODY_FLEXIBLE:
        return ff.flex_elastic_outputs(y, nq, bv)
    return fr.body_elastic_outputs(y, nq, bv)


@numba.njit(cache=True, error_model="numpy")
def nominal_pin_length(theta, bv, hv):
    """(|B - A|, d|B - A|/d theta) of the nominal frame (rigid, support undeflected) at angle theta."""
    base = fr.POINTS + 3 * fr.POINT_CYLINDER_B
    c = math.cos(theta)
    s = math.sin(theta)
    bx = c * bv[base] - s * bv[base + 1]
    by = s * bv[base] + c * bv[base + 1]
    dx = bx - hv[hy.A_X]
    dy = by - hv[hy.A_Y]
    dz = bv[base + 2] - hv[hy.A_Z]
    length = math.sqrt(dx * dx + dy * dy + dz * dz)
    return length, (-dx * by + dy * bx) / length


@numba.njit(cache=True, error_model="numpy")
def piston_feedback_angle(theta_ref, rate_ref, x_p, v_p, P, bv, hv):
    """The flexible frame's controller feedback: the luffing angle and rate from the piston position sensor
    (collocated with the valve's actuator), mapped to angle units by the nominal kinematics:
    theta_ref + (x_p - x_p,ref) / l'.

    Why not the hub-2 encoder (the rigid frame's feedback, kept there unchanged): with the flexible frame the
    encoder sits across the frame's soft twist (hub 2 turns against hub 1 with 1e5 N m/rad) and the loop
    through it destabilises the luffing/twist mode at ~13 Hz at K_p = 2 (a growing limit cycle with the hubs
    hammering their axial stops). The piston loop holds the cylinder, so the frame's sinking into a larger
    clearance no longer shows in the piston position.
    """
    length, lever = nominal_pin_length(theta_ref, bv, hv)
    x_ref = length - P[H.pin_nominal]
    return theta_ref + (x_p - x_ref) / lever, v_p / lever


@numba.njit(cache=True, error_model="numpy")
def support_point(y, nb, nq, hv):
    """Position and velocity of support point A (6 scalars)."""
    if hv[hy.SUPPORT_ON] != 0.0:
        return (hv[hy.A_X] + y[nb], hv[hy.A_Y] + y[nb + 1], hv[hy.A_Z] + y[nb + 2],
                y[nq + nb], y[nq + nb + 1], y[nq + nb + 2])
    return hv[hy.A_X], hv[hy.A_Y], hv[hy.A_Z], 0.0, 0.0, 0.0


@numba.njit(cache=True, error_model="numpy")
def system_rhs(t, y, D, row, P, bv, jp, hv, rv, fp, latch, tin, pin_a, pin_b, aux, W, S):
    """D[row, :] = f(t, y); outputs into aux. Returns False if the mass matrix is not positive definite."""
    nb = int(P[H.n_body])
    nq = nb + 3
    rq = nq + ROW_Q
    rjp = nq + ROW_JP
    rjb = nq + ROW_JB
    rg = nq + ROW_G
    gravity = P[H.gravity]
    o = 2 * nq

    for i in range(nq):
        W[rq, i] = 0.0             # (the body writes its whole mass-matrix block itself)
    flexible = bv[fr.BODY_KIND] == fr.BODY_FLEXIBLE
    rrot = nq + ROW_ROT
    body_setup(y, nq, bv, S, gravity, W, rq)

    # ---- the two clearance joints (journals fixed at (0, 0, +-b))
    b = jp[ct.HALF_SPAN]
    force_x = 0.0              # non-gravity external force on the frame (flexible: acceleration stiffening)
    force_y = 0.0
    for side in range(2):
        if flexible:        # no Jacobian rows: the joint's force and torque are applied in modal form below
            r0, r1, r2, v0, v1, v2, hx, hy_ = ff.flex_point_state(y, nq, bv, S, side)
            angle, omega = ff.flex_hub_angle(y, nq, bv, side)
        else:
            r0, r1, r2, v0, v1, v2, c0, c1, c2 = body_point(y, nq, bv, S, side, W, rjp)
            angle, omega = hub_rotation(y, nq, bv, side, W, rrot)
        ex = -r0
        ey = -r1
        k = side
        fx, fy, tq, delta, vn, fn = ct.radial_joint(ex, ey, v0, v1, omega, latch[LATCH_AT.rate + k],
                                                    latch[LATCH_AT.flag + k] != 0.0, jp)
        sign = 1.0 if side == 0 else -1.0
        s_ax = r2 - sign * b
        ka = 2 + side
        fz, ta, delta_a, rate_a = ct.axial_joint(sign, s_ax, v2, omega, latch[LATCH_AT.rate + ka],
                                                 latch[LATCH_AT.flag + ka] != 0.0, jp)
        torque = tq + ta + ct.viscous_joint_torque(omega, jp)
        if flexible:
            ff.flex_apply_hub_load(y, bv, S, side, hx, hy_, fx, fy, fz, torque, W, rq)
        else:
            for j in range(nb):
                W[rq, j] += W[rjp, j] * fx + W[rjp + 1, j] * fy + W[rjp + 2, j] * fz + W[rrot, j] * torque
        force_x += fx
        force_y += fy
        base = OUT.joint_left if side == 0 else OUT.joint_right
        aux[base] = fx
        aux[base + 1] = fy
        aux[base + 2] = fz
        aux[base + 3] = torque
        ebase = OUT.eccentricity_left if side == 0 else OUT.eccentricity_right
        aux[ebase] = ex
        aux[ebase + 1] = ey
        aux[ebase + 2] = s_ax
        aux[OUT.gap + k] = delta
        aux[OUT.gap_rate + k] = vn
        aux[OUT.gap + ka] = delta_a
        aux[OUT.gap_rate + ka] = rate_a
        aux[OUT.normal_force + side] = fn
        if flexible:     # the bearing's tilting moment (joints.tilt_model); the rigid frame's bearings take none
            tilt, moment = ff.flex_tilt_spring(y, bv, side, W, rq)
        else:
            tilt, moment = math.sqrt(y[fr.I_TILT_X] ** 2 + y[fr.I_TILT_Y] ** 2), 0.0
        aux[OUT.tilt + side] = tilt
        aux[OUT.tilt_moment + side] = moment

    # ---- cylinder between A (support) and B (beam 1)
    rb0, rb1, rb2, vb0, vb1, vb2, bb0, bb1, bb2 = body_point(y, nq, bv, S, fr.POINT_CYLINDER_B, W, rjb)
    ra0, ra1, ra2, va0, va1, va2 = support_point(y, nb, nq, hv)
    d0, d1, d2 = rb0 - ra0, rb1 - ra1, rb2 - ra2
    length = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    e0, e1, e2 = d0 / length, d1 / length, d2 / length
    for j in range(nb):
        W[rg, j] = W[rjb, j] * e0 + W[rjb + 1, j] * e1 + W[rjb + 2, j] * e2     # d l / d q_body
    x_p = length - hv[hy.PIN_LENGTH]
    v_p = e0 * (vb0 - va0) + e1 * (vb1 - va1) + e2 * (vb2 - va2)

    pressure_driven = P[H.drive] == DRIVE_PRESSURE
    if pressure_driven:
        p_a = interpolate_input(t, tin, pin_a)
        p_b = interpolate_input(t, tin, pin_b)
    else:
        p_a = y[o + X.p_A]
        p_b = y[o + X.p_B]
    acc = (v_p - y[o + X.piston_velocity_filter]) / P[H.acceleration_filter]
    dz, dh, dfv, f_f = friction_rhs(v_p, acc, x_p, t, p_a, p_b, y[o + X.friction_z], y[o + X.friction_h],
                                    y[o + X.friction_F_v], fp)
    f_c = hy.cylinder_force(p_a, p_b, f_f, hv)
    support_on = hv[hy.SUPPORT_ON] != 0.0
    for j in range(nb):
        W[rq, j] += f_c * W[rg, j]
    if flexible:
        ff.flex_acceleration_stiffening(y, nq, bv, S, gravity, force_x + f_c * e0, force_y + f_c * e1, W, rq,
                                        nq + ROW_GX, nq + ROW_GY)
    # support point A: its own force Q_s and mass; eliminated in closed form below
    qs0 = qs1 = qs2 = 0.0
    if support_on:
        qs0 = -f_c * e0 - hv[hy.K_SX] * y[nb] - hv[hy.C_SX] * y[nq + nb]
        qs1 = -f_c * e1 - hv[hy.K_SY] * y[nb + 1] - hv[hy.C_SY] * y[nq + nb + 1]
        qs2 = -f_c * e2 - hv[hy.K_SZ] * y[nb + 2] - hv[hy.C_SZ] * y[nq + nb + 2]
    s_a = hv[hy.M_SUPPORT]          # support block (s_a I + s_b E), E = e e^T
    s_b = 0.0
    a_ab = b_ab = 0.0
    kappa = 0.0
    lam = 0.0
    c1 = 0.0                        # body block update J_B^T (c1 I + c2 E) J_B
    c2 = 0.0
    if hv[hy.CYLINDER_INERTIA] != 0.0:
        a_aa, b_aa, a_ab, b_ab, a_bb, b_bb = hy.cylinder_inertia(ra0, ra1, ra2, rb0, rb1, rb2, va0, va1, va2,
                                                                 vb0, vb1, vb2, gravity, hv, S, S_FAB)
        # r_B'' = J_B q'' + bias_B: the bias goes to the right-hand side
        e_bias = e0 * bb0 + e1 * bb1 + e2 * bb2
        fa0 = S[S_FAB] - (a_ab * bb0 + b_ab * e_bias * e0)
        fa1 = S[S_FAB + 1] - (a_ab * bb1 + b_ab * e_bias * e1)
        fa2 = S[S_FAB + 2] - (a_ab * bb2 + b_ab * e_bias * e2)
        fb0 = S[S_FAB + 3] - (a_bb * bb0 + b_bb * e_bias * e0)
        fb1 = S[S_FAB + 4] - (a_bb * bb1 + b_bb * e_bias * e1)
        fb2 = S[S_FAB + 5] - (a_bb * bb2 + b_bb * e_bias * e2)
        for i in range(nb):
            W[rq, i] += W[rjb, i] * fb0 + W[rjb + 1, i] * fb1 + W[rjb + 2, i] * fb2
        c1 = a_bb
        c2 = b_bb
        if support_on:
            # Schur complement of the support block S = s_a I + s_b E (inverse (I - kappa E) / s_a), coupled to
            # the body through C = J_B^T (a_AB I + b_AB E): C S^-1 = (a_AB J_B^T + lam g e^T) / s_a
            qs0 += fa0
            qs1 += fa1
            qs2 += fa2
            s_a += a_aa
            s_b = b_aa
            kappa = s_b / (s_a + s_b)
            lam = b_ab * (1.0 - kappa) - a_ab * kappa
            c1 -= a_ab * a_ab / s_a
            c2 -= (a_ab * b_ab + lam * (a_ab + b_ab)) / s_a
            e_qs = e0 * qs0 + e1 * qs1 + e2 * qs2
            for i in range(nb):
                W[rq, i] -= (a_ab * (W[rjb, i] * qs0 + W[rjb + 1, i] * qs1 + W[rjb + 2, i] * qs2)
                             + lam * W[rg, i] * e_qs) / s_a
        # body block: J_B^T (c1 I + c2 E) J_B = c1 J_B^T J_B + c2 g g^T (lower triangle: Cholesky reads only it)
        if not flexible:
            for i in range(nb):
                for j in range(i + 1):
                    W[i, j] += (c1 * (W[rjb, i] * W[rjb, j] + W[rjb + 1, i] * W[rjb + 1, j]
                                      + W[rjb + 2, i] * W[rjb + 2, j]) + c2 * W[rg, i] * W[rg, j])

    for i in range(nq):
        D[row, i] = y[nq + i]
    if flexible:
        ok = woodbury_solve(W, nb, ff.N_RIGID, rq, rjb, nq + ROW_Z, c1, c2, e0, e1, e2)
    else:
        ok = cholesky_solve(W, nb, rq)
    for i in range(nb):
        D[row, nq + i] = W[rq, i]
    if support_on:
        # support accelerations: S^-1 (Q_s - C^T q_body'')
        w0, w1, w2 = qs0, qs1, qs2
        if a_ab != 0.0 or b_ab != 0.0:
            gq = 0.0
            for j in range(nb):
                qdd = W[rq, j]
                gq += W[rg, j] * qdd
                w0 -= a_ab * W[rjb, j] * qdd
                w1 -= a_ab * W[rjb + 1, j] * qdd
                w2 -= a_ab * W[rjb + 2, j] * qdd
            w0 -= b_ab * e0 * gq
            w1 -= b_ab * e1 * gq
            w2 -= b_ab * e2 * gq
        ew = kappa * (e0 * w0 + e1 * w1 + e2 * w2)
        D[row, nq + nb] = (w0 - ew * e0) / s_a
        D[row, nq + nb + 1] = (w1 - ew * e1) / s_a
        D[row, nq + nb + 2] = (w2 - ew * e2) / s_a
    else:
        D[row, nq + nb] = 0.0
        D[row, nq + nb + 1] = 0.0
        D[row, nq + nb + 2] = 0.0

    # ---- valve, chambers, controller
    theta, omega = hub_rotation(y, nq, bv, 1, W, rrot)   # encoder on hub 2
    theta_ref, rate_ref, acc_ref = rf.luffing_reference(t, rv)
    dl_dtheta = W[rg, fr.I_THETA]
    command = 0.0
    q_a = 0.0
    q_b = 0.0
    if pressure_driven:
        D[row, o + X.p_A] = 0.0
        D[row, o + X.p_B] = 0.0
        D[row, o + X.spool] = 0.0
        D[row, o + X.spool_rate] = 0.0
        D[row, o + X.controller_integral] = 0.0
        spool = 0.0
    else:
        if P[H.feedback] == FEEDBACK_PISTON:
            theta_fb, rate_fb = piston_feedback_angle(theta_ref, rate_ref, x_p, v_p, P, bv, hv)
        else:
            theta_fb, rate_fb = theta, omega
        command = rf.valve_command(theta_fb, rate_fb, y[o + X.controller_integral], theta_ref, rate_ref, dl_dtheta,
                                   p_a, hv, rv)
        if hv[hy.VALVE_DYNAMICS] != 0.0:
            spool = y[o + X.spool]
            dxv, dxvd = hy.spool_rates(spool, y[o + X.spool_rate], command, hv)
        else:
            spool = command
            dxv = 0.0
            dxvd = 0.0
        q_a, q_b = hy.valve_flows(spool, p_a, p_b, hv)
        dpa, dpb = hy.pressure_rates(p_a, p_b, x_p, v_p, q_a, q_b, hv)
        D[row, o + X.p_A] = dpa
        D[row, o + X.p_B] = dpb
        D[row, o + X.spool] = dxv
        D[row, o + X.spool_rate] = dxvd
        D[row, o + X.controller_integral] = theta_fb - theta_ref
    D[row, o + X.friction_z] = dz
    D[row, o + X.friction_h] = dh
    D[row, o + X.friction_F_v] = dfv
    D[row, o + X.piston_velocity_filter] = acc

    s1, s2, tip, tip_rate = elastic_outputs(y, nq, bv)
    if flexible:
        left = OUT.joint_left
        right = OUT.joint_right
        d1, d2, dt = ff.flex_output_correction(bv, S, aux[left], aux[left + 1], aux[left + 2], aux[right],
                                               aux[right + 1], aux[right + 2], f_c * e0, f_c * e1, f_c * e2)
        s1 += d1
        s2 += d2
        tip += dt
    aux[OUT.theta] = theta
    aux[OUT.theta_rate] = omega
    aux[OUT.x_p] = x_p
    aux[OUT.v_p] = v_p
    aux[OUT.p_A] = p_a
    aux[OUT.p_B] = p_b
    aux[OUT.F_C] = f_c
    aux[OUT.F_f] = f_f
    aux[OUT.spool] = spool
    aux[OUT.command] = command
    aux[OUT.theta_ref] = theta_ref
    aux[OUT.Q_A] = q_a
    aux[OUT.Q_B] = q_b
    aux[OUT.strain_beam1] = s1
    aux[OUT.strain_beam2] = s2
    aux[OUT.tip_deflection] = tip
    aux[OUT.tip_velocity] = tip_rate
    aux[OUT.piston_acceleration] = acc
    aux[OUT.ok] = 1.0 if ok else 0.0
    return ok


@numba.njit(cache=True, error_model="numpy")
def system_energy(t, y, P, bv, jp, hv, tin, pin_a, pin_b, W, S, out):
    """Energy terms into out: kinetic, gravity, joint elastic, support spring, oil (chambers), frame elastic [J]."""
    nb = int(P[H.n_body])
    nq = nb + 3
    rjp = nq + ROW_JP
    gravity = P[H.gravity]
    o = 2 * nq
    structure = 0.0
    if bv[fr.BODY_KIND] == fr.BODY_FLEXIBLE:
        ff.flex_prepare(y, bv, S, W, nq + ROW_MD)
        kinetic, potential, structure = ff.flex_energy(y, nq, bv, S, gravity, W, nq + ROW_MD)
    else:
        fr.body_prepare(y, bv, S)
        kinetic, potential = fr.body_energy(y, nq, bv, S, gravity, W)
    b = jp[ct.HALF_SPAN]
    joints = 0.0
    for side in range(2):
        r0, r1, r2, v0, v1, v2, c0, c1, c2 = body_point(y, nq, bv, S, side, W, rjp)
        delta = math.sqrt(r0 * r0 + r1 * r1) - jp[ct.CLEARANCE]
        sign = 1.0 if side == 0 else -1.0
        delta_a = sign * (r2 - sign * b) - jp[ct.AXIAL_CLEARANCE]
        joints += ct.joint_elastic_energy(delta, delta_a, jp)
    rb0, rb1, rb2, vb0, vb1, vb2, bb0, bb1, bb2 = body_point(y, nq, bv, S, fr.POINT_CYLINDER_B, W, rjp)
    ra0, ra1, ra2, va0, va1, va2 = support_point(y, nb, nq, hv)
    support = 0.0
    if hv[hy.SUPPORT_ON] != 0.0:
        for i in range(3):
            support += 0.5 * hv[hy.K_SX + i] * y[nb + i] ** 2
            kinetic += 0.5 * hv[hy.M_SUPPORT] * y[nq + nb + i] ** 2
    if hv[hy.CYLINDER_INERTIA] != 0.0:
        kc, vc = hy.cylinder_energy(ra0, ra1, ra2, rb0, rb1, rb2, va0, va1, va2, vb0, vb1, vb2, gravity, hv)
        kinetic += kc
        potential += vc
    d0, d1, d2 = rb0 - ra0, rb1 - ra1, rb2 - ra2
    x_p = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) - hv[hy.PIN_LENGTH]
    v_a, v_bb = hy.chamber_volumes(x_p, hv)
    if P[H.drive] == DRIVE_PRESSURE:
        p_a = interpolate_input(t, tin, pin_a)
        p_b = interpolate_input(t, tin, pin_b)
    else:
        p_a = y[o + X.p_A]
        p_b = y[o + X.p_B]
    oil = hy.chamber_energy(p_a, v_a, hv[hy.BULK]) + hy.chamber_energy(p_b, v_bb, hv[hy.BULK])
    out[0] = kinetic
    out[1] = potential
    out[2] = joints
    out[3] = support
    out[4] = oil
    out[5] = structure


@numba.njit(cache=True, error_model="numpy")
def gravity_moment_and_lever(y, P, bv, hv, W, S):
    """(generalised gravity force on the hub rotation, d l / d theta, e, l) at rest: for the holding force."""
    nb = int(P[H.n_body])
    nq = nb + 3
    rq = nq + ROW_Q
    rjb = nq + ROW_JB
    gravity = P[H.gravity]
    for i in range(nq):
        W[rq, i] = 0.0
    body_setup(y, nq, bv, S, gravity, W, rq)
    rb0, rb1, rb2, vb0, vb1, vb2, bb0, bb1, bb2 = body_point(y, nq, bv, S, fr.POINT_CYLINDER_B, W, rjb)
    ra0, ra1, ra2, va0, va1, va2 = support_point(y, nb, nq, hv)
    i_rot = fr.I_THETA
    d0, d1, d2 = rb0 - ra0, rb1 - ra1, rb2 - ra2
    length = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    e0, e1, e2 = d0 / length, d1 / length, d2 / length
    q_rot = W[rq, i_rot]
    if hv[hy.CYLINDER_INERTIA] != 0.0:
        hy.cylinder_inertia(ra0, ra1, ra2, rb0, rb1, rb2, va0, va1, va2, vb0, vb1, vb2, gravity, hv, S, S_FAB)
        q_rot += W[rjb, i_rot] * S[S_FAB + 3] + W[rjb + 1, i_rot] * S[S_FAB + 4] + W[rjb + 2, i_rot] * S[S_FAB + 5]
    lever = W[rjb, i_rot] * e0 + W[rjb + 1, i_rot] * e1 + W[rjb + 2, i_rot] * e2
    return q_rot, lever, e0, e1, e2, length

