"""refine_open_world: refine on emulated sessions whose cause is NOT in the candidate catalogue.

Each case emulates a rig whose truth differs from the current model by one out-of-catalogue cause (another
moving mass, viscous coefficient, Coulomb level, rod diameter, friction law, ramming mass, support position,
bulk modulus, leakage, joint friction), plus clean sessions and catalogue effects as controls, and cases
whose cause the compared data cannot see (a film parameter at sliding speeds, the bulk modulus under a
pressure-driven replay). Per case: one fit session, two held-out sessions (the fit profile with another noise
seed, and a profile variant of config/emulation.yaml: another excitation). refine runs with its defaults (the
case says where it differs: drive, friction model, calibration). Printed per case: the true cause, the verdict
after, the effect named first (selected; if nothing, the best candidate in brackets), the held-out RMSE
before -> after against the noise floor, and the wall and CPU time of the refine run.

Model-form cases (issue 21, `SEAL_CASES`, "S*" and the clean "C*"): seal-bench sessions of a plain numpy LuGre
seal written outside the model's code (benchmarks/seal_sessions.py), one model-form effect each (a friction
ripple along the stroke, a 80-150 ms delay and a first-order low-pass of the force channel, direction-dependent
friction at one and at two pressure levels, drift, GMS hysteresis), refined with defaults (rig terms
cylinder_seal, its coulomb_viscous default law) and --max-effects 3; held out: the fit profile with another
noise seed and a slower one. The seal's LuGre structure is a law upgrade away from coulomb_viscous, so "named
first" is the first selected effect beyond a friction-law upgrade; the effect counts as named when it or a
candidate the report declares the same term on these data is it. Targets: each effect named first in >= 80 % of
its cases; clean sessions select nothing beyond a friction-law upgrade. A case whose expected law is not in the
structure ladder yet is reported as pending.

Targets (issue 14): the true cause (or its confounded group) named first in >= 80 % of the observable
out-of-catalogue cases; held-out error within 2x the floor after the fix in >= 80 % of them; no clean session
with anything selected; every unobservable case reported as such (the family's blind spot in the report and
nothing selected).

    python -m shell_manipulator_sim.benchmarks refine_open_world            # all cases (long: run it niced)
    python -m shell_manipulator_sim.benchmarks.refine_open_world --cases F2,L1   # a few, by name
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

DESCRIPTION = ("refine on emulated friction and luffing sessions with one out-of-catalogue cause each, clean and "
               "catalogue controls, unobservable causes: cause named, verdict, held-out RMSE vs noise floor")

OPEN, UNOBSERVABLE, CLEAN, CATALOGUE = "open", "unobservable", "clean", "catalogue"
FRICTION_VARIANT, LUFFING_VARIANT = "friction_speeds", "luffing_short_swing"


@dataclass(frozen=True)
class Case:
    name: str
    session: str                         # friction_id | luffing_load
    cause: str                           # the truth, for the table
    expected: tuple[str, ...] = ()       # cause keys that count as naming it (any)
    params: dict = field(default_factory=dict)        # rig-file changes of the emulated truth
    emulation: tuple[str, ...] = ()      # emulation-config changes of the truth (dotted=value)
    effects: dict = field(default_factory=dict)       # injected catalogue effects
    kind: str = OPEN
    refine: dict = field(default_factory=dict)        # refine_sessions options
    family: str = ""                     # unobservable: the family (or parameter) the report must call unseen
    variant: str = ""                    # profile variant of the second held-out session (default per kind;
                                         # "none": the fit profile, as a valve-driven replay follows the rig
                                         # file's one reference)


CASES = (
    # ---- friction sessions (shell_cylinder rig terms, the rig file's lugre_film friction)
    Case("F1", "friction_id", "moving mass 60 -> 66 kg", ("rig_terms.moving_mass",),
         emulation=("sessions.friction_id.moving_mass=66.0",)),
    Case("F2", "friction_id", "viscous coefficient k2 x 1.3", ("friction.k2",), params={"friction.k2": 1560.0}),
    Case("F3", "friction_id", "Coulomb level F_c x 1.2 (held out after a 30 s dwell)", ("friction.F_c",),
         params={"friction.F_c": 312.0}, variant="friction_dwell"),
    Case("F4", "friction_id", "rod diameter 28 -> 29 mm (rod-side area -3.3 %)",
         ("rig_terms.area_rod", "rig_terms.area_rodless", "sensor_scale@pressure_rod"),
         params={"hydraulics.rod_diameter": 0.029}),
    Case("F5", "friction_id", "the rig's LuGre-film friction (presliding, Stribeck, film) under a calibrated "
         "Coulomb + viscous model",
         ("friction.model",), refine={"model": "coulomb_viscous", "calibrate": True}),
    Case("F6", "friction_id", "viscous lag T_c 0.02 -> 0.05 s", ("friction.T_c",), params={"friction.T_c": 0.05}),
    Case("F7", "friction_id", "film time constant in dwell tau_h0 8 -> 40 s (acts in the rests, not compared)",
         kind=UNOBSERVABLE, params={"friction.tau_h0": 40.0}, family="friction.tau_h0"),
    Case("F8", "friction_id", "clean", kind=CLEAN),
    Case("F9", "friction_id", "catalogue: direction asymmetric friction 1.3", ("direction_asymmetric_friction",),
         effects={"direction_asymmetric_friction": 1.3}, kind=CATALOGUE),
    Case("F10", "friction_id", "catalogue: rodless transducer gain 1.03 (the same size as an area error)",
         ("sensor_scale@pressure_rodless", "rig_terms.area_rodless"), effects={"sensor_scale@pressure_rodless": 1.03},
         kind=CATALOGUE),
    # ---- luffing sessions (luffing_load; pressure-driven replay unless said)
    Case("L1", "luffing_load", "ramming mass 120 -> 132 kg", ("structure.ramming_mass.mass",),
         params={"structure.ramming_mass.mass": 132.0}),
    Case("L2", "luffing_load", "cylinder viscous coefficient k2 x 1.3", ("friction.k2",),
         params={"friction.k2": 1560.0}),
    Case("L3", "luffing_load", "bulk modulus x 0.5 (valve drive)", ("hydraulics.bulk_modulus",),
         params={"hydraulics.bulk_modulus": 3.5e8}, refine={"drive": "valve"}, variant="none"),
    Case("L4", "luffing_load", "internal leakage x 5 (valve drive)", ("hydraulics.leakage_coefficient",),
         params={"hydraulics.leakage_coefficient": 5.0e-13}, refine={"drive": "valve"}, variant="none"),
    Case("L5", "luffing_load", "cylinder support 5 mm lower", ("hydraulics.support_position[1]",),
         params={"hydraulics.support_position": [-0.22, -0.745]}),
    Case("L6", "luffing_load", "joint friction coefficient 0.1 -> 0.2", ("joints.friction_coefficient",),
         params={"joints.friction_coefficient": 0.2}),
    Case("L7", "luffing_load", "bulk modulus x 0.5 under a pressure-driven replay", kind=UNOBSERVABLE,
         params={"hydraulics.bulk_modulus": 3.5e8}, family="hydraulic chambers"),
    Case("L8", "luffing_load", "clean", kind=CLEAN),
    Case("L9", "luffing_load", "catalogue: joint viscous damping 100 N m s/rad", ("joint_viscous_damping",),
         effects={"joint_viscous_damping": 100.0}, kind=CATALOGUE),
)
QUICK = ("F2", "F8", "L1")


@dataclass(frozen=True)
class SealCase:
    """A model-form case on synthetic seal-bench sessions (benchmarks/seal_sessions.py)."""

    name: str
    effect: str                          # seal_sessions.EFFECTS
    magnitude: float
    cause: str
    expected: tuple[str, ...] = ()       # labels / cause keys that count as naming it (empty: clean)
    levels: tuple[float, ...] = (3.0,)   # bar: one fit and two held-out sessions per level
    pressure_law: bool = True            # the seal's Coulomb level grows with the pressure (0.5 N/bar)
    law: str = ""                        # an expected law upgrade by its label (e.g. friction.hysteresis=gms)


SEAL_CASES = (
    SealCase("S1", "ripple", 0.10, "friction ripple +-10 %, period 6 mm", ("position_periodic_friction",)),
    SealCase("S2", "ripple", 0.06, "friction ripple +-6 %, period 6 mm, 5 bar", ("position_periodic_friction",),
             levels=(5.0,)),
    SealCase("S3", "delay", 0.08, "force channel 80 ms late", ("sensor_delay@external_force",)),
    SealCase("S4", "delay", 0.15, "force channel 150 ms late", ("sensor_delay@external_force",)),
    SealCase("S5", "filter", 0.05, "force channel first-order low-pass, 50 ms", ("sensor_lag@external_force",)),
    SealCase("S6", "filter", 0.10, "force channel first-order low-pass, 100 ms", ("sensor_lag@external_force",)),
    SealCase("S7", "asymmetry", 1.3, "retraction friction x 1.3, one pressure level",
             ("direction_asymmetric_friction",)),
    SealCase("S8", "asymmetry", 1.3, "retraction friction x 1.3, two pressure levels",
             ("direction_asymmetric_friction",), levels=(2.0, 5.0), pressure_law=False),
    SealCase("S9", "drift", 0.006, "friction drifting +0.6 %/s", ("friction_drift",)),
    SealCase("S10", "drift", -0.004, "friction drifting -0.4 %/s, 5 bar", ("friction_drift",), levels=(5.0,)),
    SealCase("S11", "gms", 0.0, "GMS hysteresis (4 elements) in place of the LuGre bristle",
             ("friction.hysteresis=gms",), law="friction.hysteresis=gms"),
    SealCase("C1", "clean", 0.0, "clean, 3 bar"),
    SealCase("C2", "clean", 0.0, "clean, 5 bar", levels=(5.0,)),
)
LAW_KEYS = ("friction.model", "friction.film_form", "friction.zeta_reading", "effects.film_dynamics",
            "friction.hysteresis")


def _is_law(entry: dict) -> bool:
    return entry["source"] == "structure" and any(k in LAW_KEYS for k in entry.get("settings", {}))


def _seal_sessions(case: SealCase, duration: float):
    from .seal_sessions import Seal, seal_session

    seal = Seal() if case.pressure_law else Seal(F_c0=3.0, c_p=0.0)
    fit, hold = [], []
    for i, level in enumerate(case.levels):
        fit.append(seal_session(f"{case.name}_fit_{level:g}bar", level, 100 + i, case.effect, case.magnitude,
                                duration, seal))
        hold.append(seal_session(f"{case.name}_hold_{level:g}bar", level, 200 + i, case.effect, case.magnitude,
                                 duration, seal))
        hold.append(seal_session(f"{case.name}_slow_{level:g}bar", level, 300 + i, case.effect, case.magnitude,
                                 duration, seal, speed_factor=0.6))
    return fit, hold


def _named_beyond_law(result) -> tuple[str, set[str], bool, list[str]]:
    """(label named first beyond a law upgrade, the keys it and its declared equivalents stand for, selected?,
    the law upgrades selected)."""
    laws, label, entry = [], "", None
    for r in result.rounds:
        if r["selected"] is None:
            continue
        e = _entry_in(r, r["selected"])
        if e is not None and _is_law(e):
            laws.append(e["label"])
            continue
        label, entry = r["selected"], e
        same = [p for p in r.get("same_term", []) if label in p["candidates"]]
        break
    selected = entry is not None
    if entry is None:
        last = result.rounds[-1]
        entry = next((c for c in last["candidates"] if c["selectable"] and not c["skipped"] and not _is_law(c)), None)
        label = entry["label"] if entry else ""
        same = []
    keys = set()
    if entry is not None:
        keys |= {entry["label"], entry["name"], *entry["causes"]}
        if entry.get("signal"):
            keys.add(f"{entry['name']}@{entry['signal']}")
        others = set(entry["equivalent_to"]) | {c for p in same for c in p["candidates"]}
        for other in others:
            e = _entry(result, other)
            keys |= {other, *(e["causes"] if e else ())}
    return label, keys, selected, laws


def _entry_in(round_entry: dict, label: str):
    return next((c for c in round_entry["candidates"] if c["label"] == label), None)


def run_seal_case(case: SealCase, duration: float = 40.0, max_effects: int = 3) -> dict:
    from ..params import load_params
    from ..refine import refine_sessions

    pending = False
    if case.law:
        import dataclasses

        from ..params import Friction

        key, _, value = case.law.partition("=")
        pending = key.removeprefix("friction.") not in {f.name for f in dataclasses.fields(Friction)}
    fit, holdout = _seal_sessions(case, duration)
    wall, cpu = time.perf_counter(), time.process_time()
    run = refine_sessions(fit, holdout, load_params(), rig_terms="cylinder_seal", max_effects=max_effects)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    r = run.result
    label, keys, selected, laws = _named_beyond_law(r)
    s = r.signals[0]
    floor = (r.noise_floor_after or r.noise_floor)["holdout"][s]["rms"]
    if case.law:
        named = case.law in laws
        label = laws[0] if laws else label
    else:
        named = bool(set(case.expected) & keys) and selected
    return {"case": case.name, "kind": "clean" if not case.expected else "model_form", "effect": case.effect,
            "cause": case.cause, "named": label, "selected": selected, "law_upgrades": laws,
            "selected_effects": r.selected, "beyond_law": [x for x in r.selected if x not in laws],
            "cause_named": named, "pending": pending, "verdict": r.verdict_after["text"],
            "same_term": [p["text"] for p in r.same_term],
            "holdout_before": r.holdout_error_before[s]["rmse"], "holdout_after": r.holdout_error_after[s]["rmse"],
            "floor": floor, "wall_s": wall, "cpu_s": cpu}


def print_seal_row(row: dict) -> None:
    if row["kind"] == "clean":
        ok = "nothing beyond a law upgrade " + ("yes" if not row["beyond_law"] else "NO")
    else:
        ok = ("named first " + ("yes" if row["cause_named"] else "NO")) + (" (pending: the law is not in the "
                                                                             "ladder yet)" if row["pending"] else "")
    print(f"{row['case']:4s} {row['effect']:10s} {row['cause']}\n     selected: {', '.join(row['selected_effects']) or 'nothing'}"
          f"\n     named first beyond the law: {row['named'] if row['selected'] else '[' + row['named'] + '] (nothing selected)'}"
          f"\n     verdict: {row['verdict']}\n     held out: {row['holdout_before']:.3g} -> {row['holdout_after']:.3g} N "
          f"(floor {row['floor']:.3g}, {row['holdout_after'] / row['floor']:.2f}x)"
          + "".join(f"\n     same term: {t}" for t in row["same_term"]) +
          f"\n     {ok}; refine {row['wall_s']:.1f} s wall, {row['cpu_s']:.1f} s CPU", flush=True)


def seal_summary(rows: list[dict]) -> dict:
    by_effect: dict[str, list[dict]] = {}
    for row in rows:
        if row["kind"] == "model_form":
            by_effect.setdefault(row["effect"], []).append(row)
    shares = {e: sum(r["cause_named"] for r in rs) / len(rs) for e, rs in by_effect.items()}
    return {"named_first_share": shares,
            "pending": sorted({r["effect"] for r in rows if r["pending"]}),
            "effects_at_80": sorted(e for e, v in shares.items() if v >= 0.8),
            "effects_below_80": sorted(e for e, v in shares.items() if v < 0.8
                                       and not all(r["pending"] for r in by_effect[e])),
            "clean_beyond_law": {r["case"]: r["beyond_law"] for r in rows if r["kind"] == "clean"}}


def _sessions(case: Case, duration: float | None):
    from ..params import load_params, replace_params
    from ..refine import SessionSignals
    from ..rig.config import load_emulation_config
    from ..rig.sessions import emulate_session

    truth = replace_params(load_params(), case.params) if case.params else load_params()
    variant = case.variant or (FRICTION_VARIANT if case.session == "friction_id" else LUFFING_VARIANT)
    variant = None if variant == "none" else variant
    out = []
    for role, seed, var in (("fit", 41, None), ("holdout", 42, None), (f"holdout_{variant or 'b'}", 43, variant)):
        config = load_emulation_config(None, list(case.emulation), var)
        session = emulate_session(case.session, dict(case.effects), seed=seed, config=config, params=truth,
                                  duration=duration)
        out.append(SessionSignals(f"{case.name}_{role}", session.signals))
    return out[0], out[1:]


def _base_params(case: Case):
    from ..params import load_params, replace_params
    from ..rig.config import load_emulation_config
    from ..rig.profiles import luffing_overrides

    if case.session == "friction_id":
        return load_params()
    return replace_params(load_params(), luffing_overrides(getattr(load_emulation_config().sessions, case.session)))


def _entry(result, label):
    for r in result.rounds:
        for c in r["candidates"]:
            if c["label"] == label:
                return c
    return None


def _named(result) -> tuple[str, set[str], bool]:
    """(label named first, the cause keys it and its equivalents stand for, selected?)"""
    first = result.rounds[0]
    label = first["selected"]
    selected = label is not None
    if label is None:
        top = next((c for c in first["candidates"] if c["selectable"] and not c["skipped"]), None)
        label = top["label"] if top else ""
    entry = _entry(result, label)
    keys = set()
    if entry is not None:
        keys |= {entry["label"], entry["name"], *entry["causes"]}
        for other in entry["equivalent_to"]:
            e = _entry(result, other)
            keys |= {other, *(e["causes"] if e else ())}
    return label, keys, selected


def run_case(case: Case, duration: float | None = None) -> dict:
    from ..refine import refine_sessions

    fit, holdout = _sessions(case, duration)
    wall, cpu = time.perf_counter(), time.process_time()
    run = refine_sessions([fit], holdout, _base_params(case), **case.refine)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    r = run.result
    label, keys, selected = _named(r)
    floors = {s: (r.noise_floor_after or r.noise_floor)["holdout"][s]["rms"] for s in r.signals}
    before = {s: r.holdout_error_before[s]["rmse"] for s in r.signals}
    after = {s: r.holdout_error_after[s]["rmse"] for s in r.signals}
    notes = [n for src in r.sources for n in src["notes"]]
    reported = any(case.family and case.family in n and "not observable" in n for n in notes)
    out = {"case": case.name, "kind": case.kind, "cause": case.cause, "verdict_before": r.verdict_before["verdict"],
           "verdict": r.verdict_after["verdict"], "verdict_text": r.verdict_after["text"], "named": label,
           "selected": selected, "selected_effects": r.selected,
           "cause_named": bool(set(case.expected) & keys) and selected,
           "holdout_before": before, "holdout_after": after, "floor": floors,
           "within_2x_floor": all(after[s] <= 2.0 * floors[s] for s in r.signals),
           "blind_spot_reported": reported, "wall_s": wall, "cpu_s": cpu, "evaluations": r.evaluations}
    return out


def _fmt(x: float) -> str:
    return f"{x:.3g}" if math.isfinite(x) else "nan"


def print_row(row: dict) -> None:
    errors = "; ".join(f"{s} {_fmt(row['holdout_before'][s])} -> {_fmt(row['holdout_after'][s])} "
                       f"(floor {_fmt(row['floor'][s])}, {row['holdout_after'][s] / row['floor'][s]:.2f}x)"
                       for s in row["floor"])
    named = row["named"] if row["selected"] else f"[{row['named']}] (nothing selected)"
    ok = {OPEN: "cause " + ("yes" if row["cause_named"] else "NO") + ", <=2x floor " +
          ("yes" if row["within_2x_floor"] else "NO"),
          CATALOGUE: "cause " + ("yes" if row["cause_named"] else "NO"),
          CLEAN: "nothing selected " + ("yes" if not row["selected"] else "NO"),
          UNOBSERVABLE: "reported " + ("yes" if row["blind_spot_reported"] and not row["selected"] else "NO")}
    print(f"{row['case']:4s} {row['kind']:12s} {row['cause']}\n     verdict: {row['verdict_before']} -> "
          f"{row['verdict_text']}\n     named first: {named}\n     held out: {errors}\n     {ok[row['kind']]}; "
          f"refine {row['wall_s']:.1f} s wall, {row['cpu_s']:.1f} s CPU, {row['evaluations']} evaluations",
          flush=True)


def summary(rows: list[dict]) -> dict:
    opened = [r for r in rows if r["kind"] == OPEN]
    out = {"cases": len(rows),
           "open_cases": len(opened),
           "cause_named_share": sum(r["cause_named"] for r in opened) / len(opened) if opened else math.nan,
           "within_2x_floor_share": sum(r["within_2x_floor"] for r in opened) / len(opened) if opened else math.nan,
           "clean_with_selection": sum(r["selected"] for r in rows if r["kind"] == CLEAN),
           "unobservable_reported": [r["case"] for r in rows if r["kind"] == UNOBSERVABLE
                                     and r["blind_spot_reported"] and not r["selected"]],
           "unobservable_not_reported": [r["case"] for r in rows if r["kind"] == UNOBSERVABLE
                                         and not (r["blind_spot_reported"] and not r["selected"])],
           "catalogue_named": sum(r["cause_named"] for r in rows if r["kind"] == CATALOGUE),
           "catalogue_cases": sum(1 for r in rows if r["kind"] == CATALOGUE),
           "wall_s": {k: [round(r["wall_s"], 1) for r in rows if r["case"].startswith(k)] for k in ("F", "L")},
           "cpu_s": {k: [round(r["cpu_s"], 1) for r in rows if r["case"].startswith(k)] for k in ("F", "L")}}
    return out


def run(quick: bool = False, names: list[str] | None = None) -> dict:
    cases = [c for c in CASES if (names is None and (not quick or c.name in QUICK)) or (names and c.name in names)]
    rows = []
    for case in cases:
        row = run_case(case, duration=(20.0 if case.session == "friction_id" else None) if quick else None)
        print_row(row)
        rows.append(row)
    out: dict = {}
    if rows:
        s = summary(rows)
        print(f"summary: cause named first in {s['cause_named_share']:.0%} of {s['open_cases']} observable "
              f"out-of-catalogue cases (target >= 80 %); held-out within 2x the floor in "
              f"{s['within_2x_floor_share']:.0%} (target >= 80 %); clean sessions with a selection: "
              f"{s['clean_with_selection']} (target 0); unobservable reported: {s['unobservable_reported']}, not: "
              f"{s['unobservable_not_reported']}; catalogue controls named: {s['catalogue_named']}/"
              f"{s['catalogue_cases']}; refine wall time per run F {s['wall_s']['F']} s, L {s['wall_s']['L']} s",
              flush=True)
        out = {"summary": s, "rows": rows}
    seal = [c for c in SEAL_CASES if (names is None and not quick) or (names and c.name in names)
            or (quick and names is None and c.name in ("S1", "C1"))]
    seal_rows = []
    for case in seal:
        row = run_seal_case(case, duration=30.0 if quick else 40.0)
        print_seal_row(row)
        seal_rows.append(row)
    if seal_rows:
        s = seal_summary(seal_rows)
        print("model-form summary: named first (beyond a law upgrade) per effect: " +
              ", ".join(f"{e} {v:.0%}" for e, v in s["named_first_share"].items()) +
              f" (target >= 80 %); pending: {s['pending'] or 'none'}; clean sessions, selected beyond a law "
              f"upgrade: {s['clean_beyond_law']} (target: none)", flush=True)
        out.update({"model_form_summary": s, "model_form_rows": seal_rows})
    return out


if __name__ == "__main__":
    import argparse
    import json

    parser = argparse.ArgumentParser(prog="python -m shell_manipulator_sim.benchmarks.refine_open_world")
    parser.add_argument("--cases", default="", help="comma-separated case names (default: all)")
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    result = run(args.quick, [c for c in args.cases.split(",") if c] or None)
    print(json.dumps({k: v for k, v in result.items() if "summary" in k}, default=float))
