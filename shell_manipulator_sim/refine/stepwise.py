"""Stepwise selection with joint refits (used by search.run_search).

Plain forward selection adds one effect at a time and keeps the ones selected before at their values. When two
effects act together, the first one fitted alone absorbs part of the second one's residual (a pressure gain
fitted without the hub encoder delay leans on the delay's share of the hub error), and on a force balance a
sensor effect on one channel stands in for the same effect on another (p_A s_A - p_B s_B: a rodless gain and
a rod-side gain move the force alike over one swing). Then no second effect passes on top of the first. So
each round's best candidate is also fitted jointly with every selected effect's parameters free, and with
the last selected effect replaced by each of its alternatives: the passing candidates of its round that were
equivalent to it or are the same extension on another channel (fitted by least squares first: the scan's
coarse points can miss a sharp minimum). The variants are scored against the current model like any
candidate and ranked with them.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .effects import Candidate, Effect
from .scoring import CandidateFit, Scorer, State, _normalised, evaluate, rank_key, rejected_vector
from .selection import model_rejects
from .session import FIT, HOLDOUT, SessionModel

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

    weights = scorer.weights()
    size = _normalised(state.evaluation, weights).size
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
        try:
            vec = _normalised_vector(model.predict(effects, cal, FIT), model.signals, weights)
        except model_rejects():
            return rejected_vector(size)
        return vec if vec.size == size and np.all(np.isfinite(vec)) else rejected_vector(size)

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
    except (ValueError, *model_rejects()):
        return None     # a degenerate Jacobian, or no point of the search the model can run
    cand = members[-1][0]
    return JointFit(cand, effects[-1], cal, ev, scorer.delta_bic(ev, added_params), scorer.holdout_log_ratio(ev),
                    scorer.relative(ev, FIT), scorer.relative(ev, HOLDOUT), model.evaluations - start_evals,
                    floor_significance=scorer.floor_significance(ev), effects=effects, replaced=replaced,
                    added_params=added_params)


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
        if f is chosen or isinstance(f, JointFit) or f.candidate.label == chosen.candidate.label or \
                not f.candidate.selectable:
            continue
        if not (f.label in equivalent or f.candidate.name in names):
            continue
        base = [(by_label[e.label], e) for e in state.effects]
        polished = joint_fit(model, state, scorer, [*base, (f.candidate, f.effect)], f.calibration,
                             f.candidate.n_params)
        best = polished if polished is not None and (f.evaluation is None or polished.score < f.score) else f
        if best.passes():
            out.append((rank_key(best.score, best.label), (best.candidate, best.effect)))
    return [m for _, m in sorted(out, key=lambda entry: entry[0])[:ALTERNATIVES]]


def _effects_of(fit: CandidateFit, state: State) -> tuple[Effect, ...]:
    return fit.effects if isinstance(fit, JointFit) else (*state.effects, fit.effect)

