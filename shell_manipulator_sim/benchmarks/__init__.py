"""Benchmarks: speed targets are measured here and printed as numbers and ratios, never asserted in tests.

    python -m shell_manipulator_sim.benchmarks            # all
    python -m shell_manipulator_sim.benchmarks simulate   # one
    make bench

Each module in BENCHMARKS has `DESCRIPTION` and `run(quick: bool) -> dict` (it prints its own lines and
returns the measured numbers, which the runner prints as one JSON line at the end).
"""
from __future__ import annotations

# name -> module; a benchmark is listed once it exists
BENCHMARKS: dict[str, str] = {
    "simulate": "shell_manipulator_sim.benchmarks.simulate",
    "streaming": "shell_manipulator_sim.benchmarks.streaming",
    "friction_fit": "shell_manipulator_sim.benchmarks.friction_fit",
    "comparison_node": "shell_manipulator_sim.benchmarks.comparison_node",
    "comparison_live_view": "shell_manipulator_sim.benchmarks.comparison_live_view",
    "simulator_node": "shell_manipulator_sim.benchmarks.simulator_node",
    "refine_open_world": "shell_manipulator_sim.benchmarks.refine_open_world",
    "diagnose_fleet": "shell_manipulator_sim.benchmarks.diagnose_fleet",
    "seal_reference": "shell_manipulator_sim.benchmarks.seal_reference",
}
# run only when named (tens of minutes on two cores): `python -m shell_manipulator_sim.benchmarks refine_open_world`;
# diagnose_fleet: about 4 min of CPU (8-14 min wall on a shared two-core machine)
LONG = ("refine_open_world", "diagnose_fleet")
