"""Fit, score, rank and select candidate effects (forward selection), one loop for every source's candidates.

Each round asks every source (sources/: the catalogue, the model's parameters, structure switches, the
residual model) for candidates on top of the current model, fits and scores them alike, and selects by the
margins below and plausibility.choose (plausible sizes, not winning only on the fit profile's excitation, a
model change); the selected expensive candidate is searched once more with finer steps (refine_finalist).
Every round's residual is assessed against the session's noise floor (adequacy.py): the verdict before and
after. Besides the two margins below, a candidate's held-out gain must stand above the noise floor's own
uncertainty (Scorer.floor_significance): a replay whose drift is as large as its floor gains little evidence
from a lucky fit.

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
* relative_fit / relative_holdout: the geometric mean over the signals of RMSE' / RMSE (1 = no change).

The best-ranked candidate is selected only if both margins hold: delta_bic <= -BIC_MARGIN and
relative_holdout <= 1 - HOLDOUT_MARGIN (the held-out RMSE falls by at least 2 %). BIC_MARGIN is twice the
"very strong" 10 of Kass & Raftery (1995), because the effective sample counts are estimates (a windowed
autocorrelation sum, uncertain by about a factor of two) and an open-loop replay's slow drift leaves only a
few effective samples per signal. Further effects are added the same way, each against the model with
the ones selected before, up to max_effects; from the second round on, the round's best candidate is also
fitted jointly with the selected effects' values free, and with the last selected effect replaced by each
of its stand-ins (see "stepwise selection with joint refits" below).

Fitting: each candidate's parameters (1 or 2, bounded, searched in unit coordinates, log for wide scale
ranges) are fitted jointly with the calibrated base parameters when the session model has them, by bounded
least squares on the residuals normalised per signal (scipy.optimize.least_squares). First every candidate
is scanned: its first parameter from the neutral value toward either bound in doubling steps (1/16, 1/8,
... of the way; the registry's ranges are wide, the effects often small) until the cost clearly rises, where
an evaluation is cheap also at 13 points across the range, and at the values the diagnostics suggest
(lag -> delay, bias -> offset, scale -> scale). A
expensive candidate no scan point of which improves the fit by SKIP_FRACTION is skipped as hopeless (a
cheap one after its local fit). Then the local fit from the best scan point (between its neighbours:
bounded Brent search where evaluations are cheap, a halving pattern search where they are not; least
squares with calibrated parameters): for every cheap candidate, and for the POLISH_TOP expensive ones (each costing
a simulation per evaluation) that scanned best; the others keep their best scan point (`polished` false).
"""
from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from .effects import Candidate, Effect
from .session import FIT, HOLDOUT, Record, SessionModel
from .selection import BIC_MARGIN, HOLDOUT_MARGIN, model_rejects  # noqa: F401 (the rules, re-exported)

REJECTED_RESIDUAL = 10.0       # normalised residual of every sample where the model rejects the parameters
SKIP_FRACTION = 2e-3           # a candidate must remove this share of the normalised squared residual
SCAN_POINTS = 13
STOP_FACTOR = 2.0
EXPANSION = tuple(2.0 ** -k for k in range(4, -1, -1))     # 1/16, 1/8, ... 1 of the way to a bound
SEED_FRACTIONS = (0.5, 1.0, 1.5)   # scan points along the line from the current value to a source's seed
FINAL_STEP, FINAL_STEPS = 0.01, 7  # the selected expensive candidate's finer search (unit coordinates)
FINAL_MOVES = 8                    # ... at most this many moves per step size
PATTERN_STEPS = 6              # pattern search of an expensive candidate: 2 evaluations per step
POLISH_TOP = 3                 # expensive candidates fitted locally after the scan (the best scanned ones)
POLISH_PER_SOURCE = 2          # ... and the best scanned of each source
EQUIVALENT = 0.05              # two fitted models closer than this (normalised rms difference) are equivalent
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


def diagnostic_seeds(cand: Candidate, diagnostics: Mapping[str, dict]) -> list[float]:
    """Values of the candidate's first parameter that the residual diagnostics suggest."""
    entry = diagnostics.get(cand.signal)
    if entry is None:
        return []
    if cand.name == "sensor_delay" and math.isfinite(entry.get("lag_s", math.nan)):
        return [entry["lag_s"]]
    if cand.name == "measurement_offset":
        return [entry["bias"]]
    if cand.name == "sensor_scale":
        return [entry["scale"]]
    return []


def uniform_points(cheap: bool) -> list[float]:
    return list(np.linspace(0.0, 1.0, SCAN_POINTS)) if cheap else []


class CandidateFitter:
    """Fits one candidate on top of a state (see the module text)."""

    def __init__(self, model: SessionModel, state: State, scorer: Scorer, diagnostics: Mapping[str, dict]):
        self.model = model
        self.state = state
        self.scorer = scorer
        self.weights = scorer.weights()
        self.diagnostics = diagnostics
        self.calibration_dims = list(model.calibration_dimensions)
        base = _normalised(state.evaluation, self.weights)
        self.size = base.size
        self.base_cost = float(np.sum(np.square(base)))

    def _unpack(self, cand: Candidate, u: np.ndarray) -> tuple[Effect, dict[str, float]]:
        k = len(cand.dimensions)
        effect = cand.effect(d.from_unit(x) for d, x in zip(cand.dimensions, u[:k]))
        calibration = dict(self.state.calibration)
        for d, x in zip(self.calibration_dims, u[k:]):
            calibration[d.key] = d.from_unit(x)
        return effect, calibration

    def _vector(self, cand: Candidate, u: np.ndarray) -> np.ndarray:
        effect, calibration = self._unpack(cand, u)
        try:
            records = self.model.predict((*self.state.effects, effect), calibration, FIT)
        except model_rejects():
            return rejected_vector(self.size)
        vec = _normalised(Evaluation((), {}, records, [], self.model.signals), self.weights)
        return vec if vec.size == self.size and np.all(np.isfinite(vec)) else rejected_vector(self.size)

    def _cost(self, cand: Candidate, u: np.ndarray) -> float:
        effect, calibration = self._unpack(cand, u)
        try:
            records = self.model.predict((*self.state.effects, effect), calibration, FIT)
        except model_rejects():
            return math.inf
        vec = _normalised(Evaluation((), {}, records, [], self.model.signals), self.weights)
        return float(np.dot(vec, vec)) if np.all(np.isfinite(vec)) else math.inf

    def _refine_1d(self, cand, start, scanned, best_u, best_cost, cheap):
        """Local search between the scan points next to the best one: bounded Brent where evaluations are cheap
        (smooth costs), else a halving pattern search (best +- h, h halved each step), which a cost with
        plateaus (event-driven responses: the valve, contacts) does not mislead."""
        from scipy.optimize import minimize_scalar

        xs = sorted({x for x, _ in scanned})
        x_best = float(best_u[0])
        i = xs.index(min(xs, key=lambda x: abs(x - x_best)))
        lo, hi = xs[max(i - 1, 0)], xs[min(i + 1, len(xs) - 1)]
        if not hi > lo:
            return best_u, best_cost

        def f(x):
            u = start.copy()
            u[0] = x
            return self._cost(cand, u)

        if cheap:
            res = minimize_scalar(f, bounds=(lo, hi), method="bounded", options={"xatol": 1e-5, "maxiter": 40})
            x, c = float(res.x), float(res.fun)
        else:
            x, c = x_best, best_cost
            h = 0.5 * max(x_best - lo, hi - x_best)
            for _ in range(PATTERN_STEPS):
                for trial in (x - h, x + h):
                    if 0.0 <= trial <= 1.0:
                        ct = f(trial)
                        if ct < c:
                            x, c = trial, ct
                h *= 0.5
        if c < best_cost:
            u = start.copy()
            u[0] = x
            return u, c
        return best_u, best_cost

    def _refine_joint(self, cand, best_u, best_cost, cheap):
        """Bounded least squares over the candidate's and the calibrated parameters."""
        from scipy.optimize import least_squares

        u0 = np.clip(best_u, 1e-9, 1.0 - 1e-9)
        try:
            res = least_squares(lambda u: self._vector(cand, u), u0, bounds=(0.0, 1.0), x_scale=1.0,
                                diff_step=1e-4 if cheap else 1e-2, method="trf", max_nfev=40 if cheap else 12)
        except ValueError:
            return best_u, best_cost     # a degenerate Jacobian: keep the best start
        # the cost where the model rejects the values is finite but far off: keep only a true improvement
        cost = self._cost(cand, res.x)
        if cost < best_cost:
            return res.x, cost
        return best_u, best_cost

    def scan(self, cand: Candidate) -> "Scan":
        """Phase 1: the cost at the scan points (and the diagnostics' and the source's seeds)."""
        start_evals = self.model.evaluations
        cheap = self.model.is_cheap(cand)
        neutral = np.array([d.to_unit(d.neutral) for d in cand.dimensions])
        calib_u = np.array([d.to_unit(self.state.calibration.get(d.key, d.neutral)) for d in self.calibration_dims])
        start = np.concatenate([neutral, calib_u])
        best_u, best_cost = start, self.base_cost
        if not cand.dimensions:
            # a switch without parameters: the cost with it is all there is to scan
            best_cost = self._cost(cand, start)
            best_u = start
            return Scan(cand, start, [], best_u, best_cost, cheap, self.model.evaluations - start_evals)
        first = cand.dimensions[0]
        scanned = [(float(start[0]), self.base_cost)]

        def probe_point(u: np.ndarray) -> float:
            nonlocal best_u, best_cost
            c = self._cost(cand, u)     # inf where the model cannot run (diverges, rejects the values)
            if not math.isfinite(c):
                return c
            scanned.append((float(u[0]), c))
            if c < best_cost:
                best_u, best_cost = u, c
            return c

        def probe(x: float) -> float:
            u = start.copy()
            u[0] = x
            return probe_point(u)

        # the source's seeds (a linearised fit's estimate): points along the line from the current value to it
        seeded = False
        for seed in cand.seeds:
            target = np.array([d.to_unit(v) for d, v in zip(cand.dimensions, seed)])
            if np.allclose(target, neutral):
                continue
            seeded = True
            # (an expensive candidate's seed was checked by its source already: the local fit starts there)
            for fraction in (SEED_FRACTIONS if cheap else (1.0,)):
                u = start.copy()
                u[:len(target)] = np.clip(neutral + fraction * (target - neutral), 0.0, 1.0)
                probe_point(u)
        # expand from the neutral value toward each bound in doubling steps until the cost is clearly rising
        # (STOP_FACTOR above the lowest so far on that side: a small rise may be a ridge before the minimum);
        # an expensive seeded candidate skips this (its seed is the linearised optimum)
        for side in ((-1.0, 1.0) if cheap or not seeded else ()):
            room = neutral[0] if side < 0 else 1.0 - neutral[0]
            lowest = self.base_cost
            for fraction in EXPANSION:
                if room <= 0.0:
                    break
                c = probe(neutral[0] + side * fraction * room)
                if not c <= STOP_FACTOR * lowest:
                    break
                lowest = min(lowest, c)
        for x in uniform_points(cheap) + [first.to_unit(v) for v in diagnostic_seeds(cand, self.diagnostics)]:
            probe(x)
        return Scan(cand, start, scanned, best_u, best_cost, cheap, self.model.evaluations - start_evals)

    def finish(self, scan: "Scan", polish: bool) -> CandidateFit:
        """Phase 2: the local fit from the best scan point (if `polish`), then the scores."""
        start_evals = self.model.evaluations
        cand = scan.candidate
        k = len(cand.dimensions)
        best_u, best_cost = scan.best_u, scan.best_cost
        # an expensive candidate that no scan point improves is not fitted further; a cheap one is (a small
        # effect can sit between the neutral value and the first scan point)
        if k and polish and (scan.cheap or self.base_cost - best_cost >= SKIP_FRACTION * self.base_cost):
            if k == 1 and not self.calibration_dims:
                best_u, best_cost = self._refine_1d(cand, scan.start, scan.scanned, best_u, best_cost, scan.cheap)
            else:
                best_u, best_cost = self._refine_joint(cand, best_u, best_cost, scan.cheap)
        if self.base_cost - best_cost < SKIP_FRACTION * self.base_cost:
            effect, calibration = self._unpack(cand, scan.start)
            return CandidateFit(cand, effect, calibration, None, 0.0, 0.0, 1.0, 1.0,
                                scan.evaluations + self.model.evaluations - start_evals,
                                skipped=f"no fitted value improves the fit by {100 * SKIP_FRACTION:g} %")
        effect, calibration = self._unpack(cand, best_u)
        ev = evaluate(self.model, (*self.state.effects, effect), calibration)
        return CandidateFit(cand, effect, calibration, ev, self.scorer.delta_bic(ev, cand.n_params),
                            self.scorer.holdout_log_ratio(ev), self.scorer.relative(ev, FIT),
                            self.scorer.relative(ev, HOLDOUT),
                            scan.evaluations + self.model.evaluations - start_evals,
                            polished=polish, floor_significance=self.scorer.floor_significance(ev))

    def fit(self, cand: Candidate) -> CandidateFit:
        return self.finish(self.scan(cand), True)

    def refine_finalist(self, fit: CandidateFit) -> CandidateFit:
        """The selected candidate's one parameter, searched further with finer steps (FINAL_STEPS halvings from
        FINAL_STEP of the unit range, up to FINAL_MOVES moves at each): an expensive candidate's pattern search
        stops at a resolution a very sensitive parameter (a bulk modulus under valve drive: 74x the floor at half
        the value) still shows."""
        cand = fit.candidate
        if len(cand.dimensions) != 1 or self.calibration_dims or fit.evaluation is None:
            return fit
        (d,) = cand.dimensions
        start_evals = self.model.evaluations
        x = d.to_unit(fit.effect.value(d.key))
        best = self._cost(cand, np.array([x]))
        h = FINAL_STEP
        for _ in range(FINAL_STEPS):
            # keep stepping at this size while the cost falls (a coarse pattern search can stop several steps
            # away: joint damping 115 for a true 100 N m s/rad left 148x the floor), then halve
            for _move in range(FINAL_MOVES):
                moved = False
                for trial in (x - h, x + h):
                    if 0.0 <= trial <= 1.0:
                        c = self._cost(cand, np.array([trial]))
                        if c < best:
                            x, best, moved = trial, c, True
                            break
                if not moved:
                    break
            h *= 0.5
        effect = cand.effect([d.from_unit(x)])
        if effect == fit.effect:
            return fit
        ev = evaluate(self.model, (*self.state.effects, effect), self.state.calibration)
        out = CandidateFit(cand, effect, dict(self.state.calibration), ev, self.scorer.delta_bic(ev, cand.n_params),
                           self.scorer.holdout_log_ratio(ev), self.scorer.relative(ev, FIT),
                           self.scorer.relative(ev, HOLDOUT), fit.evaluations + self.model.evaluations - start_evals,
                           floor_significance=self.scorer.floor_significance(ev))
        return out if out.score <= fit.score else fit


@dataclass
class Scan:
    candidate: Candidate
    start: np.ndarray
    scanned: list[tuple[float, float]]
    best_u: np.ndarray
    best_cost: float
    cheap: bool
    evaluations: int


def fit_all(fitter: CandidateFitter, candidates: list[Candidate], progress=None) -> list[CandidateFit]:
    """Scan every candidate; fit locally every cheap one, the POLISH_TOP expensive ones that scanned best and the
    POLISH_PER_SOURCE best of each source (the others keep their best scan point: they are far behind). The
    sources scan differently (a parameter starts at its checked linearised estimate, an extension at coarse
    doubling steps), so the best scanned overall can all come from one source while another's true cause sits
    between two of its scan points."""
    scans = []
    for cand in candidates:
        scans.append(fitter.scan(cand))
    expensive = sorted((sc for sc in scans if not sc.cheap), key=lambda sc: (sc.best_cost, sc.candidate.label))
    polish = {id(sc) for sc in expensive[:POLISH_TOP]} | {id(sc) for sc in scans if sc.cheap}
    for source in dict.fromkeys(sc.candidate.source for sc in expensive):
        polish |= {id(sc) for sc in [x for x in expensive if x.candidate.source == source][:POLISH_PER_SOURCE]}
    # the parameter source proposes only the few it checked with the model: each is fitted
    polish |= {id(sc) for sc in expensive if sc.candidate.source == "parameters"}
    fits = []
    for sc in scans:
        fits.append(fitter.finish(sc, id(sc) in polish))
        if progress:
            progress(sc.candidate.label)
    return fits


def mark_equivalents(fits: list[CandidateFit], model: SessionModel, weights: Mapping[str, float]) -> None:
    """Candidates whose fitted models predict (nearly) the same: the data cannot tell them apart."""
    usable = [f for f in fits if f.evaluation is not None and not f.skipped]
    vectors = {f.label: _normalised(f.evaluation, weights) for f in usable}
    n_signals = max(len(model.signals), 1)
    for f in usable:
        for g in usable:
            if g is f:
                continue
            a, b = vectors[f.label], vectors[g.label]
            if a.size != b.size or a.size == 0:
                continue
            # normalised residuals: the current model's mean square is 1 per signal
            diff = math.sqrt(float(np.sum((a - b) ** 2)) / n_signals)
            if diff < EQUIVALENT and abs(f.relative_fit - g.relative_fit) < EQUIVALENT:
                f.equivalent_to.append(g.label)


def rank(fits: list[CandidateFit]) -> list[CandidateFit]:
    return sorted(fits, key=CandidateFit.sort_key)


@dataclass
class Round:
    state: State
    diagnostics: dict
    fits: list[CandidateFit]
    selected: CandidateFit | None
    proposals: list = field(default_factory=list)        # sources.Proposal of each source
    adequacy: dict = field(default_factory=dict)         # part -> {signal: assessment} of the state
    choice: list[str] = field(default_factory=list)      # why the selection is what it is (one line each)
    floors: dict = field(default_factory=dict)           # part -> {signal: NoiseFloor}


@dataclass
class SearchContext:
    """What the sources share over a search: the noise floors, a cache (the parameter screen), progress."""

    floors: dict                              # part -> {signal: NoiseFloor}
    cache: dict = field(default_factory=dict)
    progress: Callable[[str], None] | None = None


def calibrate_base(model: SessionModel, effects: tuple[Effect, ...] = ()) -> dict[str, float]:
    """Fit the base model's calibrated parameters alone (no candidate) on the fit data."""
    from scipy.optimize import least_squares

    dims = model.calibration_dimensions
    if not dims:
        return {}
    start = dict(model.calibration_start)
    first = evaluate(model, effects, start)
    weights = {s: 1.0 / max(v, RSS_FLOOR) for s, v in first.rss(FIT).items()}

    size = _normalised(first, weights).size

    def vector(u):
        calibration = {d.key: d.from_unit(x) for d, x in zip(dims, u)}
        try:
            records = model.predict(effects, calibration, FIT)
        except model_rejects():
            return rejected_vector(size)
        vec = _normalised(Evaluation((), {}, records, [], model.signals), weights)
        return vec if vec.size == size and np.all(np.isfinite(vec)) else rejected_vector(size)

    u0 = np.clip([d.to_unit(start[d.key]) for d in dims], 1e-9, 1 - 1e-9)
    res = least_squares(vector, u0, bounds=(0.0, 1.0), diff_step=1e-4, method="trf", max_nfev=200)
    return {d.key: d.from_unit(x) for d, x in zip(dims, res.x)}


# ---- stepwise selection with joint refits -------------------------------------------------------------------
# Plain forward selection adds one effect at a time and keeps the ones selected before at their values. When two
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


def residual_floors(model: SessionModel, evaluation: Evaluation) -> dict:
    """Noise floors from the residual's own high-frequency part, for a session model without a replay."""
    from ..compare.noise_floor import NoiseFloor, white_noise_std

    out = {}
    for part in (FIT, HOLDOUT):
        out[part] = {}
        for s in model.signals:
            values = [white_noise_std(r.residual(s)) for r in evaluation.records(part) if r.residual(s).size > 16]
            std = float(np.sqrt(np.mean(np.square(values)))) if values else math.nan
            out[part][s] = NoiseFloor(std, "high-frequency")
    return out


def assess_state(model: SessionModel, state: State, floors: dict) -> dict:
    """{part: {signal: assessment}} of a state's residual (adequacy.py)."""
    from .adequacy import assess

    return {part: assess(state.evaluation.records(part), model.variables(part, state.evaluation.records(part)),
                         model.signals, floors[part]) for part in (FIT, HOLDOUT)}


def run_search(model: SessionModel, max_effects: int = 1, progress: Callable[[str], None] | None = None,
               open_world: bool = True) -> tuple[State, list[Round]]:
    """Forward selection (search.py) over the candidates of every source (sources/), whose rounds also try each
    round's best candidate jointly with the selected effects and with the last selected one replaced by its
    alternatives (see the note above). `open_world` False: the catalogue only."""
    from .diagnostics import diagnose
    from .plausibility import annotate, choose
    from .sources import catalogue, propose_all

    calibration = calibrate_base(model)
    state = State((), calibration, evaluate(model, (), calibration))
    floors = model.noise_floors() if hasattr(model, "noise_floors") else residual_floors(model, state.evaluation)
    context = SearchContext(floors, {}, progress)
    by_label: dict[str, Candidate] = {}
    rounds: list[Round] = []
    alternatives: list[tuple[Candidate, Effect]] = []
    for _ in range(max_effects):
        diagnostics = diagnose(state.evaluation.fit, model.variables(FIT, state.evaluation.fit), model.signals)
        adequacy = assess_state(model, state, floors)
        scorer = Scorer(state.evaluation, floors)
        fitter = CandidateFitter(model, state, scorer, diagnostics)
        proposals = propose_all(model, state, context) if open_world else [catalogue.propose(model, state, context)]
        selected_names = {e.name for e in state.effects}
        candidates = []
        for proposal in proposals:
            for c in proposal.candidates:
                if c.name not in selected_names and c.label not in {x.label for x in candidates}:
                    candidates.append(c)
        by_label.update({c.label: c for c in candidates})
        fits = rank(fit_all(fitter, candidates, progress))
        lead = next((f for f in fits if not f.skipped and f.evaluation is not None and f.candidate.selectable), None)
        if lead is not None and state.effects:
            base = [(by_label[e.label], e) for e in state.effects]
            k = lead.candidate.n_params
            variants = [joint_fit(model, state, scorer, [*base, (lead.candidate, lead.effect)], lead.calibration, k)]
            last = state.effects[-1]
            for alt_cand, alt_effect in alternatives:
                if alt_cand.name == lead.candidate.name and alt_cand.signal == lead.candidate.signal:
                    continue
                members = [*base[:-1], (alt_cand, alt_effect), (lead.candidate, lead.effect)]
                added = k + alt_cand.n_params - by_label[last.label].n_params
                variants.append(joint_fit(model, state, scorer, members, lead.calibration, added, last.label))
            if progress:
                progress(f"{lead.label} (joint)")
            fits = rank([*fits, *(v for v in variants if v is not None)])
        mark_equivalents(fits, model, scorer.weights())
        annotate(fits, model, state, scorer)
        best, choice = choose(fits)
        if best is not None and not isinstance(best, JointFit) and not model.is_cheap(best.candidate):
            finer = fitter.refine_finalist(best)
            if finer is not best:
                finer.equivalent_to = list(best.equivalent_to)
                annotate([finer], model, state, scorer)
                if finer.eligible():
                    fits = [finer if f is best else f for f in fits]
                    best = finer
        rounds.append(Round(state, diagnostics, fits, best, proposals, adequacy, choice, floors))
        if best is None:
            break
        alternatives = _alternatives(model, state, scorer, fits, best, by_label) \
            if len(rounds) < max_effects else []
        state = State(_effects_of(best, state), best.calibration, best.evaluation)
    return state, rounds
