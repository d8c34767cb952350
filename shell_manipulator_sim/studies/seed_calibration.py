"""Calibrating the reconstructed (G-tagged) rig parameters against the seed's reported figures (issue 18).

    cal = SeedCalibration(params, members=3, cache_dir="/tmp/cache")
    sens = cal.sensitivity(map_function)            # every figure at each parameter's lower / upper bound
    result = cal.calibrate(map_function, particles=10, iterations=8)   # MELPSO (identify/optimizers.py)
    result.parameters, result.figures, result.residuals

Only parameters the model reference tags [G] (its §7, engineering guesses), each within stated plausible bounds
(`PARAMETERS`, with the reason for each bound). The figures are those of the seed's Sec. 5.2 and Fig. 21 that a
parameter can move: the six peak radial forces (c = 0.025 / 0.1 / 0.5 mm, loaded, flexible frame), the axial
peaks against the radial ones at 0.025 mm ("far less", taken as < 0.25), the right joint's permanent contact
from 0.7 s and the left joint's permanent contact after actuation. Cost: the sum of squared log ratios of the
peaks, hinge terms for the claims (`residuals`).

Chaotic figures are ensemble medians: each case runs `members` times (member 0 nominal, the others perturbed:
studies/ensemble.py's Perturbation when that module exists, else the first step size scaled, which changes the
step sequence from the start and is enough to decorrelate the impacts). All (parameter set, case, member)
tasks of a population go through one map (serial, or Dask with `parallel.case_mapper`); results are cached
per task in `cache_dir` (JSON, keyed by the parameters), so an interrupted or repeated calibration costs
nothing twice. The cylinder-friction starting set is G-tagged too but moves none of these figures measurably
(sensitivity() shows it); it is left out of the search.
"""
from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

SEED_PEAKS = {"left": (3253.0, 3650.0, 3811.0), "right": (1283.0, 1670.0, 4478.0)}   # Fig. 21 [S]
CLEARANCES = (0.025e-3, 0.1e-3, 0.5e-3)
RIGHT_PERMANENT_S = 0.7                      # Sec. 5.2 [S]
FAR_LESS = 0.25                              # axial / radial peak taken as "far less"
STEP_FACTORS = (1.0, 0.8, 1.25, 0.9, 1.12, 0.7, 1.4, 0.95)   # fallback member perturbation of the first step


@dataclass(frozen=True)
class CalParam:
    key: str                  # dotted parameter key; "a.b.0" for a component of a list
    lower: float
    upper: float
    log: bool
    reason: str

    def to_physical(self, u: float) -> float:
        u = min(max(float(u), 0.0), 1.0)
        if self.log:
            return float(math.exp(math.log(self.lower) + u * (math.log(self.upper) - math.log(self.lower))))
        return float(self.lower + u * (self.upper - self.lower))

    def to_unit(self, value: float) -> float:
        if self.log:
            return (math.log(value) - math.log(self.lower)) / (math.log(self.upper) - math.log(self.lower))
        return (value - self.lower) / (self.upper - self.lower)


PARAMETERS: tuple[CalParam, ...] = (
    CalParam("joints.axial_stiffness", 5e7, 5e9, True,
             "5e9 is the rigid flat-punch annulus (upper bound); a closing ring bending as a plate or a thrust "
             "washer is one to two decades softer"),
    CalParam("structure.section.inertia_out_of_plane", 8.63e-7, 8.63e-6, True,
             "lateral (weak-axis) bending of the frame: one 100x60x5 tube up to a welded truss of such tubes "
             "(the seed: 'rectangular tubular trusses'), 10x"),
    CalParam("joints.tilt_stiffness", 2e4, 2e6, True, "K_n L^2 / 12 of the line contact (2e5) within a decade"),
    CalParam("structure.hub_half_span", 0.30, 0.50, False, "b: hubs 0.6-1.0 m apart for a 155 mm round"),
    CalParam("structure.ramming_mass.mass", 60.0, 160.0, False, "ramming mechanism of a 155 mm loader"),
    CalParam("structure.ramming_mass.position.0", 0.45, 0.75, False, "its centre of mass along the arm"),
    CalParam("hydraulics.rod_attachment.0", 0.28, 0.42, False, "point B along beam 1 (sets the lever arm d_c)"),
    CalParam("hydraulics.support_axial_offset", 0.0, 0.01, False, "Z offset of point A: the cylinder's axial push"),
    CalParam("structure.hub_mass", 10.0, 30.0, False, "rigid hubs with their bearing housings"),
    CalParam("joints.contact_length", 0.02, 0.06, False, "L of the 50 mm bearing (sets 2c/L and the stiffness)"),
)


def apply_values(params, values: dict[str, float]):
    """params with the calibration parameters replaced (list components by index)."""
    from ..params import replace_params
    from ..typed_config import to_plain

    overrides: dict[str, Any] = {}
    plain = to_plain(params)
    for key, value in values.items():
        parts = key.split(".")
        if parts[-1].isdigit():
            base = ".".join(parts[:-1])
            current = overrides.get(base)
            if current is None:
                node = plain
                for p in parts[:-1]:
                    node = node[p]
                current = list(node)
            current[int(parts[-1])] = float(value)
            overrides[base] = current
        else:
            overrides[key] = float(value)
    return replace_params(params, overrides)


def current_values(params, parameters: Sequence[CalParam] = PARAMETERS) -> dict[str, float]:
    from ..typed_config import to_plain

    plain = to_plain(params)
    out = {}
    for p in parameters:
        node: Any = plain
        for part in p.key.split("."):
            node = node[int(part)] if part.isdigit() else node[part]
        out[p.key] = float(node)
    return out


# ---- one run -------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class RunTask:
    parameters: dict          # plain rig parameters of the case (clearance set, flexible frame)
    clearance: float
    member: int
    duration: float
    seed: int = 0
    cache_dir: str | None = None

    def key(self) -> str:
        text = json.dumps([self.parameters, self.clearance, self.member, self.duration, self.seed], sort_keys=True)
        return hashlib.sha1(text.encode()).hexdigest()


def run_task(task: RunTask) -> dict:
    """The figures of one run (module level: picklable for Dask); cached as JSON when cache_dir is set."""
    path = Path(task.cache_dir) / f"{task.key()}.json" if task.cache_dir else None
    if path is not None and path.exists():
        return json.loads(path.read_text())
    from ..errors import ConfigError
    from ..params import params_from_dict
    from ..solver.rkf45 import SimulationError
    from ..model.simulation import simulate

    try:
        params = params_from_dict(task.parameters, "seed calibration")
        kwargs = {}
        if task.member:
            perturbation = _perturbation(task.member, task.seed)
            if perturbation is not None:
                kwargs["perturbation"] = perturbation
            else:
                from ..params import replace_params
                factor = STEP_FACTORS[task.member % len(STEP_FACTORS)] * (1.0 + 0.01 * (task.member // len(STEP_FACTORS)))
                params = replace_params(params, {"solver.initial_step": params.solver.initial_step * factor})
        r = simulate(params, task.duration, **kwargs)
        st = r.stats
        out = {"ok": True, "radial": st["max_radial_force_N"], "axial": st["max_axial_force_N"],
               "right_permanent_s": st["permanent_contact_time_s"]["right"],
               "left_contact": st["contact_fraction_after_actuation"]["left"],
               "right_contact": st["contact_fraction_after_actuation"]["right"]}
    except (ConfigError, SimulationError, ValueError, RuntimeError) as exc:
        out = {"ok": False, "error": f"{exc.__class__.__name__}: {exc}"}
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(out))
        tmp.replace(path)
    return out


def _perturbation(member: int, seed: int):
    try:
        from .ensemble import Perturbation
    except ImportError:
        return None
    return Perturbation(member, seed)


# ---- figures and cost of a parameter set ---------------------------------------------------------------------

def set_figures(runs: Sequence[Sequence[dict]]) -> dict[str, float]:
    """Figures of one parameter set from its runs[clearance][member]: medians over the members."""
    out: dict[str, float] = {}
    if any(not r["ok"] for case in runs for r in case):
        return {"failed": 1.0}
    for k, label in enumerate(("0.025", "0.1", "0.5")):
        for side in ("left", "right"):
            out[f"peak_radial_N.{side}.c{label}"] = float(np.median([r["radial"][side] for r in runs[k]]))
    design = runs[0]
    for side in ("left", "right"):
        ratios = [r["axial"][side] / max(r["radial"][side], 1e-9) for r in design]
        out[f"axial_over_radial.{side}"] = float(np.median(ratios))
        out[f"axial_peak_N.{side}"] = float(np.median([r["axial"][side] for r in design]))
    times = [r["right_permanent_s"] if r["right_permanent_s"] is not None else math.inf for r in design]
    out["right_permanent_contact_s"] = float(np.median(times))
    out["right_free_flight_after_actuation"] = float(np.median([1.0 - r["right_contact"] for r in design]))
    out["left_contact_after_actuation"] = float(np.median([r["left_contact"] for r in design]))
    return out


def residuals(fig: dict[str, float], duration: float) -> dict[str, float]:
    """Weighted residuals of a parameter set's figures against the seed (cost = their sum of squares)."""
    if "failed" in fig:
        return {"failed": 10.0}
    out = {}
    for side in ("left", "right"):
        for label, seed in zip(("0.025", "0.1", "0.5"), SEED_PEAKS[side]):
            out[f"peak_radial_N.{side}.c{label}"] = math.log(fig[f"peak_radial_N.{side}.c{label}"] / seed)
        out[f"axial_over_radial.{side}"] = max(0.0, math.log(max(fig[f"axial_over_radial.{side}"], 1e-9) / FAR_LESS))
    t = fig["right_permanent_contact_s"]
    t = duration if not math.isfinite(t) else t
    out["right_permanent_contact_s"] = (t - RIGHT_PERMANENT_S) / RIGHT_PERMANENT_S
    out["left_contact_after_actuation"] = 10.0 * (1.0 - fig["left_contact_after_actuation"])
    return out


def cost(res: dict[str, float], weights: dict[str, float] | None = None) -> float:
    """Sum of squared residuals; `weights` (default 1) leave figures out (0) or stress them."""
    weights = weights or {}
    return float(sum(weights.get(k, 1.0) * v * v for k, v in res.items()))


@dataclass
class Evaluation:
    values: dict[str, float]
    figures: dict[str, float]
    residuals: dict[str, float]
    cost: float


@dataclass
class CalibrationResult:
    start: Evaluation
    best: Evaluation
    history: list[Evaluation]
    convergence: list[float]
    evaluations: int
    settings: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        def ev(e: Evaluation) -> dict:
            return {"values": e.values, "figures": e.figures, "residuals": e.residuals, "cost": e.cost}
        at_bounds = [p.key for p in PARAMETERS if p.key in self.best.values
                     and min(abs(p.to_unit(self.best.values[p.key])), abs(1 - p.to_unit(self.best.values[p.key]))) < 0.02]
        reached = {}
        for k in self.best.figures:
            values = [e.figures[k] for e in self.history if k in e.figures and math.isfinite(e.figures[k])]
            if values:
                reached[k] = {"min": min(values), "max": max(values)}
        return {"start": ev(self.start), "best": ev(self.best), "convergence": self.convergence,
                "evaluations": self.evaluations, "at_bounds": at_bounds, "settings": self.settings,
                "reached_over_all_sets": reached, "history": [ev(e) for e in self.history],
                "parameters": [{"key": p.key, "lower": p.lower, "upper": p.upper, "log": p.log, "reason": p.reason}
                               for p in PARAMETERS]}


class SeedCalibration:
    """Figures, sensitivities and a MELPSO calibration of the G-tagged parameters (see the module note)."""

    def __init__(self, params, members: int = 3, duration: float = 2.0, cache_dir: str | Path | None = None,
                 parameters: Sequence[CalParam] = PARAMETERS, seed: int = 0,
                 weights: dict[str, float] | None = None):
        from ..params import replace_params

        self.base = replace_params(params, {"effects.flexible_frame": True, "effects.shell_load": True,
                                            "joints.axial_clearance": 0.1e-3})
        self.members = int(members)
        self.duration = float(duration)
        self.cache_dir = str(cache_dir) if cache_dir is not None else None
        self.parameters = tuple(parameters)
        self.seed = seed
        self.weights = dict(weights or {})
        self.history: list[Evaluation] = []

    # tasks of many parameter sets through one map
    def _tasks(self, values: dict[str, float]) -> list[RunTask]:
        from ..params import replace_params
        from ..typed_config import to_plain

        p = apply_values(self.base, values)
        tasks = []
        for c in CLEARANCES:
            plain = to_plain(replace_params(p, {"joints.radial_clearance": c}))
            tasks += [RunTask(plain, c, m, self.duration, self.seed, self.cache_dir) for m in range(self.members)]
        return tasks

    def evaluate(self, value_sets: Sequence[dict[str, float]], map_function: Callable = map) -> list[Evaluation]:
        tasks, counts = [], []
        for values in value_sets:
            try:
                t = self._tasks(values)
            except Exception as exc:           # a parameter set the rig file's validation rejects
                t = []
                counts.append(("rejected", f"{exc.__class__.__name__}: {exc}"))
            else:
                counts.append(("ok", len(t)))
            tasks += t
        results = list(map_function(run_task, tasks)) if tasks else []
        out, i = [], 0
        for values, (status, n) in zip(value_sets, counts):
            if status == "rejected":
                fig = {"failed": 1.0, "error": n}
            else:
                chunk = results[i:i + n]
                i += n
                runs = [chunk[k * self.members:(k + 1) * self.members] for k in range(len(CLEARANCES))]
                fig = set_figures(runs)
            res = residuals(fig, self.duration)
            ev = Evaluation(dict(values), fig, res, cost(res, self.weights))
            self.history.append(ev)
            out.append(ev)
        return out

    def start_values(self) -> dict[str, float]:
        return current_values(self.base, self.parameters)

    def sensitivity(self, map_function: Callable = map, extra: Sequence[tuple[str, dict]] = ()) -> dict:
        """Every figure at the start set and with each parameter at its lower and upper bound (the others at
        the start), plus `extra` named override sets (e.g. the friction starting set's form A)."""
        start = self.start_values()
        sets, labels = [start], [("start", None)]
        for p in self.parameters:
            for bound in ("lower", "upper"):
                v = dict(start)
                v[p.key] = getattr(p, bound)
                sets.append(v)
                labels.append((p.key, bound))
        evaluations = self.evaluate(sets, map_function)
        out = {"start": {"values": start, "figures": evaluations[0].figures, "cost": evaluations[0].cost},
               "parameters": {}}
        for (key, bound), ev in zip(labels[1:], evaluations[1:]):
            out["parameters"].setdefault(key, {})[bound] = {"value": ev.values[key], "figures": ev.figures,
                                                            "cost": ev.cost}
        for name, overrides in extra:
            from ..params import replace_params
            saved = self.base
            self.base = replace_params(self.base, overrides)
            try:
                ev = self.evaluate([start], map_function)[0]
            finally:
                self.base = saved
            out.setdefault("extra", {})[name] = {"overrides": overrides, "figures": ev.figures, "cost": ev.cost}
        return out

    def calibrate(self, map_function: Callable = map, particles: int = 10, iterations: int = 8,
                  seed: int = 0, x0: dict[str, float] | None = None) -> CalibrationResult:
        from ..identify.optimizers import MelpsoSettings, melpso

        start_values = self.start_values()
        start = self.evaluate([start_values], map_function)[0]

        def objective(U: np.ndarray) -> np.ndarray:
            sets = [{p.key: p.to_physical(u) for p, u in zip(self.parameters, row)} for row in np.atleast_2d(U)]
            return np.array([ev.cost for ev in self.evaluate(sets, map_function)])

        first = x0 or start_values
        u0 = np.array([p.to_unit(first[p.key]) for p in self.parameters])
        settings = MelpsoSettings(particles=particles, iterations=iterations, stagnation=max(3, iterations // 3))
        res = melpso(objective, len(self.parameters), seed, settings, x0=u0)
        best = min(self.history, key=lambda e: e.cost)
        return CalibrationResult(start, best, list(self.history), [float(c) for c in res.convergence],
                                 len(self.history), {"members": self.members, "duration_s": self.duration,
                                                     "particles": particles, "iterations": iterations,
                                                     "seed": seed, "optimizer": "melpso",
                                                     "weights": self.weights})


def calibrated_params_yaml(params, result: CalibrationResult, command: str = "") -> str:
    """The rig parameter file of the calibrated set: `params` with the calibrated values (and the flexible
    frame, the seed's) and a header saying where every number came from."""
    from ..params import params_to_yaml, replace_params

    p = replace_params(apply_values(params, result.best.values), {"effects.flexible_frame": True})
    lines = ["# Rig parameters calibrated against the seed's reported figures (issues 18, 26), flexible frame on.",
             "# config/rig.yaml holds the shipped calibration (its calibrated lines are tagged so; the reconstruction",
             "# is config/rig_reconstruction.yaml); `study seed --params <this>` shows this set's figures.",
             f"# Made by `{command or 'shell-manipulator study seed --calibrate DIR'}`",
             f"# ({result.settings}), {result.evaluations} parameter sets.",
             "# Calibrated (G-tagged, model-reference §7), start -> calibrated [bounds]:"]
    for cp in PARAMETERS:
        if cp.key in result.best.values:
            lines.append(f"#   {cp.key}: {result.start.values[cp.key]:.4g} -> {result.best.values[cp.key]:.4g} "
                         f"[{cp.lower:g}, {cp.upper:g}]")
    lines.append(f"# cost {result.start.cost:.3g} -> {result.best.cost:.3g}; figures (start -> calibrated; medians of "
                 f"{result.settings.get('members', '?')} runs):")
    for k, v in result.best.figures.items():
        s = result.start.figures.get(k)
        lines.append(f"#   {k}: {s:.4g} -> {v:.4g}" if isinstance(s, float) else f"#   {k}: {v}")
    return "\n".join(lines) + "\n" + params_to_yaml(p)
