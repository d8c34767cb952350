"""What the fit sessions determine: held-out friction levels against the refined model's pressure law.

A friction session's model fitted on sessions at some pressure levels predicts the others through its pressure
law (the pressure-dependent friction, the pressure force's area error). Where a held-out session lies outside
the fit sessions' pressures, that prediction is an extrapolation; where its friction level is far from it, what
is left there is not noise and not a missing effect of the same kind as the others: the fit sessions do not
determine that level. Per held-out session (sessions held out, not a time split):

* its median pressure sum p_A + p_B against the fit sessions' (inside or outside their range);
* its friction level, half the difference of the median measured friction moving forward and backward (the
  part that flips with the direction of motion), against the model's own level there, and the zero (mean
  residual: the part that does not flip);
* flagged when the level differs by more than LEVEL_SHARE of the model's level and by LEVEL_FLOORS noise floors,
  or the zero by as much; the note names the session and says what would determine it (a fit session there).
"""
from __future__ import annotations

import numpy as np

from .session import FIT, HOLDOUT

LEVEL_SHARE = 0.10         # a level (or zero) off by this share of the model's friction level is not noise
LEVEL_FLOORS = 3.0         # ... and by this many noise floors (RMS)
INSIDE_MARGIN = 0.05       # share of the fit pressure range a session may lie beyond it and count as inside


def _levels(measured: np.ndarray, predicted: np.ndarray, sign: np.ndarray) -> tuple[float, float, float]:
    fwd, bwd = sign > 0, sign < 0
    if not fwd.any() or not bwd.any():
        return float("nan"), float("nan"), float("nan")
    level_m = 0.5 * (float(np.median(measured[fwd])) - float(np.median(measured[bwd])))
    level_p = 0.5 * (float(np.median(predicted[fwd])) - float(np.median(predicted[bwd])))
    return level_m, level_p, float(np.mean(measured - predicted))


def held_out_levels(model, state, floor: float = 0.0) -> dict[str, dict]:
    """Held-out session -> {pressure, inside, levels, zero, flagged, text} (empty where it does not apply: no
    held-out sessions, no pressure in the compared signal's model, one pressure level)."""
    if getattr(model, "holdout_source", "") != "sessions" or not hasattr(model, "variables"):
        return {}
    signal = model.signals[0]
    fit_records = state.evaluation.records(FIT)
    fit_vars = model.variables(FIT, fit_records)
    if not fit_vars or "pressure_sum" not in fit_vars[0]:
        return {}
    fit_p = [float(np.median(v["pressure_sum"])) for v in fit_vars]
    low, high = min(fit_p), max(fit_p)
    if not high > low:
        return {}
    margin = INSIDE_MARGIN * (high - low)
    unit = model.units.get(signal, "") if hasattr(model, "units") else ""
    records = state.evaluation.records(HOLDOUT)
    out = {}
    for rec, var in zip(records, model.variables(HOLDOUT, records)):
        if rec.name in out:
            continue
        measured, predicted = rec.measured[signal], rec.predicted[signal]
        p = float(np.median(var["pressure_sum"]))
        level_m, level_p, zero = _levels(measured, predicted, var["velocity_sign"])
        inside = low - margin <= p <= high + margin
        tolerance = max(LEVEL_SHARE * abs(level_p), LEVEL_FLOORS * floor)
        off = level_m - level_p
        level_off, zero_off = abs(off) > tolerance, abs(zero) > tolerance
        rest = float(np.sqrt(np.mean((measured - predicted) ** 2)))
        entry = {"pressure_sum_pa": p, "fit_pressure_range_pa": [low, high], "inside_fit_range": inside,
                 "level_measured": level_m, "level_model": level_p, "level_off": off, "zero_off": zero,
                 "flagged": bool(level_off or zero_off), "text": ""}
        if entry["flagged"]:
            where = (f"outside the fit sessions' pressures ({low / 1e5:.3g} ... {high / 1e5:.3g} bar): the model's "
                     f"pressure law extrapolates" if not inside else
                     f"between the fit sessions' pressures ({low / 1e5:.3g} ... {high / 1e5:.3g} bar): the model's "
                     f"pressure law interpolates")
            parts = []
            if level_off:
                parts.append(f"its friction level {level_m:.3g} {unit} is {off:+.3g} {unit} from the model's "
                             f"{level_p:.3g} {unit}")
            if zero_off:
                parts.append(f"its zero (the part that does not flip with the direction) is off by {zero:+.3g} "
                             f"{unit}")
            share = (off ** 2 * level_off + zero ** 2 * zero_off) / max(rest ** 2, 1e-300)
            entry["text"] = (f"{rec.name} at {p / 1e5:.3g} bar lies {where} there, and {' and '.join(parts)} "
                             f"({100 * min(share, 1.0):.0f} % of its residual variance, RMSE {rest:.3g} {unit}): "
                             f"the fit sessions do not determine this level -- what is left there is not noise; a "
                             f"fit session at this pressure would determine it")
        out[rec.name] = entry
    return out
