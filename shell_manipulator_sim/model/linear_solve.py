"""Linear solves of the compiled derivative (model/system.py): M q'' = Q for the rigid frame by a dense
Cholesky factorisation, for the flexible frame by Woodbury around its block-diagonal mass matrix.

Matrices live in rows of the work array W (`system.make_workspace`): no array views on the hot path.
"""
from __future__ import annotations

import math

import numba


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

