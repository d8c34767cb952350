"""The noise floor of an error: how much of an RMSE the sensors' noise alone would give.

An error report says "13.7 N held out"; this module says how much of it is noise, so the report can add
"(noise floor 12.9 N)". Three estimators, all pure numpy/scipy:

* `white_noise_std(values)`: the std of the white noise on one sampled channel, from its high-frequency part
  (differences of order k cancel a smooth signal; the variance of the k-th difference of white noise is
  C(2k, k) sigma^2). Robust to the signal's transients (differences far beyond the typical ones are left
  out). Quantisation counts as noise (a reading that never changes has none). White noise only: noise whose
  power lies at lower frequencies (a drive's force ripple, a controller's) is underestimated; there the
  band-limited split with a cutoff above the physics is the estimate.
* `sensor_noise_std(values)`: the same plus the rounding error of a quantised reading (an encoder count, a
  laser's resolution) that the noise does not dither.
* `band_limited_floor(values, rate, cutoff)`: the white-noise std behind a residual (or a raw measured
  signal) from its band above `cutoff`, extended to the whole band: for a raw force measured at 1 kHz whose
  physics lives below 20 Hz, the part above 20 Hz is noise. (The band-limited vs raw split of identify.)
* `replay_floor(pipeline, signals, stds)`: a replay with the session's sensor noise: white noise of the given
  std (e.g. from `white_noise_std` of each raw channel) added to the raw channels, pushed through the same
  pipeline that turns raw channels into the compared signal (filters, differentiators, force balance, a
  model replay driven by measured inputs), minus the pipeline's output without it. Its RMS is what the
  noise alone contributes to the compared signal's error, with the pipeline's filtering and its
  correlation in time (`NoiseFloor.effective_fraction`, used to judge a residual's whiteness).

    from shell_manipulator_sim.compare.noise_floor import white_noise_std, replay_floor, band_limited_floor
    stds = {k: white_noise_std(v) for k, v in raw.items()}
    floor = replay_floor(lambda s: force_balance(condition(s)), raw, stds)     # NoiseFloor
    print(f"RMSE {rmse:.3g} N (noise floor {floor.rms:.3g} N, {rmse / floor.rms:.1f}x)")

A residual at its floor (ratio ~1, as white as the floor's own noise) is explained; far above it, structure
is left (refine/adequacy.py turns that into a verdict).
"""
from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

# variance of the k-th difference of unit white noise: C(2k, k)
_DIFFERENCE_GAIN = {1: 2.0, 2: 6.0, 3: 20.0, 4: 70.0}
MAX_STEP_DIVISOR = 20         # a quantised reading moves at most this many steps between its closest values
TRIM_SIGMAS = 5.0             # differences beyond this many robust standard deviations are signal transients


@dataclass(frozen=True)
class NoiseFloor:
    """The RMS the noise alone gives a compared signal, and how correlated that noise is in time."""

    rms: float
    method: str                                   # "replay", "high-frequency" or "given"
    effective_fraction: float = 1.0               # n_eff / n of the noise sample (1: white)
    sources: Mapping[str, float] = field(default_factory=dict)   # channel -> white-noise std put in
    samples: int = 0

    def ratio(self, rmse: float) -> float:
        """rmse / floor (inf for a zero floor and a non-zero error)."""
        if self.rms > 0.0:
            return float(rmse) / self.rms
        return math.inf if rmse > 0.0 else 1.0

    def to_json(self) -> dict:
        return {"rms": self.rms, "method": self.method, "effective_fraction": self.effective_fraction,
                "sources": dict(self.sources), "samples": self.samples}


def white_noise_std(values, order: int = 2) -> float:
    """Std of the white noise on a uniformly sampled channel, from its order-`order` differences (module text).
    The signal's transients are differences beyond TRIM_SIGMAS robust standard deviations (the median of the
    non-zero |differences|: a held or quantised reading's many zero differences do not make its steps look
    like outliers); they are left out. 0 for a constant channel; NaN for fewer than order + 8 samples."""
    x = np.asarray(values, dtype=float)
    if order not in _DIFFERENCE_GAIN:
        raise ValueError(f"order must be one of {sorted(_DIFFERENCE_GAIN)}, got {order}")
    if x.size < order + 8:
        return math.nan
    d = np.diff(x, n=order)
    d = d[np.isfinite(d)]
    nonzero = np.abs(d[d != 0.0])
    if nonzero.size == 0:
        return 0.0 if d.size else math.nan
    limit = TRIM_SIGMAS * 1.4826 * float(np.median(nonzero))
    kept = d[np.abs(d) <= limit]
    return float(np.sqrt(np.mean(kept * kept) / _DIFFERENCE_GAIN[order]))


def quantisation_step(values, tolerance: float = 0.05) -> float:
    """The step of a quantised reading (an encoder's count, an ADC's LSB): the smallest spacing of its distinct
    values when (nearly) every spacing is a whole multiple of it; 0 when the values lie on no such grid."""
    x = np.unique(np.asarray(values, dtype=float)[np.isfinite(values)])
    if x.size < 3:
        return 0.0
    gaps = np.diff(x)
    smallest = float(gaps.min())
    if not smallest > 0.0:
        return 0.0
    # a reading moving several steps per sample has no two values one step apart: try fractions of the
    # smallest spacing, the coarsest grid that fits every spacing is the step
    for n in range(1, MAX_STEP_DIVISOR + 1):
        step = smallest / n
        multiples = gaps / step
        if float(np.mean(np.abs(multiples - np.round(multiples)) <= tolerance)) >= 0.95:
            return step
    return 0.0


def sensor_noise_std(values) -> float:
    """The reading error of a sensor channel: its white noise (white_noise_std), and at least the rounding error
    of a quantised reading (step / sqrt(12)): a slow or resting reading keeps its rounding error, which its
    differences cannot see (they see it only while the reading moves), and a comparison does."""
    white = white_noise_std(values)
    step = quantisation_step(values)
    if step > 0.0 and math.isfinite(white):
        return max(white, step / math.sqrt(12.0))
    return white


def band_limited_floor(values, rate_hz: float, cutoff_hz: float, order: int = 4) -> float:
    """White-noise std behind `values` from their band above `cutoff_hz` (zero-phase Butterworth split),
    extended to the whole band [0, rate/2]. The signal's own content must lie below the cutoff."""
    from scipy import signal

    x = np.asarray(values, dtype=float)
    nyquist = 0.5 * float(rate_hz)
    if not 0.0 < cutoff_hz < nyquist:
        raise ValueError(f"cutoff {cutoff_hz:g} Hz must lie in (0, {nyquist:g}) Hz (half the sample rate)")
    if x.size < 64:
        return math.nan
    sos = signal.butter(order, cutoff_hz, fs=rate_hz, output="sos")
    high = x - signal.sosfiltfilt(sos, x, padlen=min(x.size - 1, 3 * (2 * len(sos) + 1) * 4))
    # a zero-phase filter's power response is |H|^2 twice over: integrate what the high part keeps of white noise
    w, h = signal.sosfreqz(sos, worN=4096, fs=rate_hz)
    kept = float(np.mean((1.0 - np.abs(h) ** 2) ** 2))
    return float(np.sqrt(np.mean(high * high) / max(kept, 1e-12)))


def effective_fraction(noise) -> float:
    """n_eff / n of a sample (identify.uncertainty.effective_sample_count): 1 for white noise, lower when
    filtering correlates it."""
    from ..numerics import effective_sample_count

    x = np.asarray(noise, dtype=float)
    if x.size < 3:
        return 1.0
    return float(effective_sample_count(x)) / x.size


def replay_floor(pipeline: Callable[[dict[str, np.ndarray]], np.ndarray],
                 signals: Mapping[str, np.ndarray], stds: Mapping[str, float], seed: int = 0,
                 baseline: np.ndarray | None = None) -> tuple[NoiseFloor, np.ndarray]:
    """(floor, noise sample): pipeline(signals + white noise of `stds`) - pipeline(signals) (module text).
    `baseline` is pipeline(signals) when the caller has it already. The sample keeps the pipeline output's
    shape (non-finite entries, e.g. outside a filter's valid part, count in neither the RMS nor n_eff)."""
    rng = np.random.default_rng(seed)
    noisy = {}
    for key, values in signals.items():
        v = np.asarray(values, dtype=float)
        std = float(stds.get(key, 0.0) or 0.0)
        noisy[key] = v + rng.normal(0.0, std, v.shape) if std > 0.0 and math.isfinite(std) else v
    base = np.asarray(pipeline(dict(signals)) if baseline is None else baseline, dtype=float)
    sample = np.asarray(pipeline(noisy), dtype=float) - base
    finite = sample[np.isfinite(sample)]
    rms = float(np.sqrt(np.mean(finite * finite))) if finite.size else math.nan
    return (NoiseFloor(rms, "replay", effective_fraction(finite), {k: float(stds[k]) for k in stds},
                       int(finite.size)), sample)


def combined(floors: list[NoiseFloor], method: str | None = None) -> NoiseFloor:
    """Independent noise contributions to one signal (e.g. its own sensor noise and a replay's drift):
    RMS values add in quadrature; the effective fraction is the variance-weighted one."""
    floors = [f for f in floors if math.isfinite(f.rms)]
    if not floors:
        return NoiseFloor(math.nan, method or "none")
    var = sum(f.rms ** 2 for f in floors)
    frac = sum(f.rms ** 2 * f.effective_fraction for f in floors) / var if var > 0 else 1.0
    sources: dict[str, float] = {}
    for f in floors:
        sources.update(f.sources)
    return NoiseFloor(math.sqrt(var), method or "+".join(dict.fromkeys(f.method for f in floors)), frac, sources,
                      max(f.samples for f in floors))
