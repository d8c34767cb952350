"""seal_reference: a plain least-squares reference fit of the TU Delft seal bench, written outside refine.

For each seal type of ../shared/data/cylinder_seal_friction/friction (Zillen et al., CC0) it reads the CSV files
directly (no project code: its own resampling, filtering and differentiation), fits on the 1 and 5 bar files and
scores on the others, the measured friction being y = F_rod - A p (the data set's force balance, bore A):

    base:       y = F_c sign(v)                       + k2 v + k_x x + c_0 + c_p p
    reference:  y = (F_0 + F_p p) z(t)                + k2 v + k_x x + c_0 + c_p p

k2 >= 0 (bounded least squares); c_0 + c_p p is the measured pressure force's error (an offset and an effective-area error, as refine's shared
offset and area_rodless_error); z is the reversal transient, a first-order lag of the direction of motion,

    in travel (a presliding element):   dz/dt = |v| (sign(v) - z) / x_c      (x_c fitted on a grid)
    or in time:                         dz/dt = (sign(v) - z) / tau           (tau fitted on a grid)

the one fitting the fit files better is kept (both are printed). Everything else is linear least squares. The
held-out RMSE reduction is 1 - RMSE(reference) / RMSE(base) over the held-out files' compared samples (matching
points with |v| >= --min-speed, away from recording gaps and the files' ends). Each held-out level's friction
level is also compared with the fitted pressure law's extrapolation (a level the fit levels do not determine),
and the fixture-inertia check is made: a free mass term m a in the balance, fitted with and without the
transient (`fixture_inertia`).

    python -m shell_manipulator_sim.benchmarks seal_reference
    python -m shell_manipulator_sim.benchmarks.seal_reference [--data DIR] [--json]
"""
from __future__ import annotations

import argparse
import json
import math
import re
import sys
from pathlib import Path

import numpy as np

DESCRIPTION = "seal bench reference: least squares with a pressure-linear Coulomb level and a reversal transient"

DEFAULT_DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "cylinder_seal_friction" / "friction"
BORE = {"O-ring257": math.pi * 0.01285 ** 2}      # the data set's bore per seal type (others: 25 mm)
BORE_DEFAULT = math.pi * 0.0125 ** 2
FIT_LEVELS = (1.0, 5.0)
RATE = 100.0                 # Hz: the recordings' nominal rate
CUTOFF = 10.0                # Hz: zero-phase Butterworth, order 4 (the slow strokes lie far below)
GAP = 0.05                   # s: a longer step between samples is a recording gap
GAP_MARGIN = 0.3             # s left out on both sides of a gap
END_MARGIN = 0.5             # s left out at both ends
MIN_SPEED = 2e-3             # m/s: slower samples are not compared (the direction is uncertain near rest)
LENGTHS = np.geomspace(2e-5, 5e-3, 25)    # m: presliding lengths tried
TIMES = np.geomspace(2e-3, 1.0, 25)       # s: lag time constants tried


def _butter_zero_phase(x: np.ndarray) -> np.ndarray:
    from scipy.signal import butter, filtfilt

    b, a = butter(4, CUTOFF / (RATE / 2.0))
    return filtfilt(b, a, x)


def load_file(path: Path, bore: float, min_speed: float) -> dict:
    """One file on a uniform grid: filtered position, velocity, pressure [Pa], measured friction, compared mask."""
    raw = np.loadtxt(path)
    t, x, p, force = raw[:, 0] / 1e3, raw[:, 4] / 1e3, raw[:, 5] * 1e5, raw[:, 6]
    t, keep = np.unique(t, return_index=True)
    x, p, force = x[keep], p[keep], force[keep]
    grid = np.arange(t[0], t[-1], 1.0 / RATE)
    xs, ps, fs = (_butter_zero_phase(np.interp(grid, t, s)) for s in (x, p, force))
    v = np.gradient(xs, 1.0 / RATE)
    ok = (grid >= grid[0] + END_MARGIN) & (grid <= grid[-1] - END_MARGIN) & (np.abs(v) >= min_speed)
    for k in np.flatnonzero(np.diff(t) > GAP):
        ok &= ~((grid > t[k] - GAP_MARGIN) & (grid < t[k + 1] + GAP_MARGIN))
    return {"x": xs, "v": v, "a": np.gradient(v, 1.0 / RATE), "p": ps, "y": fs - bore * ps, "mask": ok,
            "level": float(np.median(p)) / 1e5}


def transient(v: np.ndarray, scale: float, in_travel: bool) -> np.ndarray:
    """z: the first-order lag of sign(v), advanced exactly per sample (in travel |dx| / x_c or time dt / tau)."""
    dt = 1.0 / RATE
    decay = np.exp(-np.abs(v) * dt / scale) if in_travel else np.full(v.size, math.exp(-dt / scale))
    target = np.sign(v)
    z = np.empty(v.size)
    state = 0.0
    for k in range(v.size):
        state = target[k] + (state - target[k]) * decay[k]
        z[k] = state
    return z


def _design(session: dict, z: np.ndarray | None, mass: bool = False) -> np.ndarray:
    m = session["mask"]
    v, x, p = session["v"][m], session["x"][m], session["p"][m]
    direction = np.sign(v) if z is None else z[m]
    columns = [direction] if z is None else [direction, direction * p]
    return np.column_stack([*columns, v, x, np.ones_like(v), p, *([session["a"][m]] if mass else [])])


def fixture_inertia(fit: list[dict], scale: float | None, in_travel: bool) -> dict:
    """The fixture-inertia check: a free mass m in the balance (F_rod - A p = F_f + m a), fitted without and with the
    reversal transient, and the correlation of the residual with the acceleration. On the seal bench the
    acceleration correlate is the reversal transient: without it the free mass comes out negative (the friction
    lags its sign change, which looks like a force against the acceleration), with it the mass is near 0."""
    from scipy.optimize import lsq_linear

    out = {}
    for label, sc in (("without transient", None), ("with transient", scale)):
        zs = [None if sc is None else transient(s["v"], sc, in_travel) for s in fit]
        a = np.vstack([_design(s, z, mass=True) for s, z in zip(fit, zs)])
        b = np.concatenate([s["y"][s["mask"]] for s in fit])
        coef = lsq_linear(a, b).x
        plain = np.vstack([_design(s, z) for s, z in zip(fit, zs)])
        res = b - plain @ lsq_linear(plain, b).x
        acc = np.concatenate([s["a"][s["mask"]] for s in fit])
        out[label] = {"mass_kg": float(coef[-1]), "residual_acceleration_correlation": float(np.corrcoef(res, acc)[0, 1])}
    return out


def fit_and_score(fit: list[dict], held: list[dict], scale: float | None, in_travel: bool) -> dict:
    from scipy.optimize import lsq_linear

    zs_fit = [None if scale is None else transient(s["v"], scale, in_travel) for s in fit]
    zs_held = [None if scale is None else transient(s["v"], scale, in_travel) for s in held]
    a = np.vstack([_design(s, z) for s, z in zip(fit, zs_fit)])
    b = np.concatenate([s["y"][s["mask"]] for s in fit])
    # the viscous coefficient k2 >= 0 (a friction never pushes along the motion; free, the fit would trade a
    # negative k2 against the pressure law through the files' different speeds), the rest free
    viscous = 1 if scale is None else 2
    lower = np.full(a.shape[1], -np.inf)
    lower[viscous] = 0.0
    coef = lsq_linear(a, b, bounds=(lower, np.full(a.shape[1], np.inf))).x
    fit_res = b - a @ coef
    held_res = [s["y"][s["mask"]] - _design(s, z) @ coef for s, z in zip(held, zs_held)]
    return {"coef": coef, "fit_rmse": float(np.sqrt(np.mean(fit_res ** 2))),
            "held_rmse": float(np.sqrt(np.mean(np.concatenate(held_res) ** 2))),
            "held_session_rmse": [float(np.sqrt(np.mean(r ** 2))) for r in held_res], "scale": scale,
            "in_travel": in_travel}


def best_transient(fit: list[dict], held: list[dict]) -> tuple[dict, dict]:
    """(best lag in travel, best lag in time), each the grid value with the lowest fit RMSE."""
    out = []
    for in_travel, grid in ((True, LENGTHS), (False, TIMES)):
        out.append(min((fit_and_score(fit, held, s, in_travel) for s in grid), key=lambda r: r["fit_rmse"]))
    return out[0], out[1]


def session_level(session: dict, offset: float, slope_p: float) -> float:
    """The Coulomb level of one file: half the difference of the mean friction (pressure force error removed)
    moving forward and backward, far from reversals (the last 60 % of each direction's samples by speed)."""
    m = session["mask"]
    y = session["y"][m] - offset - slope_p * session["p"][m]
    s = np.sign(session["v"][m])
    return 0.5 * (float(np.median(y[s > 0])) - float(np.median(y[s < 0])))


def run_type(seal: str, files: dict[float, Path], min_speed: float) -> dict:
    bore = BORE.get(seal, BORE_DEFAULT)
    sessions = {lvl: load_file(path, bore, min_speed) for lvl, path in sorted(files.items())}
    fit = [sessions[lvl] for lvl in FIT_LEVELS]
    held_levels = [lvl for lvl in sessions if lvl not in FIT_LEVELS]
    held = [sessions[lvl] for lvl in held_levels]
    base = fit_and_score(fit, held, None, True)
    travel, time_lag = best_transient(fit, held)
    ref = travel if travel["fit_rmse"] <= time_lag["fit_rmse"] else time_lag
    # held-out levels against the fitted pressure law (coefficients: F_0, F_p, k2, k_x, c_0, c_p)
    f0, fp, _, _, c0, cp = ref["coef"]
    extrapolation = []
    lo, hi = min(FIT_LEVELS), max(FIT_LEVELS)
    for lvl, s in zip(held_levels, held):
        measured = session_level(s, c0, cp)
        predicted = f0 + fp * float(np.median(s["p"][s["mask"]]))
        fit_levels = [session_level(f, c0, cp) for f in fit]
        spread = abs(fit_levels[1] - fit_levels[0]) or 1.0
        extrapolation.append({"level_bar": lvl, "inside_fit_range": lo <= lvl <= hi, "measured_level_N": measured,
                              "law_level_N": predicted, "off_by_N": measured - predicted,
                              "off_relative_to_fit_change": (measured - predicted) / spread})
    return {"seal": seal, "fit_levels": list(FIT_LEVELS), "held_levels": held_levels,
            "base_held_rmse": base["held_rmse"], "reference_held_rmse": ref["held_rmse"],
            "reduction_percent": 100.0 * (1.0 - ref["held_rmse"] / base["held_rmse"]),
            "base_fit_rmse": base["fit_rmse"], "reference_fit_rmse": ref["fit_rmse"],
            "transient": "presliding length" if ref["in_travel"] else "time lag",
            "transient_value": ref["scale"], "transient_unit": "m" if ref["in_travel"] else "s",
            "travel_lag": {"x_c_m": travel["scale"], "held_rmse": travel["held_rmse"]},
            "time_lag": {"tau_s": time_lag["scale"], "held_rmse": time_lag["held_rmse"]},
            "pressure_law": {"F_0_N": float(f0), "F_p_N_per_Pa": float(fp), "k2_N_s_per_m": float(ref["coef"][2]),
                             "k_x_N_per_m": float(ref["coef"][3]), "c_0_N": float(c0), "c_p_m2": float(cp)},
            "held_session_rmse": dict(zip([f"{lvl:g}bar" for lvl in held_levels],
                                          zip(base["held_session_rmse"], ref["held_session_rmse"]))),
            "levels": extrapolation, "fixture_inertia": fixture_inertia(fit, ref["scale"], ref["in_travel"])}


def seal_files(data: Path) -> dict[str, dict[float, Path]]:
    out: dict[str, dict[float, Path]] = {}
    for path in sorted(data.glob("*_*bar.csv")):
        m = re.fullmatch(r"(.+)_(\d+(?:\.\d+)?)bar", path.stem)
        if m:
            out.setdefault(m.group(1), {})[float(m.group(2))] = path
    return out


def run(quick: bool = False, data: Path = DEFAULT_DATA, min_speed: float = MIN_SPEED, out=sys.stdout) -> dict:
    if not data.is_dir():
        print(f"seal_reference: {data} not found (the shared seal data)", file=out)
        return {"skipped": str(data)}
    types = seal_files(data)
    results = {}
    print(f"{'seal':<10} {'held out':<14} {'base N':>7} {'ref N':>7} {'cut %':>6}  transient", file=out)
    for seal, files in types.items():
        if not all(lvl in files for lvl in FIT_LEVELS):
            continue
        r = run_type(seal, files, min_speed)
        results[seal] = r
        held = "+".join(f"{lvl:g}" for lvl in r["held_levels"]) + " bar"
        print(f"{seal:<10} {held:<14} {r['base_held_rmse']:7.3f} {r['reference_held_rmse']:7.3f} "
              f"{r['reduction_percent']:6.1f}  {r['transient']} {r['transient_value']:.3g} {r['transient_unit']}",
              file=out)
        fi = r["fixture_inertia"]
        print(f"{'':<10} free fixture mass {fi['without transient']['mass_kg']:+.3g} kg without the transient "
              f"(residual vs acceleration rho {fi['without transient']['residual_acceleration_correlation']:+.2f}), "
              f"{fi['with transient']['mass_kg']:+.3g} kg with it (rho "
              f"{fi['with transient']['residual_acceleration_correlation']:+.2f})", file=out)
        for lv in r["levels"]:
            if not lv["inside_fit_range"] and abs(lv["off_relative_to_fit_change"]) > 0.25:
                print(f"{'':<10} {lv['level_bar']:g} bar: friction level {lv['measured_level_N']:.2f} N, the fitted "
                      f"pressure law extrapolates {lv['law_level_N']:.2f} N (outside what 1 + 5 bar determine)",
                      file=out)
    return {"types": results}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=DESCRIPTION)
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA)
    parser.add_argument("--min-speed", type=float, default=MIN_SPEED, help="m/s")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    result = run(data=args.data, min_speed=args.min_speed, out=sys.stderr if args.json else sys.stdout)
    if args.json:
        print(json.dumps(result, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
