"""Every numeric parameter of the current model as a candidate: screen, linearised fit, nonlinear fit.

The session model lists its parameters (`parameter_space()`: the rig file's numeric parameters the session's
model uses, and a friction session's rig terms), each a `ParameterSpec` with its unit, a physical title, a
family, fit bounds (log scale for moduli, stiffnesses, coefficients and other positive quantities spanning
decades), a probe value and the range a rig engineer would call plausible.

1. Screen (once per session, at the base model): one model evaluation per parameter at its probe value gives
   its finite-difference sensitivity column S_j (each compared signal divided by its noise floor, so every
   column is in units of the noise). Cost: one prediction per parameter (milliseconds in a friction session,
   a replay in a luffing session).
2. Linearised fit (every round, free): the residual r (same normalisation) projected on each column,
   beta_j = S_j.r / S_j.S_j, explains the share (S_j.r)^2 / (S_j.S_j r.r) of it; beta_j gives the first
   estimate of the parameter. The best pair is the 2-D least-squares fit of the best columns.
3. Observability: a parameter whose plausible change moves no compared signal by its noise floor (RMS of
   S_j times the plausible change below 1) cannot be seen in these data; per family the report says so
   ("hydraulic chambers: not observable ... use --drive valve").
4. Confounded groups: parameters whose columns are nearly collinear (|cos| >= CONFOUNDED) change the
   prediction alike; the data cannot separate them, so one member is fitted and the group is named with it.
5. The best TOP groups (by linearised share) and the best pair become candidates, seeded at their linearised
   estimates; search.py fits them nonlinearly like every other candidate (bounded 1-D search, least squares
   for the pair) and scores them alike.
"""
from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

import numpy as np

from ..effects import PARAMETER, Candidate, Dimension, Effect
from ..session import FIT
from .proposal import Proposal

TOP = 4                    # parameters fitted nonlinearly per round
PRECHECK = 10              # parameters whose linearised estimate is evaluated with the model first
STRONG = 6                 # strongly acting parameters whose linearisation explains little: checked at their
                           # plausible ends
PAIR_POOL = 6              # pairs are formed from this many best parameters
PAIR_GAIN = 0.10           # a pair is fitted if it explains this much more of the residual variance than its best member
CONFOUNDED = 0.995         # |cos| of two sensitivity columns above which the data cannot separate them
VISIBLE = 1.0              # a plausible change must move a compared signal by this many noise floors (RMS)
MIN_EXPLAINED = 1e-3       # columns explaining less of the residual than this are not fitted
OTHER_GROUPS = 2           # confounded groups beyond the best ones whose best member is checked and fitted too


@dataclass(frozen=True)
class ParameterSpec:
    key: str                       # dotted rig-file key (vector element as key[i]) or rig_terms.<name>
    value: float                   # current value
    unit: str
    title: str                     # what it is, for a rig engineer
    family: str
    log: bool
    lower: float                   # fit bounds
    upper: float
    probe: float                   # value of the finite-difference probe
    plausible: tuple[float, float]

    def coordinate(self, value: float) -> float:
        """Fit coordinate of a value: ln(value / current) on a log scale, value - current otherwise."""
        return math.log(value / self.value) if self.log else value - self.value

    def from_coordinate(self, c: float) -> float:
        v = self.value * math.exp(min(max(c, -50.0), 50.0)) if self.log else self.value + c
        return min(max(v, self.lower), self.upper)

    def plausible_step(self) -> float:
        """The larger plausible change, in the fit coordinate."""
        return max(abs(self.coordinate(self.plausible[0])), abs(self.coordinate(self.plausible[1])))

    def dimension(self) -> Dimension:
        return Dimension(self.key, self.lower, self.upper, self.value, self.log)


# known constants -> their relative handbook scatter (the plausible range; see docs/plausibility.md)
KNOWN_CONSTANTS = {"density": 0.03, "oil_density": 0.03, "youngs_modulus": 0.05, "shear_modulus": 0.05,
                   "poisson_ratio": 0.1, "gravity": 0.005}


# ---- classification: bounds, probe and plausible range from the unit and the key --------------------------------
def spec_for(key: str, value: float, unit: str, title: str, family: str, scale: float | None = None,
             limits: tuple[float | None, float | None] = (None, None)) -> ParameterSpec | None:
    """The spec of one parameter (None if it cannot be varied sensibly: a zero with no scale). `scale` sets the
    range of a parameter whose current value is zero; `limits` are the rig file's own (lower, upper)."""
    v = float(value)
    name = key.rsplit(".", 1)[-1]
    if v == 0.0:
        if not scale:
            return None
        log, lower, upper, probe, plaus = False, -scale, scale, 0.02 * scale, (-0.1 * scale, 0.1 * scale)
    elif name in KNOWN_CONSTANTS and v > 0:
        # a material or physical constant the rig file states from handbooks: searched as widely as any positive
        # parameter, plausible only within its handbook scatter (steel density 7750-8050 kg/m^3: a fitted +14 % is
        # another cause in disguise)
        log, lower, upper, probe = True, v / 10.0, 10.0 * v, 1.2 * v
        plaus = ((1.0 - KNOWN_CONSTANTS[name]) * v, (1.0 + KNOWN_CONSTANTS[name]) * v)
        if name == "poisson_ratio":
            log, lower, upper, probe = False, v / 4.0, min(0.5, 2.0 * v), 1.05 * v
    elif unit in ("kg", "kg*m^2"):
        log, lower, upper, probe, plaus = True, 0.2 * v, 5.0 * v, 1.05 * v, (0.7 * v, 1.3 * v)
    elif unit == "m" and abs(v) < 1e-3:
        log, lower, upper, probe, plaus = True, v / 10.0, 10.0 * v, 1.2 * v, (v / 3.0, 3.0 * v)
    elif unit == "m":
        span = 0.05 if ("position" in name or "attachment" in name or v < 0) else min(0.05, 0.8 * abs(v))
        step = max(0.002, min(0.01, 0.1 * abs(v)))
        log, lower, upper, probe, plaus = False, v - span, v + span, v + 0.001, (v - step, v + step)
    elif unit == "m^2":
        log, lower, upper, probe, plaus = False, 0.7 * v, 1.3 * v, 1.01 * v, (0.95 * v, 1.05 * v)
    elif unit == "N" and v > 0:
        log, lower, upper, probe, plaus = True, v / 5.0, 5.0 * v, 1.05 * v, (v / 2.0, 2.0 * v)
    elif "measured_forces" in key:
        # the gain of a measured force channel: a calibration error of a few per cent
        lower, upper = sorted((0.7 * v, 1.3 * v))
        log, probe, plaus = False, 1.01 * v, tuple(sorted((0.95 * v, 1.05 * v)))
    elif unit == "1" and 0.0 < v < 1.0:
        upper = min(1.0, 2.0 * v) if v >= 0.5 else min(0.95, 4.0 * v)
        probe = 1.05 * v if 1.05 * v < upper else 0.95 * v
        log, lower, plaus = False, v / 4.0, (0.7 * v, min(1.3 * v, upper))
    elif unit == "1":
        log, lower, upper, probe, plaus = False, 0.25 * v, 4.0 * v, 1.05 * v, (0.5 * v, 2.0 * v)
    elif unit == "Pa" and "pressure" in name:
        log, lower, upper, probe, plaus = False, 0.5 * v, 1.5 * v, 1.05 * v, (0.8 * v, 1.2 * v)
    elif unit == "rad":
        log, lower, upper, probe, plaus = False, v - 0.3, v + 0.3, v + 0.005, (v - 0.05, v + 0.05)
    elif v > 0:
        # moduli, stiffnesses, damping and leakage coefficients, time constants, flows, frequencies
        log, lower, upper, probe, plaus = True, v / 10.0, 10.0 * v, 1.2 * v, (v / 3.0, 3.0 * v)
    else:
        log, lower, upper, probe, plaus = False, 2.0 * v, 0.0, 1.05 * v, (1.3 * v, 0.7 * v)
    lo, hi = limits
    if lo is not None:
        lower = max(lower, lo)
    if hi is not None:
        upper = min(upper, hi)
    if log and lower <= 0.0:
        lower = v / 10.0
    if not lower < upper:
        return None
    probe = min(max(probe, lower), upper)
    if probe == v:
        return None
    plaus = (max(min(plaus), lower), min(max(plaus), upper))
    return ParameterSpec(key, v, unit, title, family, log, float(lower), float(upper), float(probe), plaus)


def field_limits(obj, dotted: str) -> tuple[tuple[float | None, float | None], str, str]:
    """((lower, upper), unit, doc) of a rig-file field from its spec() metadata (gt/ge/lt/le)."""
    import dataclasses

    parts = dotted.split(".")
    for part in parts[:-1]:
        obj = getattr(obj, part)
    for f in dataclasses.fields(obj):
        if f.name == parts[-1]:
            m = f.metadata
            lower = m.get("ge") if m.get("ge") is not None else m.get("gt")
            upper = m.get("le") if m.get("le") is not None else m.get("lt")
            if m.get("gt") is not None and lower is not None:
                lower = lower + max(abs(lower) * 1e-9, 1e-300)
            if m.get("lt") is not None and upper is not None:
                upper = upper - max(abs(upper) * 1e-9, 1e-300)
            return (lower, upper), m.get("unit", ""), m.get("doc", "")
    return (None, None), "", ""


def rig_file_specs(params, keys: Iterable[str], titles: Mapping[str, str], family_of,
                   scales: Mapping[str, float] | None = None) -> list[ParameterSpec]:
    """Specs of rig-file parameters by dotted key (a vector expands to key[i] elements)."""
    from ..effects import rig_value

    out = []
    for key in keys:
        value = rig_value(params, key)
        limits, unit, doc = field_limits(params, key)
        elements = [(f"{key}[{i}]", x) for i, x in enumerate(value)] if isinstance(value, tuple) else [(key, value)]
        for k, x in elements:
            if isinstance(x, bool) or not isinstance(x, (int, float)):
                continue
            title = titles.get(k) or titles.get(key) or doc or key.rsplit(".", 1)[-1].replace("_", " ")
            spec = spec_for(k, x, unit, title, family_of(k), (scales or {}).get(k), limits)
            if spec is not None:
                out.append(spec)
    return out


# ---- the screen ----------------------------------------------------------------------------------------------
@dataclass
class Screen:
    """Sensitivity columns of the parameters at the base model (computed once per session)."""

    specs: list[ParameterSpec]
    columns: np.ndarray                    # (n_samples, n_params): d(prediction / floor) / d(coordinate)
    signal_slices: dict[str, slice]        # rows of each compared signal
    errors: dict[str, str] = field(default_factory=dict)   # key -> why it could not be probed
    evaluations: int = 0

    def effect_at_plausible(self) -> np.ndarray:
        """(n_params, n_signals): RMS change of each signal, in noise floors, at the plausible change."""
        out = np.zeros((len(self.specs), len(self.signal_slices)))
        for j, spec in enumerate(self.specs):
            step = spec.plausible_step()
            for i, sl in enumerate(self.signal_slices.values()):
                col = self.columns[sl, j] * step
                out[j, i] = float(np.sqrt(np.mean(col * col))) if col.size else 0.0
        return out


def _stack(records, signals, floors) -> np.ndarray:
    """-(residual) / floor of every compared signal, stacked: its change with a parameter is the column (a
    parameter can move the prediction or, in a force balance, the measured side)."""
    return np.concatenate([np.concatenate([r.predicted[s] - r.measured[s] for r in records]) / floors[s]
                           for s in signals])


def _residual_stack(records, signals, floors) -> np.ndarray:
    return np.concatenate([np.concatenate([r.residual(s) for r in records]) / floors[s] for s in signals])


def compute_screen(model, state, floors: Mapping[str, float], progress=None) -> Screen:
    from ..selection import model_rejects

    specs = list(model.parameter_space())
    base = _stack(state.evaluation.fit, model.signals, floors)
    sizes = [sum(r.predicted[s].size for r in state.evaluation.fit) for s in model.signals]
    bounds = np.cumsum([0, *sizes])
    slices = {s: slice(int(bounds[i]), int(bounds[i + 1])) for i, s in enumerate(model.signals)}
    columns = np.zeros((base.size, len(specs)))
    errors: dict[str, str] = {}
    start = model.evaluations
    for j, spec in enumerate(specs):
        effect = Effect(spec.key, ((spec.key, spec.probe),), source=PARAMETER)
        try:
            records = model.predict((*state.effects, effect), state.calibration, FIT)
        except model_rejects() as exc:
            errors[spec.key] = f"the model rejects {spec.key} = {spec.probe:.4g}: {exc}"
            continue
        moved = _stack(records, model.signals, floors)
        if moved.size != base.size or not np.all(np.isfinite(moved)):
            errors[spec.key] = "the probe's prediction is not finite"
            continue
        columns[:, j] = (moved - base) / spec.coordinate(spec.probe)
        if progress:
            progress(f"screen {spec.key}")
    return Screen(specs, columns, slices, errors, model.evaluations - start)


def _groups(screen: Screen, visible: np.ndarray, order: list[int]) -> list[list[int]]:
    """Confounded groups among the visible columns: in `order` (best-explaining first) each parameter joins the
    first group whose leader's column it matches (|cos| >= CONFOUNDED), else leads a group of its own. (No
    chaining: near-collinear pairs need not make a transitive family.)"""
    norms = {j: float(np.linalg.norm(screen.columns[:, j])) for j in order}
    groups: list[list[int]] = []
    for j in order:
        if not visible[j]:
            continue
        for g in groups:
            lead = g[0]
            if norms[j] > 0 and norms[lead] > 0:
                cos = float(screen.columns[:, j] @ screen.columns[:, lead]) / (norms[j] * norms[lead])
                if abs(cos) >= CONFOUNDED:
                    g.append(j)
                    break
        else:
            groups.append([j])
    return groups


def linearised(screen: Screen, residual: np.ndarray) -> list[dict]:
    """Per parameter: the share of the residual its column explains and the value the linearised fit gives."""
    rr = float(residual @ residual)
    out = []
    for j, spec in enumerate(screen.specs):
        col = screen.columns[:, j]
        ss = float(col @ col)
        if ss <= 0.0 or rr <= 0.0:
            out.append({"explained": 0.0, "estimate": spec.value, "coordinate": 0.0})
            continue
        sr = float(col @ residual)
        beta = sr / ss
        out.append({"explained": sr * sr / (ss * rr), "estimate": spec.from_coordinate(beta), "coordinate": beta})
    return out


def _checked(model, state, context, spec: ParameterSpec, coordinates, floors, halves: bool = True
             ) -> tuple[float, float]:
    """(normalised cost, value) of the best of the given coordinates (and half of each), by the model."""
    from ..selection import model_rejects

    best = (math.inf, spec.value)
    points = [f * c for c in coordinates for f in ((1.0, 0.5) if halves else (1.0,))]
    for coordinate in points:
        value = spec.from_coordinate(coordinate)
        if value == spec.value:
            continue
        effect = Effect(spec.key, ((spec.key, value),), source=PARAMETER)
        try:
            records = model.predict((*state.effects, effect), state.calibration, FIT)
        except model_rejects():
            continue
        r = _residual_stack(records, model.signals, floors)
        cost = float(r @ r)
        if np.isfinite(cost) and cost < best[0]:
            best = (cost, value)
        if context.progress:
            context.progress(f"check {spec.key}")
    return best


def parameter_candidate(specs: list[ParameterSpec], estimates: list[float], group: list[str]) -> Candidate:
    keys = [s.key for s in specs]
    title = " and ".join(f"{s.title} ({s.key})" for s in specs)
    return Candidate(" + ".join(keys), tuple(s.dimension() for s in specs), "", PARAMETER, title=title,
                     units=tuple((s.key, s.unit) for s in specs), causes=tuple(dict.fromkeys([*keys, *group])),
                     seeds=(tuple(estimates),), plausible=tuple((s.key, *s.plausible) for s in specs))


def _other_groups(order: list[int], taken: list[int], group_of: dict, count: int) -> list[int]:
    """The first member (in `order`) of up to `count` confounded groups that no index in `taken` belongs to."""
    def key(j):
        return tuple(group_of.get(j, [j]))

    seen = {key(j) for j in taken}
    out = []
    for j in order:
        if len(out) >= count:
            break
        if j not in taken and key(j) not in seen:
            out.append(j)
            seen.add(key(j))
    return out


def propose(model, state, context, extra: Iterable[str] = ()) -> Proposal:
    """Screen (cached in context), linearised fits on the state's residual, the candidates (module text)."""
    if not hasattr(model, "parameter_space"):
        return Proposal(PARAMETER, notes=["parameters: this session model lists no parameters"])
    floors = {s: context.floors[FIT][s].rms for s in model.signals}
    screen = context.cache.get("screen")
    if screen is None:
        screen = compute_screen(model, state, floors, context.progress)
        context.cache["screen"] = screen
    if not screen.specs:
        return Proposal(PARAMETER, notes=["parameters: none to vary in this session"])
    residual = _residual_stack(state.evaluation.fit, model.signals, floors)
    lin = linearised(screen, residual)
    effect = screen.effect_at_plausible()
    visible = np.array([float(effect[j].max()) >= VISIBLE if effect.size else False for j in range(len(screen.specs))])
    ranked = sorted(range(len(screen.specs)), key=lambda j: (-lin[j]["explained"], screen.specs[j].key))
    groups = _groups(screen, visible, ranked)
    group_of = {j: g for g in groups for j in g}
    selected_keys = {k for e in state.effects if e.source == PARAMETER for k, _ in e.values}
    extra = set(extra)
    pool = [j for j in ranked if visible[j] and lin[j]["explained"] >= MIN_EXPLAINED
            and screen.specs[j].key not in selected_keys]
    # the linearised estimates of the best PRECHECK (and of the parameters the residual model's terms name) are
    # evaluated with the model: over a large residual the linearisation ranks nearly collinear parameters alike,
    # the model's own response tells them apart (one evaluation each, two where the first overshoots)
    precheck = pool[:PRECHECK] + [j for j in pool[PRECHECK:] if screen.specs[j].key in extra]
    # ... and the best of OTHER_GROUPS more confounded groups: a group of many nearly collinear members (the
    # masses and lever arms of the frame) can fill the first PRECHECK alone and hide another group that
    # explains nearly as much (a joint friction coefficient behind the shell mass)
    precheck += _other_groups(pool, precheck, group_of, OTHER_GROUPS)
    checked = []
    for j in precheck:
        cost, value = _checked(model, state, context, screen.specs[j], (lin[j]["coordinate"],), floors)
        checked.append((cost, screen.specs[j].key, j, value))
    # parameters that move the signals strongly but whose small-step column explains little: a response that
    # is far from linear over the plausible range (a bulk modulus shifting a pressure oscillation's frequency
    # changes its phase, which a 20 % probe does not extrapolate); checked at both plausible ends instead
    size = {j: float(effect[j].max()) if effect.size else 0.0 for j in range(len(screen.specs))}
    strong = sorted((j for j in range(len(screen.specs)) if visible[j] and j not in precheck
                     and screen.specs[j].key not in selected_keys and lin[j]["explained"] < 0.5),
                    key=lambda j: (-size[j], screen.specs[j].key))[:STRONG]
    for j in strong:
        spec = screen.specs[j]
        ends = tuple(spec.coordinate(v) for v in spec.plausible if v != spec.value)
        cost, value = _checked(model, state, context, spec, ends, floors)
        checked.append((cost, spec.key, j, value))
    checked.sort()
    chosen = [(j, value) for _, _, j, value in checked[:TOP]]
    # the best checked member of groups the first TOP do not represent, fitted too (not hidden by one group)
    value_of = {j: value for _, _, j, value in checked}
    chosen += [(j, value_of[j]) for j in _other_groups([j for _, _, j, _ in checked], [j for j, _ in chosen],
                                                       group_of, OTHER_GROUPS)]
    chosen += [(j, value) for _, key, j, value in checked[TOP:] if key in extra]
    candidates = []
    for j, value in chosen:
        spec = screen.specs[j]
        group = [screen.specs[i].key for i in group_of.get(j, [j]) if i != j]
        candidates.append(parameter_candidate([spec], [value], group))
    # the best pair: 2-D least squares of the pool's columns
    pair_report = None
    pool = [j for _, _, j, _ in checked][:PAIR_POOL]
    rr = float(residual @ residual)
    best_pair = None
    for a_pos, a in enumerate(pool):
        for b in pool[a_pos + 1:]:
            if group_of.get(a) is group_of.get(b):
                continue            # confounded: a pair of them is ill-posed
            X = screen.columns[:, [a, b]]
            coef, *_ = np.linalg.lstsq(X, residual, rcond=None)
            fitted = X @ coef
            share = float(fitted @ fitted) / rr if rr > 0 else 0.0
            if best_pair is None or share > best_pair[0]:
                best_pair = (share, a, b, coef)
    if best_pair is not None:
        share, a, b, coef = best_pair
        single = max(lin[a]["explained"], lin[b]["explained"])
        pair_report = {"parameters": [screen.specs[a].key, screen.specs[b].key], "explained": share,
                       "best_single": single}
        if share - single >= PAIR_GAIN:
            specs = [screen.specs[a], screen.specs[b]]
            candidates.append(parameter_candidate(specs, [specs[0].from_coordinate(coef[0]),
                                                          specs[1].from_coordinate(coef[1])], []))
            pair_report["fitted"] = True
    rows = []
    for j, spec in enumerate(screen.specs):
        rows.append({"key": spec.key, "title": spec.title, "unit": spec.unit, "family": spec.family,
                     "value": spec.value, "plausible": list(spec.plausible),
                     "effect_at_plausible": {s: float(effect[j, i]) for i, s in enumerate(model.signals)},
                     "visible": bool(visible[j]), "explained": lin[j]["explained"], "estimate": lin[j]["estimate"],
                     "confounded_with": [screen.specs[i].key for i in group_of.get(j, [j]) if i != j],
                     "error": screen.errors.get(spec.key)})
    families = family_table(model, screen, effect, visible)
    confounded = [[screen.specs[i].key for i in g] for g in groups if len(g) > 1]
    checked_report = [{"parameter": key, "value": value, "normalised_cost": cost} for cost, key, _, value in checked]
    notes = []
    for fam in families:
        if not fam["observable"]:
            notes.append(f"blind spot: {fam['family']} ({', '.join(fam['parameters'][:6])}"
                         f"{', ...' if len(fam['parameters']) > 6 else ''}): not observable in these data "
                         f"(a plausible change moves the compared signals by at most {fam['best_effect']:.2g}x "
                         f"the noise floor){': ' + fam['hint'] if fam['hint'] else ''}")
    hidden = [(spec, float(effect[j].max()) if effect.size else 0.0) for j, spec in enumerate(screen.specs)
              if not visible[j] and any(f["observable"] and f["family"] == spec.family for f in families)]
    if hidden:
        notes.append("not observable in these data (a plausible change moves the compared signals by less than "
                     "the noise floor): " + ", ".join(f"{spec.key} ({spec.family}, {e:.2g}x)" for spec, e in hidden))
    if hasattr(model, "unscreened") and not state.effects:
        notes.append("not screened: " + "; ".join(model.unscreened()))
    for g in confounded:
        shown = ", ".join(g[1:9]) + (f" and {len(g) - 9} more" if len(g) > 9 else "")
        notes.append(f"confounded with {g[0]} (nearly the same sensitivity: these data cannot separate them): "
                     f"{shown}")
    report = {"screened": len(screen.specs), "probe_evaluations": screen.evaluations, "rows": rows,
              "families": families, "confounded_groups": confounded,
              "checked": checked_report, "fitted": [c.label for c in candidates], "pair": pair_report}
    return Proposal(PARAMETER, candidates, report, notes)


def family_table(model, screen: Screen, effect: np.ndarray, visible: np.ndarray) -> list[dict]:
    out: dict[str, dict] = {}
    for j, spec in enumerate(screen.specs):
        fam = out.setdefault(spec.family, {"family": spec.family, "parameters": [], "visible": [],
                                           "best_effect": 0.0})
        fam["parameters"].append(spec.key)
        if visible[j]:
            fam["visible"].append(spec.key)
        fam["best_effect"] = max(fam["best_effect"], float(effect[j].max()) if effect.size else 0.0)
    hint = getattr(model, "blind_spot_hint", lambda family: "")
    rows = []
    for fam in out.values():
        fam["observable"] = bool(fam["visible"])
        fam["hint"] = "" if fam["observable"] else hint(fam["family"])
        rows.append(fam)
    return rows
