"""What the open world's sources ask of a friction session (refine/sources, adequacy): the parameter space,
the friction-law ladder, the residual model's named regressors, the noise floor (identify/compared.py, the floor
identify-friction and compare report) and what each session's motion covers. A mixin of
refine/friction_session.py's FrictionSessionModel."""
from __future__ import annotations

import math

import numpy as np

from ..identify.data import IdentificationData, required_signals
from ..identify.problem import DEFAULT_BOUNDS, LINEAR_PARAMETERS, MASS, MODEL_PARAMETERS, STIFFNESS
from ..model import friction as fr
from .effects import RIG_TERMS, Dimension
from .friction_data import conditioned, multiplier_series, raw_friction
from .session import FIT, HOLDOUT


class FrictionSources:
    """The sources' side of a friction session model (needs its records, terms, params, balance, model,
    calibration and the friction vectors of friction_session.FrictionSessionModel)."""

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
        # with a measured force in the balance the compared force is in its units: its gain is the catalogue's
        # sensor_scale on it, predicted forward (as a rig term it would rescale the compared force and shrink every
        # residual alike), and the areas' gains are fair candidates even beside that one force
        if any(g != 0.0 for g in t.measured_forces.values()):
            terms += [g for g in gains if not g[0].startswith("measured_forces.")]
        elif len(gains) > 1:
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
        # (the known force of `condition` already holds the measured forces with their gains); every linear
        # force-balance term of the prediction, the area errors too (identify/data.py balance_column)
        measured = data.known_force - sum(b[n] * data.balance_column(n) for n in self.balance_names() if b[n] != 0.0)
        return measured - (mult * raw - force_offset)

    def noise_floors(self) -> dict:
        """{part: {signal: NoiseFloor}}: a replay of the conditioning, the force balance and the friction model
        with white noise of each recorded channel's own noise level added (identify/compared.py, the floor
        identify-friction reports)."""
        cached = self.__dict__.get("_floors")
        if cached is not None:
            return cached
        from ..compare.noise_floor import NoiseFloor
        from ..identify.compared import channel_sources, floor_of, noise_samples

        names = required_signals(self.terms)
        samples: dict[str, list[np.ndarray]] = {}
        masks: dict[str, list[np.ndarray]] = {}
        stds = []
        for index, rec in enumerate(self.records):
            if not rec.raw:
                continue

            def pipeline(sessions, rec=rec, index=index):
                data, forces = conditioned(sessions[0], self.terms, rec.name, 1.0 / rec.data.dt,
                                           self.differentiator)
                return [self._base_residual(index, data, forces)]

            _, (sample,), (std,) = noise_samples([(rec.name, rec.raw)], names, pipeline)
            stds.append(std)
            for part, mask in rec.masks.items():
                samples.setdefault(part, []).append(sample)
                masks.setdefault(part, []).append(mask)
        sources = channel_sources(stds)
        floors = {}
        for part in (FIT, HOLDOUT):
            if not samples.get(part):
                floors[part] = {self.signal: NoiseFloor(math.nan, "none")}
                continue
            floors[part] = {self.signal: floor_of(samples[part], masks[part], sources)}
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
