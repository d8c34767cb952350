"""What the study commands share (study clearance/stiffness and study seed): ensemble options, the measured
pressure drive, the map over cases and the emission of a study's result."""
from __future__ import annotations

import argparse

from ._common import emit_json


def add_ensemble_options(parser: argparse.ArgumentParser, default: int) -> None:
    """--ensemble N and --ensemble-seed S (studies/ensemble.py), shared with `simulate`."""
    parser.add_argument("--ensemble", type=int, default=default, metavar="N",
                        help=f"run every case as N members perturbed at the level of the integration tolerance "
                             f"(initial state, first step) and report the median and 5-95 %% range of every figure; "
                             f"1: the single nominal run (default {default})")
    parser.add_argument("--ensemble-seed", type=int, default=0, metavar="S",
                        help="random stream of the ensemble's perturbations (default 0)")


def check_ensemble(args: argparse.Namespace) -> None:
    from ..errors import ConfigError

    if args.ensemble < 1:
        raise ConfigError("--ensemble", "", f"must be an integer >= 1, got {args.ensemble}")
    if args.ensemble_seed < 0:
        raise ConfigError("--ensemble-seed", "", f"must be >= 0, got {args.ensemble_seed}")


def study_pressures(args: argparse.Namespace, params) -> tuple[tuple | None, float | None]:
    """(t, p_A, p_B) of `--pressures` on model time (the time-origin rule of measure/replay.py, which simulate
    --pressures and the simulator node share) and the duration per case: --duration, else motion.duration,
    at most the measured span. (None, --duration) without --pressures."""
    if not args.pressures:
        return None, args.duration
    from ..io.fastread import read_input_signals
    from ..measure.replay import pressure_drive

    rig = read_input_signals(args.pressures, "rig", ["pressure_rodless", "pressure_rod"], strictly_increasing=True)
    inputs, t0, t1 = pressure_drive(params, rig["pressure_rodless"], rig["pressure_rod"], where=str(args.pressures))
    duration = args.duration if args.duration is not None else params.motion.duration
    return (inputs.t, inputs.p_A, inputs.p_B), min(duration, t1 - t0)


def case_map(args: argparse.Namespace, desc: str, unit: str):
    """A map over independent runs (the cases): serial, or on Dask with --dask; with a progress bar."""
    from ..parallel import case_mapper
    from ..progress import progress_bar

    def mapped(function, items):
        items = list(items)
        with progress_bar(total=len(items), desc=desc, unit=unit, quiet=args.quiet) as bar:
            with case_mapper(args.dask, args.dask_workers, progress=bar.update) as mapper:
                return mapper(function, items)
    return mapped


def emit_result(result, args: argparse.Namespace, text) -> int:
    """The study's JSON (--json) or `text(out)`, after writing the figures (--plots); exit code 0."""
    out = result.to_json()
    if args.plots:
        out["plots"] = write_plots(result, args.plots)
    if args.json:
        emit_json(out)
    else:
        print(text(out))
    return 0


def write_plots(result, target: str) -> list[str]:
    """The figures drawn in a temporary directory, moved into `target` only when all are written."""
    from pathlib import Path

    from ._common import StagedOutputs

    with StagedOutputs() as staged:
        files = result.plot(staged.directory(target))
        staged.commit()
    return [str(Path(target) / f.name) for f in files]
