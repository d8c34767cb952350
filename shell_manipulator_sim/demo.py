"""`make demo`: run the pipeline that exists end to end and print a short summary.

Steps are added as the suite grows; each prints a few lines. Output files go to ./demo_out/.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

OUT = Path.cwd() / "demo_out"


def step_configuration() -> None:
    from .params import default_params_path, load_params
    from .topics import load_topics

    params = load_params()
    catalog = load_topics()
    s, j, h = params.structure, params.joints, params.hydraulics
    moving = 2 * s.hub_mass + s.ramming_mass.mass + (s.shell.mass if params.effects.shell_load else 0.0)
    print(f"rig parameters: {default_params_path()}")
    print(f"  clearance c = {j.radial_clearance * 1e3:.3f} mm, c_a = {j.axial_clearance * 1e3:.3f} mm, "
          f"R_J = {j.journal_radius * 1e3:.1f} mm, L = {j.contact_length * 1e3:.0f} mm, E* = {j.effective_modulus:.3g} Pa")
    print(f"  cylinder {h.bore_diameter * 1e3:.0f}/{h.rod_diameter * 1e3:.0f} mm: s_A = {h.area_rodless:.4g} m^2, "
          f"s_B = {h.area_rod_side:.4g} m^2, K_q = {h.valve.flow_gain:.3g} m^3/(s sqrt(Pa))")
    print(f"  lumped masses (hubs, ramming, shell): {moving:.1f} kg; swing {math.degrees(params.motion.swing_angle):.0f} deg "
          f"in {params.motion.swing_duration} s after {params.motion.settle_time} s")
    on = [name for name, value in vars(params.effects).items() if value]
    print(f"  effects on: {', '.join(on)}")
    for namespace in ("sim", "rig", "comparison"):
        topics = catalog.topics(namespace)
        print(f"topics /{namespace}: {len(topics)} topics, {sum(len(t.signals) for t in topics)} signals")


def step_simulation() -> None:
    from .commands.simulate import format_summary
    from .model.simulation import simulate, summary, write_simulation_bag
    from .params import load_params

    params = load_params()
    result = simulate(params)          # valve-driven loaded luffing, params.motion (2 s)
    bag = OUT / "simulation"
    counts = write_simulation_bag(bag, result)
    out = summary(result)
    out.update(bag=str(bag), messages=sum(counts.values()))
    print("  " + format_summary(out).replace("\n", "\n  "))


def _command(*argv: str) -> None:
    """A step through the CLI, as a rig engineer would type it (shown first)."""
    from . import cli

    print("  $ shell-manipulator " + " ".join(argv), flush=True)
    code = cli.main(list(argv))
    if code != 0:
        raise SystemExit(code)


def step_compare() -> None:
    """The paper's validation set-up: the model driven by a session's measured chamber pressures."""
    from .resources import bags_dir

    _command("compare", str(bags_dir() / "luffing_load_clean"), "--simulate", "--quiet",
             "--csv", str(OUT / "compare_luffing_load.csv"))


def step_identify() -> None:
    """Modified LuGre-film friction from the emulated friction-identification session (known truth)."""
    from .params import default_params_path
    from .resources import bags_dir

    _command("identify-friction", str(bags_dir() / "friction_id_clean"), "--particles", "30", "--iterations", "100",
             "--truth", str(default_params_path()), "--out", str(OUT / "identified_friction.yaml"))


def step_refine() -> None:
    """refine on a bundled session with an undeclared effect, the second session held out."""
    from .commands.refine import before_after_table
    from .refine import refine_sessions, write_extended_params
    from .resources import bags_dir

    bags = bags_dir()
    run = refine_sessions([bags / "friction_id_a"], [bags / "friction_id_b"])
    r = run.result
    top = r.candidates[:3]
    print(f"refine bags/friction_id_a (held out: bags/friction_id_b), {len(r.candidates)} candidate effects; best: "
          + "; ".join(f"{c['label']} (score {c['score']:.0f}, held-out RMSE x{c['relative_holdout']:.3f})" for c in top))
    print("selected: " + (", ".join(f"{e['name']} " + ", ".join(f"{k} = {v:.4g}" for k, v in e["params"].items())
                                    for e in r.selected_effects) or "nothing"))
    print(before_after_table(r))
    path = write_extended_params(OUT / "refined_params.yaml", run)
    print(f"extended parameter file: {path}")


STEPS = [("configuration", step_configuration), ("simulation (rigid frame, valve-driven luffing)", step_simulation),
         ("compare: pressure-driven simulation against the rig session bags/luffing_load_clean", step_compare),
         ("friction identification (MELPSO, quick: 30 particles x 100 iterations)", step_identify),
         ("refine: residual -> missing effect -> error before and after", step_refine)]


def main() -> int:
    OUT.mkdir(exist_ok=True)
    for title, step in STEPS:
        print(f"== {title}")
        step()
    return 0


if __name__ == "__main__":
    sys.exit(main())
