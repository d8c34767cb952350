"""Injectable effects of the emulated rig: chosen by name with a magnitude, mapped onto model/extensions.py.

An effect name is an extension name; its magnitude is the value of that extension's parameter, e.g.
`direction_asymmetric_friction=1.3` sets negative_scale = 1.3. Where the effect lands:

* kind `physics` -> enabled in `params.extensions`, read by the model (model/friction.py, the hydraulics,
  the joints) through `extension_parameter`;
* kind `parameter` -> enabled in `params.extensions` and folded into the rig parameter it changes
  (`apply_parameter_extensions`);
* kind `measurement` -> a `MeasurementEffect` on one channel of rig/sensors.py (NAME=MAG@SIGNAL chooses the
  channel, default `measurement_targets` of the emulation config).

Injected effects are kept in memory only: they never reach the bag or its metadata.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from ..errors import UserError
from ..model.extensions import EXTENSIONS, ExtensionSpec
from .sensors import NEUTRAL, MeasurementEffect

BENCH = "friction_id"
LUFFING = ("luffing_noload", "luffing_load")
ALL_SESSIONS = (BENCH, *LUFFING)

# sessions each effect acts in: the friction bench has cylinder, friction, a load carriage and sensors, but no
# manipulator (joints, support) and no valve (its actuator is force-controlled)
ACTS_IN: dict[str, tuple[str, ...]] = {
    "direction_asymmetric_friction": ALL_SESSIONS,
    "position_dependent_friction": ALL_SESSIONS,
    "pressure_dependent_friction": ALL_SESSIONS,
    "friction_drift": ALL_SESSIONS,
    "position_periodic_friction": ALL_SESSIONS,
    "constant_force_offset": ALL_SESSIONS,
    "gear_mesh_ripple": (),        # the shell rig has no gear (rig/fleet.py's rotary units have)
    "joint_viscous_damping": LUFFING,
    "clearance_change": LUFFING,
    "support_stiffness_change": LUFFING,
    "valve_dead_band": LUFFING,
    "sensor_delay": ALL_SESSIONS,
    "sensor_lag": ALL_SESSIONS,
    "sensor_scale": ALL_SESSIONS,
    "measurement_offset": ALL_SESSIONS,
}


class EffectError(UserError):
    """An unknown effect, a bad magnitude, or an effect that cannot act in the session."""


@dataclass(frozen=True)
class InjectedEffect:
    name: str
    magnitude: float
    signal: str = ""          # measurement kind: the channel it acts on

    @property
    def spec(self) -> ExtensionSpec:
        return EXTENSIONS[self.name]

    @property
    def parameter(self) -> str:
        return self.spec.parameters[0].key


def parse_effect(text: str, source: str = "--effect") -> tuple[str, float]:
    """'NAME=MAG' or 'NAME@SIGNAL=MAG' -> (key, magnitude); key keeps the @SIGNAL part."""
    key, sep, value = str(text).partition("=")
    key = key.strip()
    if not sep or not key:
        raise EffectError(f"{source} {text!r}: expected NAME=MAG (e.g. friction_drift=0.01)")
    try:
        magnitude = float(value)
    except ValueError:
        raise EffectError(f"{source} {key}: magnitude {value.strip()!r} is not a number") from None
    return key, magnitude


def resolve_effects(effects: Mapping[str, float], session: str, session_signals: tuple[str, ...],
                    measurement_targets: Mapping[str, str], source: str = "--effect") -> tuple[InjectedEffect, ...]:
    """Check names, magnitudes and sessions; one EffectError line for the first problem."""
    out: list[InjectedEffect] = []
    for key, magnitude in effects.items():
        name, _, signal = str(key).partition("@")
        if name not in EXTENSIONS:
            raise EffectError(f"{source} {name}: unknown effect (known: {', '.join(EXTENSIONS)})")
        spec = EXTENSIONS[name]
        parameter = spec.parameters[0]
        if isinstance(magnitude, bool) or not isinstance(magnitude, (int, float)) or not math.isfinite(magnitude):
            raise EffectError(f"{source} {name}: magnitude must be a finite number, got {magnitude!r}")
        if not parameter.lower <= magnitude <= parameter.upper:
            raise EffectError(f"{source} {name}: magnitude {magnitude:g} outside [{parameter.lower:g}, "
                              f"{parameter.upper:g}] ({parameter.key}: {parameter.meaning})")
        if session not in ACTS_IN[name]:
            raise EffectError(f"{source} {name}: does not act in session {session} "
                              f"(acts in: {', '.join(ACTS_IN[name])})")
        if spec.kind == "measurement":
            signal = signal or measurement_targets.get(name, "")
            if not signal:
                raise EffectError(f"{source} {name}: which signal? write {name}@SIGNAL=MAG")
            if signal not in session_signals:
                raise EffectError(f"{source} {name}@{signal}: session {session} records no {signal} "
                                  f"(signals: {', '.join(session_signals)})")
        elif signal:
            raise EffectError(f"{source} {name}@{signal}: only sensor effects take a signal")
        if any(e.name == name and e.signal == signal for e in out):
            raise EffectError(f"{source} {name}: given twice")
        out.append(InjectedEffect(name, float(magnitude), signal))
    return tuple(out)


def model_extensions(effects: tuple[InjectedEffect, ...]) -> dict[str, dict]:
    """The `extensions` entries (physics and parameter kinds) for the rig parameters."""
    return {e.name: {"enabled": True, "parameters": {e.parameter: e.magnitude}}
            for e in effects if e.spec.kind != "measurement"}


def apply_to_params(params, effects: tuple[InjectedEffect, ...]):
    """Rig parameters with the physics/parameter effects switched on (parameter kinds folded in)."""
    from ..params import apply_parameter_extensions
    from ..params import replace_params
    from ..typed_config import to_plain

    extra = model_extensions(effects)
    if not extra:
        return params
    extensions = to_plain(params.extensions)
    extensions.update(extra)
    return apply_parameter_extensions(replace_params(params, {"extensions": extensions}))


def measurement_effects(effects: tuple[InjectedEffect, ...]) -> dict[str, MeasurementEffect]:
    out: dict[str, MeasurementEffect] = {}
    for e in effects:
        if e.spec.kind == "measurement":
            out[e.signal] = out.get(e.signal, NEUTRAL).combined(e.name, e.magnitude)
    return out
