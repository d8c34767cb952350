"""Periodic terms along the stroke: a friction that repeats with the position (seal grooves, a gear mesh, cogging).

The residual r of the current model is scanned over candidate periods P along the position x: per P, the least
squares fit of r on F sin(2 pi x / P) and F cos(2 pi x / P) (F the current model's predicted friction: the
ripple multiplies the friction) gives the share of var(r) it explains. The period explaining most (refined
between its grid neighbours) becomes the candidate `position_periodic_friction` (model/extensions.py) with its
amplitudes seeded at the fit and its period searched within +-PERIOD_RANGE, named by its period ("friction
ripple along the stroke, period 6.0 mm"), when the share stands above what the best of the scanned periods
would explain in white noise (SIGNIFICANCE / effective samples, and at least MIN_SHARE).

The candidate is then fitted, scored and selected like every other (search.py). Sessions without a position
along which friction acts (luffing replays: the compared signals are not a friction) are not scanned.
"""
from __future__ import annotations

import math

import numpy as np

from ..effects import CATALOGUE, Candidate, Dimension, dimensions_of
from ..session import FIT
from .proposal import Proposal

NAME = "position_periodic_friction"
SOURCE = "periodic"
PERIODS = 160                 # log-spaced periods scanned
MIN_CYCLES = 3.0              # the longest period scanned: the stroke / MIN_CYCLES
MIN_SAMPLES_PER_PERIOD = 4.0  # the shortest: this many compared samples' travel
PERIOD_RANGE = 0.15           # the fitted period stays within +-15 % of the scan's
SIGNIFICANCE = 12.0           # explained share must exceed this / effective samples (the max over the scanned periods)
MIN_SHARE = 0.01


def _fit_share(r: np.ndarray, base: np.ndarray, x: np.ndarray, period: float) -> tuple[float, float, float]:
    """(share of r's variance explained, sine, cosine amplitude) of r ~ base (s sin + c cos)(2 pi x / P)."""
    w = 2.0 * np.pi * x / period
    A = np.column_stack([base * np.sin(w), base * np.cos(w)])
    coef, *_ = np.linalg.lstsq(A, r, rcond=None)
    fitted = A @ coef
    total = float(r @ r)
    return (float(fitted @ fitted) / total if total > 0 else 0.0), float(coef[0]), float(coef[1])


def scan_periods(x: np.ndarray, r: np.ndarray, base: np.ndarray, speed_step: float) -> dict:
    """The best period of a multiplicative ripple along x (module text): {period, share, sine, cosine, grid}."""
    stroke = float(np.ptp(x))
    shortest = max(MIN_SAMPLES_PER_PERIOD * speed_step, 1e-5)
    longest = stroke / MIN_CYCLES
    if not longest > shortest or r.size < 32:
        return {}
    grid = np.geomspace(shortest, longest, PERIODS)
    shares = np.array([_fit_share(r, base, x, p)[0] for p in grid])
    i = int(np.argmax(shares))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
    fine = np.linspace(lo, hi, 21)
    fine_shares = [_fit_share(r, base, x, p)[0] for p in fine]
    period = float(fine[int(np.argmax(fine_shares))])
    share, s, c = _fit_share(r, base, x, period)
    return {"period": period, "share": share, "sine": s, "cosine": c, "shortest": float(shortest),
            "longest": float(longest)}


def propose(model, state, context) -> Proposal:
    if getattr(model, "kind", "") != "friction" or len(model.signals) != 1:
        return Proposal(SOURCE, notes=["periodic terms: not offered (the compared signal is not a friction along a "
                                       "stroke)"])
    if any(e.name == NAME for e in state.effects):
        return Proposal(SOURCE)
    (signal,) = model.signals
    records = state.evaluation.fit
    variables = model.variables(FIT, records)
    xs, rs, bases, steps = [], [], [], []
    for rec, var in zip(records, variables):
        x = np.asarray(var["position"], dtype=float)
        if x.size != rec.residual(signal).size:
            continue
        xs.append(x)
        rs.append(rec.residual(signal))
        bases.append(rec.predicted[signal])
        if x.size > 1:
            steps.append(float(np.median(np.abs(np.diff(x)))))
    if not xs:
        return Proposal(SOURCE, notes=["periodic terms: no positions on the compared samples"])
    x, r, base = np.concatenate(xs), np.concatenate(rs), np.concatenate(bases)
    r = r - r.mean()
    found = scan_periods(x, r, base, float(np.median(steps)) if steps else 0.0)
    if not found:
        return Proposal(SOURCE, notes=["periodic terms: the stroke is too short to scan periods along it"])
    floor = context.floors[FIT][signal]
    n_eff = max(float(floor.effective_fraction) * r.size, 1.0)
    threshold = max(SIGNIFICANCE / n_eff, MIN_SHARE)
    period_mm = 1e3 * found["period"]
    amplitude = math.hypot(found["sine"], found["cosine"])
    report = {"period_m": found["period"], "share": found["share"], "amplitude": amplitude,
              "threshold": threshold, "scanned_m": [found["shortest"], found["longest"]]}
    text = (f"periodic terms: the residual's strongest period along the stroke is {period_mm:.3g} mm (relative "
            f"amplitude {amplitude:.3g} of the friction, {100 * found['share']:.1f} % of the residual variance; "
            f"scanned {1e3 * found['shortest']:.3g}-{1e3 * found['longest']:.3g} mm)")
    if found["share"] < threshold:
        return Proposal(SOURCE, report=report, notes=[text + f": below the {100 * threshold:.2g} % that noise "
                                                              f"reaches, not proposed"])
    sine, cosine, period = dimensions_of(NAME)
    p = found["period"]
    dims = (sine, cosine, Dimension("period", (1.0 - PERIOD_RANGE) * p, (1.0 + PERIOD_RANGE) * p, p))
    clip = lambda v, d: min(max(v, d.lower), d.upper)
    cand = Candidate(NAME, dims, "", CATALOGUE, title=f"friction ripple along the stroke, period {period_mm:.3g} mm "
                     f"(seal grooves, a gear mesh, cogging)", units=(("sine", "1"), ("cosine", "1"), ("period", "m")),
                     causes=(NAME,), seeds=((clip(found["sine"], sine), clip(found["cosine"], cosine), p),))
    return Proposal(SOURCE, [cand], report, [text])
