"""Friction sessions: measured motion and pressures (or forces) -> the friction model -> force residual.

The compared signal is the friction force of the force balance of the rig terms (identify/rig_terms.py),

    measured:   F_f,meas = A_A p_A - A_B p_B + sum_i gain_i F_i - m (a + g sin alpha) - F_0 - k_x x
    predicted:  F_f,model = M(v, x, t, p) * F_raw(v, a) - F_offset

F_raw is the friction model of the rig parameters (model/friction.py, simulated over the measured motion by
identify's batch simulator with the friction extensions off); M the pressure factor times the friction
extensions (the compiled `force_multiplier` of model/friction.py, sample by sample); F_offset the
`constant_force_offset` extension (a force the bench adds along +x appears as -F_offset in the balance).
Sensor-side extensions correct the recorded signals before they enter the balance:
true(t) = (measured(t + delay) - offset) / scale, for positions (then v, a alike) and pressures or forces.

The friction states do not depend on M (it scales the output only), so F_raw is computed once per motion
and friction parameter set and cached; fitting a friction extension costs a multiplication per sample.
"""
from __future__ import annotations

import dataclasses
import math
from collections import OrderedDict
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numba
import numpy as np

from ..errors import DataError
from ..identify.batch import PreparedInputs, prepare_inputs, simulate_force
from ..identify.conditioning import lowpass
from ..identify.data import IdentificationData, condition, required_signals
from ..identify.problem import (AREA_ROD_ERROR, AREA_RODLESS_ERROR, BALANCE_TERMS, DEFAULT_BOUNDS, LINEAR_PARAMETERS,
                                MASS, MODEL_PARAMETERS, OFFSET, STIFFNESS)
from ..identify.names import speed_text
from ..identify.rig_terms import RigTerms
from ..model import friction as fr
from ..model.extensions import extension_parameter
from ..rig.sensors import NEUTRAL
from .effects import RIG_TERMS, Candidate, Dimension, Effect, candidate, enabled_sensor_effects, extended_params, \
    model_effects
from ..measure.transforms import to_measured, to_true, transforms
from .session import FIT, FRICTION, HOLDOUT, Record, SessionModel, read_source, source_name

SIGNAL = "cylinder_friction"         # the compared signal of a linear bench (a rotary one: actuator_friction)
FRICTION_EXTENSIONS = ("direction_asymmetric_friction", "position_dependent_friction",
                       "pressure_dependent_friction", "friction_drift")
SENSOR_EXTENSIONS = ("sensor_delay", "sensor_scale", "measurement_offset")
CACHE_SIZE = 16
# friction-session extensions whose one value is a slot of the friction vector (or the constant force): set
# directly, without rebuilding the rig parameters for every evaluation
EXTENSION_SLOTS = {"direction_asymmetric_friction": fr.NEGATIVE_SCALE, "position_dependent_friction":
                   fr.POSITION_GRADIENT, "pressure_dependent_friction": fr.PRESSURE_COEFFICIENT,
                   "friction_drift": fr.DRIFT_RATE, "constant_force_offset": -1}


# friction.<name> of the GMS law -> its slot of the friction vector
GMS_SLOTS = {"hysteresis": fr.HYSTERESIS, "gms_length": fr.GMS_LENGTH, "gms_elements": fr.GMS_ELEMENTS}


def raw_friction(fp_raw: np.ndarray, data: IdentificationData) -> np.ndarray:
    """F_raw over a conditioned motion: identify's batch simulator, or the GMS law where it is switched on."""
    from ..model import gms_friction

    if gms_friction.applies(fp_raw):
        return gms_friction.simulate(fp_raw, data.v, data.dt, data.session_starts())
    inputs: PreparedInputs = prepare_inputs(data, fp_raw)
    return simulate_force(fp_raw, inputs)


@numba.njit(cache=True)
def multiplier_series(v, x, t, p_A, p_B, fp):
    """model/friction.py's force_multiplier at every sample."""
    out = np.empty(v.size)
    for k in range(v.size):
        out[k] = fr.force_multiplier(v[k], x[k], t[k], p_A[k], p_B[k], fp)
    return out


@dataclass
class FrictionRecord:
    """One conditioned bag and the samples of it that are fitted / held out."""

    name: str
    data: IdentificationData
    elapsed: np.ndarray                 # t - first stamp of the bag
    forces: dict[str, np.ndarray]       # conditioned measured forces (drive_force, external_force)
    masks: dict[str, np.ndarray]        # part -> bool mask (within the matching points)
    raw: dict | None = None             # the recorded signals (io.bags.Series) before conditioning


def replace_params_model(params, model: str):
    from ..params import replace_params

    return params if params.friction.model == model else replace_params(params, {"friction.model": model})


def _conditioned_force(signal, t: np.ndarray, terms: RigTerms) -> np.ndarray:
    """A measured force on the uniform grid, filtered as identify/data.py's `condition` filters forces."""
    tt, idx = np.unique(signal.t, return_index=True)
    values = np.interp(t, tt, signal.values[idx])
    c = terms.conditioning
    return lowpass(values, 1.0 / float(t[1] - t[0]), c.cutoff, c.order) if c.filter_forces else values


def load_record(bag, terms: RigTerms, rate: float | None = None) -> tuple[IdentificationData, dict, float, dict]:
    """(conditioned data, conditioned measured forces, first stamp, recorded signals) of a session; `rate`: the
    grid rate (several sessions share the first one's)."""
    signals = read_source(bag, required_signals(terms), required=True)
    data, forces = conditioned(signals, terms, source_name(bag), rate)
    start = min(float(s.t[0]) for s in signals.values())
    return data, forces, start, signals


def conditioned(signals: Mapping, terms: RigTerms, name: str, rate: float | None = None
                ) -> tuple[IdentificationData, dict]:
    """The conditioned data and measured forces of recorded signals (identify/data.py's `condition`)."""
    data = condition(signals, terms, name, rate=rate)
    forces = {key: _conditioned_force(signals[key], data.t, terms)
              for key, gain in terms.measured_forces.items() if gain != 0.0}
    return data, forces


MIN_COMPARED_SHARE = 0.25     # the compared speed window keeps at least this share of the matching points


def steep_speed(params) -> float:
    """Below this speed the friction model's force is a steep function of the velocity: the Stribeck term
    above 2 % of its height (for coulomb_viscous the smooth sign below 98 %)."""
    f = params.friction
    if f.model == "coulomb_viscous":
        return math.atanh(0.98) * f.dwell_velocity
    shape = f.zeta if f.zeta_reading == "stribeck_exponent" else fr.FIXED_STRIBECK_EXPONENT
    return f.v_str * math.log(50.0) ** (1.0 / shape)


def compared_speed(params, terms: RigTerms, datasets=(), noise: float | None = None,
                   model_range: bool = True) -> tuple[float, str]:
    """Slowest compared speed and why. Above the conditioning's near-rest speed, above the steep part of the
    friction model's velocity dependence (slower, the predicted force is a steep function of the velocity, so
    the conditioned velocity's small errors dominate the residual whatever the effect; on the emulated bench
    they alone would look like a 0.7 ms sensor delay), and above SIGN_NOISE_FACTOR deviations of the sessions'
    own velocity noise (where the direction of motion is known) -- but never so high that fewer than
    MIN_COMPARED_SHARE of the matching points remain (a model whose steep range covers the session's speeds).
    `model_range` False: the parameter file's friction is another rig's, its Stribeck range says nothing here."""
    from ..identify.least_squares import SIGN_NOISE_FACTOR

    candidates = {"the conditioning's near-rest speed": terms.conditioning.dwell_speed}
    if model_range:
        candidates[f"the {params.friction.model} model's steep low-speed range"] = steep_speed(params)
    if noise is not None:
        candidates[f"{SIGN_NOISE_FACTOR:g} x the velocity noise {speed_text(noise, terms.motion)}"] = \
            SIGN_NOISE_FACTOR * noise
    why, speed = max(candidates.items(), key=lambda kv: kv[1])
    speeds = np.concatenate([np.abs(d.v[d.match]) for d in datasets]) if datasets else np.zeros(0)
    if speeds.size:
        share = float(np.mean(speeds >= speed))
        if share < MIN_COMPARED_SHARE:
            capped = float(np.quantile(speeds, 1.0 - MIN_COMPARED_SHARE))
            why = (f"{why} ({speed_text(speed, terms.motion)}) would leave {100 * share:.2g} % of the matching "
                   f"points: lowered to their {100 * (1 - MIN_COMPARED_SHARE):g}th speed percentile")
            speed = capped
        else:
            why = f"{why}; {100 * share:.3g} % of the matching points"
    return float(speed), why


def feasible_friction(values: Mapping[str, float], params) -> dict[str, float]:
    """Friction values the parameter file accepts: K_f v_b^e kept below 0.95 (the steady film thickness is
    dimensionless and < 1; params.Friction.validate) by lowering K_f, so a calibration may roam its bounds."""
    out = dict(values)
    if {"K_f", "v_b", "zeta"} & set(out):
        f = params.friction
        K_f, v_b = out.get("K_f", f.K_f), out.get("v_b", f.v_b)
        exponent = out.get("zeta", f.zeta) if f.zeta_reading == "film_exponent" else fr.FILM_EXPONENT
        limit = 0.95 / v_b ** exponent
        if K_f > limit:
            out["K_f"] = limit
    return out


@dataclass
class SessionSettings:
    """What a friction refine uses and why (the line printed at the start of a run)."""

    model: str
    model_reason: str
    rig_terms: str
    rig_terms_reason: str
    calibrate: bool
    calibrate_reason: str
    min_speed: float
    speed_reason: str
    offsets: str
    offsets_reason: str
    reference_pressure: float | None
    reference_reason: str
    balance: dict[str, float]
    motion: str = "linear"

    def line(self) -> str:
        parts = [f"model {self.model} ({self.model_reason})", f"rig terms {self.rig_terms} ({self.rig_terms_reason})",
                 f"{'calibrated to the fit sessions' if self.calibrate else 'not calibrated'} ({self.calibrate_reason})",
                 f"compared speeds >= {speed_text(self.min_speed, self.motion)} ({self.speed_reason})"]
        if self.offsets == "per_session":
            parts.append(f"one offset per session ({self.offsets_reason})")
        if self.reference_pressure is not None:
            parts.append(f"pressure effect referred to p_A + p_B = {self.reference_pressure / 1e5:.4g} bar "
                         f"({self.reference_reason})")
        return "; ".join(parts)

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


class FrictionSessionModel(SessionModel):
    def __init__(self, params, terms: RigTerms, fit_bags: list, holdout_bags: list, split: float,
                 calibrate: bool | None = False, model: str | None = None, min_speed: float | None = None,
                 progress=None, rig_terms_name: str = "", rig_terms_reason: str = "", offsets: str | None = None):
        """`calibrate` None: calibrate when the parameter file's friction is not for these rig terms."""
        from ..identify.data import pool
        from ..identify.fit import data_velocity_noise, resolve_offsets
        from ..identify.rig_terms import rig_terms_label, same_rig_terms
        from ..params import replace_params

        names_fit = [source_name(b) for b in fit_bags]
        names_hold = [source_name(b) for b in holdout_bags]
        source = "sessions" if holdout_bags else f"time split at {split:g}"
        # the compared signal: the friction force (torque, on a rotary bench) of the force balance
        self.signal = terms.units["friction_signal"]
        super().__init__(FRICTION, (self.signal,), {self.signal: terms.units["force"]}, names_fit,
                         names_hold or names_fit, source, True)
        label = rig_terms_label(rig_terms_name) if rig_terms_name else "(given)"
        own = bool(rig_terms_name) and same_rig_terms(params.force_balance.rig_terms, rig_terms_name)
        file_terms = params.force_balance.rig_terms or "not stated"
        if model:
            model_reason = "--model"
        elif own:
            model, model_reason = params.friction.model, "the parameter file's: its friction is for these rig terms"
        else:
            model, model_reason = terms.default_model, "the rig terms' default_model"
        if calibrate is None:
            from ..identify.data import session_label

            identified_here = own and bool(params.force_balance.sessions) and \
                set(params.force_balance.sessions) <= {session_label(n) for n in names_fit}
            calibrate = not own or identified_here
            if not own:
                calibrate_reason = f"the parameter file's friction is for rig terms {file_terms}, not these"
            elif identified_here:
                calibrate_reason = ("the parameter file's friction was identified on these fit sessions: refitted "
                                    "with each candidate")
            else:
                calibrate_reason = "the parameter file's friction as it is; --calibrate refits it"
        else:
            calibrate_reason = "--calibrate" if calibrate else "as asked"
        if model != params.friction.model:
            params = replace_params(params, {"friction.model": model})
        self.params = params
        self.terms = terms
        self.model = model
        # the force balance: the rig terms' values, or the parameter file's when identified with these terms
        self.balance = {name: float(terms.balance_term(name).value) for name in BALANCE_TERMS}
        if own:
            self.balance.update({k: float(v) for k, v in params.force_balance.values.items()})
        loaded = []
        for bag in [*fit_bags, *holdout_bags]:      # one grid rate for all (the first session's)
            loaded.append((bag, *load_record(bag, terms, 1.0 / loaded[0][1].dt if loaded else None)))
            if progress:
                progress()
        fit_data = [d for _, d, *_ in loaded[:len(fit_bags)]]
        noise = float(np.median([data_velocity_noise(d, terms) for d in fit_data]))
        if min_speed is None:
            self.min_speed, speed_reason = compared_speed(params, terms, fit_data, noise, model_range=own)
        else:
            self.min_speed, speed_reason = float(min_speed), "--min-speed"
        pooled = pool(fit_data)
        self.offsets, offsets_reason = resolve_offsets(pooled, terms, params, offsets)
        offsets_reason = offsets_reason.removeprefix(f"offsets: {self.offsets} (").removesuffix(")")
        self.records: list[FrictionRecord] = []
        for i, (bag, data, forces, start, raw) in enumerate(loaded):
            fitted = i < len(fit_bags)
            if fitted:
                parts = (FIT,) if holdout_bags else (FIT, HOLDOUT)
                self.records.append(self._record(bag, data, forces, start, raw, None if holdout_bags else split,
                                                 parts))
            else:
                self.records.append(self._record(bag, data, forces, start, raw, None, (HOLDOUT,)))
        # the pressure effect's reference: where the base friction level holds -- the fit sessions' mean pressure
        # sum when the base is calibrated to them, else the parameter file's friction.reference_pressure_sum (the
        # pressure sum it was identified at: identify-friction writes its sessions' mean)
        self.reference_pressure, reference_reason, self.pressure_range = None, "", (0.0, 0.0)
        if terms.uses_rodless_pressure or terms.uses_rod_pressure:
            if calibrate:
                sums = np.concatenate([(r.data.p_A + r.data.p_B)[r.masks[FIT]] for r in self.records
                                       if FIT in r.masks])
                self.reference_pressure = float(np.mean(sums))
                reference_reason = "the fit sessions' mean, where the calibrated base friction holds"
            else:
                self.reference_pressure = float(params.friction.reference_pressure_sum)
                reference_reason = "the parameter file's friction.reference_pressure_sum, where its friction holds"
            pressures = np.concatenate([(r.data.p_A + r.data.p_B)[m] for r in self.records for m in r.masks.values()])
            self.pressure_range = (float(np.min(pressures)), float(np.max(pressures)))
        self._cache: OrderedDict = OrderedDict()
        self.settings = SessionSettings(model, model_reason, label, rig_terms_reason or "given", bool(calibrate),
                                        calibrate_reason, self.min_speed, speed_reason, self.offsets, offsets_reason,
                                        self.reference_pressure, reference_reason, dict(self.balance),
                                        terms.motion)
        if calibrate:
            self._calibration(terms, model, pooled, noise, own)
        self.notes.append(f"compared: matching points with |v| >= {self.min_speed:g} {terms.units['speed']} "
                          f"({speed_reason})")
        if self.offsets == "per_session":
            self.notes.append("one force offset per session (" + offsets_reason + "): each session's own zero is "
                              "its mean residual -- a held-out session's on its own samples (a sensor zero; a "
                              "friction effect flips with the direction of motion, an offset does not)")

    def describe_run(self) -> str:
        return self.settings.line()

    # ---- construction --------------------------------------------------------------------------------------
    def _record(self, bag, data, forces, start, raw, split: float | None, parts: tuple[str, ...]) -> FrictionRecord:
        compared = data.match & (np.abs(data.v) >= self.min_speed)
        masks = {}
        if split is None:
            for part in parts:
                masks[part] = compared.copy()
        else:
            cut = data.t[0] + split * (data.t[-1] - data.t[0])
            masks[FIT] = compared & (data.t < cut)
            masks[HOLDOUT] = compared & (data.t >= cut)
        for part, mask in masks.items():
            if np.count_nonzero(mask) < 16:
                raise DataError(f"{source_name(bag)}: only {np.count_nonzero(mask)} compared samples (matching "
                                f"points with |v| >= {self.min_speed:g} {self.terms.units['speed']}) in the {part} "
                                f"part")
        return FrictionRecord(source_name(bag), data, data.t - start, forces, masks, raw)

    def balance_names(self) -> list[str]:
        """The force-balance terms of the prediction: BALANCE_TERMS without the offset when per session."""
        return [n for n in BALANCE_TERMS if not (n == OFFSET and self.offsets == "per_session")]

    def _calibration(self, terms: RigTerms, model: str, pooled, noise: float, own: bool) -> None:
        from ..identify.problem import pressure_levels

        bounds = dict(DEFAULT_BOUNDS)
        bounds.update({k: tuple(v) for k, v in terms.bounds.items()})
        current = {name: float(getattr(self.params.friction, name)) for name in fr.FRICTION_PARAMETER_NAMES}
        if not own:
            # the file's friction is another rig's: start from a least-squares Coulomb + viscous fit of the data
            current.update(self._linear_start(pooled, noise))
        current = feasible_friction(current, self.params)
        dims, start = [], {}
        for name in MODEL_PARAMETERS[model]:
            if name in terms.fixed:
                continue
            lower, upper = (float(b) for b in bounds[name])
            log = name not in LINEAR_PARAMETERS and lower > 0.0
            dims.append(Dimension(name, lower, upper, min(max(current[name], lower), upper), log))
            start[name] = dims[-1].neutral
        for name in self.balance_names():
            term = terms.balance_term(name)
            if not term.identify:
                continue
            if name in (AREA_RODLESS_ERROR, AREA_ROD_ERROR):
                levels = pressure_levels(pooled.balance_column(name), pooled)
                if levels < 2 or self.offsets == "per_session":
                    self.notes.append(f"{name} not calibrated: the fit sessions hold {levels} pressure level(s)"
                                      + (" with one offset each" if self.offsets == "per_session" else ""))
                    continue
            value = self.balance[name]
            dims.append(Dimension(name, float(term.lower), float(term.upper),
                                  min(max(value, term.lower), term.upper), False))
            start[name] = dims[-1].neutral
        self.calibration_dimensions = dims
        self.calibration_start = start

    def _linear_start(self, pooled, noise: float) -> dict[str, float]:
        """F_c, k2 (and F_s = 1.3 F_c) of a least-squares Coulomb + viscous fit of the pooled fit sessions."""
        from ..identify.least_squares import fit_linear
        from ..identify.problem import build_problem

        try:
            problem = build_problem(pooled, self.terms, replace_params_model(self.params, "coulomb_viscous"),
                                    "coulomb_viscous", offsets=self.offsets,
                                    balance_values=self.balance)
            fit = fit_linear(problem, noise)
        except (DataError, ValueError):
            return {}
        out = {k: fit.values[k] for k in ("F_c", "k2") if k in fit.values}
        if "F_c" in out:
            out["F_s"] = 1.3 * out["F_c"]
        return out

    # ---- candidates ----------------------------------------------------------------------------------------
    def candidates(self) -> list[Candidate]:
        enabled = {n for n, e in self.params.extensions.items() if e.enabled}
        out = []
        uses_pressure = self.terms.uses_rodless_pressure or self.terms.uses_rod_pressure
        for name in (*FRICTION_EXTENSIONS, "constant_force_offset"):
            if name in enabled or (name == "pressure_dependent_friction" and not uses_pressure):
                continue
            if name == "constant_force_offset" and self.offsets == "per_session":
                continue        # every session has its own offset already
            if name == "pressure_dependent_friction" and self.reference_pressure is not None:
                out.append(candidate(name, bounds=self._pressure_bounds(),
                                     settings={"reference_pressure": self.reference_pressure}))
                continue
            out.append(candidate(name))
        for signal in required_signals(self.terms):
            for name in SENSOR_EXTENSIONS:
                if name in enabled:
                    continue
                bounds = None
                if name == "measurement_offset":
                    span = self._signal_span(signal)
                    bounds = {"offset": (-span, span)}
                out.append(candidate(name, signal, bounds))
        return out

    def _pressure_bounds(self) -> dict[str, tuple[float, float]]:
        """The coefficient's bounds from the sessions' pressure range about the reference: the factor
        1 + c (p - p_ref) stays within [0.05, 20] over every compared sample (a friction can grow many times
        over a seal's pressure range, it cannot change sign)."""
        from ..model.extensions import EXTENSIONS

        spec = EXTENSIONS["pressure_dependent_friction"].parameter("coefficient")
        low, high = self.pressure_range
        below = max(self.reference_pressure - low, 1e-9 * max(self.reference_pressure, 1.0))
        above = max(high - self.reference_pressure, 1e-9 * max(self.reference_pressure, 1.0))
        upper = min(0.95 / below, 19.0 / above)
        lower = -min(0.95 / above, 19.0 / below)
        if not math.isfinite(upper) or not math.isfinite(lower) or upper <= 0 or lower >= 0:
            return {"coefficient": (spec.lower, spec.upper)}
        return {"coefficient": (lower, upper)}

    def _signal_span(self, signal: str) -> float:
        """A bound for a sensor offset: the largest magnitude the signal reaches."""
        values = [self._signal(rec, signal) for rec in self.records]
        return max(float(np.max(np.abs(v))) for v in values) or 1.0

    def _components(self, rec: FrictionRecord, changes: Mapping[str, float] | None = None
                    ) -> dict[str, tuple[float, np.ndarray]]:
        """Recorded force components of the balance: signal -> (gain, conditioned values); `changes` are rig
        terms changed by parameter effects (area_rodless, area_rod, measured_forces.<name>)."""
        changes = changes or {}
        out = {}
        if self.terms.uses_rodless_pressure:
            out["pressure_rodless"] = (changes.get("area_rodless", self.terms.area_rodless), rec.data.p_A)
        if self.terms.uses_rod_pressure:
            out["pressure_rod"] = (-changes.get("area_rod", self.terms.area_rod), rec.data.p_B)
        for name, force in rec.forces.items():
            out[name] = (changes.get(f"measured_forces.{name}", self.terms.measured_forces[name]), force)
        return out

    def _signal(self, rec: FrictionRecord, signal: str) -> np.ndarray:
        d = rec.data
        if signal == self.terms.position_signal:
            return d.x
        if signal == "pressure_rodless":
            return d.p_A
        if signal == "pressure_rod":
            return d.p_B
        return rec.forces[signal]

    # ---- the model ----------------------------------------------------------------------------------------
    def _vectors(self, effects: Iterable[Effect], calibration: Mapping[str, float]) -> tuple[np.ndarray, float]:
        """(friction vector with the effects and calibration, constant force offset), without rebuilding the rig
        parameters for every evaluation: the catalogue effects' vector is cached, rig changes of the friction
        law (parameters, law, film form, zeta reading, film dynamics) are written into it directly, and the
        rig file's one cross-check of friction values (the steady film thickness below 1) is repeated here."""
        from ..errors import ConfigError
        from .effects import CATALOGUE

        effects = list(effects)
        catalogue = [e for e in model_effects(effects) if e.source == CATALOGUE]
        direct = [e for e in catalogue if e.name in EXTENSION_SLOTS]
        other = tuple(e for e in catalogue if e.name not in EXTENSION_SLOTS)
        cache = self.__dict__.setdefault("_vector_cache", {})
        key = tuple(e.key for e in other)
        if key not in cache:
            params = extended_params(self.params, other)
            cache[key] = (fr.friction_vector(params), extension_parameter(params, "constant_force_offset", "force"))
        fp, force_offset = cache[key]
        fp = fp.copy()
        for e in direct:
            (value,) = (v for k, v in e.values if k in e.params)      # the one fitted value (settings aside)
            if e.name == "constant_force_offset":
                force_offset = float(value)
            else:
                fp[EXTENSION_SLOTS[e.name]] = float(value)
            if e.name == "pressure_dependent_friction":
                fp[fr.PRESSURE_EFFECT_REFERENCE] = float(dict(e.values).get("reference_pressure",
                                                                            fp[fr.REFERENCE_PRESSURE_SUM]))
        values = feasible_friction({k: float(v) for k, v in calibration.items() if k in fr.FRICTION_PARAMETER_NAMES},
                                   self.params)
        law: dict[str, str] = {}
        for e in effects:
            if e.kind != "rig":
                continue
            for k, v in (*e.settings, *e.values):
                name = k[len("friction."):] if k.startswith("friction.") else ""
                if name in fr.FRICTION_PARAMETER_NAMES:
                    values[name] = float(v)
                elif name in ("model", "film_form", "zeta_reading"):
                    law[name] = str(v)
                elif name == "pressure_coefficient":
                    fp[fr.KAPPA_P] = float(v)
                elif name in GMS_SLOTS:         # the GMS law (model/gms_friction.py)
                    fp[GMS_SLOTS[name]] = (1.0 if v == "gms" else 0.0) if name == "hysteresis" else float(v)
                elif k == "effects.film_dynamics":
                    fp[fr.FILM_DYNAMICS] = 1.0 if v else 0.0
                elif not k.startswith(RIG_TERMS):
                    raise ValueError(f"{e.label}: {k} does not act in a friction session")
        fp = fr.with_model(fr.with_parameters(fp, values), law.get("model"), law.get("film_form"),
                           law.get("zeta_reading"))
        exponent = fp[fr.ZETA] if fp[fr.ZETA_READING] == 1.0 else fr.FILM_EXPONENT
        if fp[fr.MODEL] == fr.MODEL_LUGRE_FILM and fp[fr.KF] * fp[fr.VB] ** exponent >= 1.0:
            raise ConfigError("refine", "friction.K_f", "K_f * v_b^exponent must be < 1 (steady film thickness "
                              "is dimensionless)")
        fp[fr.ENABLED] = 1.0
        return fp, force_offset

    def _raw_force(self, rec: FrictionRecord, index: int, fp_raw: np.ndarray, x, v, a, motion_key) -> np.ndarray:
        key = (index, motion_key, fp_raw.tobytes())
        hit = self._cache.get(key)
        if hit is not None:
            self._cache.move_to_end(key)
            return hit
        d = rec.data
        moved = dataclasses.replace(d, x=x, v=v, a=a) if motion_key else d
        force = raw_friction(fp_raw, moved)
        self._cache[key] = force
        if len(self._cache) > CACHE_SIZE:
            self._cache.popitem(last=False)
        return force

    def _rig_terms_changes(self, effects: Iterable[Effect]) -> dict[str, float]:
        """Force-balance terms changed by parameter effects: rig_terms.<name> -> value."""
        out = {}
        for e in effects:
            if e.kind == "rig":
                for key, value in (*e.settings, *e.values):
                    if key.startswith(RIG_TERMS):
                        out[key[len(RIG_TERMS):]] = float(value)
        return out

    @staticmethod
    def _raw_vector(fp_full: np.ndarray) -> np.ndarray:
        """The friction vector of F_raw: the same law and parameters, without the multiplier's factors."""
        raw = fp_full.copy()
        raw[fr.NEGATIVE_SCALE], raw[fr.POSITION_GRADIENT] = 1.0, 0.0
        raw[fr.PRESSURE_COEFFICIENT], raw[fr.DRIFT_RATE], raw[fr.PRESSURE_FACTOR] = 0.0, 0.0, 0.0
        raw[fr.ENABLED] = 1.0
        return raw

    def predict(self, effects: tuple[Effect, ...], calibration: Mapping[str, float], part: str) -> list[Record]:
        return self._predict(effects, calibration, part)

    def _predict(self, effects: tuple[Effect, ...], calibration: Mapping[str, float], part: str | None,
                 offsets_out: dict[str, float] | None = None) -> list[Record]:
        self.evaluations += 1
        fp_full, force_offset = self._vectors(effects, calibration)
        fp_raw = self._raw_vector(fp_full)
        sensors = transforms([*enabled_sensor_effects(self.params), *effects])
        balance = {k: calibration.get(k, v) for k, v in self.balance.items()}
        terms_changes = self._rig_terms_changes(effects)
        balance.update({k: v for k, v in terms_changes.items() if k in balance})
        residual_terms = [e for e in effects if e.kind == "residual"]
        out = []
        for index, rec in enumerate(self.records):
            if part is not None and part not in rec.masks:
                continue
            d = rec.data
            t = d.t
            pos = sensors.get(self.terms.position_signal, NEUTRAL)
            if pos == NEUTRAL:
                x, v, a, motion_key = d.x, d.v, d.a, ()
            else:
                x = to_true(t, d.x, pos)
                v = to_true(t, d.v, dataclasses.replace(pos, offset=0.0))
                a = to_true(t, d.a, dataclasses.replace(pos, offset=0.0))
                motion_key = (pos.delay, pos.scale)
            # the recorded force components of the balance, gain -> values; a sensor-side effect is undone
            # (true = (recorded(t + delay) - offset) / scale), except on a component with a scale error: undoing
            # a scale would rescale the compared force itself, so that one is predicted forward instead
            components = self._components(rec, terms_changes)
            scaled = [n for n in components if sensors.get(n, NEUTRAL).scale != 1.0]
            corrected = {n: (g, c if n in scaled else to_true(t, c, sensors.get(n, NEUTRAL)))
                         for n, (g, c) in components.items()}
            known = sum(g * c for g, c in corrected.values())
            p_A = to_true(t, d.p_A, sensors.get("pressure_rodless", NEUTRAL))
            p_B = to_true(t, d.p_B, sensors.get("pressure_rod", NEUTRAL))
            # the linear force-balance terms (rig_terms.py; identify/data.py balance_column) on the corrected
            # signals; a parameter effect on the inclination changes the gravity term
            gravity = d.gravity_factor if "inclination" not in terms_changes else \
                self.terms.gravity * math.sin(terms_changes["inclination"])
            columns = {MASS: a + gravity, OFFSET: 1.0, STIFFNESS: x, AREA_RODLESS_ERROR: -p_A, AREA_ROD_ERROR: p_B}
            balance_terms = sum(balance[n] * columns[n] for n in self.balance_names() if balance[n] != 0.0)
            balance_terms = balance_terms + np.zeros(t.size)
            raw = self._raw_force(rec, index, fp_raw, x, v, a, motion_key)
            mult = multiplier_series(np.ascontiguousarray(v), np.ascontiguousarray(x),
                                     np.ascontiguousarray(rec.elapsed), np.ascontiguousarray(p_A),
                                     np.ascontiguousarray(p_B), fp_full)
            friction = mult * raw - force_offset
            for e in residual_terms:
                columns = self._regressor_arrays(index)
                for key, value in e.values:
                    friction = friction + value * columns[key]
            measured = known - balance_terms
            if scaled:
                (name,) = scaled[:1]
                g, c = components[name]
                rest = known - g * c
                true_c = (balance_terms + friction - rest) / g
                friction = rest + g * to_measured(t, true_c, sensors[name]) - balance_terms
            predicted = friction
            if self.offsets == "per_session":
                # the session's own zero: its mean residual where it is fitted (else on its held-out samples)
                own = rec.masks.get(FIT, rec.masks.get(HOLDOUT))
                offset = float(np.mean((measured - predicted)[own]))
                measured = measured - offset
                if offsets_out is not None:
                    offsets_out[rec.name] = offset
            if part is None:
                continue
            mask = rec.masks[part]
            out.append(Record(rec.name, rec.elapsed[mask], {self.signal: measured[mask]},
                              {self.signal: predicted[mask]}))
        return out

    def session_offsets(self, effects: tuple[Effect, ...], calibration: Mapping[str, float]) -> dict[str, float]:
        """Per-session offsets of a state (per_session mode; empty otherwise), by session name."""
        if self.offsets != "per_session":
            return {}
        found: dict[str, float] = {}
        self._predict(effects, calibration, None, found)
        return found

    def variables(self, part: str, records: list[Record]) -> list[dict[str, np.ndarray]]:
        # (the residual against the model output itself is the `scale` diagnostic)
        out = []
        for rec in self.records:
            if part not in rec.masks:
                continue
            d, mask = rec.data, rec.masks[part]
            v = d.v[mask]
            out.append({
                "position": d.x[mask], "velocity": v, "velocity_sign": np.sign(v), "speed": np.abs(v),
                "acceleration": d.a[mask], "pressure_rodless": d.p_A[mask], "pressure_rod": d.p_B[mask],
                "pressure_sum": d.p_A[mask] + d.p_B[mask], "elapsed_time": rec.elapsed[mask],
            })
        return out

    def extended_params(self, effects: Iterable[Effect], calibration: Mapping[str, float]):
        """The rig parameters with the selected effects, the calibrated friction, and the force_balance section
        of these rig terms (its values as calibrated, per-session offsets by session)."""
        from ..identify.data import session_label

        effects = tuple(effects)
        friction = feasible_friction({k: v for k, v in calibration.items() if k in fr.FRICTION_PARAMETER_NAMES},
                                     self.params)
        overrides: dict = {f"friction.{k}": v for k, v in friction.items()}
        if self.settings.rig_terms != "(given)":
            own = self.session_offsets(effects, calibration)
            overrides["force_balance"] = {
                "rig_terms": self.settings.rig_terms,
                "values": {k: v for k, v in self.balance_values(calibration).items() if k in self.balance_names()},
                "session_offsets": {session_label(k): v for k, v in own.items()},
                "sessions": [session_label(n) for n in self.fit_names]}
        return extended_params(self.params, effects, overrides)

    def balance_values(self, calibration: Mapping[str, float]) -> dict[str, float]:
        return {k: float(calibration.get(k, v)) for k, v in self.balance.items()}

    # ---- the open world: parameters, structure, a residual model, the noise floor (refine/sources, adequacy) ---
    def _force_scale(self) -> float:
        """RMS of the measured friction force on the compared fit samples (the scale of force-like terms)."""
        values = [(rec.data.known_force - self.balance[MASS] * (rec.data.a + rec.data.gravity_factor))[rec.masks[p]]
                  for rec in self.records for p in rec.masks if p == FIT]
        x = np.concatenate(values) if values else np.zeros(1)
        return float(np.sqrt(np.mean(x * x))) or 1.0

    def _stroke(self) -> float:
        return max(float(np.ptp(rec.data.x)) for rec in self.records) or 1.0

    def parameter_space(self) -> list:
        """The friction law's parameters (those not calibrated) and the force-balance rig terms."""
        from .sources.parameters import rig_file_specs, spec_for

        calibrated = {d.key for d in self.calibration_dimensions}
        keys = [f"friction.{n}" for n in MODEL_PARAMETERS[self.model] if n not in calibrated]
        if self.params.effects.pressure_factor:
            keys.append("friction.pressure_coefficient")
        specs = rig_file_specs(self.params, keys, {}, friction_family)
        force, stroke = self._force_scale(), self._stroke()
        t = self.terms
        terms = []
        if MASS not in calibrated:
            terms.append(("moving_mass", t.moving_mass.value, "kg", "moving mass", None))
        # (the offset F_0 and an inclination, m g sin alpha, add a constant force: the catalogue's
        # constant_force_offset is that candidate already, with its own sign convention and bounds)
        if STIFFNESS not in calibrated:
            terms.append(("position_stiffness", t.position_stiffness.value, "N/m",
                          "spring-like force along the stroke k_x", force / stroke))
        # the gains of the recorded force components (areas, measured-force gains); not when one component is
        # the whole force: its gain is then the unit of the compared force, and with the rest calibrated a gain
        # below 1 shrinks every residual alike (the catalogue's sensor_scale predicts such a gain forward)
        gains = []
        if t.uses_rodless_pressure:
            gains.append(("area_rodless", t.area_rodless, "m^2", "effective rodless area A_A", None))
        if t.uses_rod_pressure:
            gains.append(("area_rod", t.area_rod, "m^2", "effective rod-side area A_B", None))
        for name, gain in t.measured_forces.items():
            if gain != 0.0:
                gains.append((f"measured_forces.{name}", gain, "1", f"gain of the measured {name}", None))
        if len(gains) > 1:
            terms += gains
        for name, value, unit, title, scale in terms:
            spec = spec_for(RIG_TERMS + name, value, unit, f"{title} (rig terms)", "force balance (rig terms)",
                            scale)
            if spec is not None:
                specs.append(spec)
        return specs

    def unscreened(self) -> list[str]:
        calibrated = [d.key for d in self.calibration_dimensions]
        out = ["the rest of the rig file (a friction session's force balance holds only the friction law and the "
               "rig terms)", "friction.dwell_velocity, reference_pressure_sum (regularisation, a reference)",
               "rig_terms.offset, inclination (a constant force: the catalogue's constant_force_offset)"]
        components = int(self.terms.uses_rodless_pressure) + int(self.terms.uses_rod_pressure) + \
            sum(1 for g in self.terms.measured_forces.values() if g != 0.0)
        if components == 1:
            out.append("the gain of the one recorded force component (the unit of the compared force; the "
                       "catalogue's sensor_scale predicts a gain error forward)")
        if calibrated:
            out.append(f"{', '.join(calibrated)} (calibrated with every candidate)")
        return out

    def blind_spot_hint(self, family: str) -> str:
        if family in ("lubricant film", "presliding (bristles)", "friction levels (Coulomb, Stribeck)"):
            return (f"the compared samples are sliding (|v| >= {self.min_speed:g} m/s), where it changes little; "
                    f"lower --min-speed or record slower motion and dwells of other lengths")
        return ""

    def structure_options(self):
        """The richer friction laws above the current one (their extra parameters fitted from the rig file's
        values), and for lugre_film the other film form, the other zeta reading and a quasi-static film."""
        from ..model.friction import MODELS
        from .sources.structure import StructureOption, hysteresis_option

        ladder = tuple(reversed(MODELS))          # coulomb_viscous, stribeck, lugre, lugre_film
        bounds = dict(DEFAULT_BOUNDS)
        bounds.update({k: tuple(v) for k, v in self.terms.bounds.items()})
        first = ("F_s", "v_str", "T_c", "k0", "k1", "zeta", "K_f", "v_b", "tau_hp", "tau_hn", "tau_h0")
        f = self.params.friction
        options = []
        for richer in ladder[ladder.index(self.model) + 1:]:
            extra = [n for n in MODEL_PARAMETERS[richer] if n not in MODEL_PARAMETERS[self.model]]
            extra.sort(key=lambda n: first.index(n) if n in first else len(first))
            dims = []
            for n in extra:
                lower, upper = (float(b) for b in bounds[n])
                dims.append(Dimension(f"friction.{n}", lower, upper, min(max(float(getattr(f, n)), lower), upper),
                                      n not in LINEAR_PARAMETERS and lower > 0.0))
            units = tuple((d.key, fr_unit(d.key)) for d in dims)
            options.append(StructureOption(f"friction.model={richer}", f"friction law {self.model} -> {richer} "
                                           f"(+ {', '.join(extra)} fitted)", (("friction.model", richer),),
                                           tuple(dims), units))
        if self.model in ("coulomb_viscous", "stribeck") and f.hysteresis == "none":
            options.append(hysteresis_option(self.model, f.gms_elements, self._stroke()))
        if self.model == "lugre_film":
            other = "B" if f.film_form == "A" else "A"
            options.append(StructureOption(f"friction.film_form={other}", f"film form {f.film_form} -> {other}",
                                           (("friction.film_form", other),)))
            reading = "film_exponent" if f.zeta_reading == "stribeck_exponent" else "stribeck_exponent"
            options.append(StructureOption(f"friction.zeta_reading={reading}",
                                           f"zeta read as the {reading.replace('_', ' ')}",
                                           (("friction.zeta_reading", reading),)))
            if self.params.effects.film_dynamics:
                options.append(StructureOption("effects.film_dynamics=false", "quasi-static lubricant film",
                                               (("effects.film_dynamics", False),)))
        return options, []

    def regressor_library(self):
        """Named regressors of the friction residual. Not the recorded force components themselves (pressures,
        measured forces) nor the model's friction force: together they rebuild the measured force, its noise
        included, and the residual exactly, naming nothing. (Area and gain errors are the parameter source's
        rig_terms.area_* and measured_forces.*; the acceleration stays, for the mass, its noise being small.)"""
        from .sources.residual_model import Term

        f_c = max(float(self.params.friction.F_c), 1e-9)
        out = [
            Term("1", "constant", "N", "a constant force (rig_terms.offset, constant_force_offset)",
                 RIG_TERMS + "offset", "F_0 {v:+.4g} N"),
            Term("a", "acceleration", "kg", "moving mass error (rig_terms.moving_mass)", RIG_TERMS + "moving_mass",
                 "moving mass {v:+.4g} kg"),
            Term("v", "velocity", "N*s/m", "viscous coefficient (friction.k2)", "friction.k2", "k2 {v:+.4g} N s/m"),
            Term("sign(v)", "direction", "N", "Coulomb level (friction.F_c)", "friction.F_c", "F_c {v:+.4g} N"),
            Term("S(v) sign(v)", "Stribeck shape exp(-(|v|/v_str)^zeta) sign(v)", "N",
                 "Stribeck height (friction.F_s)", "friction.F_s", "F_s - F_c {v:+.4g} N"),
            Term("x", "position", "N/m", "spring-like force along the stroke (rig_terms.position_stiffness)",
                 RIG_TERMS + "position_stiffness", "k_x {v:+.4g} N/m"),
            Term("x sign(v)", "position x direction", "N/m", "position-dependent friction "
                 "(position_dependent_friction)", "", "gradient about {v:+.4g} 1/m", 1.0 / f_c),

            Term("t sign(v)", "elapsed time x direction", "N/s", "friction drift (friction_drift)", "",
                 "rate about {v:+.4g} 1/s", 1.0 / f_c),
            Term("dF_model/dt", "rate of the model's friction force", "s", "a time shift of the force balance "
                 "against the motion (sensor_delay)", "", "shift {v:+.4g} s"),
            Term("|v| v", "velocity squared", "N*s^2/m^2"),
            Term("v^3", "velocity cubed", "N*s^3/m^3"),
            Term("x^2", "position squared", "N/m^2"),
            Term("a sign(v)", "acceleration x direction", "kg"),
        ]
        if self.terms.uses_rodless_pressure or self.terms.uses_rod_pressure:
            out.append(Term("p_sum sign(v)", "(p_A + p_B - reference) x direction", "N/Pa", "pressure-dependent "
                            "friction (pressure_dependent_friction)", "", "coefficient about {v:+.4g} 1/Pa", 1.0 / f_c))
        return out

    def _regressor_arrays(self, index: int) -> dict[str, np.ndarray]:
        """The library's regressors over the whole record (cached): data and the base model's friction."""
        cache = self.__dict__.setdefault("_regressor_cache", {})
        if index in cache:
            return cache[index]
        rec = self.records[index]
        d = rec.data
        f = self.params.friction
        sign = np.sign(d.v)
        shape = f.zeta if f.zeta_reading == "stribeck_exponent" else fr.FIXED_STRIBECK_EXPONENT
        stribeck = np.exp(-(np.abs(d.v) / f.v_str) ** shape) * sign
        fp_full, _ = self._vectors((), self.calibration_start)
        raw = self._raw_force(rec, index, self._raw_vector(fp_full), d.x, d.v, d.a, ())
        model = raw * multiplier_series(np.ascontiguousarray(d.v), np.ascontiguousarray(d.x),
                                        np.ascontiguousarray(rec.elapsed), np.ascontiguousarray(d.p_A),
                                        np.ascontiguousarray(d.p_B), fp_full)
        dt = d.dt
        out = {"1": np.ones_like(d.v), "a": d.a, "v": d.v, "sign(v)": sign, "S(v) sign(v)": stribeck, "x": d.x,
               "x sign(v)": d.x * sign,
               "t sign(v)": rec.elapsed * sign, "dF_model/dt": np.gradient(model, dt),
               "|v| v": np.abs(d.v) * d.v, "v^3": d.v ** 3, "x^2": d.x ** 2, "a sign(v)": d.a * sign}
        if self.terms.uses_rodless_pressure or self.terms.uses_rod_pressure:
            out["p_sum sign(v)"] = (d.p_A + d.p_B - f.reference_pressure_sum) * sign
        cache[index] = out
        return out

    def regressors(self, part: str, state=None) -> dict[str, np.ndarray]:
        """The library's regressors on the compared samples of `part`, records concatenated."""
        parts: dict[str, list[np.ndarray]] = {}
        for index, rec in enumerate(self.records):
            if part not in rec.masks:
                continue
            for name, values in self._regressor_arrays(index).items():
                parts.setdefault(name, []).append(values[rec.masks[part]])
        return {k: np.concatenate(v) for k, v in parts.items()}

    def _base_residual(self, index: int, data: IdentificationData, forces: dict) -> np.ndarray:
        """measured - predicted friction of the base model (no effects, starting calibration) over a record."""
        rec = self.records[index]
        fp_full, force_offset = self._vectors((), self.calibration_start)
        fp_raw = self._raw_vector(fp_full)
        raw = raw_friction(fp_raw, data)
        mult = multiplier_series(np.ascontiguousarray(data.v), np.ascontiguousarray(data.x),
                                 np.ascontiguousarray(rec.elapsed), np.ascontiguousarray(data.p_A),
                                 np.ascontiguousarray(data.p_B), fp_full)
        b = {k: float(self.calibration_start.get(k, v)) for k, v in self.balance.items()}
        # (the known force of `condition` already holds the measured forces with their gains)
        measured = data.known_force - b[MASS] * (data.a + data.gravity_factor) - b[OFFSET] - b[STIFFNESS] * data.x
        return measured - (mult * raw - force_offset)

    def noise_floors(self) -> dict:
        """{part: {signal: NoiseFloor}}: a replay of the conditioning, the force balance and the friction model
        with white noise of each recorded channel's own noise level (compare/noise_floor.py) added."""
        cached = self.__dict__.get("_floors")
        if cached is not None:
            return cached
        from ..compare.noise_floor import NoiseFloor, effective_fraction, replay_floor, white_noise_std
        from ..io.bags import Series

        samples: dict[str, list[np.ndarray]] = {}
        sources: dict[str, float] = {}
        for index, rec in enumerate(self.records):
            if not rec.raw:
                continue
            raw = rec.raw
            stds = {k: white_noise_std(s.values) for k, s in raw.items()}
            for k, v in stds.items():
                sources[k] = max(sources.get(k, 0.0), float(v)) if math.isfinite(v) else sources.get(k, 0.0)
            union = np.zeros(rec.data.t.size, dtype=bool)
            for mask in rec.masks.values():
                union |= mask

            def pipeline(values, rec=rec, index=index):
                signals = {k: Series(raw[k].t, values[k], raw[k].unit, raw[k].topic) for k in raw}
                data, forces = conditioned(signals, self.terms, rec.name, 1.0 / rec.data.dt)
                return self._base_residual(index, data, forces)[union]

            base = self._base_residual(index, rec.data, rec.forces)[union]
            _, sample = replay_floor(pipeline, {k: s.values for k, s in raw.items()}, stds, seed=7 + index,
                                     baseline=base)
            full = np.full(rec.data.t.size, np.nan)
            full[union] = sample
            for part, mask in rec.masks.items():
                samples.setdefault(part, []).append(full[mask])
        floors = {}
        for part in (FIT, HOLDOUT):
            parts = [p[np.isfinite(p)] for p in samples.get(part, [])]
            parts = [p for p in parts if p.size]
            if not parts:
                floors[part] = {self.signal: NoiseFloor(math.nan, "none")}
                continue
            x = np.concatenate(parts)
            eff = float(np.average([effective_fraction(p) for p in parts], weights=[p.size for p in parts]))
            floors[part] = {self.signal: NoiseFloor(float(np.sqrt(np.mean(x * x))), "replay", eff, dict(sources),
                                               int(x.size))}
        self._floors = floors
        return floors

    def excitation(self) -> dict[str, dict[str, float]]:
        """Per session: what its motion covers (to tell a held-out session of another profile)."""
        out = {}
        for rec in self.records:
            d = rec.data
            speed = np.abs(d.v[d.match])
            out[rec.name] = {"duration_s": float(d.t[-1] - d.t[0]), "speed_p50": float(np.quantile(speed, 0.5)),
                             "speed_p90": float(np.quantile(speed, 0.9)), "speed_max": float(speed.max()),
                             "position_range_m": float(np.ptp(d.x)),
                             "rest_share": float(np.mean(speed < self.terms.conditioning.dwell_speed))}
        return out


FRICTION_FAMILIES = {
    "F_c": "friction levels (Coulomb, Stribeck)", "F_s": "friction levels (Coulomb, Stribeck)",
    "v_str": "friction levels (Coulomb, Stribeck)", "zeta": "friction levels (Coulomb, Stribeck)",
    "k2": "viscous friction", "T_c": "viscous friction", "k0": "presliding (bristles)",
    "k1": "presliding (bristles)", "K_f": "lubricant film", "v_b": "lubricant film", "tau_hp": "lubricant film",
    "tau_hn": "lubricant film", "tau_h0": "lubricant film", "pressure_coefficient": "pressure factor",
    "gms_length": "presliding (Maxwell-slip elements)",
}


def friction_family(key: str) -> str:
    return FRICTION_FAMILIES.get(key.rsplit(".", 1)[-1], "friction")


def fr_unit(key: str) -> str:
    """The unit of a friction parameter (friction.<name>) from the rig file's spec."""
    import dataclasses

    from ..params import Friction

    name = key.rsplit(".", 1)[-1]
    for f in dataclasses.fields(Friction):
        if f.name == name:
            return f.metadata.get("unit", "")
    return ""
