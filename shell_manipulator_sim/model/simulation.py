"""Running the manipulator model: batch (`simulate`), stepwise (`Simulator.advance`) and to a bag.

    result = simulate(load_params())                            # valve-driven luffing, params.motion
    result.signals["hub_angle"], result.contact_state["left"], result.stats["real_time_factor"]

    sim = Simulator(params, PressureInput(t, p_A, p_B))         # pressure-driven (the seed's set-up)
    chunk = sim.advance(0.5)                                    # only the samples since the last call

Signals are keyed by the msg_configs sim signal keys. The structural body is the flexible frame
(model/flexible_frame.py) with `effects.flexible_frame: true`, else the rigid frame (model/frame.py), whose
beam strains and elastic tip deflection/velocity are 0. Contact forces are the forces on the hub bearings
(contact_*_x/y radial, contact_*_z axial), eccentricities journal minus bearing centre. `derived` holds what
is computed from the output states: the global position and velocity of the tip of beam 4 (tip_x, tip_y,
tip_vx, tip_vy [m, m/s]; the seed's "tip displacement") and the left hub's angle (hub_angle_left; the
hub_angle signal is the encoder on hub 2).

`stats` (cumulative over the run): steps, rejected_steps, event_rejected_steps, rhs_evaluations,
wall_time_s (integration only), sim_time_s, real_time_factor, min_step_s, max_step_s; contact statistics
recorded at every accepted step: max_radial_force_N / max_axial_force_N {left, right} after the settle time
(the cylinder moves; the seed's §6.1 figures), *_whole_run_N including the settling impacts,
max_penetration_m, contact_fraction_after_actuation, permanent_contact_time_s (start of the contact episode
that lasts to the end, None if the joint is not in contact at the end), impacts (contact onsets); frame
("rigid" | "flexible") and elastic_modes.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ConfigError, DataError
from ..io.bags import Series
from . import build as bd
from . import system as sy
from .records import OUT, OUTPUTS

# sim signal key -> output name (records.OUTPUTS); the aux column follows from the layout
SIGNAL_OUTPUTS: dict[str, str] = {
    "hub_angle": "theta", "hub_rate": "theta_rate",
    "piston_position": "x_p", "piston_velocity": "v_p",
    "pressure_rodless": "p_A", "pressure_rod": "p_B",
    "strain_beam1": "strain_beam1", "strain_beam2": "strain_beam2",
    "contact_left_x": "F_left_x", "contact_left_y": "F_left_y", "contact_left_z": "F_left_z",
    "contact_left_torque": "torque_left",
    "contact_right_x": "F_right_x", "contact_right_y": "F_right_y", "contact_right_z": "F_right_z",
    "contact_right_torque": "torque_right",
    "eccentricity_left_x": "e_left_x", "eccentricity_left_y": "e_left_y", "eccentricity_left_z": "e_left_z",
    "eccentricity_right_x": "e_right_x", "eccentricity_right_y": "e_right_y", "eccentricity_right_z": "e_right_z",
    "tip_deflection": "tip_deflection", "tip_velocity": "tip_velocity",
    "cylinder_force": "F_C", "cylinder_friction": "F_f",
}
SIGNAL_COLUMNS: dict[str, int] = {key: OUTPUTS.index(name) for key, name in SIGNAL_OUTPUTS.items()}
SIDES = ("left", "right")


class PressureInput:
    """Measured chamber pressures p_A(t), p_B(t) [Pa, absolute], linearly interpolated (held at the ends)."""

    def __init__(self, t, p_A, p_B):
        self.t = np.zeros(0)
        self.p_A = np.zeros(0)
        self.p_B = np.zeros(0)
        self.extend(t, p_A, p_B)

    @classmethod
    def from_series(cls, p_A: Series, p_B: Series) -> "PressureInput":
        """On the time base of p_A (p_B interpolated onto it)."""
        t = np.asarray(p_A.t, float)
        if len(p_B.t) < 1:
            raise DataError(f"{p_B.topic or 'p_B'}: no samples")
        return cls(t, np.asarray(p_A.values, float), np.interp(t, np.asarray(p_B.t, float), np.asarray(p_B.values, float)))

    def extend(self, t, p_A, p_B) -> None:
        """Append samples (live use); time must keep increasing."""
        t = np.atleast_1d(np.asarray(t, float))
        p_A = np.atleast_1d(np.asarray(p_A, float))
        p_B = np.atleast_1d(np.asarray(p_B, float))
        if not (t.shape == p_A.shape == p_B.shape):
            raise DataError(f"pressure input: t, p_A, p_B have {t.size}, {p_A.size}, {p_B.size} samples")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(p_A)) and np.all(np.isfinite(p_B))):
            bad = int(np.argmax(~(np.isfinite(t) & np.isfinite(p_A) & np.isfinite(p_B))))
            raise DataError(f"pressure input: non-finite sample at t = {t[bad]:g} s")
        joined = np.concatenate([self.t, t])
        if joined.size > 1 and np.any(np.diff(joined) <= 0.0):
            i = int(np.argmax(np.diff(joined) <= 0.0))
            raise DataError(f"pressure input: time not increasing at t = {joined[i + 1]:g} s")
        self.t = joined
        self.p_A = np.concatenate([self.p_A, p_A])
        self.p_B = np.concatenate([self.p_B, p_B])

    def at(self, t: float) -> tuple[float, float]:
        if self.t.size == 0:
            raise DataError("pressure input: no samples")
        return float(np.interp(t, self.t, self.p_A)), float(np.interp(t, self.t, self.p_B))

    def __len__(self) -> int:
        return int(self.t.size)


@dataclass
class SimulationResult:
    t: np.ndarray
    signals: dict[str, np.ndarray]
    contact_state: dict[str, np.ndarray]
    stats: dict
    aux: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, OUTPUTS.size)))
    states: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, 0)))
    state_names: list[str] = field(default_factory=list)
    derived: dict[str, np.ndarray] = field(default_factory=dict)

    def series(self, key: str) -> Series:
        from ..topics import load_topics

        topic, spec = load_topics().signal("sim", key)
        return Series(self.t, self.signals[key], spec.unit, topic.name)

    def column(self, name: str) -> np.ndarray:
        """Any aux output by name (records.OUTPUTS.names), e.g. 'gap_left', 'F_n_right', 'theta_ref'."""
        return self.aux[:, OUTPUTS.index(name)]

    def state(self, name: str) -> np.ndarray:
        return self.states[:, self.state_names.index(name)]


def contact_states(aux: np.ndarray) -> dict[str, np.ndarray]:
    """0 free flight, 1 line contact (radial), 2 annular-plane contact (axial), 3 both."""
    out = {}
    for k, side in enumerate(SIDES):
        radial = aux[:, OUT.gap + k] > 0.0
        axial = aux[:, OUT.gap + 2 + k] > 0.0
        out[side] = (radial.astype(np.int8) + 2 * axial.astype(np.int8)).astype(np.int8)
    return out


class Simulator:
    """The model as a stepping object: `advance(to_t)` returns the output samples since the last call."""

    def __init__(self, params, pressure_input: PressureInput | None = None, output_rate: float | None = None,
                 initial_pressures: tuple[float, float] | None = None, tableau=None, perturbation=None):
        self.params = params
        self.perturbation = perturbation      # model.perturbation.Perturbation: an ensemble member (None: nominal)
        if params.solver.reproducible:
            from ..numerics import reproducibility_problems

            problems = reproducibility_problems()
            if problems:
                raise ConfigError("parameters", "solver.reproducible", "; ".join(problems))
        self.pressure_input = pressure_input
        pressure_driven = pressure_input is not None or params.motion.drive_mode == "pressure"
        if pressure_driven and (pressure_input is None or len(pressure_input) == 0):
            raise ConfigError("parameters", "motion.drive_mode",
                              "pressure-driven simulation needs measured pressures (a PressureInput)")
        if pressure_driven and initial_pressures is None:
            initial_pressures = pressure_input.at(0.0)
        self.output_rate = float(output_rate or params.solver.output_rate)
        if not self.output_rate > 0:
            raise ConfigError("parameters", "solver.output_rate", f"must be > 0, got {self.output_rate}")
        self.model = bd.build_model(params, initial_pressures, pressure_driven)
        self._initial_pressures = initial_pressures
        self._tableau = tableau or solver_tableau(params.solver.method, self.model.info["frame"] == "flexible")
        self.reset()

    def reset(self) -> None:
        from ..solver import rkf45

        s = self.model.params.solver
        flexible = self.model.info["frame"] == "flexible"
        max_step = s.step_limit(flexible)
        if flexible and not max_step > s.min_step:      # (the rigid pair is checked when the parameters load)
            raise ConfigError("parameters", "solver.flexible_max_step", f"must be > solver.min_step, got {max_step}")
        y0, first_step = self.model.y0, min(s.initial_step, max_step)
        if self.perturbation is not None:
            y0, first_step = self.perturbation.apply(y0, self.model.atol, s.rtol, first_step)
            first_step = min(max(first_step, 2.0 * s.min_step), max_step)
        self.integrator = rkf45.Integrator(
            self.model.P, y0, self.model.atol, s.rtol, max_step=max_step, min_step=s.min_step,
            initial_step=first_step, output_rate=self.output_rate, state_names=self.model.names,
            workspace=sy.make_workspace(self.model.n_q), blocks=self.model.blocks, penetration_limit=s.penetration_limit,
            impact_velocity_floor=self.model.params.joints.impact_velocity_floor, tableau=self._tableau)
        self._wall = 0.0
        _load_compiled(self.integrator)

    @property
    def t(self) -> float:
        return self.integrator.t

    def advance(self, to_t: float, soft: bool = False) -> SimulationResult:
        """The output samples from the last call up to `to_t`. `soft` (live use): stop short of `to_t` rather
        than shorten the last step, so that any sequence of soft advances followed by one to the end gives the
        samples of a single advance to the end (rkf45.Integrator.advance)."""
        if self.pressure_input is not None:
            self.integrator.set_inputs(self.pressure_input.t, self.pressure_input.p_A, self.pressure_input.p_B)
        start = time.perf_counter()
        t, y, aux = self.integrator.advance(float(to_t), soft=soft)
        self._wall += time.perf_counter() - start
        return self._result(t, y, aux)

    def _result(self, t, y, aux) -> SimulationResult:
        signals = {key: aux[:, col].copy() for key, col in SIGNAL_COLUMNS.items()}
        return SimulationResult(t, signals, contact_states(aux), self.stats(), aux, y, list(self.model.names),
                                self._derived(y))

    def _derived(self, y: np.ndarray) -> dict[str, np.ndarray]:
        from . import frame as fr

        m = self.model
        states = np.ascontiguousarray(y, dtype=float)
        W, S = sy.make_workspace(m.n_q)
        tip = np.zeros((states.shape[0], 6))
        left = np.zeros(states.shape[0])
        if states.shape[0]:
            sy.point_history(states, m.n_q, m.bv, fr.POINT_TIP, W, S, tip)
            sy.hub_angle_history(states, m.n_q, m.bv, 0, W, left)
        return {"tip_x": tip[:, 0], "tip_y": tip[:, 1], "tip_vx": tip[:, 3], "tip_vy": tip[:, 4],
                "hub_angle_left": left}

    def stats(self) -> dict:
        from ..solver import problems as pb

        st = self.integrator.stats
        sim_time = self.t
        out = {
            "steps": int(st[pb.ST.steps]), "rejected_steps": int(st[pb.ST.rejected]),
            "event_rejected_steps": int(st[pb.ST.event_rejects]), "rhs_evaluations": int(st[pb.ST.evaluations]),
            "wall_time_s": self._wall, "sim_time_s": sim_time,
            "real_time_factor": sim_time / self._wall if self._wall > 0 else math.inf,
            "min_step_s": float(st[pb.ST.h_min]) if st[pb.ST.steps] else math.nan,
            "max_step_s": float(st[pb.ST.h_max]),
        }
        settle = self.model.params.motion.settle_time
        after = st[pb.ST.time_after_settle]
        out["max_radial_force_N"] = {s: float(st[pb.ST.f_max_actuated + k]) for k, s in enumerate(SIDES)}
        out["max_axial_force_N"] = {s: float(st[pb.ST.f_max_actuated + 2 + k]) for k, s in enumerate(SIDES)}
        out["max_radial_force_whole_run_N"] = {s: float(st[pb.ST.f_max + k]) for k, s in enumerate(SIDES)}
        out["max_axial_force_whole_run_N"] = {s: float(st[pb.ST.f_max + 2 + k]) for k, s in enumerate(SIDES)}
        out["max_penetration_m"] = {s: float(st[pb.ST.d_max + k]) for k, s in enumerate(SIDES)}
        out["max_axial_penetration_m"] = {s: float(st[pb.ST.d_max + 2 + k]) for k, s in enumerate(SIDES)}
        out["contact_fraction_after_actuation"] = {
            s: float(st[pb.ST.contact_time + k] / after) if after > 0 else math.nan for k, s in enumerate(SIDES)}
        out["left_contact_fraction_after_actuation"] = out["contact_fraction_after_actuation"]["left"]
        onset = st[pb.ST.onset + 1]
        out["right_permanent_contact_time_s"] = float(onset) if np.isfinite(onset) else None
        out["permanent_contact_time_s"] = {
            s: (float(st[pb.ST.onset + k]) if np.isfinite(st[pb.ST.onset + k]) else None) for k, s in enumerate(SIDES)}
        out["impacts"] = {s: int(st[pb.ST.impacts + k]) for k, s in enumerate(SIDES)}
        out["settle_time_s"] = settle
        out["frame"] = self.model.info.get("frame", "rigid")
        out["elastic_modes"] = self.model.n_body - (4 if out["frame"] == "flexible" else 6)
        return out


def solver_tableau(method: str, flexible: bool):
    """The tableau of solver.method. "auto": Fehlberg 4(5) for the rigid frame; for the flexible one with local
    extrapolation (the 5th-order solution propagated, the step still controlled by the 4th-order error
    estimate): at c = 0.025 mm the loaded luffing
    takes 14,265 steps instead of 20,881 (the hubs' axial-stop rattling bounded the 4th-order run's steps through
    the frame's axial rate Z'), at 0.5 mm 21,082 instead of 23,682; radial peaks within 0.4 % of the 4th-order
    run and closer to a 100x tighter tolerance run."""
    from ..solver import rkf45

    if method == "auto":
        method = "rkf45_extrapolated" if flexible else "rkf45"
    return rkf45.FEHLBERG45_EXTRAPOLATED if method == "rkf45_extrapolated" else rkf45.FEHLBERG45


_COMPILED: set = set()


def _load_compiled(integrator) -> None:
    """Compile (or load from numba's cache) the step loop once per process, on throw-away copies, so that the
    wall time of the first `advance` measures the simulation only."""
    import copy

    key = (integrator.tableau.name, integrator.y.size)
    if key in _COMPILED:
        return
    probe = copy.deepcopy(integrator)
    probe.advance(probe.t)
    _COMPILED.add(key)


def simulate(params, duration: float | None = None, pressure_input: PressureInput | None = None,
             output_rate: float | None = None, perturbation=None) -> SimulationResult:
    """Run the model from t = 0 to `duration` (default params.motion.duration); `perturbation`: an ensemble
    member (studies/ensemble.py), None the nominal run."""
    duration = float(params.motion.duration if duration is None else duration)
    if not duration > 0:
        raise ConfigError("parameters", "duration", f"must be > 0, got {duration}")
    sim = Simulator(params, pressure_input, output_rate, perturbation=perturbation)
    result = sim.advance(duration)
    if result.t.size:
        result.stats["final_angle_deg"] = math.degrees(float(result.signals["hub_angle"][-1]))
    return result


def summary(result: SimulationResult) -> dict:
    """The fields of `shell-manipulator simulate --json`."""
    st = result.stats
    keys = ("sim_time_s", "wall_time_s", "real_time_factor", "steps", "rejected_steps", "rhs_evaluations",
            "min_step_s", "max_step_s", "max_radial_force_N", "max_axial_force_N", "max_penetration_m",
            "left_contact_fraction_after_actuation", "right_permanent_contact_time_s",
            "max_radial_force_whole_run_N", "contact_fraction_after_actuation", "impacts", "frame", "elastic_modes")
    out = {k: st[k] for k in keys if k in st}
    angle = result.signals["hub_angle"]
    out["final_angle_deg"] = math.degrees(float(angle[-1])) if angle.size else None
    return out


def write_simulation_bag(path: str | Path, result: SimulationResult, clock: bool = False,
                         storage: str = "mcap", custom_data: dict[str, str] | None = None) -> dict[str, int]:
    """All sim topics with signals (one message per output sample); returns messages per topic.
    `custom_data`: keys of the bag metadata (e.g. measure.replay.TIME_BASE_KEY)."""
    from ..io.bags import SignalBagWriter
    from ..topics import load_topics

    catalog = load_topics()
    with SignalBagWriter(path, catalog, storage=storage) as bag:
        for key, value in (custom_data or {}).items():
            bag.set_custom_data(key, value)
        for topic in catalog.topics("sim"):
            keys = [k for k in topic.signals if k in result.signals]
            if keys:
                bag.write_topic("sim", topic.key, result.t, {k: result.signals[k] for k in keys})
        if clock:
            bag.write_clock(result.t)
        counts = dict(bag.counts)
    return counts
