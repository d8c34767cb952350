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

This module holds the model (construction, candidates, prediction); the session's data (records, the
conditioning of identify/compared.py, the settings line) are in friction_data.py, what the open world's sources
ask of a session (parameter space, law ladder, residual model, noise floor) in friction_sources.py.
"""
from __future__ import annotations

import dataclasses
import math
from collections import OrderedDict
from collections.abc import Iterable, Mapping

import numpy as np

from ..errors import DataError
from ..identify.compared import MIN_COMPARED_SHARE, compared_speed, steep_speed  # noqa: F401 (refine's names)
from ..identify.data import required_signals
from ..identify.problem import (AREA_ROD_ERROR, AREA_RODLESS_ERROR, BALANCE_TERMS, DEFAULT_BOUNDS, LINEAR_PARAMETERS,
                                MASS, MODEL_PARAMETERS, OFFSET, STIFFNESS)
from ..identify.rig_terms import RigTerms
from ..measure.transforms import to_measured, to_true, transforms
from ..model import friction as fr
from ..model.extensions import extension_parameter
from ..rig.sensors import NEUTRAL
from .effects import CATALOGUE, RIG_TERMS, Candidate, Dimension, Effect, candidate, enabled_sensor_effects, \
    extended_params, model_effects
# the session's data and the sources' side live in their own modules; their names stay importable from here
from .friction_data import (FrictionRecord, SessionSettings, conditioned, conditioning_for,  # noqa: F401
                            feasible_friction, load_record, multiplier_series, replace_params_model)
from .friction_data import GMS_SLOTS, raw_friction
from .friction_sources import FrictionSources, fr_unit, friction_family  # noqa: F401
from .session import FIT, FRICTION, HOLDOUT, Record, SessionModel, source_name
from ..model.gear_mesh import mesh_ripple

SIGNAL = "cylinder_friction"         # the compared signal of a linear bench (a rotary one: actuator_friction)
FRICTION_EXTENSIONS = ("direction_asymmetric_friction", "position_dependent_friction",
                       "pressure_dependent_friction", "friction_drift")
SENSOR_EXTENSIONS = ("sensor_delay", "sensor_scale", "measurement_offset", "sensor_lag")
DELAY_SHARE = 0.25         # a delay or lag is searched up to this share of the median time between reversals ...
MIN_DELAY_REACH = 0.05     # ... and at least this far [s]
PLAUSIBLE_SAMPLES = 20     # a delay or lag of up to this many sample periods (at least 30 ms) is plausible
CACHE_SIZE = 16
PRESSURE_SUM_SPREAD = 0.02   # pressure_dependent_friction needs p_A + p_B to vary by this share (std / mean)
# friction-session extensions whose one value is a slot of the friction vector (or the constant force): set
# directly, without rebuilding the rig parameters for every evaluation
EXTENSION_SLOTS = {"direction_asymmetric_friction": fr.NEGATIVE_SCALE, "position_dependent_friction":
                   fr.POSITION_GRADIENT, "pressure_dependent_friction": fr.PRESSURE_COEFFICIENT,
                   "friction_drift": fr.DRIFT_RATE, "constant_force_offset": -1}
PERIODIC = "position_periodic_friction"     # its sine, cosine and period slots, set directly too


class FrictionSessionModel(FrictionSources, SessionModel):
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
        source = "sessions" if holdout_bags else "whole sessions" if split is None else f"time split at {split:g}"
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
        # one conditioning and one speed window with identify-friction and compare (identify/compared.py)
        self.differentiator, conditioning_reason = conditioning_for(params, terms, model, own)
        loaded = []
        for bag in [*fit_bags, *holdout_bags]:      # one grid rate for all (the first session's)
            rate = 1.0 / loaded[0][1].dt if loaded else None
            loaded.append((bag, *load_record(bag, terms, rate, self.differentiator)))
            if progress:
                progress()
        fit_data = [d for _, d, *_ in loaded[:len(fit_bags)]]
        pooled = pool(fit_data)
        noise = data_velocity_noise(pooled, terms)
        stated_speed = params.force_balance.min_speed if own and model == params.friction.model else 0.0
        if min_speed is not None:
            self.min_speed, speed_reason = float(min_speed), "--min-speed"
        elif stated_speed > 0.0:
            self.min_speed = float(stated_speed)
            speed_reason = "the identification's compared speed (force_balance.min_speed)"
        else:
            self.min_speed, speed_reason = compared_speed(params, terms, fit_data, noise, model_range=own)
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
        self.pressure_sum_varies = False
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
            spread = float(np.std(pressures) / max(abs(float(np.mean(pressures))), 1e-300))
            # a factor on a pressure sum that hardly varies is the friction level itself: not a separate effect
            self.pressure_sum_varies = spread >= PRESSURE_SUM_SPREAD
            if not self.pressure_sum_varies:
                self.notes.append(f"pressure_dependent_friction not offered: the sessions' p_A + p_B varies by "
                                  f"{100 * spread:.2g} % only (a factor on it would be the friction level, which the "
                                  f"friction parameters are)")
        self._cache: OrderedDict = OrderedDict()
        self.settings = SessionSettings(model, model_reason, label, rig_terms_reason or "given", bool(calibrate),
                                        calibrate_reason, self.min_speed, speed_reason, self.offsets, offsets_reason,
                                        self.reference_pressure, reference_reason, dict(self.balance),
                                        terms.motion, self.differentiator, conditioning_reason)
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
        # what the parameter file says (before any data-driven start): the report says how far calibration moves
        self.calibration_file_values = {d.key: float(getattr(self.params.friction, d.key)) if d.key in current
                                        else float(self.balance[d.key]) for d in dims}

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
            if name in enabled or (name == "pressure_dependent_friction" and not (uses_pressure and
                                                                                  self.pressure_sum_varies)):
                continue
            if name == "constant_force_offset" and self.offsets == "per_session":
                continue        # every session has its own offset already
            if name == "gear_mesh_ripple":
                continue
            if name == "pressure_dependent_friction" and self.reference_pressure is not None:
                out.append(candidate(name, bounds=self._pressure_bounds(),
                                     settings={"reference_pressure": self.reference_pressure}))
                continue
            out.append(candidate(name))
        if self.terms.mesh_period > 0.0 and "gear_mesh_ripple" not in enabled:
            # a gear in the drive: a ripple at its mesh period; amplitudes bounded by the friction level
            span = 2.0 * self._force_scale()
            ripple = candidate("gear_mesh_ripple", bounds={"sine": (-span, span), "cosine": (-span, span)},
                               settings={"period": self.terms.mesh_period})
            unit = self.terms.units["force"]
            out.append(dataclasses.replace(ripple, units=(("sine", unit), ("cosine", unit),
                                                          ("period", self.terms.units["position"]))))
        for signal in required_signals(self.terms):
            for name in SENSOR_EXTENSIONS:
                if name in enabled:
                    continue
                if name == "sensor_lag" and not any(g != 0.0 for g in self.terms.measured_forces.values()):
                    # a balance of pressures alone: a lag of a pressure channel takes up the conditioning's own
                    # phase (a 4 ms lag of p_B gains 8 % held out on a clean emulated shell-cylinder session)
                    continue
                bounds = None
                if name == "measurement_offset":
                    span = self._signal_span(signal)
                    bounds = {"offset": (-span, span)}
                elif name == "sensor_delay":
                    bounds = {"delay": (-self.delay_reach(), self.delay_reach())}
                elif name == "sensor_lag":
                    bounds = {"time_constant": (0.0, self.delay_reach())}
                cand = candidate(name, signal, bounds)
                if name in ("sensor_delay", "sensor_lag"):
                    key = cand.dimensions[0].key
                    p = max(0.03, PLAUSIBLE_SAMPLES * float(self.records[0].data.dt))
                    cand = dataclasses.replace(cand, plausible=((key, -p if name == "sensor_delay" else 0.0, p),))
                out.append(cand)
        return out

    def sample_period(self) -> float:
        """The records' grid step [s] (the time resolution of a sensor delay or lag)."""
        return float(self.records[0].data.dt)

    def delay_reach(self) -> float:
        """How long a sensor delay or lag the sessions can show: DELAY_SHARE of the median time between
        reversals of the motion (a longer one mixes up the strokes), within the registry's range."""
        from ..model.extensions import EXTENSIONS

        cached = self.__dict__.get("_delay_reach")
        if cached is not None:
            return cached
        runs = []
        for rec in self.records:
            s = np.sign(rec.data.v)
            moving = s[s != 0]
            if moving.size < 2:
                continue
            changes = np.flatnonzero(np.diff(moving) != 0)
            lengths = np.diff(np.r_[0, changes + 1, moving.size]) * float(rec.data.dt)
            runs.extend(lengths[lengths > 10 * float(rec.data.dt)])
        limit = EXTENSIONS["sensor_delay"].parameter("delay").upper
        reach = DELAY_SHARE * float(np.median(runs)) if runs else MIN_DELAY_REACH
        self._delay_reach = float(min(max(reach, MIN_DELAY_REACH), limit))
        return self._delay_reach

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
        catalogue = [e for e in model_effects(effects) if e.source == CATALOGUE and e.name != "gear_mesh_ripple"]
        direct = [e for e in catalogue if e.name in EXTENSION_SLOTS]
        periodic = [e for e in catalogue if e.name == PERIODIC]
        other = tuple(e for e in catalogue if e.name not in EXTENSION_SLOTS and e.name != PERIODIC)
        cache = self.__dict__.setdefault("_vector_cache", {})
        key = tuple(e.key for e in other)
        if key not in cache:
            params = extended_params(self.params, other)
            cache[key] = (fr.friction_vector(params), extension_parameter(params, "constant_force_offset", "force"))
        fp, force_offset = cache[key]
        fp = fp.copy()
        for e in periodic:
            p = dict(e.values)
            fp[fr.RIPPLE_SINE], fp[fr.RIPPLE_COSINE] = p.get("sine", 0.0), p.get("cosine", 0.0)
            fp[fr.RIPPLE_PERIOD] = p.get("period", fp[fr.RIPPLE_PERIOD])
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
        ripples = [e for e in effects if e.source == CATALOGUE and e.name == "gear_mesh_ripple"]
        forward = self._forward_channels()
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
                motion_key = (pos.delay, pos.scale, pos.lag)
            # the recorded force components of the balance, gain -> values; a sensor-side effect is undone
            # (true = (recorded(t + delay) - offset) / scale), except on a component with a scale error: undoing
            # a scale would rescale the compared force itself, so that one is predicted forward instead
            components = self._components(rec, terms_changes)
            scaled = [n for n in components if n in forward and sensors.get(n, NEUTRAL) != NEUTRAL and
                      (sensors[n].scale != 1.0 or sensors[n].lag != 0.0)]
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
            for e in ripples:           # model/gear_mesh.py: resisting, read in the balance like friction
                friction = friction + mesh_ripple(x, e.value("period"), e.value("sine"), e.value("cosine"))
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

    def _forward_channels(self) -> tuple[str, ...]:
        """The recorded components whose sensor gain or lag is predicted forward (the compared force is in their
        units, so undoing a gain would rescale the compared force itself): the measured forces when the balance
        has one (a pressure gain there is undone: the friction is the measured force's part), else every
        component (a balance of pressures alone carries the friction in the pressures' units)."""
        forces = tuple(n for n, g in self.terms.measured_forces.items() if g != 0.0)
        return forces or ("pressure_rodless", "pressure_rod")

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
                "sessions": [session_label(n) for n in self.fit_names],
                # how refine conditioned and compared: compare --params and a later refine do the same
                "differentiator": self.differentiator, "min_speed": float(self.min_speed)}
        return extended_params(self.params, effects, overrides)

    def balance_values(self, calibration: Mapping[str, float]) -> dict[str, float]:
        return {k: float(calibration.get(k, v)) for k, v in self.balance.items()}
