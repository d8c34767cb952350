"""Fit, score, rank and select candidate effects (forward selection), one loop for every source's candidates.

Each round asks every source (sources/: the catalogue, the model's parameters, structure switches, the
residual model) for candidates on top of the current model, fits and scores them alike, and selects by the
margins below and plausibility.choose (plausible sizes, not winning only on the fit profile's excitation, a
model change); the selected expensive candidate is searched once more with finer steps (refine_finalist).
Every round's residual is assessed against the session's noise floor (adequacy.py): the verdict before and
after. Besides the two margins below, a candidate's held-out gain must stand above the noise floor's own
uncertainty (Scorer.floor_significance): a replay whose drift is as large as its floor gains little evidence
from a lucky fit.

Scores (delta_bic, holdout_log_ratio, score = their sum, relative_fit / relative_holdout, floor_significance) are
scoring.py's; the joint refits of the stepwise selection stepwise.py's.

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
from .scoring import (FLOOR_SIGMA, REJECTED_RESIDUAL, RSS_FLOOR, SCORE_DECIMALS, CandidateFit,  # noqa: F401
                      Evaluation, Scorer, State, _normalised, effective_counts, error_table, evaluate, rank_key,
                      rejected_vector)
from .selection import BIC_MARGIN, HOLDOUT_MARGIN, model_rejects  # noqa: F401 (the rules, re-exported)
from .session import FIT, HOLDOUT, SessionModel
from .equivalence import EQUIVALENT, mark_equivalents, same_term_pairs  # noqa: F401 (re-exported)
from .stepwise import JointFit, _alternatives, _effects_of, joint_fit  # noqa: F401 (re-exported)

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
RUNNERS_UP = 3                 # passing candidates of a round (other sources than the winner's) refitted jointly next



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
    same_term: list = field(default_factory=list)        # equivalence.same_term_pairs of the leading candidates
    stopped: str = ""                                    # why no further round was run after this one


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


def _below_resolution(model: SessionModel, fit: CandidateFit) -> str:
    """Why a sensor delay or lag shorter than the record's sample period is no finding ("" if it is longer): below
    the data's time resolution it is the conditioning's phase (filters, differentiators), not a sensor's."""
    period = model.sample_period() if hasattr(model, "sample_period") else 0.0
    if fit.candidate.name not in ("sensor_delay", "sensor_lag") or not period > 0.0:
        return ""
    (key,) = fit.effect.params
    value = abs(fit.effect.value(key))
    return (f"its {key} {1e3 * value:.3g} ms is below the record's sample period {1e3 * period:.3g} ms (the "
            f"conditioning's phase)") if value < period else ""


def run_search(model: SessionModel, max_effects: int = 1, progress: Callable[[str], None] | None = None,
               open_world: bool = True) -> tuple[State, list[Round]]:
    """Forward selection (search.py) over the candidates of every source (sources/), whose rounds also try each
    round's best candidate jointly with the selected effects and with the last selected one replaced by its
    alternatives (see the note above). `open_world` False: the catalogue only."""
    from .adequacy import NEAR_FLOOR, adequate, verdict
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
    runners_up: list[tuple[Candidate, Effect]] = []
    for _ in range(max_effects):
        adequacy = assess_state(model, state, floors)
        explained = verdict(adequacy[FIT], bool(state.effects))
        if explained["verdict"] == "explained" and rounds:
            # stop at the floor: --max-effects is a cap, and what is left is noise (any further "gain" fits it)
            rounds[-1].stopped = (f"stopped: with {', '.join(e.label for e in state.effects)} the model is explained "
                                  f"({explained['text'].removeprefix('explained: ')}): nothing more is selected")
            rounds[-1].choice.append(rounds[-1].stopped)
            break
        diagnostics = diagnose(state.evaluation.fit, model.variables(FIT, state.evaluation.fit), model.signals)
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
            # the last round's runners-up, refitted with the selected effects free: the winner may have absorbed
            # their share (a softer LuGre bristle takes up most of a force sensor's lag at the reversals)
            for cand, effect in runners_up:
                # (where an evaluation is cheap: each joint refit costs JOINT_NFEV of them)
                if cand.label != lead.candidate.label and cand.name not in selected_names and \
                        all(model.is_cheap(c) for c, _ in [*base, (cand, effect)]):
                    variants.append(joint_fit(model, state, scorer, [*base, (cand, effect)], state.calibration,
                                              cand.n_params))
            if progress:
                progress(f"{lead.label} (joint)")
            fits = rank([*fits, *(v for v in variants if v is not None)])
        mark_equivalents(fits, model, scorer.weights(), state)
        annotate(fits, model, state, scorer)
        if explained["verdict"] == "explained":
            # the current model is already at the floor: report the candidates, select none (not even a plausible
            # one: its gain is a fit of the noise)
            best, choice = None, [f"the current model is explained ({explained['text'].removeprefix('explained: ')})"
                                  f": nothing is selected"]
        else:
            best, choice = choose(fits)
            if best is not None and adequate(adequacy[FIT]):
                why = "its size is implausible" if best.implausible else _below_resolution(model, best)
                if why:
                    choice.append(f"{best.label} is not selected: {why}, and the current model is adequate (within "
                                  f"{NEAR_FLOOR:g}x the noise floor)")
                    best = None
        if best is not None and not isinstance(best, JointFit) and not model.is_cheap(best.candidate):
            finer = fitter.refine_finalist(best)
            if finer is not best:
                finer.equivalent_to = list(best.equivalent_to)
                annotate([finer], model, state, scorer)
                if finer.eligible():
                    fits = [finer if f is best else f for f in fits]
                    best = finer
        same_term = same_term_pairs(fits, model, best)
        choice += [p["text"] for p in same_term]
        rounds.append(Round(state, diagnostics, fits, best, proposals, adequacy, choice, floors, same_term))
        if best is None:
            break
        alternatives = _alternatives(model, state, scorer, fits, best, by_label) \
            if len(rounds) < max_effects else []
        runners_up = [(f.candidate, f.effect) for f in fits if f is not best and f.passes() and f.candidate.selectable
                      and not isinstance(f, JointFit) and f.candidate.source != best.candidate.source][:RUNNERS_UP]
        state = State(_effects_of(best, state), best.calibration, best.evaluation)
    return state, rounds
