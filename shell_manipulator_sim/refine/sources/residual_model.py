"""A data-driven residual model: sparse regression of the residual over physically named regressors.

The session model supplies a library (`regressor_library()`: `Term`s, each a regressor with a name, the unit
of its coefficient and the effect it stands for) and the regressors' values on the compared samples. The
residual r = measured - predicted of the fit data is regressed on them by the lasso path with the Bayesian
information criterion choosing the support (scikit-learn's LassoLarsIC), on samples thinned to the noise's
correlation length (the criterion assumes independent samples; an 80 Hz-filtered force at 1 kHz has about
one per ten), then refitted by ordinary least squares on every sample. Each selected term is reported with its
coefficient in physical units and the effect it stands for (e.g. 6.31 kg x acceleration: the moving mass is
6.31 kg larger than the rig terms say); a term without a named effect is reported as "structure without a
named effect", never dropped.

Beside the session's library, terms built from the current model's own prediction F (any session with a position):
lagged inputs -- F(t - T) - F(t) (a delay of the compared channel, sensor_delay) and F - L_tau[F] (a first-order
lag, sensor_lag), T and tau a share of what the session supports -- and position harmonics at the residual's
strongest period along the stroke (periodic.py's scan), F sin(2 pi x / P) and F cos(2 pi x / P) (a friction
ripple, position_periodic_friction). Each is mapped to its effect like the library's terms.

The residual model is a candidate like the others (scored on the fit and held-out data alike) but it is not
selectable: it is no change of the physical model. Its named terms point the parameter source to the
parameters they stand for, which are then fitted as parameters.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..effects import RESIDUAL_MODEL, Candidate, Dimension
from ..session import FIT
from .proposal import Proposal

MAX_TERMS = 6
MIN_CONTRIBUTION = 0.5
NAME = "residual_model"


@dataclass(frozen=True)
class Term:
    name: str                 # regressor, e.g. "a" or "sign(v)"
    title: str                # what the regressor is
    unit: str                 # unit of its coefficient
    effect: str = ""          # the physical effect a non-zero coefficient stands for ("" = none named)
    parameter: str = ""       # the model parameter it maps to (parameter source key), if any
    per: str = ""             # the change it means, a format string of v = coefficient * scale
    scale: float = 1.0

    def describe(self, coefficient: float) -> str:
        head = f"{coefficient:+.4g} {self.unit} x {self.name}".replace(" 1 x", " x")
        if self.effect:
            return f"{head}: {self.effect}" + (f", {self.per.format(v=coefficient * self.scale)}" if self.per else "")
        return f"{head}: structure without a named effect ({self.title})"


def fit_terms(columns: dict[str, np.ndarray], residual: np.ndarray, thin: int, floor: float = 0.0
              ) -> tuple[list[str], np.ndarray, float]:
    """(selected names, OLS coefficients, share of var(r) explained) of the sparse regression (module text).
    A selected term whose contribution (RMS of coefficient x regressor) stays below MIN_CONTRIBUTION x the
    noise floor is dropped (the smallest first, then the rest refitted): the criterion counts thinned samples,
    but slow structure makes even those correlated, and a term the size of a fraction of the noise names
    nothing a rig engineer could check."""
    from sklearn.linear_model import LassoLarsIC

    names = [n for n, c in columns.items() if np.ptp(c) > 0.0]
    if not names or residual.size < 16:
        return [], np.zeros(0), 0.0
    X = np.column_stack([columns[n] for n in names])
    mean, scale = X.mean(axis=0), X.std(axis=0)
    scale[scale == 0.0] = 1.0
    Z = (X - mean) / scale
    rows = slice(None, None, max(int(thin), 1))
    r = residual - residual.mean()
    model = LassoLarsIC(criterion="bic", fit_intercept=False, max_iter=4 * len(names))
    model.fit(Z[rows], r[rows])
    order = np.argsort(-np.abs(model.coef_))
    chosen = [names[i] for i in order if model.coef_[i] != 0.0][:MAX_TERMS]
    while chosen:
        A = np.column_stack([columns[n] for n in chosen])
        coef, *_ = np.linalg.lstsq(A, residual, rcond=None)
        sizes = np.sqrt(np.mean((A * coef) ** 2, axis=0))
        smallest = int(np.argmin(sizes))
        if sizes[smallest] >= MIN_CONTRIBUTION * floor:
            break
        chosen.pop(smallest)
    if not chosen:
        return [], np.zeros(0), 0.0
    fitted = A @ coef
    total = float(np.sum((residual - residual.mean()) ** 2))
    share = 1.0 - float(np.sum((residual - fitted) ** 2)) / total if total > 0 else 0.0
    return chosen, coef, max(share, 0.0)


def model_form_terms(model, state, signal: str) -> tuple[list[Term], dict[str, np.ndarray]]:
    """Lagged inputs and position harmonics of the current prediction (module text): (terms, columns)."""
    from ...measure.transforms import first_order_lag
    from .periodic import scan_periods

    records = state.evaluation.fit
    if not records or any(r.predicted[signal].size < 8 for r in records):
        return [], {}
    reach = float(model.delay_reach()) if hasattr(model, "delay_reach") else 0.05
    shift, tau = 0.5 * reach, 0.25 * reach
    lagged, low = [], []
    for rec in records:
        t, f = rec.time(signal), rec.predicted[signal]
        lagged.append(np.interp(t - shift, t, f) - f)
        low.append(f - first_order_lag(t, f, tau))
    terms = [Term(f"F(t-{1e3 * shift:.0f} ms)-F", f"the prediction {1e3 * shift:.0f} ms earlier minus now", "1",
                  "a delay of the compared channel (sensor_delay)", "", "about {v:+.3g} of a "
                  f"{1e3 * shift:.0f} ms delay"),
             Term(f"F-L{1e3 * tau:.0f}ms[F]", f"the prediction minus its {1e3 * tau:.0f} ms first-order lag", "1",
                  "a first-order lag of the compared channel (sensor_lag)", "", "about {v:+.3g} of a "
                  f"{1e3 * tau:.0f} ms lag")]
    columns = {terms[0].name: np.concatenate(lagged), terms[1].name: np.concatenate(low)}
    variables = model.variables(FIT, records)
    if variables and all("position" in v and v["position"].size == r.predicted[signal].size
                         for v, r in zip(variables, records)):
        x = np.concatenate([v["position"] for v in variables])
        pred = np.concatenate([r.predicted[signal] for r in records])
        residual = np.concatenate([r.residual(signal) for r in records])
        steps = [float(np.median(np.abs(np.diff(v["position"])))) for v in variables if v["position"].size > 1]
        found = scan_periods(x, residual - residual.mean(), pred, float(np.median(steps)) if steps else 0.0)
        if found:
            mm = 1e3 * found["period"]
            w = 2.0 * np.pi * x / found["period"]
            for name, col in ((f"F sin(2 pi x/{mm:.3g} mm)", pred * np.sin(w)),
                              (f"F cos(2 pi x/{mm:.3g} mm)", pred * np.cos(w))):
                terms.append(Term(name, f"the prediction times a harmonic of the position, period {mm:.3g} mm",
                                  "1", f"friction ripple along the stroke, period {mm:.3g} mm "
                                  "(position_periodic_friction)", "", "relative amplitude {v:+.3g}"))
                columns[name] = col
    return terms, columns


def propose(model, state, context) -> Proposal:
    library = getattr(model, "regressor_library", None)
    if library is None:
        why = getattr(model, "residual_model_note", "this kind of session has no regressor library")
        return Proposal(RESIDUAL_MODEL, notes=[f"residual model: not offered: {why}"])
    terms = {t.name: t for t in library()}
    if len(model.signals) != 1:
        return Proposal(RESIDUAL_MODEL, notes=["residual model: one compared signal only"])
    (signal,) = model.signals
    columns = model.regressors(FIT, state)
    extra_terms, extra_columns = model_form_terms(model, state, signal)
    terms.update({t.name: t for t in extra_terms})
    columns = {**columns, **extra_columns}
    residual = np.concatenate([r.residual(signal) for r in state.evaluation.fit])
    floor = context.floors[FIT][signal]
    thin = max(1, int(round(1.0 / max(floor.effective_fraction, 1e-3))))
    chosen, coef, share = fit_terms(columns, residual, thin, floor.rms)
    if not chosen:
        return Proposal(RESIDUAL_MODEL, report={"terms": [], "explained": 0.0},
                        notes=["residual model: no term selected (the residual has no structure the library names)"])
    rows, dims, causes, scored = [], [], [], []
    library_names = set(columns) - set(extra_columns)
    for name, c in zip(chosen, coef):
        t = terms[name]
        rows.append({"term": name, "coefficient": float(c), "unit": t.unit, "effect": t.effect or None,
                     "parameter": t.parameter or None, "text": t.describe(float(c))})
        if t.parameter:
            causes.append(t.parameter)
        if name in library_names:
            # (the prediction-built terms are named here; the scored candidate holds the session's own terms, which
            # its prediction can add)
            span = max(4.0 * abs(float(c)), 1e-12)
            dims.append(Dimension(name, -span, span, 0.0))
            scored.append((name, float(c)))
    unnamed = [r["term"] for r in rows if not r["effect"]]
    cands = []
    if scored:
        cands.append(Candidate(NAME, tuple(dims), "", RESIDUAL_MODEL, title="data-driven residual model: " +
                               " ".join(f"{c:+.3g} {terms[n].unit} x {n}" for n, c in scored),
                               units=tuple((n, terms[n].unit) for n, _ in scored), causes=tuple(causes),
                               seeds=(tuple(c for _, c in scored),), selectable=False))
    notes = [f"residual model ({100 * share:.0f} % of the residual variance): " + "; ".join(r["text"] for r in rows)]
    if unnamed:
        from ..adequacy import structure_text

        notes.append(f"residual model: structure without a named effect: {', '.join(unnamed)}; "
                     + structure_text(state.evaluation.fit, model.variables(FIT, state.evaluation.fit), signal))
    report = {"terms": rows, "explained": share, "thinned_by": thin, "library": sorted(terms),
              "parameters": sorted(set(causes)), "unnamed": unnamed}
    return Proposal(RESIDUAL_MODEL, cands, report, notes)
