"""Sensor models of the emulated rig and the DAQ that samples them.

The chain for every channel, from the physical quantity q(t) (dense model output) to the recorded sample:

    sample instants  t_k = k / rate (+ jitter),  stamped t_k + daq.clock_offset  (the DAQ's own clock)
    measurement effects (model/extensions.py kind `measurement`, injected by name):
        sensor_delay        q_m(t_k) = q(t_k - delay)
        sensor_scale        q_m -> scale * q_m
        measurement_offset  q_m -> q_m + offset
    sensor:
        hub_angle           absolute encoder on hub 2: q + noise, quantised to 2 pi / 2^bits
        piston_position     laser: q + offset + noise, quantised to the resolution, clipped to the range
        pressure_*          piezo-resistive transducer: q + offset + noise, clipped to the range,
                            quantised to range / 2^adc_bits
        strain_beam*        quarter bridge V/V_ex = GF eps / (4 + 2 GF eps), amplifier (gain, offset, noise),
                            ADC (+/- range, bits), converted back with the nominal linear calibration

Noise is white Gaussian from a generator seeded by (seed, channel), so a session with and without an effect
and the same seed carries the same noise.
"""
from __future__ import annotations

import math
import zlib
from collections.abc import Mapping

import numpy as np

from ..io.bags import Series
from ..topics import load_topics
from .config import Daq, Encoder, Laser, PressureTransducer, Sensors, StrainBridge

# the sensor-side effects (delay, scale, offset of a channel) are the measurement layer's
from ..measure.transforms import (MEASUREMENT_EFFECTS, MEASUREMENT_OFFSET, NEUTRAL, SENSOR_DELAY,  # noqa: F401
                                  SENSOR_SCALE, MeasurementEffect)


def quantise(values: np.ndarray, step: float, origin: float = 0.0) -> np.ndarray:
    """Mid-tread quantiser: the nearest multiple of `step` above `origin`."""
    return origin + step * np.round((values - origin) / step)


def _stream(seed: int, channel: str, purpose: int) -> np.random.Generator:
    return np.random.default_rng([int(seed) & 0xFFFFFFFF, zlib.crc32(channel.encode()), purpose])


# ------------------------------------------------------------------------------------------ sensors
def encoder_reading(angle: np.ndarray, cfg: Encoder, rng: np.random.Generator) -> np.ndarray:
    noisy = angle + (rng.normal(0.0, cfg.noise_std, angle.shape) if cfg.noise_std > 0 else 0.0)
    return quantise(noisy, cfg.step)


def laser_reading(position: np.ndarray, cfg: Laser, rng: np.random.Generator) -> np.ndarray:
    noisy = position + cfg.offset + (rng.normal(0.0, cfg.noise_std, position.shape) if cfg.noise_std > 0 else 0.0)
    return np.clip(quantise(noisy, cfg.resolution), *cfg.measuring_range)


def pressure_reading(pressure: np.ndarray, cfg: PressureTransducer, rng: np.random.Generator) -> np.ndarray:
    noisy = pressure + cfg.offset + (rng.normal(0.0, cfg.noise_std, pressure.shape) if cfg.noise_std > 0 else 0.0)
    low, high = cfg.measuring_range
    return np.clip(quantise(np.clip(noisy, low, high), cfg.step, low), low, high)


def bridge_output(strain: np.ndarray, gauge_factor: float) -> np.ndarray:
    """Quarter-bridge output V / V_ex for a gauge strained by `strain` (exact, with its non-linearity)."""
    gs = gauge_factor * strain
    return gs / (4.0 + 2.0 * gs)


def strain_reading(strain: np.ndarray, cfg: StrainBridge, rng: np.random.Generator) -> np.ndarray:
    volts = cfg.amplifier_gain * cfg.excitation * bridge_output(strain, cfg.gauge_factor) + cfg.offset
    if cfg.noise_std > 0:
        volts = volts + rng.normal(0.0, cfg.noise_std, strain.shape)
    volts = np.clip(quantise(np.clip(volts, -cfg.adc_range, cfg.adc_range), cfg.adc_step), -cfg.adc_range,
                    cfg.adc_range)
    return volts / cfg.volts_per_strain


def sensor_for(signal: str, sensors: Sensors):
    return getattr(sensors, signal)


def read_sensor(signal: str, values: np.ndarray, sensors: Sensors, rng: np.random.Generator) -> np.ndarray:
    cfg = sensor_for(signal, sensors)
    if isinstance(cfg, Encoder):
        return encoder_reading(values, cfg, rng)
    if isinstance(cfg, Laser):
        return laser_reading(values, cfg, rng)
    if isinstance(cfg, PressureTransducer):
        return pressure_reading(values, cfg, rng)
    return strain_reading(values, cfg, rng)


def sensor_noise_std(signal: str, sensors: Sensors) -> float:
    """The configured noise as a std in the signal's own unit (before quantisation)."""
    cfg = sensor_for(signal, sensors)
    if isinstance(cfg, StrainBridge):
        return cfg.noise_std / cfg.volts_per_strain
    return cfg.noise_std


def quantisation_step(signal: str, sensors: Sensors) -> float:
    cfg = sensor_for(signal, sensors)
    if isinstance(cfg, Encoder):
        return cfg.step
    if isinstance(cfg, Laser):
        return cfg.resolution
    if isinstance(cfg, PressureTransducer):
        return cfg.step
    return cfg.adc_step / cfg.volts_per_strain


def channel_rate(signal: str, sensors: Sensors, session_rate: float) -> float:
    rate = sensor_for(signal, sensors).sample_rate
    return rate if rate > 0.0 else session_rate


# --------------------------------------------------------------------------------------------- DAQ
def sample_instants(duration: float, rate: float, daq: Daq, seed: int) -> np.ndarray:
    """Physical sample instants in [0, duration] at `rate` (with jitter, common to the channels of a rate)."""
    n = int(math.floor(duration * rate + 1e-9)) + 1
    t = np.arange(n) / rate
    if daq.sample_jitter > 0.0:
        rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, 0xDA0, int(round(rate))])
        jitter = np.clip(rng.normal(0.0, daq.sample_jitter, n), -0.4 / rate, 0.4 / rate)
        t = np.clip(t + jitter, 0.0, duration)
    return t


def measure(signal: str, t_dense: np.ndarray, values_dense: np.ndarray, sensors: Sensors, daq: Daq,
            session_rate: float, seed: int, effect: MeasurementEffect = NEUTRAL,
            duration: float | None = None) -> Series:
    """Sample one physical signal (dense, SI) through its sensor and the DAQ -> rig Series (DAQ stamps)."""
    duration = float(t_dense[-1]) if duration is None else duration
    rate = channel_rate(signal, sensors, session_rate)
    t_sample = sample_instants(duration, rate, daq, seed)
    # the physical value the sensor sees; before the start the rig was at rest in its initial state
    if effect.lag > 0.0:
        from ..measure.transforms import first_order_lag

        values_dense = first_order_lag(t_dense, values_dense, effect.lag)     # a filter or a slow transducer
    physical = np.interp(t_sample - effect.delay, t_dense, values_dense)
    physical = effect.scale * physical + effect.offset
    reading = read_sensor(signal, physical, sensors, _stream(seed, signal, 1))
    topic, spec = load_topics().signal("rig", signal)
    return Series(t_sample + daq.clock_offset, reading, spec.unit, topic.name)


def measure_all(t_dense: np.ndarray, truth: Mapping[str, np.ndarray], sensors: Sensors, daq: Daq,
                session_rate: float, seed: int, effects: Mapping[str, MeasurementEffect] | None = None,
                duration: float | None = None) -> dict[str, Series]:
    effects = effects or {}
    return {signal: measure(signal, t_dense, values, sensors, daq, session_rate, seed, effects.get(signal, NEUTRAL),
                            duration) for signal, values in truth.items()}
