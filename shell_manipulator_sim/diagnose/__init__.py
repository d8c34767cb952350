"""Fleet diagnosis: a healthy baseline, the units to check, and what differs.

    from shell_manipulator_sim.diagnose import build_baseline, check_units
    baseline = build_baseline({"unit_01": ["u1_bag"], "unit_02": ["u2_bag"], ...}, rig_terms="rotary_vane",
                              workdir=tmp)
    findings = check_units({"unit_07": ["u7_bag"]}, baseline)
    findings[0]["verdict"]            # "like the baseline" or "differs"
    findings[0]["effect"]["label"]    # e.g. "gear_mesh_ripple", with its size, equivalents and how sure

Modules: units (a unit's sessions by name), baseline (the healthy units' pooled identification, each healthy
unit's distance from the others' model: the spread that sets what counts as "like the baseline", and what the
baseline cannot say), check (a unit against the baseline; beyond the healthy spread, refine's open-world loop
names the effect), report (table, JSON, figures).
"""
from __future__ import annotations

__all__ = ["build_baseline", "check_units", "Baseline", "parse_units"]


def __getattr__(name: str):
    # lazy: importing the package compiles nothing
    if name in ("build_baseline", "Baseline"):
        from . import baseline

        return getattr(baseline, name)
    if name == "check_units":
        from .check import check_units

        return check_units
    if name == "parse_units":
        from .units import parse_units

        return parse_units
    raise AttributeError(name)
