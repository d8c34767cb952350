"""Friction identification: the runs loop, the result, and the entry point `identify_friction`.

The independent runs are a plain map over seeds (`mapper`, default the builtin map) of the top-level,
picklable `run_fit(RunTask)`, so they can go to a process pool or Dask unchanged.
"""
from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ..model import friction as fr
from ..numerics import single_threaded_blas
from .data import IdentificationData
from .optimizers import MelpsoSettings, differential_evolution, least_squares_polish, melpso
from .problem import MODEL_PARAMETERS, FitProblem, build_problem
from .rig_terms import RigTerms, load_rig_terms
from .uncertainty import estimate_uncertainty

METHODS = ("auto", "ls", "melpso", "de")
SEARCH_METHODS = ("melpso", "de")
DEFAULT_RIG_TERMS = "shell_cylinder"


def resolve_method(method: str, model: str, terms: RigTerms) -> str:
    """`auto`: inverse-dynamics least squares where the model is linear in its free parameters, else MELPSO.
    `ls` on a nonlinear model is a UserError naming why."""
    from ..errors import UserError
    from .least_squares import is_linear, nonlinear_reason

    if method not in METHODS:
        raise UserError(f"--method {method}: use one of {', '.join(METHODS)}")
    linear = is_linear(model, list(terms.fixed))
    if method == "auto":
        return "ls" if linear else "melpso"
    if method == "ls" and not linear:
        raise UserError(f"--method ls: {nonlinear_reason(model)}; use --method melpso or de")
    return method


def differentiator_for(method: str) -> str:
    """The conditioning a method's data need: central differences for least squares, the TD otherwise."""
    return "central" if method == "ls" else "td"


@dataclass
class RunTask:
    problem: FitProblem
    method: str
    seed: int
    particles: int
    iterations: int
    polish: bool


@dataclass
class RunResult:
    seed: int
    method: str
    u: list[float]
    parameters: dict[str, float]       # the free ones
    fitness: float                     # fitness of the global optimiser (before the polish)
    mean_abs_error_N: float
    rmse_N: float
    convergence: list[float]
    evaluations: int
    wall_time_s: float
    polish: str = ""


def run_fit(task: RunTask) -> RunResult:
    """One independent optimisation run (global search, then the optional local polish)."""
    start = time.perf_counter()
    problem = task.problem
    if task.method == "melpso":
        res = melpso(problem.evaluate, problem.dim, task.seed,
                     MelpsoSettings(particles=task.particles, iterations=task.iterations))
    elif task.method == "de":
        res = differential_evolution(problem.evaluate, problem.dim, task.seed, task.particles, task.iterations)
    else:
        raise ValueError(f"unknown method {task.method!r}")
    u, evaluations, polish_message = res.x, res.evaluations, ""
    if task.polish:
        mae, _ = problem.errors(u[None, :])
        pol = least_squares_polish(problem.residuals, problem.evaluate, u, res.fun, robust_scale=mae)
        u, evaluations, polish_message = pol.x, evaluations + pol.evaluations, pol.message
    mae, rmse = problem.errors(u[None, :])
    values = problem.to_physical(u[None, :])
    return RunResult(task.seed, task.method, [float(x) for x in u],
                     {k: float(v[0]) for k, v in values.items()}, float(res.fun), mae, rmse,
                     [float(c) for c in res.convergence], int(evaluations), time.perf_counter() - start,
                     polish_message)


def fit_runs(problem: FitProblem, method: str, seeds: Iterable[int], particles: int, iterations: int,
             polish: bool = True, mapper: Callable = map) -> list[RunResult]:
    tasks = [RunTask(problem, method, int(s), particles, iterations, polish) for s in seeds]
    return list(mapper(run_fit, tasks))


@dataclass
class IdentificationResult:
    model: str
    method: str
    film_form: str
    zeta_reading: str
    free: list[str]
    parameters: dict[str, float]           # all 13 friction parameters + moving_mass + offset (best run)
    std_errors: dict[str, float]           # of the free parameters
    unidentifiable: list[str]
    identifiability: dict[str, str]        # reason per unidentifiable parameter
    at_bounds: list[str]
    mean_abs_error_N: float
    rmse_N: float
    noise_floor_N: float | None
    evaluations: int
    wall_time_s: float
    parameter_statistics: dict[str, dict[str, float]]   # over runs: mean, std, min, max
    runs: list[RunResult]
    data: dict[str, float]
    notes: list[str] = field(default_factory=list)
    validation: dict[str, float] | None = None
    noise: dict | None = None                  # identify/noise.py: the RMSE's noise floors (conditioned, raw)

    @property
    def best_run(self) -> RunResult:
        return min(self.runs, key=lambda r: r.mean_abs_error_N)

    def to_json(self) -> dict:
        out = asdict(self)
        out["convergence"] = [r.convergence for r in self.runs]
        for run in out["runs"]:
            run.pop("convergence")
            run.pop("u")
        return out


def _statistics(runs: list[RunResult]) -> dict[str, dict[str, float]]:
    names = list(runs[0].parameters)
    stats = {}
    for n in names:
        vals = np.array([r.parameters[n] for r in runs])
        stats[n] = {"mean": float(vals.mean()), "std": float(vals.std(ddof=1)) if vals.size > 1 else 0.0,
                    "min": float(vals.min()), "max": float(vals.max()),
                    "relative_spread": float(vals.std(ddof=1) / abs(vals.mean()))
                    if vals.size > 1 and vals.mean() != 0 else 0.0}
    return stats


def data_velocity_noise(data: IdentificationData, terms: RigTerms) -> float:
    """The velocity noise of conditioned data (identify/data.py velocity_noise, the data's own cutoff)."""
    from .data import velocity_noise

    c = terms.conditioning
    cutoff = (terms.least_squares.cutoff or c.cutoff) if data.differentiator == "central" else c.cutoff
    return velocity_noise(data.v, 1.0 / data.dt, cutoff)


def resolve_offsets(data: IdentificationData, terms: RigTerms, params, offsets: str | None) -> tuple[str, str]:
    """shared or per_session for these (pooled) data, and why (auto: least_squares.choose_offsets)."""
    from ..errors import UserError
    from .least_squares import choose_offsets
    from .rig_terms import OFFSET_MODES

    mode = offsets or terms.offsets
    if mode not in OFFSET_MODES:
        raise UserError(f"--offsets {mode}: use one of {', '.join(OFFSET_MODES)}")
    if len(data.sessions) < 2:
        return "shared", ""
    if mode != "auto":
        return mode, f"offsets: {mode} (as asked)"
    chosen, why = choose_offsets(data, terms, params, data_velocity_noise(data, terms))
    return chosen, f"offsets: {chosen} ({why})" if why else ""


@single_threaded_blas()      # the same numbers in every process, loaded or not (numerics.py)
def identify_data(data: IdentificationData, terms: RigTerms, params, model: str, method: str = "melpso",
                  runs: int = 1, seed: int = 0, particles: int = 50, iterations: int = 300, polish: bool = True,
                  mapper: Callable = map, film_form: str | None = None, zeta_reading: str | None = None,
                  noise_floor_N: float | None = None, offsets: str | None = None,
                  balance_values: dict[str, float] | None = None) -> tuple[IdentificationResult, FitProblem]:
    """Fit `model` to conditioned data (one session or several pooled, identify/data.py pool); `runs`
    independent runs with seeds seed, seed+1, ... (`ls`: one deterministic solve; `auto`: see resolve_method).
    Data for `ls` should be conditioned with the "central" differentiator (differentiator_for). `offsets`:
    shared, per_session or auto (default: the rig terms'); `balance_values`: known / starting values of the
    force-balance terms replacing the rig terms' (an identified parameter file's)."""
    method = resolve_method(method, model, terms)
    start = time.perf_counter()
    offsets, offsets_note = resolve_offsets(data, terms, params, offsets)
    problem = build_problem(data, terms, params, model, film_form, zeta_reading, offsets, balance_values)
    if offsets_note:
        problem.notes.insert(0, offsets_note)
    if method == "ls":
        results = [_linear_run(problem, data, terms)]
        if data.differentiator != "central":
            problem.notes.append("least squares on tracking-differentiator data (the reference method conditions "
                                 "with the rig terms' least_squares Butterworth and central differences)")
    else:
        results = fit_runs(problem, method, range(seed, seed + runs), particles, iterations, polish, mapper)
    best = min(results, key=lambda r: r.mean_abs_error_N)
    u_best = np.array(best.u)
    unc = estimate_uncertainty(problem, u_best) if method != "ls" else _linear_uncertainty(problem, u_best)
    form = fr.FILM_FORMS[int(problem.base_fp[fr.FILM_FORM])]
    reading = fr.ZETA_READINGS[int(problem.base_fp[fr.ZETA_READING])]
    duration = float(data.t[-1] - data.t[0])
    result = IdentificationResult(
        model=model, method=method, film_form=form, zeta_reading=reading, free=problem.names,
        parameters=problem.parameters(u_best), std_errors=unc.std_errors,
        unidentifiable=sorted(unc.unidentifiable), identifiability=unc.unidentifiable, at_bounds=unc.at_bounds,
        mean_abs_error_N=best.mean_abs_error_N, rmse_N=best.rmse_N, noise_floor_N=noise_floor_N,
        evaluations=int(sum(r.evaluations for r in results)), wall_time_s=time.perf_counter() - start,
        parameter_statistics=_statistics(results), runs=results,
        data={"duration_s": duration, "rate_hz": 1.0 / data.dt, "samples": int(data.t.size),
              "matching_points": data.n_match, "max_speed_m_s": float(np.max(np.abs(data.v))),
              "effective_samples": unc.effective_samples, "differentiator": data.differentiator,
              "sessions": data.sessions, "offsets": offsets, "motion": terms.motion,
              "pressure_sum_Pa": float(np.mean((data.p_A + data.p_B)[data.match]))
              if terms.uses_rodless_pressure or terms.uses_rod_pressure else None},
        notes=list(data.notes) + list(problem.notes))
    compare_fit(result, problem, data, terms, params)
    return result, problem


def compare_fit(result: IdentificationResult, problem: FitProblem, data: IdentificationData, terms: RigTerms,
                params) -> None:
    """The fit's reported error on its compared points (identify/compared.py): result.rmse_N, and in
    result.data the compared speed (min_speed, speed_reason), the points, the mean |error| there."""
    from .compared import compared_mask, compared_speed, rms

    from types import SimpleNamespace

    # the identified law's low-speed shape (steep_speed reads only these; no parameter-file check needed)
    f = params.friction
    identified = SimpleNamespace(friction=SimpleNamespace(
        model=result.model, zeta_reading=result.zeta_reading,
        dwell_velocity=result.parameters.get("dwell_velocity", f.dwell_velocity),
        v_str=result.parameters.get("v_str", f.v_str), zeta=result.parameters.get("zeta", f.zeta)))
    noise = data_velocity_noise(data, terms)
    min_speed, why = compared_speed(identified, terms, [data], noise, model_range=True)
    u = np.array(result.best_run.u)
    r = problem.measured(u) - problem.model_force(u)
    mask = compared_mask(data, min_speed)
    result.rmse_N = rms(r[mask])
    result.data.update(min_speed=min_speed, speed_reason=why, compared_points=int(np.count_nonzero(mask)),
                       compared_mean_abs_error_N=float(np.mean(np.abs(r[mask]))) if mask.any() else float("nan"),
                       velocity_noise=noise)


def _linear_run(problem: FitProblem, data: IdentificationData, terms: RigTerms) -> RunResult:
    """The least-squares solve as the one run of the result (seed 0, no convergence history)."""
    from .least_squares import fit_linear

    fit = fit_linear(problem, data_velocity_noise(data, terms))
    problem.linear_fit = fit
    problem.notes.extend(fit.notes)
    u = problem.to_unit(fit.values)
    mae, rmse = problem.errors(u[None, :])
    return RunResult(0, "ls", [float(x) for x in u], dict(fit.values), mae, mae, rmse, [mae], 1, fit.wall_time_s)


def _linear_uncertainty(problem: FitProblem, u: np.ndarray):
    """The exact covariance of the least squares, judged like the nonlinear fits' (uncertainty.judge)."""
    from .uncertainty import Uncertainty, judge

    fit = problem.linear_fit
    names = problem.names
    theta = np.array([fit.values[n] for n in names])
    sigma = np.array([fit.std_errors[n] for n in names])
    corr = np.array([[fit.correlation[n][m] for m in names] for n in names])
    rel, unidentifiable = judge(problem, u, theta, sigma, corr, fit.at_bounds)
    return Uncertainty(dict(fit.std_errors), rel, fit.correlation, unidentifiable, sorted(fit.at_bounds),
                       fit.effective_samples)


def identify_friction(bag, rig_terms: str | Path | None = None, model: str | None = None,
                      method: str = "auto", runs: int = 1, seed: int = 0, params=None, particles: int = 50,
                      iterations: int = 300, polish: bool = True, mapper: Callable = map,
                      validation_bag: str | Path | None = None) -> IdentificationResult:
    """Identify cylinder friction from a rig bag, or several pooled (api.md item 6); with the noise floors of
    its errors."""
    from ..params import load_params

    terms = load_rig_terms(rig_terms or DEFAULT_RIG_TERMS)
    params = params if params is not None else load_params()
    model = model or terms.default_model
    method = resolve_method(method, model, terms)
    from .data import read_sessions

    data, raw, labels = read_sessions([bag] if isinstance(bag, (str, Path)) else list(bag), terms,
                                      differentiator_for(method))
    result, problem = identify_data(data, terms, params, model, method, runs, seed, particles, iterations,
                                    polish, mapper)
    attach_noise(result, problem, raw, labels, terms, data)
    if validation_bag is not None:
        result.validation = evaluate_on(validation_bag, terms, problem, result, params)
    return result


def evaluate_on(bag: str | Path, terms: RigTerms, problem: FitProblem, result: IdentificationResult,
                params=None, with_noise: bool = True) -> dict:
    """Errors of the identified parameters on another record (a profile not used for the fit), conditioned
    as the fitted record was, with their noise floors (identify/noise.py). Per-session offsets of a pooled fit
    become their mean there (the record's own zero is not known)."""
    from ..params import load_params
    from .data import read_sessions

    params = params if params is not None else load_params()
    differentiator = differentiator_for(result.method)
    # on the fit's grid rate (refine conditions its held-out sessions alike)
    data, raw, labels = read_sessions([bag], terms, differentiator, result.data["rate_hz"])
    from .compared import compared_mask, rms

    vproblem, u = validation_problem(data, terms, params, result)
    # on the compared points of the fit's speed window (refine compares its held-out sessions alike)
    mask = compared_mask(data, result.data["min_speed"])
    r = (vproblem.measured(u) - vproblem.model_force(u))[mask]
    out = {"bag": str(bag), "mean_abs_error_N": float(np.mean(np.abs(r))) if r.size else float("nan"),
           "rmse_N": rms(r), "matching_points": data.n_match, "compared_points": int(r.size),
           "min_speed": result.data["min_speed"]}
    if with_noise:
        from .noise import identification_noise

        out["noise"] = identification_noise(raw, labels, terms, vproblem, u, differentiator, 1.0 / data.dt, [mask])
    return out


def validation_problem(data: IdentificationData, terms: RigTerms, params, result: IdentificationResult):
    """(problem, u) of the identified friction and force balance on other data: the friction parameters at
    their identified values, every force-balance term held at its identified value."""
    import dataclasses

    from .rig_terms import BALANCE_TERMS, FreeValue

    values = single_session_balance(result.parameters)
    held = dataclasses.replace(terms, **{n: FreeValue(values.get(n, terms.balance_term(n).value))
                                         for n in BALANCE_TERMS})
    problem = build_problem(data, held, params, result.model, result.film_form, result.zeta_reading,
                            balance_values=values)
    return problem, problem.to_unit(result.parameters)


def attach_noise(result: IdentificationResult, problem: FitProblem, raw: list, labels: list[str], terms: RigTerms,
                 data: IdentificationData) -> None:
    """result.noise: the fit's noise floors (identify/noise.py)."""
    from .noise import identification_noise

    from .compared import compared_mask

    u = np.array(result.best_run.u)
    index = data.session_index()
    mask = compared_mask(data, result.data["min_speed"])
    masks = [mask[index == i] for i in range(len(labels))]
    result.noise = identification_noise(raw, labels, terms, problem, u, data.differentiator, 1.0 / data.dt, masks)


def single_session_balance(parameters: dict[str, float]) -> dict[str, float]:
    """Force-balance values for another session: per-session offsets become their mean (the other session's
    own zero is not known)."""
    from .rig_terms import OFFSET

    out = {k: v for k, v in parameters.items() if not k.startswith(OFFSET + "@")}
    own = [v for k, v in parameters.items() if k.startswith(OFFSET + "@")]
    if own:
        out[OFFSET] = float(np.mean(own))
    return out


def identified_params(params, result: IdentificationResult, rig_terms: str | Path | None = None):
    """The rig parameters with the identified friction section (model, readings and the 13 values) and the
    force_balance section: the rig terms, the force-balance terms and the per-session offsets identified."""
    from ..params import replace_params
    from .rig_terms import BALANCE_TERMS, OFFSET, rig_terms_label

    overrides = {f"friction.{n}": result.parameters[n] for n in fr.FRICTION_PARAMETER_NAMES}
    overrides.update({"friction.model": result.model, "friction.film_form": result.film_form,
                      "friction.zeta_reading": result.zeta_reading})
    if result.data.get("pressure_sum_Pa") is not None:
        # the friction holds at the records' pressures: the pressure factor and effect refer to them
        overrides["friction.reference_pressure_sum"] = result.data["pressure_sum_Pa"]
    values = single_session_balance(result.parameters)
    own = {k.split("@", 1)[1]: float(v) for k, v in result.parameters.items() if k.startswith(OFFSET + "@")}
    overrides["force_balance"] = {
        "rig_terms": rig_terms_label(rig_terms or DEFAULT_RIG_TERMS),
        "values": {k: float(values[k]) for k in BALANCE_TERMS if k in values},
        "session_offsets": own, "sessions": list(result.data.get("sessions", [])),
        "differentiator": str(result.data.get("differentiator", "")),
        "min_speed": float(result.data.get("min_speed", 0.0))}
    return replace_params(params, overrides)


__all__ = ["identify_friction", "identify_data", "IdentificationResult", "RunResult", "RunTask", "run_fit",
           "fit_runs", "identified_params", "evaluate_on", "MODEL_PARAMETERS", "METHODS", "resolve_method",
           "differentiator_for"]


def describe_scope(result, terms, bags) -> tuple[str, str]:
    """What the balance determines and cannot, with unknown scales; added to the result's notes."""
    from ..io.importer import relative_signals
    from .rig_terms import balance_scope

    determines, cannot = balance_scope(terms)
    relative = relative_signals(bags)
    result.notes.append(f"these rig terms determine {determines}; they cannot determine {cannot}")
    if relative:
        result.notes.append(f"scale unknown on {', '.join(relative)} (the import map's factor is a guess): every "
                            f"force and torque figure here is in relative units")
    result.data["relative_signals"] = relative
    result.data["determines"], result.data["cannot_determine"] = determines, cannot
    return determines, cannot
