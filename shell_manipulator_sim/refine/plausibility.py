"""Plausibility and independence of fitted candidates, and the choice of the one to select.

* Plausible sizes: every fitted value is checked against the range a rig engineer would accept without a second
  look. The ranges are dimensionless and scaled by the sessions themselves (`rig_scales`: their pressure
  reference and range, friction level, stroke, speeds, duration, sensor spans), so that no constant set for one
  rig applies to another; the table PLAUSIBLE below, documented in docs/plausibility.md. A candidate's own
  `plausible` ranges (the parameter source's, relative to the current value; known constants such as a
  material's density tight) come first. A value outside is flagged implausible; a value at its search bound is
  flagged too (the effect may be larger than the search allows, or the candidate a stand-in).
* Independence of the excitation: the held-out sessions are told apart by their excitation (the session model's
  `excitation()` signature: duration, speeds, ranges); a candidate that improves the held-out sessions with the
  fit sessions' own profile but not one with another profile wins only on that excitation (`profile_only`) and
  is not selected. Without such a session the report says that the check could not be made.
* Sensor effects against physics: for a sensor-side winner the report names the physical candidates that
  explain the data equally (equivalent predictions) or within the selection margin, and by how much the best
  physical candidate falls behind; the rank is not changed silently.

`choose` selects the best eligible candidate (passes both margins, selectable, not profile-only), and prefers
the best plausible one when it reaches PLAUSIBLE_SHARE of the implausible winner's held-out improvement.
"""
from __future__ import annotations

import math

import numpy as np

from .session import HOLDOUT

BOUND_MARGIN = 2e-3          # unit-coordinate distance from a bound that counts as "at the bound"
PROFILE_GAIN = 0.02          # the held-out RMSE must fall by this share on a session to count as improved there
DIFFERENT_PROFILE = 0.15     # relative difference of an excitation feature that makes a profile another
# an implausible size marks a stand-in more often than a true effect: a plausible candidate that passes the margins
# wins with three quarters of its held-out gain (Kidney_lc: a pressure-dependent friction with 81 % of a -15 %
# pressure-sensor gain's)
PLAUSIBLE_SHARE = 0.75

# extension -> parameter -> (scale, lower, upper): the value times (or over) the named scale of the sessions must
# lie within [lower, upper]; one table for every rig (docs/plausibility.md gives the reasons)
#   "1":                  dimensionless already (a gain, a ratio of friction levels)
#   "span":               the value / the signal's largest magnitude (a sensor zero error)
#   "stroke_time":        the value / the time of one stroke at the sessions' typical speed (a delay)
#   "stroke":             the value x the sessions' stroke (a friction change along the stroke)
#   "duration":           the value x the longest session's duration (a friction drift over a session)
#   "reference_pressure": the value x the pressure sum where the base friction holds (the pressure share of the
#                         friction there; 1: all of it pressure-energised, a seal without preload)
#   "friction_level":     the value / the RMS friction of the fit sessions (a constant force)
PLAUSIBLE = {
    "sensor_scale": {"scale": ("1", 0.9, 1.1)},
    "sensor_delay": {"delay": ("stroke_time", -0.05, 0.05)},
    "measurement_offset": {"offset": ("span", -0.05, 0.05)},
    "direction_asymmetric_friction": {"negative_scale": ("1", 0.5, 2.0)},
    "position_dependent_friction": {"gradient": ("stroke", -1.0, 1.0)},
    "pressure_dependent_friction": {"coefficient": ("reference_pressure", -0.5, 1.25)},
    "friction_drift": {"rate": ("duration", -0.5, 0.5)},
    "constant_force_offset": {"force": ("friction_level", -1.0, 1.0)},
    "clearance_change": {"scale": ("1", 0.5, 20.0)},
    "support_stiffness_change": {"scale": ("1", 0.02, 3.0)},
    "valve_dead_band": {"dead_band": ("1", 0.0, 0.1)},       # of the normalised spool travel
}
# (joint_viscous_damping has no range: a luffing session holds no joint-torque scale to refer it to; only its
# search bounds are flagged)
MULTIPLIED = ("stroke", "duration", "reference_pressure")    # scales the value is multiplied by (others: divided)
SCALE_TEXT = {"stroke_time": "of the stroke time", "stroke": "x the stroke", "duration": "x the session duration",
              "reference_pressure": "x the reference pressure sum", "friction_level": "of the friction level",
              "span": "of the signal's span"}


def rig_scales(model) -> dict[str, float]:
    """The sessions' own scales (cached on the model): stroke, typical speed and stroke time, duration, pressure
    reference and range, friction level. A scale the session model cannot tell is absent (its ranges then
    unchecked)."""
    cached = getattr(model, "__dict__", {}).get("_rig_scales")
    if cached is not None:
        return cached
    out: dict[str, float] = {}
    sig = model.excitation() if hasattr(model, "excitation") else {}
    if sig:
        stroke = max(float(s.get("position_range_m", s.get("range", 0.0))) for s in sig.values())
        speed = max(float(s.get("speed_p90", s.get("rate_max", 0.0))) for s in sig.values())
        duration = max(float(s.get("duration_s", 0.0)) for s in sig.values())
        if stroke > 0:
            out["stroke"] = stroke
        if stroke > 0 and speed > 0:
            out["stroke_time"] = stroke / speed
        if duration > 0:
            out["duration"] = duration
    reference = getattr(model, "reference_pressure", None)
    if reference:
        out["reference_pressure"] = float(reference)
        low, high = getattr(model, "pressure_range", (0.0, 0.0))
        out["pressure_span"] = float(high - low)
    level = getattr(model, "_force_scale", None)
    if callable(level):
        out["friction_level"] = float(level())
    if hasattr(model, "__dict__"):
        model.__dict__["_rig_scales"] = out
    return out


def plausible_range(cand, key: str, scales: dict[str, float] | None = None) -> tuple[float, float] | None:
    """[lower, upper] of a fitted value in its own unit, or None where no range is known (or its scale is not)."""
    for k, lo, hi in cand.plausible:
        if k == key:
            return lo, hi
    rng = PLAUSIBLE.get(cand.name, {}).get(key) if cand.source == "catalogue" else None
    if rng is None:
        return None
    scale_name, lo, hi = rng
    if scale_name == "1":
        return lo, hi
    if scale_name == "span":
        dim = next(d for d in cand.dimensions if d.key == key)
        scale = max(abs(dim.lower), abs(dim.upper))
    else:
        scale = (scales or {}).get(scale_name)
        if not scale:
            return None
    if scale_name in MULTIPLIED:
        return lo / scale, hi / scale
    return lo * scale, hi * scale


def dimensionless(cand, key: str, value: float, scales: dict[str, float] | None) -> str:
    """The value in the table's dimensionless form, for the report ("" where it has none)."""
    rng = PLAUSIBLE.get(cand.name, {}).get(key) if cand.source == "catalogue" else None
    if rng is None or rng[0] in ("1", "span"):
        return ""
    scale = (scales or {}).get(rng[0])
    if not scale:
        return ""
    x = value * scale if rng[0] in MULTIPLIED else value / scale
    text = f"{x:.3g} {SCALE_TEXT[rng[0]]}"
    if cand.name == "pressure_dependent_friction" and (scales or {}).get("pressure_span"):
        text += f"; the friction changes by {100 * value * scales['pressure_span']:+.0f} % over the sessions' " \
                f"pressure range"
    return text


def size_flags(fit, scales: dict[str, float] | None = None) -> tuple[list[str], bool]:
    """(flags, implausible) of a fitted candidate's values; `scales`: rig_scales of the sessions."""
    cand = fit.candidate
    flags, implausible = [], False
    for d in cand.dimensions:
        value = fit.effect.value(d.key)
        unit = cand.unit(d.key)
        u = d.to_unit(value)
        if u <= BOUND_MARGIN and d.to_unit(d.neutral) > BOUND_MARGIN:
            flags.append(f"{d.key} = {value:.4g} {unit} is at its lower search bound")
        elif u >= 1.0 - BOUND_MARGIN and d.to_unit(d.neutral) < 1.0 - BOUND_MARGIN:
            flags.append(f"{d.key} = {value:.4g} {unit} is at its upper search bound")
        rng = plausible_range(cand, d.key, scales)
        if rng is not None and not rng[0] <= value <= rng[1]:
            implausible = True
            relative = d.neutral != 0.0 and (cand.source != "catalogue" or d.neutral == 1.0)
            change = f", {100 * (value / d.neutral - 1):+.0f} %" if relative else ""
            form = dimensionless(cand, d.key, value, scales)
            flags.append(f"implausible: {d.key} = {value:.4g} {unit}{change}" + (f" ({form})" if form else "") +
                         f" (plausible within [{rng[0]:.4g}, {rng[1]:.4g}])")
    return flags, implausible


def _signature_distance(a: dict, b: dict) -> float:
    worst = 0.0
    for k in a:
        if k in b:
            x, y = float(a[k]), float(b[k])
            scale = max(abs(x), abs(y))
            if scale > 0:
                worst = max(worst, abs(x - y) / scale)
    return worst


def held_out_profiles(model) -> dict[str, str]:
    """Held-out session -> "same" (the excitation of a fit session) or "other" (another profile)."""
    excitation = getattr(model, "excitation", None)
    if excitation is None:
        return {}
    cached = model.__dict__.get("_profiles")
    if cached is not None:
        return cached
    sig = excitation()
    fit = [sig[n] for n in model.fit_names if n in sig]
    out = {}
    for name in dict.fromkeys(model.holdout_names):
        if name in model.fit_names or name not in sig or not fit:
            out[name] = "same"
        else:
            out[name] = "other" if min(_signature_distance(sig[name], f) for f in fit) > DIFFERENT_PROFILE else "same"
    model.__dict__["_profiles"] = out
    return out


def per_session_errors(evaluation, signals) -> dict[str, dict[str, float]]:
    out: dict[str, dict[str, list]] = {}
    for rec in evaluation.records(HOLDOUT):
        entry = out.setdefault(rec.name, {s: [] for s in signals})
        for s in signals:
            entry[s].append(rec.residual(s))
    return {name: {s: float(np.sqrt(np.mean(np.concatenate(v) ** 2))) if sum(x.size for x in v) else math.nan
                   for s, v in entry.items()} for name, entry in out.items()}


def _ratio(after: dict, before: dict, sessions) -> float:
    logs = [math.log(max(after[n][s], 1e-300) / max(before[n][s], 1e-300))
            for n in sessions for s in before.get(n, {}) if n in after and before[n][s] > 0]
    return math.exp(sum(logs) / len(logs)) if logs else 1.0


def annotate(fits, model, state, scorer) -> None:
    """Flags, per-session held-out errors and the profile check of every fitted candidate (module text)."""
    profiles = held_out_profiles(model)
    scales = rig_scales(model)
    base = per_session_errors(state.evaluation, model.signals)
    other = [n for n, p in profiles.items() if p == "other"]
    same = [n for n, p in profiles.items() if p == "same"]
    for f in fits:
        if f.evaluation is None:
            continue
        f.flags, f.implausible = size_flags(f, scales)
        f.per_session = per_session_errors(f.evaluation, model.signals)
        if other and f.passes():
            on_other = _ratio(f.per_session, base, other)
            on_same = _ratio(f.per_session, base, same) if same else 1.0
            if on_other > 1.0 - PROFILE_GAIN and (on_same <= 1.0 - PROFILE_GAIN or not same):
                f.profile_only = True
                f.flags.append(f"wins only on the fit sessions' excitation: held-out RMSE x{on_other:.3g} on the "
                               f"session(s) of another profile ({', '.join(other)})")


def choose(fits) -> tuple[object | None, list[str]]:
    """(the candidate to select or None, lines saying why) (module text)."""
    from .selection import BIC_MARGIN, HOLDOUT_MARGIN

    lines = []
    eligible = [f for f in fits if f.eligible()]
    if not eligible:
        top = next((f for f in fits if f.evaluation is not None and not f.skipped), None)
        if top is None:
            lines.append("no candidate improves the fit")
        elif top.passes() and not top.candidate.selectable:
            lines.append(f"the best candidate, {top.label}, is the data-driven residual model (not a model change)")
        if top is not None:
            best_sel = next((f for f in fits if f.evaluation is not None and f.candidate.selectable), None)
            if best_sel is not None and best_sel.profile_only:
                lines.append(f"{best_sel.label} passes the margins but wins only on the fit sessions' excitation")
            elif best_sel is not None:
                lines.append(f"the best candidate, {best_sel.label}, misses a margin (dBIC {best_sel.delta_bic:.1f}"
                             f" must be <= -{BIC_MARGIN:g}; held-out RMSE ratio {best_sel.relative_holdout:.3f} must "
                             f"be <= {1 - HOLDOUT_MARGIN:g})")
        return None, lines
    best = eligible[0]
    if best.implausible:
        gain = 1.0 - best.relative_holdout
        alt = next((f for f in eligible if not f.implausible and 1.0 - f.relative_holdout >= PLAUSIBLE_SHARE * gain),
                   None)
        if alt is not None:
            lines.append(f"{best.label} ranks first but its size is implausible ({'; '.join(best.flags)}); selected "
                         f"{alt.label}, the best plausible candidate with {100 * PLAUSIBLE_SHARE:.0f} % of its "
                         f"held-out gain")
            best = alt
        else:
            lines.append(f"{best.label} is selected although flagged ({'; '.join(best.flags)}): no plausible "
                         f"candidate comes close")
    sensors_alike = [label for label in best.equivalent_to
                     if next((f for f in fits if f.label == label), None) is not None
                     and next(f for f in fits if f.label == label).candidate.kind == "measurement"]
    if best.candidate.kind != "measurement" and sensors_alike:
        lines.append(f"{best.label} and the sensor effect(s) {', '.join(sensors_alike)} predict the same: these data "
                     f"cannot tell the physics from a sensor error (selected the physical one)")
    if best.candidate.kind == "measurement":
        physical = [f for f in fits if f.evaluation is not None and not f.skipped
                    and f.candidate.kind != "measurement" and f.candidate.selectable]
        equal = [f for f in physical if f.label in best.equivalent_to]
        if equal:
            lines.append(f"the sensor effect {best.label} and the physical {', '.join(f.label for f in equal)} "
                         f"predict the same: these data cannot tell a sensor error from the physics")
        elif physical:
            gap = physical[0].score - best.score
            lines.append(f"the sensor effect {best.label} beats the best physical candidate, {physical[0].label}, "
                         f"by {gap:.1f} in score" + (" (less than the selection margin: weak evidence)"
                                                     if gap < BIC_MARGIN else ""))
        else:
            lines.append(f"the sensor effect {best.label}: no physical candidate improves the fit")
    return best, lines
