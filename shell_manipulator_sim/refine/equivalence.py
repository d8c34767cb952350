"""Candidates that are the same term on these data, and the session that would tell them apart.

Two fitted candidates are equivalent when their fitted models predict nearly the same: the normalised residuals
differ by less than EQUIVALENT (the current model's residual has a mean square of 1 per signal), or the
corrections they make to the current model's prediction are collinear (|cos| >= COLLINEAR) and fit alike. The
data cannot tell them apart; the report says so and names what would:

* a pressure term (pressure-dependent friction, a pressure sensor's gain, zero or delay, an effective area)
  against one that is not, while the sessions hold one pressure level: at one constant pressure a pressure
  gain is a constant force, and with the calibrated Coulomb level and offset it moves the friction like any
  term that only the direction of motion switches -> "a session at a second pressure level";
* a sensor delay or lag against a gain or a level (a force error proportional to the rate of change against
  one proportional to the force): -> "a session at another speed (other stroke rates or reversal times)";
* a position term (along the stroke) against a time term (drift) -> "a session with another stroke range or
  another duration";
* otherwise: a session in which the two indicator variables vary independently.
"""
from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from .effects import STRUCTURE
from .scoring import CandidateFit, State, _normalised
from .session import SessionModel

EQUIVALENT = 0.05              # two fitted models closer than this (normalised rms difference) are equivalent
COLLINEAR = 0.97               # |cos| of the two corrections from which they are the same term
SECOND_LEVEL = 0.15            # sessions whose mean pressure sums differ by this share are at two levels

SECOND_PRESSURE = "a session at a second pressure level"
OTHER_SPEED = "a session at another speed (other stroke rates or reversal times)"
OTHER_RANGE = "a session with another stroke range or another duration"


def _family(fit: CandidateFit) -> str:
    """pressure | rate (delays, lags) | gain | position | time | other, of what a candidate changes."""
    c = fit.candidate
    text = " ".join((c.label, *c.causes)).lower()
    if c.name in ("sensor_delay", "sensor_lag") or "dF_model/dt" in c.label:
        return "pressure" if "pressure" in text else "rate"
    if "pressure" in text or "area_rod" in text:
        return "pressure"
    if c.name in ("sensor_scale",) or "measured_forces" in text:
        return "gain"
    if "position" in text or c.name.startswith("position_"):
        return "position"
    if "drift" in text or "elapsed" in text:
        return "time"
    return "other"


def pressure_levels(model: SessionModel) -> int:
    """Distinct pressure levels of the sessions (mean p_A + p_B per session, SECOND_LEVEL apart); 0: none."""
    means = []
    for rec in getattr(model, "records", []):
        data = getattr(rec, "data", None)
        if data is None or not hasattr(data, "p_A"):
            continue
        total = np.asarray(data.p_A) + np.asarray(data.p_B)
        if total.size and np.any(total != 0.0):
            means.append(float(np.mean(total)))
    if not means:
        return 0
    means.sort()
    levels, last = 1, means[0]
    for m in means[1:]:
        if abs(m - last) > SECOND_LEVEL * max(abs(m), abs(last), 1e-12):
            levels += 1
            last = m
    return levels


def telling_session(a: CandidateFit, b: CandidateFit, levels: int) -> tuple[str, str]:
    """(why they are alike, the session that would tell them apart)."""
    fa, fb = _family(a), _family(b)
    pair = {fa, fb}
    if "pressure" in pair and len(pair) == 2 and levels <= 1:
        return ("at one pressure level a pressure term is a constant force on top of the calibrated friction",
                SECOND_PRESSURE)
    if "rate" in pair and pair & {"gain", "pressure", "other"}:
        return ("a delay's force error follows the force's rate of change, which these strokes make proportional "
                "to the force itself", OTHER_SPEED)
    if pair == {"position", "time"}:
        return "the position runs with the time in these strokes", OTHER_RANGE
    if levels <= 1 and "pressure" in pair:
        return "both act through the one pressure level", SECOND_PRESSURE
    ia, ib = a.candidate.indicator or fa, b.candidate.indicator or fb
    return (f"{ia} and {ib} move together in these sessions",
            f"a session in which {ia} and {ib} vary independently")


def _correction(fit: CandidateFit, base: np.ndarray, weights: Mapping[str, float]) -> np.ndarray:
    return _normalised(fit.evaluation, weights) - base


def mark_equivalents(fits: list[CandidateFit], model: SessionModel, weights: Mapping[str, float],
                     state: State | None = None) -> list[dict]:
    """Mark candidates whose fitted models predict (nearly) the same (module text); return the pairs among the
    passing ones (and the round's best) with why they are alike and the session that would tell them apart."""
    usable = [f for f in fits if f.evaluation is not None and not f.skipped]
    vectors = {id(f): _normalised(f.evaluation, weights) for f in usable}
    base = _normalised(state.evaluation, weights) if state is not None else None
    n_signals = max(len(model.signals), 1)
    corrections = {}
    if base is not None:
        for f in usable:
            if vectors[id(f)].size == base.size:
                corrections[id(f)] = vectors[id(f)] - base
    for f in usable:
        for g in usable:
            if g is f or g.label in f.equivalent_to:
                continue
            a, b = vectors[id(f)], vectors[id(g)]
            if a.size != b.size or a.size == 0:
                continue
            # normalised residuals: the current model's mean square is 1 per signal
            diff = math.sqrt(float(np.sum((a - b) ** 2)) / n_signals)
            alike = diff < EQUIVALENT
            if not alike and id(f) in corrections and id(g) in corrections:
                ca, cb = corrections[id(f)], corrections[id(g)]
                na, nb = float(np.linalg.norm(ca)), float(np.linalg.norm(cb))
                if na > 0 and nb > 0:
                    alike = abs(float(ca @ cb)) / (na * nb) >= COLLINEAR
            if alike and abs(f.relative_fit - g.relative_fit) < EQUIVALENT:
                f.equivalent_to.append(g.label)
    return same_term_pairs(fits, model)


def same_term_pairs(fits: list[CandidateFit], model: SessionModel) -> list[dict]:
    """The pairs of the round's leading candidates (the best selectable one and every passing one) that are the
    same term on these data, each once, best first."""
    levels = pressure_levels(model)
    by_label = {f.label: f for f in fits}
    lead = [f for f in fits if f.evaluation is not None and not f.skipped and f.candidate.selectable]
    leading = [f for f in lead if f.passes()] or lead[:1]
    out, seen = [], set()
    for f in leading:
        for label in f.equivalent_to:
            g = by_label.get(label)
            key = frozenset((f.candidate.label, label))
            if g is None or key in seen or g.candidate.label == f.candidate.label or not g.candidate.selectable:
                continue
            if f.candidate.source == g.candidate.source == STRUCTURE:
                continue        # two friction laws alike on these data: the ladder's own choice, not a confusion
            seen.add(key)
            why, session = telling_session(f, g, levels)
            out.append({"candidates": [f.label, g.label], "why": why, "tells_apart": session,
                        "pressure_levels": levels,
                        "text": f"{f.label} and {g.label} are the same term on these data ({why}): {session} "
                                f"would tell them apart"})
    return out
