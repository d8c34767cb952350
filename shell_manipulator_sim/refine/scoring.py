"""Scoring of fitted models against the current one: evaluations, the information criterion, held-out ratios.

Every model is fitted to the fit data and compared with the current model (the base, or the base with the
effects selected so far) on the fit data and on the held-out data:

* delta_bic = sum_s n_s ln(RSS'_s / RSS_s) + k ln(sum_s n_s): the Bayesian information criterion with a
  variance of its own per compared signal s, on the fit data; n_s is the *effective* number of independent
  residual samples (N / integrated autocorrelation time, identify/uncertainty.py), because filtered,
  oversampled residuals are far from independent and the raw N would make every tiny gain look
  significant; k = the candidate's number of parameters;
* holdout_log_ratio = sum_s m_s ln(RSS'_s / RSS_s) on the held-out data (m_s effective counts there): minus
  twice the log-likelihood gained on data the fit did not see;
* score = delta_bic + holdout_log_ratio (lower is better): candidates are ranked by it;
* relative_fit / relative_holdout: the geometric mean over the signals of RMSE' / RMSE (1 = no change);
* floor_significance: how far the held-out gain stands above the noise floor's own uncertainty.

The selection rules on these numbers (BIC_MARGIN, HOLDOUT_MARGIN) are selection.py's.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from .effects import Candidate, Effect
from .selection import BIC_MARGIN, HOLDOUT_MARGIN
from .session import FIT, HOLDOUT, Record, SessionModel

REJECTED_RESIDUAL = 10.0       # normalised residual of every sample where the model rejects the parameters
RSS_FLOOR = 1e-300
FLOOR_SIGMA = 3.0              # the held-out gain must exceed this many standard deviations of the floor's variance
SCORE_DECIMALS = 6             # scores equal to this many decimals tie (round-off differs between machines)


def rank_key(score: float, label: str) -> tuple[float, str]:
    """Ranking order of scored candidates: the score rounded to SCORE_DECIMALS, ties by label. Two candidates
    whose scores differ only in round-off (e.g. -11.264777024052394 and -11.2647770240524 on two CPUs) keep
    the same order on every machine."""
    return round(score, SCORE_DECIMALS), label


def error_table(records: list[Record], signals: tuple[str, ...]) -> dict[str, dict]:
    """{signal: {rmse, max_abs, count}} over the records (ErrorStatistics of compare/)."""
    from ..compare.stats import ErrorStatistics

    out = {}
    for s in signals:
        acc = ErrorStatistics()
        for rec in records:
            acc.update(rec.residual(s))
        out[s] = {"rmse": acc.rmse, "max_abs": acc.max_abs, "count": int(acc.count)}
    return out


@dataclass
class Evaluation:
    effects: tuple[Effect, ...]
    calibration: dict[str, float]
    fit: list[Record]
    holdout: list[Record]
    signals: tuple[str, ...]

    def records(self, part: str) -> list[Record]:
        return self.fit if part == FIT else self.holdout

    def rss(self, part: str) -> dict[str, float]:
        return {s: float(sum(np.dot(r.residual(s), r.residual(s)) for r in self.records(part)))
                for s in self.signals}

    def counts(self, part: str) -> dict[str, int]:
        return {s: int(sum(r.measured[s].size for r in self.records(part))) for s in self.signals}

    def errors(self, part: str) -> dict[str, dict]:
        return error_table(self.records(part), self.signals)

    def residual_vector(self, part: str = FIT) -> dict[str, np.ndarray]:
        return {s: np.concatenate([r.residual(s) for r in self.records(part)]) for s in self.signals}


def evaluate(model: SessionModel, effects: tuple[Effect, ...], calibration: Mapping[str, float]) -> Evaluation:
    calibration = dict(calibration)
    return Evaluation(effects, calibration, model.predict(effects, calibration, FIT),
                      model.predict(effects, calibration, HOLDOUT), model.signals)


def effective_counts(evaluation: Evaluation, part: str) -> dict[str, float]:
    from ..identify.uncertainty import effective_sample_count

    return {s: float(sum(effective_sample_count(r.residual(s)) for r in evaluation.records(part)
                         if r.measured[s].size > 2)) for s in evaluation.signals}


@dataclass
class Scorer:
    base: Evaluation
    floors: dict | None = None          # part -> {signal: NoiseFloor}

    def __post_init__(self):
        self.base_rss = {p: self.base.rss(p) for p in (FIT, HOLDOUT)}
        self.n_effective = {p: effective_counts(self.base, p) for p in (FIT, HOLDOUT)}
        self.base_counts = self.base.counts(HOLDOUT)

    def floor_significance(self, ev: Evaluation) -> float:
        """How far the held-out gain stands above the noise floor's own uncertainty: per signal, the removed
        mean square in units of the floor's (RSS drop / (n floor^2)) over FLOOR_SIGMA standard deviations of
        an estimated floor variance (sqrt(2 / n_eff) of the floor's noise sample); the largest over the signals.
        A replay whose drift is as large as its noise floor (a pressure-driven luffing replay: the clearance
        contacts turn any small change into a new drift) has few effective noise samples, so a candidate must
        remove much more than the floor there; a friction force balance, with thousands, little."""
        if not self.floors or HOLDOUT not in self.floors:
            return math.inf
        rss = ev.rss(HOLDOUT)
        best = -math.inf
        for s in ev.signals:
            floor = self.floors[HOLDOUT].get(s)
            n = self.base_counts.get(s, 0)
            if floor is None or not floor.rms > 0 or not n:
                return math.inf
            n_eff = max(floor.effective_fraction * floor.samples, 1.0)
            gain = (self.base_rss[HOLDOUT][s] - rss[s]) / (n * floor.rms ** 2)
            best = max(best, gain / (FLOOR_SIGMA * math.sqrt(2.0 / n_eff)))
        return best

    def _log_ratio(self, ev: Evaluation, part: str) -> float:
        rss = ev.rss(part)
        return float(sum(self.n_effective[part][s] * math.log(max(rss[s], RSS_FLOOR)
                                                              / max(self.base_rss[part][s], RSS_FLOOR))
                         for s in ev.signals))

    def delta_bic(self, ev: Evaluation, k: int) -> float:
        total = sum(self.n_effective[FIT].values())
        return self._log_ratio(ev, FIT) + k * math.log(max(total, 2.0))

    def holdout_log_ratio(self, ev: Evaluation) -> float:
        return self._log_ratio(ev, HOLDOUT)

    def relative(self, ev: Evaluation, part: str) -> float:
        rss = ev.rss(part)
        logs = [0.5 * math.log(max(rss[s], RSS_FLOOR) / max(self.base_rss[part][s], RSS_FLOOR)) for s in ev.signals]
        return float(math.exp(sum(logs) / len(logs))) if logs else 1.0

    def weights(self) -> dict[str, float]:
        """1 / (base RSS): normalises each signal's residual to the current model's misfit."""
        return {s: 1.0 / max(self.base_rss[FIT][s], RSS_FLOOR) for s in self.base.signals}


@dataclass
class CandidateFit:
    candidate: Candidate
    effect: Effect
    calibration: dict[str, float]
    evaluation: Evaluation | None
    delta_bic: float
    holdout_log_ratio: float
    relative_fit: float
    relative_holdout: float
    evaluations: int
    skipped: str = ""
    equivalent_to: list[str] = field(default_factory=list)
    polished: bool = True
    floor_significance: float = math.inf                  # Scorer.floor_significance (>= 1 to pass)
    flags: list[str] = field(default_factory=list)       # plausibility: implausible sizes, values at a bound
    implausible: bool = False
    profile_only: bool = False        # wins only on held-out data with the fit sessions' own excitation
    per_session: dict = field(default_factory=dict)      # held-out session -> {signal: RMSE}
    collinear: dict = field(default_factory=dict)        # label -> |cos| of the two corrections (equivalence.py)

    @property
    def label(self) -> str:
        return self.candidate.label

    @property
    def score(self) -> float:
        return self.delta_bic + self.holdout_log_ratio

    def sort_key(self) -> tuple:
        if self.skipped or self.evaluation is None:
            return (1, math.inf, self.label)
        return (0, *rank_key(self.score, self.label))

    def passes(self) -> bool:
        return (not self.skipped and self.delta_bic <= -BIC_MARGIN
                and self.relative_holdout <= 1.0 - HOLDOUT_MARGIN and self.floor_significance >= 1.0)

    def eligible(self) -> bool:
        """Passes, can be written into the model, and does not win only on the fit sessions' excitation."""
        return self.passes() and self.candidate.selectable and not self.profile_only


@dataclass
class State:
    """The model so far: selected effects (with values) and the calibrated base parameters."""

    effects: tuple[Effect, ...]
    calibration: dict[str, float]
    evaluation: Evaluation


def _normalised(ev: Evaluation, weights: Mapping[str, float]) -> np.ndarray:
    parts = [np.sqrt(weights[s]) * v for s, v in ev.residual_vector(FIT).items()]
    return np.concatenate(parts) if parts else np.zeros(0)


def rejected_vector(size: int) -> np.ndarray:
    """What a least-squares search sees where the model rejects its parameters: a finite cost far above the
    current model's (whose normalised residual has a mean square of 1 per signal), so the search steps back."""
    return np.full(size, REJECTED_RESIDUAL)

