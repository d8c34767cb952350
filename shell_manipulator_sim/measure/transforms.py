"""Sensor-side extensions (kind `measurement`) applied to signals, both ways.

The rig's sensors read  measured(t) = scale * L[true](t - delay) + offset  (rig/sensors.py, same order), L the
first-order low-pass of time constant `lag` (sensor_lag: a filter or a slow transducer; identity at lag 0). A model
output is turned into what the sensor would record with `to_measured`; a measured model input (pressures and
positions that drive a replay) is turned back into the physical quantity with `to_true`.

    effects = sensor_effects(params)                 # signal -> MeasurementEffect ({} for a plain file)
    drive = true_pressure_input(params, p_A, p_B)    # measured chamber pressures -> the model's input
    view = measured_view(params, t, sim_signals)     # model outputs as the rig's sensors would read them

These are what every consumer of an extended parameter file uses: `simulate --pressures`, `compare
--simulate` and refine's luffing replay (to_true on the driving pressures, to_measured on the outputs), and
the simulator node, which streams: it undoes a reading sample by sample (`true_reading`, the delay as a stamp
shift) and gives its outputs the sensors' gain and offset (`sensor_gain_offset`, the delay as a stamp shift
of the whole message).
"""
from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from ..model.extensions import EXTENSIONS

# names and meanings of the measurement extensions (model/extensions.py)
SENSOR_DELAY = "sensor_delay"
SENSOR_SCALE = "sensor_scale"
MEASUREMENT_OFFSET = "measurement_offset"
SENSOR_LAG = "sensor_lag"
MEASUREMENT_EFFECTS = (SENSOR_DELAY, SENSOR_SCALE, MEASUREMENT_OFFSET, SENSOR_LAG)


@dataclass(frozen=True)
class MeasurementEffect:
    """Sensor-side effects on one channel (neutral values: delay 0, scale 1, offset 0, lag 0)."""

    delay: float = 0.0
    scale: float = 1.0
    offset: float = 0.0
    lag: float = 0.0          # first-order time constant [s]

    def combined(self, name: str, magnitude: float) -> "MeasurementEffect":
        if name == SENSOR_DELAY:
            return MeasurementEffect(self.delay + magnitude, self.scale, self.offset, self.lag)
        if name == SENSOR_SCALE:
            return MeasurementEffect(self.delay, self.scale * magnitude, self.offset, self.lag)
        if name == MEASUREMENT_OFFSET:
            return MeasurementEffect(self.delay, self.scale, self.offset + magnitude, self.lag)
        if name == SENSOR_LAG:
            # two lags in series taken as one of their summed time constant (the same delay of the slow part)
            return MeasurementEffect(self.delay, self.scale, self.offset, self.lag + magnitude)
        raise KeyError(name)


NEUTRAL = MeasurementEffect()


def sensor_effects(params) -> dict[str, MeasurementEffect]:
    """Per signal: the combined sensor-side extensions enabled in a parameter file ({} when none is)."""
    out: dict[str, MeasurementEffect] = {}
    for name, ext in params.extensions.items():
        spec = EXTENSIONS[name]
        if not ext.enabled or spec.kind != "measurement":
            continue
        (parameter,) = spec.parameters
        value = float(ext.parameters.get(parameter.key, parameter.neutral))
        out[ext.signal] = out.get(ext.signal, NEUTRAL).combined(name, value)
    return out


def transforms(effects: Iterable) -> dict[str, MeasurementEffect]:
    """Per signal: the combined (delay, scale, offset) of sensor-side effects (refine's Effect records: name,
    kind, spec, signal, value(key))."""
    out: dict[str, MeasurementEffect] = {}
    for e in effects:
        if e.kind != "measurement":
            continue
        (key,) = [p.key for p in e.spec.parameters]
        out[e.signal] = out.get(e.signal, NEUTRAL).combined(e.name, e.value(key))
    return out


def _shifted(t: np.ndarray, values: np.ndarray, shift: float) -> np.ndarray:
    """values(t + shift) by linear interpolation; held at the ends."""
    if shift == 0.0:
        return values
    return np.interp(t + shift, t, values)


def first_order_lag(t: np.ndarray, values: np.ndarray, tau: float) -> np.ndarray:
    """The first-order low-pass of time constant tau over samples at stamps t, exact for a signal held linear
    between samples (started at rest at the first value); tau 0: the values."""
    values = np.asarray(values, dtype=float)
    if tau <= 0.0 or values.size < 2:
        return values
    from scipy.signal import lfilter, lfilter_zi

    dt = np.diff(np.asarray(t, dtype=float))
    step = float(np.median(dt))
    if np.allclose(dt, step, rtol=1e-3, atol=0.0):
        # first-order hold: y_k = a y_(k-1) + b0 x_k + b1 x_(k-1), exact for x linear between the samples
        a = math.exp(-step / tau)
        k = tau / step * (1.0 - a)
        b = [1.0 - k, k - a]
        y, _ = lfilter(b, [1.0, -a], values, zi=lfilter_zi(b, [1.0, -a]) * values[0])
        return y
    out = np.empty_like(values)
    out[0] = values[0]
    a = np.exp(-dt / tau)
    k = tau / dt * (1.0 - a)
    for i in range(1, values.size):
        out[i] = a[i - 1] * out[i - 1] + (1.0 - k[i - 1]) * values[i] + (k[i - 1] - a[i - 1]) * values[i - 1]
    return out


def undo_lag(t: np.ndarray, values: np.ndarray, tau: float) -> np.ndarray:
    """The input behind a first-order lag's output: y + tau dy/dt (the derivative amplifies the noise: refine
    predicts a lagged channel forward where it can)."""
    if tau <= 0.0 or np.size(values) < 3:
        return values
    return values + tau * np.gradient(values, t)


def sensor_gain_offset(values, effect: MeasurementEffect):
    """The sensor's gain and offset on true values (scalar or array); the delay is the caller's time base."""
    return effect.scale * values + effect.offset


def without_gain_offset(values, effect: MeasurementEffect):
    """The true values behind readings (scalar or array), the inverse of sensor_gain_offset."""
    return (values - effect.offset) / effect.scale


def true_reading(t: float, value: float, effect: MeasurementEffect) -> tuple[float, float]:
    """One reading stamped t undone: the physical value and the time it held (t - delay). The streaming form
    of to_true (no interpolation: the sample keeps its value and moves in time)."""
    return t - effect.delay, without_gain_offset(value, effect)


def to_measured(t: np.ndarray, values: np.ndarray, effect: MeasurementEffect) -> np.ndarray:
    """What the sensor records for a true signal: scale * L[true](t - delay) + offset."""
    if effect == NEUTRAL:
        return values
    return sensor_gain_offset(_shifted(t, first_order_lag(t, values, effect.lag), -effect.delay), effect)


def to_true(t: np.ndarray, values: np.ndarray, effect: MeasurementEffect) -> np.ndarray:
    """The physical signal behind a recording: L^-1[(measured(t + delay) - offset) / scale]."""
    if effect == NEUTRAL:
        return values
    return undo_lag(t, without_gain_offset(_shifted(t, values, effect.delay), effect), effect.lag)


def true_pressure_input(params, p_A, p_B, t0: float = 0.0):
    """model.simulation.PressureInput from measured chamber pressures (io.bags.Series, p_A rodless, p_B rod):
    on p_A's stamps - t0 (p_B interpolated onto them, as PressureInput.from_series), each pressure turned into
    the physical one behind the reading by the file's sensor-side extensions on it (to_true)."""
    from ..io.bags import Series
    from ..model.simulation import PressureInput

    measured = PressureInput.from_series(Series(np.asarray(p_A.t, dtype=float) - t0, p_A.values, p_A.unit, p_A.topic),
                                         Series(np.asarray(p_B.t, dtype=float) - t0, p_B.values, p_B.unit, p_B.topic))
    effects = sensor_effects(params)
    a, b = effects.get("pressure_rodless", NEUTRAL), effects.get("pressure_rod", NEUTRAL)
    if a == NEUTRAL and b == NEUTRAL:
        return measured
    return PressureInput(measured.t, to_true(measured.t, measured.p_A, a), to_true(measured.t, measured.p_B, b))


def measured_view(params, t: np.ndarray, signals: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Model outputs as the rig's sensors would read them, with the parameter file's sensor extensions."""
    per_signal = sensor_effects(params)
    if not per_signal:
        return dict(signals)
    return {k: to_measured(t, np.asarray(v, dtype=float), per_signal.get(k, NEUTRAL)) for k, v in signals.items()}
