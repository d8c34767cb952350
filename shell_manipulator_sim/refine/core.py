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
from .adequacy import verdict
from .plausibility import PLAUSIBLE_SHARE
from .search import HOLDOUT_MARGIN, BIC_MARGIN, CandidateFit, JointFit, Round, State, assess_state, run_search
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
    noise_floor: dict = field(default_factory=dict)        # part -> {signal: NoiseFloor.to_json()} (current model)
    noise_floor_after: dict = field(default_factory=dict)  # the same for the refined model (a replay's own)
    adequacy_before: dict = field(default_factory=dict)    # part -> {signal: adequacy assessment}
    adequacy_after: dict = field(default_factory=dict)
    verdict_before: dict = field(default_factory=dict)     # {verdict, text, ...} (adequacy.verdict)
    verdict_after: dict = field(default_factory=dict)
    sources: list[dict] = field(default_factory=list)      # first round: per source, its report and notes
    holdout_sessions: dict = field(default_factory=dict)   # held-out session -> profile, RMSE before/after
    selection_notes: list[str] = field(default_factory=list)
    calibration_before: dict[str, float] = field(default_factory=dict)
    calibration_after: dict[str, float] = field(default_factory=dict)
    calibration_start: dict[str, float] = field(default_factory=dict)     # the parameter file's values
    settings: dict = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    same_term: list[dict] = field(default_factory=list)    # candidates that are one term on these data (equivalence.py)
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


HELD_OUT_ONLY_GAIN = 0.1      # a candidate cutting the held-out RMSE this much more than the selection is named


def unsupported_on_fit(rounds: list[Round], final: State) -> list[str]:
    """Structure the held-out sessions show and the fit sessions do not support: a candidate not selected whose
    held-out error is HELD_OUT_ONLY_GAIN below the selected model's while its BIC on the fit sessions misses the
    margin (the held-out data excite it, the fit data hardly: selecting on the held-out data would be fitting
    them). Named with its held-out gain and its fit support, and what would tell."""
    import math

    selected = {e.label for e in final.effects}
    before, after = rounds[0].state.evaluation.errors(HOLDOUT), final.evaluation.errors(HOLDOUT)
    ratios = [after[s]["rmse"] / before[s]["rmse"] for s in before if before[s]["rmse"] > 0 and s in after]
    best = math.exp(sum(math.log(r) for r in ratios) / len(ratios)) if ratios else 1.0
    out = []
    for f in rounds[0].fits:
        if f.label in selected or f.relative_holdout is None or f.evaluation is None:
            continue
        if f.relative_holdout <= best - HELD_OUT_ONLY_GAIN and f.delta_bic > -BIC_MARGIN:
            out.append(f"structure the fit sessions do not show: {f.label} ({_params_text(f.effect.params)}) cuts "
                       f"the held-out RMSE by {100 * (1 - f.relative_holdout):.0f} % (the selection: "
                       f"{100 * (1 - best):.0f} %), but improves the fit sessions by "
                       f"{100 * (1 - f.relative_fit):.1f} % only (delta BIC {f.delta_bic:+.1f}, margin "
                       f"-{BIC_MARGIN:g}): the held-out sessions excite it, the fit sessions hardly; not selected "
                       f"on held-out data -- fit on a session that excites it")
    return out


def _params_text(params: dict) -> str:
    return ", ".join(f"{k}={v:.4g}" for k, v in params.items())


def candidate_entry(fit: CandidateFit, base_fit: dict, base_holdout: dict) -> dict:
    ev = fit.evaluation
    cand = fit.candidate
    rmse_fit = {s: v["rmse"] for s, v in (ev.errors(FIT) if ev else base_fit).items()}
    rmse_holdout = {s: v["rmse"] for s, v in (ev.errors(HOLDOUT) if ev else base_holdout).items()}
    return {
        "name": cand.name, "signal": cand.signal or None, "label": fit.label, "source": cand.source,
        "title": cand.describe(), "kind": cand.kind, "n_params": cand.n_params, "params": fit.effect.params,
        "units": {d.key: cand.unit(d.key) for d in cand.dimensions},
        "settings": {k: v for k, v in cand.settings}, "causes": list(cand.causes),
        "score": fit.score, "delta_bic": fit.delta_bic, "holdout_log_ratio": fit.holdout_log_ratio,
        "rmse_fit": rmse_fit, "rmse_holdout": rmse_holdout, "relative_fit": fit.relative_fit,
        "relative_holdout": fit.relative_holdout, "passes": fit.passes(), "selectable": cand.selectable,
        "eligible": fit.eligible(), "skipped": fit.skipped or None,
        "equivalent_to": list(fit.equivalent_to), "flags": list(fit.flags), "implausible": fit.implausible,
        "profile_only": fit.profile_only, "rmse_by_holdout_session": fit.per_session,
        "evaluations": fit.evaluations,
        "variant": fit.variant() if isinstance(fit, JointFit) else None,
        "refitted": {e.label: e.params for e in fit.effects[:-1]} if isinstance(fit, JointFit) else None,
    }


def effect_entry(effect, candidate=None) -> dict:
    units = {d.key: candidate.unit(d.key) for d in candidate.dimensions} if candidate is not None else {}
    return {"name": effect.name, "signal": effect.signal or None, "source": effect.source, "label": effect.label,
            "title": candidate.describe() if candidate is not None else effect.label, "params": effect.params,
            "units": units, "settings": effect.fixed}


SCORE_TEXT = ("score = delta_bic + holdout_log_ratio, lower is better: delta_bic is the change of the Bayesian "
              "information criterion on the fit data (log-likelihood gained, charged ln(n) per parameter, on the "
              "effective sample counts); holdout_log_ratio is minus twice the log-likelihood gained on the "
              "held-out data")


def _kind_of(bags: Sequence[str | Path]) -> tuple[str, str]:
    """The session kind all bags share, and what it was told from."""
    kinds = {source_name(b): detect_kind(b) for b in bags}
    found = set(kinds.values())
    if len(found) > 1:
        listing = ", ".join(f"{b} ({k})" for b, k in kinds.items())
        raise DataError(f"the bags are not all one kind of session: {listing} (--kind to choose)")
    kind = found.pop()
    return kind, ("guessed: a hub_angle is recorded" if kind == LUFFING else
                  "guessed: a piston position or shaft angle with pressures, forces or torques, no hub_angle")


def build_session_model(bags: Sequence[str | Path], holdout: Sequence[str | Path], params, *,
                        rig_terms=None, split: float = DEFAULT_SPLIT, calibrate: bool | None = None,
                        model: str | None = None, min_speed: float | None = None, drive: str = "pressure",
                        skip_before: float | None = None, progress: Callable[[], None] | None = None,
                        kind: str | None = None, offsets: str | None = None) -> SessionModel:
    """The session model of the bags. `kind` (friction | luffing) overrides the guess from the topics;
    `calibrate` None: friction sessions are calibrated when the parameter file's friction is not for the rig
    terms in use; `rig_terms` None: the parameter file's force_balance.rig_terms, else shell_cylinder."""
    if not bags:
        raise UserError("refine: give at least one bag")
    for b in [*bags, *holdout]:
        if not isinstance(b, SessionSignals) and not Path(b).exists():
            raise UserError(f"{b}: no such bag")
    key = lambda b: b.name if isinstance(b, SessionSignals) else str(Path(b).resolve())
    overlap = {key(b) for b in bags} & {key(b) for b in holdout}
    if overlap:
        raise UserError(f"--holdout {sorted(overlap)[0]}: also a fit bag (held-out data must be other data)")
    split = check_split(split) if split is not None else None    # None: every session whole (compare)
    if kind is None:
        kind, kind_reason = _kind_of([*bags, *holdout])
    elif kind in (FRICTION, LUFFING):
        kind_reason = "--kind"
    else:
        raise UserError(f"--kind {kind}: use {FRICTION} or {LUFFING}")
    if kind == FRICTION:
        from ..identify.fit import DEFAULT_RIG_TERMS
        from ..identify.rig_terms import load_rig_terms
        from .friction_session import FrictionSessionModel

        if rig_terms is not None and not isinstance(rig_terms, (str, Path)):
            terms, name, why = rig_terms, "", "given"
        else:
            if rig_terms:
                name, why = str(rig_terms), "--rig-terms"
            elif params.force_balance.rig_terms:
                name, why = params.force_balance.rig_terms, "the parameter file's force_balance.rig_terms"
            else:
                name, why = DEFAULT_RIG_TERMS, "the default"
            terms = load_rig_terms(name)
        sm = FrictionSessionModel(params, terms, list(bags), list(holdout), split, calibrate=calibrate,
                                  model=model, min_speed=min_speed, progress=progress, rig_terms_name=name,
                                  rig_terms_reason=why, offsets=offsets)
        sm.plan = f"friction session(s) ({kind_reason}): {sm.describe_run()}"
        return sm
    from .luffing_session import DEFAULT_SKIP_BEFORE, LuffingSessionModel

    if calibrate:
        raise UserError("--calibrate: only friction sessions have base parameters to calibrate")
    sm = LuffingSessionModel(params, list(bags), list(holdout), split, drive=drive,
                             skip_before=DEFAULT_SKIP_BEFORE if skip_before is None else skip_before,
                             progress=progress)
    sm.plan = (f"luffing session(s) ({kind_reason}): the manipulator model driven by the "
               f"{'recorded pressures' if drive == 'pressure' else 'valve along the session reference'} (--drive), "
               f"compared on {', '.join(sm.signals)} from {sm.skip_before:g} s on")
    return sm


def refine_sessions(bags: Sequence[str | Path], holdout: Sequence[str | Path] = (), params=None, *,
                    rig_path: str | Path | None = None, overrides: Iterable[str] = (), rig_terms=None,
                    max_effects: int = 1, split: float = DEFAULT_SPLIT, calibrate: bool | None = None,
                    model: str | None = None, min_speed: float | None = None, drive: str = "pressure",
                    skip_before: float | None = None, open_world: bool = True,
                    progress: Callable[[str], None] | None = None, kind: str | None = None,
                    offsets: str | None = None, announce: Callable[[str], None] | None = None) -> RefineRun:
    """Diagnose, fit and select effects for the sessions in `bags` (see the module text). `announce` receives
    the one line saying what the run uses and why (session kind, model, rig terms, speed window), before the
    search starts; `open_world` False: the catalogue only."""
    from ..params import default_params_path, load_params
    from .diagnostics import diagnose

    started = time.perf_counter()
    if max_effects < 1:
        raise UserError(f"--max-effects: must be >= 1, got {max_effects}")
    if params is None:
        params = load_params(rig_path, list(overrides))
    sm = build_session_model(bags, holdout, params, rig_terms=rig_terms, split=split, calibrate=calibrate,
                             model=model, min_speed=min_speed, drive=drive, skip_before=skip_before,
                             progress=(lambda: progress("load")) if progress else None, kind=kind, offsets=offsets)
    if announce:
        announce(sm.plan)
    final, rounds = run_search(sm, max_effects, progress, open_world=open_world)
    base = rounds[0].state
    after_diag = diagnose(final.evaluation.fit, sm.variables(FIT, final.evaluation.fit), sm.signals) \
        if final is not base else rounds[0].diagnostics
    base_fit, base_hold = base.evaluation.errors(FIT), base.evaluation.errors(HOLDOUT)
    notes = list(sm.notes)
    notes += [n for p in rounds[0].proposals if p.source == "catalogue" for n in p.notes]
    round_entries = []
    for i, r in enumerate(rounds):
        f_base, h_base = r.state.evaluation.errors(FIT), r.state.evaluation.errors(HOLDOUT)
        round_entries.append({"round": i + 1, "base_effects": [e.label for e in r.state.effects],
                              "verdict_before": verdict(r.adequacy[FIT], bool(r.state.effects)),
                              "candidates": [candidate_entry(f, f_base, h_base) for f in r.fits],
                              "selected": r.selected.label if r.selected else None,
                              "selection_notes": list(r.choice),
                              "same_term": list(r.same_term), "stopped": r.stopped or None,
                              "sources": [{"source": p.source, "candidates": [c.label for c in p.candidates],
                                           "notes": list(p.notes)} for p in r.proposals]})
    notes += unsupported_on_fit(rounds, final)
    floors = rounds[0].floors
    # the floor of a replay depends on the model replayed (its damping of the noise): the refined model's own
    floors_after = floors
    if final is not base and sm.kind == LUFFING and hasattr(sm, "noise_floors"):
        floors_after = sm.noise_floors(final.effects)
    adequacy_after = assess_state(sm, final, floors_after) if final is not base else rounds[0].adequacy
    selected_any = bool(final.effects)
    settings = {"max_effects": max_effects, "split": split if not holdout else None, "drive": drive
                if sm.kind == LUFFING else None, "calibrate": bool(sm.calibration_dimensions),
                "friction_model": getattr(sm, "model", None), "min_speed_m_s": getattr(sm, "min_speed", None),
                "skip_before_s": getattr(sm, "skip_before", None), "plan": sm.plan,
                "session": sm.settings.as_dict() if hasattr(sm, "settings") else None,
                "open_world": open_world}
    from .plausibility import held_out_profiles, per_session_errors

    profiles = held_out_profiles(sm)
    before_s, after_s = per_session_errors(base.evaluation, sm.signals), per_session_errors(final.evaluation, sm.signals)
    holdout_sessions = {n: {"profile": profiles.get(n, "same"), "rmse_before": before_s.get(n, {}),
                            "rmse_after": after_s.get(n, {})} for n in before_s}
    # held-out friction levels the fit sessions' pressures do not determine (refine/extrapolation.py)
    from .extrapolation import held_out_levels

    hold_floor = floors.get(HOLDOUT, {}).get(sm.signals[0])
    for name, level in held_out_levels(sm, final, getattr(hold_floor, "rms", 0.0) or 0.0).items():
        if name in holdout_sessions:
            holdout_sessions[name]["level"] = level
        if level["text"]:
            notes.append(level["text"])
    if sm.holdout_source == "sessions" and profiles and "other" not in profiles.values():
        notes.append("every held-out session has the fit sessions' excitation: a stand-in tied to elapsed time or "
                     "to this one profile passes the held-out check (hold out a session of another profile, e.g. "
                     "emulate --variant)")
    by_label = {c.label: c for r in rounds for c in (f.candidate for f in r.fits)}
    sources = [{"source": p.source, "report": p.report, "notes": list(p.notes)} for p in rounds[0].proposals]
    result = RefineResult(
        kind=sm.kind, fit=sm.fit_names, holdout=sm.holdout_names,
        holdout_source=sm.holdout_source, rig=str(rig_path or default_params_path()), signals=list(sm.signals),
        candidates=round_entries[0]["candidates"], selected=[e.label for e in final.effects],
        selected_effects=[effect_entry(e, by_label.get(e.label)) for e in final.effects],
        error_before=base_fit, error_after=final.evaluation.errors(FIT), holdout_error_before=base_hold,
        holdout_error_after=final.evaluation.errors(HOLDOUT), diagnostics_before=rounds[0].diagnostics,
        diagnostics_after=after_diag, rounds=round_entries,
        criteria={"rank_by": SCORE_TEXT, "bic_margin": BIC_MARGIN,
                  "holdout_margin": HOLDOUT_MARGIN,
                  "select_if": f"delta_bic <= -{BIC_MARGIN:g} and relative_holdout <= {1 - HOLDOUT_MARGIN:g}, "
                               f"a model change (not the residual model), not winning only on the fit sessions' "
                               f"excitation; the best plausible one if it has {100 * PLAUSIBLE_SHARE:.0f} % of the winner's "
                               f"held-out gain"},
        calibration_before=dict(base.calibration), calibration_after=dict(final.calibration),
        calibration_start=dict(getattr(sm, "calibration_file_values", {})), settings=settings,
        notes=notes, evaluations=sm.evaluations, wall_time_s=time.perf_counter() - started,
        noise_floor={p: {s: f.to_json() for s, f in v.items()} for p, v in floors.items()},
        noise_floor_after={p: {s: f.to_json() for s, f in v.items()} for p, v in floors_after.items()},
        adequacy_before=rounds[0].adequacy, adequacy_after=adequacy_after,
        verdict_before=verdict(rounds[0].adequacy[FIT], False),
        verdict_after=verdict(adequacy_after[FIT], selected_any), sources=sources,
        holdout_sessions=holdout_sessions, selection_notes=[n for r in rounds for n in r.choice],
        same_term=[p for r in rounds for p in r.same_term])
    return RefineRun(result, sm, base, final, rounds)


def extended_parameters(run: RefineRun):
    return run.model.extended_params(run.final.effects, run.final.calibration)


def parameter_file_text(run: RefineRun) -> str:
    from ..params import params_to_yaml

    r = run.result
    params = extended_parameters(run)
    lines = [f"# extended by shell-manipulator refine from {r.rig}",
             f"# sessions ({r.kind}): fit {', '.join(r.fit)}; held out {', '.join(r.holdout)} ({r.holdout_source})",
             "# selected: " + ("; ".join(f"{e['label']} " + ", ".join(
                 f"{k}={v:.6g}" + (f" {e['units'].get(k)}" if e['units'].get(k) not in (None, "", "1") else "")
                 for k, v in e["params"].items()) for e in r.selected_effects)
                 or "nothing (no candidate passed " + r.criteria["select_if"] + ")"),
             f"# verdict after: {r.verdict_after.get('text', '')}"]
    terms = {k: v for e in r.selected_effects for k, v in e["params"].items() if k.startswith("rig_terms.")}
    if terms:
        lines.append("# rig terms changed (force balance, not a rig-file parameter: put them into the rig-terms "
                     "file): " + ", ".join(f"{k[len('rig_terms.'):]} {v:.6g}" for k, v in terms.items()))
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
