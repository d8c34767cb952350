"""refine: residual -> missing effect -> extended model -> error before and after on held-out data.

    run = refine_sessions(["bags/friction_id_a"], holdout=["bags/friction_id_b"])
    run.result.selected, run.result.error_before, run.result.holdout_error_after
    write_extended_params("refined.yaml", run)

The session kind comes from the bags' topics (session.detect_kind); every fit and held-out bag must be of
the same kind. Without held-out bags the fit bags are split in time (the first `split` of each is fitted,
the rest held out).
"""
from __future__ import annotations

import os
import tempfile
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

from ..errors import DataError, UserError
import math

import numpy as np

from .effects import Candidate, Effect
from .search import HOLDOUT_MARGIN, BIC_MARGIN, RSS_FLOOR, CandidateFit, CandidateFitter, Evaluation, Round, \
    Scorer, State, calibrate_base, evaluate, fit_all, mark_equivalents, rank
from .session import DEFAULT_SPLIT, FIT, FRICTION, HOLDOUT, LUFFING, SessionModel, SessionSignals, check_split, \
    detect_kind, source_name


@dataclass
class RefineResult:
    kind: str
    fit: list[str]
    holdout: list[str]
    holdout_source: str
    rig: str
    signals: list[str]
    candidates: list[dict]                     # first round, best first
    selected: list[str]                        # labels: NAME or NAME@SIGNAL
    selected_effects: list[dict]               # {name, signal, params}
    error_before: dict[str, dict]              # fit data, {signal: {rmse, max_abs, count}}
    error_after: dict[str, dict]
    holdout_error_before: dict[str, dict]
    holdout_error_after: dict[str, dict]
    diagnostics_before: dict
    diagnostics_after: dict
    rounds: list[dict]                         # per round: candidates (labels, score) and the selection
    criteria: dict
    calibration_before: dict[str, float] = field(default_factory=dict)
    calibration_after: dict[str, float] = field(default_factory=dict)
    settings: dict = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    evaluations: int = 0
    wall_time_s: float = 0.0
    model_out: str | None = None

    def to_json(self) -> dict:
        return asdict(self)


@dataclass
class RefineRun:
    """The result with what made it (for figures and the parameter file)."""

    result: RefineResult
    model: SessionModel
    base: State
    final: State
    rounds: list[Round]


# ---- stepwise selection with joint refits -------------------------------------------------------------------
# search.run_search adds one effect at a time and keeps the ones selected before at their values. When two
# effects act together, the first one fitted alone absorbs part of the second one's residual (a pressure gain
# fitted without the hub encoder delay leans on the delay's share of the hub error), and on a force balance a
# sensor effect on one channel stands in for the same effect on another (p_A s_A - p_B s_B: a rodless gain and
# a rod-side gain move the force alike over one swing). Then no second effect passes on top of the first. So
# each round's best candidate is also fitted jointly with every selected effect's parameters free, and with
# the last selected effect replaced by each of its alternatives: the passing candidates of its round that were
# equivalent to it or are the same extension on another channel (fitted by least squares first: the scan's
# coarse points can miss a sharp minimum). The variants are scored against the current model like any
# candidate and ranked with them.
ALTERNATIVES = 4               # alternatives kept per selected effect (the best-scored ones)
JOINT_NFEV = 30                # least-squares evaluations of a joint refit (each a simulation when expensive)


@dataclass
class JointFit(CandidateFit):
    """A candidate fitted together with the selected effects (their values refitted; one maybe replaced)."""

    effects: tuple[Effect, ...] = ()         # the whole new set: refitted selected effects + the candidate
    replaced: str = ""                       # label of the selected effect an alternative replaced
    added_params: int = 0

    def variant(self) -> str:
        return f"joint, {self.replaced} -> {self.effects[-2].label}" if self.replaced else "joint"

    @property
    def label(self) -> str:
        # its own label: the plain fit of the same candidate is ranked beside it
        return f"{self.candidate.label} ({self.variant()})"


def _normalised_vector(records, signals, weights) -> np.ndarray:
    parts = [np.sqrt(weights[s]) * np.concatenate([r.residual(s) for r in records]) for s in signals]
    return np.concatenate(parts) if parts else np.zeros(0)


def joint_fit(model: SessionModel, state: State, scorer: Scorer, members: list[tuple[Candidate, Effect]],
              calibration: dict[str, float], added_params: int, replaced: str = "") -> JointFit | None:
    """Bounded least squares over every member's parameters (and the calibrated base parameters) from their
    current values; the last member is the candidate. None if the model cannot be run there."""
    from scipy.optimize import least_squares

    from ..errors import SimulationError

    weights = scorer.weights()
    cal_dims = list(model.calibration_dimensions)
    layout = [(i, d) for i, (c, _) in enumerate(members) for d in c.dimensions]
    cheap = all(model.is_cheap(c) for c, _ in members)

    def unpack(u):
        values: list[list[float]] = [[] for _ in members]
        for (i, d), x in zip(layout, u[:len(layout)]):
            values[i].append(d.from_unit(x))
        effects = tuple(c.effect(v) for (c, _), v in zip(members, values))
        cal = dict(calibration)
        for d, x in zip(cal_dims, u[len(layout):]):
            cal[d.key] = d.from_unit(x)
        return effects, cal

    def vector(u):
        effects, cal = unpack(u)
        vec = _normalised_vector(model.predict(effects, cal, FIT), model.signals, weights)
        return vec if np.all(np.isfinite(vec)) else np.full(vec.shape, 1e150)

    u0 = np.array([d.to_unit(members[i][1].value(d.key)) for i, d in layout] +
                  [d.to_unit(calibration.get(d.key, d.neutral)) for d in cal_dims])
    u0 = np.clip(u0, 1e-9, 1.0 - 1e-9)
    start_evals = model.evaluations
    try:
        start_cost = float(np.sum(np.square(vector(u0))))
        res = least_squares(vector, u0, bounds=(0.0, 1.0), x_scale=1.0, diff_step=1e-4 if cheap else 1e-2,
                            method="trf", max_nfev=JOINT_NFEV)
        u = res.x if 2.0 * res.cost < start_cost else u0
        effects, cal = unpack(u)
        ev = evaluate(model, effects, cal)
    except (ValueError, SimulationError):
        return None
    cand = members[-1][0]
    return JointFit(cand, effects[-1], cal, ev, scorer.delta_bic(ev, added_params), scorer.holdout_log_ratio(ev),
                    scorer.relative(ev, FIT), scorer.relative(ev, HOLDOUT), model.evaluations - start_evals,
                    effects=effects, replaced=replaced, added_params=added_params)


def _alternatives(model: SessionModel, state: State, scorer: Scorer, fits: list[CandidateFit],
                  chosen: CandidateFit, by_label: dict[str, Candidate]) -> list[tuple[Candidate, Effect]]:
    """The candidates of the chosen one's round that could stand in for it: the ones equivalent to it (or that
    the session model names as acting alike), and the same extensions on other channels (the data told the channel least well); each fitted by least squares on
    top of the state, kept if it passes; best first."""
    related = getattr(model, "related_candidates", None)
    equivalent = set(chosen.equivalent_to) | (related(chosen.candidate) if related else set())
    names = {chosen.candidate.name} | {f.candidate.name for f in fits if f.label in equivalent}
    out = []
    for f in fits:
        if f is chosen or isinstance(f, JointFit) or f.candidate.label == chosen.candidate.label:
            continue
        if not (f.label in equivalent or f.candidate.name in names):
            continue
        base = [(by_label[e.label], e) for e in state.effects]
        polished = joint_fit(model, state, scorer, [*base, (f.candidate, f.effect)], f.calibration,
                             len(f.candidate.dimensions))
        best = polished if polished is not None and (f.evaluation is None or polished.score < f.score) else f
        if best.passes():
            out.append((best.score, best.label, (best.candidate, best.effect)))
    return [m for _, _, m in sorted(out)[:ALTERNATIVES]]


def _effects_of(fit: CandidateFit, state: State) -> tuple[Effect, ...]:
    return fit.effects if isinstance(fit, JointFit) else (*state.effects, fit.effect)


def run_search(model: SessionModel, max_effects: int = 1, progress: Callable[[str], None] | None = None
               ) -> tuple[State, list[Round]]:
    """Forward selection (search.py) whose rounds also try each round's best candidate jointly with the
    selected effects and with the last selected one replaced by its alternatives (see the note above)."""
    from .diagnostics import diagnose

    calibration = calibrate_base(model)
    state = State((), calibration, evaluate(model, (), calibration))
    by_label = {c.label: c for c in model.candidates()}
    rounds: list[Round] = []
    alternatives: list[tuple[Candidate, Effect]] = []
    for _ in range(max_effects):
        diagnostics = diagnose(state.evaluation.fit, model.variables(FIT, state.evaluation.fit), model.signals)
        scorer = Scorer(state.evaluation)
        fitter = CandidateFitter(model, state, scorer, diagnostics)
        selected_names = {e.name for e in state.effects}
        fits = rank(fit_all(fitter, [c for c in model.candidates() if c.name not in selected_names], progress))
        lead = next((f for f in fits if not f.skipped and f.evaluation is not None), None)
        if lead is not None and state.effects:
            base = [(by_label[e.label], e) for e in state.effects]
            k = len(lead.candidate.dimensions)
            variants = [joint_fit(model, state, scorer, [*base, (lead.candidate, lead.effect)], lead.calibration, k)]
            last = state.effects[-1]
            for alt_cand, alt_effect in alternatives:
                if alt_cand.name == lead.candidate.name and alt_cand.signal == lead.candidate.signal:
                    continue
                members = [*base[:-1], (alt_cand, alt_effect), (lead.candidate, lead.effect)]
                added = k + len(alt_cand.dimensions) - len(by_label[last.label].dimensions)
                variants.append(joint_fit(model, state, scorer, members, lead.calibration, added, last.label))
            if progress:
                progress(f"{lead.label} (joint)")
            fits = rank([*fits, *(v for v in variants if v is not None)])
        mark_equivalents(fits, model, scorer.weights())
        best = fits[0] if fits and fits[0].passes() else None
        rounds.append(Round(state, diagnostics, fits, best))
        if best is None:
            break
        alternatives = _alternatives(model, state, scorer, fits, best, by_label) \
            if len(rounds) < max_effects else []
        state = State(_effects_of(best, state), best.calibration, best.evaluation)
    return state, rounds


def candidate_entry(fit: CandidateFit, base_fit: dict, base_holdout: dict) -> dict:
    ev = fit.evaluation
    rmse_fit = {s: v["rmse"] for s, v in (ev.errors(FIT) if ev else base_fit).items()}
    rmse_holdout = {s: v["rmse"] for s, v in (ev.errors(HOLDOUT) if ev else base_holdout).items()}
    return {
        "name": fit.candidate.name, "signal": fit.candidate.signal or None, "label": fit.label,
        "kind": fit.candidate.kind, "n_params": len(fit.candidate.dimensions), "params": fit.effect.params,
        "score": fit.score, "delta_bic": fit.delta_bic, "holdout_log_ratio": fit.holdout_log_ratio,
        "rmse_fit": rmse_fit, "rmse_holdout": rmse_holdout, "relative_fit": fit.relative_fit,
        "relative_holdout": fit.relative_holdout, "passes": fit.passes(), "skipped": fit.skipped or None,
        "equivalent_to": list(fit.equivalent_to), "evaluations": fit.evaluations,
        "variant": fit.variant() if isinstance(fit, JointFit) else None,
        "refitted": {e.label: e.params for e in fit.effects[:-1]} if isinstance(fit, JointFit) else None,
    }


def _kind_of(bags: Sequence[str | Path]) -> str:
    kinds = {source_name(b): detect_kind(b) for b in bags}
    found = set(kinds.values())
    if len(found) > 1:
        listing = ", ".join(f"{b} ({k})" for b, k in kinds.items())
        raise DataError(f"the bags are not all one kind of session: {listing}")
    return found.pop()


def build_session_model(bags: Sequence[str | Path], holdout: Sequence[str | Path], params, *,
                        rig_terms=None, split: float = DEFAULT_SPLIT, calibrate: bool = False,
                        model: str | None = None, min_speed: float | None = None, drive: str = "pressure",
                        skip_before: float | None = None, progress: Callable[[], None] | None = None
                        ) -> SessionModel:
    if not bags:
        raise UserError("refine: give at least one bag")
    for b in [*bags, *holdout]:
        if not isinstance(b, SessionSignals) and not Path(b).exists():
            raise UserError(f"{b}: no such bag")
    key = lambda b: b.name if isinstance(b, SessionSignals) else str(Path(b).resolve())
    overlap = {key(b) for b in bags} & {key(b) for b in holdout}
    if overlap:
        raise UserError(f"--holdout {sorted(overlap)[0]}: also a fit bag (held-out data must be other data)")
    split = check_split(split)
    kind = _kind_of([*bags, *holdout])
    if kind == FRICTION:
        from ..identify.fit import DEFAULT_RIG_TERMS
        from ..identify.rig_terms import load_rig_terms
        from .friction_session import FrictionSessionModel

        terms = rig_terms if rig_terms is not None and not isinstance(rig_terms, (str, Path)) else \
            load_rig_terms(rig_terms or DEFAULT_RIG_TERMS)
        return FrictionSessionModel(params, terms, list(bags), list(holdout), split, calibrate=calibrate,
                                    model=model, min_speed=min_speed, progress=progress)
    from .luffing_session import DEFAULT_SKIP_BEFORE, LuffingSessionModel

    if calibrate:
        raise UserError("--calibrate: only friction sessions have base parameters to calibrate")
    return LuffingSessionModel(params, list(bags), list(holdout), split, drive=drive,
                               skip_before=DEFAULT_SKIP_BEFORE if skip_before is None else skip_before,
                               progress=progress)


def refine_sessions(bags: Sequence[str | Path], holdout: Sequence[str | Path] = (), params=None, *,
                    rig_path: str | Path | None = None, overrides: Iterable[str] = (), rig_terms=None,
                    max_effects: int = 1, split: float = DEFAULT_SPLIT, calibrate: bool = False,
                    model: str | None = None, min_speed: float | None = None, drive: str = "pressure",
                    skip_before: float | None = None,
                    progress: Callable[[str], None] | None = None) -> RefineRun:
    """Diagnose, fit and select effects for the sessions in `bags` (see the module text)."""
    from ..params import default_params_path, load_params
    from .diagnostics import diagnose

    started = time.perf_counter()
    if max_effects < 1:
        raise UserError(f"--max-effects: must be >= 1, got {max_effects}")
    if params is None:
        params = load_params(rig_path, list(overrides))
    sm = build_session_model(bags, holdout, params, rig_terms=rig_terms, split=split, calibrate=calibrate,
                             model=model, min_speed=min_speed, drive=drive, skip_before=skip_before,
                             progress=(lambda: progress("load")) if progress else None)
    final, rounds = run_search(sm, max_effects, progress)
    base = rounds[0].state
    after_diag = diagnose(final.evaluation.fit, sm.variables(FIT, final.evaluation.fit), sm.signals) \
        if final is not base else rounds[0].diagnostics
    base_fit, base_hold = base.evaluation.errors(FIT), base.evaluation.errors(HOLDOUT)
    notes = list(sm.notes)
    if hasattr(sm, "skipped_candidates"):
        notes += [f"{name}: not tried: {why}" for name, why in sm.skipped_candidates()]
    round_entries = []
    for r in rounds:
        f_base, h_base = r.state.evaluation.errors(FIT), r.state.evaluation.errors(HOLDOUT)
        round_entries.append({"base_effects": [e.label for e in r.state.effects],
                              "candidates": [candidate_entry(f, f_base, h_base) for f in r.fits],
                              "selected": r.selected.label if r.selected else None})
    settings = {"max_effects": max_effects, "split": split if not holdout else None, "drive": drive
                if sm.kind == LUFFING else None, "calibrate": calibrate, "friction_model": getattr(sm, "model", None),
                "min_speed_m_s": getattr(sm, "min_speed", None), "skip_before_s": getattr(sm, "skip_before", None)}
    if sm.kind == FRICTION:
        notes.append(f"compared: matching points with |v| >= {sm.min_speed:g} m/s (sliding; slower, the friction "
                     f"force is a steep function of the conditioned velocity's errors)")
    result = RefineResult(
        kind=sm.kind, fit=sm.fit_names, holdout=sm.holdout_names,
        holdout_source=sm.holdout_source, rig=str(rig_path or default_params_path()), signals=list(sm.signals),
        candidates=round_entries[0]["candidates"], selected=[e.label for e in final.effects],
        selected_effects=[{"name": e.name, "signal": e.signal or None, "params": e.params} for e in final.effects],
        error_before=base_fit, error_after=final.evaluation.errors(FIT), holdout_error_before=base_hold,
        holdout_error_after=final.evaluation.errors(HOLDOUT), diagnostics_before=rounds[0].diagnostics,
        diagnostics_after=after_diag, rounds=round_entries,
        criteria={"rank_by": "score = delta_bic + holdout_log_ratio", "bic_margin": BIC_MARGIN,
                  "holdout_margin": HOLDOUT_MARGIN,
                  "select_if": f"delta_bic <= -{BIC_MARGIN:g} and relative_holdout <= {1 - HOLDOUT_MARGIN:g}"},
        calibration_before=dict(base.calibration), calibration_after=dict(final.calibration), settings=settings,
        notes=notes, evaluations=sm.evaluations, wall_time_s=time.perf_counter() - started)
    return RefineRun(result, sm, base, final, rounds)


def extended_parameters(run: RefineRun):
    return run.model.extended_params(run.final.effects, run.final.calibration)


def parameter_file_text(run: RefineRun) -> str:
    from ..params import params_to_yaml

    r = run.result
    params = extended_parameters(run)
    lines = [f"# extended by shell-manipulator refine from {r.rig}",
             f"# sessions ({r.kind}): fit {', '.join(r.fit)}; held out {', '.join(r.holdout)} ({r.holdout_source})",
             "# selected: " + (", ".join(f"{e['name']}" + (f"@{e['signal']}" if e["signal"] else "") +
                                         " " + ", ".join(f"{k}={v:.6g}" for k, v in e["params"].items())
                                         for e in r.selected_effects) or "nothing (no candidate passed "
                                                                         + r.criteria["select_if"] + ")")]
    for s in r.signals:
        lines.append(f"# {s}: RMSE fit {r.error_before[s]['rmse']:.6g} -> {r.error_after[s]['rmse']:.6g}, held out "
                     f"{r.holdout_error_before[s]['rmse']:.6g} -> {r.holdout_error_after[s]['rmse']:.6g}")
    balance = getattr(run.model, "balance_values", None)
    if balance is not None and run.final.calibration:
        b = balance(run.final.calibration)
        lines.append("# force balance (rig terms): " + ", ".join(f"{k} {v:.6g}" for k, v in b.items()))
    return "\n".join(lines) + "\n" + params_to_yaml(params)


def write_extended_params(path: str | Path, run: RefineRun) -> Path:
    """The base parameter file + `extensions` (and calibrated friction values), written atomically."""
    path = Path(path)
    text = parameter_file_text(run)
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise UserError(f"--out {path}: directory {parent} does not exist")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)      # mkstemp makes it private; a parameter file is an ordinary file
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    run.result.model_out = str(path)
    return path
