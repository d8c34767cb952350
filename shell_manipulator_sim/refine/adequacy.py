"""Is the residual explained? The verdict before and after every step of refine.

Per compared signal, on the fit and on the held-out data, against the session's noise floor (the session model's
`noise_floors()`: a replay of the comparison with the sensor noise, compare/noise_floor.py):

* ratio: residual RMS / noise floor (1: at the floor);
* structured share: the share of the residual variance the noise cannot account for, max(0, 1 - floor^2 / ms);
* whiteness: the residual's effective/actual sample ratio (n_eff / n, identify.uncertainty) relative to the
  noise's own (the comparison filters and integrates, so even pure noise is correlated; 1: as white as the
  noise, << 1: slow structure), and the Ljung-Box test on the residual thinned to the noise's correlation
  length (p-value; scipy);
* cross-correlation with every input variable of the session (lags within +-MAX_LAG_S), the best correlate
  and whether it is significant (|rho| > 3 / sqrt(n_eff));
* spectral peaks (diagnostics.spectral_peaks), each also as a period in time and, where the session has a speed,
  along the stroke (the median speed over the frequency): unnamed structure is reported by its best correlates
  and its peak (`structure_text`).

Verdict (worst signal decides):
* explained: every signal at its floor: the excess of its mean square over the floor's within FLOOR_SIGMA
  standard deviations of the difference of the two estimates (sqrt(2 / n_eff) of the floor's noise sample and
  of the residual's samples, in quadrature; at least FLOOR_TOLERANCE), or, where the floor is precise (>= PRECISE effective noise samples), an excess below
  MINOR of the variance that is as white as the noise (whiteness >= WHITE);
* partly explained: something was selected but structure is left: "N % of the residual variance is still
  structured, best correlate X";
* unexplained: nothing explains it (nothing selected, or the step did not reach the floor's neighbourhood).
"""
from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

FLOOR_SIGMA = 3.0           # standard deviations of the floor's estimated variance an excess must exceed
FLOOR_TOLERANCE = 0.1       # ... and at least this share of the floor's variance (its estimator's bias)
PRECISE = 200               # effective noise samples from which whiteness is judged
WHITE = 0.5
MINOR = 0.15
MAX_LAG_S = 0.05
LJUNG_BOX_LAGS = 20
NEAR_FLOOR = 1.5            # residual RMS within this factor of the floor: adequate (no implausible candidate on top)
PEAK_SHARE = 0.2            # a spectral peak with this share of the residual power is named in the verdict


def ljung_box(r: np.ndarray, lags: int = LJUNG_BOX_LAGS) -> tuple[float, float]:
    """(Q, p) of the Ljung-Box test of no autocorrelation up to `lags`."""
    from scipy.stats import chi2

    x = np.asarray(r, dtype=float) - float(np.mean(r))
    n = x.size
    lags = min(lags, max(n // 5, 1))
    denom = float(x @ x)
    if n < 10 or denom <= 0.0:
        return 0.0, 1.0
    q = 0.0
    for k in range(1, lags + 1):
        rho = float(x[k:] @ x[:-k]) / denom
        q += rho * rho / (n - k)
    q *= n * (n + 2)
    return float(q), float(chi2.sf(q, lags))


def _xcorr(r: np.ndarray, x: np.ndarray, max_lag: int) -> tuple[float, int]:
    """Largest |normalised cross-correlation| of r and x over lags -max_lag..max_lag (r(t) vs x(t - lag))."""
    a = r - r.mean()
    b = x - x.mean()
    na, nb = float(np.sqrt(a @ a)), float(np.sqrt(b @ b))
    if na == 0.0 or nb == 0.0 or a.size < 4:
        return 0.0, 0
    if max_lag <= 0:
        return float(a @ b) / (na * nb), 0
    size = 1 << int(np.ceil(np.log2(a.size + max_lag + 1)))
    c = np.fft.irfft(np.fft.rfft(a, size) * np.conj(np.fft.rfft(b, size)), size)
    lags = np.r_[c[: max_lag + 1], c[-max_lag:]] / (na * nb)
    lag_values = np.r_[np.arange(max_lag + 1), np.arange(-max_lag, 0)]
    i = int(np.argmax(np.abs(lags)))
    return float(lags[i]), int(lag_values[i])


def correlates(records, variables: list[Mapping[str, np.ndarray]], signal: str) -> dict[str, dict]:
    """Per input variable: the correlation of the residual with it (sample-weighted over the records)."""
    if not variables or any(not v for v in variables):
        return {}
    names = [n for n in variables[0] if all(n in v for v in variables)]
    out = {}
    for name in names:
        total_w, acc, lag_acc = 0.0, 0.0, 0.0
        for rec, var in zip(records, variables):
            r = rec.residual(signal)
            x = np.asarray(var[name], dtype=float)
            if x.size != r.size or r.size < 8 or not np.all(np.isfinite(x)):
                continue
            t = rec.time(signal)
            dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
            rho, lag = _xcorr(r, x, int(MAX_LAG_S / dt) if dt > 0 and name != "velocity_sign" else 0)
            acc += rho * r.size
            lag_acc += lag * dt * r.size
            total_w += r.size
        if total_w:
            out[name] = {"rho": acc / total_w, "lag_s": lag_acc / total_w}
    return out


def assess_signal(records, variables, signal: str, floor) -> dict:
    from ..compare.noise_floor import effective_fraction
    from .diagnostics import spectral_peaks

    parts = [rec.residual(signal) for rec in records if rec.residual(signal).size]
    if not parts:
        return {"rms": math.nan, "floor": floor.rms, "ratio": math.nan, "structured": math.nan}
    r = np.concatenate(parts)
    ms = float(np.mean(r * r))
    rms = math.sqrt(ms)
    floor_rms = float(floor.rms)
    ratio = rms / floor_rms if floor_rms > 0 else math.inf
    structured = max(0.0, 1.0 - floor_rms ** 2 / ms) if ms > 0 else 0.0
    eff = float(np.average([effective_fraction(p) for p in parts], weights=[p.size for p in parts]))
    noise_eff = max(float(floor.effective_fraction), 1e-6)
    whiteness = min(eff / noise_eff, 10.0)
    step = max(1, int(round(1.0 / noise_eff)))
    q, p = ljung_box(np.concatenate([x[::step] for x in parts]))
    corr = correlates(records, variables, signal)
    n_eff = eff * r.size
    significant = 3.0 / math.sqrt(max(n_eff, 1.0))
    best = max(corr, key=lambda k: abs(corr[k]["rho"])) if corr else ""
    floor_n_eff = max(float(floor.effective_fraction) * max(int(floor.samples), 1), 1.0)
    # both mean squares are estimates: the floor's of its noise sample (sqrt(2 / n_eff) of its variance), the
    # residual's of its own samples (a residual of pure noise scatters about the floor by sqrt(2 / n_eff) too)
    excess = ms / floor_rms ** 2 - 1.0 if floor_rms > 0 else math.inf
    spread = math.sqrt(2.0 / floor_n_eff + 2.0 / max(n_eff, 1.0))
    significance = excess / max(FLOOR_SIGMA * spread, FLOOR_TOLERANCE)
    peaks = spectral_peaks(records, signal)
    speed = _median_speed(variables)
    for peak in peaks:
        f = peak["frequency_hz"]
        peak["period_s"] = 1.0 / f if f > 0 else math.inf
        peak["position_period_m"] = speed / f if f > 0 and math.isfinite(speed) else math.nan
    return {"rms": rms, "floor": floor_rms, "floor_method": floor.method, "ratio": ratio, "structured": structured,
            "floor_effective_samples": floor_n_eff, "excess_significance": significance,
            "effective_fraction": eff, "noise_effective_fraction": float(floor.effective_fraction),
            "whiteness": whiteness, "ljung_box_q": q, "ljung_box_p": p,
            "correlates": corr, "best_correlate": best, "best_rho": corr[best]["rho"] if best else 0.0,
            "best_correlate_significant": bool(best and abs(corr[best]["rho"]) > significant),
            "peaks": peaks}


def _median_speed(variables) -> float:
    speeds = [np.abs(np.asarray(v["speed"] if "speed" in v else v["velocity"], dtype=float))
              for v in variables or () if "speed" in v or "velocity" in v]
    speeds = [s for s in speeds if s.size]
    return float(np.median(np.concatenate(speeds))) if speeds else math.nan


def peak_text(peak: Mapping) -> str:
    """'spectral peak at 0.33 Hz (N % of the power): period 3.0 s in time, 36 mm along the stroke'."""
    text = (f"spectral peak at {peak['frequency_hz']:.3g} Hz ({100 * peak['power_fraction']:.0f} % of the power): "
            f"period {peak.get('period_s', math.inf):.3g} s in time")
    lam = peak.get("position_period_m", math.nan)
    if math.isfinite(lam):
        text += f", {1e3 * lam:.3g} mm along the stroke at the median speed"
    return text


def structure_text(records, variables, signal: str) -> str:
    """Unnamed structure described by what it follows: the best correlates (|rho|, up to three) and the strongest
    spectral peak as a period in time and along the stroke."""
    from .diagnostics import spectral_peaks

    corr = correlates(records, variables, signal)
    best = sorted(corr, key=lambda k: -abs(corr[k]["rho"]))[:3]
    parts = []
    if best:
        parts.append("best correlates " + ", ".join(f"{k} (rho {corr[k]['rho']:+.2f})" for k in best))
    peaks = spectral_peaks(records, signal)
    if peaks:
        speed = _median_speed(variables)
        p = dict(peaks[0])
        p["period_s"] = 1.0 / p["frequency_hz"] if p["frequency_hz"] > 0 else math.inf
        p["position_period_m"] = speed / p["frequency_hz"] if p["frequency_hz"] > 0 else math.nan
        parts.append(peak_text(p))
    return "; ".join(parts) or "no correlate or spectral peak stands out"


def noise_like(entry: Mapping) -> bool:
    """At the floor: the excess of the mean square over the floor's within the two estimates' uncertainty (or at
    most FLOOR_TOLERANCE of it); or, where the floor is precise enough to judge a correlation (PRECISE effective
    noise samples), a small excess (less than MINOR of the variance) that is as white as the noise: the floor
    estimate a few per cent low, not structure."""
    if entry["excess_significance"] <= 1.0:
        return True
    return (entry["floor_effective_samples"] >= PRECISE and entry["whiteness"] >= WHITE
            and entry["structured"] <= MINOR)


def assess(records, variables, signals, floors: Mapping) -> dict:
    """{signal: assessment} (module text)."""
    return {s: assess_signal(records, variables, s, floors[s]) for s in signals}


def adequate(assessment: Mapping[str, dict]) -> bool:
    """The current model is adequate: every signal at its floor (noise_like) or within NEAR_FLOOR times it. An
    implausible candidate is never selected on top of an adequate model (what it gains is a fit of little)."""
    return bool(assessment) and all(noise_like(e) or e["ratio"] <= NEAR_FLOOR for e in assessment.values())


def verdict(assessment: Mapping[str, dict], selected: bool) -> dict:
    """The verdict over the signals (module text), with its one-line text."""
    if not assessment:
        return {"verdict": "unexplained", "text": "unexplained: no compared signal"}
    worst = max(assessment, key=lambda s: (assessment[s]["structured"], assessment[s]["ratio"]))
    w = assessment[worst]
    if all(noise_like(e) for e in assessment.values()):
        ratios = ", ".join(f"{s} {e['ratio']:.2f}x" for s, e in assessment.items())
        return {"verdict": "explained", "signal": worst, "structured": w["structured"],
                "text": f"explained: the residual is at the noise floor ({ratios}) and as white as the noise"}
    share = 100.0 * w["structured"]
    corr = w.get("best_correlate", "")
    corr_text = (f", best correlate {corr} (rho {w['best_rho']:+.2f})" if corr else "")
    strong = [p for p in w.get("peaks", []) if p.get("power_fraction", 0.0) >= PEAK_SHARE]
    corr_text += f"; {peak_text(strong[0])}" if strong else ""
    detail = f"{share:.0f} % of the residual variance of {worst} is structured ({w['ratio']:.3g}x the noise floor{corr_text})"
    if selected:
        return {"verdict": "partly explained", "signal": worst, "structured": w["structured"],
                "best_correlate": corr,
                "text": f"partly explained: {share:.0f} % of the residual variance of {worst} is still structured "
                        f"({w['ratio']:.3g}x the noise floor{corr_text})"}
    return {"verdict": "unexplained", "signal": worst, "structured": w["structured"], "best_correlate": corr,
            "text": f"unexplained: {detail}"}


def summary_line(assessment: Mapping[str, dict]) -> str:
    parts = []
    for s, e in assessment.items():
        parts.append(f"{s} {e['rms']:.4g} ({e['ratio']:.3g}x floor {e['floor']:.3g}, {100 * e['structured']:.0f} % "
                     f"structured, whiteness {e['whiteness']:.2f}, Ljung-Box p {e['ljung_box_p']:.2g})")
    return "; ".join(parts)
