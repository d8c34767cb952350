"""`shell-manipulator study {clearance,stiffness,seed}`: the seed's Section 6 parameter studies; `seed`: every
figure the seed reports beside ours (commands/study_seed.py)."""
from __future__ import annotations

import argparse

from ._common import add_params_options, check_output, format_table, load_params_from_args
from ._study_common import (add_ensemble_options, case_map, check_ensemble, emit_result,  # noqa: F401 (study's API)
                            study_pressures, write_plots)

HELP = ("the seed's parameter studies: radial clearance (§6.1) or Y stiffness of the cylinder support (§6.2); "
        "seed: the seed's reported figures beside ours")
DEFAULT_STUDY_MEMBERS = 8


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from ..parallel import add_dask_options
    from ..progress import add_quiet_option

    from .study_seed import add_seed_arguments

    parser.add_argument("study", choices=("clearance", "stiffness", "seed"),
                        help="clearance: joints.radial_clearance [m]; stiffness: support Y stiffness [N/m]; "
                             "seed: the seed's validation and Sec. 6 cases, every reported figure beside ours")
    parser.add_argument("--values", metavar="V1,V2,...",
                        help="SI values (default: clearance 0.025e-3,0.1e-3,0.5e-3; stiffness 6.4e5,6.4e6,6.4e7,6.4e8); "
                             "the design value (0.025 mm, 6.4e7 N/m) is the reference of the errors and is run anyway")
    parser.add_argument("--frame", choices=("flexible", "rigid", "config"), default="flexible",
                        help="structural model (default: flexible, the seed's; config: effects.flexible_frame as loaded)")
    parser.add_argument("--duration", type=float, metavar="S",
                        help="simulated time per case (default: motion.duration; with --pressures at most the bag's span)")
    parser.add_argument("--pressures", metavar="BAG",
                        help="drive every case by the measured chamber pressures of this bag (rig pressure_rodless, "
                             "pressure_rod), as the seed did, instead of the valve and position controller")
    parser.add_argument("--plots", metavar="DIR", help="write figures like the seed's Figs. 20-23 to DIR")
    add_ensemble_options(parser, default=DEFAULT_STUDY_MEMBERS)
    parser.add_argument("--json", action="store_true", help="print the result table as one JSON object")
    add_params_options(parser)
    add_dask_options(parser)
    add_quiet_option(parser)
    add_seed_arguments(parser)


def _values(text: str | None) -> list[float] | None:
    from ..errors import ConfigError

    if text is None:
        return None
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ConfigError("--values", text, "expected comma-separated numbers, e.g. 0.025e-3,0.1e-3") from None
    return values


def run(args: argparse.Namespace) -> int:
    import math

    from ..errors import ConfigError
    from ..studies.parameter_studies import STUDIES, run_study
    from ..params import replace_params

    check_ensemble(args)
    if args.study == "seed":
        from .study_seed import run_seed
        return run_seed(args)
    params = load_params_from_args(args)
    if args.frame != "config":
        params = replace_params(params, {"effects.flexible_frame": args.frame == "flexible"})
    if args.duration is not None and not (args.duration > 0 and math.isfinite(args.duration)):
        raise ConfigError("--duration", "", f"must be > 0 and finite, got {args.duration:g}")
    if args.plots:
        check_output("--plots", args.plots, "directory")   # before the cases run
    values = _values(args.values)
    pressures, duration = study_pressures(args, params)

    result = run_study(args.study, values, params, duration, pressures=pressures,
                       map_function=case_map(args, f"study {args.study}", "case"),
                       members=args.ensemble, ensemble_seed=args.ensemble_seed)
    return emit_result(result, args, lambda out: format_text(out, STUDIES[args.study]))


def _range(c: dict, key: str, side: str, scale: float = 1.0, fmt: str = "{:.0f}") -> str:
    """'median [5 %-95 %]' of an ensemble figure, the single value without an ensemble."""
    if "ensemble" not in c:
        value = c[key][side] if side else c[key]
        return fmt.format(value * scale)
    e = c["ensemble"][f"{key}.{side}" if side else key]
    if not e["members"]:
        return "-"
    return f"{fmt.format(e['median'] * scale)} [{fmt.format(e['p05'] * scale)}-{fmt.format(e['p95'] * scale)}]"


def format_text(out: dict, spec) -> str:
    ensemble = out.get("ensemble")
    rows = []
    for c in out["cases"]:
        paper = c.get("paper_peak_radial_force_N")
        inside = c.get("paper_peak_radial_force_inside_range")
        if paper and inside is not None:
            paper_text = "/".join(f"{paper[s]:.0f}{'' if inside[s] else '!'}" for s in ("left", "right"))
        else:
            paper_text = f"{paper['left']:.0f}/{paper['right']:.0f}" if paper else ""
        perm = ("-" if c["permanent_contact_time_s"]["right"] is None
                else f"{c['permanent_contact_time_s']['right']:.3f}") if not ensemble else \
            _range(c, "permanent_contact_time_s", "right", fmt="{:.3f}")
        rows.append([c["value_display"] + (" *" if c["design"] else ""),
                     _range(c, "peak_radial_force_after_actuation_N", "left"),
                     _range(c, "peak_radial_force_after_actuation_N", "right"),
                     _range(c, "peak_radial_force_whole_run_N", "left"),
                     _range(c, "peak_radial_force_whole_run_N", "right"),
                     _range(c, "max_tip_displacement_error_m", "", 1e3, "{:.3f}"),
                     _range(c, "max_tip_velocity_error_m_s", "", 1.0, "{:.4f}"),
                     _range(c, "contact_fraction_after_actuation", "left", 100.0, "{:.1f}"),
                     perm, paper_text])
    header = [spec.label, "peak L [N]", "peak R [N]", "whole L", "whole R", "max |e_disp| [mm]", "max |e_vel| [m/s]",
              "L contact %", "R permanent from [s]", "paper L/R [N]"]
    head = (f"{out['frame']} frame, {out['drive']}-driven, {out['duration_s']:g} s per case; * design case (reference "
            "of the errors); peaks after actuation, 'whole' includes the settling impacts")
    if ensemble:
        head += (f"\nensemble of {ensemble['members']} runs per case perturbed at the integration tolerance: median "
                 f"[{ensemble['range']} range]; '!' marks a paper value outside the range; the design case's own "
                 "errors are the chaotic noise floor")
    lines = [head, format_table(header, rows)]
    tr = out["trends"]
    rise = "peaks rise with the value after actuation: " + ", ".join(
        f"{k} {'yes' if v else 'no'}" for k, v in tr["peaks_rise_with_value_after_actuation"].items())
    if "peaks_rise_resolved_after_actuation" in tr:
        rise += " (beyond the spread: " + ", ".join(
            f"{k} {'yes' if v else 'no'}" for k, v in tr["peaks_rise_resolved_after_actuation"].items()) + ")"
    lines.append(rise + f"; most sensitive joint: {tr['most_sensitive_joint']}")
    if "plots" in out:
        lines.append("wrote " + ", ".join(out["plots"]))
    return "\n".join(lines)
