"""Emulated fleets of rotary vane actuators, written as their fleet logger writes them.

`rotary_vane_logs(folder, seed, fault=...)` writes one unit's strokes (one tab-separated file per stroke) in
the logger's format, with every quirk of the real files: a header whose names carry units ("P_A [cnt]"), the
sample index as time, raw counts of the encoder, three pressure gauges (ports A and B, supply), three
acceleration channels and three temperatures, a valve command and a status word, and five text columns at the
end (unit, date, channel names and units, comment) filled only on the first rows, so that every later row ends
in empty cells ("...\\t0\\t\\t\\t\\t\\t"). There is no torque cell. `emulated_fleet(folder, ...)` writes several
units, healthy and faulty, with unit-to-unit spread of the physical parameters, and a manifest of the truth.

The physics, about the shaft (the vane turns its own shaft and a mounted arm through a gear stage):

    J theta'' = D (p_A - p_B) - T_f(theta', theta) - T_ripple(theta)
    T_f = (F_c sgn(theta') + k2 theta') (1 + g theta)             (g: seal wear along the stroke)
    T_ripple = A sin(2 pi theta / P + phi)                          (a damaged tooth; P the mesh period)

with the model's smooth sign (model/friction.py, integrated by identify/synthetic.py true_friction) and the
ripple of model/gear_mesh.py. Sensor faults act on the counts (a gauge's gain or zero). Internal leakage and
backlash are not emulated here: with measured chamber pressures a leak changes the flow, not the torque
balance these logs allow (the logger records no flow), and backlash needs the vane's own angle, which the
encoder on the output does not see.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROTARY_VANE = {
    "rate": 1000.0,                   # Hz: the logger's sample rate (time column: the sample index)
    "inertia": 0.8,                   # kg m^2: vane, shaft and the mounted arm
    "displacement": 2.0e-5,           # m^3/rad of each port: torque = D (p_A - p_B)
    "pressure_mean": 6.0e6,           # Pa: (p_A + p_B) / 2
    "supply": 1.6e7,                  # Pa: the supply gauge (not in the balance)
    "F_c": 30.0, "k2": 10.0,          # N m, N m s/rad: vane and shaft seals, Coulomb + viscous
    "gradient": 0.0,                  # 1/rad: seal wear along the stroke (friction x (1 + g theta))
    "ripple": 0.0,                    # N m: amplitude of the gear-mesh ripple (a damaged tooth)
    "ripple_phase": 0.7,              # rad
    "mesh_period": 2 * math.pi / 40,  # rad per tooth (a 40-tooth output gear)
    "gain_A": 1.0, "zero_A": 0.0,     # port A gauge: measured = gain p + zero (a sensor fault), Pa
    "gain_B": 1.0, "zero_B": 0.0,
    "arm_radius": 0.15,               # m: where the accelerometer sits on the arm
    "angle_counts": 2 ** 16,          # encoder counts per revolution (absolute, 16 bit)
    "pressure_full_scale": 4.0e7,     # Pa at 65535 counts (0-400 bar gauges, 16 bit)
    "acceleration_full_scale": 50.0,  # m/s^2 at +-32768 counts about 32768
    "temperature_full_scale": 150.0,  # degC at 4095 counts (12 bit)
    "angle_noise": 0.0, "pressure_noise": 5.0e3, "acceleration_noise": 0.05,
    "speeds": (0.5, 1.0, 2.0, 3.0),   # rad/s peak, each out and back: eight strokes
    "stroke_angle": 1.2,              # rad per stroke
    "start_angle": 0.3,               # rad: where the first stroke starts
    "dwell": 0.4,                     # s at rest before and after each stroke
    "oil_temperature": 42.0,          # degC at the start, rising 0.05 K per stroke
}

# unit-to-unit spread of a healthy fleet: relative standard deviations (gauge zeros: Pa)
SPREAD = {"inertia": 0.03, "F_c": 0.05, "k2": 0.05, "displacement": 0.005, "gain_A": 0.002, "gain_B": 0.002,
          "zero_A": 2.0e4, "zero_B": 2.0e4}


@dataclass(frozen=True)
class Fault:
    description: str
    magnitude: float                  # the default size
    changes: str                      # what it changes in ROTARY_VANE, as "key*" (scaled) or "key=" (set)
    names: tuple[str, ...]            # refine effect labels that name it (the first one, or a declared equivalent)


FAULTS = {
    "seal_wear": Fault("seal wear along the stroke: friction x (1 + g theta)", 0.5, "gradient=",
                       ("position_dependent_friction",)),
    "seal_defect": Fault("a seal defect: the whole friction level x N", 1.5, "F_c*,k2*",
                         ("friction.F_c", "friction.k2", "friction.F_c + friction.k2", "friction.k2 + friction.F_c",
                          "friction_level")),
    "gear_tooth": Fault("gear tooth damage: a torque ripple at the mesh period [N m]", 6.0, "ripple=",
                        ("gear_mesh_ripple",)),
    "gauge_gain": Fault("the port A gauge reads x N", 1.04, "gain_A*",
                        ("sensor_scale@pressure_rodless", "rig_terms.area_rodless", "rig_terms.area_rodless_error")),
}


def faulty(truth: dict, fault: str, magnitude: float | None = None) -> dict:
    """The truth of a unit with `fault` of `magnitude` (default: the fault's)."""
    spec = FAULTS[fault]
    size = spec.magnitude if magnitude is None else float(magnitude)
    out = dict(truth)
    for change in spec.changes.split(","):
        key, op = change[:-1], change[-1]
        out[key] = out[key] * size if op == "*" else size
    return out


def unit_truth(seed: int, spread: float = 1.0, fault: str | None = None, magnitude: float | None = None,
               **changes) -> dict:
    """A unit's parameters: ROTARY_VANE with the fleet's spread (x `spread` standard deviations drawn from
    `seed`), then the fault."""
    rng = np.random.default_rng(10_000 + seed)
    truth = dict(ROTARY_VANE, **changes)
    for key, sd in SPREAD.items():
        draw = float(rng.standard_normal()) * sd * spread
        truth[key] = truth[key] + draw if key.startswith("zero") else truth[key] * (1.0 + draw)
    return faulty(truth, fault, magnitude) if fault else truth


HEADER = ["Sample", "Angle [cnt]", "P_A [cnt]", "P_B [cnt]", "P_S [cnt]", "Acc 1 [cnt]", "Acc 2 [cnt]",
          "Acc 3 [cnt]", "T oil [cnt]", "T housing [cnt]", "T ambient [cnt]", "Valve [cnt]", "Status",
          "Unit", "Date", "F_Names", "F_Units", "Comment"]
CHANNELS = [("Angle", "cnt 2^16/rev"), ("P_A", "cnt 0-400 bar"), ("P_B", "cnt 0-400 bar"), ("P_S", "cnt 0-400 bar"),
            ("Acc 1", "cnt +-50 m/s2"), ("Acc 2", "cnt +-50 m/s2"), ("Acc 3", "cnt +-50 m/s2"),
            ("T oil", "cnt 0-150 C"), ("T housing", "cnt 0-150 C"), ("T ambient", "cnt 0-150 C"),
            ("Valve", "cnt +-10 V"), ("Status", "bits")]


def _friction_vector(truth: dict) -> np.ndarray:
    from ..model import friction as fr
    from ..params import load_params, replace_params

    params = replace_params(load_params(), {
        "friction.model": "coulomb_viscous", "friction.F_c": truth["F_c"], "friction.k2": truth["k2"],
        "extensions": {"position_dependent_friction": {"enabled": True,
                                                       "parameters": {"gradient": truth["gradient"]}}}})
    return fr.friction_vector(params)


def _counts(value: np.ndarray, full_scale: float, top: int, zero: int = 0) -> np.ndarray:
    counts = np.round(zero + value / full_scale * (top - zero if zero else top))
    if counts.min() < 0 or counts.max() > 65535:
        raise ValueError(f"rotary vane logs: a channel leaves its counter range ({counts.min():.0f}..{counts.max():.0f})")
    return counts.astype(np.int64)


def rotary_vane_logs(folder, seed: int = 0, truth: dict | None = None, unit_name: str = "HRA 07",
                     date: str = "2026-12-24") -> dict:
    """Write one unit's eight strokes into `folder` (stroke_1.txt ...) in the fleet logger's format; returns
    the truth (ROTARY_VANE, or `truth`: e.g. unit_truth(...))."""
    from ..identify.synthetic import stroke_profile, true_friction
    from ..model.gear_mesh import mesh_ripple

    truth = dict(ROTARY_VANE if truth is None else truth)
    rng = np.random.default_rng(seed)
    fp = _friction_vector(truth)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    rate = truth["rate"]
    angle = truth["start_angle"]
    period = truth["mesh_period"]
    sine = truth["ripple"] * math.cos(truth["ripple_phase"])
    cosine = truth["ripple"] * math.sin(truth["ripple_phase"])
    index = 0
    for speed in truth["speeds"]:
        for direction in (+1.0, -1.0):
            t, v, a, theta, inside = stroke_profile(angle, direction * speed, truth["stroke_angle"], truth["dwell"], rate)
            torque = (truth["inertia"] * a + true_friction(fp, t, v, a, theta)
                      + mesh_ripple(theta, period, sine, cosine))
            dp = torque / truth["displacement"]
            p_A = truth["pressure_mean"] + 0.5 * dp
            p_B = truth["pressure_mean"] - 0.5 * dp
            noise = truth["pressure_noise"]
            gauge_A = truth["gain_A"] * p_A + truth["zero_A"] + noise * rng.standard_normal(t.size)
            gauge_B = truth["gain_B"] * p_B + truth["zero_B"] + noise * rng.standard_normal(t.size)
            supply = truth["supply"] - 0.02 * np.abs(dp) + noise * rng.standard_normal(t.size)
            r = truth["arm_radius"]
            acc_noise = truth["acceleration_noise"]
            accelerations = [r * a, r * v ** 2, np.zeros_like(t)]
            temperature = truth["oil_temperature"] + 0.05 * index
            columns = [
                np.arange(t.size),
                np.round(theta / (2 * np.pi) * truth["angle_counts"]).astype(np.int64),
                _counts(gauge_A, truth["pressure_full_scale"], 65535),
                _counts(gauge_B, truth["pressure_full_scale"], 65535),
                _counts(supply, truth["pressure_full_scale"], 65535),
                *(_counts(acc + acc_noise * rng.standard_normal(t.size), truth["acceleration_full_scale"], 65535,
                          32768) for acc in accelerations),
                *(np.round(np.full(t.size, temp) / truth["temperature_full_scale"] * 4095).astype(np.int64)
                  for temp in (temperature, temperature - 6.0, 21.0)),
                _counts(np.clip(v / 4.0, -1.0, 1.0), 1.0, 65535, 32768),
                np.where(inside, 3, 1),
            ]
            index += 1
            text = [[unit_name, date, name, unit, f"stroke {index}" if k == 0 else ""] if k == 0
                    else ["", "", name, unit, ""] for k, (name, unit) in enumerate(CHANNELS)]
            numbers = np.column_stack(columns)
            lines = ["\t".join(HEADER)]
            empty = "\t" * 4                   # five empty text cells after the last number
            for k in range(t.size):
                cells = "\t".join(map(str, numbers[k]))
                lines.append(cells + "\t" + ("\t".join(text[k]) if k < len(text) else empty))
            (folder / f"stroke_{index}.txt").write_text("\n".join(lines) + "\n")
            angle = float(theta[-1])
    return truth


@dataclass
class FleetUnit:
    name: str
    folder: Path
    fault: str                 # "" for a healthy unit
    magnitude: float
    truth: dict

    def manifest(self) -> dict:
        keys = ("inertia", "F_c", "k2", "displacement", "gradient", "ripple", "gain_A", "gain_B", "zero_A", "zero_B")
        return {"name": self.name, "folder": str(self.folder), "fault": self.fault or None,
                "magnitude": self.magnitude if self.fault else None,
                "truth": {k: float(self.truth[k]) for k in keys}}


def emulated_fleet(folder, healthy: int = 4, faults: dict[str, int] | None = None, seed: int = 0,
                   spread: float = 1.0, magnitudes: dict[str, float] | None = None) -> list[FleetUnit]:
    """Write a fleet's logs: `healthy` healthy units (unit_01, ...), then `faults[name]` units with each fault,
    every unit with its own spread; folder/<unit>/stroke_*.txt and folder/fleet.yaml (the truth)."""
    from ..yamlio import dump_yaml

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    plan = [("", None)] * healthy
    for name, count in (faults or {}).items():
        if name not in FAULTS:
            raise ValueError(f"unknown fault {name!r} (known: {', '.join(FAULTS)})")
        plan += [(name, (magnitudes or {}).get(name))] * count
    units = []
    for i, (fault, magnitude) in enumerate(plan):
        name = f"unit_{i + 1:02d}"
        truth = unit_truth(seed * 1000 + i, spread, fault or None, magnitude)
        rotary_vane_logs(folder / name, seed * 1000 + i, truth, unit_name=f"HRA 07-{i + 1:02d}")
        size = FAULTS[fault].magnitude if fault and magnitude is None else (magnitude or 0.0)
        units.append(FleetUnit(name, folder / name, fault, float(size), truth))
    (folder / "fleet.yaml").write_text(dump_yaml({"units": [u.manifest() for u in units]}))
    return units
