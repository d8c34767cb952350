"""`shell-manipulator study seed`: the seed's reported figures beside ours (studies/seed_study.py, issue 18)."""
from __future__ import annotations

import argparse

from ._common import check_output, emit_json, format_table, load_params_from_args


def add_seed_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of `study seed` only (the shared ones are study.py's)."""
    group = parser.add_argument_group("study seed")
    group.add_argument("--no-friction", action="store_true",
                       help="seed: skip the Sec. 4.2 friction identification on bags/friction_id_clean")
    group.add_argument("--friction-bag", metavar="BAG",
                       help="seed: the friction session of the Sec. 4.2 row (default: bags/friction_id_clean)")
    group.add_argument("--calibrate", metavar="DIR",
                       help="seed: instead of the table, calibrate the G-tagged parameters against the seed's figures "
                            "(sensitivity at every bound, then MELPSO; studies/seed_calibration.py) and write "
                            "DIR/sensitivity.json, DIR/calibration.json, DIR/rig_seed_calibrated.yaml")
    group.add_argument("--calibration-budget", metavar="P,I", default="10,8",
                       help="seed --calibrate: MELPSO particles,iterations (default 10,8; each set costs 3 cases x members)")
    group.add_argument("--calibration-members", type=int, default=2, metavar="M",
                       help="seed --calibrate: runs per case whose median is the figure (default 2)")
    group.add_argument("--cache", metavar="DIR", help="seed --calibrate: cache every run's figures here (JSON)")
    group.add_argument("--calibration-weight", metavar="FIGURE=W", action="append", default=[],
                       help="seed --calibrate: weight of one figure's residual in the cost (default 1; 0 leaves a "
                            "figure out, e.g. peak_radial_N.right.c0.5=0), repeatable")
    group.add_argument("--calibration-start", metavar="PARAMS.yaml",
                       help="seed --calibrate: seed the search (one particle) with this file's values")


def run_seed(args: argparse.Namespace) -> int:
    import math

    from ..errors import ConfigError
    from ..studies.seed_study import format_rows, run_seed_study
    from ..resources import bags_dir

    if getattr(args, "values", None):
        raise ConfigError("--values", args.values, "study seed runs the seed's own cases (no --values)")
    params = load_params_from_args(args)
    if args.duration is not None and not (args.duration > 0 and math.isfinite(args.duration)):
        raise ConfigError("--duration", "", f"must be > 0 and finite, got {args.duration:g}")
    if args.plots:
        check_output("--plots", args.plots, "directory")
    members = getattr(args, "ensemble", None) or 1
    from ._study_common import study_pressures

    pressures, duration = study_pressures(args, params)
    if args.calibrate:
        return run_calibration(args, params, mapped_factory(args))
    friction_bag = None
    if not args.no_friction:
        friction_bag = args.friction_bag or str(bags_dir() / "friction_id_clean")

    mapped = mapped_factory(args)
    result = run_seed_study(params, members, mapped, duration, pressures=pressures, frame=args.frame,
                            friction_bag=friction_bag, seed=getattr(args, "ensemble_seed", 0) or 0)
    from ._study_common import emit_result

    def text(out: dict) -> str:
        header = ["figure", "quantity", "seed", "ours", "median [5-95 %]" if members > 1 else "", "verdict"]
        lines = [f"seed study: {out['frame']} frame, {out['drive']}-driven, {out['duration_s']:g} s per case, "
                 f"{len(out['cases'])} cases x {members} member(s)",
                 format_table(header, format_rows(out["rows"], members))]
        if "plots" in out:
            lines.append("wrote " + ", ".join(out["plots"]))
        return "\n".join(lines)

    return emit_result(result, args, text)


def mapped_factory(args: argparse.Namespace):
    """A map over independent runs: serial or Dask (--dask), with a progress bar."""
    from ._study_common import case_map

    return case_map(args, "study seed", "run")


def run_calibration(args: argparse.Namespace, params, mapped) -> int:
    import json
    from pathlib import Path

    from ..errors import ConfigError
    from ..studies.seed_calibration import SeedCalibration, calibrated_params_yaml

    try:
        particles, iterations = (int(v) for v in args.calibration_budget.split(","))
    except ValueError:
        raise ConfigError("--calibration-budget", args.calibration_budget, "expected P,I, e.g. 10,8") from None
    if particles < 4 or iterations < 1:
        raise ConfigError("--calibration-budget", args.calibration_budget, "needs >= 4 particles, >= 1 iteration")
    if args.calibration_members < 1:
        raise ConfigError("--calibration-members", str(args.calibration_members), "must be >= 1")
    out_dir = Path(check_output("--calibrate", args.calibrate, "directory"))
    out_dir.mkdir(parents=True, exist_ok=True)
    duration = args.duration if args.duration is not None else params.motion.duration
    from ..studies.seed_calibration import current_values, residuals
    from ..params import load_params

    known = set(residuals(_all_figures_one(), 1.0))
    weights = {}
    for item in args.calibration_weight:
        name, _, value = item.partition("=")
        try:
            weights[name] = float(value)
        except ValueError:
            raise ConfigError("--calibration-weight", item, "expected FIGURE=NUMBER") from None
        if name not in known or weights[name] < 0:
            raise ConfigError("--calibration-weight", item, f"FIGURE is one of {', '.join(sorted(known))}; W >= 0")
    cal = SeedCalibration(params, members=args.calibration_members, duration=duration, cache_dir=args.cache,
                          weights=weights)
    x0 = current_values(load_params(args.calibration_start)) if args.calibration_start else None
    sensitivity = cal.sensitivity(mapped, extra=[("friction_form_A", {"friction.film_form": "A", "friction.K_f": 2.5}),
                                                 ("tilt_free", {"joints.tilt_model": "free"}),
                                                 ("tilt_locked", {"joints.tilt_model": "locked"})])
    (out_dir / "sensitivity.json").write_text(json.dumps(sensitivity, indent=1))
    result = cal.calibrate(mapped, particles, iterations, x0=x0)
    summary = result.to_json()
    (out_dir / "calibration.json").write_text(json.dumps(summary, indent=1))
    import shlex
    import sys

    command = "shell-manipulator " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv[1:] else ""
    (out_dir / "rig_seed_calibrated.yaml").write_text(calibrated_params_yaml(params, result, command))
    if args.json:
        emit_json({"best": summary["best"], "start": summary["start"], "at_bounds": summary["at_bounds"],
                   "evaluations": summary["evaluations"], "out": str(out_dir)})
    else:
        rows = [[k, f"{summary['start']['figures'].get(k, float('nan')):.4g}", f"{v:.4g}"]
                for k, v in summary["best"]["figures"].items()]
        print(f"calibration: {summary['evaluations']} parameter sets, cost {summary['start']['cost']:.3g} -> "
              f"{summary['best']['cost']:.3g}; wrote {out_dir}")
        print(format_table(["figure", "start", "calibrated"], rows))
    return 0


def _all_figures_one() -> dict:
    """A figure set with every figure the residuals read (for the names of the residuals)."""
    fig = {f"peak_radial_N.{s}.c{c}": 1.0 for s in ("left", "right") for c in ("0.025", "0.1", "0.5")}
    fig.update({"axial_over_radial.left": 0.1, "axial_over_radial.right": 0.1, "right_permanent_contact_s": 0.7,
                "left_contact_after_actuation": 1.0})
    return fig
