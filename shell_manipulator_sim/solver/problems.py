"""The right-hand sides the compiled RKF45 loop can integrate, chosen by P[H.kind].

numba cannot cache a loop that receives its right-hand side as an argument, so the loop calls this one
dispatcher: the manipulator model (model/system.py) and a linear test system y' = A y used to check the
integrator against exact solutions. Both share the header layout `model.records.HEADER`.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from ..model import system as sy
from ..model.layout import Layout, field
from ..model.records import CONTACT_KEYS, HEADER, KIND_MANIPULATOR, OUT, H

KIND_LINEAR = 1


def _per_contact(name: str) -> tuple[str, ...]:
    return tuple(f"{name}_{key}" for key in CONTACT_KEYS)


# run statistics: the solver's counters, then per contact (radial left/right, axial left/right)
STATS = Layout("stats", [
    field("steps"), field("rejected"), field("evaluations"), field("h_min"), field("h_max"), field("events"),
    field("event_rejects"), field("time_after_settle"),
    field("f_max", *_per_contact("f_max")),                      # max force over the whole run
    field("f_max_actuated", *_per_contact("f_max_actuated")),    # max force after the settle time
    field("d_max", *_per_contact("d_max")),                      # max penetration
    field("contact_time", *_per_contact("contact_time")),        # time in contact after the settle time
    field("onset", *_per_contact("onset")),     # start of the current (last) contact episode, nan if not in contact
    field("impacts", *_per_contact("impacts")),                  # number of contact onsets
])
ST = STATS.at
LINEAR_MATRIX = HEADER.size     # offset of the linear problem's matrix in P (a plain int for the kernel)


def linear_problem(A: np.ndarray) -> np.ndarray:
    """P of y' = A y (the module vectors are unused: pass `unused_blocks()`)."""
    A = np.asarray(A, float)
    n = A.shape[0]
    P = np.zeros(LINEAR_MATRIX + n * n)
    P[H.kind] = KIND_LINEAR
    P[H.n_body] = n
    P[H.n_contacts] = 0
    P[LINEAR_MATRIX:] = A.ravel()
    return P


def unused_blocks() -> tuple[np.ndarray, ...]:
    """Placeholder module vectors (bv, jp, hv, rv, fp) for problems other than the manipulator."""
    return tuple(np.zeros(1) for _ in range(5))


def new_stats() -> np.ndarray:
    st = np.zeros(STATS.size)
    st[ST.h_min] = np.inf
    st[STATS.slice("onset")] = np.nan
    return st


@numba.njit(cache=True, error_model="numpy")
def linear_rhs(t, y, D, row, P, aux):
    n = int(P[H.n_body])
    base = LINEAR_MATRIX
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += P[base + i * n + j] * y[j]
        D[row, i] = s
    aux[OUT.ok] = 1.0
    return True


@numba.njit(cache=True, error_model="numpy", inline="always")
def evaluate(t, y, D, row, P, bv, jp, hv, rv, fp, latch, tin, pin_a, pin_b, aux, W, S):
    """D[row, :] = f(t, y) of the problem P[H.kind]."""
    if P[H.kind] == KIND_LINEAR:
        return linear_rhs(t, y, D, row, P, aux)
    return sy.system_rhs(t, y, D, row, P, bv, jp, hv, rv, fp, latch, tin, pin_a, pin_b, aux, W, S)


@numba.njit(cache=True, error_model="numpy")
def record_step(t_old, h, aux, P, stats):
    """Contact statistics of an accepted step (manipulator only)."""
    if P[H.kind] != KIND_MANIPULATOR:
        return
    after = t_old >= P[H.settle_time]
    if after:
        stats[ST.time_after_settle] += h
    for k in range(4):
        if k == 0:
            f = math.sqrt(aux[OUT.joint_left] ** 2 + aux[OUT.joint_left + 1] ** 2)
        elif k == 1:
            f = math.sqrt(aux[OUT.joint_right] ** 2 + aux[OUT.joint_right + 1] ** 2)
        elif k == 2:
            f = abs(aux[OUT.joint_left + 2])
        else:
            f = abs(aux[OUT.joint_right + 2])
        if f > stats[ST.f_max + k]:
            stats[ST.f_max + k] = f
        gap = aux[OUT.gap + k]
        if gap > stats[ST.d_max + k]:
            stats[ST.d_max + k] = gap
        if after:
            if f > stats[ST.f_max_actuated + k]:
                stats[ST.f_max_actuated + k] = f
            if gap > 0.0:
                stats[ST.contact_time + k] += h
