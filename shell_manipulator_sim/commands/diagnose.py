"""`shell-manipulator diagnose --baseline BAG ... --units BAG ...`: which units differ from the healthy ones, how,
and how sure."""
from __future__ import annotations

import argparse

from ._common import add_params_options, emit_json, format_table

HELP = ("diagnose a fleet: a baseline of healthy units, the units to check; each unit is like the baseline or "
        "differs (the effect, its size, how sure)")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from ..parallel import add_dask_options
    from .identify_friction import shipped_rig_terms

    parser.add_argument("--baseline", nargs="+", required=True, metavar="UNIT",
                        help="healthy units: BAG (one unit, named by its bag) or NAME=BAG[,BAG...] (a unit's "
                             "sessions); their own spread sets what counts as like the baseline")
    parser.add_argument("--units", nargs="+", required=True, metavar="UNIT",
                        help="units to check, written as for --baseline")
    parser.add_argument("--rig-terms", metavar="NAME|FILE", default="rotary_vane",
                        help="force-balance rig terms of the fleet's benches, a file or a shipped name ("
                             + ", ".join(shipped_rig_terms()) + "; default rotary_vane)")
    parser.add_argument("--model", choices=("coulomb_viscous", "stribeck", "lugre", "lugre_film"), default=None,
                        help="friction model of the baseline (default: the rig terms' default_model)")
    parser.add_argument("--out-baseline", metavar="FILE", default=None,
                        help="also keep the baseline's identified parameter file here")
    parser.add_argument("--plots", metavar="DIR", default=None,
                        help="a figure per unit: its residual against the baseline, the healthy band and the "
                             "effect's reading")
    parser.add_argument("--json", action="store_true", help="print the diagnosis as one JSON object")
    add_params_options(parser)
    add_dask_options(parser)


def run(args: argparse.Namespace) -> int:
    import shutil
    import tempfile
    from pathlib import Path

    from ..diagnose.baseline import build_baseline
    from ..diagnose.check import check_units
    from ..diagnose.report import report_text, to_json, write_figures
    from ..diagnose.units import parse_units
    from ..errors import UserError
    from ..parallel import case_mapper
    from ..params import load_params
    from ._common import StagedOutputs, check_output

    baseline_units = parse_units(args.baseline, "--baseline")
    units = parse_units(args.units, "--units")
    both = set(baseline_units) & set(units)
    if both:
        raise UserError(f"--units {sorted(both)[0]}: also a baseline unit (check it against the others instead)")
    if args.plots:
        check_output("--plots", args.plots, "directory", create_parents=True)
    if args.out_baseline:
        check_output("--out-baseline", args.out_baseline, "file", create_parents=True)
    params = load_params(args.params, args.overrides)
    with tempfile.TemporaryDirectory(prefix="diagnose_") as work:
        baseline = build_baseline(baseline_units, args.rig_terms, Path(work), params=params, model=args.model)
        with case_mapper(args.dask, args.dask_workers) as mapper:
            findings = check_units(units, baseline, mapper=mapper)
        figures = []
        with StagedOutputs() as staged:
            if args.plots:
                folder = staged.directory(args.plots)
                figures = [str(Path(args.plots) / p.name) for p in write_figures(folder, baseline, findings)]
            if args.out_baseline:
                shutil.copyfile(baseline.params_path, staged.file(args.out_baseline))
            staged.commit()
        if args.out_baseline:
            baseline.params_path = str(args.out_baseline)
    if args.json:
        emit_json(to_json(baseline, findings, figures))
    else:
        print(report_text(baseline, findings, format_table))
        for f in figures:
            print(f"wrote {f}")
    return 0
