"""A unit against the baseline: like it, or how it differs, how much, and how sure.

A unit whose distance from the baseline model (baseline.distance) is within the healthy units' threshold is
*like the baseline*: nothing is fitted, so a weakly identified baseline cannot hand it an effect. Beyond it,
refine's open-world loop (refine/search.py: the catalogue, the model's parameters, the structure switches, the
residual model) runs on the unit's sessions with the baseline's parameters held (no recalibration: what the
baseline got right stays) and names the effect it selects, with the candidates the data cannot separate from
it (their declared equivalents). How sure:

* `ratio`: the distance over the threshold (how far beyond the healthy spread);
* `explained`: the unit's distance with the effect, against the threshold (the effect brings the unit back
  within the healthy spread, or it leaves part of the difference);
* the effect's own margins in refine (BIC gain, held-out gain).

`high` when the unit is at least SURE_RATIO x beyond the threshold and the effect explains it; `medium` when
only one of the two holds; `low` otherwise. An effect that changes a parameter the baseline did not identify
is not a finding: the report says the baseline's weakness instead.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

LIKE, DIFFERS, BASELINE_WEAK = "like the baseline", "differs", "baseline too weak to say"
SURE_RATIO = 1.5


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


def check_unit(task: UnitTask) -> dict:
    """The unit's finding (a plain dict: it crosses process boundaries)."""
    from ..params import load_params
    from ..refine.core import refine_sessions
    from ..refine.session import FIT, HOLDOUT
    from .baseline import distance, records_residual, thin

    params = load_params(task.params_path)
    before = distance(task.bags, params, task.rig_terms, task.model)
    ratio = before.rms / task.threshold if task.threshold > 0 else math.inf
    out = {"unit": task.name, "bags": list(task.bags), "distance": before.rms, "threshold": task.threshold,
           "ratio": ratio, "verdict": LIKE, "effect": None, "equivalents": [], "sure": None, "why": "",
           "candidates": [], "distance_with_effect": None,
           "trace": {"t": before.t, "residual": before.residual, "position": before.position, "reading": []}}
    if before.rms <= task.threshold:
        out["why"] = f"distance {before.rms:.4g} within the healthy spread ({ratio:.2f}x the threshold)"
        return out
    run = refine_sessions(list(task.bags), (), params, rig_path=task.params_path, rig_terms=task.rig_terms,
                          max_effects=1, calibrate=False, model=task.model, kind="friction")
    result = run.result
    first = result.candidates
    out["candidates"] = [{"label": c["label"], "score": c["score"], "relative_holdout": c["relative_holdout"],
                          "passes": c["passes"], "equivalent_to": c["equivalent_to"]} for c in first[:8]]
    out["verdict"] = DIFFERS
    if not result.selected_effects:
        best = first[0]["label"] if first else "none"
        out["why"] = (f"{ratio:.2f}x the threshold, and no candidate passes refine's margins (best: {best}): an "
                      f"effect beyond the catalogue, or several at once")
        out["sure"] = "low"
        return out
    effect = result.selected_effects[0]
    entry = next((c for c in first if c["label"] == effect["label"]), None)
    equivalents = list(entry["equivalent_to"]) if entry else []
    sm = run.model
    records = [*run.final.evaluation.records(FIT), *run.final.evaluation.records(HOLDOUT)]
    base_records = [*run.base.evaluation.records(FIT), *run.base.evaluation.records(HOLDOUT)]
    _, r_after, _ = records_residual(sm, records)
    _, r_before, _ = records_residual(sm, base_records)
    after = float(np.sqrt(np.mean(r_after * r_after)))
    keep = thin(r_before.size)
    out["trace"]["reading"] = (r_before - r_after)[keep].tolist()      # what the effect predicts of the residual
    explained = after <= task.threshold
    far = ratio >= SURE_RATIO
    out["sure"] = "high" if (far and explained) else ("medium" if (far or explained) else "low")
    baseline = dict(task.baseline_parameters)
    out["effect"] = {"label": effect["label"], "title": effect.get("title", effect["label"]), "name": effect["name"],
                     "params": effect["params"], "units": effect["units"], "size": _effect_size(effect, baseline, task.position_unit),
                     "relative_holdout": entry["relative_holdout"] if entry else None,
                     "delta_bic": entry["delta_bic"] if entry else None}
    out["equivalents"] = equivalents
    out["distance_with_effect"] = after
    left = f"{after:.4g}, within the healthy spread" if explained else \
        f"{after:.4g}, still {after / task.threshold:.2f}x the threshold"
    out["why"] = f"{ratio:.2f}x the threshold; with the effect the distance is {left}"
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
                      baseline.position_unit)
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
