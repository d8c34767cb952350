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
from ..identify.problem import BALANCE_TERMS, DEFAULT_BOUNDS, LINEAR_PARAMETERS, MASS, MODEL_PARAMETERS, OFFSET, \
    STIFFNESS
from ..identify.rig_terms import RigTerms
from ..model import friction as fr
from ..model.extensions import extension_parameter
from ..rig.sensors import NEUTRAL
from .effects import Candidate, Dimension, Effect, candidate, enabled_sensor_effects, extended_params, model_effects
from .measurement import to_measured, to_true, transforms
from .session import FIT, FRICTION, HOLDOUT, Record, SessionModel, read_source, source_name

SIGNAL = "cylinder_friction"
FRICTION_EXTENSIONS = ("direction_asymmetric_friction", "position_dependent_friction",
                       "pressure_dependent_friction", "friction_drift")
SENSOR_EXTENSIONS = ("sensor_delay", "sensor_scale", "measurement_offset")
CACHE_SIZE = 16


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


def _conditioned_force(signal, t: np.ndarray, terms: RigTerms) -> np.ndarray:
    """A measured force on the uniform grid, filtered as identify/data.py's `condition` filters forces."""
    tt, idx = np.unique(signal.t, return_index=True)
    values = np.interp(t, tt, signal.values[idx])
    c = terms.conditioning
    return lowpass(values, 1.0 / float(t[1] - t[0]), c.cutoff, c.order) if c.filter_forces else values


def load_record(bag, terms: RigTerms) -> tuple[IdentificationData, dict, float]:
    signals = read_source(bag, required_signals(terms), required=True)
    data = condition(signals, terms, source_name(bag))
    forces = {name: _conditioned_force(signals[name], data.t, terms)
              for name, gain in terms.measured_forces.items() if gain != 0.0}
    start = min(float(s.t[0]) for s in signals.values())
    return data, forces, start


def compared_speed(params, terms: RigTerms) -> float:
    """Slowest compared speed: above the conditioning's near-rest speed and above the steep part of the
    friction model's velocity dependence (Stribeck term below 2 % of its height; for coulomb_viscous the
    smooth sign above 98 %). Slower, the predicted force is a steep function of the velocity, so the
    conditioned velocity's small errors (filter smoothing at reversals, the slow near-rest estimate) dominate
    the residual whatever the effect; on the emulated bench they alone would look like a 0.7 ms sensor delay."""
    f = params.friction
    if f.model == "coulomb_viscous":
        steep = math.atanh(0.98) * f.dwell_velocity
    else:
        shape = f.zeta if f.zeta_reading == "stribeck_exponent" else fr.FIXED_STRIBECK_EXPONENT
        steep = f.v_str * math.log(50.0) ** (1.0 / shape)
    return max(terms.conditioning.dwell_speed, steep)


class FrictionSessionModel(SessionModel):
    def __init__(self, params, terms: RigTerms, fit_bags: list, holdout_bags: list, split: float,
                 calibrate: bool = False, model: str | None = None, min_speed: float | None = None,
                 progress=None):
        from ..params import replace_params

        names_fit = [source_name(b) for b in fit_bags]
        names_hold = [source_name(b) for b in holdout_bags]
        source = "sessions" if holdout_bags else f"time split at {split:g}"
        super().__init__(FRICTION, (SIGNAL,), {SIGNAL: "N"}, names_fit, names_hold or names_fit, source, True)
        model = model or params.friction.model
        if model != params.friction.model:
            params = replace_params(params, {"friction.model": model})
        self.params = params
        self.terms = terms
        self.model = model
        self.min_speed = compared_speed(params, terms) if min_speed is None else float(min_speed)
        self.records: list[FrictionRecord] = []
        for bag in fit_bags:
            self.records.append(self._record(bag, terms, split if not holdout_bags else None, (FIT, HOLDOUT)
                                             if not holdout_bags else (FIT,)))
            if progress:
                progress()
        for bag in holdout_bags:
            self.records.append(self._record(bag, terms, None, (HOLDOUT,)))
            if progress:
                progress()
        # the friction model without extensions (and without the pressure factor): F_raw
        plain = replace_params(params, {"extensions": {}, "effects.pressure_factor": False})
        self._raw_fp = fr.friction_vector(plain)
        self._raw_fp[fr.ENABLED] = 1.0
        self._cache: OrderedDict = OrderedDict()
        self.balance = {MASS: terms.moving_mass.value, OFFSET: terms.offset.value,
                        STIFFNESS: terms.position_stiffness.value}
        if calibrate:
            self._calibration(terms, model)

    # ---- construction --------------------------------------------------------------------------------------
    def _record(self, bag, terms: RigTerms, split: float | None, parts: tuple[str, ...]) -> FrictionRecord:
        data, forces, start = load_record(bag, terms)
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
                                f"points with |v| >= {self.min_speed:g} m/s) in the {part} part")
        return FrictionRecord(source_name(bag), data, data.t - start, forces, masks)

    def _calibration(self, terms: RigTerms, model: str) -> None:
        bounds = dict(DEFAULT_BOUNDS)
        bounds.update({k: tuple(v) for k, v in terms.bounds.items()})
        dims, start = [], {}
        for name in MODEL_PARAMETERS[model]:
            if name in terms.fixed:
                continue
            lower, upper = (float(b) for b in bounds[name])
            log = name not in LINEAR_PARAMETERS and lower > 0.0
            current = float(getattr(self.params.friction, name))
            dims.append(Dimension(name, lower, upper, min(max(current, lower), upper), log))
            start[name] = dims[-1].neutral
        for name, term in zip(BALANCE_TERMS, (terms.moving_mass, terms.offset, terms.position_stiffness)):
            if term.identify:
                dims.append(Dimension(name, float(term.lower), float(term.upper),
                                      min(max(term.value, term.lower), term.upper), False))
                start[name] = dims[-1].neutral
        self.calibration_dimensions = dims
        self.calibration_start = start

    # ---- candidates ----------------------------------------------------------------------------------------
    def candidates(self) -> list[Candidate]:
        enabled = {n for n, e in self.params.extensions.items() if e.enabled}
        out = []
        uses_pressure = self.terms.uses_rodless_pressure or self.terms.uses_rod_pressure
        for name in (*FRICTION_EXTENSIONS, "constant_force_offset"):
            if name in enabled or (name == "pressure_dependent_friction" and not uses_pressure):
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

    def _signal_span(self, signal: str) -> float:
        """A bound for a sensor offset: the largest magnitude the signal reaches."""
        values = [self._signal(rec, signal) for rec in self.records]
        return max(float(np.max(np.abs(v))) for v in values) or 1.0

    def _components(self, rec: FrictionRecord) -> dict[str, tuple[float, np.ndarray]]:
        """Recorded force components of the balance: signal -> (gain, conditioned values)."""
        out = {}
        if self.terms.uses_rodless_pressure:
            out["pressure_rodless"] = (self.terms.area_rodless, rec.data.p_A)
        if self.terms.uses_rod_pressure:
            out["pressure_rod"] = (-self.terms.area_rod, rec.data.p_B)
        for name, force in rec.forces.items():
            out[name] = (self.terms.measured_forces[name], force)
        return out

    @staticmethod
    def _signal(rec: FrictionRecord, signal: str) -> np.ndarray:
        d = rec.data
        if signal == "piston_position":
            return d.x
        if signal == "pressure_rodless":
            return d.p_A
        if signal == "pressure_rod":
            return d.p_B
        return rec.forces[signal]

    # ---- the model ----------------------------------------------------------------------------------------
    def _params_with(self, effects: Iterable[Effect], calibration: Mapping[str, float]):
        overrides = {f"friction.{k}": v for k, v in calibration.items() if k in fr.FRICTION_PARAMETER_NAMES}
        return extended_params(self.params, model_effects(effects), overrides)

    def _raw_force(self, rec: FrictionRecord, index: int, fp_raw: np.ndarray, x, v, a, motion_key) -> np.ndarray:
        key = (index, motion_key, fp_raw.tobytes())
        hit = self._cache.get(key)
        if hit is not None:
            self._cache.move_to_end(key)
            return hit
        d = rec.data
        moved = dataclasses.replace(d, x=x, v=v, a=a) if motion_key else d
        inputs: PreparedInputs = prepare_inputs(moved, fp_raw)
        force = simulate_force(fp_raw, inputs)
        self._cache[key] = force
        if len(self._cache) > CACHE_SIZE:
            self._cache.popitem(last=False)
        return force

    def predict(self, effects: tuple[Effect, ...], calibration: Mapping[str, float], part: str) -> list[Record]:
        self.evaluations += 1
        params = self._params_with(effects, calibration)
        fp_full = fr.friction_vector(params)
        fp_full[fr.ENABLED] = 1.0
        fp_raw = fr.with_parameters(self._raw_fp, {k: v for k, v in calibration.items()
                                                   if k in fr.FRICTION_PARAMETER_NAMES})
        force_offset = extension_parameter(params, "constant_force_offset", "force")
        sensors = transforms([*enabled_sensor_effects(self.params), *effects])
        balance = {k: calibration.get(k, v) for k, v in self.balance.items()}
        out = []
        for index, rec in enumerate(self.records):
            if part not in rec.masks:
                continue
            d = rec.data
            t = d.t
            pos = sensors.get("piston_position", NEUTRAL)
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
            components = self._components(rec)
            scaled = [n for n in components if sensors.get(n, NEUTRAL).scale != 1.0]
            corrected = {n: (g, c if n in scaled else to_true(t, c, sensors.get(n, NEUTRAL)))
                         for n, (g, c) in components.items()}
            known = sum(g * c for g, c in corrected.values())
            p_A = to_true(t, d.p_A, sensors.get("pressure_rodless", NEUTRAL))
            p_B = to_true(t, d.p_B, sensors.get("pressure_rod", NEUTRAL))
            balance_terms = balance[MASS] * (a + d.gravity_factor) + balance[OFFSET] + balance[STIFFNESS] * x
            raw = self._raw_force(rec, index, fp_raw, x, v, a, motion_key)
            mult = multiplier_series(np.ascontiguousarray(v), np.ascontiguousarray(x),
                                     np.ascontiguousarray(rec.elapsed), np.ascontiguousarray(p_A),
                                     np.ascontiguousarray(p_B), fp_full)
            friction = mult * raw - force_offset
            measured = known - balance_terms
            if scaled:
                (name,) = scaled[:1]
                g, c = components[name]
                rest = known - g * c
                true_c = (balance_terms + friction - rest) / g
                friction = rest + g * to_measured(t, true_c, sensors[name]) - balance_terms
            predicted = friction
            mask = rec.masks[part]
            out.append(Record(rec.name, rec.elapsed[mask], {SIGNAL: measured[mask]}, {SIGNAL: predicted[mask]}))
        return out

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
        overrides = {f"friction.{k}": v for k, v in calibration.items() if k in fr.FRICTION_PARAMETER_NAMES}
        return extended_params(self.params, effects, overrides)

    def balance_values(self, calibration: Mapping[str, float]) -> dict[str, float]:
        return {k: float(calibration.get(k, v)) for k, v in self.balance.items()}
