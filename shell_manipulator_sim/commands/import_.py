"""`shell-manipulator import`: a rig log (CSV/TXT table or MAT file) -> a bag of rig signals, by a column map."""
from __future__ import annotations

import argparse

from ._common import emit_json, format_table

HELP = "import rig logs (.csv, .txt, .mat, or a folder of them) into a bag of rig signals using a column-map YAML"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("files", nargs="+", metavar="FILE",
                        help="rig log(s): .csv/.txt tables or .mat files, or a folder of them; several go into one "
                             "bag one after the other (a file whose time restarts is shifted after the previous)")
    parser.add_argument("--map", required=True, metavar="MAP",
                        help="column-map YAML, or the name of a shipped map in msg_configs/imports "
                             "(emps, cylinder_seal_friction)")
    parser.add_argument("--out", required=True, metavar="BAG", help="bag directory to write (replaced if present)")
    parser.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap")
    parser.add_argument("--json", action="store_true", help="print the summary as one JSON object")


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ..io.importer import import_to_bag
    from ._common import check_output

    check_output("--out", args.out, "bag")
    sources = [Path(f) for f in args.files]
    summary = import_to_bag(sources[0] if len(sources) == 1 else sources, Path(args.map), Path(args.out),
                            storage=args.storage)
    if args.json:
        emit_json(summary.as_dict())
        return 0
    what = summary.source if len(summary.files) == 1 else f"{len(summary.files)} files"
    print(f"imported {summary.rows} samples of {what} ({summary.t_start:g} .. {summary.t_end:g} s) "
          f"into {summary.out_bag}")
    if len(summary.files) > 1:
        print(format_table(("file", "samples", "time shift [s]"),
                           [(f["file"], f["rows"], f["time_shift_s"]) for f in summary.files]))
    if summary.skipped_columns:
        print(f"columns not used by the map (not read): {', '.join(summary.skipped_columns)}")
    print(format_table(("topic", "messages"), sorted(summary.counts.items())))
    if summary.skipped:
        print(f"optional signals not in the file: {', '.join(summary.skipped)}")
    if summary.unknown_scales:
        print(f"scale unknown (the map's factor is a guess): {', '.join(summary.unknown_scales)}: their values, and "
              f"every figure derived from them, are in relative units")
    return 0
