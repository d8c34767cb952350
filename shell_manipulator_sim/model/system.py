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

The compiled code gets a header vector P (H_* below) and one float64 vector per module (frame.py,
contact.py, hydraulics.py, reference.py, friction.py), each laid out by its own module. Outputs (forces,
gaps, ...) are written into an `aux` vector at every evaluation (AUX_* below); the solver uses the gaps of
the four contacts (radial/axial, left/right) for event latching.

Speed: the hot path creates no array views and unpacks no tuples of arrays (numba reference-counts each,
with atomic operations that cost more than the arithmetic); matrices live in rows of one work array W
(`make_workspace`), small vectors are passed as scalars.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numba
import numpy as np

from ..errors import ConfigError
from ..numerics import single_threaded_blas


def _kernel_cache_dirs(package, folder: str) -> list:
    """Where numba caches the kernels of package/folder: next to the sources, and under NUMBA_CACHE_DIR when
    that is set (numba's own layout there: <folder>_<sha1 of the source directory>)."""
    import hashlib

    dirs = [package / folder / "__pycache__"]
    custom = os.environ.get("NUMBA_CACHE_DIR", "")
    if custom:
        source_dir = os.path.abspath(package / folder)
        dirs.append(Path(os.path.abspath(custom)) / f"{folder}_{hashlib.sha1(source_dir.encode()).hexdigest()}")
    return dirs


def _purge_stale_kernel_cache() -> None:
    """Drop numba's cached compiled kernel when any model/ or solver/ source changed.

    numba keys a cached function on its own file's timestamp only, but the compiled derivative and step
    loop contain code from several files (contact, frame, hydraulics, friction, ...): after an edit of one
    of those, the cached kernel would silently run the old code. So: hash all sources of model/ and
    solver/ and, when the hash differs from the stamp of a cache directory (each has its own: the default
    one beside the sources and a NUMBA_CACHE_DIR, e.g. the generic-CPU run of .ci/run), delete the cache
    files of the modules whose functions call into other files (CROSS_MODULE_KERNELS) there.
    """
    import hashlib

    package = Path(__file__).resolve().parent.parent
    digest = hashlib.sha1()
    for folder in ("model", "solver"):
        for source in sorted((package / folder).glob("*.py")):
            digest.update(source.name.encode())
            digest.update(source.read_bytes())
    caches = list(zip(_kernel_cache_dirs(package, "model"), _kernel_cache_dirs(package, "solver")))
    for model_cache, solver_cache in caches:
        stamp = model_cache / "kernel-sources.sha1"
        try:
            if stamp.is_file() and stamp.read_text() == digest.hexdigest():
                continue
            for cache in (model_cache, solver_cache):
                for entry in cache.glob("*.nb[ic]"):
                    if entry.name.startswith(CROSS_MODULE_KERNELS):
                        entry.unlink(missing_ok=True)
            stamp.parent.mkdir(parents=True, exist_ok=True)
            tmp = stamp.with_name(f"{stamp.name}.{os.getpid()}")
            tmp.write_text(digest.hexdigest())
            os.replace(tmp, stamp)
        except OSError:      # read-only install: numba then caches elsewhere; nothing we can do here
            pass


CROSS_MODULE_KERNELS = ("system.", "reference.", "problems.", "rkf45.", "flexible_frame.")
_purge_stale_kernel_cache()

from . import contact as ct  # noqa: E402  (after the cache check: nothing compiled is loaded before it)
from . import flexible_frame as ff  # noqa: E402
from . import frame as fr  # noqa: E402
from . import hydraulics as hy  # noqa: E402
from . import reference as rf  # noqa: E402
from ..params import apply_parameter_extensions  # noqa: E402
from .friction import N_FRICTION_STATES, friction_rhs, friction_vector, initial_friction_state  # noqa: E402

ACCELERATION_FILTER_TIME = 2e-3     # s, tau_a of the piston-acceleration estimate for friction

# ---- header of P ---------------------------------------------------------------------------------------
(H_KIND, H_DRIVE, H_GRAVITY, H_NB, H_ACC_FILTER, H_SETTLE, H_N_CONTACTS, H_PIN_NOMINAL, H_FEEDBACK) = range(9)
FEEDBACK_ENCODER, FEEDBACK_PISTON = 0, 1   # what the valve controller feeds back (rigid: encoder, flexible: piston)
HEADER_LENGTH = 16
KIND_MANIPULATOR = 0
DRIVE_VALVE, DRIVE_PRESSURE = 0, 1
N_CONTACTS = 4                      # radial left, radial right, axial left, axial right
CONTACT_NAMES = ("left radial", "right radial", "left axial", "right axial")

# ---- states after the coordinates and their rates (offset 2 n_q) ---------------------------------------
X_PA, X_PB, X_SPOOL, X_SPOOL_RATE, X_Z, X_H, X_FV, X_VFILT, X_EINT = range(9)
N_OTHER_STATES = 9
assert N_FRICTION_STATES == 3 and X_FV - X_Z == 2

# ---- aux outputs -----------------------------------------------------------------------------------------
(AUX_THETA, AUX_RATE, AUX_XP, AUX_VP, AUX_PA, AUX_PB, AUX_FC, AUX_FF,
 AUX_FLX, AUX_FLY, AUX_FLZ, AUX_TL, AUX_FRX, AUX_FRY, AUX_FRZ, AUX_TR,
 AUX_ELX, AUX_ELY, AUX_ELZ, AUX_ERX, AUX_ERY, AUX_ERZ,
 AUX_GAP0, AUX_GAP1, AUX_GAP2, AUX_GAP3, AUX_RATE0, AUX_RATE1, AUX_RATE2, AUX_RATE3,
 AUX_FNL, AUX_FNR, AUX_SPOOL, AUX_COMMAND, AUX_THETA_REF, AUX_QA, AUX_QB,
 AUX_STRAIN1, AUX_STRAIN2, AUX_TIP, AUX_TIP_RATE, AUX_ACC,
 AUX_TILT_LEFT, AUX_TILT_RIGHT, AUX_TILT_MOMENT_LEFT, AUX_TILT_MOMENT_RIGHT, AUX_OK) = range(47)
N_AUX = 47
AUX_GAP = AUX_GAP0
AUX_GAP_RATE = AUX_RATE0
AUX_NAMES = ("theta", "theta_rate", "x_p", "v_p", "p_A", "p_B", "F_C", "F_f",
             "F_left_x", "F_left_y", "F_left_z", "torque_left", "F_right_x", "F_right_y", "F_right_z", "torque_right",
             "e_left_x", "e_left_y", "e_left_z", "e_right_x", "e_right_y", "e_right_z",
             "gap_left", "gap_right", "gap_axial_left", "gap_axial_right",
             "gap_rate_left", "gap_rate_right", "gap_rate_axial_left", "gap_rate_axial_right",
             "F_n_left", "F_n_right", "spool", "command", "theta_ref", "Q_A", "Q_B",
             "strain_beam1", "strain_beam2", "tip_deflection", "tip_velocity", "piston_acceleration",
             "tilt_left", "tilt_right", "tilt_moment_left", "tilt_moment_right", "ok")
assert len(AUX_NAMES) == N_AUX

# ---- latch vector: per contact the latched onset rate, then the in-contact flags ---------------------------
LATCH_RATE = 0
LATCH_FLAG = N_CONTACTS
N_LATCH = 2 * N_CONTACTS

# ---- work arrays: W (n_q + W_EXTRA_ROWS, n_q) rows and the small vector S -------------------------------
W_EXTRA_ROWS = 15                 # rows after the n_q x n_q mass matrix
ROW_Q, ROW_JP, ROW_JB, ROW_G = 0, 1, 4, 7   # offsets from n_q: forces, joint-point Jacobian, J_B, g = J_B^T e
ROW_ROT = 8                       # rotation Jacobian row of a hub
ROW_MD, ROW_GX, ROW_GY = 9, 10, 11   # flexible body: (M_soft - D) eta, G_x eta, G_y eta
ROW_Z = 12                        # 3 scratch rows of the Woodbury solve
S_CACHE = 0                       # body cache (frame.CACHE_LENGTH)
S_FAB = 16                        # cylinder point-mass forces on A and B (6)
S_LENGTH = 32


def state_names(n_body: int, body_names: tuple[str, ...]) -> list[str]:
    coords = list(body_names) + ["support_x", "support_y", "support_z"]
    return (coords + [f"{c}_rate" for c in coords] +
            ["p_A", "p_B", "spool", "spool_rate", "friction_z", "friction_h", "friction_F_v",
             "piston_velocity_filter", "controller_integral"])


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


@numba.njit(cache=True, error_model="numpy")
def cholesky_solve(W, n, row):
    """Solve M x = b in place for symmetric positive definite M = W[:n, :n] (lower triangle used, destroyed)
    and b = W[row, :n] (overwritten by x). The reciprocals of the diagonal are kept on the diagonal."""
    if not cholesky_factor(W, n):
        return False
    cholesky_apply(W, n, row)
    return True


@numba.njit(cache=True, error_model="numpy")
def cholesky_factor(W, n):
    """L L^T of W[:n, :n] in place (lower triangle, reciprocal diagonal); False if not positive definite."""
    for j in range(n):
        s = W[j, j]
        for k in range(j):
            s -= W[j, k] * W[j, k]
        if not s > 0.0:
            return False
        inv = 1.0 / math.sqrt(s)
        W[j, j] = inv
        for i in range(j + 1, n):
            s = W[i, j]
            for k in range(j):
                s -= W[i, k] * W[j, k]
            W[i, j] = s * inv
    return True


@numba.njit(cache=True, error_model="numpy")
def cholesky_apply(W, n, row):
    """W[row, :n] <- M^-1 W[row, :n] with the factor of `cholesky_factor`."""
    for i in range(n):
        s = W[row, i]
        for k in range(i):
            s -= W[i, k] * W[row, k]
        W[row, i] = s * W[i, i]
    for i in range(n - 1, -1, -1):
        s = W[row, i]
        for k in range(i + 1, n):
            s -= W[k, i] * W[row, k]
        W[row, i] = s * W[i, i]


@numba.njit(cache=True, error_model="numpy")
def rigid_block_apply(W, row, inv_m, inv_s, sa, sb):
    """W[row, :4] <- A^-1 W[row, :4] for the flexible body's rigid block (see woodbury_solve)."""
    x = W[row, 0]
    y = W[row, 1]
    t = (W[row, 3] - (sa * x + sb * y) * inv_m) * inv_s
    W[row, 0] = (x - sa * t) * inv_m
    W[row, 1] = (y - sb * t) * inv_m
    W[row, 2] = W[row, 2] * inv_m
    W[row, 3] = t


@numba.njit(cache=True, error_model="numpy")
def woodbury_solve(W, nb, nr, row, rj, rz, c1, c2, e0, e1, e2):
    """Solve (M0 + J^T C J) x = b in place, b = W[row, :nb].

    M0 = blockdiag(W[:nr, :nr], identity) (the flexible body: rigid block (nr = 4, fixed pattern, solved in
    closed form) and mass-normalised modes),
    J = W[rj:rj + 3, :nb] (Jacobian of B), C = c1 I + c2 e e^T (cylinder point masses and support, eliminated).
    Woodbury: x = z - Z (I + C J Z)^-1 C J z with z = M0^-1 b, Z = M0^-1 J^T; rows rz..rz + 2 are scratch.
    """
    # the rigid block [[m, 0, 0, a], [0, m, 0, b], [0, 0, m, 0], [a, b, 0, J]] (flexible_frame.py) in closed form
    inv_m = 1.0 / W[0, 0]
    sa = W[0, 3]
    sb = W[1, 3]
    schur = W[3, 3] - (sa * sa + sb * sb) * inv_m
    if not (W[0, 0] > 0.0 and schur > 0.0):
        return False
    inv_s = 1.0 / schur
    rigid_block_apply(W, row, inv_m, inv_s, sa, sb)
    if c1 == 0.0 and c2 == 0.0:
        return True
    for k in range(3):
        for j in range(nr):
            W[rz + k, j] = W[rj + k, j]
        rigid_block_apply(W, rz + k, inv_m, inv_s, sa, sb)
    # A = J Z (3 x 3, symmetric) and v = J z
    a00 = a01 = a02 = a11 = a12 = a22 = 0.0
    v0 = v1 = v2 = 0.0
    for j in range(nr):
        j0, j1, j2 = W[rj, j], W[rj + 1, j], W[rj + 2, j]
        z0, z1, z2 = W[rz, j], W[rz + 1, j], W[rz + 2, j]
        a00 += j0 * z0
        a01 += j0 * z1
        a02 += j0 * z2
        a11 += j1 * z1
        a12 += j1 * z2
        a22 += j2 * z2
        x = W[row, j]
        v0 += j0 * x
        v1 += j1 * x
        v2 += j2 * x
    for j in range(nr, nb):
        j0, j1, j2 = W[rj, j], W[rj + 1, j], W[rj + 2, j]
        a00 += j0 * j0
        a01 += j0 * j1
        a02 += j0 * j2
        a11 += j1 * j1
        a12 += j1 * j2
        a22 += j2 * j2
        x = W[row, j]
        v0 += j0 * x
        v1 += j1 * x
        v2 += j2 * x
    # B = I + C A, r = C v, with C = c1 I + c2 e e^T
    ea0 = e0 * a00 + e1 * a01 + e2 * a02
    ea1 = e0 * a01 + e1 * a11 + e2 * a12
    ea2 = e0 * a02 + e1 * a12 + e2 * a22
    b00 = 1.0 + c1 * a00 + c2 * e0 * ea0
    b01 = c1 * a01 + c2 * e0 * ea1
    b02 = c1 * a02 + c2 * e0 * ea2
    b10 = c1 * a01 + c2 * e1 * ea0
    b11 = 1.0 + c1 * a11 + c2 * e1 * ea1
    b12 = c1 * a12 + c2 * e1 * ea2
    b20 = c1 * a02 + c2 * e2 * ea0
    b21 = c1 * a12 + c2 * e2 * ea1
    b22 = 1.0 + c1 * a22 + c2 * e2 * ea2
    ev = e0 * v0 + e1 * v1 + e2 * v2
    r0 = c1 * v0 + c2 * e0 * ev
    r1 = c1 * v1 + c2 * e1 * ev
    r2 = c1 * v2 + c2 * e2 * ev
    m00 = b11 * b22 - b12 * b21
    m01 = b02 * b21 - b01 * b22
    m02 = b01 * b12 - b02 * b11
    det = b00 * m00 + b10 * m01 + b20 * m02
    if not abs(det) > 1e-300:
        return False
    inv = 1.0 / det
    w0 = (m00 * r0 + m01 * r1 + m02 * r2) * inv
    w1 = ((b12 * b20 - b10 * b22) * r0 + (b00 * b22 - b02 * b20) * r1 + (b02 * b10 - b00 * b12) * r2) * inv
    w2 = ((b10 * b21 - b11 * b20) * r0 + (b01 * b20 - b00 * b21) * r1 + (b00 * b11 - b01 * b10) * r2) * inv
    for j in range(nr):
        W[row, j] -= W[rz, j] * w0 + W[rz + 1, j] * w1 + W[rz + 2, j] * w2
    for j in range(nr, nb):
        W[row, j] -= W[rj, j] * w0 + W[rj + 1, j] * w1 + W[rj + 2, j] * w2
    return True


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
    x_ref = length - P[H_PIN_NOMINAL]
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
    nb = int(P[H_NB])
    nq = nb + 3
    rq = nq + ROW_Q
    rjp = nq + ROW_JP
    rjb = nq + ROW_JB
    rg = nq + ROW_G
    gravity = P[H_GRAVITY]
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
        fx, fy, tq, delta, vn, fn = ct.radial_joint(ex, ey, v0, v1, omega, latch[LATCH_RATE + k],
                                                    latch[LATCH_FLAG + k] != 0.0, jp)
        sign = 1.0 if side == 0 else -1.0
        s_ax = r2 - sign * b
        ka = 2 + side
        fz, ta, delta_a, rate_a = ct.axial_joint(sign, s_ax, v2, omega, latch[LATCH_RATE + ka],
                                                 latch[LATCH_FLAG + ka] != 0.0, jp)
        torque = tq + ta + ct.viscous_joint_torque(omega, jp)
        if flexible:
            ff.flex_apply_hub_load(y, bv, S, side, hx, hy_, fx, fy, fz, torque, W, rq)
        else:
            for j in range(nb):
                W[rq, j] += W[rjp, j] * fx + W[rjp + 1, j] * fy + W[rjp + 2, j] * fz + W[rrot, j] * torque
        force_x += fx
        force_y += fy
        base = AUX_FLX if side == 0 else AUX_FRX
        aux[base] = fx
        aux[base + 1] = fy
        aux[base + 2] = fz
        aux[base + 3] = torque
        ebase = AUX_ELX if side == 0 else AUX_ERX
        aux[ebase] = ex
        aux[ebase + 1] = ey
        aux[ebase + 2] = s_ax
        aux[AUX_GAP + k] = delta
        aux[AUX_GAP_RATE + k] = vn
        aux[AUX_GAP + ka] = delta_a
        aux[AUX_GAP_RATE + ka] = rate_a
        aux[AUX_FNL + side] = fn
        if flexible:     # the bearing's tilting moment (joints.tilt_model); the rigid frame's bearings take none
            tilt, moment = ff.flex_tilt_spring(y, bv, side, W, rq)
        else:
            tilt, moment = math.sqrt(y[fr.I_TILT_X] ** 2 + y[fr.I_TILT_Y] ** 2), 0.0
        aux[AUX_TILT_LEFT + side] = tilt
        aux[AUX_TILT_MOMENT_LEFT + side] = moment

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

    pressure_driven = P[H_DRIVE] == DRIVE_PRESSURE
    if pressure_driven:
        p_a = interpolate_input(t, tin, pin_a)
        p_b = interpolate_input(t, tin, pin_b)
    else:
        p_a = y[o + X_PA]
        p_b = y[o + X_PB]
    acc = (v_p - y[o + X_VFILT]) / P[H_ACC_FILTER]
    dz, dh, dfv, f_f = friction_rhs(v_p, acc, x_p, t, p_a, p_b, y[o + X_Z], y[o + X_H], y[o + X_FV], fp)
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
        D[row, o + X_PA] = 0.0
        D[row, o + X_PB] = 0.0
        D[row, o + X_SPOOL] = 0.0
        D[row, o + X_SPOOL_RATE] = 0.0
        D[row, o + X_EINT] = 0.0
        spool = 0.0
    else:
        if P[H_FEEDBACK] == FEEDBACK_PISTON:
            theta_fb, rate_fb = piston_feedback_angle(theta_ref, rate_ref, x_p, v_p, P, bv, hv)
        else:
            theta_fb, rate_fb = theta, omega
        command = rf.valve_command(theta_fb, rate_fb, y[o + X_EINT], theta_ref, rate_ref, dl_dtheta, p_a, hv, rv)
        if hv[hy.VALVE_DYNAMICS] != 0.0:
            spool = y[o + X_SPOOL]
            dxv, dxvd = hy.spool_rates(spool, y[o + X_SPOOL_RATE], command, hv)
        else:
            spool = command
            dxv = 0.0
            dxvd = 0.0
        q_a, q_b = hy.valve_flows(spool, p_a, p_b, hv)
        dpa, dpb = hy.pressure_rates(p_a, p_b, x_p, v_p, q_a, q_b, hv)
        D[row, o + X_PA] = dpa
        D[row, o + X_PB] = dpb
        D[row, o + X_SPOOL] = dxv
        D[row, o + X_SPOOL_RATE] = dxvd
        D[row, o + X_EINT] = theta_fb - theta_ref
    D[row, o + X_Z] = dz
    D[row, o + X_H] = dh
    D[row, o + X_FV] = dfv
    D[row, o + X_VFILT] = acc

    s1, s2, tip, tip_rate = elastic_outputs(y, nq, bv)
    if flexible:
        d1, d2, dt = ff.flex_output_correction(bv, S, aux[AUX_FLX], aux[AUX_FLY], aux[AUX_FLZ], aux[AUX_FRX],
                                               aux[AUX_FRY], aux[AUX_FRZ], f_c * e0, f_c * e1, f_c * e2)
        s1 += d1
        s2 += d2
        tip += dt
    aux[AUX_THETA] = theta
    aux[AUX_RATE] = omega
    aux[AUX_XP] = x_p
    aux[AUX_VP] = v_p
    aux[AUX_PA] = p_a
    aux[AUX_PB] = p_b
    aux[AUX_FC] = f_c
    aux[AUX_FF] = f_f
    aux[AUX_SPOOL] = spool
    aux[AUX_COMMAND] = command
    aux[AUX_THETA_REF] = theta_ref
    aux[AUX_QA] = q_a
    aux[AUX_QB] = q_b
    aux[AUX_STRAIN1] = s1
    aux[AUX_STRAIN2] = s2
    aux[AUX_TIP] = tip
    aux[AUX_TIP_RATE] = tip_rate
    aux[AUX_ACC] = acc
    aux[AUX_OK] = 1.0 if ok else 0.0
    return ok


@numba.njit(cache=True, error_model="numpy")
def system_energy(t, y, P, bv, jp, hv, tin, pin_a, pin_b, W, S, out):
    """Energy terms into out: kinetic, gravity, joint elastic, support spring, oil (chambers), frame elastic [J]."""
    nb = int(P[H_NB])
    nq = nb + 3
    rjp = nq + ROW_JP
    gravity = P[H_GRAVITY]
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
    if P[H_DRIVE] == DRIVE_PRESSURE:
        p_a = interpolate_input(t, tin, pin_a)
        p_b = interpolate_input(t, tin, pin_b)
    else:
        p_a = y[o + X_PA]
        p_b = y[o + X_PB]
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
    nb = int(P[H_NB])
    nq = nb + 3
    rq = nq + ROW_Q
    rjb = nq + ROW_JB
    gravity = P[H_GRAVITY]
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


# ---- building the model from the rig parameters ------------------------------------------------------------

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
    params = apply_parameter_extensions(params)
    if pressure_driven is None:
        pressure_driven = params.motion.drive_mode == "pressure"
    h = params.hydraulics
    reduced = None
    if params.effects.flexible_frame:
        reduced = ff.reduced_frame(params)
        bv = ff.flexible_frame_vector(params, reduced)
        body_names = ff.coordinate_names(reduced.n_modes)
    else:
        bv = fr.frame_vector(params)
        body_names = fr.COORDINATE_NAMES
    nb = int(bv[fr.N_BODY_COORDINATES])
    nq = nb + 3
    jp = ct.joint_vector(params, source)
    rv = rf.reference_vector(params)
    fp = friction_vector(params)
    P = np.zeros(HEADER_LENGTH)
    P[H_KIND] = KIND_MANIPULATOR
    P[H_DRIVE] = DRIVE_PRESSURE if pressure_driven else DRIVE_VALVE
    P[H_GRAVITY] = params.environment.gravity if params.effects.gravity else 0.0
    P[H_NB] = nb
    P[H_ACC_FILTER] = ACCELERATION_FILTER_TIME
    P[H_SETTLE] = params.motion.settle_time
    P[H_FEEDBACK] = FEEDBACK_PISTON if params.effects.flexible_frame else FEEDBACK_ENCODER
    P[H_N_CONTACTS] = N_CONTACTS

    names = state_names(nb, body_names)
    y0 = np.zeros(2 * nq + N_OTHER_STATES)
    y0[:nb] = (ff.initial_coordinates(params, reduced) if reduced is not None
               else fr.initial_body_coordinates(params))
    o = 2 * nq
    y0[o + X_Z:o + X_Z + 3] = initial_friction_state(fp)
    W, S = make_workspace(nq)
    z_b = bv[fr.POINTS + 3 * fr.POINT_CYLINDER_B + 2]
    support_z = z_b + h.support_axial_offset
    P[H_PIN_NOMINAL] = nominal_pin_length.py_func(params.motion.initial_angle, bv,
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
    y0[o + X_PA], y0[o + X_PB] = initial_pressures

    s = params.solver
    atol = np.empty_like(y0)
    atol[:nq] = s.atol_position
    atol[nq:2 * nq] = s.atol_velocity
    atol[o:] = s.atol_other
    atol[o + X_PA] = atol[o + X_PB] = s.atol_pressure
    atol[o + X_Z] = s.atol_position          # bristle deflection [m]
    atol[o + X_VFILT] = s.atol_velocity
    info = {"mass": float(bv[fr.MASS]), "support_deflection": u_a.tolist(),
            "holding_pressures": tuple(float(v) for v in initial_pressures),
            "frame": "flexible" if reduced is not None else "rigid"}
    if reduced is not None:
        # a modal coordinate's tolerance: the value that moves an attachment point or the tip by atol; the rates'
        # own (looser) one: the rate of the 21 Hz mode during the axial-stop rattling bounded most rejected steps
        reach = np.max(np.abs(np.vstack([reduced.point_rows[p] for p in ff.POINT_ORDER])), axis=0)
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
