"""`shell-manipulator simulate`: run the manipulator model and write the sim topics to a rosbag2."""
from __future__ import annotations

import argparse
from dataclasses import dataclass

from ._common import add_params_options, emit_json, load_params_from_args

HELP = "run the manipulator model (valve-driven luffing by default) and write a rosbag2 with the sim topics"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_params_options(parser)
    parser.add_argument("--duration", type=float, metavar="S", help="simulated time (default: motion.duration)")
    parser.add_argument("--out", metavar="BAG", help="write the sim topics to this rosbag2 (mcap)")
    parser.add_argument("--pressures", metavar="BAG",
                        help="drive the model by the measured chamber pressures of this bag (rig pressure_rodless, "
                             "pressure_rod) instead of the valve: from where both are first measured, by default "
                             "to their end; the bag is stamped on the rig's time base")
    parser.add_argument("--output-rate", type=float, metavar="HZ", help="output sample rate (default: solver.output_rate)")
    parser.add_argument("--clock", action="store_true", help="also write /clock")
    parser.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap")
    parser.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    from ..parallel import add_dask_options
    from ._study_common import add_ensemble_options

    add_ensemble_options(parser, default=1)
    add_dask_options(parser)


@dataclass(frozen=True)
class EnsembleCase:
    """What a member of `simulate --ensemble` needs (plain data: picklable for Dask)."""

    parameters: dict
    duration: float | None
    output_rate: float | None
    pressures: tuple | None          # (t, p_A, p_B) of the physical pressures, or None (valve)


def run_member(case: EnsembleCase, perturbation) -> dict:
    """The summary of one ensemble member (module level: runs in a Dask worker as well)."""
    from ..model.simulation import PressureInput, simulate, summary
    from ..params import params_from_dict

    params = params_from_dict(case.parameters, "simulate --ensemble")
    inputs = PressureInput(*case.pressures) if case.pressures is not None else None
    return summary(simulate(params, case.duration, inputs, case.output_rate, perturbation=perturbation))


def run_ensemble_members(args, params, pressure_input, duration: float | None, nominal: dict) -> dict:
    """Members 1..N-1 through the case mapper; the spread of every figure of the summary (member 0: `nominal`)."""
    from ..studies import ensemble as en
    from ..parallel import case_mapper
    from ..progress import progress_bar
    from ..typed_config import to_plain

    pressures = None if pressure_input is None else (pressure_input.t, pressure_input.p_A, pressure_input.p_B)
    case = EnsembleCase(to_plain(params), duration, args.output_rate, pressures)
    tasks = en.ensemble_tasks(run_member, [case], args.ensemble, args.ensemble_seed)[1:]
    quiet = getattr(args, "quiet", False) or args.json
    with progress_bar(total=len(tasks), desc="ensemble", unit="run", quiet=quiet) as bar:
        with case_mapper(args.dask, args.dask_workers, progress=bar.update) as mapper:
            members = [nominal, *mapper(en.run_task, tasks)]
    return {"members": args.ensemble, "seed": args.ensemble_seed, "range": f"{en.LOW_PERCENT:g}-{en.HIGH_PERCENT:g} %",
            "figures": en.spreads_json(en.summarize(members))}


def run(args: argparse.Namespace) -> int:
    import dataclasses
    import math

    from ..errors import ConfigError
    from ..model.simulation import simulate, summary, write_simulation_bag
    from ..measure.transforms import measured_view, sensor_effects
    from ._common import check_output

    params = load_params_from_args(args)
    # finite: an infinite duration or output rate would run (or allocate) without end
    if args.duration is not None and not (args.duration > 0 and math.isfinite(args.duration)):
        raise ConfigError("--duration", "", f"must be > 0 and finite, got {args.duration:g}")
    if args.output_rate is not None and not (args.output_rate > 0 and math.isfinite(args.output_rate)):
        raise ConfigError("--output-rate", "", f"must be > 0 and finite, got {args.output_rate:g}")
    from ._study_common import check_ensemble

    check_ensemble(args)
    if args.out:
        check_output("--out", args.out, "bag")      # before the run, not after it
    replay = None
    if args.pressures:
        from ..io.fastread import read_input_signals
        from ..measure.replay import replay_pressures

        rig = read_input_signals(args.pressures, "rig", ["pressure_rodless", "pressure_rod"],
                                 strictly_increasing=True)
        # the shared time-origin rule (model.replay): model time 0 where both pressures are first measured,
        # by default to their end; an extended parameter file's sensor-side extensions on the pressures undone
        replay = replay_pressures(params, rig["pressure_rodless"], rig["pressure_rod"], args.duration,
                                  args.output_rate, where=str(args.pressures))
        result = replay.result
    else:
        result = simulate(params, args.duration, None, args.output_rate)
    out = summary(result)             # of the physical run
    if replay is not None:
        out["time_origin_s"] = replay.t0   # rig time of model time 0: the bag's stamps are rig time
        out["pressures"] = str(args.pressures)
    sensed = sorted(sensor_effects(params))
    if sensed:
        out["sensor_extensions"] = sensed
    if args.ensemble > 1:
        # the members run what the nominal run ran: the same pressures over the same span
        out["ensemble"] = run_ensemble_members(args, params, replay.inputs if replay else None,
                                               replay.duration if replay else args.duration, summary(result))
    if args.out:
        # the bag holds the signals as the rig's sensors would record them (the file's sensor extensions)
        written = dataclasses.replace(result, signals=measured_view(params, result.t, result.signals))
        custom = None
        if replay is not None:
            from ..measure.replay import PRESSURES_KEY, RIG_TIME_BASE, TIME_BASE_KEY

            written = dataclasses.replace(written, t=replay.rig_time)
            custom = {TIME_BASE_KEY: RIG_TIME_BASE, PRESSURES_KEY: str(args.pressures)}
        counts = write_simulation_bag(args.out, written, clock=args.clock, storage=args.storage,
                                      custom_data=custom)
        out["bag"] = str(args.out)
        out["messages"] = sum(counts.values())
    if args.json:
        emit_json(out)
    else:
        print(format_summary(out))
    return 0


def format_summary(s: dict) -> str:
    def pair(d, scale=1.0, fmt="{:.0f}"):
        return ", ".join(f"{k} {fmt.format(v * scale)}" for k, v in d.items())

    perm = s["right_permanent_contact_time_s"]
    frame = s.get("frame", "rigid")
    lines = [
        f"{frame} frame" + (f" ({s['elastic_modes']} elastic modes)" if frame == "flexible" else "") + ": "
        f"simulated {s['sim_time_s']:.3f} s in {s['wall_time_s']:.3f} s wall ({s['real_time_factor']:.1f}x real time), "
        f"{s['steps']} steps ({s['rejected_steps']} rejected), step {s['min_step_s']:.2g}..{s['max_step_s']:.2g} s",
        f"max radial contact force after actuation [N]: {pair(s['max_radial_force_N'])}; "
        f"whole run: {pair(s['max_radial_force_whole_run_N'])}",
        f"max axial contact force after actuation [N]: {pair(s['max_axial_force_N'])}",
        f"max penetration [um]: {pair(s['max_penetration_m'], 1e6, '{:.2f}')}",
        f"left joint in contact {100 * s['left_contact_fraction_after_actuation']:.1f} % of the time after actuation; "
        f"right joint in permanent contact from "
        + (f"{perm:.3f} s" if perm is not None else "- (not in contact at the end)"),
        f"final hub angle {s['final_angle_deg']:.2f} deg",
    ]
    if "ensemble" in s:
        lines.append(format_ensemble(s["ensemble"]))
    if "bag" in s:
        lines.append(f"wrote {s['messages']} messages to {s['bag']} (the nominal run)")
    return "\n".join(lines)


ENSEMBLE_ROWS = (("max_radial_force_N", "max radial force after actuation [N]", 1.0, "{:.0f}"),
                 ("max_radial_force_whole_run_N", "max radial force, whole run [N]", 1.0, "{:.0f}"),
                 ("max_axial_force_N", "max axial force after actuation [N]", 1.0, "{:.0f}"),
                 ("max_penetration_m", "max penetration [um]", 1e6, "{:.2f}"),
                 ("contact_fraction_after_actuation", "contact after actuation [%]", 100.0, "{:.1f}"),
                 ("right_permanent_contact_time_s", "right permanent contact from [s]", 1.0, "{:.3f}"),
                 ("impacts", "impacts", 1.0, "{:.0f}"), ("steps", "steps", 1.0, "{:.0f}"),
                 ("final_angle_deg", "final hub angle [deg]", 1.0, "{:.3f}"))


def format_ensemble(ensemble: dict) -> str:
    from ._common import format_table

    rows = []
    figures = ensemble["figures"]
    for key, label, scale, fmt in ENSEMBLE_ROWS:
        for name in sorted(k for k in figures if k == key or k.startswith(key + ".")):
            e = figures[name]
            side = name[len(key) + 1:]
            if not e["members"]:
                rows.append([f"{label} {side}".strip(), "-", "-", "-", f"{e['missing']} without"])
                continue
            f = lambda v: "-" if v is None else fmt.format(v * scale)      # noqa: E731
            rows.append([f"{label} {side}".strip(), f(e["nominal"]), f(e["median"]),
                         f"{f(e['p05'])}-{f(e['p95'])}", f"{e['missing']} without" if e["missing"] else ""])
    return (f"ensemble of {ensemble['members']} runs perturbed at the integration tolerance "
            f"(seed {ensemble['seed']}):\n" + format_table(["figure", "nominal", "median", ensemble["range"], ""], rows))
