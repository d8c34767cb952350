"""Candidate effects of refine and their fit dimensions, whatever source proposes them (refine/sources/).

An `Effect` is a change of the model with values: a model extension of model/extensions.py (source
"catalogue"; a sensor-side one names the signal it acts on), a change of rig parameters (source "parameters"
or "structure": fixed `settings` such as friction.model: lugre, fitted `values` by dotted key, a vector element
as key[i], a friction session's force-balance terms as rig_terms.<name>), or the data-driven residual model
(added to the prediction, never written). A `Candidate` is an effect that could be added: its bounded
dimensions, a physical title, the units of its parameters, the model parameters it stands for (`causes`) and
the starting points its source suggests. `extended_params` writes effects into rig parameters the way a
parameter file holds them:

    extensions:
      direction_asymmetric_friction: {enabled: true, parameters: {negative_scale: 1.34}}
      sensor_delay: {enabled: true, signal: pressure_rodless, parameters: {delay: 0.004}}
    friction: {k2: 1560.0, ...}                      # a parameter or structure change: the value itself

Which residual diagnostic points to which extension is `INDICATORS` (used to seed, order and explain).
"""
from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from ..model.extensions import EXTENSIONS, ExtensionSpec

# the diagnostic variable whose dependence of the residual points to each extension
INDICATORS: dict[str, str] = {
    "direction_asymmetric_friction": "velocity_sign",
    "position_dependent_friction": "position",
    "pressure_dependent_friction": "pressure_sum",
    "friction_drift": "elapsed_time",
    "position_periodic_friction": "position",
    "sensor_lag": "lag",
    "constant_force_offset": "bias",
    "joint_viscous_damping": "velocity",
    "clearance_change": "position",
    "support_stiffness_change": "force",
    "valve_dead_band": "velocity_sign",
    "sensor_delay": "lag",
    "sensor_scale": "scale",
    "measurement_offset": "bias",
}

# a scale parameter whose range spans more than this ratio is searched on a log scale
LOG_RANGE_RATIO = 20.0


@dataclass(frozen=True)
class Dimension:
    """One fitted parameter: bounds, neutral value and the search scale (log for wide positive ranges)."""

    key: str
    lower: float
    upper: float
    neutral: float
    log: bool = False

    def to_unit(self, value: float) -> float:
        value = min(max(float(value), self.lower), self.upper)
        if self.log:
            return math.log(value / self.lower) / math.log(self.upper / self.lower)
        return (value - self.lower) / (self.upper - self.lower)

    def from_unit(self, u: float) -> float:
        u = min(max(float(u), 0.0), 1.0)
        if self.log:
            return self.lower * (self.upper / self.lower) ** u
        return self.lower + (self.upper - self.lower) * u


# where a candidate comes from (refine/sources/): the catalogue of model extensions, a numeric parameter of the
# current model, a model-structure switch, or the data-driven residual model
CATALOGUE, PARAMETER, STRUCTURE, RESIDUAL_MODEL = "catalogue", "parameters", "structure", "residual_model"
SOURCES = (CATALOGUE, PARAMETER, STRUCTURE, RESIDUAL_MODEL)
RIG_TERMS = "rig_terms."     # prefix of a friction session's force-balance terms (not in the rig file)


class _EffectRef:
    """What an effect and a candidate share: the name, the signal of a sensor-side extension, the source."""

    name: str
    signal: str
    source: str
    settings: tuple[tuple[str, object], ...]

    @property
    def label(self) -> str:
        if self.source == CATALOGUE:
            return f"{self.name}@{self.signal}" if self.signal else self.name
        return self.name

    @property
    def spec(self) -> ExtensionSpec:
        if self.source != CATALOGUE:
            raise KeyError(f"{self.label}: not a model extension")
        return EXTENSIONS[self.name]

    @property
    def kind(self) -> str:
        """measurement / physics / parameter (extensions); rig (a change of the rig file or the rig terms);
        residual (the data-driven residual model, added to the prediction)."""
        if self.source == CATALOGUE:
            return self.spec.kind
        return "residual" if self.source == RESIDUAL_MODEL else "rig"


@dataclass(frozen=True)
class Effect(_EffectRef):
    """An extension switched on with parameter values (and its signal if sensor-side); or a rig change: fixed
    `settings` (dotted key -> value, e.g. friction.model: lugre) and fitted `values` (dotted key -> value)."""

    name: str
    values: tuple[tuple[str, float], ...]
    signal: str = ""
    source: str = CATALOGUE
    settings: tuple[tuple[str, object], ...] = ()

    def value(self, key: str) -> float:
        for k, v in self.values:
            if k == key:
                return v
        if self.source != CATALOGUE:
            raise KeyError(f"{self.label}: no parameter {key}")
        return self.spec.parameter(key).neutral

    @property
    def params(self) -> dict[str, float]:
        """The fitted parameters. A model extension's non-fitted parameters (a reference point) are in `values`
        too, as its parameter file holds them; `fixed` lists them with the rig settings."""
        if self.source != CATALOGUE:
            return dict(self.values)
        fitted = {p.key for p in self.spec.parameters if p.fitted}
        return {k: v for k, v in self.values if k in fitted}

    @property
    def fixed(self) -> dict[str, object]:
        """What the effect sets without fitting: rig settings (friction.model: lugre, ...) and an extension's
        non-fitted parameters."""
        out = dict(self.settings)
        if self.source == CATALOGUE:
            fitted = {p.key for p in self.spec.parameters if p.fitted}
            out.update({k: v for k, v in self.values if k not in fitted})
        return out

    @property
    def key(self) -> tuple:
        """Hashable identity of what the effect changes (cache keys)."""
        return (self.source, self.name, self.signal, self.values, self.settings)


@dataclass(frozen=True)
class Candidate(_EffectRef):
    """An effect that could be added: its fitted dimensions (bounded), and for the report its physical title,
    the units of its parameters, the model parameters it stands for (`causes`) and first-parameter values its
    source suggests (`seeds`: a linearised fit, the diagnostics)."""

    name: str
    dimensions: tuple[Dimension, ...]
    signal: str = ""
    source: str = CATALOGUE
    settings: tuple[tuple[str, object], ...] = ()
    title: str = ""
    units: tuple[tuple[str, str], ...] = ()
    causes: tuple[str, ...] = ()
    seeds: tuple[float, ...] = ()
    selectable: bool = True          # False: reported and scored, never written into the model (residual model)
    plausible: tuple[tuple[str, float, float], ...] = ()   # key -> plausible [lower, upper] of a rig engineer

    @property
    def indicator(self) -> str:
        return INDICATORS.get(self.name, "") if self.source == CATALOGUE else ""

    def effect(self, values: Iterable[float]) -> Effect:
        fitted = tuple((d.key, float(v)) for d, v in zip(self.dimensions, values))
        if self.source == CATALOGUE:
            # an extension's non-fitted parameters go with its values (the parameter file's form)
            return Effect(self.name, fitted + tuple(self.settings), self.signal)
        return Effect(self.name, fitted, self.signal, self.source, self.settings)

    def neutral_effect(self) -> Effect:
        return self.effect(d.neutral for d in self.dimensions)

    def unit(self, key: str) -> str:
        for k, u in self.units:
            if k == key:
                return u
        if self.source == CATALOGUE:
            return self.spec.parameter(key).unit
        return ""

    @property
    def n_params(self) -> int:
        """Parameters the information criterion charges: the fitted ones; a switch with none counts as one
        (a choice made on the data)."""
        return max(len(self.dimensions), 1)

    def describe(self) -> str:
        if self.title:
            return self.title
        if self.source == CATALOGUE:
            return self.spec.description + (f" ({self.signal})" if self.signal else "")
        return self.label


def dimensions_of(name: str, bounds: Mapping[str, tuple[float, float]] | None = None) -> tuple[Dimension, ...]:
    """The fit dimensions of an extension: the registry's bounds (or `bounds` by parameter key)."""
    out = []
    for p in EXTENSIONS[name].parameters:
        if not p.fitted:
            continue
        lower, upper = (bounds or {}).get(p.key, (p.lower, p.upper))
        log = lower > 0.0 and upper / lower > LOG_RANGE_RATIO
        out.append(Dimension(p.key, float(lower), float(upper), float(p.neutral), log))
    return tuple(out)


def candidate(name: str, signal: str = "", bounds: Mapping[str, tuple[float, float]] | None = None,
              settings: Mapping[str, float] | None = None) -> Candidate:
    """A catalogue candidate: the model extension `name` (on `signal` if sensor-side); `settings`: its non-fitted
    parameters (a reference point)."""
    spec = EXTENSIONS[name]
    return Candidate(name, dimensions_of(name, bounds), signal, CATALOGUE, tuple((settings or {}).items()),
                     units=tuple((p.key, p.unit) for p in spec.parameters),
                     causes=(f"{name}@{signal}" if signal else name,))


def extension_entries(effects: Iterable[Effect]) -> dict[str, dict]:
    """`extensions` entries of a parameter file for the (catalogue) effects."""
    out: dict[str, dict] = {}
    for e in effects:
        if e.source != CATALOGUE:
            continue
        entry: dict = {"enabled": True, "parameters": dict(e.values)}
        if e.signal:
            entry["signal"] = e.signal
        out[e.name] = entry
    return out


def split_key(key: str) -> tuple[str, int | None]:
    """'hydraulics.support_position[1]' -> ('hydraulics.support_position', 1); 'a.b' -> ('a.b', None)."""
    if key.endswith("]") and "[" in key:
        base, _, index = key[:-1].rpartition("[")
        return base, int(index)
    return key, None


def rig_value(params, key: str):
    """The value of a dotted key (with an optional [index] of a vector) in rig parameters."""
    base, index = split_key(key)
    obj = params
    for part in base.split("."):
        obj = getattr(obj, part)
    return obj[index] if index is not None else obj


def rig_overrides(params, effects: Iterable[Effect]) -> dict[str, object]:
    """Dotted-key overrides of the rig file that the rig-change effects make (settings, then fitted values; a
    vector element replaces its element; rig-terms keys are not in the rig file and are left out)."""
    changes: dict[str, object] = {}
    for e in effects:
        if e.kind != "rig":
            continue
        for key, value in (*e.settings, *e.values):
            if key.startswith(RIG_TERMS):
                continue
            base, index = split_key(key)
            if index is None:
                changes[base] = value
            else:
                current = list(changes.get(base, rig_value(params, base)))
                current[index] = float(value)
                changes[base] = current
    return changes


def extended_params(params, effects: Iterable[Effect], overrides: Mapping[str, object] | None = None):
    """`params` with the effects: extensions added to its `extensions`, rig changes as dotted-key overrides
    (and optional further overrides)."""
    from ..params import replace_params
    from ..typed_config import to_plain

    effects = list(effects)
    changes: dict[str, object] = dict(overrides or {})
    changes.update(rig_overrides(params, effects))
    effects = [e for e in effects if e.source == CATALOGUE]
    if effects:
        extensions = to_plain(params.extensions)
        extensions.update(extension_entries(effects))
        changes["extensions"] = extensions
    if not changes:
        return params
    return replace_params(params, changes)


def model_effects(effects: Iterable[Effect]) -> list[Effect]:
    """Effects that change the model (physics and parameter kinds)."""
    return [e for e in effects if e.kind != "measurement"]


def sensor_effects(effects: Iterable[Effect]) -> list[Effect]:
    return [e for e in effects if e.kind == "measurement"]


def enabled_sensor_effects(params) -> list[Effect]:
    """Sensor-side extensions already enabled in a parameter file."""
    out = []
    for name, ext in params.extensions.items():
        if ext.enabled and EXTENSIONS[name].kind == "measurement":
            out.append(Effect(name, tuple((k, float(v)) for k, v in ext.parameters.items()), ext.signal))
    return out
