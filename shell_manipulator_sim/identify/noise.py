"""How much of an identification's force error is measurement noise (compare/noise_floor.py's estimators).

Two floors beside the fit's RMSE:

* the replay floor of the compared (conditioned) force: every raw channel the force balance reads (position,
  pressures, measured forces) gets white noise of its own std (white_noise_std of the recorded channel: its
  high-frequency part, quantisation included), the record is conditioned and balanced again with the fitted
  parameters, and the RMS change of the residual is what the noise alone gives the compared force -- through the
  Butterworth, the differentiator, the inertia term and the friction model's response to velocity noise;
* the band-limited vs raw split: the same residual against the unfiltered force channels (the raw force
  balance), and its floor, the raw channels' noise. A raw-force RMSE far above the conditioned one but near its
  own floor says the difference is measurement noise above the conditioning's band, not a missing effect.

    floors = identification_noise(signals_by_session, labels, terms, problem, u, differentiator, rate, masks)
    floors["conditioned"]["rms"], floors["raw"]["rmse"], floors["raw"]["floor"]
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from ..compare.noise_floor import white_noise_std
from ..io.bags import Series
from .data import condition, pool, required_signals
from .rig_terms import RigTerms


def channel_noise(signals: Mapping[str, Series], names: Sequence[str]) -> dict[str, float]:
    """White-noise std of each raw channel (its own unit, SI)."""
    out = {}
    for name in names:
        std = white_noise_std(signals[name].values)
        out[name] = float(std) if np.isfinite(std) else 0.0
    return out


def _residuals(sessions: list[Mapping[str, Series]], labels: list[str], terms: RigTerms, problem, u: np.ndarray,
               differentiator: str, rate: float, filter_forces: bool | None = None) -> list[np.ndarray]:
    """Measured - model friction over each session's grid, the sessions conditioned afresh and pooled (the
    friction states restart at each session, so a session's residual does not depend on the others)."""
    from .batch import prepare_inputs, simulate_force

    data = pool([condition(s, terms, label, differentiator, rate, filter_forces=filter_forces)
                 for s, label in zip(sessions, labels)])
    fps, coefs, _ = problem.vectors(np.atleast_2d(u))
    inputs = prepare_inputs(data, fps[0], problem.balance_names)
    r = inputs.measured(coefs[0]) - simulate_force(fps[0], inputs)
    index = data.session_index()
    return [r[index == i] for i in range(len(sessions))]


def identification_noise(sessions: list[Mapping[str, Series]], labels: list[str], terms: RigTerms, problem,
                         u: np.ndarray, differentiator: str, rate: float, masks: Sequence[np.ndarray]) -> dict:
    """The fit's residual with its replay floor on the compared points `masks` (one per session, over its grid:
    identify/compared.py), and the raw-force residual with the raw channels' floor (module text). Sessions as
    read from the bags (rig signal -> Series), in the order they were pooled."""
    from .compared import channel_sources, floor_of, noise_samples, rms

    names = required_signals(terms)
    out = {"method": "each channel's white noise (white_noise_std) replayed through conditioning and force balance"}
    residuals = {}
    for key, raw in (("conditioned", False), ("raw", True)):
        def pipeline(signals: list[dict], raw=raw) -> list[np.ndarray]:
            return _residuals(signals, labels, terms, problem, u, differentiator, rate,
                              filter_forces=False if raw else None)

        base, samples, stds = noise_samples(list(zip(labels, sessions)), names, pipeline)
        if key == "conditioned":
            out["channels"] = {n: float(np.sqrt(np.mean([std[n] ** 2 for std in stds]))) for n in names}
        floor = floor_of(samples, masks, channel_sources(stds))
        residual = np.concatenate([b[m] for b, m in zip(base, masks)])
        residuals[key] = residual
        rmse = rms(residual)
        out[key] = {"rmse": rmse, "floor": floor.rms, "ratio": floor.ratio(rmse),
                    "effective_fraction": floor.effective_fraction, "points": int(residual.size)}
    # the part of the raw residual the conditioned comparison leaves out: the force channels above the band
    above = residuals["raw"] - residuals["conditioned"]
    out["raw"]["above_band"] = float(np.sqrt(np.mean(above ** 2))) if above.size else float("nan")
    return out


def noise_text(noise: dict, force_unit: str = "N") -> list[str]:
    """Two lines for a report: the conditioned RMSE against its floor, the band-limited vs raw split."""
    c, r = noise["conditioned"], noise["raw"]

    def share(e):
        return f"{100 * min(e['floor'] ** 2 / e['rmse'] ** 2, 1.0):.0f} % of its square" if e["rmse"] > 0 else "-"

    return [f"noise floor {c['floor']:.4g} {force_unit}: the RMSE {c['rmse']:.4g} {force_unit} of the compared "
            f"(filtered) force is {c['ratio']:.2g}x it, noise {share(c)} ({noise['method']})",
            f"against the unfiltered force channels: RMSE {r['rmse']:.4g} {force_unit}; {r['above_band']:.4g} "
            f"{force_unit} of it lies above the conditioning band (not compared), white sensor noise "
            f"{r['floor']:.4g} {force_unit} ({share(r)})"]
