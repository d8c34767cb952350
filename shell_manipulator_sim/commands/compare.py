"""`shell-manipulator compare RIG_BAG (--sim BAG | --simulate)`: simulation against a rig recording.

Per signal: RMSE, MAE, max |error|, mean, std (error = sim - rig) and lag, on the rig's header stamps after
the offset and tolerance rules of compare/align.py. Outputs (CSV on one time base, figures) are written under
temporary names and renamed into place only when everything has succeeded.
"""
from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

from ._common import add_params_options, emit_json, format_table

HELP = "compare a simulation (a sim bag, or a run driven by the rig's pressures) with a rig bag"

# the defaults of compare.report (repeated here so that building the parser imports nothing heavy; a test
# checks that they agree)
DEFAULT_SKIP_BEFORE = 0.2
DEFAULT_MAX_LAG = 0.5


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from ..progress import add_quiet_option

    parser.add_argument("rig_bag", metavar="RIG_BAG", help="rig recording (rosbag2 with /rig/... topics)")
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--sim", metavar="BAG", help="simulation bag (/sim/... topics)")
    source.add_argument("--simulate", action="store_true",
                        help="run the model driven by the rig bag's measured chamber pressures")
    add_params_options(parser)
    parser.add_argument("--offset", default=None, metavar="SECONDS|auto",
                        help="rig time = sim time + offset; 'auto' estimates it (first stamps, then a lag scan) "
                             "(default: 0 with --simulate and with a sim bag stamped on the rig's time base, as "
                             "`simulate --pressures` writes it; otherwise auto)")
    parser.add_argument("--tolerance", default="auto", metavar="SECONDS|auto|none",
                        help="drop rig samples farther than this from every sim sample (default auto: 3 median "
                             "sim sample intervals)")
    parser.add_argument("--interp", choices=("linear", "nearest"), default="linear",
                        help="simulation at the rig stamps: linear interpolation or the nearest sample")
    parser.add_argument("--skip-before", type=float, default=DEFAULT_SKIP_BEFORE, metavar="S",
                        help=f"do not compare the first S seconds of the simulation (default {DEFAULT_SKIP_BEFORE}, "
                             "as in the seed paper)")
    parser.add_argument("--max-lag", type=float, default=DEFAULT_MAX_LAG, metavar="S",
                        help=f"lag / auto-offset search range +-S (default {DEFAULT_MAX_LAG})")
    parser.add_argument("--signals", metavar="KEY,...", help="compare only these signals (default: all in both)")
    parser.add_argument("--csv", metavar="FILE", help="write sim, rig and error of every signal on one time base")
    parser.add_argument("--csv-rate", type=float, metavar="HZ", help="CSV time base rate (default: highest rig rate)")
    parser.add_argument("--plots", metavar="DIR", help="write figures (after the seed paper's Figs. 13-19) into DIR")
    parser.add_argument("--rig-terms", metavar="NAME|FILE",
                        help="friction sessions: the force-balance rig terms (default: the parameter file's "
                             "force_balance.rig_terms, else shell_cylinder)")
    parser.add_argument("--json", action="store_true", help="print the result as one JSON object (last line)")
    add_quiet_option(parser)


def _parse_offset(text: str | None, simulate: bool):
    from ..errors import UserError

    if text is None:
        return 0.0 if simulate else "auto"
    if text.strip().lower() == "auto":
        return "auto"
    try:
        value = float(text)
    except ValueError:
        raise UserError(f"--offset {text!r}: give seconds or 'auto'") from None
    if not math.isfinite(value):
        raise UserError(f"--offset {text!r}: must be finite")
    return value


def _parse_tolerance(text: str):
    from ..errors import UserError

    low = text.strip().lower()
    if low == "auto":
        return "auto"
    if low == "none":
        return None
    try:
        value = float(text)
    except ValueError:
        raise UserError(f"--tolerance {text!r}: give seconds, 'auto' or 'none'") from None
    if not (value >= 0 and math.isfinite(value)):
        raise UserError(f"--tolerance {text!r}: must be a finite number >= 0")
    return value


def _check_nan(path, nan_samples: dict, catalog, namespace: str, keys) -> None:
    from ..errors import DataError

    for key in keys:
        if key in nan_samples:
            count, first = nan_samples[key]
            topic, _ = catalog.signal(namespace, key)
            raise DataError(f"{path}: {topic.name}: signal {key} has {count} NaN samples (first at t = {first:.6f} s)")


def _read(path, namespace: str, bar, what: str) -> tuple[dict, dict, dict]:
    from ..io.fastread import read_signals_fast

    nan_samples: dict = {}
    stats: dict = {}
    bar.set_description(f"read {what}")
    series = read_signals_fast(path, namespace, progress=bar.update, stats=stats, nan_samples=nan_samples)
    return series, nan_samples, stats


def _simulate(args, rig: dict, params) -> tuple[dict, dict]:
    """Run the model pressure-driven by the rig's chamber pressures; sim series on the rig time base."""
    from ..errors import UserError
    from ..io.bags import Series

    try:
        from ..model.simulation import simulate
    except ImportError as exc:
        raise UserError(f"--simulate: the model is not available ({exc}); give --sim BAG instead") from None
    missing = [k for k in ("pressure_rodless", "pressure_rod") if k not in rig]
    if missing:
        raise UserError(f"{args.rig_bag}: --simulate needs the measured chamber pressures; missing "
                        f"{', '.join('rig.' + k for k in missing)}")
    p_a, p_b = rig["pressure_rodless"], rig["pressure_rod"]
    from ..io.fastread import check_input_series

    for key, series in (("pressure_rodless", p_a), ("pressure_rod", p_b)):   # they drive the model
        check_input_series(args.rig_bag, key, series, strictly_increasing=True)
    from ..measure.replay import replay_pressures
    from ..measure.transforms import measured_view, sensor_effects

    # the shared time-origin rule (model.replay): model time 0 where both pressures are first measured, the
    # outputs stamped back on the rig's time base. An extended parameter file's sensor-side extensions: the
    # readings undone on the driving pressures, and the model outputs read as the rig's sensors would record
    # them (as refine compared them)
    started = time.perf_counter()
    replay = replay_pressures(params, p_a, p_b, where=str(args.rig_bag))
    result, t0 = replay.result, replay.t0
    view = measured_view(params, result.t, result.signals)
    sim = {}
    for key in result.signals:
        s = result.series(key)
        sim[key] = Series(s.t + t0, view[key], s.unit, s.topic)
    info = {"t0_s": t0, "duration_s": replay.t1 - t0, "wall_time_s": time.perf_counter() - started,
            "sensor_extensions": sorted(sensor_effects(params)),
            **{k: v for k, v in result.stats.items() if isinstance(v, (int, float))}}
    return sim, info


def _friction_session(path) -> bool:
    """A piston position (or shaft angle) with pressures or forces and no hub angle (refine's guess)."""
    from ..errors import BagError
    from ..refine.session import FRICTION, detect_kind

    try:
        return detect_kind(path) == FRICTION
    except BagError:
        return False


def _compare_friction(args: argparse.Namespace, params, started: float) -> int:
    """A friction session: the friction force of the force balance against the parameter file's friction
    model over the measured motion (refine/friction_errors.py: refine's "before" and identify-friction's
    numbers on the same points)."""
    from ..errors import UserError
    from ..refine.friction_errors import friction_comparison

    unused = [flag for flag, used in (("--sim", args.sim), ("--csv", args.csv), ("--plots", args.plots),
                                      ("--signals", args.signals), ("--offset", args.offset)) if used]
    if unused:
        raise UserError(f"{args.rig_bag} is a friction session: {', '.join(unused)} apply to luffing sessions")
    result = friction_comparison(args.rig_bag, params, args.rig_terms)
    result.update(rig_bag=str(args.rig_bag), sim_bag=None, simulate=True, wall_time_s=time.perf_counter() - started)
    if args.json:
        emit_json(result)
        return 0
    print(f"friction session: {result['plan']}")
    rows = []
    for key, s in result["signals"].items():
        ratio = s["noise_ratio"]
        rows.append((key, s["unit"], s["count"], s["rmse"], s["noise_floor"],
                     f"{ratio:.3g}x" if math.isfinite(ratio) else "-", s["mae"], s["max_abs"], s["mean"], s["std"]))
    print(format_table(("signal", "unit", "count", "rmse", "noise floor", "rmse/floor", "mae", "max_abs", "mean",
                        "std"), rows))
    print("error = model - measured friction force on the compared points; noise floor: each channel's white "
          "noise replayed through conditioning and force balance (identify-friction's and refine's floor)")
    for note in result["notes"]:
        print(f"note: {note}")
    return 0


def run(args: argparse.Namespace) -> int:
    from ..compare import compare_sessions
    from ..errors import UserError
    from ..io.bags import bag_contents
    from ..progress import progress_bar
    from ._common import StagedOutputs, check_output
    from ..topics import load_topics

    started = time.perf_counter()
    catalog = load_topics()
    offset = _parse_offset(args.offset, args.simulate)
    tolerance = _parse_tolerance(args.tolerance)
    if not (args.skip_before >= 0 and math.isfinite(args.skip_before)):
        raise UserError(f"--skip-before {args.skip_before}: must be a finite number >= 0")
    if not (args.max_lag > 0 and math.isfinite(args.max_lag)):
        raise UserError(f"--max-lag {args.max_lag}: must be a positive number")
    if args.csv_rate is not None and not (args.csv_rate > 0 and math.isfinite(args.csv_rate)):
        raise UserError(f"--csv-rate {args.csv_rate}: must be a positive number")
    csv_path = check_output("--csv", args.csv, "file") if args.csv else None
    if args.plots:
        check_output("--plots", args.plots, "directory")
    signals = [s.strip() for s in args.signals.split(",") if s.strip()] if args.signals else None
    if signals:
        for key in signals:
            if not catalog.has_signal("rig", key):
                raise UserError(f"--signals: {key} is not a rig signal in msg_configs")

    params = None
    if args.simulate or args.plots or args.params or args.overrides:
        from ._common import load_params_from_args

        params = load_params_from_args(args)

    if args.simulate and _friction_session(args.rig_bag):
        return _compare_friction(args, params, started)
    total = sum(c for _, c in bag_contents(args.rig_bag).topics.values())
    offset_note = ""
    if args.sim:
        from ..measure.replay import RIG_TIME_BASE, TIME_BASE_KEY

        sim_contents = bag_contents(args.sim)
        total += sum(c for _, c in sim_contents.topics.values())
        if args.offset is None and sim_contents.custom.get(TIME_BASE_KEY) == RIG_TIME_BASE:
            offset = 0.0        # simulate --pressures: already on the rig's time base
            offset_note = "the sim bag is stamped on the rig's time base"
    quiet = args.quiet
    read_started = time.perf_counter()
    messages: dict[str, int] = {}
    with progress_bar(total=total, desc="read", unit="msg", quiet=quiet) as bar:
        rig, rig_nan, rig_stats = _read(args.rig_bag, "rig", bar, "rig")
        messages["rig"] = rig_stats.get("messages", 0)
        if not rig:
            topics = ", ".join(sorted(bag_contents(args.rig_bag).topics)) or "none"
            raise UserError(f"{args.rig_bag}: no rig signals (topics: {topics})")
        simulate_info = None
        if args.sim:
            sim, sim_nan, sim_stats = _read(args.sim, "sim", bar, "sim")
            messages["sim"] = sim_stats.get("messages", 0)
            if not sim:
                topics = ", ".join(sorted(bag_contents(args.sim).topics)) or "none"
                raise UserError(f"{args.sim}: no simulation signals (topics: {topics})")
        else:
            sim_nan = {}
    read_s = time.perf_counter() - read_started
    inputs: list[str] = []
    if offset_note:
        inputs = ["pressure_rodless", "pressure_rod"]   # they drove the sim bag's run: not compared
    if args.simulate:
        _check_nan(args.rig_bag, rig_nan, catalog, "rig", ["pressure_rodless", "pressure_rod"])
        sim, simulate_info = _simulate(args, rig, params)
        inputs = ["pressure_rodless", "pressure_rod"]   # the model is driven by them: not compared
    keys = signals if signals is not None else [k for k in rig if k in sim and k not in inputs]
    if not keys:
        raise UserError(f"no signal in common to compare: {args.rig_bag} has {', '.join(sorted(rig))}; the "
                        f"simulation has {', '.join(sorted(sim)) or 'none'}")
    _check_nan(args.rig_bag, rig_nan, catalog, "rig", keys)
    if args.sim:
        _check_nan(args.sim, sim_nan, catalog, "sim", keys)
    # the alignment's own rules (rig stamps may repeat, sim stamps increase), checked here to name the bag
    from ..io.fastread import check_input_series

    for key in keys:
        if key in rig:
            check_input_series(args.rig_bag, key, rig[key])
        if args.sim and key in sim:
            check_input_series(args.sim, key, sim[key], strictly_increasing=True)

    with progress_bar(total=len(keys), desc="compare", unit="signal", quiet=quiet) as bar:
        def step(key: str) -> None:
            bar.set_postfix_str(key)
            bar.update(1)

        report = compare_sessions(sim, rig, offset=offset, tolerance=tolerance, interp=args.interp,
                                  skip_before=args.skip_before, max_lag=args.max_lag, signals=keys, progress=step)
    compare_s = time.perf_counter() - read_started - read_s

    # outputs: everything staged first, renamed into place together at the end
    csv_rows = None
    plots: list[str] = []
    with StagedOutputs() as staged:
        if csv_path is not None:
            csv_rows = report.write_csv(staged.file(csv_path), rate=args.csv_rate)
        if args.plots:
            from ..compare.plots import write_figures

            clearance = params.joints.radial_clearance if params is not None else None
            plot_files = write_figures(report, sim, staged.directory(args.plots), clearance=clearance)
            plots = [str(Path(args.plots) / f.name) for f in plot_files]
        staged.commit()

    result = report.to_dict()
    result.update(rig_bag=str(args.rig_bag), sim_bag=str(args.sim) if args.sim else None, offset_note=offset_note,
                  simulate=simulate_info, inputs_not_compared=inputs, tolerance=args.tolerance,
                  csv=str(csv_path) if csv_path else None, csv_rows=csv_rows, plots=plots, messages=messages,
                  read_s=read_s, compare_s=compare_s, wall_time_s=time.perf_counter() - started)
    if args.json:
        emit_json(result)
        return 0
    print(f"offset {report.offset:.6f} s ({offset_note or report.offset_source}), interpolation {report.interp}, first "
          f"{report.skip_before:g} s skipped")
    if report.offset_estimate is not None and report.offset_estimate.at_bound:
        print(f"warning: the offset refinement hit +-{report.max_lag:g} s: widen --max-lag or give --offset")
    rows = []
    for key, s in report.signals.items():
        lag = s["lag_s"]
        ratio = s.get("noise_ratio", math.nan)
        rows.append((key, s["unit"], s["count"], s["rmse"], s.get("noise_floor", math.nan),
                     f"{ratio:.3g}x" if math.isfinite(ratio) else "-", s["mae"], s["max_abs"], s["mean"], s["std"],
                     f"{lag:.6g}" if math.isfinite(lag) else "-", s["dropped_outside"] + s["dropped_gap"]))
    print(format_table(("signal", "unit", "count", "rmse", "noise floor", "rmse/floor", "mae", "max_abs", "mean",
                        "std", "lag_s", "dropped"), rows))
    print("noise floor: the RMSE the recordings' white noise alone would give (high-frequency estimate of each "
          "series); near 1x the error is noise")
    if csv_path is not None:
        print(f"csv: {csv_path} ({csv_rows} rows)")
    for p in plots:
        print(f"figure: {p}")
    return 0
