"""Runge-Kutta-Fehlberg 4(5) with error control per state, event latching and fixed-rate output; compiled.

The method is its Butcher tableau, held as data (`Tableau`, `FEHLBERG45`): any explicit embedded pair with
the same number of stages runs through the same step logic. The whole step loop runs under numba
(`integrate`), so that a 2 s luffing run with ~1e5 steps takes a fraction of a second.

Step logic (written once, in `integrate`):
* error estimate err = h sum (b - b_hat)_j k_j, scaled per state by atol_i + rtol max(|y_i|, |y_new_i|)
  (atol is a vector: one value per state group: positions, velocities, pressures, other), max norm;
  step factor 0.9 err^(-1/5) within [0.2, 5] (no growth right after a rejection), h <= max_step;
* event latching at contact onset: when an accepted step ends inside a contact that was open at its start,
  the crossing is located on the cubic Hermite interpolant of the gap; a step that went more than half its
  length into the contact is redone shorter (so the onset is resolved), then the onset rate of the gap is
  latched (floored by joints.impact_velocity_floor) for the contact force's hysteresis damping;
* output at the fixed times k / output_rate by cubic Hermite interpolation of the state, with the outputs
  (forces, gaps, ...) evaluated at the interpolated state;
* failure stops the loop with a status (NaN, step underflow, penetration beyond solver.penetration_limit,
  singular mass matrix), the time and the offending state; `Integrator` turns it into a SimulationError.

`Integrator` keeps the state between calls: `advance(to_t)` continues where the last call stopped.
"""
from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from ..errors import SimulationError
from ..model.kernel_cache import ensure_fresh_kernel_cache
from ..model.layout import Layout, field
from ..model.records import CONTACT_KEYS, CONTACT_NAMES, LATCH, N_CONTACTS, OUT, OUTPUTS, H
from . import problems as pb
from .problems import ST


@dataclass(frozen=True)
class Tableau:
    """Explicit embedded Runge-Kutta pair: c, a (strictly lower), b (propagated), b_hat (embedded)."""

    name: str
    c: np.ndarray
    a: np.ndarray
    b: np.ndarray
    b_hat: np.ndarray
    error_order: int          # order of the lower solution: the error scales as h^(error_order + 1)

    @property
    def stages(self) -> int:
        return self.c.size

    @property
    def error_weights(self) -> np.ndarray:
        return self.b - self.b_hat


def _fehlberg(propagate_fifth: bool) -> Tableau:
    c = np.array([0.0, 1 / 4, 3 / 8, 12 / 13, 1.0, 1 / 2])
    a = np.zeros((6, 6))
    a[1, 0] = 1 / 4
    a[2, :2] = [3 / 32, 9 / 32]
    a[3, :3] = [1932 / 2197, -7200 / 2197, 7296 / 2197]
    a[4, :4] = [439 / 216, -8.0, 3680 / 513, -845 / 4104]
    a[5, :5] = [-8 / 27, 2.0, -3544 / 2565, 1859 / 4104, -11 / 40]
    b4 = np.array([25 / 216, 0.0, 1408 / 2565, 2197 / 4104, -1 / 5, 0.0])
    b5 = np.array([16 / 135, 0.0, 6656 / 12825, 28561 / 56430, -9 / 50, 2 / 55])
    if propagate_fifth:
        return Tableau("fehlberg45_local_extrapolation", c, a, b5, b4, 4)
    return Tableau("fehlberg45", c, a, b4, b5, 4)


FEHLBERG45 = _fehlberg(propagate_fifth=False)              # Fehlberg 1969: propagate the 4th-order solution
FEHLBERG45_EXTRAPOLATED = _fehlberg(propagate_fifth=True)  # propagate the 5th-order one
TABLEAUS = {t.name: t for t in (FEHLBERG45, FEHLBERG45_EXTRAPOLATED)}

# ---- control vector of the compiled loop (t, step, output clock, tolerances, failure report, controller memory)
CONTROL = Layout("control", [field(name) for name in (
    "t", "h", "out_index", "out_dt", "rtol", "hmax", "hmin", "pen_limit", "floor", "fail_t", "fail_index",
    "initialised", "error_exponent", "rejected_last", "event_time_tol", "out_t0", "err_prev", "pi_beta",
    "soft_end")])
C = CONTROL.at
PI_BETA = 0.08              # 0: the classic controller; 0.04-0.08 damp the step-size oscillation

STATUS_OK, STATUS_BUFFER_FULL, STATUS_NAN, STATUS_UNDERFLOW, STATUS_PENETRATION, STATUS_SINGULAR = range(6)

# the latch vector: the rates and flags the RHS reads (records.LATCH), then per contact the gap and gap rate at
# the current step's start
SOLVER_LATCH = Layout("solver_latch", LATCH.fields + (
    field("gap_prev", *(f"gap_prev_{c}" for c in CONTACT_KEYS)),
    field("rate_prev", *(f"rate_prev_{c}" for c in CONTACT_KEYS))))
L = SOLVER_LATCH.at

# rows of the stage matrix beyond the stages
SAFETY = 0.9
FACTOR_MIN = 0.2
FACTOR_MAX = 5.0
EVENT_FRACTION = 0.5        # a step may go at most this fraction of its length into a new contact


@numba.njit(cache=True, error_model="numpy")
def _hermite(theta, h, y0, f0, y1, K, row, out):
    """Cubic Hermite interpolant between (y0, f0) and (y1, K[row]) at the fraction theta of the step."""
    t2 = theta * theta
    t3 = t2 * theta
    h00 = 2.0 * t3 - 3.0 * t2 + 1.0
    h10 = (t3 - 2.0 * t2 + theta) * h
    h01 = -2.0 * t3 + 3.0 * t2
    h11 = (t3 - t2) * h
    for i in range(y0.size):
        out[i] = h00 * y0[i] + h10 * f0[i] + h01 * y1[i] + h11 * K[row, i]


@numba.njit(cache=True, error_model="numpy")
def _gap_crossing(g0, s0, g1, s1):
    """Fraction theta in (0, 1] where the cubic Hermite gap (values g, slopes s = h rate) crosses 0 upward."""
    lo = 0.0
    hi = 1.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        t2 = mid * mid
        t3 = t2 * mid
        g = (2 * t3 - 3 * t2 + 1) * g0 + (t3 - 2 * t2 + mid) * s0 + (-2 * t3 + 3 * t2) * g1 + (t3 - t2) * s1
        if g > 0.0:
            hi = mid
        else:
            lo = mid
    return hi


@numba.njit(cache=True, error_model="numpy")
def _first_nan(K, ynew, s_count):
    """The state whose derivative turned NaN first (stage by stage), else the first NaN of the new state."""
    for s in range(s_count):
        for i in range(ynew.size):
            if K[s, i] != K[s, i]:
                return i
    for i in range(ynew.size):
        if ynew[i] != ynew[i]:
            return i
    return -1


@numba.njit(cache=True, error_model="numpy")
def _latch_initial(latch, aux, n_contacts, floor):
    for k in range(n_contacts):
        gap = aux[OUT.gap + k]
        rate = aux[OUT.gap_rate + k]
        if gap > 0.0:
            latch[L.flag + k] = 1.0
            latch[L.rate + k] = max(abs(rate), floor)
        latch[L.gap_prev + k] = gap
        latch[L.rate_prev + k] = rate


@numba.njit(cache=True, error_model="numpy")
def _write_sample(n_out, t_o, y, aux, out_t, out_y, out_aux):
    out_t[n_out] = t_o
    for i in range(y.size):
        out_y[n_out, i] = y[i]
    for i in range(aux.size):
        out_aux[n_out, i] = aux[i]


@numba.njit(cache=True, error_model="numpy")
def integrate(t_end, y, f, ytmp, ynew, yout, errv, K, ctl, latch, P, bv, jp, hv, rv, fp, atol,
              tab_a, tab_b, tab_e, tab_c, tin, pin_a, pin_b, out_t, out_y, out_aux, stats, W, S, aux, aux_out,
              limiting):
    """Advance (t = ctl[C.t], y, f = f(t, y)) to t_end. Returns (status, number of output samples written).

    K: (stages + 2, n): the stage derivatives, then f at the new point, then scratch for the outputs.
    ytmp, ynew, yout, errv: scratch vectors. All persistent state lives in y, f, ctl, latch and stats.
    limiting (n,): per state, how often its error bounded the step (rejected steps and steps that shrank).
    No array views are created in the loop (numba reference-counts them).
    """
    n = y.size
    s_count = tab_c.size
    r_new = s_count
    r_out = s_count + 1
    n_contacts = int(P[H.n_contacts])
    rtol = ctl[C.rtol]
    hmax = ctl[C.hmax]
    hmin = ctl[C.hmin]
    floor = ctl[C.floor]
    exponent = ctl[C.error_exponent]
    capacity = out_t.size
    n_out = 0
    t = ctl[C.t]

    if ctl[C.initialised] == 0.0:
        ok = pb.evaluate(t, y, K, 0, P, bv, jp, hv, rv, fp, latch, tin, pin_a, pin_b, aux, W, S)
        stats[ST.evaluations] += 1
        if not ok:
            ctl[C.fail_t] = t
            ctl[C.fail_index] = -1
            return STATUS_SINGULAR, n_out
        for i in range(n):
            f[i] = K[0, i]
        _latch_initial(latch, aux, n_contacts, floor)
        for k in range(n_contacts):
            if latch[L.flag + k] != 0.0:
                stats[ST.onset + k] = t
        ctl[C.initialised] = 1.0

    # samples due at the current time (first call, or a buffer that filled up)
    while True:
        t_o = ctl[C.out_t0] + ctl[C.out_index] * ctl[C.out_dt]
        if t_o > t + 1e-12 or t_o > t_end + 1e-12:
            break
        if n_out >= capacity:
            return STATUS_BUFFER_FULL, n_out
        pb.evaluate(t, y, K, r_out, P, bv, jp, hv, rv, fp, latch, tin, pin_a, pin_b, aux_out, W, S)
        _write_sample(n_out, t_o, y, aux_out, out_t, out_y, out_aux)
        n_out += 1
        ctl[C.out_index] += 1.0

    h = ctl[C.h]
    while t < t_end:
        # stop when the output buffer cannot take the samples of a full step
        if n_out + int(hmax / ctl[C.out_dt]) + 2 > capacity:
            ctl[C.t] = t
            ctl[C.h] = h
            return STATUS_BUFFER_FULL, n_out
        if h > hmax:
            h = hmax
        last = False
        if t + 1.0001 * h >= t_end:
            if ctl[C.soft_end] != 0.0:
                break       # a soft end: the step is left for a later call (see Integrator.advance)
            h = t_end - t
            last = True
        # ---- stages (inner loops over the contiguous state index)
        for i in range(n):
            K[0, i] = f[i]
        for s in range(1, s_count):
            for i in range(n):
                ytmp[i] = y[i]
            for j in range(s):
                coef = h * tab_a[s, j]
                if coef != 0.0:
                    for i in range(n):
                        ytmp[i] += coef * K[j, i]
            pb.evaluate(t + tab_c[s] * h, ytmp, K, s, P, bv, jp, hv, rv, fp, latch, tin, pin_a, pin_b, aux, W, S)
        stats[ST.evaluations] += s_count - 1
        # ---- solution and error
        for i in range(n):
            ynew[i] = y[i]
            errv[i] = 0.0
        for j in range(s_count):
            cb = h * tab_b[j]
            ce = h * tab_e[j]
            if cb != 0.0:
                for i in range(n):
                    ynew[i] += cb * K[j, i]
            if ce != 0.0:
                for i in range(n):
                    errv[i] += ce * K[j, i]
        norm = 0.0
        worst = 0
        for i in range(n):
            scale = atol[i] + rtol * max(abs(y[i]), abs(ynew[i]))
            ratio = abs(errv[i]) / scale
            if ratio > norm or (ratio != ratio and norm == norm):   # the first nan sticks
                norm = ratio
                worst = i
        if norm != norm:
            # a nan from too long a step (e.g. a negative volume): retry shorter, fail below min_step
            h *= 0.25
            stats[ST.rejected] += 1
            ctl[C.rejected_last] = 1.0
            if h < hmin:
                ctl[C.fail_t] = t
                ctl[C.fail_index] = _first_nan(K, ynew, s_count)
                ctl[C.t] = t
                return STATUS_NAN, n_out
            continue
        if norm > 1.0:
            limiting[worst] += 1.0
            factor = SAFETY * norm ** (-exponent)
            h *= factor if factor > FACTOR_MIN else FACTOR_MIN
            stats[ST.rejected] += 1
            ctl[C.rejected_last] = 1.0
            if h < hmin:
                ctl[C.fail_t] = t
                ctl[C.fail_index] = worst
                ctl[C.t] = t
                return STATUS_UNDERFLOW, n_out
            continue
        # ---- derivative at the new point (the next step's first stage); outputs into aux
        ok = pb.evaluate(t + h, ynew, K, r_new, P, bv, jp, hv, rv, fp, latch, tin, pin_a, pin_b, aux, W, S)
        stats[ST.evaluations] += 1
        if not ok:
            ctl[C.fail_t] = t + h
            ctl[C.fail_index] = -1
            ctl[C.t] = t
            return STATUS_SINGULAR, n_out
        # ---- event location: resolve contact onsets
        shortest = 1.0
        for k in range(n_contacts):
            if latch[L.flag + k] == 0.0 and aux[OUT.gap + k] > 0.0:
                theta = _gap_crossing(latch[L.gap_prev + k], h * latch[L.rate_prev + k],
                                      aux[OUT.gap + k], h * aux[OUT.gap_rate + k])
                if theta < EVENT_FRACTION and theta * h > ctl[C.event_time_tol]:
                    if theta < shortest:
                        shortest = theta
        if shortest < 1.0:
            h = max(shortest * h / (1.0 - 0.5 * EVENT_FRACTION), hmin)
            stats[ST.event_rejects] += 1
            continue
        # ---- accept
        t_old = t
        t = t_end if last else t + h
        # outputs in (t_old, t]
        while True:
            t_o = ctl[C.out_t0] + ctl[C.out_index] * ctl[C.out_dt]
            if t_o > t + 1e-12:
                break
            theta = (t_o - t_old) / h
            if theta < 0.0:
                theta = 0.0
            _hermite(theta, h, y, f, ynew, K, r_new, yout)
            pb.evaluate(t_o, yout, K, r_out, P, bv, jp, hv, rv, fp, latch, tin, pin_a, pin_b, aux_out, W, S)
            _write_sample(n_out, t_o, yout, aux_out, out_t, out_y, out_aux)
            n_out += 1
            ctl[C.out_index] += 1.0
        # latches: new contacts get the gap rate at their onset, ended contacts are released
        changed = False
        for k in range(n_contacts):
            gap = aux[OUT.gap + k]
            if latch[L.flag + k] == 0.0 and gap > 0.0:
                g0 = latch[L.gap_prev + k]
                r0 = latch[L.rate_prev + k]
                theta = _gap_crossing(g0, h * r0, gap, h * aux[OUT.gap_rate + k])
                onset_rate = r0 + theta * (aux[OUT.gap_rate + k] - r0)
                latch[L.rate + k] = max(abs(onset_rate), floor)
                latch[L.flag + k] = 1.0
                stats[ST.onset + k] = t_old + theta * h
                stats[ST.impacts + k] += 1
                stats[ST.events] += 1
                changed = True
            elif latch[L.flag + k] != 0.0 and gap <= 0.0:
                latch[L.flag + k] = 0.0
                stats[ST.onset + k] = np.nan
                changed = True
        if changed:
            pb.evaluate(t, ynew, K, r_new, P, bv, jp, hv, rv, fp, latch, tin, pin_a, pin_b, aux, W, S)
            stats[ST.evaluations] += 1
        for i in range(n):
            y[i] = ynew[i]
            f[i] = K[r_new, i]
        for k in range(n_contacts):
            latch[L.gap_prev + k] = aux[OUT.gap + k]
            latch[L.rate_prev + k] = aux[OUT.gap_rate + k]
        stats[ST.steps] += 1
        if h < stats[ST.h_min]:
            stats[ST.h_min] = h
        if h > stats[ST.h_max]:
            stats[ST.h_max] = h
        pb.record_step(t_old, h, aux, P, stats)
        # divergence checks
        for k in range(n_contacts):
            if aux[OUT.gap + k] > ctl[C.pen_limit]:
                ctl[C.fail_t] = t
                ctl[C.fail_index] = k
                ctl[C.t] = t
                return STATUS_PENETRATION, n_out
        # ---- next step size: PI control (Gustafsson; Hairer-Wanner II, IV.2), steadier at the stability limit
        if norm > 1e-10:
            factor = SAFETY * norm ** (-(exponent - 0.75 * ctl[C.pi_beta])) * ctl[C.err_prev] ** ctl[C.pi_beta]
        else:
            factor = FACTOR_MAX
        ctl[C.err_prev] = norm if norm > 1e-4 else 1e-4
        if factor > FACTOR_MAX:
            factor = FACTOR_MAX
        if ctl[C.rejected_last] != 0.0 and factor > 1.0:
            factor = 1.0
        ctl[C.rejected_last] = 0.0
        if not last:
            h *= factor
    ctl[C.t] = t
    ctl[C.h] = h
    return STATUS_OK, n_out


class Integrator:
    """Persistent compiled RKF45 run of one problem: `advance(to_t)` returns the output samples it produced.

    `blocks` are the module vectors (bv, jp, hv, rv, fp) of the manipulator model (`problems.unused_blocks()`
    for other problems); `workspace` the (W, S) of `model.system.make_workspace`. The first one in a process checks the numba
    cache of the cross-module kernels (`model.kernel_cache`) before anything compiled is called.
    """

    def __init__(self, P: np.ndarray, y0: np.ndarray, atol: np.ndarray, rtol: float, *, max_step: float,
                 min_step: float, initial_step: float, output_rate: float, state_names: list[str],
                 workspace, blocks=None, t0: float = 0.0,
                 inputs: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
                 penetration_limit: float = np.inf, impact_velocity_floor: float = 1e-3,
                 tableau: Tableau = FEHLBERG45, n_aux: int = OUTPUTS.size, pi_beta: float = PI_BETA):
        ensure_fresh_kernel_cache()
        self.P = np.ascontiguousarray(P, dtype=float)
        self.blocks = tuple(np.ascontiguousarray(b, dtype=float) for b in (blocks or pb.unused_blocks()))
        self.y = np.array(y0, dtype=float)
        n = self.y.size
        self.f = np.zeros(n)
        self.scratch = tuple(np.zeros(n) for _ in range(4))       # ytmp, ynew, yout, errv
        self.atol = np.ascontiguousarray(atol, dtype=float)
        self.names = list(state_names)
        self.tableau = tableau
        self.ctl = np.zeros(CONTROL.size)
        self.ctl[C.t] = t0
        self.ctl[C.h] = initial_step
        self.ctl[C.out_dt] = 1.0 / output_rate
        self.ctl[C.out_t0] = t0
        self.ctl[C.rtol] = rtol
        self.ctl[C.hmax] = max_step
        self.ctl[C.hmin] = min_step
        self.ctl[C.pen_limit] = penetration_limit
        self.ctl[C.floor] = impact_velocity_floor
        self.ctl[C.error_exponent] = 1.0 / (tableau.error_order + 1)
        self.ctl[C.event_time_tol] = 1e-9
        self.ctl[C.err_prev] = 1e-4
        self.ctl[C.pi_beta] = pi_beta
        self.latch = np.zeros(SOLVER_LATCH.size)
        self.stats = pb.new_stats()
        self.limiting = np.zeros(n)
        self.W, self.S = workspace
        self.K = np.zeros((tableau.stages + 2, n))
        self.aux = np.zeros(n_aux)
        self.aux_out = np.zeros(n_aux)
        self.n_aux = n_aux
        self.set_inputs(*(inputs or (np.zeros(0), np.zeros(0), np.zeros(0))))

    def set_inputs(self, t: np.ndarray, p_a: np.ndarray, p_b: np.ndarray) -> None:
        self.tin = np.ascontiguousarray(t, dtype=float)
        self.pin_a = np.ascontiguousarray(p_a, dtype=float)
        self.pin_b = np.ascontiguousarray(p_b, dtype=float)

    @property
    def t(self) -> float:
        return float(self.ctl[C.t])

    def limiting_states(self, top: int = 5) -> list[tuple[str, int]]:
        """The states whose error most often rejected a step (name, count), most frequent first."""
        order = np.argsort(self.limiting)[::-1][:top]
        return [(self.names[i], int(self.limiting[i])) for i in order if self.limiting[i] > 0]

    def advance(self, to_t: float, soft: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Integrate to `to_t`; returns (t, y, aux) of the output samples in (previous t, to_t].

        `soft`: stop before the first step that would reach `to_t` instead of shortening it to end there, so
        the run stops short of `to_t` (by less than a step) and the steps taken do not depend on where the
        calls end: a run advanced softly in any chunks, then to its end, takes exactly the steps of one
        advance to the end (a live run fed in pieces gives the offline numbers). No stage is evaluated at or
        beyond `to_t`, so a measured input needs to reach only `to_t`."""
        self.ctl[C.soft_end] = 1.0 if soft else 0.0
        chunks_t, chunks_y, chunks_aux = [], [], []
        dt = self.ctl[C.out_dt]
        tab = self.tableau
        while True:
            remaining = max(to_t - self.t, 0.0)
            capacity = int(min(remaining, 10.0) / dt) + int(self.ctl[C.hmax] / dt) + 8
            out_t = np.empty(capacity)
            out_y = np.empty((capacity, self.y.size))
            out_aux = np.empty((capacity, self.n_aux))
            status, n_out = integrate(float(to_t), self.y, self.f, *self.scratch, self.K, self.ctl, self.latch,
                                      self.P, *self.blocks, self.atol, tab.a, tab.b, tab.error_weights, tab.c,
                                      self.tin, self.pin_a, self.pin_b, out_t, out_y, out_aux, self.stats,
                                      self.W, self.S, self.aux, self.aux_out, self.limiting)
            chunks_t.append(out_t[:n_out])
            chunks_y.append(out_y[:n_out])
            chunks_aux.append(out_aux[:n_out])
            if status == STATUS_BUFFER_FULL:
                continue
            if status != STATUS_OK:
                raise self._failure(status)
            break
        return np.concatenate(chunks_t), np.concatenate(chunks_y), np.concatenate(chunks_aux)

    def _failure(self, status: int) -> SimulationError:
        t = float(self.ctl[C.fail_t])
        index = int(self.ctl[C.fail_index])
        name = self.names[index] if 0 <= index < len(self.names) else "?"
        if status == STATUS_NAN:
            return SimulationError(f"t = {t:.6f} s: state {name} became NaN (step below solver.min_step "
                                   f"{self.ctl[C.hmin]:g} s)")
        if status == STATUS_UNDERFLOW:
            return SimulationError(f"t = {t:.6f} s: step size underflow (below solver.min_step "
                                   f"{self.ctl[C.hmin]:g} s); the error is largest in state {name} = "
                                   f"{self.y[index] if 0 <= index < self.y.size else float('nan'):.6g}")
        if status == STATUS_PENETRATION:
            contact = CONTACT_NAMES[index] if 0 <= index < len(CONTACT_NAMES) else "?"
            gap = self.aux[OUT.gap + index] if 0 <= index < N_CONTACTS else float("nan")
            return SimulationError(f"t = {t:.6f} s: {contact} contact penetration {gap:.3g} m exceeds "
                                   f"solver.penetration_limit {self.ctl[C.pen_limit]:g} m (diverged)")
        if status == STATUS_SINGULAR:
            return SimulationError(f"t = {t:.6f} s: mass matrix not positive definite (check masses and inertias)")
        return SimulationError(f"t = {t:.6f} s: integration failed (status {status})")
