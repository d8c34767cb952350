"""Standard errors at the optimum and identifiability.

Standard errors come from the Jacobian of the force residuals (central differences): cov = s^2 (J^T J)^-1 with
s^2 = sum r^2 / (N - p). The residuals of filtered, oversampled signals are strongly autocorrelated, so N is
replaced by the effective count N / tau, tau the integrated autocorrelation time of the residuals (otherwise
the errors would be far too small).
Directions the data do not constrain (tiny eigenvalues of the normalised information matrix) get huge
errors instead of being dropped by a pseudo-inverse.

A parameter is reported unidentifiable when its relative standard error exceeds `MAX_RELATIVE_ERROR`, or when
the record lacks the excitation it needs: Stribeck parameters without low-velocity sliding (|v| < 3 v_str),
the dwell time constant without a dwell of at least a tenth of tau_h0, the viscous coefficient where the
covered speeds do not reach or span its range (see `excitation_limits`); and whenever it ends at a bound of
its search range.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .problem import AREA_ROD_ERROR, AREA_RODLESS_ERROR, MASS, OFFSET, FitProblem
from ..numerics import effective_sample_count  # noqa: F401 (re-exported)

MAX_RELATIVE_ERROR = 0.5          # sigma / |value| above this: the data cannot pin the parameter down
EIGEN_FLOOR = 1e-12               # relative floor of the information matrix's eigenvalues
LOW_VELOCITY_FRACTION = 0.01      # share of matching points needed in the Stribeck region
STRIBECK_PARAMETERS = ("v_str", "zeta", "F_s")
VISCOUS_SHARE = 0.1               # k2 v must reach (and vary by) this share of F_c over the covered speeds
INERTIA_SHARE = 0.02              # m |a| must reach this share of the friction level


@dataclass
class Uncertainty:
    std_errors: dict[str, float]
    relative_errors: dict[str, float]
    correlation: dict[str, dict[str, float]]
    unidentifiable: dict[str, str]        # name -> reason
    at_bounds: list[str]
    effective_samples: float


def _jacobian(problem: FitProblem, u: np.ndarray, step: float) -> np.ndarray:
    cols = []
    for d in range(problem.dim):
        up, down = u.copy(), u.copy()
        hi, lo = min(u[d] + step, 1.0), max(u[d] - step, 0.0)
        up[d], down[d] = hi, lo
        cols.append((problem.residuals(up) - problem.residuals(down)) / (hi - lo))
    return np.column_stack(cols)


def estimate_uncertainty(problem: FitProblem, u: np.ndarray, step: float = 1e-4) -> Uncertainty:
    u = np.clip(np.asarray(u, float), 0.0, 1.0)
    names = problem.names
    values = problem.to_physical(u[None, :])
    theta = np.array([float(values[n][0]) for n in names])
    r = problem.residuals(u)
    N, p = r.size, problem.dim
    J_u = _jacobian(problem, u, step)
    # d theta / d u of each dimension: the chain rule to physical units
    dtheta = np.array([d.to_physical(np.array([u[i]]))[0] * np.log(d.upper / d.lower) if d.log
                       else d.upper - d.lower for i, d in enumerate(problem.dimensions)])
    # residual r = F_meas - F_model: its derivative is the negative model sensitivity (sign irrelevant here)
    J = J_u / dtheta[None, :]
    n_eff = effective_sample_count(r)
    s2 = float(np.dot(r, r)) / max(N - p, 1)
    info = J.T @ J
    scale = np.sqrt(np.maximum(np.diag(info), 1e-300))
    normalised = info / np.outer(scale, scale)
    w, V = np.linalg.eigh(normalised)
    w = np.maximum(w, EIGEN_FLOOR * max(float(w.max()), 1e-300))
    inv_normalised = (V / w) @ V.T
    # a parameter the data does not move at all (zero sensitivity) gets an infinite standard error and no
    # correlation (NaN): it is reported unidentifiable below, not a floating-point warning
    with np.errstate(over="ignore", invalid="ignore"):
        cov = s2 * (N / max(n_eff, 1.0)) * inv_normalised / np.outer(scale, scale)
        sigma = np.sqrt(np.maximum(np.diag(cov), 0.0))
        corr = cov / np.outer(np.maximum(sigma, 1e-300), np.maximum(sigma, 1e-300))
    at_bounds = [n for i, n in enumerate(names) if u[i] <= 1e-4 or u[i] >= 1 - 1e-4]
    rel, unidentifiable = judge(problem, u, theta, sigma, corr, {n: ("lower" if u[i] <= 0.5 else "upper")
                                                                 for i, n in enumerate(names) if n in at_bounds})
    correlation = {n: {m: float(corr[i, j]) for j, m in enumerate(names)} for i, n in enumerate(names)}
    return Uncertainty({n: float(x) for n, x in zip(names, sigma)}, rel, correlation, unidentifiable, at_bounds,
                       n_eff)


def judge(problem: FitProblem, u: np.ndarray, theta: np.ndarray, sigma: np.ndarray, corr: np.ndarray,
          at_bounds: dict[str, str]) -> tuple[dict[str, float], dict[str, str]]:
    """(relative standard errors, name -> reason for every parameter the data do not pin down): a relative
    standard error above MAX_RELATIVE_ERROR, an excitation the record lacks (excitation_limits), or a value at
    a bound of its search range (the data may want it beyond: the standard error there means nothing)."""
    names = problem.names
    std = {n: float(s) for n, s in zip(names, sigma)}
    rel = {}
    for i, (n, d) in enumerate(zip(names, problem.dimensions)):
        ref = abs(theta[i]) if n not in problem.balance else max(abs(theta[i]), 0.01 * (d.upper - d.lower))
        rel[n] = float(sigma[i] / ref) if ref > 0 else float("inf")
    unidentifiable: dict[str, str] = {}
    match = problem.inputs.weight > 0
    for j, n in enumerate(names):
        if n == OFFSET or n.startswith(OFFSET + "@"):
            # an offset near zero has a large relative error by definition; judge it against the force scale
            if std[n] > MAX_RELATIVE_ERROR * problem.force_scale:
                unidentifiable[n] = (f"standard error {std[n]:.3g} {'N' if problem.motion == 'linear' else 'N*m'} "
                                     f"exceeds half the friction level")
            continue
        if n in (AREA_RODLESS_ERROR, AREA_ROD_ERROR):
            # likewise an area error, as the force it makes at the record's pressures
            column = problem.inputs.balance[:, problem.balance_names.index(n)]
            force = std[n] * float(np.mean(np.abs(column[match]))) if match.any() else float("inf")
            if force > MAX_RELATIVE_ERROR * problem.force_scale:
                unidentifiable[n] = (f"standard error {std[n]:.3g} ({force:.3g} "
                                     f"{'N' if problem.motion == 'linear' else 'N*m'} at the record's pressures) "
                                     f"exceeds half the friction level")
            continue
        if rel[n] > MAX_RELATIVE_ERROR:
            partner = _strongest_partner(names, corr, names.index(n))
            why = f"relative standard error {rel[n]:.2g}"
            if partner:
                why += f" (correlated with {partner})"
            unidentifiable[n] = why
    for n, reason in excitation_limits(problem, u).items():
        unidentifiable[n] = f"{unidentifiable[n]}; {reason}" if n in unidentifiable else reason
    for i, d in enumerate(problem.dimensions):
        side = at_bounds.get(d.name)
        if side:
            bound = d.lower if side == "lower" else d.upper
            why = f"at its {side} bound {bound:.4g} of the search range (the data may want it beyond)"
            unidentifiable[d.name] = f"{unidentifiable[d.name]}; {why}" if d.name in unidentifiable else why
    return rel, unidentifiable


def _strongest_partner(names: list[str], corr: np.ndarray, i: int) -> str:
    c = np.abs(corr[i]).copy()
    c[i] = 0.0
    j = int(np.argmax(c))
    return names[j] if c[j] > 0.9 else ""


def sliding_speed_range(speed: np.ndarray, dwell: float) -> tuple[float, float]:
    """The 5th and 95th percentiles of the sliding speeds |v| > dwell (0, 0 without sliding)."""
    sliding = speed[speed > dwell]
    if sliding.size < 8:
        return 0.0, 0.0
    lo, hi = np.percentile(sliding, [5.0, 95.0])
    return float(lo), float(hi)


def excitation_limits(problem: FitProblem, u: np.ndarray) -> dict[str, str]:
    """Parameters the record cannot excite, judged from the data at the fitted values: the speed range the
    matching points cover against the range where a parameter acts.

    * Stribeck parameters act below ~3 v_str: they need sliding there (LOW_VELOCITY_FRACTION of the points);
    * the viscous coefficient k2 acts where k2 |v| is a sizeable part of the friction: the viscous force must
      reach VISCOUS_SHARE of the Coulomb level at the fastest covered speed, and its variation over the covered
      speeds must be that large too, or k2 v is a constant along the record and trades off against F_c
      (one speed level); then F_c is named as well;
    * the dwell time constant needs a dwell of at least a tenth of tau_h0;
    * an identified moving mass needs accelerations: the inertia force m |a| must reach INERTIA_SHARE of the
      friction level somewhere (95th percentile).
    """
    from ..model import friction as fr
    from .names import speed_text

    params = problem.parameters(u)
    inp = problem.inputs
    match = inp.weight > 0
    speed = inp.abs_v[match]
    dwell = problem.base_fp[fr.DWELL_VELOCITY]
    out: dict[str, str] = {}
    names = set(problem.names)
    speed_unit = "m/s" if problem.motion == "linear" else "rad/s"
    stribeck = names & set(STRIBECK_PARAMETERS)
    if stribeck:
        low = np.mean((speed > dwell) & (speed < 3.0 * params["v_str"])) if speed.size else 0.0
        if low < LOW_VELOCITY_FRACTION:
            for n in sorted(stribeck):
                out[n] = (f"no low-velocity sliding: {100 * low:.2g} % of the matching points have "
                          f"{dwell:g} < |v| < 3 v_str = {3 * params['v_str']:.3g} {speed_unit}")
    v_lo, v_hi = sliding_speed_range(speed, dwell)
    force_unit = "N" if problem.motion == "linear" else "N*m"
    coulomb = max(abs(params["F_c"]), 1e-9)
    if "k2" in names and v_hi > 0.0:
        k2 = abs(params["k2"])
        reach, spread = k2 * v_hi / coulomb, k2 * (v_hi - v_lo) / coulomb
        covered = (f"the sliding speeds cover {speed_text(v_lo, problem.motion)} to {speed_text(v_hi, problem.motion)}"
                   f" (5-95 %)")
        if reach < VISCOUS_SHARE:
            out["k2"] = (f"{covered}, where k2 v reaches only {100 * reach:.2g} % of the Coulomb level F_c; it acts "
                         f"above ~{VISCOUS_SHARE * coulomb / max(k2, 1e-12):.3g} {speed_unit}")
        elif spread < VISCOUS_SHARE:
            out["k2"] = (f"{covered}: k2 v varies by only {100 * spread:.2g} % of F_c over them (one speed level), "
                         f"so it trades off against F_c")
            if "F_c" in names:
                out["F_c"] = "trades off against k2 v over one speed level (see k2)"
    elif "k2" in names:
        out["k2"] = "no sliding at the matching points"
    if "tau_h0" in names:
        still = inp.abs_v < dwell
        longest = _longest_run(still) * inp.dt
        if longest < 0.1 * params["tau_h0"]:
            out["tau_h0"] = f"longest dwell {longest:.3g} s is short against tau_h0 = {params['tau_h0']:.3g} s"
    if MASS in names:
        inertia = abs(params[MASS]) * float(np.percentile(np.abs(inp.mass_acceleration[match]), 95.0))
        if inertia < INERTIA_SHARE * problem.force_scale:
            out[MASS] = (f"the inertia force m |a| reaches only {inertia:.3g} {force_unit} (95th percentile) against a "
                         f"friction level of {problem.force_scale:.3g} {force_unit}")
    return out


def _longest_run(mask: np.ndarray) -> int:
    best = run = 0
    for m in mask:
        run = run + 1 if m else 0
        best = max(best, run)
    return best
