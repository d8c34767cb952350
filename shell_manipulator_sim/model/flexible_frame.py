"""The welded frame (hubs, beams 1-4, ramming mass + shell) as ONE reduced flexible body (issue 4).

Model-reference §3, §7.1, §9.3 ("Better"). Three files: the 3-D FE model and its statics
(model/flexible_frame_fe.py), its reduction and the packed body vector (model/flexible_frame_reduction.py),
and here the body vector's layout and the compiled body functions. Design decisions and why:

* **One 3-D frame FE model instead of the seed's separately welded component modes.** Beams 1-4 are
  shear-deformable (Timoshenko) 12-DOF frame elements (`beam.timoshenko_element_matrices` in both bending
  planes, axial and St-Venant torsion rods, consistent mass with rotary inertia; `elements_per_beam` each).
  The frame is soft between the hubs: with hub 1 clamped, hub 2 has 1.3e5 N/m in Y and 1e5 N m/rad about
  Z (torsion of beams 1, 2 and bending of beam 3), far below the contact stiffness, so the right hub can fly
  in its clearance on its own; a rigid frame with two tilts makes it move with the whole frame's inertia.
  The welds Φ1-Φ5 are the shared nodes (no constraint equations, no Baumgarte drift). Hubs are rigid links
  from the journal centre to the arm root; the ramming mass + shell is one rigid body (mass, 3 x 3 inertia,
  centre-of-mass offset) on the tip node of beam 4; point B is a rigid offset from its beam-1 node.
* **Bearing tilt compliance** (`joints.tilt_model`, `tilt_stiffness`, `tilt_free_play`). With point joints
  and free tilts the gravity load alone twists the arms (beam 3 end slopes) and tilts the hubs by 5.4e-3 rad,
  four times the 2c/L = 1.25e-3 rad a 40 mm bearing with 25 um clearance allows: the real bearing carries a
  moment once the journal touches its bore at both ends. `free` (the seed's "misalignment neglected"): no
  moment; the support is statically determinate and the journal loads are the rigid-body statics (W/2 on the
  right). `locked`: each hub keeps the journal's axis (the tilt DOFs removed, ideal moment reactions, not
  reported); the split comes from the frame's elasticity (right 572 N static). `compliant`: a moment
  -k (|a| - a0)+ a/|a| on each hub's tilt vector a, k = tilt_stiffness (K_n L^2 / 12 of the line contact),
  a0 = 2c/L with free play (applied in the right-hand side, `flex_tilt_spring`; energy `flex_tilt_energy`),
  a0 = 0 without (a linear spring in the FE stiffness). Unless locked the FE frame has 6 rigid modes (the
  tilts about X, Y too); the reduced body keeps 4 rigid coordinates (X, Y, Z, theta) and carries the two
  rigid tilts as zero-frequency modes (spanned by the tilt constraint modes below), held by the journals.
* **Craig-Bampton reduction, then mean axes.** Reference: hub 1 (X, Y, Z, rot Z) fixed; interface: hub 2
  (X, Y, Z, rot Z) and, unless locked, both hubs' tilts, whose 4 (8) constraint modes make the hub compliance
  exact; 2 static attachment modes
  for unit forces at B (frame x, y: the cylinder force is large and concentrated); 2 for uniform body forces
  along frame x, y (gravity and the frame's acceleration, mostly on the 165 kg lumped mass); and the lowest
  fixed-interface modes, `4 * structure.modes_per_beam + structure.out_of_plane_modes` of them (the seed's
  count: 2 per beam + 2 out of plane for beam 3 -> 10). The basis is then made mass-orthogonal to the 4 rigid
  modes (Tisserand mean axes) and diagonalised: modal mass I, modal stiffness diag(omega^2), no linear
  rigid-elastic inertia coupling. The mass matrix is therefore block diagonal (4 x 4 rigid, identity) plus
  the rank-3 cylinder term, which model/linear_solve.py inverts by Woodbury in ~6 n operations instead of a
  dense (4 + n)^3 / 6 Cholesky: this is what keeps the flexible frame fast.
* **Modes too fast for the step are dropped**: those with a period below 4 maximum steps of the flexible frame
  (omega * solver.flexible_max_step > MODE_STEP_LIMIT = pi / 2; 1.25 kHz at flexible_max_step = 2e-4 s; at the
  limit one Fehlberg step of a mode with 1.5 % damping still decays, |R| = 0.995; above omega h ~ 1.9 it would
  grow and only the error control would keep the step small). With the default parameters three modes go, at
  1.47, 1.57 and 3.00 kHz (with locked hub tilts the dropped ones were local modes of the static attachment
  vectors at B: B along the beam axis and across it with hub 1 turning); they carry < 0.2 % of the static compliance at B and the hubs (a test checks it), the
  explicit step could resolve them only near its stability limit (they cost 11 % more steps and 2 more
  coordinates), and nothing observed lives there. The dropped frequencies are in `ReducedFrame.dropped_hz` (and
  `Model.info`).

Kinematics of a material point with frame-local position s and modal displacement rows U (3 x n):
u = A(theta) (s + U eta) (A the rotation about Z), r = R + u. Its Jacobian: [I3, e_z x u, A U]. Kinetic
energy of the reduced body (to first order in eta, plus the quadratic terms of the centrifugal field):

    T = 1/2 q_r^T A_rr(theta) q_r + theta'^2 (f_c^T eta + 1/2 eta^T (M_soft - D) eta) + 1/2 eta'^T eta'

(f_c the centrifugal load on the modes, M_soft the centrifugal softening, D the centrifugal stiffening =
geometric stiffness of the centrifugal axial-force field). Lagrange's equations of this T conserve the
energy exactly. Dropped, because they are below 1.2e-4 of the modal stiffness here (theta' <= 1.5 rad/s,
omega >= 110 rad/s; `ReducedFrame.gyroscopic` holds G for checks): the Coriolis coupling of the modes
-theta' G eta' (G the skew part of the modes' rotation coupling), the theta-eta mass coupling G^T eta, and
the rotary inertia of the bodies in M_soft.

**Dynamic stiffening** (`effects.dynamic_stiffening`; false: the zero-order model, which keeps the softening
M_soft): K_geo = theta'^2 D + f_x G_x + f_y G_y, with D, G_x, G_y the projected geometric stiffness matrices
of the axial forces of three unit load cases of the installed frame (journal centres pinned, the linear part
of the bearing tilt model, B held along the cylinder axis): centrifugal field (s_x, s_y, 0) per unit theta'^2,
and uniform body forces along frame x and y. f is the uniform body force per unit mass in frame components,
gravity minus the frame's translational acceleration: f = -A^T (sum of the non-gravity external forces on the
frame) / m - theta'^2 S_perp / m (the centripetal part is in D). Its gravity part A^T g enters as the
potential 1/2 eta^T (g'_x G_x + g'_y G_y) eta (energy-consistent); the acceleration remainder is added once
the joint and cylinder forces are known (model/system.py). The angular-acceleration field and body forces
along Z are not load cases (they make almost no axial force in these beams).

Outputs: bending strain at the gauges (centre of the lower side, mid-span of beams 1 and 2):
eps = -y_f d(psi)/dx with y_f = +d (frame-local +y points down at theta0 = -180 deg; compression when the arm
sags; the seed's eps = d phi'' q; axial strain, ~1e-6, is ignored as the reference says); tip deflection
and velocity: the frame-y displacement of the tip of beam 4 relative to the frame attached to hub 1. The dropped fast modes enter these outputs quasi-statically (mode-acceleration
recovery): eta_k = Q_k / omega_k^2 from the joint and cylinder forces of the same evaluation.
"""
from __future__ import annotations

import math

import numba

from . import frame as fr

N_RIGID = 4                      # X, Y, Z, theta (the hub tilts are modal: see the note)
RIGID_NAMES = ("X", "Y", "Z", "theta")
TILT_NONE, TILT_LINEAR, TILT_FREE_PLAY = 0, 1, 2   # bearing tilt moment in the RHS: none / output only / applied

# ---- layout of the flexible part of the body vector (after frame.VECTOR_LENGTH) -----------------------
FX = fr.VECTOR_LENGTH
(FX_N, FX_STIFFENING, FX_O_OMEGA2, FX_O_DAMP, FX_O_FC, FX_O_MD, FX_O_GX, FX_O_GY, FX_O_POINTS,
 FX_O_ROTATION, FX_O_STRAIN, FX_O_TIP, FX_O_CORRECTION, FX_TILT_MODE, FX_TILT_STIFFNESS, FX_TILT_PLAY,
 FX_O_TILT) = range(FX, FX + 17)
CORRECTION_POINTS = ("left_bearing", "right_bearing", "cylinder_B")   # forces of the quasi-static recovery
FX_HEADER = FX + 20

# cache slots (after frame.py's)
K_FC_ETA = 11                    # f_c . eta
K_ETA_MD_ETA = 12                # eta . (M_soft - D) eta
assert K_ETA_MD_ETA < fr.CACHE_LENGTH


# ================================================================================== compiled body functions
# Same conventions as frame.py: the whole state y (coordinates y[:nq], rates y[nq:]), matrices in rows of W,
# scalars in and out, no array views. Modal coordinates start at y[N_RIGID]. Scratch rows of W hold the
# products (M_soft - D) eta, G_x eta and G_y eta of the current evaluation (flex_prepare / flex_forces).


@numba.njit(cache=True, error_model="numpy")
def matvec(bv, offset, n, y, start, W, row):
    """W[row, :n] = M y[start:start + n] for the symmetric n x n matrix M stored at bv[offset:] (the modal
    matrices are symmetrised when reduced).

    Column by column, W += M[:, j] y_j (M symmetric: its row j is its column j): the inner loop is element-wise,
    so it vectorises under IEEE rules, and each W[row, i] is summed over j in one fixed order whatever the
    vector width: the same bits on every x86-64 CPU (a row-wise dot product vectorises only when fastmath may
    reorder its sum, and the order then follows the CPU's vector width; issue 17). The indices are unsigned:
    numba wraps a negative signed index around, a test per element that blocks the vectorisation."""
    o = numba.uint64(offset)
    size = numba.uint64(n)
    first = numba.uint64(start)
    for i in range(size):
        W[row, i] = 0.0
    for j in range(size):
        y_j = y[first + j]
        base = o + j * size
        for i in range(size):
            W[row, i] += bv[base + i] * y_j


@numba.njit(cache=True, error_model="numpy")
def dot_row(W, row, y, start, n):
    """W[row, :n] . y[start:start + n], summed in index order (IEEE: the same bits on every CPU)."""
    s = 0.0
    first = numba.uint64(start)
    for i in range(numba.uint64(n)):
        s += W[row, i] * y[first + i]
    return s


@numba.njit(cache=True, error_model="numpy")
def flex_prepare(y, bv, cache, W, row_md):
    """Rigid moments (frame.body_prepare) and the modal products the mass matrix needs."""
    fr.body_prepare(y, bv, cache)
    n = int(bv[FX_N])
    o_fc = int(bv[FX_O_FC])
    matvec(bv, int(bv[FX_O_MD]), n, y, N_RIGID, W, row_md)
    fc_eta = 0.0
    for i in range(n):
        fc_eta += bv[o_fc + i] * y[N_RIGID + i]
    cache[K_FC_ETA] = fc_eta
    cache[K_ETA_MD_ETA] = dot_row(W, row_md, y, N_RIGID, n)


@numba.njit(cache=True, error_model="numpy")
def flex_rigid_mass_matrix(y, bv, cache, W):
    """Write the 4 x 4 rigid block into W[:4, :4] (the modal block is the identity, not written)."""
    m = bv[fr.MASS]
    for i in range(N_RIGID):
        for j in range(N_RIGID):
            W[i, j] = 0.0
    W[0, 0] = m
    W[1, 1] = m
    W[2, 2] = m
    W[0, 3] = -cache[fr.K_SUY]
    W[1, 3] = cache[fr.K_SUX]
    W[3, 0] = W[0, 3]
    W[3, 1] = W[1, 3]
    W[3, 3] = cache[fr.K_PUXUX] + cache[fr.K_PUYUY] + 2.0 * cache[K_FC_ETA] + cache[K_ETA_MD_ETA]


@numba.njit(cache=True, error_model="numpy")
def flex_forces(y, nq, bv, cache, gravity, W, row, row_md, row_gx, row_gy):
    """Add gravity, inertial velocity terms, elastic, damping, centrifugal and geometric forces to W[row].

    Scratch rows: row_md holds (M_soft - D) eta (flex_prepare); G_x eta, G_y eta go to row_gx, row_gy (read
    again by flex_acceleration_stiffening)."""
    n = int(bv[FX_N])
    w = y[nq + 3]
    w2 = w * w
    m = bv[fr.MASS]
    sux = cache[fr.K_SUX]
    suy = cache[fr.K_SUY]
    c = cache[fr.K_COS]
    s = cache[fr.K_SIN]
    W[row, 0] += w2 * sux
    W[row, 1] += w2 * suy - gravity * m
    W[row, 3] += -gravity * sux
    o_w2 = int(bv[FX_O_OMEGA2])
    o_d = int(bv[FX_O_DAMP])
    o_fc = int(bv[FX_O_FC])
    stiff = bv[FX_STIFFENING] != 0.0
    gx = -gravity * s                  # gravity in frame components
    gy = -gravity * c
    eta_gx_eta = 0.0
    eta_gy_eta = 0.0
    if stiff:
        matvec(bv, int(bv[FX_O_GX]), n, y, N_RIGID, W, row_gx)
        matvec(bv, int(bv[FX_O_GY]), n, y, N_RIGID, W, row_gy)
        eta_gx_eta = dot_row(W, row_gx, y, N_RIGID, n)
        eta_gy_eta = dot_row(W, row_gy, y, N_RIGID, n)
    centrifugal_power = 0.0            # (f_c + MD eta) . eta'
    ue = numba.uint64(N_RIGID)       # unsigned indices: no wrap-around test per element (see matvec)
    ur = numba.uint64(nq + N_RIGID)
    u_fc = numba.uint64(o_fc)
    u_w2 = numba.uint64(o_w2)
    u_d = numba.uint64(o_d)
    for i in range(numba.uint64(n)):
        eta_i = y[ue + i]
        rate_i = y[ur + i]
        cf = bv[u_fc + i] + W[row_md, i]
        centrifugal_power += cf * rate_i
        f = -bv[u_w2 + i] * eta_i - bv[u_d + i] * rate_i + w2 * cf
        if stiff:
            f -= gx * W[row_gx, i] + gy * W[row_gy, i]
        W[row, ue + i] += f
    W[row, 3] += -2.0 * w * centrifugal_power
    if stiff:
        # d/d theta of the gravity part of the geometric potential 1/2 eta^T (g_x G_x + g_y G_y) eta
        W[row, 3] += -0.5 * (-gravity * c * eta_gx_eta + gravity * s * eta_gy_eta)


@numba.njit(cache=True, error_model="numpy")
def flex_acceleration_stiffening(y, nq, bv, cache, gravity, force_x, force_y, W, row, row_gx, row_gy):
    """Geometric stiffness of the frame's translational acceleration (after the external forces are known).

    force_x, force_y: sum of the non-gravity external forces on the frame (global). The uniform body force per
    unit mass is f = -A^T F / m - theta'^2 S_perp / m; its gravity part is in flex_forces, the rest is here.
    """
    if bv[FX_STIFFENING] == 0.0:
        return
    n = int(bv[FX_N])
    m = bv[fr.MASS]
    c = cache[fr.K_COS]
    s = cache[fr.K_SIN]
    w2 = y[nq + 3] * y[nq + 3]
    fx = -(c * force_x + s * force_y) / m - w2 * bv[fr.S_X] / m + gravity * s
    fy = -(-s * force_x + c * force_y) / m - w2 * bv[fr.S_Y] / m + gravity * c
    for i in range(n):
        W[row, N_RIGID + i] -= fx * W[row_gx, i] + fy * W[row_gy, i]


@numba.njit(cache=True, error_model="numpy")
def flex_point(y, nq, bv, cache, k, W, row):
    """Attachment point k: Jacobian into W[row:row + 3, :nb]; returns position, velocity, bias (9 scalars)."""
    n = int(bv[FX_N])
    base = fr.POINTS + 3 * k
    o = int(bv[FX_O_POINTS]) + 3 * n * k
    lx = bv[base]
    ly = bv[base + 1]
    lz = bv[base + 2]
    vx = 0.0
    vy = 0.0
    vz = 0.0
    c = cache[fr.K_COS]
    s = cache[fr.K_SIN]
    un = numba.uint64(n)             # unsigned indices: no wrap-around test per element (see matvec)
    uo = numba.uint64(o)
    uo2 = numba.uint64(o + 2 * n)
    ue = numba.uint64(N_RIGID)
    ur = numba.uint64(nq + N_RIGID)
    for j in range(un):
        px = bv[uo + j]
        py = bv[uo + un + j]
        pz = bv[uo2 + j]
        eta = y[ue + j]
        rate = y[ur + j]
        lx += px * eta
        ly += py * eta
        lz += pz * eta
        vx += px * rate
        vy += py * rate
        vz += pz * rate
        W[row, ue + j] = c * px - s * py
        W[row + 1, ue + j] = s * px + c * py
        W[row + 2, ue + j] = pz
    ux = c * lx - s * ly
    uy = s * lx + c * ly
    evx = c * vx - s * vy
    evy = s * vx + c * vy
    for i in range(3):
        for j in range(N_RIGID):
            W[row + i, j] = 0.0
    W[row, 0] = 1.0
    W[row + 1, 1] = 1.0
    W[row + 2, 2] = 1.0
    W[row, 3] = -uy
    W[row + 1, 3] = ux
    w = y[nq + 3]
    return (y[0] + ux, y[1] + uy, y[2] + lz,
            y[nq] - w * uy + evx, y[nq + 1] + w * ux + evy, y[nq + 2] + vz,
            -w * w * ux - 2.0 * w * evy, -w * w * uy + 2.0 * w * evx, 0.0)


@numba.njit(cache=True, error_model="numpy")
def flex_point_state(y, nq, bv, cache, k):
    """Position and velocity of point k (6 scalars) and its in-plane offset A (s + U eta) from the frame
    origin (2 scalars), without the Jacobian (for loads applied by flex_apply_hub_load)."""
    n = int(bv[FX_N])
    base = fr.POINTS + 3 * k
    o = int(bv[FX_O_POINTS]) + 3 * n * k
    lx = bv[base]
    ly = bv[base + 1]
    lz = bv[base + 2]
    vx = 0.0
    vy = 0.0
    vz = 0.0
    # unsigned indices: no wrap-around test per element (see matvec)
    un = numba.uint64(n)
    uo = numba.uint64(o)
    ue = numba.uint64(N_RIGID)
    ur = numba.uint64(nq + N_RIGID)
    for j in range(un):
        eta = y[ue + j]
        rate = y[ur + j]
        px = bv[uo + j]
        py = bv[uo + un + j]
        pz = bv[uo + numba.uint64(2) * un + j]
        lx += px * eta
        ly += py * eta
        lz += pz * eta
        vx += px * rate
        vy += py * rate
        vz += pz * rate
    c = cache[fr.K_COS]
    s = cache[fr.K_SIN]
    ux = c * lx - s * ly
    uy = s * lx + c * ly
    w = y[nq + 3]
    return (y[0] + ux, y[1] + uy, y[2] + lz, y[nq] - w * uy + c * vx - s * vy, y[nq + 1] + w * ux + s * vx + c * vy,
            y[nq + 2] + vz, ux, uy)


@numba.njit(cache=True, error_model="numpy")
def flex_apply_hub_load(y, bv, cache, side, ux, uy, fx, fy, fz, torque, W, row):
    """Add J^T F + R^T torque of a joint force (global) and torque about Z on hub `side` to W[row]."""
    n = int(bv[FX_N])
    o = int(bv[FX_O_POINTS]) + 3 * n * side
    o_r = int(bv[FX_O_ROTATION]) + side * n
    c = cache[fr.K_COS]
    s = cache[fr.K_SIN]
    lx = c * fx + s * fy                 # frame components: U^T A^T F
    ly = -s * fx + c * fy
    W[row, 0] += fx
    W[row, 1] += fy
    W[row, 2] += fz
    W[row, 3] += -uy * fx + ux * fy + torque
    un = numba.uint64(n)             # unsigned indices: no wrap-around test per element (see matvec)
    uo = numba.uint64(o)
    uo2 = numba.uint64(o + 2 * n)
    ur = numba.uint64(o_r)
    ue = numba.uint64(N_RIGID)
    for j in range(un):
        W[row, ue + j] += bv[uo + j] * lx + bv[uo + un + j] * ly + bv[uo2 + j] * fz + bv[ur + j] * torque


@numba.njit(cache=True, error_model="numpy")
def flex_tilt_spring(y, bv, side, W, row):
    """Bearing tilt of hub `side`: (|tilt| [rad], |moment of the bearing on the hub| [N m]); with free play
    (TILT_FREE_PLAY) the moment -k (|a| - a0)+ a / |a| is added to the modal forces W[row] (R^T M). With a linear
    spring (in the modal stiffness already) the moment is only reported; locked tilts report 0."""
    mode = bv[FX_TILT_MODE]
    if mode == TILT_NONE:
        return 0.0, 0.0
    n = int(bv[FX_N])
    o = int(bv[FX_O_TILT]) + 2 * n * side
    ax = 0.0
    ay = 0.0
    for j in range(n):
        eta = y[N_RIGID + j]
        ax += bv[o + j] * eta
        ay += bv[o + n + j] * eta
    size = math.sqrt(ax * ax + ay * ay)
    k = bv[FX_TILT_STIFFNESS]
    if mode == TILT_LINEAR:
        return size, k * size
    play = bv[FX_TILT_PLAY]
    if size <= play:
        return size, 0.0
    scale = -k * (1.0 - play / size)
    mx = scale * ax
    my = scale * ay
    for j in range(n):
        W[row, N_RIGID + j] += bv[o + j] * mx + bv[o + n + j] * my
    return size, -scale * size


@numba.njit(cache=True, error_model="numpy")
def flex_tilt_energy(y, bv):
    """Elastic energy of the free-play tilt springs (the linear ones are in the modal stiffness)."""
    if bv[FX_TILT_MODE] != TILT_FREE_PLAY:
        return 0.0
    n = int(bv[FX_N])
    energy = 0.0
    for side in range(2):
        o = int(bv[FX_O_TILT]) + 2 * n * side
        ax = 0.0
        ay = 0.0
        for j in range(n):
            ax += bv[o + j] * y[N_RIGID + j]
            ay += bv[o + n + j] * y[N_RIGID + j]
        excess = math.sqrt(ax * ax + ay * ay) - bv[FX_TILT_PLAY]
        if excess > 0.0:
            energy += 0.5 * bv[FX_TILT_STIFFNESS] * excess * excess
    return energy


@numba.njit(cache=True, error_model="numpy")
def flex_hub_angle(y, nq, bv, side):
    """Rotation of hub `side` about Z: (angle, rate)."""
    n = int(bv[FX_N])
    o = int(bv[FX_O_ROTATION]) + side * n
    angle = y[3]
    rate = y[nq + 3]
    for j in range(n):
        r = bv[o + j]
        angle += r * y[N_RIGID + j]
        rate += r * y[nq + N_RIGID + j]
    return angle, rate


@numba.njit(cache=True, error_model="numpy")
def flex_hub_rotation(y, nq, bv, side, W, row):
    """Rotation of hub `side` about Z: (angle, rate); its Jacobian row into W[row, :nb]."""
    n = int(bv[FX_N])
    o = int(bv[FX_O_ROTATION]) + side * n
    angle = y[3]
    rate = y[nq + 3]
    for j in range(N_RIGID):
        W[row, j] = 0.0
    W[row, 3] = 1.0
    for j in range(n):
        r = bv[o + j]
        angle += r * y[N_RIGID + j]
        rate += r * y[nq + N_RIGID + j]
        W[row, N_RIGID + j] = r
    return angle, rate


@numba.njit(cache=True, error_model="numpy")
def flex_elastic_outputs(y, nq, bv):
    """(strain beam 1, strain beam 2, tip deflection, tip velocity)."""
    n = int(bv[FX_N])
    o_s = int(bv[FX_O_STRAIN])
    o_t = int(bv[FX_O_TIP])
    e1 = 0.0
    e2 = 0.0
    tip = 0.0
    tip_rate = 0.0
    for j in range(n):
        eta = y[N_RIGID + j]
        e1 += bv[o_s + j] * eta
        e2 += bv[o_s + n + j] * eta
        tip += bv[o_t + j] * eta
        tip_rate += bv[o_t + j] * y[nq + N_RIGID + j]
    return e1, e2, tip, tip_rate


@numba.njit(cache=True, error_model="numpy")
def flex_output_correction(bv, cache, lx, ly, lz, rx, ry, rz, bx, by, bz):
    """Quasi-static contribution of the dropped modes to (strain 1, strain 2, tip) from the forces on the
    left and right bearings and on B (global components)."""
    o = int(bv[FX_O_CORRECTION])
    c = cache[fr.K_COS]
    s = cache[fr.K_SIN]
    out0 = 0.0
    out1 = 0.0
    out2 = 0.0
    for k in range(3):
        if k == 0:
            gx, gy, gz = lx, ly, lz
        elif k == 1:
            gx, gy, gz = rx, ry, rz
        else:
            gx, gy, gz = bx, by, bz
        fx = c * gx + s * gy            # frame components
        fy = -s * gx + c * gy
        base = o + 3 * k
        out0 += bv[base] * fx + bv[base + 1] * fy + bv[base + 2] * gz
        out1 += bv[base + 9] * fx + bv[base + 10] * fy + bv[base + 11] * gz
        out2 += bv[base + 18] * fx + bv[base + 19] * fy + bv[base + 20] * gz
    return out0, out1, out2


@numba.njit(cache=True, error_model="numpy")
def flex_energy(y, nq, bv, cache, gravity, W, row_md):
    """(kinetic, gravitational potential, elastic potential incl. the gravity geometric term) after flex_prepare."""
    n = int(bv[FX_N])
    flex_rigid_mass_matrix(y, bv, cache, W)
    t = 0.0
    for i in range(N_RIGID):
        for j in range(N_RIGID):
            t += 0.5 * y[nq + i] * W[i, j] * y[nq + j]
    o_w2 = int(bv[FX_O_OMEGA2])
    elastic = 0.0
    for i in range(n):
        t += 0.5 * y[nq + N_RIGID + i] ** 2
        elastic += 0.5 * bv[o_w2 + i] * y[N_RIGID + i] ** 2
    if bv[FX_STIFFENING] != 0.0:
        c = cache[fr.K_COS]
        s = cache[fr.K_SIN]
        o_gx = int(bv[FX_O_GX])
        o_gy = int(bv[FX_O_GY])
        for i in range(n):
            sx = 0.0
            sy = 0.0
            for j in range(n):
                sx += bv[o_gx + i * n + j] * y[N_RIGID + j]
                sy += bv[o_gy + i * n + j] * y[N_RIGID + j]
            elastic += 0.5 * y[N_RIGID + i] * (-gravity * s * sx - gravity * c * sy)
    elastic += flex_tilt_energy(y, bv)
    return t, gravity * (bv[fr.MASS] * y[1] + cache[fr.K_SUY]), elastic
