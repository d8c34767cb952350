"""diagnose_fleet: `diagnose` on an emulated fleet of rotary vane actuators in their logger's format.

The fleet (rig/fleet.py emulated_fleet): healthy units with unit-to-unit spread of inertia, friction,
displacement and gauge gains and zeros (rig/fleet.py SPREAD), and faulty units with a seal wearing along the
stroke, a seal defect (the whole friction level up), a damaged gear tooth (a torque ripple at the mesh period)
and a port gauge reading high, each at three sizes. Every unit's logs are written as the logger writes them and
imported unedited with msg_configs/imports/rotary_vane.yaml (gauge scale unknown: relative units). The first
BASELINE healthy units are the baseline; the other healthy units and all faulty ones are checked.

Targets (issue 22): healthy units called like the baseline in >= 90 %; faults named first (or as a declared
equivalent) in >= 80 %.

    python -m shell_manipulator_sim.benchmarks diagnose_fleet
    python -m shell_manipulator_sim.benchmarks.diagnose_fleet --dask --workers 2     # the checks on Dask
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

DESCRIPTION = ("diagnose on an emulated rotary vane fleet (logger format, unit-to-unit spread, seal wear / defect, "
               "gear tooth, gauge gain): healthy called like the baseline, faults named")

BASELINE = 5
HEALTHY_CHECKED = 6
SIZES = {"seal_wear": (0.4, 0.5, 0.6), "seal_defect": (1.3, 1.5, 1.7), "gear_tooth": (4.0, 6.0, 8.0),
         "gauge_gain": (1.03, 1.04, 1.05)}


def build_fleet(folder: Path, quick: bool, seed: int = 0):
    """Write and import the fleet; (units in order, {unit: bag})."""
    from ..io.importer import import_to_bag
    from ..rig.fleet import FleetUnit, rotary_vane_logs, unit_truth

    healthy = (3 + 2) if quick else (BASELINE + HEALTHY_CHECKED)
    plan = [("", 0.0)] * healthy
    for fault, sizes in SIZES.items():
        plan += [(fault, s) for s in (sizes[1:2] if quick else sizes)]
    units, bags = [], {}
    (folder / "bags").mkdir(parents=True, exist_ok=True)
    for i, (fault, size) in enumerate(plan):
        name = f"unit_{i + 1:02d}"
        unit_seed = seed * 1000 + i
        truth = unit_truth(unit_seed, 1.0, fault or None, size if fault else None)
        logs = folder / "logs" / name
        rotary_vane_logs(logs, unit_seed, truth, unit_name=f"HRA 07-{i + 1:02d}")
        bag = folder / "bags" / name
        import_to_bag(logs, "rotary_vane", bag)
        units.append(FleetUnit(name, logs, fault, size, truth))
        bags[name] = str(bag)
    return units, bags


def run(quick: bool = False, dask: str | None = None, workers: int | None = None, seed: int = 0) -> dict:
    from ..diagnose.baseline import build_baseline
    from ..diagnose.check import LIKE, check_units, is_named
    from ..parallel import case_mapper
    from ..rig.fleet import FAULTS

    started = time.perf_counter()
    cpu0 = time.process_time()
    with tempfile.TemporaryDirectory(prefix="diagnose_fleet_") as tmp:
        folder = Path(tmp)
        units, bags = build_fleet(folder, quick, seed)
        written = time.perf_counter() - started
        n_base = 3 if quick else BASELINE
        baseline_units = {u.name: (bags[u.name],) for u in units[:n_base]}
        checked = units[n_base:]
        baseline = build_baseline(baseline_units, "rotary_vane", folder)
        with case_mapper(dask, workers) as mapper:
            findings = check_units({u.name: (bags[u.name],) for u in checked}, baseline, mapper=mapper)
    print(f"fleet: {len(units)} units ({n_base} baseline, {len(checked)} checked), written and imported in "
          f"{written:.0f} s; baseline threshold {baseline.threshold:.4g} {baseline.force_unit} "
          f"({baseline.threshold_rule})")
    for w in baseline.weaknesses:
        print(f"baseline weakness: {w}")
    rows, healthy_ok, healthy_n, fault_ok, fault_n = [], 0, 0, 0, 0
    per_fault: dict[str, list[int]] = {}
    for unit, f in zip(checked, findings):
        if unit.fault:
            ok = f["verdict"] != LIKE and is_named(f, FAULTS[unit.fault].names)
            fault_n += 1
            fault_ok += ok
            per_fault.setdefault(unit.fault, [0, 0])
            per_fault[unit.fault][0] += ok
            per_fault[unit.fault][1] += 1
        else:
            ok = f["verdict"] == LIKE
            healthy_n += 1
            healthy_ok += ok
        effect = f["effect"]
        zmax = max((abs(v) for v in f["parameter_z"].values()), default=0.0)
        rows.append((unit.name, f"{unit.fault} {unit.magnitude:g}" if unit.fault else "healthy", f["verdict"],
                     f"{f['structure_ratio']:.2f}x", f"{zmax:.1f}", effect["label"] if effect else "", effect["size"] if effect else "",
                     ", ".join(f["equivalents"]), f["sure"] or "", "ok" if ok else "MISS"))
    from ..commands._common import format_table

    print(format_table(("unit", "truth", "verdict", "structure", "largest |z|", "effect", "size", "equivalents",
                        "how sure", ""), rows))
    wall = time.perf_counter() - started
    cpu = time.process_time() - cpu0
    healthy_share = healthy_ok / healthy_n if healthy_n else float("nan")
    fault_share = fault_ok / fault_n if fault_n else float("nan")
    print(f"healthy called like the baseline: {healthy_ok}/{healthy_n} ({100 * healthy_share:.0f} %, target >= 90 %)")
    print(f"faults named first or as a declared equivalent: {fault_ok}/{fault_n} ({100 * fault_share:.0f} %, target "
          f">= 80 %): " + ", ".join(f"{k} {v[0]}/{v[1]}" for k, v in per_fault.items()))
    print(f"wall time {wall:.0f} s, CPU of this process {cpu:.0f} s" + (f" (checks on Dask {dask})" if dask else ""))
    return {"units": len(units), "checked": len(checked), "healthy_like": healthy_share, "faults_named": fault_share,
            "per_fault": {k: v[0] / v[1] for k, v in per_fault.items()}, "threshold": baseline.threshold,
            "wall_s": wall, "cpu_s": cpu}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m shell_manipulator_sim.benchmarks.diagnose_fleet")
    parser.add_argument("--quick", action="store_true", help="a smaller fleet (smoke run)")
    parser.add_argument("--dask", nargs="?", const="local", default=None, metavar="ADDRESS")
    parser.add_argument("--workers", type=int, default=None, metavar="N", help="--dask local: worker processes")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    run(args.quick, args.dask, args.workers, args.seed)
    return 0


if __name__ == "__main__":
    sys.exit(main())
