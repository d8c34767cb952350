"""One number per model: the compared points of a friction-force error and its noise floor.

identify-friction, refine and compare (friction sessions) report the error of a friction model on the same
samples and against the same floor, computed here:

* the conditioning: the differentiator the identification used (`differentiator_for` its method: central
  differences after the least-squares Butterworth for linear models, the tracking differentiator otherwise),
  written into the parameter file (`force_balance.differentiator`) and read back by refine and compare;
* the compared points: the matching points with |v| >= `compared_speed` (the conditioning's near-rest speed,
  the friction model's steep low-speed range, SIGN_NOISE_FACTOR velocity-noise deviations of the fit sessions,
  pooled), the same speeds on held-out sessions; the identification's speed is written into the parameter file
  (`force_balance.min_speed`);
* the noise floor: each session's recorded channels get white noise of their own level (compare/noise_floor.py
  white_noise_std), drawn from a generator seeded by the session's name (so a session has one noise draw
  whichever command replays it and whatever else is pooled with it), the session is conditioned and balanced
  again, and the RMS change of the residual on the compared points is the floor.
"""
from __future__ import annotations

import dataclasses
import math
import zlib
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from ..compare.noise_floor import NoiseFloor, effective_fraction, white_noise_std
from .names import speed_text
from .rig_terms import RigTerms

MIN_COMPARED_SHARE = 0.25     # the compared speed window keeps at least this share of the matching points
DIFFERENTIATOR_TEXT = {"central": "the least-squares Butterworth and central differences",
                       "td": "the tracking differentiator"}


def steep_speed(params) -> float:
    """Below this speed the friction model's force is a steep function of the velocity: the Stribeck term
    above 2 % of its height (for coulomb_viscous the smooth sign below 98 %)."""
    from ..model import friction as fr

    f = params.friction
    if f.model == "coulomb_viscous":
        return math.atanh(0.98) * f.dwell_velocity
    shape = f.zeta if f.zeta_reading == "stribeck_exponent" else fr.FIXED_STRIBECK_EXPONENT
    return f.v_str * math.log(50.0) ** (1.0 / shape)


def compared_speed(params, terms: RigTerms, datasets=(), noise: float | None = None,
                   model_range: bool = True) -> tuple[float, str]:
    """Slowest compared speed and why. Above the conditioning's near-rest speed, above the steep part of the
    friction model's velocity dependence (slower, the predicted force is a steep function of the velocity, so
    the conditioned velocity's small errors dominate the residual whatever the effect; on the emulated bench
    they alone would look like a 0.7 ms sensor delay), and above SIGN_NOISE_FACTOR deviations of the sessions'
    own velocity noise (where the direction of motion is known; the least squares fits these points only) --
    but never so high that fewer than MIN_COMPARED_SHARE of the matching points remain (a model whose steep
    range covers the session's speeds). `model_range` False: the parameter file's friction is another rig's,
    its Stribeck range says nothing here."""
    from .least_squares import SIGN_NOISE_FACTOR

    candidates = {"the conditioning's near-rest speed": terms.conditioning.dwell_speed}
    if model_range:
        candidates[f"the {params.friction.model} model's steep low-speed range"] = steep_speed(params)
    if noise is not None:
        candidates[f"{SIGN_NOISE_FACTOR:g} x the velocity noise {speed_text(noise, terms.motion)}"] = \
            SIGN_NOISE_FACTOR * noise
    why, speed = max(candidates.items(), key=lambda kv: kv[1])
    speeds = np.concatenate([np.abs(d.v[d.match]) for d in datasets]) if datasets else np.zeros(0)
    if speeds.size:
        share = float(np.mean(speeds >= speed))
        if share < MIN_COMPARED_SHARE:
            capped = float(np.quantile(speeds, 1.0 - MIN_COMPARED_SHARE))
            why = (f"{why} ({speed_text(speed, terms.motion)}) would leave {100 * share:.2g} % of the matching "
                   f"points: lowered to their {100 * (1 - MIN_COMPARED_SHARE):g}th speed percentile")
            speed = capped
        else:
            why = f"{why}; {100 * share:.3g} % of the matching points"
    return float(speed), why


def compared_mask(data, min_speed: float) -> np.ndarray:
    """The compared points of conditioned data: matching points with |v| >= min_speed."""
    return data.match & (np.abs(data.v) >= min_speed)


def session_seed(label: str) -> int:
    """The noise generator's seed of a session: from its name (identify/data.py session_label)."""
    from .data import session_label

    return zlib.crc32(session_label(label).encode("utf-8"))


def noise_samples(sessions: Sequence[tuple[str, Mapping]], names: Sequence[str],
                  residuals: Callable[[list[dict]], list[np.ndarray]]
                  ) -> tuple[list[np.ndarray], list[np.ndarray], list[dict[str, float]]]:
    """(residuals, noise samples, channel noise stds) per session. `sessions`: (label, recorded signals
    name -> io.bags.Series); `residuals(signals of every session)` -> each session's residual over its whole
    grid. The noise sample is residuals(signals + white noise) - residuals(signals) (module text)."""
    stds = []
    for _, signals in sessions:
        std = {}
        for n in names:
            s = white_noise_std(signals[n].values)
            std[n] = float(s) if math.isfinite(s) else 0.0
        stds.append(std)
    base = residuals([dict(s) for _, s in sessions])
    noisy = []
    for (label, signals), std in zip(sessions, stds):
        rng = np.random.default_rng(session_seed(label))
        out = dict(signals)
        for n in names:
            v = np.asarray(signals[n].values, dtype=float)
            if std[n] > 0.0:
                out[n] = dataclasses.replace(signals[n], values=v + rng.normal(0.0, std[n], v.shape))
        noisy.append(out)
    samples = [np.asarray(r, dtype=float) - b for r, b in zip(residuals(noisy), base)]
    return base, samples, stds


def floor_of(samples: Sequence[np.ndarray], masks: Sequence[np.ndarray], sources: Mapping[str, float] | None = None
             ) -> NoiseFloor:
    """The floor of the compared points `masks` (one per session) of noise samples: their RMS, the effective
    fraction weighted by the sessions' sizes."""
    parts = [s[m] for s, m in zip(samples, masks)]
    parts = [p[np.isfinite(p)] for p in parts]
    parts = [p for p in parts if p.size]
    if not parts:
        return NoiseFloor(math.nan, "none")
    x = np.concatenate(parts)
    eff = float(np.average([effective_fraction(p) for p in parts], weights=[p.size for p in parts]))
    return NoiseFloor(float(np.sqrt(np.mean(x * x))), "replay", eff, dict(sources or {}), int(x.size))


def rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(values * values))) if values.size else math.nan


def channel_sources(stds: Sequence[Mapping[str, float]]) -> dict[str, float]:
    """The channels' noise stds of several sessions: the largest of each."""
    out: dict[str, float] = {}
    for std in stds:
        for k, v in std.items():
            out[k] = max(out.get(k, 0.0), float(v))
    return out
