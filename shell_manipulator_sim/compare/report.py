"""Comparison of a whole session: every signal both recordings have, aligned, with statistics and lag.

    report = compare_sessions(sim_series, rig_series, offset="auto", tolerance="auto", interp="linear")
    report.signals["hub_angle"]["rmse"], report.offset, report.to_dict(), report.write_csv(path)
"""
from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import DataError
from ..io.bags import Series
from .align import AlignedPair, align, check_interp, check_series
from .lag import OffsetEstimate, estimate_lag, estimate_offset
from .stats import ErrorStatistics

DEFAULT_SKIP_BEFORE = 0.2      # s, as in the seed paper (initial bearing position)
DEFAULT_MAX_LAG = 0.5          # s, lag scan range
AUTO_TOLERANCE_FACTOR = 3.0    # tolerance "auto" = this x the median sim sample interval
MAX_RESAMPLED_ROWS = 100_000_000   # rows of the one-time-base CSV (~1 h at 25 kHz)


def auto_tolerance(sim: Series) -> float | None:
    if len(sim) < 2:
        return None
    return AUTO_TOLERANCE_FACTOR * float(np.median(np.diff(sim.t)))


@dataclass
class ComparisonReport:
    """Result of compare_sessions. `signals[key]` holds count, rmse, mae, max_abs, mean, std, lag_s, the noise
    floor of the RMSE and the ratio to it (and the drop counts, unit, tolerance); `pairs[key]` the aligned
    samples; `statistics[key]` the accumulators."""

    signals: dict[str, dict]
    offset: float
    offset_source: str                       # "given" or "auto"
    interp: str
    skip_before: float
    max_lag: float
    pairs: dict[str, AlignedPair] = field(default_factory=dict)
    statistics: dict[str, ErrorStatistics] = field(default_factory=dict)
    units: dict[str, str] = field(default_factory=dict)
    offset_estimate: OffsetEstimate | None = None

    def to_dict(self) -> dict:
        out = {"offset_s": self.offset, "offset_source": self.offset_source, "interp": self.interp,
               "skip_before_s": self.skip_before, "max_lag_s": self.max_lag, "signals": self.signals}
        if self.offset_estimate is not None:
            e = self.offset_estimate
            out["offset_estimate"] = {"coarse_s": e.coarse, "lag_s": e.lag, "at_bound": e.at_bound,
                                      "signals": list(e.signals)}
        return out

    def to_json(self) -> str:
        from ..jsonio import to_json

        return to_json(self.to_dict())

    def time_base(self, rate: float | None = None) -> np.ndarray:
        """The common uniform time base [s, rig time] of `resample`: every signal's aligned span overlaps it,
        at `rate` Hz (default: the highest rig sample rate among the signals)."""
        if not self.pairs or any(len(p) < 2 for p in self.pairs.values()):
            raise DataError("no aligned samples to resample")
        start = max(float(p.t[0]) for p in self.pairs.values())
        end = min(float(p.t[-1]) for p in self.pairs.values())
        if not end > start:
            raise DataError(f"the compared signals have no common time span (latest start {start:.6f} s, "
                            f"earliest end {end:.6f} s)")
        if rate is None:
            rate = max(1.0 / float(np.median(np.diff(p.t))) for p in self.pairs.values())
        if not (rate > 0 and math.isfinite(rate)):
            raise DataError(f"resampling rate {rate!r} Hz: must be a positive number")
        n = math.floor((end - start) * rate + 1e-9) + 1
        if n > MAX_RESAMPLED_ROWS:      # a typo in the rate must not try to allocate terabytes
            raise DataError(f"resampling rate {rate:g} Hz over the common {end - start:.6g} s gives {n} rows "
                            f"(at most {MAX_RESAMPLED_ROWS}): use a lower rate")
        return start + np.arange(n) / rate

    def resample(self, rate: float | None = None) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """(t, columns): sim, rig and error of every signal linearly interpolated onto one uniform time base.

        Rows inside a gap of some signal (no aligned sample within 1.5 of its sample intervals, e.g. where
        samples were dropped) are left out, so every row holds every column."""
        t = self.time_base(rate)
        keep = np.ones(t.size, dtype=bool)
        columns: dict[str, np.ndarray] = {}
        for key, pair in self.pairs.items():
            interval = float(np.median(np.diff(pair.t)))
            j = np.clip(np.searchsorted(pair.t, t), 1, pair.t.size - 1)
            nearest = np.minimum(np.abs(t - pair.t[j - 1]), np.abs(pair.t[j] - t))
            keep &= nearest <= 1.5 * interval
            sim = np.interp(t, pair.t, pair.sim)
            rig = np.interp(t, pair.t, pair.rig)
            columns[f"{key}_sim"] = sim
            columns[f"{key}_rig"] = rig
            columns[f"{key}_error"] = sim - rig
        if keep.all():
            return t, columns
        return t[keep], {k: v[keep] for k, v in columns.items()}

    def write_csv(self, path: str | Path, rate: float | None = None) -> int:
        """CSV on one time base (see `resample`): t [s, rig], t_sim [s], then <key>_sim, <key>_rig,
        <key>_error per signal with units in the header. Written atomically; returns the number of rows."""
        t, columns = self.resample(rate)
        header = ["t [s]", "t_sim [s]"]
        for name in columns:
            key = name.rsplit("_", 1)[0]
            header.append(f"{name} [{self.units.get(key, '')}]")
        data = [t, t - self.offset, *columns.values()]
        write_text_atomic(path, lambda f: _write_table(f, header, data))
        return int(t.size)


def _write_table(f, header: list[str], columns: list[np.ndarray]) -> None:
    f.write(",".join(header) + "\n")
    # %.10g is far below sensor resolution and keeps files small; times get fixed 1e-10 s
    fmt = ",".join(["%.10f", "%.10f"] + ["%.10g"] * (len(columns) - 2))
    n = columns[0].size
    block = 4096           # rows formatted at a time (bounded memory)
    for i in range(0, n, block):
        rows = np.column_stack([c[i:i + block] for c in columns]).tolist()
        f.write("\n".join(fmt % tuple(row) for row in rows))
        f.write("\n")


def write_text_atomic(path: str | Path, write: Callable) -> None:
    """Write a text file under a temporary name beside `path`, then rename it into place."""
    path = Path(path)
    if not path.parent.is_dir():
        raise DataError(f"{path}: directory {path.parent} does not exist")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w", newline="") as f:
            write(f)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def noise_floor_of(pair: AlignedPair) -> float:
    """The RMSE the recordings' white noise alone gives sim - rig (compare/noise_floor.py white_noise_std of
    both compared series, added in quadrature; a simulation's own is ~0): an error near it is noise."""
    from .noise_floor import white_noise_std

    if len(pair) < 16:
        return math.nan
    parts = [white_noise_std(pair.rig), white_noise_std(pair.sim)]
    parts = [p for p in parts if math.isfinite(p)]
    return float(math.sqrt(sum(p * p for p in parts))) if parts else math.nan


def compare_sessions(sim: Mapping[str, Series], rig: Mapping[str, Series], offset: float | str = "auto",
                     tolerance: float | str | None = "auto", interp: str = "linear",
                     skip_before: float = DEFAULT_SKIP_BEFORE, *, max_lag: float = DEFAULT_MAX_LAG,
                     signals: Iterable[str] | None = None,
                     progress: Callable[[str], None] | None = None) -> ComparisonReport:
    """Compare every signal present in both `sim` and `rig` (or the given `signals`, which must be in both).

    offset: seconds (rig time = sim time + offset) or "auto" (estimated: first stamps, then a joint lag scan
    within +-max_lag). tolerance: seconds, None (no gap check) or "auto" (3 median sim sample intervals, per
    signal). Rig samples in the first `skip_before` seconds of the simulation are not compared. A signal
    with no sample left after alignment is a DataError naming its spans. `progress(key)` is called per signal.
    """
    check_interp(interp)
    if not (skip_before >= 0 and math.isfinite(skip_before)):
        raise DataError(f"skip_before {skip_before!r} s: must be a finite number >= 0")
    if not (max_lag > 0 and math.isfinite(max_lag)):
        raise DataError(f"max_lag {max_lag!r} s: must be a positive number")
    if signals is not None:
        keys = list(signals)
        for key in keys:
            for role, data in (("simulation", sim), ("rig", rig)):
                if key not in data:
                    raise DataError(f"signal {key}: not in the {role} data (it has {', '.join(sorted(data)) or 'none'})")
    else:
        keys = [k for k in rig if k in sim]
        if not keys:
            raise DataError(f"no signal in common: simulation has {', '.join(sorted(sim)) or 'none'}; "
                            f"rig has {', '.join(sorted(rig)) or 'none'}")
    for key in keys:
        check_series(sim[key], f"simulation {key}", strictly_increasing=True)
        check_series(rig[key], f"rig {key}")
    estimate = None
    if isinstance(offset, str):
        if offset != "auto":
            raise DataError(f"offset {offset!r}: give seconds or 'auto'")
        estimate = estimate_offset({k: sim[k] for k in keys}, {k: rig[k] for k in keys}, max_lag=max_lag,
                                   skip_before=skip_before)
        value, source = estimate.offset, "auto"
    else:
        value, source = float(offset), "given"
    report = ComparisonReport(signals={}, offset=value, offset_source=source, interp=interp,
                              skip_before=skip_before, max_lag=max_lag, offset_estimate=estimate)
    for key in keys:
        if progress is not None:
            progress(key)
        tol = auto_tolerance(sim[key]) if tolerance == "auto" else tolerance
        if isinstance(tol, str):
            raise DataError(f"tolerance {tolerance!r}: give seconds, 'auto' or none")
        pair = align(sim[key], rig[key], offset=value, tolerance=tol, interp=interp, skip_before=skip_before)
        if len(pair) == 0:
            s, r = sim[key], rig[key]
            raise DataError(
                f"signal {key}: no overlap: rig {r.topic or ''} spans [{r.t[0]:.6f}, {r.t[-1]:.6f}] s, simulation "
                f"{s.topic or ''} spans [{s.t[0] + value:.6f}, {s.t[-1] + value:.6f}] s on the rig time base "
                f"(offset {value:.6f} s, first {skip_before} s skipped, {pair.dropped_gap} samples in sim gaps)")
        stats = ErrorStatistics().update(pair.error, pair.t)
        lag = estimate_lag(pair.t, pair.sim, pair.rig, max_lag)
        entry = stats.as_dict()
        interval = float(np.median(np.diff(pair.t))) if len(pair) > 1 else 0.0
        floor = noise_floor_of(pair)
        entry.update(noise_floor=floor, noise_ratio=(entry["rmse"] / floor if floor > 0 else math.nan),
                     lag_s=lag, lag_at_bound=bool(math.isfinite(lag) and abs(lag) >= max_lag - interval),
                     unit=rig[key].unit or sim[key].unit, tolerance_s=tol, dropped_outside=pair.dropped_outside,
                     dropped_gap=pair.dropped_gap, skipped=pair.skipped, rig_samples=len(rig[key]),
                     t_start=float(pair.t[0]), t_end=float(pair.t[-1]))
        report.signals[key] = entry
        report.pairs[key] = pair
        report.statistics[key] = stats
        report.units[key] = entry["unit"]
    return report

