"""The healthy baseline: one model identified on the healthy units' sessions, and their own spread.

The baseline model is the friction identification (identify/fit.py) pooled over every healthy unit's sessions,
with the rig terms of the fleet. Units differ from each other in two ways, and both are read off the healthy
units themselves:

* in *structure*: what a unit's own identification (the baseline's model form, its parameters fitted to that
  unit alone) leaves unexplained. Its `distance` is the RMS of the residual of the compared signal (refine's
  friction-session record: the friction torque of the balance against the model's, over the compared speeds).
  A gear ripple or a friction that changes along the stroke stays in it, whatever the unit's friction level.
  "Like the baseline" in structure: within SPREAD_MARGIN x the largest distance of a healthy unit;
* in *parameters*: the unit's own identified values (friction, inertia, offset) against the healthy units'
  mean and spread; beyond PARAMETER_Z spreads is a difference (a seal defect raising the friction level, a
  gauge reading off). The spread is floored at the values' own standard errors and at SPREAD_FLOOR of the
  level (a few units show only part of a fleet's spread).

Everything the baseline cannot say is listed as a weakness: parameters not identified or at a bound, few
healthy units (one: no spread to read, a stand-in of ONE_UNIT_SPREAD), and signals of unknown scale (then every
torque is in relative units; the ratios, the verdicts and the effects' relative sizes do not depend on it).
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ..errors import UserError

SPREAD_MARGIN = 2.0          # structure threshold = this x the largest distance of a healthy unit from its own model
PARAMETER_Z = 5.0            # a parameter beyond this many healthy spreads from their mean differs
SPREAD_FLOOR = 0.02          # the spread of a parameter is at least this share of its level
ONE_UNIT_SPREAD = 0.1        # one healthy unit: a stand-in spread of this share of each level
PLOT_POINTS = 4000           # residual samples kept per unit for the figures
# distances over speeds >= this x refine's slowest compared speed: closer to rest, at every reversal, the
# conditioning's transients leave a few samples of tens of N m (0.1 % of them, 62 N m at the 99.9th percentile on
# an emulated unit) that would make the RMS theirs (2.8 N m instead of 0.36 N m above 4x)
SPEED_FACTOR = 4.0


@dataclass
class Distance:
    rms: float
    count: int
    signal: str
    min_speed: float = 0.0                                  # the slowest compared speed
    t: list[float] = field(default_factory=list)           # a thinned residual for the figures
    residual: list[float] = field(default_factory=list)
    position: list[float] = field(default_factory=list)


def thin(n: int) -> slice:
    return slice(None, None, max(1, int(math.ceil(n / PLOT_POINTS))))


def records_residual(model, records, min_speed: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, residual, position) of a session model's records at speeds >= min_speed, concatenated; t runs on
    across sessions."""
    signal = model.signals[0]
    t, r, x = [], [], []
    shift = 0.0
    sources = {rec.name: rec for rec in getattr(model, "records", [])}
    for rec in records:
        src = sources.get(rec.name)
        if src is None:
            keep = np.ones(rec.t.size, dtype=bool)
            x.append(np.full(rec.t.size, np.nan))
        else:
            keep = np.abs(np.interp(rec.t, src.elapsed, src.data.v)) >= min_speed
            x.append(np.interp(rec.t, src.elapsed, src.data.x)[keep])
        t.append(rec.time(signal)[keep] + shift)
        r.append(rec.residual(signal)[keep])
        shift = float(t[-1][-1]) + 1.0 if t[-1].size else shift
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
    min_speed = SPEED_FACTOR * float(getattr(sm, "min_speed", 0.0) or 0.0)
    t, r, x = records_residual(sm, records, min_speed)
    keep = thin(r.size)
    return Distance(float(np.sqrt(np.mean(r * r))), int(r.size), sm.signals[0], min_speed, t[keep].tolist(),
                    r[keep].tolist(), x[keep].tolist())


def identify_units(bags, rig_terms: str, params, model: str | None = None):
    """The friction identification pooled over the bags: (result, problem)."""
    from ..identify.data import read_sessions
    from ..identify.fit import describe_scope, differentiator_for, identify_data, resolve_method
    from ..identify.rig_terms import load_rig_terms

    terms = load_rig_terms(rig_terms)
    model = model or terms.default_model
    method = resolve_method("auto", model, terms)
    data, _, _ = read_sessions(list(bags), terms, differentiator_for(method))
    result, problem = identify_data(data, terms, params, model, method)
    describe_scope(result, terms, list(bags))
    return result, problem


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
    parameters: dict[str, float]                # the pooled identification
    std_errors: dict[str, float]
    not_identified: dict[str, str]              # parameter -> why (not identified or at a bound)
    own: dict[str, float]                       # healthy unit -> distance from its own model (structure)
    unit_parameters: dict[str, dict[str, float]]    # healthy unit -> its own identified values
    parameter_mean: dict[str, float]
    parameter_spread: dict[str, float]          # the spread used (floored)
    threshold: float                            # structure
    threshold_rule: str
    weaknesses: list[str]
    relative_signals: list[str]                 # signals of unknown scale: torques are relative
    force_unit: str
    signal: str
    position_unit: str = "m"
    parameter_z: float = PARAMETER_Z

    def to_json(self) -> dict:
        return asdict(self)


def own_identification(bags, rig_terms: str, params, model: str | None, path: Path):
    """(the unit's own identified values, its distance from its own model, the flagged parameters)."""
    result, _ = identify_units(bags, rig_terms, params, model)
    own_params = write_identified(path, params, result, rig_terms)
    flagged = dict(result.identifiability)
    for n in result.at_bounds:
        flagged.setdefault(n, "at a bound of its search range")
    values = {n: float(result.parameters[n]) for n in result.free}
    errors = {n: float(v) for n, v in result.std_errors.items()}
    return values, errors, distance(bags, own_params, rig_terms, model), flagged


def spreads(unit_values: Mapping[str, Mapping[str, float]], errors: Mapping[str, float], level: float
            ) -> tuple[dict[str, float], dict[str, float]]:
    """(mean, spread) of each parameter over the healthy units; the spread floored at the standard error and
    at SPREAD_FLOOR of the level (an offset: of the friction level `level`)."""
    names = sorted({k for v in unit_values.values() for k in v})
    mean, spread = {}, {}
    for n in names:
        x = np.array([v[n] for v in unit_values.values() if n in v])
        mean[n] = float(np.mean(x))
        scale = level if n == "offset" or n.startswith("offset@") else abs(mean[n])
        sd = float(np.std(x, ddof=1)) if x.size > 1 else ONE_UNIT_SPREAD * scale
        spread[n] = max(sd, float(errors.get(n, 0.0)), SPREAD_FLOOR * scale)
    return mean, spread


def build_baseline(units: Mapping[str, tuple[str, ...]], rig_terms: str, workdir: Path, params=None,
                   model: str | None = None, mapper=map) -> Baseline:
    """Identify the baseline on every healthy unit, read their spread and say what it cannot."""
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
    write_identified(params_path, params, result, rig_terms)
    names = list(units)
    own: dict[str, float] = {}
    unit_values: dict[str, dict[str, float]] = {}
    errors: dict[str, float] = {}
    for name in names:
        values, errs, d, _ = own_identification(units[name], rig_terms, params, model, workdir / f"own_{name}.yaml")
        own[name], unit_values[name] = d.rms, values
        for k, v in errs.items():
            errors[k] = max(errors.get(k, 0.0), v)
    level = abs(float(result.parameters.get("F_c", 0.0))) or 1.0
    mean, spread = spreads(unit_values, errors, level)
    weaknesses = []
    for n, why in sorted(flagged.items()):
        weaknesses.append(f"{n} not identified by the healthy units' sessions ({why}): a unit differing there "
                          f"is not a finding")
    threshold = SPREAD_MARGIN * max(own.values())
    worst = max(own, key=own.get)
    rule = (f"{SPREAD_MARGIN:g} x the largest distance of a healthy unit from its own model ({worst}: "
            f"{own[worst]:.4g} {terms.units['force']}); parameters within {PARAMETER_Z:g} healthy spreads")
    if len(names) == 1:
        weaknesses.append(f"one healthy unit: the unit-to-unit spread is not known, {100 * ONE_UNIT_SPREAD:.0f} % of "
                          f"each parameter stands in (give two or more healthy units)")
    elif len(names) < 3:
        weaknesses.append(f"{len(names)} healthy units: the spread rests on few units")
    relative = relative_signals(all_bags(units))
    if relative:
        weaknesses.append(f"scale unknown on {', '.join(relative)}: every torque figure is in relative units "
                          f"(distances, ratios and relative sizes are not affected)")
    force_unit = terms.units["force"] + (" (relative)" if relative else "")
    return Baseline(rig_terms=rig_terms, model=model, params_path=str(params_path),
                    units={k: list(v) for k, v in units.items()},
                    parameters={n: float(result.parameters[n]) for n in result.free},
                    std_errors={n: float(v) for n, v in result.std_errors.items()}, not_identified=flagged,
                    own=own, unit_parameters=unit_values, parameter_mean=mean, parameter_spread=spread,
                    threshold=float(threshold), threshold_rule=rule, weaknesses=weaknesses,
                    relative_signals=relative, force_unit=force_unit, signal=terms.units["friction_signal"],
                    position_unit=terms.units["position"])
