"""Recipe of the sample rig sessions in bags/ (the only place their injected effects are named).

Regenerate all, or some by name:

    .venv/bin/python test/sample_bags.py [NAME ...]

in reproducible mode (solver.reproducible, README "Reproducibility"): the script restarts itself with the pinned
BLAS kernels (numerics.REPRODUCIBLE_ENVIRONMENT), so every machine with the same wheel set writes the same
samples. test_emulate.py checks that the stored bags are what this recipe produces, bit for bit, and that bags/
names no effect.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BAGS = ROOT / "bags"

# name -> (session, injected effects, seed)
SAMPLE_BAGS: dict[str, tuple[str, dict[str, float], int]] = {
    "friction_id_clean": ("friction_id", {}, 1),
    "friction_id_a": ("friction_id", {"direction_asymmetric_friction": 1.35}, 2),
    "friction_id_b": ("friction_id", {"direction_asymmetric_friction": 1.35}, 3),   # held out for validation
    "luffing_load_clean": ("luffing_load", {}, 4),
    "luffing_noload_clean": ("luffing_noload", {}, 5),
}


def emulate(name: str):
    """The session of a sample bag in reproducible mode (the process must have the pinned BLAS kernels)."""
    from shell_manipulator_sim.params import load_params, replace_params
    from shell_manipulator_sim.rig.sessions import emulate_session

    session, effects, seed = SAMPLE_BAGS[name]
    params = replace_params(load_params(), {"solver.reproducible": True})
    return emulate_session(session, effects, seed=seed, params=params)


def make(name: str) -> dict[str, int]:
    return emulate(name).write_bag(BAGS / name)


def main(argv: list[str]) -> int:
    from shell_manipulator_sim.numerics import REPRODUCIBLE_ENVIRONMENT

    if any(os.environ.get(k) != v for k, v in REPRODUCIBLE_ENVIRONMENT.items()):
        # OpenBLAS reads its core type when it loads: start again with it pinned
        os.execve(sys.executable, [sys.executable, __file__, *argv], {**os.environ, **REPRODUCIBLE_ENVIRONMENT})
    names = argv or list(SAMPLE_BAGS)
    for name in names:
        if name not in SAMPLE_BAGS:
            print(f"error: unknown sample bag {name!r} (known: {', '.join(SAMPLE_BAGS)})", file=sys.stderr)
            return 2
    for name in names:
        counts = make(name)
        size = sum(p.stat().st_size for p in (BAGS / name).rglob("*") if p.is_file())
        print(f"{name}: {sum(counts.values())} messages on {len(counts)} topics, {size / 1e6:.2f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
