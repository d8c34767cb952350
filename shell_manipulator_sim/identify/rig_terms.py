"""Rig terms of the friction force balance: a typed file per rig (config/identification/<rig>.yaml).

Along the motion coordinate x (the bag's piston_position; positive velocity is the direction the friction
force F_f resists; a rotary bench (`motion: rotary`) reads the same balance about its shaft: x the
actuator_angle [rad], forces torques [N*m] (a measured load_torque), m the inertia [kg*m^2], the areas
displacements per radian [m^3/rad], k_x a torsional stiffness [N*m/rad]):

    m a = (A_A + dA_A) p_A - (A_B + dA_B) p_B + sum_i gain_i F_i - m g sin(alpha) - F_f - F_0 - k_x x
    F_f,meas = (A_A + dA_A) p_A - (A_B + dA_B) p_B + sum_i gain_i F_i - m (a + g sin(alpha)) - F_0 - k_x x

A_A, A_B are signed effective areas (0: the pressure is not used), dA_A, dA_B errors of them (an effective
seal area differs from the bore's), F_i measured forces (drive_force, external_force) with gain and sign, m the
moving mass, F_0 a constant force offset and k_x a spring-like force along the stroke (cables, springs, a
deforming chamber); m, F_0, k_x and the area errors may be identified together with the friction parameters.
With one pressure level an area error and F_0 are the same force, so an area error is only identified from
sessions at different pressures. Several sessions share every term except, where `offsets` says so (or `auto`
finds they differ), the offset: each session then has its own (a sensor zeroed per recording).
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from .. import resources
from ..errors import ConfigError
from ..model.friction import FRICTION_PARAMETER_NAMES, MODELS
from ..typed_config import build, spec
from ..yamlio import load_yaml
# the linear force-balance terms (coefficient x per-sample column, subtracted from the known force)
from .names import (AREA_ROD_ERROR, AREA_RODLESS_ERROR, BALANCE_TERMS, BALANCE_UNITS, FORCE_SIGNALS,  # noqa: F401
                    MASS, MOTION_UNITS, MOTIONS, OFFSET, POSITION_SIGNALS, STIFFNESS)

MEASURED_FORCE_SIGNALS = ("drive_force", "external_force", "load_torque")
OFFSET_MODES = ("auto", "shared", "per_session")


def session_offset(name: str) -> str:
    """The name of one session's own force offset in a pooled fit."""
    return f"{OFFSET}@{name}"


@dataclass(frozen=True)
class FreeValue:
    """A force-balance term that is either known (`identify: false`) or fitted within [lower, upper]."""

    value: float = spec(doc="known value, or the starting value when identified")
    identify: bool = spec(default=False)
    lower: float = spec(default=0.0)
    upper: float = spec(default=0.0)

    def validate(self) -> None:
        if self.identify and not self.lower < self.upper:
            raise ValueError(f"upper: must be > lower ({self.lower:g}) when identify is true")


@dataclass(frozen=True)
class Conditioning:
    resample_rate: float = spec("Hz", ge=0.0, doc="uniform grid for the TD (0: the median sample rate)")
    td_velocity_speed: float = spec("m/s^2", gt=0.0, doc="r of the position TD (>= peak acceleration)")
    td_acceleration_speed: float = spec("m/s^3", gt=0.0, doc="r of the velocity TD (>= peak jerk)")
    td_filter_factor: float = spec("1", ge=1.0, le=50.0, doc="h0 / h of both TDs")
    compensate_delay: bool = spec(doc="remove the TD's linear-region delay (it is known exactly)")
    cutoff: float = spec("Hz", ge=0.0, doc="zero-phase Butterworth cutoff (0: none)")
    order: int = spec("1", ge=1, le=8)
    filter_forces: bool = spec(doc="apply the same low-pass to pressures and measured forces")
    dwell_cutoff: float = spec("Hz", ge=0.0, doc="low-pass of the slow velocity used near rest (0: off)")
    dwell_speed: float = spec("m/s", ge=0.0, doc="below about this speed the slow velocity takes over")
    velocity_deadband: float = spec("m/s", ge=0.0, doc="conditioned |v| below this is set to 0 (0: off)")
    max_gap: float = spec("s", gt=0.0, doc="longer sampling gaps are excluded from the matching points")
    gap_margin: float = spec("s", ge=0.0, doc="also excluded after each gap (filter and TD settling)")


@dataclass(frozen=True)
class LeastSquaresConditioning:
    """Signal conditioning of the inverse-dynamics least squares (`identify-friction --method ls`), the EMPS
    reference method (Janot, Gautier & Brunot 2019): a zero-phase Butterworth on the position and on every
    force signal, then central differences for velocity and acceleration (no tracking differentiator)."""

    cutoff: float = spec("Hz", ge=0.0, default=0.0, doc="Butterworth cutoff (0: conditioning.cutoff)")
    order: int = spec("1", ge=1, le=8, default=4)


@dataclass(frozen=True)
class Matching:
    skip_start: float = spec("s", ge=0.0, doc="matching starts this long after the first sample")
    skip_end: float = spec("s", ge=0.0, doc="and ends this long before the last")


@dataclass(frozen=True)
class RigTerms:
    description: str = spec()
    area_rodless: float = spec("m^2", doc="signed effective area A_A multiplying p_A (0: unused)")
    area_rod: float = spec("m^2", doc="signed effective area A_B; the term is -A_B p_B (0: unused)")
    measured_forces: Mapping[str, float] = spec("1", doc="signal -> gain (with sign) of measured forces")
    moving_mass: FreeValue
    inclination: float = spec("rad", doc="alpha: the motion axis rises by sin(alpha) per unit x")
    gravity: float = spec("m/s^2", ge=0.0)
    offset: FreeValue
    conditioning: Conditioning
    matching: Matching
    position_stiffness: FreeValue = spec("N/m", default=FreeValue(0.0),
                                         doc="k_x of an additive force -k_x x along the stroke")
    area_rodless_error: FreeValue = spec("m^2", default=FreeValue(0.0), doc="dA_A: error of the signed area A_A")
    area_rod_error: FreeValue = spec("m^2", default=FreeValue(0.0), doc="dA_B: error of the signed area A_B")
    offsets: str = spec(default="auto", doc="several sessions: one offset (shared), one per session "
                                            "(per_session), or per session where they differ (auto)")
    motion: str = spec(default="linear", doc="linear (piston_position [m], forces [N], mass [kg], areas [m^2]) or "
                                             "rotary (actuator_angle [rad], torques [N*m], inertia [kg*m^2], "
                                             "displacements [m^3/rad])")
    bounds: Mapping[str, tuple[float, float]] = spec(default={}, doc="friction parameter -> [lower, upper]")
    fixed: Mapping[str, float] = spec(default={}, doc="friction parameter -> value, not fitted")
    film_form: str = spec(default="", doc="A or B (empty: from the rig parameters)")
    zeta_reading: str = spec(default="", doc="stribeck_exponent or film_exponent (empty: rig parameters)")
    default_model: str = spec(default="lugre_film")
    least_squares: LeastSquaresConditioning = spec(default=LeastSquaresConditioning(),
                                                   doc="conditioning of --method ls")
    mesh_period: float = spec("m", ge=0.0, default=0.0,
                              doc="a gear between the actuator and its load: the travel per tooth (rad on a rotary "
                                  "bench); a damaged tooth is a torque ripple at this period (0: no gear)")

    def validate(self) -> None:
        if self.motion not in MOTIONS:
            raise ValueError(f"motion: must be one of {', '.join(MOTIONS)}")
        allowed = FORCE_SIGNALS[self.motion]
        for name in self.measured_forces:
            if name not in MEASURED_FORCE_SIGNALS:
                raise ValueError(f"measured_forces.{name}: unknown signal (use {', '.join(allowed)})")
            if name not in allowed:
                raise ValueError(f"measured_forces.{name}: not a {self.motion} bench's signal (use "
                                 f"{', '.join(allowed)}, or motion: {'rotary' if self.motion == 'linear' else 'linear'})")
        for table in ("bounds", "fixed"):
            for name in getattr(self, table):
                if name not in FRICTION_PARAMETER_NAMES:
                    raise ValueError(f"{table}.{name}: not a friction parameter "
                                     f"({', '.join(FRICTION_PARAMETER_NAMES)})")
        for name, (lower, upper) in self.bounds.items():
            if not lower < upper:
                raise ValueError(f"bounds.{name}: lower must be < upper, got [{lower:g}, {upper:g}]")
        if self.film_form not in ("", "A", "B"):
            raise ValueError("film_form: must be A, B or empty")
        if self.zeta_reading not in ("", "stribeck_exponent", "film_exponent"):
            raise ValueError("zeta_reading: must be stribeck_exponent, film_exponent or empty")
        if self.offsets not in OFFSET_MODES:
            raise ValueError(f"offsets: must be one of {', '.join(OFFSET_MODES)}")
        for name in (AREA_RODLESS_ERROR, AREA_ROD_ERROR):
            area = self.area_rodless if name == AREA_RODLESS_ERROR else self.area_rod
            if getattr(self, name).identify and area == 0.0:
                raise ValueError(f"{name}: identified, but its pressure is not used (the area is 0)")
        if self.default_model not in MODELS:
            raise ValueError(f"default_model: must be one of {', '.join(MODELS)}")
        if self.moving_mass.value < 0 or (self.moving_mass.identify and self.moving_mass.lower < 0):
            raise ValueError("moving_mass: must be >= 0")

    @property
    def position_signal(self) -> str:
        """The rig signal of the motion coordinate: piston_position (linear) or actuator_angle (rotary)."""
        return POSITION_SIGNALS[self.motion]

    @property
    def units(self) -> dict[str, str]:
        """Units along the motion coordinate (position, speed, force, mass, stiffness, area, ...)."""
        return MOTION_UNITS[self.motion]

    def balance_term(self, name: str) -> FreeValue:
        """The FreeValue of a force-balance term (a session's own offset: the offset's)."""
        return getattr(self, OFFSET if name.startswith(OFFSET + "@") else name)

    @property
    def measures_load(self) -> bool:
        """A measured force or torque enters the balance (else only pressures, inertia and friction do)."""
        return bool(self.measured_forces)

    @property
    def uses_rodless_pressure(self) -> bool:
        return self.area_rodless != 0.0

    @property
    def uses_rod_pressure(self) -> bool:
        return self.area_rod != 0.0


def balance_scope(terms: RigTerms) -> tuple[str, str]:
    """(what the force balance of these rig terms determines, what it cannot), one sentence each."""
    u = terms.units
    rotary = terms.motion == "rotary"
    force, mass, area = ("torque", "inertia", "displacement") if rotary else ("force", "moving mass", "area")
    free = [name for name, label in (("moving_mass", mass), ("offset", f"a constant {force}"),
                                     ("position_stiffness", f"a spring-like {force}"))
            if getattr(terms, name).identify]
    if terms.measures_load:
        loads = ", ".join(terms.measured_forces)
        return (f"the friction {force} and {', '.join(free) or 'no balance term'} in {u['force']}, against the "
                f"pressure {force} and the measured {loads}",
                f"a load {force} beyond the measured {loads}")
    gauge = "the pressure gauges' scale"
    return (f"the friction {force} and the {mass} (from the accelerations of {terms.position_signal}) relative to "
            f"the pressure {force} {'D' if rotary else 'A'} (p_A - p_B): in units of the {area} x {gauge}",
            f"the {area} itself (friction, {mass} and offset all scale with it), a load {force} on the actuator "
            f"(nothing measures it: it is read as friction, {mass} or offset), and the chambers' leakage (the "
            f"pressures are measured, the flow is not)")


def rig_terms_dir() -> Path:
    return resources.config_dir() / "identification"


def resolve_rig_terms_path(name_or_path: str | Path) -> Path:
    """A path, or the name of a shipped file (`emps` -> config/identification/emps.yaml)."""
    path = Path(name_or_path)
    if path.exists() or path.suffix in (".yaml", ".yml") or len(path.parts) > 1:
        return path
    return rig_terms_dir() / f"{path.name}.yaml"


def rig_terms_label(name_or_path: str | Path) -> str:
    """How a parameter file names rig terms: a shipped file by its name, any other by its absolute path."""
    path = resolve_rig_terms_path(name_or_path)
    if path.resolve().parent == rig_terms_dir().resolve():
        return path.stem
    return str(path.resolve())


def same_rig_terms(a: str | Path, b: str | Path) -> bool:
    return bool(a) and bool(b) and rig_terms_label(a) == rig_terms_label(b)


def load_rig_terms(name_or_path: str | Path) -> RigTerms:
    path = resolve_rig_terms_path(name_or_path)
    raw = load_yaml(path)
    if not isinstance(raw, dict):
        raise ConfigError(str(path), "", "must be a mapping")
    return build(RigTerms, raw, str(path))
