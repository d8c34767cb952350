"""Candidates that are the same term on these data, and the session that would tell them apart.

Two fitted candidates are equivalent when their fitted models predict nearly the same: the normalised residuals
differ by less than EQUIVALENT (the current model's residual has a mean square of 1 per signal), or the
corrections they make to the current model's prediction are collinear (|cos| >= COLLINEAR) and fit alike. The
data cannot tell them apart; the report says so and names what would:

* a pressure term (pressure-dependent friction, a pressure sensor's gain, zero or delay, an effective area)
  against one that is not, while the sessions hold one pressure level: there the pressure varies only with the
  motion (a regulator's swing), its mean is a constant force the calibrated offset takes, and a pressure term
  moves the friction like a term of the motion -> "a session at a second pressure level";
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
COLLINEAR = 0.97               # |cos| of the two corrections from which they are equivalent (one stands in for the other)
SAME_TERM = 0.9                # ... from which the report calls them one term on these data
ALIKE = 0.6                    # ... or from this |cos| when they also fit the fit data alike (relative fit within
ALIKE_FIT = 0.05               # ALIKE_FIT) and each removes at least ALIKE_GAIN of the fit RMSE
ALIKE_GAIN = 0.2
SECOND_LEVEL = 0.15            # sessions whose mean pressure sums differ by this share are at two levels

SECOND_PRESSURE = "a session at a second pressure level"
# friction effects that scale the friction force, which a factor on a constant pressure would scale alike
FRICTION_FACTORS = ("direction_asymmetric_friction", "position_dependent_friction", "friction_drift")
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
    if a.candidate.name == b.candidate.name and a.candidate.signal != b.candidate.signal:
        return ("the same sensor effect on two channels of one force balance: only their relative timing or gain "
                "shows", "a session with a reference for one of the channels (a known force or a calibrated "
                "transducer)")
    if "pressure" in pair and len(pair) == 2 and levels <= 1:
        return ("at one pressure level the pressure varies only with the motion (the regulator's swing), so a "
                "pressure term acts as a term of the motion", SECOND_PRESSURE)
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
                     state: State | None = None) -> None:
    """Mark candidates whose fitted models predict (nearly) the same (module text), and keep for every passing one
    the collinearity of its correction with the others' (same_term_pairs)."""
    usable = [f for f in fits if f.evaluation is not None and not f.skipped]
    vectors = {id(f): _normalised(f.evaluation, weights) for f in usable}
    base = _normalised(state.evaluation, weights) if state is not None else None
    n_signals = max(len(model.signals), 1)
    corrections = {id(f): vectors[id(f)] - base for f in usable
                   if base is not None and vectors[id(f)].size == base.size}

    def collinearity(f, g) -> float:
        if id(f) not in corrections or id(g) not in corrections:
            return 0.0
        ca, cb = corrections[id(f)], corrections[id(g)]
        na, nb = float(np.linalg.norm(ca)), float(np.linalg.norm(cb))
        return abs(float(ca @ cb)) / (na * nb) if na > 0 and nb > 0 else 0.0

    for f in usable:
        for g in usable:
            if g is f or g.label in f.equivalent_to:
                continue
            a, b = vectors[id(f)], vectors[id(g)]
            if a.size != b.size or a.size == 0:
                continue
            # normalised residuals: the current model's mean square is 1 per signal
            diff = math.sqrt(float(np.sum((a - b) ** 2)) / n_signals)
            alike = diff < EQUIVALENT or collinearity(f, g) >= COLLINEAR
            if alike and abs(f.relative_fit - g.relative_fit) < EQUIVALENT:
                f.equivalent_to.append(g.label)
    for f in usable:
        if f.candidate.selectable and f.passes():
            f.collinear = {g.label: collinearity(f, g) for g in usable if g is not f and g.candidate.selectable}


def same_term_pairs(fits: list[CandidateFit], model: SessionModel, chosen: CandidateFit | None) -> list[dict]:
    """The candidates that are one term on these data with the chosen one (or, with nothing chosen, the best
    selectable one): collinear corrections (>= SAME_TERM) or equivalent predictions; not a friction law against
    another candidate (a law is a family of terms, collinear with any reversal transient)."""
    lead = chosen or next((f for f in fits if f.evaluation is not None and not f.skipped
                           and f.candidate.selectable), None)
    if lead is None:
        return []
    # a joint refit moves the selected effects too: compare the candidate's own (plain) fit
    plain = next((f for f in fits if f.label == lead.candidate.label and f.collinear), None)
    lead = plain or lead
    levels = pressure_levels(model)
    out, seen = [], set()
    for g in fits:
        if g is lead or g.evaluation is None or g.skipped or not g.candidate.selectable or not g.passes():
            continue
        if g.candidate.label == lead.candidate.label or g.candidate.label in seen:
            continue
        if STRUCTURE in (g.candidate.source, lead.candidate.source):
            continue
        cos = lead.collinear.get(g.label, 0.0)
        alike = (cos >= ALIKE and abs(lead.relative_fit - g.relative_fit) <= ALIKE_FIT
                 and max(lead.relative_fit, g.relative_fit) <= 1.0 - ALIKE_GAIN)
        if cos < SAME_TERM and not alike and g.label not in lead.equivalent_to:
            continue
        seen.add(g.candidate.label)
        why, session = telling_session(lead, g, levels)
        out.append({"candidates": [lead.label, g.label], "collinearity": cos, "why": why, "tells_apart": session,
                    "pressure_levels": levels,
                    "relative_fit": [lead.relative_fit, g.relative_fit],
                    "relative_holdout": [lead.relative_holdout, g.relative_holdout],
                    "text": f"{lead.label} and {g.label} are the same term on these data (their corrections "
                            f"collinear to {cos:.2f}, fit RMSE x{lead.relative_fit:.3g} and x{g.relative_fit:.3g}: "
                            f"{why}): {session} would tell them apart (held out: x{lead.relative_holdout:.3g} and "
                            f"x{g.relative_holdout:.3g})"})
    if getattr(model, "pressure_sum_varies", True) is False and lead.candidate.name in FRICTION_FACTORS \
            and "pressure_dependent_friction" not in seen:
        # not offered at all (friction_session: p_A + p_B hardly varies): the data cannot tell a pressure factor
        # from the friction level the lead effect scales, so the report names the pair and what would separate it
        why = ("the sessions' p_A + p_B hardly varies, so a factor on the pressure is a factor on the friction "
               "level (pressure_dependent_friction was not offered)")
        out.append({"candidates": [lead.label, "pressure_dependent_friction"], "collinearity": None, "why": why,
                    "tells_apart": SECOND_PRESSURE, "pressure_levels": levels,
                    "relative_fit": [lead.relative_fit, None], "relative_holdout": [lead.relative_holdout, None],
                    "text": f"{lead.label} and pressure_dependent_friction cannot be told apart on these data "
                            f"({why}): {SECOND_PRESSURE} would tell them apart"})
    return out
