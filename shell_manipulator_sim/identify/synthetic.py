"""Synthetic identification records with known truth (tests, benchmark, recovery studies).

`excitation_profile` is the velocity sequence of model-reference §6: unidirectional sin^2 segments at several
speeds and frequencies, bidirectional sinusoids for the pre-sliding loops, and dwells. `synthetic_record`
integrates the friction model along it on a fine grid (the exact per-step updates of model/friction.py with
sub-steps, independent of the fit's batch simulator), adds the inertia of a moving mass, converts the force
to chamber pressures, and adds sensor noise.
"""
from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from ..io.bags import Series
from ..model import friction as fr


@dataclass(frozen=True)
class Segment:
    kind: str          # "sin2" (unidirectional), "sine" (bidirectional), "dwell"
    duration: float
    amplitude: float = 0.0
    direction: float = 1.0


def default_segments(duration: float = 20.0) -> list[Segment]:
    """A §6-style sequence scaled to `duration` seconds; net stroke stays near zero."""
    base = [
        Segment("dwell", 0.5),
        Segment("sin2", 2.0, 0.02, +1), Segment("sin2", 2.0, 0.02, -1),
        Segment("dwell", 0.5),
        Segment("sin2", 1.0, 0.05, +1), Segment("sin2", 1.0, 0.05, -1),
        Segment("sine", 2.0, 0.004),               # slow reversals: Stribeck region, pre-sliding
        Segment("dwell", 2.0),
        Segment("sin2", 1.0, 0.1, +1), Segment("sin2", 1.0, 0.1, -1),
        Segment("sin2", 2.0, 0.2, +1), Segment("sin2", 2.0, 0.2, -1),
        Segment("sine", 2.0, 0.05),
        Segment("dwell", 1.0),
    ]
    total = sum(s.duration for s in base)
    k = duration / total
    return [Segment(s.kind, s.duration * k, s.amplitude, s.direction) for s in base]


def excitation_profile(t: np.ndarray, segments: list[Segment]) -> tuple[np.ndarray, np.ndarray]:
    """Velocity and acceleration of the segment sequence at times t (starting at 0)."""
    v = np.zeros_like(t)
    a = np.zeros_like(t)
    start = 0.0
    for s in segments:
        inside = (t >= start) & (t < start + s.duration)
        tau = t[inside] - start
        w = np.pi / s.duration
        if s.kind == "sin2":
            v[inside] = s.direction * s.amplitude * np.sin(w * tau) ** 2
            a[inside] = s.direction * s.amplitude * w * np.sin(2 * w * tau)
        elif s.kind == "sine":
            v[inside] = s.amplitude * np.sin(2 * w * tau)
            a[inside] = s.amplitude * 2 * w * np.cos(2 * w * tau)
        start += s.duration
    return v, a


@numba.njit(cache=True)
def _fine_friction(v, a, x, t, p_A, p_B, dt, substeps, fp):
    """F_f at each sample: exact frozen-input updates on substeps of dt / substeps (inputs interpolated)."""
    n = v.size
    out = np.empty(n)
    z = 0.0
    h = 0.0
    F_v = 0.0
    for k in range(n):
        out[k] = fr.friction_rhs(v[k], a[k], x[k], t[k], p_A[k], p_B[k], z, h, F_v, fp)[3]
        if k == n - 1:
            break
        for j in range(substeps):
            c = (j + 0.5) / substeps
            vv = v[k] + c * (v[k + 1] - v[k])
            aa = a[k] + c * (a[k + 1] - a[k])
            z, h, F_v = fr.friction_step_exact(vv, aa, z, h, F_v, dt / substeps, fp)
    return out


def true_friction(fp: np.ndarray, t: np.ndarray, v: np.ndarray, a: np.ndarray, x: np.ndarray | None = None,
                  p_A: np.ndarray | None = None, p_B: np.ndarray | None = None, substeps: int = 20) -> np.ndarray:
    zeros = np.zeros_like(t)
    x = zeros if x is None else x
    return _fine_friction(v, a, x, t, zeros if p_A is None else p_A, zeros if p_B is None else p_B,
                          float(t[1] - t[0]), substeps, fp)


@dataclass
class SyntheticRecord:
    signals: dict[str, Series]       # rig signals as a bag would hold them
    t: np.ndarray
    velocity: np.ndarray             # truth
    acceleration: np.ndarray
    friction: np.ndarray             # truth F_f
    mass: float
    offset: float


def synthetic_record(fp: np.ndarray, duration: float = 20.0, rate: float = 1000.0, mass: float = 30.0,
                     offset: float = 0.0, area_rodless: float = 1.963e-3, area_rod: float = 1.348e-3,
                     position_noise: float = 1e-6, pressure_noise: float = 2e3, seed: int = 0,
                     segments: list[Segment] | None = None, rod_pressure: float = 1.0e6) -> SyntheticRecord:
    """A cylinder moving `mass` along `segments`; pressures carry friction + inertia + offset.

    Noise: white, `position_noise` [m] on the displacement, `pressure_noise` [Pa] on each pressure.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(int(round(duration * rate))) / rate
    v, a = excitation_profile(t, segments or default_segments(duration))
    x = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1])) / rate])
    p_B = np.full_like(t, rod_pressure)
    # the friction depends on pressure only through the pressure factor / extension: iterate once
    F = true_friction(fp, t, v, a, x, np.full_like(t, 2 * rod_pressure), p_B)
    p_A = (F + mass * a + offset + area_rod * p_B) / area_rodless
    F = true_friction(fp, t, v, a, x, p_A, p_B)
    p_A = (F + mass * a + offset + area_rod * p_B) / area_rodless
    signals = {
        "piston_position": Series(t, x + position_noise * rng.standard_normal(t.size), "m"),
        "pressure_rodless": Series(t, p_A + pressure_noise * rng.standard_normal(t.size), "Pa"),
        "pressure_rod": Series(t, p_B + pressure_noise * rng.standard_normal(t.size), "Pa"),
    }
    return SyntheticRecord(signals, t, v, a, F, mass, offset)


def write_record_bag(path, record: SyntheticRecord) -> None:
    """The record's rig signals as a rosbag2 (the topics of msg_configs)."""
    from ..io.bags import SignalBagWriter
    from ..topics import load_topics

    catalog = load_topics()
    with SignalBagWriter(path, catalog) as bag:
        by_topic: dict[str, dict[str, Series]] = {}
        for key, series in record.signals.items():
            topic, _ = catalog.signal("rig", key)
            by_topic.setdefault(topic.key, {})[key] = series
        for topic_key, group in by_topic.items():
            stamps = next(iter(group.values())).t
            bag.write_topic("rig", topic_key, stamps, {k: s.values for k, s in group.items()})


# ---- a rotary actuator bench in its logger's format ----------------------------------------------------------
ROTARY_BENCH = {
    "rate": 1000.0,                   # Hz, the logger's sample rate (time column: the sample index)
    "inertia": 0.5,                   # kg m^2: shaft, vane and load arm
    "displacement": 1.5e-5,           # m^3/rad of each port: torque = D (p_A - p_B)
    "supply_mean": 6.0e6,             # Pa: (p_A + p_B) / 2
    "load_stiffness": 40.0,           # N m/rad: the load arm's spring, through the torque cell
    "load_preload": 10.0,             # N m
    "F_c": 25.0, "k2": 8.0,           # N m, N m s/rad: Coulomb + viscous friction of the seals
    "gradient": 0.4,                  # 1/rad: friction x (1 + gradient angle), seal wear (the undeclared effect)
    "angle_counts": 2 ** 16,          # encoder counts per revolution
    "pressure_full_scale": 4.0e7,     # Pa at 65535 counts (0-400 bar transducers, 16 bit)
    "torque_full_scale": 500.0,       # N m at +-32768 counts from the zero 32768
    "angle_noise": 0.0, "pressure_noise": 5.0e3, "torque_noise": 0.2,
    "speeds": (0.5, 1.0, 2.0, 3.0),   # rad/s peak, each out and back: eight strokes
    "stroke_angle": 1.2,              # rad per stroke
    "dwell": 0.4,                     # s at rest before and after each stroke
}


def stroke_profile(start: float, speed: float, stroke: float, dwell: float, rate: float):
    """One stroke of a bench: rest `dwell` s, a sin^2 velocity of peak `speed` (signed) over `stroke`, rest
    again; sampled at `rate`. Returns (t, v, a, position, moving) on the stroke's own time from 0 (`moving`:
    the samples of the stroke between the rests)."""
    move = stroke / (0.5 * abs(speed))          # sin^2 velocity: mean = peak / 2
    t = np.arange(int(round((2 * dwell + move) * rate))) / rate
    tau = np.clip(t - dwell, 0.0, move)
    inside = (t >= dwell) & (t <= dwell + move)
    w = np.pi / move
    v = np.where(inside, speed * np.sin(w * tau) ** 2, 0.0)
    a = np.where(inside, speed * w * np.sin(2 * w * tau), 0.0)
    position = start + speed * (0.5 * tau - np.sin(2 * w * tau) / (4 * w))
    return t, v, a, position, inside


def rotary_bench_logs(folder, seed: int = 0, **changes) -> dict:
    """Write one tab-separated log per stroke of a rotary hydraulic actuator bench into `folder`, in the
    bench logger's format: a header line, the sample index as time, raw counts of the encoder, both pressure
    transducers and the torque cell, and two text columns (unit name, channel label). Returns the truth
    (ROTARY_BENCH with `changes`). The physics, about the shaft:

        J theta'' = D (p_A - p_B) - T_cell - T_f(theta'),   T_cell = k_load theta + T_preload

    with T_f Coulomb + viscous, multiplied by 1 + gradient theta (the model's position_dependent_friction: the
    seal worn along part of the stroke), integrated by model/friction.py's equations (true_friction)."""
    from pathlib import Path

    from ..params import load_params, replace_params

    truth = dict(ROTARY_BENCH, **changes)
    rng = np.random.default_rng(seed)
    params = replace_params(load_params(), {
        "friction.model": "coulomb_viscous", "friction.F_c": truth["F_c"], "friction.k2": truth["k2"],
        "extensions": {"position_dependent_friction": {"enabled": True,
                                                       "parameters": {"gradient": truth["gradient"]}}}})
    fp = fr.friction_vector(params)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    rate = truth["rate"]
    angle = 0.3                        # rad: where the first stroke starts (an absolute encoder)
    index = 0
    for speed in truth["speeds"]:
        for direction in (+1.0, -1.0):
            t, v, a, theta, _ = stroke_profile(angle, direction * speed, truth["stroke_angle"], truth["dwell"], rate)
            friction = true_friction(fp, t, v, a, theta)
            torque_cell = truth["load_stiffness"] * theta + truth["load_preload"]
            dp = (truth["inertia"] * a + torque_cell + friction) / truth["displacement"]
            p_A = truth["supply_mean"] + 0.5 * dp + truth["pressure_noise"] * rng.standard_normal(t.size)
            p_B = truth["supply_mean"] - 0.5 * dp + truth["pressure_noise"] * rng.standard_normal(t.size)
            cell = torque_cell + truth["torque_noise"] * rng.standard_normal(t.size)
            counts = {
                "Angle_cnt": np.round(theta / (2 * np.pi) * truth["angle_counts"]),
                "PA_cnt": np.round(p_A / truth["pressure_full_scale"] * 65535),
                "PB_cnt": np.round(p_B / truth["pressure_full_scale"] * 65535),
                "Torque_cnt": np.round(32768 + cell / truth["torque_full_scale"] * 32768),
            }
            for name in ("PA_cnt", "PB_cnt", "Torque_cnt"):
                if counts[name].min() < 0 or counts[name].max() > 65535:
                    raise ValueError(f"rotary bench: {name} leaves the 16-bit range (stroke {index + 1})")
            index += 1
            lines = ["Sample\tUnit\tAngle_cnt\tPA_cnt\tPB_cnt\tTorque_cnt\tF_Names"]
            for k in range(t.size):
                lines.append(f"{k}\tHRA 07\t{int(counts['Angle_cnt'][k])}\t{int(counts['PA_cnt'][k])}\t"
                             f"{int(counts['PB_cnt'][k])}\t{int(counts['Torque_cnt'][k])}\tVar_Accel1")
            (folder / f"stroke_{index}.txt").write_text("\n".join(lines) + "\n")
            angle = float(theta[-1])
    return truth
