"""Rig parameters (model-reference.md §7) as typed frozen dataclasses, loaded once from config/rig.yaml.

Everything is SI. Coordinates: global X horizontal, Y up, Z along the hub axis; frame-local x along the arm
from the hub axis, y in-plane normal, z axial. Effects are switched in `effects` (one switch per physical
effect); `extensions` holds the model extensions added by `refine` (name -> switch + parameters).
"""
from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from . import resources
from .errors import ConfigError
from .typed_config import apply_override, build, flatten, spec, to_plain
from .yamlio import dump_yaml, load_yaml, parse_yaml

Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Environment:
    gravity: float = spec("m/s^2", ge=0.0, doc="gravitational acceleration (acts along -Y)")


@dataclass(frozen=True)
class Material:
    youngs_modulus: float = spec("Pa", gt=0.0)
    shear_modulus: float = spec("Pa", gt=0.0)
    density: float = spec("kg/m^3", gt=0.0)
    poisson_ratio: float = spec("1", ge=0.0, lt=0.5)


@dataclass(frozen=True)
class BeamSection:
    area: float = spec("m^2", gt=0.0)
    inertia_in_plane: float = spec("m^4", gt=0.0, doc="I_z: bending in the luffing plane")
    inertia_out_of_plane: float = spec("m^4", gt=0.0, doc="I_y: bending out of the luffing plane")
    height: float = spec("m", gt=0.0, doc="section height in the luffing plane")
    width: float = spec("m", gt=0.0)
    torsion_constant: float = spec("m^4", gt=0.0, doc="St-Venant torsion constant J_t (Bredt for the tube)")


@dataclass(frozen=True)
class LumpedMass:
    mass: float = spec("kg", ge=0.0)
    inertia: float = spec("kg*m^2", ge=0.0, doc="about its own axis parallel to Z")
    position: Vec2 = spec("m", doc="frame-local (x, y) of the centre of mass")


@dataclass(frozen=True)
class StrainGauge:
    position_fraction: float = spec("1", ge=0.0, le=1.0, doc="gauge at this fraction of the beam length")
    distance: float = spec("m", gt=0.0, doc="distance of the gauge from the neutral axis (lower face)")


@dataclass(frozen=True)
class Structure:
    material: Material
    shear_factor: float = spec("1", gt=0.0, le=1.0, doc="Timoshenko shear correction factor kappa")
    section: BeamSection
    hub_half_span: float = spec("m", gt=0.0, doc="hub mid-planes at z = +/- b; beam 3 spans 2 b")
    arm_root_x: float = spec("m", ge=0.0, doc="beams 1, 2 start at the hub rim, x = arm_root_x")
    arm_length: float = spec("m", gt=0.0, doc="beams 1, 2 (cantilevers from the hubs)")
    tail_beam_length: float = spec("m", gt=0.0, doc="beam 4: from the middle of beam 3 toward the axis")
    hub_mass: float = spec("kg", gt=0.0, doc="each hub")
    hub_inertia: float = spec("kg*m^2", gt=0.0, doc="each hub, about Z")
    ramming_mass: LumpedMass
    shell: LumpedMass
    modal_damping_ratio: float = spec("1", ge=0.0, lt=1.0)
    modes_per_beam: int = spec("1", ge=1, le=4, doc="in-plane bending modes kept per beam")
    out_of_plane_modes: int = spec("1", ge=0, le=4, doc="out-of-plane modes of beam 3 (different hub loads)")
    elements_per_beam: int = spec("1", ge=4, le=200, doc="shear-deformable FE elements per beam for the modes")
    strain_gauge: StrainGauge

    @property
    def cross_beam_x(self) -> float:
        """Beam 3 sits at the rear ends of beams 1 and 2."""
        return self.arm_root_x + self.arm_length

    @property
    def cross_beam_length(self) -> float:
        return 2.0 * self.hub_half_span

    def validate(self) -> None:
        if self.tail_beam_length >= self.cross_beam_x:
            raise ValueError("tail_beam_length: must be shorter than arm_root_x + arm_length "
                             "(beam 4 points from beam 3 toward the axis)")


@dataclass(frozen=True)
class Joints:
    """The two revolute clearance joints H1 (left, cylinder side, z = +b) and H2 (right, z = -b)."""

    journal_radius: float = spec("m", gt=0.0, doc="R_J; the bearing radius is R_J + radial_clearance")
    radial_clearance: float = spec("m", ge=0.0, doc="c = R_B - R_J")
    axial_clearance: float = spec("m", ge=0.0, doc="c_a")
    contact_length: float = spec("m", gt=0.0, doc="L, the axial length of the radial line contact")
    closing_ring_radius: float = spec("m", gt=0.0, doc="r_0b, outer radius of the axial contact annulus")
    annulus_inner_radius: float = spec("m", gt=0.0, doc="r_i of the axial contact annulus")
    youngs_modulus: float = spec("Pa", gt=0.0, doc="journal and bearing")
    poisson_ratio: float = spec("1", ge=0.0, lt=0.5)
    restitution: float = spec("1", gt=0.0, le=1.0, doc="coefficient of restitution c_e")
    contact_law: Literal["conformal", "elastic_foundation", "pereira", "lankarani_nikravesh"] = spec()
    damping_law: Literal["flores", "lankarani_nikravesh", "hu_guo", "gonthier"] = spec()
    impact_velocity_floor: float = spec("m/s", gt=0.0, doc="floor on the latched initial impact velocity")
    axial_stiffness: float = spec("N/m", gt=0.0, doc="K_a of the linear annulus law")
    axial_damping_law: Literal["flores", "lankarani_nikravesh", "hu_guo", "gonthier"] = spec()
    friction_coefficient: float = spec("1", ge=0.0, doc="mu of the modified Coulomb law")
    friction_v0: float = spec("m/s", ge=0.0, doc="below v0 the dynamic correction factor is 0")
    friction_v1: float = spec("m/s", gt=0.0, doc="above v1 the dynamic correction factor is 1")
    tilt_model: Literal["free", "compliant", "locked"] = spec(
        doc="flexible frame: how a bearing holds its hub's tilt about X, Y (free: no moment, the seed's planar hubs; "
            "compliant: tilt_stiffness; locked: the hub keeps the journal's axis)")
    tilt_stiffness: float = spec("N*m/rad", ge=0.0, doc="compliant: tilting stiffness of each bearing")
    tilt_free_play: bool = spec(
        doc="compliant: no moment while the tilt is within 2 c / L (the journal tilting freely in its bore)")

    @property
    def bearing_radius(self) -> float:
        return self.journal_radius + self.radial_clearance

    @property
    def effective_modulus(self) -> float:
        """E* with 1/E* = (1-nu^2)/E_j + (1-nu^2)/E_b (same material)."""
        return self.youngs_modulus / (2.0 * (1.0 - self.poisson_ratio ** 2))

    def validate(self) -> None:
        if self.friction_v1 <= self.friction_v0:
            raise ValueError(f"friction_v1: must be > friction_v0 ({self.friction_v0:g}), got {self.friction_v1:g}")
        if self.closing_ring_radius <= self.annulus_inner_radius:
            raise ValueError("closing_ring_radius: must be > annulus_inner_radius")


@dataclass(frozen=True)
class Valve:
    rated_flow: float = spec("m^3/s", gt=0.0, doc="Q_N at the rated total pressure drop")
    rated_pressure_drop: float = spec("Pa", gt=0.0, doc="total over both metering edges")
    natural_frequency: float = spec("rad/s", gt=0.0, doc="spool dynamics omega_v")
    damping_ratio: float = spec("1", gt=0.0)
    laminar_pressure: float = spec("Pa", gt=0.0, doc="below this drop the orifice law is regularised (laminar)")
    dead_band: float = spec("1", ge=0.0, lt=1.0, doc="normalised spool dead band (0: critical centre)")

    @property
    def flow_gain(self) -> float:
        """K_q = Q_N / sqrt(dp_N / 2), m^3/(s sqrt(Pa))."""
        return self.rated_flow / math.sqrt(self.rated_pressure_drop / 2.0)


@dataclass(frozen=True)
class Hydraulics:
    bore_diameter: float = spec("m", gt=0.0)
    rod_diameter: float = spec("m", gt=0.0)
    stroke: float = spec("m", gt=0.0)
    rod_attachment: Vec2 = spec("m", doc="point B in the frame-local (x, y) of beam 1")
    support_position: Vec2 = spec("m", doc="point A, global (X, Y), at the initial angle")
    support_axial_offset: float = spec("m", doc="Z of point A minus Z of point B (cylinder slightly out of "
                                            "the luffing plane: the axial load on the joints)")
    support_stiffness: Vec3 = spec("N/m", gt=0.0, doc="(Kx, Ky, Kz) of the elastic rear support")
    support_mass: float = spec("kg", gt=0.0, doc="mass moving with the support point (barrel share)")
    support_damping_ratio: float = spec("1", ge=0.0, lt=1.0)
    supply_pressure: float = spec("Pa", gt=0.0)
    tank_pressure: float = spec("Pa", ge=0.0)
    bulk_modulus: float = spec("Pa", gt=0.0, doc="effective bulk modulus B_e")
    oil_density: float = spec("kg/m^3", gt=0.0)
    dead_volume_rodless: float = spec("m^3", gt=0.0, doc="V_A0")
    dead_volume_rod: float = spec("m^3", gt=0.0, doc="V_B0")
    leakage_coefficient: float = spec("m^3/(s*Pa)", ge=0.0, doc="internal leakage C_il")
    barrel_mass: float = spec("kg", ge=0.0)
    rod_mass: float = spec("kg", ge=0.0, doc="rod and piston")
    min_pressure: float = spec("Pa", gt=0.0, doc="cavitation floor (absolute)")
    valve: Valve

    @property
    def area_rodless(self) -> float:
        return math.pi * self.bore_diameter ** 2 / 4.0

    @property
    def area_rod_side(self) -> float:
        return math.pi * (self.bore_diameter ** 2 - self.rod_diameter ** 2) / 4.0

    def validate(self) -> None:
        if self.rod_diameter >= self.bore_diameter:
            raise ValueError("rod_diameter: must be smaller than bore_diameter")
        if self.tank_pressure >= self.supply_pressure:
            raise ValueError("tank_pressure: must be below supply_pressure")


@dataclass(frozen=True)
class Friction:
    """Cylinder friction: modified LuGre with lubricant-film dynamics (13 parameters of the seed)."""

    model: Literal["lugre_film", "lugre", "stribeck", "coulomb_viscous"] = spec()
    film_form: Literal["A", "B"] = spec(doc="A: (1-h) scales F_s only; B: (1-h) scales the whole g(v)")
    zeta_reading: Literal["stribeck_exponent", "film_exponent"] = spec(
        doc="zeta is the Stribeck shape exponent (h_ss ~ |v|^(2/3)) or replaces the 2/3 of h_ss")
    k0: float = spec("N/m", gt=0.0, doc="bristle stiffness")
    k1: float = spec("N*s/m", ge=0.0, doc="bristle damping")
    k2: float = spec("N*s/m", ge=0.0, doc="viscous coefficient")
    K_f: float = spec("(s/m)^(2/3)", ge=0.0, doc="proportional constant of the steady film thickness")
    T_c: float = spec("s", gt=0.0, doc="time constant of the fluid friction")
    F_s: float = spec("N", ge=0.0, doc="maximum static friction")
    F_c: float = spec("N", ge=0.0, doc="Coulomb friction")
    v_str: float = spec("m/s", gt=0.0, doc="Stribeck velocity")
    v_b: float = spec("m/s", gt=0.0, doc="velocity where the film saturates (minimum steady friction)")
    zeta: float = spec("1", gt=0.0, doc="exponent (see zeta_reading)")
    tau_hp: float = spec("s", gt=0.0, doc="film time constant, acceleration")
    tau_hn: float = spec("s", gt=0.0, doc="film time constant, deceleration")
    tau_h0: float = spec("s", gt=0.0, doc="film time constant, dwell")
    dwell_velocity: float = spec("m/s", gt=0.0, doc="|v| below this counts as dwell")
    pressure_coefficient: float = spec("1/Pa", ge=0.0, doc="kappa_p of the pressure factor (effects.pressure_factor)")
    reference_pressure_sum: float = spec("Pa", ge=0.0, doc="p_A + p_B at identification (pressure factor = 1)")
    hysteresis: Literal["none", "gms"] = spec(default="none", doc="presliding of the static maps: none (smooth "
                                              "sign) or gms (Generalized Maxwell-Slip, model/gms_friction.py)")
    gms_length: float = spec("m", default=2e-4, gt=0.0, doc="GMS: presliding length at which the last element slips")
    gms_elements: int = spec("1", default=4, ge=1, le=64, doc="GMS: number of Maxwell-slip elements")

    def validate(self) -> None:
        exponent = self.zeta if self.zeta_reading == "film_exponent" else 2.0 / 3.0
        if self.K_f * self.v_b ** exponent >= 1.0:
            raise ValueError("K_f: K_f * v_b^exponent must be < 1 (steady film thickness is dimensionless)")


@dataclass(frozen=True)
class Controller:
    """Position controller of the valve-driven mode: spool command from the hub-angle error."""

    position_gain: float = spec("1/rad", ge=0.0)
    velocity_gain: float = spec("s/rad", ge=0.0)
    integral_gain: float = spec("1/(rad*s)", ge=0.0)
    velocity_feedforward: float = spec("1", ge=0.0, doc="scale of the flow feed-forward (1: nominal)")


@dataclass(frozen=True)
class Motion:
    initial_angle: float = spec("rad", doc="hub angle theta at t = 0 (-pi: arm along -X)")
    settle_time: float = spec("s", ge=0.0, doc="the cylinder starts moving after this")
    swing_angle: float = spec("rad", doc="elevation change of the rest-to-rest luffing reference")
    swing_duration: float = spec("s", gt=0.0)
    duration: float = spec("s", gt=0.0, doc="default simulated time")
    drive_mode: Literal["valve", "pressure"] = spec(doc="valve-driven reference luffing, or measured pressures")
    controller: Controller


@dataclass(frozen=True)
class Solver:
    method: Literal["auto", "rkf45", "rkf45_extrapolated"] = spec(
        doc="rkf45: Fehlberg 4(5), the 4th-order solution propagated; rkf45_extrapolated: the same pair and error "
            "control, the 5th-order solution propagated (local extrapolation); auto: rkf45 for the rigid frame, "
            "rkf45_extrapolated for the flexible one (30 % fewer steps there)")
    rtol: float = spec("1", gt=0.0, lt=1.0)
    atol_position: float = spec("m", gt=0.0)
    atol_velocity: float = spec("m/s", gt=0.0)
    atol_pressure: float = spec("Pa", gt=0.0)
    atol_other: float = spec("1", gt=0.0)
    atol_modal_velocity: float = spec("m/s", gt=0.0, doc="flexible frame: tolerance of a modal rate, as the velocity "
                                      "it gives the attachment point or tip it moves most (rigid rates: atol_velocity)")
    initial_step: float = spec("s", gt=0.0)
    max_step: float = spec("s", gt=0.0, doc="maximum step of the rigid frame")
    flexible_max_step: float = spec("s", gt=0.0, doc="maximum step with effects.flexible_frame; elastic modes with a "
                                    "period below 4 such steps are dropped (quasi-static recovery in the outputs)")
    min_step: float = spec("s", gt=0.0)
    output_rate: float = spec("Hz", gt=0.0)
    penetration_limit: float = spec("m", gt=0.0, doc="penetration beyond this is divergence")
    reproducible: bool = spec(default=False, doc="bitwise-equal trajectories on every x86-64 machine with the same "
                              "wheel set: refuses to run unless the BLAS kernels of the model set-up are pinned "
                              "(start with OPENBLAS_CORETYPE=Prescott; README, Reproducibility)")

    def validate(self) -> None:
        if not self.min_step < self.initial_step <= self.max_step:
            raise ValueError("initial_step: must satisfy min_step < initial_step <= max_step")

    def step_limit(self, flexible_frame: bool) -> float:
        """The integrator's maximum step for the rigid or the flexible frame (the initial step is clipped to it)."""
        return self.flexible_max_step if flexible_frame else self.max_step


@dataclass(frozen=True)
class Effects:
    """One switch per physical effect."""

    gravity: bool = spec()
    radial_contact: bool = spec()
    axial_contact: bool = spec()
    joint_friction: bool = spec()
    cylinder_friction: bool = spec()
    film_dynamics: bool = spec()
    pressure_factor: bool = spec()
    flexible_frame: bool = spec()
    dynamic_stiffening: bool = spec()
    support_compliance: bool = spec()
    cylinder_inertia: bool = spec()
    varying_oil_mass: bool = spec()
    valve_dynamics: bool = spec()
    shell_load: bool = spec()


@dataclass(frozen=True)
class ExtensionEffect:
    """A model extension chosen by `refine`: its switch and fitted parameters."""

    enabled: bool = spec()
    parameters: Mapping[str, float] = spec(default={})
    signal: str = spec(default="", doc="measurement kind only: the signal key it acts on (e.g. pressure_rodless)")


@dataclass(frozen=True)
class ForceBalance:
    """What the friction section was identified with besides the friction model: the force-balance rig terms
    (config/identification) and the terms identified with it, so refine, compare and the nodes continue from
    the identification (`identify-friction --out` writes it)."""

    rig_terms: str = spec(default="", doc="rig terms the friction section belongs to (shipped name or file; "
                                          "empty: not stated)")
    values: Mapping[str, float] = spec(default={}, doc="identified force-balance terms: moving_mass [kg], offset "
                                                       "[N], position_stiffness [N/m], area_*_error [m^2]")
    session_offsets: Mapping[str, float] = spec("N", default={}, doc="per-session offsets of a pooled fit, by "
                                                                      "session (bag directory name)")
    sessions: tuple[str, ...] = spec(default=[], doc="the sessions it was identified from")
    # the identification's conditioning and compared speeds (identify/compared.py): refine and compare condition
    # and compare the friction force as identify-friction did, so the three give one error for one model
    differentiator: str = spec(default="", doc="how velocity and acceleration were obtained: central (the "
                                               "least-squares Butterworth, central differences) or td (the "
                                               "tracking differentiator); empty: not stated")
    min_speed: float = spec("m/s", ge=0.0, default=0.0, doc="slowest compared speed of the identification's "
                                                            "errors (rad/s on a rotary bench; 0: not stated)")

    def validate(self) -> None:
        from .identify.names import BALANCE_TERMS

        if self.differentiator not in ("", "central", "td"):
            raise ValueError("differentiator: must be central, td or empty")
        for name in self.values:
            if name not in BALANCE_TERMS:
                raise ValueError(f"values.{name}: not a force-balance term ({', '.join(BALANCE_TERMS)})")


@dataclass(frozen=True)
class RigParams:
    environment: Environment
    structure: Structure
    joints: Joints
    hydraulics: Hydraulics
    friction: Friction
    motion: Motion
    solver: Solver
    effects: Effects
    extensions: Mapping[str, ExtensionEffect] = spec(default={})
    force_balance: ForceBalance = spec(default=ForceBalance())

    def validate(self) -> None:
        from .model.extensions import check_extensions

        check_extensions(self.extensions)


def default_params_path() -> Path:
    return resources.config_dir() / "rig.yaml"


def resolve_params_path(path: str | Path) -> Path:
    """A rig file's path; a bare name that is no file (no folder, no suffix) names a shipped alternative,
    config/rig_<name>.yaml (`--params reconstruction`: the reconstruction before the seed calibration)."""
    path = Path(path)
    if not path.exists() and path.parent == Path(".") and not path.suffix:
        shipped = resources.config_dir() / f"rig_{path.name}.yaml"
        if shipped.is_file():
            return shipped
    return path


def parse_override(text: str) -> tuple[str, Any]:
    """'a.b.c=value' -> ('a.b.c', value), with the value read as YAML (numbers, booleans, lists)."""
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise ConfigError("--set", text, "expected dotted.key=value")
    return key.strip(), parse_yaml(value, f"--set {key.strip()}")


def load_params(path: str | Path | None = None, overrides: Iterable[str | tuple[str, Any]] = ()) -> RigParams:
    """Load and validate a rig parameter file; `overrides` are 'dotted.key=value' strings or pairs."""
    path = resolve_params_path(path) if path is not None else default_params_path()
    raw = load_yaml(path)
    if not isinstance(raw, dict):
        raise ConfigError(str(path), "", "must be a mapping of sections")
    sources = []
    for item in overrides:
        key, value = parse_override(item) if isinstance(item, str) else item
        apply_override(raw, key, value)
        sources.append(key)
    source = str(path) if not sources else f"{path} (with --set {', '.join(sources)})"
    return build(RigParams, raw, source)


def params_from_dict(raw: Mapping[str, Any], source: str = "<parameters>") -> RigParams:
    return build(RigParams, raw, source)


def replace_params(params: RigParams, overrides: Mapping[str, Any]) -> RigParams:
    """A copy of `params` with dotted-key overrides, re-validated."""
    raw = to_plain(params)
    for key, value in overrides.items():
        apply_override(raw, key, value)
    return build(RigParams, raw, "<overrides: " + ", ".join(overrides) + ">")


def params_to_yaml(params: RigParams) -> str:
    return dump_yaml(to_plain(params))


def params_table(params: RigParams) -> list[tuple[str, Any, str, str]]:
    return flatten(params)


def apply_parameter_extensions(params: RigParams) -> RigParams:
    """Fold enabled `parameter`-kind extensions into the rig parameters they change.

    The folded extensions are removed from the result's `extensions`, so applying twice changes nothing.
    """
    from .model.extensions import EXTENSIONS, enabled_extensions, extension_parameter

    overrides: dict[str, object] = {}
    folded: list[str] = []
    for name in enabled_extensions(params):
        spec = EXTENSIONS[name]
        if spec.kind != "parameter":
            continue
        (parameter,) = spec.parameters
        value = extension_parameter(params, name, parameter.key)
        current = _dotted(params, spec.target)
        if spec.operation == "scale":
            new = [c * value for c in current] if isinstance(current, tuple) else current * value
        else:
            new = value
        overrides[spec.target] = new
        folded.append(name)
    if not overrides:
        return params
    overrides["extensions"] = {k: v for k, v in to_plain(params.extensions).items() if k not in folded}
    return replace_params(params, overrides)


def _dotted(obj: object, dotted: str):
    for part in dotted.split("."):
        obj = getattr(obj, part)
    return obj
