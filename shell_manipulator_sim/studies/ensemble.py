"""Ensembles of a chaotic simulation: N runs perturbed at the level of the integration tolerance.

The contact dynamics of the clearance joints are chaotic: two runs that differ in the last bit (another CPU,
other compiler flags, another step sequence) follow the same motion within the tolerances for a while, then
their impacts happen at other instants with other speeds. Figures read off one trajectory (an impact peak, an
axial peak at 0.5 mm, a step count) then move by tens of per cent between machines, while averages over the
run (contact fractions, mean loads, tip errors) do not. An ensemble tells the two apart: member 0 is the
nominal run (unperturbed, the single run of the commands without --ensemble), members 1..N-1 start from an
initial state perturbed by `state` times the per-state integration tolerance (atol_i + rtol |y_i|) and with
the first step size scaled by a factor in [1 - step, 1 + step] (so the step controller takes another sequence
of steps from the start). Each figure is reported as the median and the 5-95 % range over the members.

    tasks = ensemble_tasks(run_case, cases, members=8)        # every (case, member): one flat list
    results = group(map_function(run_task, tasks), members)   # results[i][m]: case i, member m
    spreads = summarize([figures(r) for r in results[i]])     # "a.b" -> Spread (member 0 the nominal)

or in one call, `run_ensemble(run_case, cases, members, map_function=...)`. `run_case(case, perturbation)` is
any module-level (picklable) function that accepts a `Perturbation` (None or member 0: the nominal run); the
map is any map-like callable: the builtin `map`, `parallel.case_mapper`'s serial or Dask map. Pure: no ROS,
no I/O, no work at import time.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..model.perturbation import STATE_SCALE, STEP_SCALE, Perturbation, perturbations  # noqa: F401 (re-exported)

DEFAULT_MEMBERS = 8
LOW_PERCENT, HIGH_PERCENT = 5.0, 95.0


@dataclass(frozen=True)
class EnsembleTask:
    """One (case, member) of an ensemble: `function(case, perturbation)` (module level: picklable)."""

    function: Callable[[Any, Perturbation], Any]
    case: Any
    perturbation: Perturbation


def run_task(task: EnsembleTask) -> Any:
    return task.function(task.case, task.perturbation)


def ensemble_tasks(function: Callable[[Any, Perturbation], Any], cases: Iterable, members: int = DEFAULT_MEMBERS,
                   seed: int = 0) -> list[EnsembleTask]:
    """Case-major: the members of case 0, then those of case 1, ... (what `group` expects)."""
    members_ = perturbations(members, seed)
    return [EnsembleTask(function, case, p) for case in cases for p in members_]


def group(results: Iterable, members: int) -> list[list]:
    """The flat, case-major results of `ensemble_tasks` as results[case][member]."""
    flat = list(results)
    if len(flat) % members:
        raise ValueError(f"{len(flat)} results are not a whole number of {members}-member ensembles")
    return [flat[i:i + members] for i in range(0, len(flat), members)]


def run_ensemble(function: Callable[[Any, Perturbation], Any], cases: Iterable, members: int = DEFAULT_MEMBERS, *,
                 seed: int = 0, map_function: Callable[[Callable, Iterable], Iterable] = map) -> list[list]:
    """results[i][m]: case i, member m (member 0 the nominal run); all tasks go through one map."""
    tasks = ensemble_tasks(function, list(cases), members, seed)
    return group(map_function(run_task, tasks), members)


@dataclass(frozen=True)
class Spread:
    """A figure over the members of an ensemble: median, the 5-95 % range, extremes, the nominal run's value.

    `members` counts the members with a finite value, `missing` those without one (None or not finite:
    e.g. a joint that is not in contact at the end has no permanent-contact time)."""

    median: float
    low: float
    high: float
    min: float
    max: float
    nominal: float | None
    members: int
    missing: int = 0

    def contains(self, value: float) -> bool:
        """Is `value` inside the 5-95 % range?"""
        return bool(self.members) and self.low <= value <= self.high

    @property
    def relative_range(self) -> float:
        """(95 % - 5 %) / |median|: the chaotic spread of the figure (inf for a median of 0)."""
        if not self.members:
            return math.nan
        width = self.high - self.low
        return width / abs(self.median) if self.median != 0 else (0.0 if width == 0 else math.inf)

    def to_json(self) -> dict:
        return {"median": self.median, "p05": self.low, "p95": self.high, "min": self.min, "max": self.max,
                "nominal": self.nominal, "members": self.members, "missing": self.missing}


def _finite(value: Any) -> float | None:
    if value is None or isinstance(value, bool):
        return None if value is None else float(value)
    try:
        v = float(value)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def spread(values: Sequence[Any], nominal: Any = None) -> Spread:
    """The Spread of `values` (None and non-finite entries are counted as missing)."""
    finite = [v for v in (_finite(x) for x in values) if v is not None]
    missing = len(values) - len(finite)
    nom = _finite(nominal)
    if not finite:
        return Spread(math.nan, math.nan, math.nan, math.nan, math.nan, nom, 0, missing)
    a = np.asarray(finite)
    low, median, high = np.percentile(a, [LOW_PERCENT, 50.0, HIGH_PERCENT])
    return Spread(float(median), float(low), float(high), float(a.min()), float(a.max()), nom, int(a.size), missing)


def flatten(figures: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested dicts of numbers as {"a.b": value}; strings and lists are left out (not figures)."""
    out: dict[str, Any] = {}
    for key, value in figures.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten(value, f"{name}."))
        elif value is None or isinstance(value, (int, float, np.integer, np.floating)):
            out[name] = value
    return out


def summarize(member_figures: Sequence[Mapping[str, Any]]) -> dict[str, Spread]:
    """Per figure (flattened keys of the members' figures) its Spread; member 0's value is the nominal."""
    flat = [flatten(f) for f in member_figures]
    if not flat:
        return {}
    keys = list(flat[0])
    for f in flat[1:]:
        keys += [k for k in f if k not in keys]
    return {k: spread([f.get(k) for f in flat], flat[0].get(k)) for k in keys}


def spreads_json(spreads: Mapping[str, Spread]) -> dict[str, dict]:
    return {k: s.to_json() for k, s in spreads.items()}
