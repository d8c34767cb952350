"""Luffing sessions: the manipulator model (model/simulation.py) run with the session's inputs.

drive "pressure" (default, the seed's set-up): the recorded chamber pressures drive the model; the compared
signals are the other recorded signals the model predicts (hub angle, piston position; the beam strains only
when the model's frame is flexible, a rigid frame predicts none). drive "valve": the valve-driven model
follows the session's reference luffing (params.motion); the pressures are compared too. An effect on the
valve (valve_dead_band) can only show in valve-driven runs.

Model time is the bag's time since its first stamp. Sensor-side extensions act on a compared signal as the
sensor would (measured = scale * true(t - delay) + offset, applied to the model output); on a pressure that
drives the model they are undone before the replay. Simulations are cached by the effects that change them,
so sensor-side candidates on compared signals cost no simulation.
"""
from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Iterable, Mapping

import numpy as np

from ..errors import DataError
from ..rig.sensors import NEUTRAL
from .effects import Candidate, Effect, candidate, enabled_sensor_effects, extended_params, model_effects
from ..measure.transforms import to_measured, to_true, transforms
from .session import FIT, HOLDOUT, LUFFING, Record, SessionModel, read_source, source_name

DRIVES = ("pressure", "valve")
INPUTS = ("pressure_rodless", "pressure_rod")
MODEL_EXTENSIONS = ("direction_asymmetric_friction", "position_dependent_friction", "pressure_dependent_friction",
                    "friction_drift", "constant_force_offset", "joint_viscous_damping", "clearance_change",
                    "support_stiffness_change", "valve_dead_band")
VALVE_ONLY = ("valve_dead_band",)
SENSOR_EXTENSIONS = ("sensor_delay", "sensor_scale", "measurement_offset")
LUFFING_DELAY = 0.05     # s: a sensor delay's search range in a swing of a few seconds (each step a replay)
DEFAULT_SKIP_BEFORE = 0.2        # s, as compare (the seed paper: the initial bearing position is unknown)
CACHE_SIZE = 24
REPLAYS = 2                      # noisy replays per session for the noise floor
REFERENCE_MISMATCH = 0.1         # a recorded swing this much off the reference's is another profile


class LuffingRecord:
    def __init__(self, name: str, signals: dict, masks: dict[str, np.ndarray], t0: float, duration: float):
        self.name = name
        self.signals = signals           # rig signal key -> Series (stamps as recorded)
        self.masks = masks               # part -> {signal: mask}
        self.t0 = t0
        self.duration = duration

    def elapsed(self, signal: str) -> np.ndarray:
        return self.signals[signal].t - self.t0


class LuffingSessionModel(SessionModel):
    def __init__(self, params, fit_bags: list, holdout_bags: list, split: float, drive: str = "pressure",
                 skip_before: float = DEFAULT_SKIP_BEFORE, progress=None):
        from ..params import replace_params

        if drive not in DRIVES:
            raise DataError(f"--drive {drive}: must be one of {', '.join(DRIVES)}")
        source = "sessions" if holdout_bags else f"time split at {split:g}"
        super().__init__(LUFFING, (), {}, [source_name(b) for b in fit_bags],
                         [source_name(b) for b in holdout_bags] or [source_name(b) for b in fit_bags], source, False)
        self.drive = drive
        self.base_params = params
        self.params = replace_params(params, {"motion.drive_mode": drive})
        self.skip_before = float(skip_before)
        self.records: list[LuffingRecord] = []
        for bag in fit_bags:
            self.records.append(self._record(bag, None if holdout_bags else split,
                                             (FIT,) if holdout_bags else (FIT, HOLDOUT)))
            if progress:
                progress()
        for bag in holdout_bags:
            self.records.append(self._record(bag, None, (HOLDOUT,)))
            if progress:
                progress()
        self._cache: OrderedDict = OrderedDict()
        if not holdout_bags:
            self.notes.append("held out: the end of the same session; an open-loop replay's drift is shared by both "
                              "parts, so a held-out session (--holdout) is the sounder check")
        if drive == "valve":
            self._check_reference()
        self.signals, self.units = self._compared_signals()
        for rec in self.records:
            for masks in rec.masks.values():
                for s in list(masks):
                    if s not in self.signals:
                        masks.pop(s)

    # ---- construction --------------------------------------------------------------------------------------
    def _record(self, bag, split: float | None, parts: tuple[str, ...]) -> LuffingRecord:
        name = source_name(bag)
        signals = read_source(bag)
        signals = {k: s for k, s in signals.items() if len(s) > 0}
        if self.drive == "pressure":
            missing = [k for k in INPUTS if k not in signals]
            if missing:
                raise DataError(f"{name}: a pressure-driven replay needs {', '.join(missing)} (not recorded)")
        for key, s in signals.items():
            if not np.all(np.isfinite(s.values)):
                first = s.t[np.argmax(~np.isfinite(s.values))]
                raise DataError(f"{name}: signal {key} is not finite at t = {first:.6f} s")
            if np.any(np.diff(s.t) <= 0):
                raise DataError(f"{name}: signal {key}: stamps not increasing")
        t0 = min(float(s.t[0]) for s in signals.values())
        t1 = max(float(s.t[-1]) for s in signals.values())
        duration = t1 - t0
        if duration <= self.skip_before + 0.05:
            raise DataError(f"{name}: only {duration:.3f} s recorded")
        masks: dict[str, dict[str, np.ndarray]] = {p: {} for p in parts}
        cut = t0 + (split if split is not None else 1.0) * duration
        for key, s in signals.items():
            keep = s.t - t0 >= self.skip_before
            if split is None:
                for p in parts:
                    masks[p][key] = keep
            else:
                masks[FIT][key] = keep & (s.t < cut)
                masks[HOLDOUT][key] = keep & (s.t >= cut)
        return LuffingRecord(name, signals, masks, t0, duration)

    def _check_reference(self) -> None:
        """A valve-driven replay follows the rig file's one reference swing: say so for a session whose recorded
        hub angle does not span it (another profile cannot be replayed valve-driven)."""
        swing = abs(float(self.params.motion.swing_angle))
        for rec in self.records:
            hub = rec.signals.get("hub_angle")
            if hub is None or swing == 0.0:
                continue
            span = float(np.ptp(hub.values))
            if abs(span - swing) > REFERENCE_MISMATCH * swing:
                self.notes.append(f"{rec.name}: the hub angle spans {np.degrees(span):.1f} deg, the reference the "
                                  f"valve-driven replay follows {np.degrees(swing):.1f} deg (motion.swing_angle): "
                                  f"this session had another profile, its replay cannot match (use the pressure "
                                  f"drive or a rig file with its reference)")

    def _compared_signals(self) -> tuple[tuple[str, ...], dict[str, str]]:
        """Recorded signals the model predicts (not the driving pressures, not identically zero)."""
        recorded = set.intersection(*(set(r.signals) for r in self.records))
        base = self._simulate(self.records[0], (), {})
        out, units = [], {}
        for key in sorted(recorded):
            if self.drive == "pressure" and key in INPUTS:
                continue
            if key not in base[1] or not np.ptp(base[1][key]) > 0.0:
                self.notes.append(f"{key}: recorded, but the model predicts no {key} (left out)")
                continue
            out.append(key)
            units[key] = self.records[0].signals[key].unit
        if not out:
            raise DataError(f"{self.records[0].name}: no recorded signal the model predicts")
        return tuple(out), units

    # ---- candidates ----------------------------------------------------------------------------------------
    def candidates(self) -> list[Candidate]:
        enabled = {n for n, e in self.params.extensions.items() if e.enabled}
        out = []
        for name in MODEL_EXTENSIONS:
            if name in enabled:
                continue
            if name in VALVE_ONLY and self.drive != "valve":
                continue
            out.append(candidate(name))
        sensed = list(self.signals) + ([k for k in INPUTS] if self.drive == "pressure" else [])
        for signal in sensed:
            for name in SENSOR_EXTENSIONS:
                if name in enabled:
                    continue
                bounds = None
                if name == "measurement_offset":
                    span = max(float(np.max(np.abs(r.signals[signal].values))) for r in self.records) or 1.0
                    bounds = {"offset": (-span, span)}
                elif name == "sensor_delay":
                    bounds = {"delay": (-LUFFING_DELAY, LUFFING_DELAY)}
                out.append(candidate(name, signal, bounds))
        return out

    def related_candidates(self, cand: Candidate) -> set[str]:
        """Labels of candidates that change a pressure replay the way `cand` does: a constant force and a gain
        or zero error of either chamber's transducer all shift the drive force p_A s_A - p_B s_B, and over one
        swing the chamber pressures move nearly together, so which of them it is shows only in what is left."""
        if self.drive != "pressure":
            return set()
        family = {"constant_force_offset"} | {f"{n}@{k}" for n in ("sensor_scale", "measurement_offset")
                                               for k in INPUTS}
        return family - {cand.label} if cand.label in family else set()

    def is_cheap(self, cand: Candidate) -> bool:
        return cand.kind == "measurement" and cand.signal in self.signals

    def skipped_candidates(self) -> list[tuple[str, str]]:
        if self.drive == "valve":
            return []
        return [(name, "acts on the valve, which a pressure-driven replay bypasses (use --drive valve)")
                for name in VALVE_ONLY]

    # ---- the model ----------------------------------------------------------------------------------------
    def _simulate(self, rec: LuffingRecord, effects: tuple[Effect, ...], calibration: Mapping[str, float],
                  pressure_noise: tuple[np.ndarray, np.ndarray] | None = None):
        """(t, signals) of the model for a record; cached by what changes the simulation. `pressure_noise`
        (added to the driving pressures; not cached) is for the noise floor's replay."""
        from ..model.simulation import PressureInput, simulate

        physics = tuple(sorted(e.key for e in model_effects(effects)))
        sensors = transforms([*enabled_sensor_effects(self.params), *effects])
        inputs = tuple((k, sensors[k]) for k in INPUTS if k in sensors and self.drive == "pressure")
        key = (rec.name, physics, inputs)
        hit = self._cache.get(key) if pressure_noise is None else None
        if hit is not None:
            self._cache.move_to_end(key)
            return hit
        self.evaluations += 1
        params = extended_params(self.params, model_effects(effects))
        pressure_input = None
        if self.drive == "pressure":
            p_A, p_B = rec.signals["pressure_rodless"], rec.signals["pressure_rod"]
            t = p_A.t - rec.t0
            a = to_true(t, p_A.values, sensors.get("pressure_rodless", NEUTRAL))
            b = to_true(t, np.interp(p_A.t, p_B.t, p_B.values), sensors.get("pressure_rod", NEUTRAL))
            if pressure_noise is not None:
                a, b = a + pressure_noise[0], b + pressure_noise[1]
            pressure_input = PressureInput(t, a, b)
        rate = max(1.0 / float(np.median(np.diff(s.t))) for s in rec.signals.values())
        result = simulate(params, duration=rec.duration, pressure_input=pressure_input, output_rate=rate)
        value = (np.asarray(result.t, dtype=float), {k: np.asarray(v, dtype=float) for k, v in result.signals.items()})
        if pressure_noise is not None:
            return value
        self._cache[key] = value
        if len(self._cache) > CACHE_SIZE:
            self._cache.popitem(last=False)
        return value

    def predict(self, effects: tuple[Effect, ...], calibration: Mapping[str, float], part: str) -> list[Record]:
        sensors = transforms([*enabled_sensor_effects(self.params), *effects])
        out = []
        for rec in self.records:
            if part not in rec.masks:
                continue
            t_sim, sim = self._simulate(rec, effects, calibration)
            measured, predicted, times = {}, {}, {}
            for s in self.signals:
                mask = rec.masks[part][s]
                t = rec.elapsed(s)[mask]
                model = to_measured(t_sim, sim[s], sensors.get(s, NEUTRAL))
                predicted[s] = np.interp(t, t_sim, model)
                measured[s] = rec.signals[s].values[mask]
                times[s] = t
            out.append(Record(rec.name, times[self.signals[0]], measured, predicted, times))
        return out

    def variables(self, part: str, records: list[Record]) -> list[dict[str, np.ndarray]]:
        """Per record, on the samples of the first compared signal's time base."""
        out = []
        for rec, r in zip([x for x in self.records if part in x.masks], records):
            t_sim, sim = self._simulate(rec, (), {})
            t = r.t
            interp = lambda key: np.interp(t, t_sim, sim[key])
            rate = interp("hub_rate")
            p_A, p_B = interp("pressure_rodless"), interp("pressure_rod")
            if "pressure_rodless" in rec.signals and "pressure_rod" in rec.signals:
                p_A = np.interp(t, rec.elapsed("pressure_rodless"), rec.signals["pressure_rodless"].values)
                p_B = np.interp(t, rec.elapsed("pressure_rod"), rec.signals["pressure_rod"].values)
            h = self.params.hydraulics
            out.append({
                "position": interp("hub_angle"), "velocity": rate, "velocity_sign": np.sign(rate),
                "speed": np.abs(rate), "acceleration": np.gradient(rate, t) if t.size > 2 else rate,
                "pressure_rodless": p_A, "pressure_rod": p_B, "pressure_sum": p_A + p_B, "elapsed_time": t,
                "force": h.area_rodless * p_A - h.area_rod_side * p_B,
            })
        # every compared signal must see the variables on its own samples: only when they share the time base
        for v, r in zip(out, records):
            sizes = {r.measured[s].size for s in self.signals}
            if len(sizes) != 1:
                v.clear()
        return out

    def extended_params(self, effects: Iterable[Effect], calibration: Mapping[str, float]):
        return extended_params(self.base_params, effects)

    # ---- the open world: parameters, structure, the noise floor (refine/sources, adequacy) --------------------
    residual_model_note = ("the compared signals of an open-loop replay integrate the force error over the "
                           "session, so a regression of them on instantaneous variables names nothing; the "
                           "parameter screen's sensitivities take its place")

    def parameter_space(self) -> list:
        """The rig file's numeric parameters the manipulator model uses in this session (the rigid frame's
        masses, geometry, joints, cylinder support, hydraulics, valve and cylinder friction; the frame's
        stiffness only when the frame is flexible)."""
        from ..identify.problem import MODEL_PARAMETERS
        from .sources.parameters import rig_file_specs

        p = self.params
        keys = ["structure.hub_half_span", "structure.arm_root_x", "structure.arm_length",
                "structure.tail_beam_length", "structure.hub_mass", "structure.hub_inertia",
                "structure.material.density", "structure.section.area", "structure.ramming_mass.mass",
                "structure.ramming_mass.inertia", "structure.ramming_mass.position"]
        if p.effects.shell_load:
            keys += ["structure.shell.mass", "structure.shell.inertia", "structure.shell.position"]
        if p.effects.flexible_frame:
            keys += ["structure.material.youngs_modulus", "structure.material.shear_modulus",
                     "structure.material.poisson_ratio", "structure.shear_factor", "structure.section.inertia_in_plane",
                     "structure.section.inertia_out_of_plane", "structure.section.torsion_constant",
                     "structure.modal_damping_ratio", "joints.tilt_stiffness"]
        keys += ["joints.journal_radius", "joints.radial_clearance", "joints.axial_clearance", "joints.contact_length",
                 "joints.closing_ring_radius", "joints.annulus_inner_radius", "joints.youngs_modulus",
                 "joints.poisson_ratio", "joints.restitution", "joints.axial_stiffness", "joints.friction_coefficient",
                 "hydraulics.bore_diameter", "hydraulics.rod_diameter", "hydraulics.rod_attachment",
                 "hydraulics.support_position", "hydraulics.support_axial_offset", "hydraulics.support_stiffness",
                 "hydraulics.support_mass", "hydraulics.support_damping_ratio", "hydraulics.supply_pressure",
                 "hydraulics.tank_pressure", "hydraulics.bulk_modulus", "hydraulics.oil_density",
                 "hydraulics.dead_volume_rodless", "hydraulics.dead_volume_rod", "hydraulics.leakage_coefficient",
                 "hydraulics.barrel_mass", "hydraulics.rod_mass", "hydraulics.valve.rated_flow",
                 "hydraulics.valve.rated_pressure_drop", "hydraulics.valve.natural_frequency",
                 "hydraulics.valve.damping_ratio", "hydraulics.valve.laminar_pressure"]
        if p.effects.cylinder_friction:
            keys += [f"friction.{n}" for n in MODEL_PARAMETERS[p.friction.model]]
        return rig_file_specs(p, keys, LUFFING_TITLES, luffing_family)

    def unscreened(self) -> list[str]:
        """Numeric rig-file entries the screen leaves out, and why."""
        out = ["solver.* and motion.* (how the model is run: the session's reference, tolerances)",
               "structure.modes_per_beam, out_of_plane_modes, elements_per_beam (discretisation)",
               "joints.impact_velocity_floor, friction_v0, friction_v1, friction.dwell_velocity, "
               "hydraulics.min_pressure (regularisation of the laws), hydraulics.stroke (a limit)"]
        if not self.params.effects.flexible_frame:
            out.append("the frame's stiffness, damping and strain gauges (the rigid frame has none)")
        return out

    def blind_spot_hint(self, family: str) -> str:
        if self.drive == "pressure" and family in ("hydraulic chambers", "valve and supply"):
            return ("the recorded pressures drive the replay, so the chambers and the valve are bypassed: "
                    "use --drive valve")
        if family == "cylinder friction":
            return "the friction force is small against the drive force in these swings"
        return ""

    def structure_options(self):
        """Effect switches toggled, the other friction laws, the other contact and damping laws of the joints."""
        from ..model.friction import MODELS
        from .sources.structure import StructureOption

        p = self.params
        e = p.effects
        options = []
        toggles = ["joint_friction", "axial_contact", "cylinder_inertia", "varying_oil_mass", "support_compliance"]
        if p.friction.model == "lugre_film":
            toggles.append("film_dynamics")
        if self.drive == "valve":
            toggles.append("valve_dynamics")
        if e.flexible_frame:
            toggles.append("dynamic_stiffening")
        for name in toggles:
            now = bool(getattr(e, name))
            options.append(StructureOption(f"effects.{name}={str(not now).lower()}",
                                           f"{name.replace('_', ' ')} {'off' if now else 'on'}",
                                           ((f"effects.{name}", not now),)))
        if e.cylinder_friction:
            for law in MODELS:
                if law != p.friction.model:
                    options.append(StructureOption(f"friction.model={law}", f"cylinder friction law "
                                                   f"{p.friction.model} -> {law}", (("friction.model", law),)))
        for key, laws in (("contact_law", ("conformal", "elastic_foundation", "pereira", "lankarani_nikravesh")),
                          ("damping_law", ("flores", "lankarani_nikravesh", "hu_guo", "gonthier"))):
            now = getattr(p.joints, key)
            for law in laws:
                if law != now:
                    options.append(StructureOption(f"joints.{key}={law}", f"joint {key.replace('_', ' ')} "
                                                   f"{now} -> {law}", ((f"joints.{key}", law),)))
        notes = [] if e.flexible_frame else ["effects.flexible_frame=true: not tried (a flexible replay costs many "
                                             "rigid ones; set it in the rig file to compare)"]
        return options, notes

    def noise_floors(self, effects: tuple[Effect, ...] = ()) -> dict:
        """{part: {signal: NoiseFloor}}: each compared channel's own reading error (white noise from its
        high-frequency part, and the rounding of a quantised reading) and, in a pressure-driven replay, the replay's response to the driving pressures' noise: REPLAYS replays
        per session with white noise of the pressures' own level added, minus the replay without. Pooled over
        the sessions and used for fit and held-out data alike (one rig, one set of sensors): a single replay's
        drift is a few effective samples, too few for a floor of its own. `effects`: the model whose replay it is
        (the noise's drift depends on the model's damping: the refined model's floor is its own)."""
        key = tuple(sorted(e.key for e in effects))
        cache = self.__dict__.setdefault("_floor_cache", {})
        if key in cache:
            return cache[key]
        from ..compare.noise_floor import NoiseFloor, combined, effective_fraction, sensor_noise_std, white_noise_std

        rng = np.random.default_rng(11)
        drift: dict[str, list[np.ndarray]] = {s: [] for s in self.signals}
        own: dict[str, list[tuple[float, int]]] = {s: [] for s in self.signals}
        sources: dict[str, float] = {}
        for rec in self.records:
            compared = {s: np.zeros(rec.signals[s].t.size, dtype=bool) for s in self.signals}
            for masks in rec.masks.values():
                for s in self.signals:
                    compared[s] |= masks[s]
            for s in self.signals:
                own[s].append((sensor_noise_std(rec.signals[s].values), int(np.count_nonzero(compared[s]))))
            if self.drive != "pressure":
                continue
            p_A, p_B = rec.signals["pressure_rodless"], rec.signals["pressure_rod"]
            s_A, s_B = white_noise_std(p_A.values), white_noise_std(p_B.values)
            sources = {"pressure_rodless": s_A, "pressure_rod": s_B}
            t_sim, sim = self._simulate(rec, tuple(effects), {})
            for _ in range(REPLAYS):
                noise = (rng.normal(0.0, s_A, p_A.values.size), rng.normal(0.0, s_B, p_A.values.size))
                t_noisy, noisy = self._simulate(rec, tuple(effects), {}, noise)
                for s in self.signals:
                    t = rec.elapsed(s)[compared[s]]
                    drift[s].append(np.interp(t, t_noisy, noisy[s]) - np.interp(t, t_sim, sim[s]))
        by_signal = {}
        for s in self.signals:
            n = sum(k for _, k in own[s]) or 1
            std = math.sqrt(sum(v ** 2 * k for v, k in own[s] if math.isfinite(v)) / n)
            pieces = [NoiseFloor(std, "high-frequency", 1.0, {s: std}, n)]
            if drift[s]:
                x = np.concatenate(drift[s])
                eff = float(np.average([effective_fraction(y) for y in drift[s]], weights=[y.size for y in drift[s]]))
                pieces.append(NoiseFloor(float(np.sqrt(np.mean(x * x))), "replay", eff, dict(sources), int(x.size)))
            by_signal[s] = combined(pieces)
        floors = {part: dict(by_signal) for part in (FIT, HOLDOUT)}
        cache[key] = floors
        return floors

    def excitation(self) -> dict[str, dict[str, float]]:
        out = {}
        for rec in self.records:
            sig = rec.signals.get("hub_angle") or rec.signals[self.signals[0]]
            v = np.gradient(sig.values, sig.t) if sig.t.size > 2 else np.zeros(1)
            out[rec.name] = {"duration_s": rec.duration, "range": float(np.ptp(sig.values)),
                             "rate_max": float(np.max(np.abs(v)))}
        return out


LUFFING_TITLES = {
    "hydraulics.support_position[0]": "cylinder support A, X", "hydraulics.support_position[1]": "cylinder support A, Y",
    "hydraulics.rod_attachment[0]": "rod attachment B on beam 1, x", "hydraulics.rod_attachment[1]":
        "rod attachment B on beam 1, y", "hydraulics.support_stiffness[0]": "support stiffness K_x",
    "hydraulics.support_stiffness[1]": "support stiffness K_y", "hydraulics.support_stiffness[2]": "support stiffness K_z",
    "structure.ramming_mass.mass": "ramming mechanism mass", "structure.ramming_mass.inertia":
        "ramming mechanism inertia", "structure.ramming_mass.position[0]": "ramming mechanism centre of mass, x",
    "structure.ramming_mass.position[1]": "ramming mechanism centre of mass, y", "structure.shell.mass": "shell mass",
    "structure.shell.inertia": "shell inertia", "structure.shell.position[0]": "shell centre of mass, x",
    "structure.shell.position[1]": "shell centre of mass, y", "hydraulics.bulk_modulus": "effective bulk modulus B_e",
    "hydraulics.leakage_coefficient": "internal leakage coefficient C_il", "friction.k2": "cylinder viscous coefficient k2",
    "friction.F_c": "cylinder Coulomb friction F_c", "friction.F_s": "cylinder static friction F_s",
}


def luffing_family(key: str) -> str:
    base = key.split("[")[0]
    name = base.rsplit(".", 1)[-1]
    if base.startswith("friction."):
        return "cylinder friction"
    if base.startswith("joints."):
        return "joints (clearance, contact, friction)"
    if base.startswith("hydraulics.valve.") or name in ("supply_pressure", "tank_pressure"):
        return "valve and supply"
    if name in ("bulk_modulus", "oil_density", "dead_volume_rodless", "dead_volume_rod", "leakage_coefficient"):
        return "hydraulic chambers"
    if name in ("support_stiffness", "support_damping_ratio"):
        return "cylinder support"
    if name in ("mass", "inertia", "hub_mass", "hub_inertia", "density", "area", "barrel_mass", "rod_mass",
                "support_mass"):
        return "masses and inertias"
    if base.startswith("structure.material") or base.startswith("structure.section") or name in (
            "shear_factor", "modal_damping_ratio"):
        return "frame stiffness"
    return "geometry"
