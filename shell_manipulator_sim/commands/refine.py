"""`shell-manipulator refine BAG [--holdout BAG]`: find the residual's missing effect, add it, error before/after."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ._common import DeprecatedAlias, StagedOutputs, check_output, emit_json, format_table
from .identify_friction import shipped_rig_terms

HELP = ("trace the model's residual on a rig session to a missing effect (model extension), fit it, and report "
        "the error before and after on held-out data")

FRICTION_MODELS = ("lugre_film", "lugre", "stribeck", "coulomb_viscous")
DEFAULT_OUT = "refined_params.yaml"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from ..progress import add_quiet_option

    parser.add_argument("bags", nargs="+", metavar="BAG", help="rig session(s) to fit (friction or luffing)")
    parser.add_argument("--holdout", nargs="+", action="extend", default=[], metavar="BAG",
                        help="held-out session(s) of the same kind (default: a time split of the fit sessions)")
    parser.add_argument("--params", metavar="FILE", default=None, dest="params",
                        help="rig parameter file of the current model (default: config/rig.yaml), e.g. the one "
                             "identify-friction --out wrote: its friction, force-balance terms and rig terms")
    parser.add_argument("--rig", metavar="FILE", default=None, dest="params", action=DeprecatedAlias,
                        new="--params", help="deprecated spelling of --params")
    parser.add_argument("--set", metavar="dotted.key=value", action="append", default=[], dest="overrides",
                        help="override one rig parameter (repeatable)")
    parser.add_argument("--rig-terms", metavar="NAME|FILE", default=None,
                        help="friction sessions: force-balance rig terms, a file or a shipped name ("
                             + ", ".join(shipped_rig_terms()) + "; default: the parameter file's "
                             "force_balance.rig_terms, else shell_cylinder)")
    parser.add_argument("--kind", choices=("friction", "luffing"), default=None,
                        help="the session kind (default: guessed from the topics, and said)")
    parser.add_argument("--max-effects", type=int, default=1, metavar="K",
                        help="add up to K effects while each passes the selection margins (default 1)")
    parser.add_argument("--split", type=float, default=0.7, metavar="F",
                        help="without --holdout: fit the first F of each session's time, hold out the rest (0.7)")
    calibration = parser.add_mutually_exclusive_group()
    calibration.add_argument("--calibrate", action="store_const", const=True, default=None, dest="calibrate",
                             help="friction sessions: fit the base friction model's parameters (and the rig terms' "
                                  "identified force-balance terms) to the fit data first, and with every candidate "
                                  "(default: when the parameter file's friction is not for the rig terms in use)")
    calibration.add_argument("--no-calibrate", action="store_const", const=False, dest="calibrate",
                             help="friction sessions: keep the parameter file's friction as it is")
    parser.add_argument("--model", choices=FRICTION_MODELS, default=None,
                        help="friction sessions: friction model of the current model (default: the parameter "
                             "file's when identified with these rig terms, else the rig terms' default_model)")
    parser.add_argument("--min-speed", type=float, default=None, metavar="M/S",
                        help="friction sessions: compare samples with |v| >= this (default: from the sessions: "
                             "above 5 velocity-noise deviations and the model's steep low-speed part)")
    parser.add_argument("--offsets", choices=("auto", "shared", "per_session"), default=None,
                        help="friction sessions: one force offset for all sessions, one per session, or per "
                             "session where they differ (default: the rig terms' `offsets`)")
    parser.add_argument("--drive", choices=("pressure", "valve"), default="pressure",
                        help="luffing sessions: replay driven by the recorded pressures (default) or the valve "
                             "following the session's reference (needed for valve effects)")
    parser.add_argument("--skip-before", type=float, default=None, metavar="S",
                        help="luffing sessions: leave out the first S seconds (default 0.2, as compare)")
    parser.add_argument("--out", metavar="FILE", default=None,
                        help=f"extended parameter file (default: {DEFAULT_OUT} in --report DIR, else here)")
    parser.add_argument("--report", metavar="DIR", default=None, help="write the report figures into DIR")
    parser.add_argument("--json", action="store_true", help="print the result as one JSON object (last line)")
    parser.add_argument("--verbose", action="store_true",
                        help="list every candidate of every round, the parameter screen and every source's findings")
    add_quiet_option(parser)


def _check(args: argparse.Namespace) -> None:
    from ..errors import UserError

    if args.max_effects < 1:
        raise UserError(f"--max-effects: must be >= 1, got {args.max_effects}")
    if args.min_speed is not None and not args.min_speed >= 0:
        raise UserError(f"--min-speed: must be >= 0, got {args.min_speed:g}")
    if args.skip_before is not None and not args.skip_before >= 0:
        raise UserError(f"--skip-before: must be >= 0, got {args.skip_before:g}")
    if args.report is not None:
        check_output("--report", args.report, "directory")
    if args.out is not None:
        check_output("--out", args.out, "file")


def run(args: argparse.Namespace) -> int:
    from ..params import load_params
    from ..progress import progress_bar
    from ..refine.core import refine_sessions, write_extended_params

    _check(args)
    params = load_params(args.params, args.overrides)
    with progress_bar(desc="refine", unit="candidate", quiet=args.quiet) as bar:
        def progress(label: str) -> None:
            bar.set_postfix_str(label, refresh=False)
            bar.update(1)

        def announce(line: str) -> None:
            bar.write(f"refine: {line}", file=sys.stderr if args.json else sys.stdout)

        run_ = refine_sessions(args.bags, args.holdout, params, rig_path=args.params, rig_terms=args.rig_terms,
                               max_effects=args.max_effects, split=args.split, calibrate=args.calibrate,
                               model=args.model, min_speed=args.min_speed, drive=args.drive,
                               skip_before=args.skip_before, progress=progress, kind=args.kind,
                               offsets=args.offsets, announce=announce)
    result = run_.result
    # outputs: figures and the parameter file staged, then renamed into place together (nothing half-written)
    figures: list[str] = []
    out = Path(args.out) if args.out else (Path(args.report) / DEFAULT_OUT if args.report else Path(DEFAULT_OUT))
    with StagedOutputs() as staged:
        if args.report:
            from ..refine.plots import write_figures

            files = write_figures(run_, staged.directory(args.report))
            figures = [str(Path(args.report) / f.name) for f in files]
        write_extended_params(staged.file(out), run_)
        staged.commit()
    result.model_out = str(out)
    if args.json:
        out_json = result.to_json()
        out_json["figures"] = figures
        emit_json(out_json)
    else:
        print(report_text(result, verbose=args.verbose))
        for f in figures:
            print(f"wrote {f}")
    return 0


CALIBRATION_NOTE = 0.01      # a calibrated value more than this (relative) from the parameter file's is named


def calibration_lines(result) -> list[str]:
    """How far calibration moved each base parameter from the parameter file, and why (friction sessions)."""
    start, base, final = result.calibration_start, result.calibration_before, result.calibration_after
    if not final:
        return []
    why = (result.settings.get("session") or {}).get("calibrate_reason", "")
    moved = []
    for key, value in final.items():
        ref = start.get(key, base.get(key, value))
        change = (value - ref) / abs(ref) if ref else (0.0 if value == ref else float("inf"))
        if abs(change) > CALIBRATION_NOTE:
            alone = base.get(key, value)
            moved.append(f"{key} {ref:.5g} -> {alone:.5g} (the base alone) -> {value:.5g} (with the selected "
                         f"effects), {100 * change:+.1f} %")
    if not moved:
        return [f"calibration ({why}): every base parameter within {100 * CALIBRATION_NOTE:g} % of the parameter "
                f"file's value"]
    return [f"calibration ({why}) moved from the parameter file: " + "; ".join(moved)
            + " (refitted on the fit sessions together with each candidate: a selected effect takes over part "
              "of what the file's values stood for)"]


def _params(p: dict, units: dict | None = None) -> str:
    units = units or {}
    return ", ".join(f"{k}={v:.4g}" + (f" {units[k]}" if units.get(k) and units[k] != "1" else "") for k, v in p.items())


def _ratio(x: float, floor: float) -> str:
    return f"{x / floor:.2f}x" if floor and floor > 0 and floor == floor else "?"


def before_after_table(result) -> str:
    """Per signal: RMSE and max |error| before/after on the fit and held-out data, and the noise floor."""
    rows = []
    floors = (result.noise_floor_after or result.noise_floor).get("holdout", {})
    for s in result.signals:
        b, a = result.error_before[s], result.error_after[s]
        hb, ha = result.holdout_error_before[s], result.holdout_error_after[s]
        floor = floors.get(s, {}).get("rms", float("nan"))
        rows.append((s, result_unit(result, s), b["rmse"], a["rmse"],
                     f"{100 * (a['rmse'] / b['rmse'] - 1):+.1f} %" if b["rmse"] else "", hb["rmse"], ha["rmse"],
                     f"{100 * (ha['rmse'] / hb['rmse'] - 1):+.1f} %" if hb["rmse"] else "", floor,
                     _ratio(ha["rmse"], floor), hb["max_abs"], ha["max_abs"]))
    return format_table(("signal", "unit", "fit RMSE before", "after", "change", "held-out RMSE before", "after",
                         "change", "noise floor", "after/floor", "held-out max|e| before", "after"), rows)


def result_unit(result, signal: str) -> str:
    return "N" if result.kind == "friction" else {"hub_angle": "rad", "piston_position": "m", "pressure_rodless": "Pa",
                                                  "pressure_rod": "Pa"}.get(signal, "")


def session_table(result) -> str:
    """Held-out RMSE per held-out session, before and after, with its profile (the fit sessions' or another)."""
    rows = []
    floors = (result.noise_floor_after or result.noise_floor).get("holdout", {})
    for name, entry in result.holdout_sessions.items():
        for s in result.signals:
            b, a = entry["rmse_before"].get(s, float("nan")), entry["rmse_after"].get(s, float("nan"))
            rows.append((name, entry["profile"], s, b, a, _ratio(a, floors.get(s, {}).get("rms", 0.0))))
    return format_table(("held-out session", "profile", "signal", "RMSE before", "after", "after/floor"), rows)


def candidate_table(candidates: list[dict], top: int | None) -> list[str]:
    shown = candidates if top is None else candidates[:top]
    rows = []
    for c in shown:
        note = c["skipped"] or "; ".join([*(f"= {e}" for e in c["equivalent_to"]), *c["flags"]])
        rows.append((c["label"], c["source"], _params(c["params"], c["units"]), c["score"], c["delta_bic"],
                     c["relative_fit"], c["relative_holdout"],
                     "yes" if c["passes"] else "", "" if c["selectable"] else "no", note))
    lines = [format_table(("candidate", "source", "fitted", "score", "dBIC", "fit RMSE ratio", "held-out ratio",
                           "margins", "model change", "equivalent (=) / flags / skipped"), rows)]
    if len(candidates) > len(shown):
        lines.append(f"({len(candidates) - len(shown)} more candidates, all of them with --verbose and in --json)")
    return lines


def report_text(result, top: int = 12, verbose: bool = False) -> str:
    lines = [f"{result.kind} session(s): fit {', '.join(result.fit)}; held out {', '.join(result.holdout)} "
             f"({result.holdout_source}); compared: {', '.join(result.signals)}"]
    floors = result.noise_floor.get("fit", {})
    if floors:
        parts = []
        for s, f in floors.items():
            sources = ", ".join(f"{k} {v:.3g}" for k, v in f.get("sources", {}).items())
            parts.append(f"{s} {f['rms']:.4g} {result_unit(result, s)} ({f['method']}" +
                         (f"; white-noise std of the channels: {sources}" if sources else "") + ")")
        lines.append("noise floor: " + "; ".join(parts))
    lines.append(f"before: {result.verdict_before.get('text', '')}")
    for s, d in result.diagnostics_before.items():
        best = d.get("best_variable", "")
        lag_ms = d["lag_s"] * 1e3 if d["lag_s"] is not None else float("nan")
        lines.append(f"residual of {s}: rms {d['rms']:.4g}, bias {d['bias']:.4g}, best explained by {best} "
                     f"({100 * d['explained'].get(best, 0.0):.0f} %), lag {lag_ms:.2f} ms")
    for src in result.sources:
        report = src.get("report", {})
        if src["source"] == "parameters" and report:
            lines.append(f"parameters: {report.get('screened', 0)} screened ({report.get('probe_evaluations', 0)} "
                         f"model evaluations), fitted: {', '.join(report.get('fitted', [])) or 'none'}")
            if verbose:
                rows = [(r["key"], r["unit"], r["family"], r["value"], r["estimate"], r["explained"],
                         max(r["effect_at_plausible"].values(), default=0.0), "yes" if r["visible"] else "no",
                         ", ".join(r["confounded_with"])) for r in report.get("rows", [])]
                lines.append(format_table(("parameter", "unit", "family", "value", "linearised estimate",
                                           "share of residual", "effect at plausible change / floor", "visible",
                                           "confounded with"), rows))
        for note in src.get("notes", []):
            lines.append(f"  {note}")
    for r in result.rounds:
        base = ", ".join(r["base_effects"]) or "the current model"
        lines.append(f"round {r['round']} (on top of {base}; {r['verdict_before']['verdict']}): "
                     f"{len(r['candidates'])} candidates, best first")
        lines += candidate_table(r["candidates"], None if verbose else top)
        for n in r["selection_notes"]:
            lines.append(f"  {n}")
        lines.append(f"  selected in round {r['round']}: {r['selected'] or 'nothing'}")
    lines.append(f"score: {result.criteria['rank_by']}")
    lines.append(f"selection: {result.criteria['select_if']}")
    lines.append("selected: " + ("; ".join(f"{e['label']} ({_params(e['params'], e['units'])})" +
                                           (f", {e['title']}" if e.get("title") and e["title"] != e["label"] else "")
                                           for e in result.selected_effects) or "nothing"))
    lines.append(f"after: {result.verdict_after.get('text', '')}")
    lines.extend(calibration_lines(result))
    lines.append(before_after_table(result))
    if result.holdout_sessions:
        lines.append(session_table(result))
    for note in result.notes:
        lines.append(f"note: {note}")
    if result.model_out:
        lines.append(f"extended parameter file: {result.model_out}")
    return "\n".join(lines)
