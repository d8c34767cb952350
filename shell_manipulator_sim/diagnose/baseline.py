"""The healthy baseline: one model identified on the healthy units' sessions, and their own spread.

The baseline model is the friction identification (identify/fit.py) pooled over every healthy unit's sessions,
with the rig terms of the fleet. How far a unit is from it is its *distance*: the RMS of the residual of the
compared signal (refine's friction-session record: the friction torque of the balance against the model's,
over the compared speeds) with the baseline's parameters held, nothing recalibrated.

What counts as "like the baseline" comes from the healthy units themselves: each healthy unit's distance from
the model identified on the *other* healthy units (leave one out) is what unit-to-unit spread alone gives.
The threshold is SPREAD_MARGIN x the largest of those (a few units show only part of a fleet's spread); with
one healthy unit there is no spread to read, and its distance from its own model x ONE_UNIT_MARGIN stands in
(said as a weakness). Everything the baseline cannot say is listed as a weakness: parameters not identified
or at a bound, a spread far above each unit's own fit, few healthy units, and signals of unknown scale (then
every torque is in relative units; the distances' ratios, the verdicts and the effects' relative sizes do not
depend on that scale).
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ..errors import UserError

SPREAD_MARGIN = 2.0          # threshold = this x the largest leave-one-out distance of a healthy unit
ONE_UNIT_MARGIN = 2.0        # one healthy unit: this x its distance from its own model
SPREAD_FACTOR_NOTE = 3.0     # healthy units this much farther from each other than from their own fit: said
PLOT_POINTS = 4000           # residual samples kept per unit for the figures


@dataclass
class Distance:
    rms: float
    count: int
    signal: str
    t: list[float] = field(default_factory=list)           # a thinned residual for the figures
    residual: list[float] = field(default_factory=list)
    position: list[float] = field(default_factory=list)


def thin(n: int) -> slice:
    return slice(None, None, max(1, int(math.ceil(n / PLOT_POINTS))))


def records_residual(model, records) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, residual, position) of a session model's records, concatenated; t runs on across sessions."""
    signal = model.signals[0]
    t, r, x = [], [], []
    shift = 0.0
    positions = {rec.name: rec for rec in getattr(model, "records", [])}
    for rec in records:
        t.append(rec.time(signal) + shift)
        r.append(rec.residual(signal))
        shift = float(t[-1][-1]) + 1.0 if t[-1].size else shift
        src = positions.get(rec.name)
        x.append(np.full(rec.t.size, np.nan) if src is None else
                 np.interp(rec.t, src.elapsed, src.data.x))
    return np.concatenate(t), np.concatenate(r), np.concatenate(x)


def session_model(bags, params, rig_terms: str, model: str | None = None):
    """refine's friction-session model of the bags with the parameters held (no calibration)."""
    from ..refine.core import build_session_model

    return build_session_model(list(bags), [], params, rig_terms=rig_terms, calibrate=False, model=model,
                               kind="friction")


def distance(bags, params, rig_terms: str, model: str | None = None) -> Distance:
    """The unit's distance from the parameters: the RMS residual of the compared signal, every session part."""
    from ..refine.session import FIT, HOLDOUT

    sm = session_model(bags, params, rig_terms, model)
    records = [*sm.predict((), {}, FIT), *sm.predict((), {}, HOLDOUT)]
    t, r, x = records_residual(sm, records)
    keep = thin(r.size)
    return Distance(float(np.sqrt(np.mean(r * r))), int(r.size), sm.signals[0], t[keep].tolist(), r[keep].tolist(),
                    x[keep].tolist())


def identify_units(bags, rig_terms: str, params, model: str | None = None):
    """The friction identification pooled over the bags: (result, problem)."""
    from ..identify.data import read_sessions
    from ..identify.fit import differentiator_for, identify_data, resolve_method
    from ..identify.rig_terms import load_rig_terms

    terms = load_rig_terms(rig_terms)
    model = model or terms.default_model
    method = resolve_method("auto", model, terms)
    data, _, _ = read_sessions(list(bags), terms, differentiator_for(method))
    return identify_data(data, terms, params, model, method)


def write_identified(path: Path, params, result, rig_terms: str):
    from ..identify.params_file import write_params_file
    from ..params import load_params

    write_params_file(path, params, result, rig_terms)
    return load_params(path)


@dataclass
class Baseline:
    rig_terms: str
    model: str
    params_path: str
    units: dict[str, list[str]]
    parameters: dict[str, float]
    std_errors: dict[str, float]
    not_identified: dict[str, str]              # parameter -> why (not identified or at a bound)
    distances: dict[str, float]                 # healthy unit -> distance from the others' model
    own: dict[str, float]                       # healthy unit -> distance from its own model
    threshold: float
    threshold_rule: str
    weaknesses: list[str]
    relative_signals: list[str]                 # signals of unknown scale: torques are relative
    force_unit: str
    signal: str
    position_unit: str = "m"

    def to_json(self) -> dict:
        return asdict(self)


def build_baseline(units: Mapping[str, tuple[str, ...]], rig_terms: str, workdir: Path, params=None,
                   model: str | None = None, mapper=map) -> Baseline:
    """Identify the baseline on every healthy unit, read their spread (leave one out) and say what it cannot."""
    from ..identify.rig_terms import load_rig_terms
    from ..io.importer import relative_signals
    from ..params import load_params
    from .units import all_bags

    if not units:
        raise UserError("diagnose: --baseline needs at least one healthy unit")
    params = params if params is not None else load_params()
    terms = load_rig_terms(rig_terms)
    workdir = Path(workdir)
    result, _ = identify_units(all_bags(units), rig_terms, params, model)
    model = result.model
    friction_free = [n for n in result.free if n not in ("moving_mass", "offset") and not n.startswith("offset@")
                     and not n.startswith("area_") and n != "position_stiffness"]
    flagged = dict(result.identifiability)
    for n in result.at_bounds:
        flagged.setdefault(n, "at a bound of its search range")
    if friction_free and all(n in flagged for n in friction_free):
        listing = "; ".join(f"{n}: {flagged[n]}" for n in friction_free)
        raise UserError(f"diagnose: the baseline identifies no friction parameter on the healthy units ({listing}): "
                        f"give sessions that move the actuator both ways at several speeds")
    params_path = workdir / "baseline_params.yaml"
    base_params = write_identified(params_path, params, result, rig_terms)
    names = list(units)
    own: dict[str, float] = {}
    loo: dict[str, float] = {}
    for name in names:
        r_own, _ = identify_units(units[name], rig_terms, params, model)
        own[name] = distance(units[name], write_identified(workdir / f"own_{name}.yaml", params, r_own, rig_terms),
                             rig_terms, model).rms
        if len(names) > 1:
            others = [b for n in names if n != name for b in units[n]]
            r_other, _ = identify_units(others, rig_terms, params, model)
            p_other = write_identified(workdir / f"without_{name}.yaml", params, r_other, rig_terms)
            loo[name] = distance(units[name], p_other, rig_terms, model).rms
    weaknesses = []
    for n, why in sorted(flagged.items()):
        weaknesses.append(f"{n} not identified by the healthy units' sessions ({why}): a unit differing there "
                          f"is not a finding")
    if len(names) == 1:
        threshold = ONE_UNIT_MARGIN * own[names[0]]
        rule = (f"{ONE_UNIT_MARGIN:g} x the one healthy unit's distance from its own model "
                f"({own[names[0]]:.4g} {terms.units['force']})")
        weaknesses.append("one healthy unit: the unit-to-unit spread is not known, the threshold is a stand-in "
                          "(give two or more healthy units)")
    else:
        threshold = SPREAD_MARGIN * max(loo.values())
        worst = max(loo, key=loo.get)
        rule = (f"{SPREAD_MARGIN:g} x the largest distance of a healthy unit from the model of the others "
                f"({worst}: {loo[worst]:.4g} {terms.units['force']})")
        if len(names) < 3:
            weaknesses.append(f"{len(names)} healthy units: the spread rests on few units")
        ratio = float(np.median(list(loo.values())) / max(np.median(list(own.values())), 1e-300))
        if ratio > SPREAD_FACTOR_NOTE:
            weaknesses.append(f"the healthy units are {ratio:.1f}x farther from each other's model than from "
                              f"their own: the unit-to-unit spread sets the threshold, and a difference below it "
                              f"cannot be seen")
    relative = relative_signals(all_bags(units))
    if relative:
        weaknesses.append(f"scale unknown on {', '.join(relative)}: every torque figure is in relative units "
                          f"(distances, ratios and relative sizes are not affected)")
    force_unit = terms.units["force"] + (" (relative)" if relative else "")
    return Baseline(rig_terms=rig_terms, model=model, params_path=str(params_path),
                    units={k: list(v) for k, v in units.items()},
                    parameters={n: float(result.parameters[n]) for n in result.free},
                    std_errors={n: float(v) for n, v in result.std_errors.items()}, not_identified=flagged,
                    distances=loo, own=own, threshold=float(threshold), threshold_rule=rule, weaknesses=weaknesses,
                    relative_signals=relative, force_unit=force_unit, signal=terms.units["friction_signal"],
                    position_unit=terms.units["position"])
