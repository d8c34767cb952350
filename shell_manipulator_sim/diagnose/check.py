"""A unit against the baseline: like it, or how it differs, how much, and how sure.

A unit is *like the baseline* when both its structure and its parameters are within the healthy units' spread
(baseline.py): its distance from its own model within the structure threshold, and each of its own identified
values within PARAMETER_Z healthy spreads. Nothing is fitted beyond the unit's own identification then, so a
weakly identified baseline cannot hand it an effect. Otherwise refine's open-world loop (refine/search.py: the
catalogue, the model's parameters, the structure switches, the residual model) runs on the unit's sessions
from the baseline's parameter file and names the effect it selects, with the candidates the data cannot
separate from it (their declared equivalents):

* a structure beyond the healthy spread: refine calibrates the baseline's friction and balance to the unit
  first (its level is not the question) and searches what remains (a ripple, a friction along the stroke);
* parameters beyond the spread only: refine starts from the baseline's values as they are (the difference is
  the question) and names what changed.

How sure: `ratio` (how far beyond the spread: the larger of the structure ratio and the largest |z| over
PARAMETER_Z) of at least SURE_RATIO, and the effect explaining it (the distance with the effect back within
the structure threshold, or SPREAD_MARGIN x the unit's own-model distance): `high` both, `medium` one, `low`
neither. An effect that changes a parameter the baseline did not identify is not a finding: the report says the
baseline's weakness instead (baseline_guard).

Without a measured torque the balance cannot tell the displacement from the friction and inertia it moves
(identify/rig_terms.py balance_scope): an equal change of both displacements is declared equivalent to the
friction and inertia level (`friction_level`).
"""
from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

LIKE, DIFFERS, BASELINE_WEAK = "like the baseline", "differs", "baseline too weak to say"
SURE_RATIO = 1.5
FRICTION_LEVEL = "friction_level"
AREAS = ("rig_terms.area_rodless", "rig_terms.area_rod")


@dataclass(frozen=True)
class UnitTask:
    """One unit's check (picklable: mapped over Dask workers)."""

    name: str
    bags: tuple[str, ...]
    params_path: str
    rig_terms: str
    model: str
    threshold: float
    not_identified: tuple[str, ...]
    baseline_parameters: tuple[tuple[str, float], ...]
    position_unit: str = "m"
    parameter_mean: tuple[tuple[str, float], ...] = ()
    parameter_spread: tuple[tuple[str, float], ...] = ()
    parameter_z: float = 5.0


def _effect_size(effect: dict, baseline: dict[str, float], position_unit: str = "m") -> str:
    """A scale-free reading of an effect's size (relative to the baseline where it has a value)."""
    name, params = effect["name"], effect["params"]
    f_c = baseline.get("F_c")
    if name == "gear_mesh_ripple":
        amplitude = math.hypot(params.get("sine", 0.0), params.get("cosine", 0.0))
        phase = math.atan2(params.get("cosine", 0.0), params.get("sine", 0.0))
        share = f", {100 * amplitude / f_c:.0f} % of the baseline's Coulomb friction" if f_c else ""
        return f"ripple amplitude {amplitude:.3g}{share}, phase {phase:+.2f} rad"
    if name == "position_dependent_friction":
        return f"friction {100 * params['gradient']:+.0f} % per {position_unit} of travel"
    if name == "sensor_scale":
        return f"gain {100 * (params['scale'] - 1):+.1f} %"
    if name == "direction_asymmetric_friction":
        return f"friction {100 * (params['negative_scale'] - 1):+.0f} % in the negative direction"
    parts = []
    for key, value in params.items():
        short = key.split(".", 1)[1] if key.startswith(("friction.", "rig_terms.")) else key
        base = baseline.get(short)
        if base:
            parts.append(f"{short} {100 * (value / base - 1):+.0f} %")
        else:
            parts.append(f"{short} {value:.4g}")
    return ", ".join(parts)


def _touches(effect: dict, weak: tuple[str, ...]) -> list[str]:
    keys = [k.split(".", 1)[1] if "." in k else k for k in effect["params"]]
    return [k for k in keys if k in weak]


def displacement_level(effect: dict, terms) -> float | None:
    """Both displacements changed alike (within 10 %) on rig terms without a measured load: the factor by which
    the friction and inertia relative to the pressure torque changed (else None)."""
    params = effect["params"]
    if terms.measures_load or set(params) != set(AREAS):
        return None
    a = params[AREAS[0]] / terms.area_rodless
    b = params[AREAS[1]] / terms.area_rod
    if not (a > 0 and b > 0 and abs(a / b - 1.0) < 0.1):
        return None
    return float(2.0 / (a + b))


def check_unit(task: UnitTask) -> dict:
    """The unit's finding (a plain dict: it crosses process boundaries)."""
    from ..identify.rig_terms import load_rig_terms
    from ..params import load_params
    from ..refine.core import refine_sessions
    from ..refine.session import FIT, HOLDOUT
    from .baseline import SPREAD_MARGIN, distance, own_identification, records_residual, thin

    params = load_params(task.params_path)
    terms = load_rig_terms(task.rig_terms)
    before = distance(task.bags, params, task.rig_terms, task.model)
    with tempfile.TemporaryDirectory(prefix="diagnose_unit_") as tmp:
        values, _, own, _ = own_identification(task.bags, task.rig_terms, params, task.model, Path(tmp) / "own.yaml")
    mean, spread = dict(task.parameter_mean), dict(task.parameter_spread)
    z = {n: (values[n] - mean[n]) / spread[n] for n in values if n in mean and spread.get(n, 0.0) > 0}
    beyond = {n: v for n, v in z.items() if abs(v) > task.parameter_z}
    structure = own.rms / task.threshold if task.threshold > 0 else math.inf
    ratio = max(structure, max((abs(v) for v in z.values()), default=0.0) / task.parameter_z)
    out = {"unit": task.name, "bags": list(task.bags), "distance": before.rms, "own_distance": own.rms,
           "threshold": task.threshold, "structure_ratio": structure, "parameter_z": z, "parameters": values,
           "ratio": ratio, "verdict": LIKE, "effect": None, "equivalents": [], "sure": None, "why": "",
           "candidates": [], "distance_with_effect": None,
           "trace": {"t": before.t, "residual": before.residual, "position": before.position, "reading": []}}
    zs = ", ".join(f"{n} {v:+.1f}" for n, v in z.items())
    if structure <= 1.0 and not beyond:
        out["why"] = (f"structure within the healthy spread ({structure:.2f}x the threshold), parameters within "
                      f"{task.parameter_z:g} spreads (z: {zs})")
        return out
    calibrate = structure > 1.0
    run = refine_sessions(list(task.bags), (), params, rig_path=task.params_path, rig_terms=task.rig_terms,
                          max_effects=1, calibrate=calibrate, model=task.model, kind="friction",
                          min_speed=before.min_speed)
    result = run.result
    first = result.candidates
    out["candidates"] = [{"label": c["label"], "score": c["score"], "relative_holdout": c["relative_holdout"],
                          "passes": c["passes"], "equivalent_to": c["equivalent_to"]} for c in first[:8]]
    out["verdict"] = DIFFERS
    what = (f"structure {structure:.2f}x the threshold" if calibrate else
            "parameters beyond the healthy spread (z: " + ", ".join(f"{n} {v:+.1f}" for n, v in beyond.items()) + ")")
    if not result.selected_effects:
        best = first[0]["label"] if first else "none"
        out["why"] = (f"{what}, and no candidate passes refine's margins (best: {best}): an effect beyond the "
                      f"catalogue, or several at once")
        out["sure"] = "low"
        return out
    effect = result.selected_effects[0]
    entry = next((c for c in first if c["label"] == effect["label"]), None)
    equivalents = list(entry["equivalent_to"]) if entry else []
    sm = run.model
    records = [*run.final.evaluation.records(FIT), *run.final.evaluation.records(HOLDOUT)]
    base_records = [*run.base.evaluation.records(FIT), *run.base.evaluation.records(HOLDOUT)]
    _, r_after, _ = records_residual(sm, records)
    t_before, r_before, x_before = records_residual(sm, base_records)
    after = float(np.sqrt(np.mean(r_after * r_after)))
    keep = thin(r_before.size)
    # the residual the effect was fitted to (the baseline's, calibrated to the unit for a structure difference)
    # and what the effect predicts of it
    out["trace"] = {"t": t_before[keep].tolist(), "residual": r_before[keep].tolist(),
                    "position": x_before[keep].tolist(), "reading": (r_before - r_after)[keep].tolist(),
                    "calibrated": calibrate}
    target = task.threshold if calibrate else max(task.threshold, SPREAD_MARGIN * own.rms)
    explained = after <= target
    far = ratio >= SURE_RATIO
    out["sure"] = "high" if (far and explained) else ("medium" if (far or explained) else "low")
    baseline = dict(task.baseline_parameters)
    size = _effect_size(effect, baseline, task.position_unit)
    level = displacement_level(effect, terms)
    if level is not None:
        equivalents.append(FRICTION_LEVEL)
        size += (f" = friction and inertia x{level:.3g} against the pressure torque (the displacement itself is not "
                 f"determined without a measured torque)")
    out["effect"] = {"label": effect["label"], "title": effect.get("title", effect["label"]), "name": effect["name"],
                     "params": effect["params"], "units": effect["units"], "size": size,
                     "relative_holdout": entry["relative_holdout"] if entry else None,
                     "delta_bic": entry["delta_bic"] if entry else None, "calibrated": calibrate}
    out["equivalents"] = equivalents
    out["distance_with_effect"] = after
    left = f"{after:.4g}, explained" if explained else f"{after:.4g}, still {after / target:.2f}x the target {target:.4g}"
    out["why"] = f"{what}; with the effect the distance is {left}"
    return baseline_guard(out, task.not_identified)


def baseline_guard(finding: dict, not_identified) -> dict:
    """A finding whose effect changes a parameter the baseline did not identify is the baseline's weakness, not
    the unit's: said so (verdict BASELINE_WEAK, low), the effect kept for the record."""
    effect = finding.get("effect")
    weak = _touches(effect, tuple(not_identified)) if effect else []
    if weak:
        finding = dict(finding)
        finding["verdict"] = BASELINE_WEAK
        finding["sure"] = "low"
        finding["why"] = (f"the selected effect changes {', '.join(weak)}, which the baseline did not identify: the "
                          f"difference may be the baseline's, not the unit's ({finding['why']})")
    return finding


def check_units(units, baseline, mapper=map) -> list[dict]:
    """Every unit's finding, in order (mapper: builtin map, or parallel.case_mapper's Dask map)."""
    tasks = [UnitTask(name, tuple(str(b) for b in bags), baseline.params_path, baseline.rig_terms, baseline.model,
                      baseline.threshold, tuple(baseline.not_identified), tuple(baseline.parameters.items()),
                      baseline.position_unit, tuple(baseline.parameter_mean.items()),
                      tuple(baseline.parameter_spread.items()), baseline.parameter_z)
             for name, bags in units.items()]
    return list(mapper(check_unit, tasks))


def is_named(finding: dict, names: tuple[str, ...]) -> bool:
    """The finding names one of `names` first, or declares one of them an equivalent of its effect."""
    effect = finding.get("effect")
    if not effect:
        return False
    labels = {effect["label"], *finding.get("equivalents", [])}
    return bool(labels & set(names))


def unit_path(name: str, folder: Path) -> Path:
    return Path(folder) / f"diagnose_{name}.png"
