"""Model extensions: physical effects the base model lacks, switched on in the `extensions` section.

`refine` adds them when a residual points to one; the rig emulator injects the same physics to make test
sessions with an undeclared effect. Each extension has a name, parameters with neutral values (the value at
which the extension changes nothing), bounds for fitting, and the module that implements it.

In a parameter file:

    extensions:
      direction_asymmetric_friction: {enabled: true, parameters: {negative_scale: 1.3}}

Code reads a parameter with `extension_parameter(params, name, key)`: the configured value when the
extension is enabled, otherwise the neutral value, so the base model is exactly the extension-free model.

Kinds:
* `physics`: new terms in the model equations (implemented in the named module);
* `parameter`: a change of an existing rig parameter (`target` is its dotted key; `scale` multiplies it,
  `value` replaces it); applied to the parameters before the model is built (`apply_parameter_extensions`);
* `measurement`: a sensor-side effect (delay, scale, offset) applied to measured signals, not to the model.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

if TYPE_CHECKING:  # avoid an import cycle: params validates extension names against this registry
    from ..params import RigParams


@dataclass(frozen=True)
class ExtensionParameter:
    key: str
    neutral: float
    lower: float
    upper: float
    unit: str
    meaning: str
    fitted: bool = True       # False: a setting of the extension (e.g. a reference point), not fitted by refine


@dataclass(frozen=True)
class ExtensionSpec:
    name: str
    kind: Literal["physics", "parameter", "measurement"]
    module: str
    description: str
    parameters: tuple[ExtensionParameter, ...]
    target: str = ""          # parameter kind: dotted key of the rig parameter it changes
    operation: Literal["", "scale", "value"] = ""

    def parameter(self, key: str) -> ExtensionParameter:
        for p in self.parameters:
            if p.key == key:
                return p
        raise KeyError(f"extension {self.name} has no parameter {key!r}")


P = ExtensionParameter
EXTENSIONS: dict[str, ExtensionSpec] = {spec.name: spec for spec in (
    ExtensionSpec(
        "direction_asymmetric_friction", "physics", "model.friction",
        "cylinder friction levels differ between extension (v > 0) and retraction (v < 0)",
        (P("negative_scale", 1.0, 0.2, 5.0, "1", "friction force for v < 0 is multiplied by this"),)),
    ExtensionSpec(
        "position_dependent_friction", "physics", "model.friction",
        "cylinder friction varies along the stroke (seal wear, barrel ovality)",
        (P("gradient", 0.0, -20.0, 20.0, "1/m", "friction force multiplied by (1 + gradient * x_p)"),)),
    ExtensionSpec(
        "pressure_dependent_friction", "physics", "model.friction",
        "cylinder friction grows with chamber pressure (seal squeeze)",
        (P("coefficient", 0.0, -2e-7, 2e-6, "1/Pa",
           "friction force multiplied by (1 + coefficient * (p_A + p_B - reference_pressure))"),
         # refine sets it to the mean p_A + p_B of the fit sessions' compared samples (the friction level there is
         # the base level: the effect and the base are nearly orthogonal, and its bounds follow the session's
         # pressure range); a file without it falls back to friction.reference_pressure_sum, the pressure sum
         # at which the base friction was identified (5 MPa on the shell rig)
         # (a setting has no neutral value: 0 stands in; read it with pressure_effect_reference)
         P("reference_pressure", 0.0, 0.0, 1e9, "Pa",
           "p_A + p_B at which the factor is 1 (absent: friction.reference_pressure_sum)", fitted=False))),
    ExtensionSpec(
        "position_periodic_friction", "physics", "model.friction",
        "cylinder friction periodic along the stroke (seal grooves, a gear mesh, cogging)",
        (P("sine", 0.0, -0.9, 0.9, "1", "friction force multiplied by (1 + sine sin(2 pi x_p / period) + ...)"),
         P("cosine", 0.0, -0.9, 0.9, "1", "... + cosine cos(2 pi x_p / period))"),
         P("period", 0.01, 1e-4, 2.0, "m", "the period along the stroke"))),
    ExtensionSpec(
        "friction_drift", "physics", "model.friction",
        "cylinder friction drifts over the session (oil temperature)",
        (P("rate", 0.0, -0.05, 0.05, "1/s", "friction force multiplied by (1 + rate * t)"),)),
    ExtensionSpec(
        "gear_mesh_ripple", "physics", "model.gear_mesh",
        "a torque ripple at the gear-mesh period along the travel (a damaged or worn tooth)",
        (P("sine", 0.0, -1e4, 1e4, "N", "resisting force (torque) a_s sin(2 pi x / period) added"),
         P("cosine", 0.0, -1e4, 1e4, "N", "resisting force (torque) a_c cos(2 pi x / period) added"),
         # the travel per tooth, a property of the gear (the rig terms' mesh_period), not fitted
         P("period", 0.0, 0.0, 1e3, "m", "travel (rad on a rotary actuator) per tooth", fitted=False))),
    ExtensionSpec(
        "constant_force_offset", "physics", "model.hydraulics",
        "a constant force on the piston the model lacks (mis-zeroed load cell, spring, hose drag)",
        (P("force", 0.0, -2000.0, 2000.0, "N", "added to the cylinder force along A->B"),)),
    ExtensionSpec(
        "joint_viscous_damping", "physics", "model.contact",
        "viscous damping in the revolute joints (lubricant film) in addition to Coulomb friction",
        (P("coefficient", 0.0, 0.0, 500.0, "N*m*s/rad", "torque -coefficient * relative rate at each joint"),)),
    ExtensionSpec(
        "clearance_change", "parameter", "model.contact",
        "radial clearance differs from the design value (wear)",
        (P("scale", 1.0, 0.2, 40.0, "1", "radial clearance multiplied by this"),),
        target="joints.radial_clearance", operation="scale"),
    ExtensionSpec(
        "support_stiffness_change", "parameter", "model.hydraulics",
        "stiffness of the cylinder's rear support differs from the design value",
        (P("scale", 1.0, 0.001, 10.0, "1", "support stiffness (x, y, z) multiplied by this"),),
        target="hydraulics.support_stiffness", operation="scale"),
    ExtensionSpec(
        "valve_dead_band", "parameter", "model.hydraulics",
        "the valve has a dead band around the null spool position",
        (P("dead_band", 0.0, 0.0, 0.5, "1", "normalised spool dead band"),),
        target="hydraulics.valve.dead_band", operation="value"),
    ExtensionSpec(
        "sensor_delay", "measurement", "rig.sensors",
        "a measured signal lags the physical quantity (transport, DAQ buffering, misaligned channels)",
        # (refine searches as far as the session supports: a share of the time between reversals)
        (P("delay", 0.0, -1.0, 1.0, "s", "measured(t) = true(t - delay)"),)),
    ExtensionSpec(
        "sensor_lag", "measurement", "rig.sensors",
        "a measured signal is a first-order low-pass of the physical quantity (an anti-alias or display filter, "
        "a slow transducer, a long pressure line)",
        (P("time_constant", 0.0, 0.0, 1.0, "s", "tau dmeasured/dt = true - measured"),)),
    ExtensionSpec(
        "sensor_scale", "measurement", "rig.sensors",
        "a sensor's gain differs from its calibration",
        (P("scale", 1.0, 0.5, 2.0, "1", "measured = scale * true"),)),
    ExtensionSpec(
        "measurement_offset", "measurement", "rig.sensors",
        "a sensor's zero differs from its calibration",
        (P("offset", 0.0, -1e9, 1e9, "signal unit", "measured = true + offset"),)),
)}


def check_extensions(extensions: Mapping[str, object]) -> None:
    """Raise ValueError('<name>: message') for unknown extensions or parameters (used by params.validate)."""
    for name, ext in extensions.items():
        if name not in EXTENSIONS:
            raise ValueError(f"extensions.{name}: unknown extension (known: {', '.join(EXTENSIONS)})")
        spec = EXTENSIONS[name]
        signal = getattr(ext, "signal", "")
        if spec.kind == "measurement" and getattr(ext, "enabled", False) and not signal:
            raise ValueError(f"extensions.{name}.signal: a sensor-side extension needs the signal it acts on "
                             f"(e.g. signal: pressure_rodless)")
        if spec.kind != "measurement" and signal:
            raise ValueError(f"extensions.{name}.signal: only sensor-side extensions act on a signal")
        known = {p.key for p in spec.parameters} | ({"signal"} if spec.kind == "measurement" else set())
        for key, value in getattr(ext, "parameters", {}).items():
            if key not in known:
                raise ValueError(f"extensions.{name}.parameters.{key}: unknown parameter of {name} "
                                 f"(known: {', '.join(sorted(known))})")
            setting = next((p for p in spec.parameters if p.key == key and not p.fitted), None)
            if setting is not None and not setting.lower <= value <= setting.upper:
                raise ValueError(f"extensions.{name}.parameters.{key}: must be within [{setting.lower:g}, "
                                 f"{setting.upper:g}] {setting.unit}, got {value:g}")


def extension_parameter(params: "RigParams", name: str, key: str) -> float:
    """The parameter's configured value if the extension is enabled, else its neutral value."""
    spec = EXTENSIONS[name]
    ext = params.extensions.get(name)
    neutral = spec.parameter(key).neutral
    if ext is None or not ext.enabled:
        return neutral
    return float(ext.parameters.get(key, neutral))


def pressure_effect_reference(params: "RigParams") -> float:
    """The pressure sum at which pressure_dependent_friction's factor is 1: its own `reference_pressure`, or
    friction.reference_pressure_sum when the file does not give one."""
    ext = params.extensions.get("pressure_dependent_friction")
    if ext is not None and ext.enabled and "reference_pressure" in ext.parameters:
        return float(ext.parameters["reference_pressure"])
    return float(params.friction.reference_pressure_sum)


def enabled_extensions(params: "RigParams") -> list[str]:
    return [name for name, ext in params.extensions.items() if ext.enabled]
