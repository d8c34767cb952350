"""`shell-manipulator identify-friction BAG`: cylinder friction from a rig bag (force balance, MELPSO/DE fit)."""
from __future__ import annotations

import argparse
from pathlib import Path

from ._common import DeprecatedAlias, add_params_options, emit_json, format_table
from ..identify.params_file import write_params_file  # noqa: F401 (the command's output, re-exported)

HELP = ("identify the cylinder friction model from a rig bag (force balance; least squares for linear models, "
        "MELPSO / DE otherwise)")

MODELS = ("lugre_film", "lugre", "stribeck", "coulomb_viscous")


def shipped_rig_terms() -> list[str]:
    """Names of the rig-terms files in config/identification (read without importing the numerics: the
    parsers are built for --help)."""
    from .. import resources

    return sorted(p.stem for p in (resources.config_dir() / "identification").glob("*.yaml"))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from ..parallel import add_dask_options

    parser.add_argument("bags", nargs="+", metavar="BAG",
                        help="rosbag2(s) with rig signals (piston_position, pressures / forces); several are pooled "
                             "into one fit (one friction, one force balance; offsets per session where they differ)")
    parser.add_argument("--rig-terms", metavar="NAME|FILE", default=None, dest="rig_terms",
                        help="force-balance rig terms: a file or a shipped name in config/identification ("
                             + ", ".join(shipped_rig_terms()) + "; default: the --params file's force_balance."
                             "rig_terms, else shell_cylinder)")
    parser.add_argument("--rig", metavar="FILE", default=None, dest="rig_terms", action=DeprecatedAlias,
                        new="--rig-terms", help="deprecated spelling of --rig-terms")
    parser.add_argument("--model", choices=MODELS, default=None, help="friction model (default: the rig file's)")
    parser.add_argument("--method", choices=("auto", "ls", "melpso", "de"), default="auto",
                        help="ls: inverse-dynamics least squares (models linear in their parameters: coulomb_viscous; "
                             "stribeck with v_str and zeta fixed), exact standard errors; melpso / de: global search "
                             "+ polish (any model); auto (default): ls where the model is linear, else melpso")
    parser.add_argument("--runs", type=int, default=1, metavar="N", help="independent runs with seeds seed..seed+N-1")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--particles", type=int, default=50, metavar="N")
    parser.add_argument("--iterations", type=int, default=300, metavar="N")
    parser.add_argument("--no-polish", action="store_true", help="skip the local least-squares polish")
    parser.add_argument("--offsets", choices=("auto", "shared", "per_session"), default=None,
                        help="several bags: one force offset for all, one per session, or per session where they "
                             "differ (auto; default: the rig terms' `offsets`)")
    parser.add_argument("--film-form", choices=("A", "B"), default=None)
    parser.add_argument("--zeta-reading", choices=("stribeck_exponent", "film_exponent"), default=None)
    parser.add_argument("--validate", metavar="BAG", default=None,
                        help="also report the error of the identified model on this record (not fitted)")
    parser.add_argument("--truth", metavar="PARAMS.yaml", default=None,
                        help="known true rig parameters (emulated sessions): report the fitness of their friction "
                             "section (the noise floor) and each identified parameter's error against it")
    parser.add_argument("--out", metavar="PARAMS.yaml", default=None,
                        help="write the rig parameters with the identified friction and force_balance sections "
                             "(refine --params, compare --params, simulate and the nodes continue from it)")
    parser.add_argument("--plots", metavar="DIR", default=None, help="write the Fig. 7-style figures here")
    add_params_options(parser)
    add_dask_options(parser)
    parser.add_argument("--json", action="store_true", help="print the result as one JSON object (last line)")


def _check_counts(args: argparse.Namespace) -> None:
    from ..errors import UserError

    for name in ("runs", "particles", "iterations"):
        if getattr(args, name) < 1:
            raise UserError(f"--{name}: must be >= 1, got {getattr(args, name)}")
    if args.particles < 4:
        raise UserError(f"--particles: must be >= 4, got {args.particles}")


def resolve_rig_terms(option: str | None, params) -> str:
    """--rig-terms, else the parameter file's force_balance.rig_terms, else shell_cylinder."""
    from ..identify.fit import DEFAULT_RIG_TERMS

    return option or params.force_balance.rig_terms or DEFAULT_RIG_TERMS


def continued_balance(params, rig_terms: str) -> dict[str, float] | None:
    """The force-balance values of a parameter file identified with the same rig terms (starting / known
    values of the next fit), else None."""
    from ..identify.rig_terms import same_rig_terms

    fb = params.force_balance
    if same_rig_terms(fb.rig_terms, rig_terms) and fb.values:
        return {**dict(fb.values), **{f"offset@{k}": v for k, v in fb.session_offsets.items()}}
    return None


def run(args: argparse.Namespace) -> int:
    from ..identify.data import read_sessions
    from ..identify.fit import attach_noise, describe_scope, differentiator_for, evaluate_on, identify_data, \
        resolve_method
    from ..identify.rig_terms import load_rig_terms
    from ..parallel import case_mapper
    from ..params import load_params
    from ._common import StagedOutputs, check_output

    _check_counts(args)
    if args.out:
        check_output("--out", args.out, "file", create_parents=True)
    if args.plots:
        check_output("--plots", args.plots, "directory", create_parents=True)
    params = load_params(args.params, args.overrides)
    rig_terms = resolve_rig_terms(args.rig_terms, params)
    terms = load_rig_terms(rig_terms)
    model = args.model or terms.default_model
    method = resolve_method(args.method, model, terms)
    data, raw, labels = read_sessions(args.bags, terms, differentiator_for(method))
    with case_mapper(args.dask, args.dask_workers) as mapper:      # the runs: serial, or on Dask
        result, problem = identify_data(data, terms, params, model, method, args.runs, args.seed,
                                        args.particles, args.iterations, not args.no_polish, mapper=mapper,
                                        film_form=args.film_form, zeta_reading=args.zeta_reading,
                                        offsets=args.offsets, balance_values=continued_balance(params, rig_terms))
    if method == "ls" and (args.runs > 1 or args.dask):
        result.notes.append("least squares is one deterministic solve: --runs and --dask have no effect")
    attach_noise(result, problem, raw, labels, terms, data)
    describe_scope(result, terms, args.bags)         # what the balance determines and cannot, unknown scales
    if args.validate:
        result.validation = evaluate_on(args.validate, terms, problem, result, params)
    truth_errors = None
    if args.truth:
        truth_errors = compare_with_truth(load_params(args.truth), problem, result)
    refuse_if_nothing_identified(result, args.bags)      # after every input is checked, before any output
    figures = []
    with StagedOutputs() as staged:      # the parameter file and the figures appear together, or not at all
        if args.out:
            write_params_file(staged.file(args.out), params, result, rig_terms)
        if args.plots:
            from ..identify.plots import write_figures

            staging = staged.directory(args.plots)
            figures = [str(Path(args.plots) / p.name) for p in write_figures(staging, result, problem)]
        staged.commit()
    if args.json:
        out = result.to_json()
        out["bag"] = str(args.bags[0]) if len(args.bags) == 1 else None
        out["bags"] = [str(b) for b in args.bags]
        out["rig_terms"] = str(rig_terms)
        out["figures"] = figures
        out["params_file"] = args.out
        out["truth_relative_errors"] = truth_errors
        emit_json(out)
    else:
        _print_report(result, args, figures, truth_errors)
    return 0


def session_kinds(bags) -> str:
    """What kind of session each bag is (refine's reading of its topics), for a refusal's message."""
    from ..refine.session import LUFFING, detect_kind

    kinds = {str(b): detect_kind(b) for b in bags}
    luffing = [b for b, k in kinds.items() if k == LUFFING]
    if luffing:
        return (f"{', '.join(luffing)} {'is a luffing session' if len(luffing) == 1 else 'are luffing sessions'} "
                f"(hub_angle recorded), not a friction session")
    return "a friction session without the excitation the friction acts in"


def flagged_parameters(result) -> dict[str, str]:
    """Parameter -> why it is not identified (or at a bound of its search range)."""
    flagged = dict(result.identifiability)
    for name in result.at_bounds:
        flagged.setdefault(name, "at a bound of its search range")
    return flagged


def refuse_if_nothing_identified(result, bags) -> None:
    """No friction parameter identified: nothing to hand on (one line, exit 2, no file)."""
    from ..errors import UserError
    from ..model.friction import FRICTION_PARAMETER_NAMES

    flagged = flagged_parameters(result)
    friction = [n for n in result.free if n in FRICTION_PARAMETER_NAMES]
    if friction and all(n in flagged for n in friction):
        raise UserError(f"identify-friction: nothing identified ({len(friction)} of {len(friction)} friction "
                        f"parameters not identified or at a bound, e.g. {friction[0]}: {flagged[friction[0]]}): "
                        f"{session_kinds(bags)}; it needs a friction session: the actuator's position with its "
                        f"chamber pressures (or a measured force) moved both ways at several speeds (emulate "
                        f"--session friction_id); refine BAG compares a luffing session with the model")


def compare_with_truth(truth_params, problem, result) -> dict[str, float]:
    """Set result.noise_floor_N (fitness of the true friction with the rig terms' known force-balance values)
    and return the relative error of each identified parameter against the truth."""
    import numpy as np

    from ..model import friction as fr

    truth = {n: float(getattr(truth_params.friction, n)) for n in fr.FRICTION_PARAMETER_NAMES}
    truth.update(problem.balance)
    u = problem.to_unit(truth)
    result.noise_floor_N = problem.errors(u[None, :])[0]
    return {n: (result.parameters[n] - truth[n]) / truth[n] if truth[n] else float(np.nan) for n in result.free}


def _print_report(result, args, figures, truth_errors=None) -> None:
    from ..identify.problem import parameter_unit

    several_runs = len(result.runs) > 1
    rows = []
    for name in result.free:
        stats = result.parameter_statistics.get(name, {})
        row = [name, result.parameters[name], parameter_unit(name, result.data.get("motion", "linear")),
               result.std_errors.get(name, float("nan"))]
        if several_runs:
            row += [stats.get("mean", float("nan")), stats.get("std", float("nan"))]
        if truth_errors is not None:
            row.append(f"{100 * truth_errors[name]:+.2f} %")
        rows.append((*row, result.identifiability.get(name, "")))
    runs = f"{len(result.runs)} run(s), " if result.method != "ls" else ""
    print(f"{', '.join(map(str, args.bags))}: {result.model} ({result.method}, {runs}"
          f"{result.data['matching_points']} matching points)")
    header = ["parameter", "value", "unit", "std error"]
    if several_runs:
        header += ["mean over runs", "spread"]
    if truth_errors is not None:
        header.append("vs truth")
    print(format_table((*header, "not identified: why"), rows))
    force = "N" if result.data.get("motion", "linear") == "linear" else "N*m"
    print(f"mean |force error| {result.mean_abs_error_N:.4g} {force} (the fitness, every matching point), "
          f"{result.evaluations} evaluations, {result.wall_time_s:.1f} s")
    if "min_speed" in result.data:
        from ..identify.names import speed_text

        print(f"RMSE {result.rmse_N:.4g} {force} on the {result.data['compared_points']} compared points (|v| >= "
              f"{speed_text(result.data['min_speed'], result.data.get('motion', 'linear'))}: "
              f"{result.data['speed_reason']}; refine and compare compare the same points)")
    from ..identify.noise import noise_text

    if result.noise:
        for line in noise_text(result.noise, force):
            print(line)
    if result.noise_floor_N is not None:
        print(f"the true parameters reach a mean |force error| of {result.noise_floor_N:.4g} {force} on this record")
    if result.validation:
        v = result.validation
        print(f"validation {v['bag']}: mean |error| {v['mean_abs_error_N']:.4g} {force}, RMSE {v['rmse_N']:.4g} "
              f"{force}")
        if v.get("noise"):
            for line in noise_text(v["noise"], force):
                print(f"validation {line}")
    for note in result.notes:
        print(f"note: {note}")
    flagged = flagged_parameters(result)
    identified = [n for n in result.free if n not in flagged]
    print(f"identified: {', '.join(identified) or 'nothing'}" +
          (f"; not identified: {'; '.join(f'{n} ({why})' for n, why in flagged.items())}" if flagged else "") +
          (f"; relative units ({', '.join(result.data['relative_signals'])} of unknown scale)"
           if result.data.get("relative_signals") else ""))
    if args.out:
        print(f"wrote {args.out}" + (f" (with {len(flagged)} parameter(s) flagged as not identified)" if flagged
                                     else ""))
    for f in figures:
        print(f"wrote {f}")
