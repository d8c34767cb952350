"""Ensembles (studies/ensemble.py): perturbations at the integration tolerance, statistics, the map over members."""
from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from shell_manipulator_sim.studies import ensemble as en
from shell_manipulator_sim.model.simulation import simulate
from shell_manipulator_sim.params import load_params, replace_params


def test_member_zero_is_the_nominal_run_and_the_others_stay_within_the_tolerance():
    y0 = np.array([1.0, -2.0, 0.0, 3e6])
    atol = np.array([1e-9, 1e-9, 1e-7, 10.0])
    same, h = en.Perturbation(0).apply(y0, atol, 1e-6, 1e-6)
    assert np.array_equal(same, y0) and h == 1e-6 and same is not y0
    members = en.perturbations(6, seed=3)
    starts = [m.apply(y0, atol, 1e-6, 1e-6) for m in members[1:]]
    scale = atol + 1e-6 * np.abs(y0)
    for y, step in starts:
        assert np.all(np.abs(y - y0) < 6 * scale) and np.any(y != y0)
        assert 0.75e-6 <= step <= 1.25e-6
    assert len({tuple(y) for y, _ in starts}) == 5                   # every member its own start
    again = [m.apply(y0, atol, 1e-6, 1e-6) for m in en.perturbations(6, seed=3)[1:]]
    assert all(np.array_equal(a[0], b[0]) and a[1] == b[1] for a, b in zip(starts, again))   # reproducible
    with pytest.raises(ValueError, match="members"):
        en.perturbations(0)


def test_spread_median_range_missing_and_containment():
    s = en.spread([1.0, 2.0, 3.0, 4.0, 100.0, None, math.nan], nominal=2.0)
    assert s.median == 3.0 and s.min == 1.0 and s.max == 100.0 and s.members == 5 and s.missing == 2
    assert s.low == pytest.approx(np.percentile([1, 2, 3, 4, 100], 5)) and s.high == pytest.approx(80.8)
    assert s.contains(50.0) and not s.contains(0.5) and s.nominal == 2.0
    assert s.to_json()["p05"] == s.low and s.relative_range == pytest.approx((s.high - s.low) / 3.0)
    empty = en.spread([None, None])
    assert empty.members == 0 and empty.missing == 2 and not empty.contains(1.0) and math.isnan(empty.median)


def test_summarize_flattens_nested_figures_with_member_zero_as_nominal():
    members = [{"peak": {"left": 10.0 + k, "right": 5.0}, "time": None if k == 2 else 0.5, "frame": "rigid",
                "steps": 100 + k} for k in range(4)]
    table = en.summarize(members)
    assert set(table) == {"peak.left", "peak.right", "time", "steps"}           # strings are not figures
    assert table["peak.left"].nominal == 10.0 and table["peak.left"].median == 11.5
    assert table["peak.right"].relative_range == 0.0 and table["time"].missing == 1
    assert en.spreads_json(table)["steps"]["max"] == 103.0


def _case_figure(case, perturbation):
    """A module-level (picklable) member function: (case, member) -> figures."""
    return {"case": case, "member": perturbation.member, "seed": perturbation.seed}


def test_run_ensemble_maps_every_case_and_member_through_one_map():
    calls = []

    def recording_map(function, tasks):
        tasks = list(tasks)
        calls.append(len(tasks))
        return [function(t) for t in tasks]

    results = en.run_ensemble(_case_figure, ["a", "b", "c"], 4, seed=7, map_function=recording_map)
    assert calls == [12]
    assert [[r["case"] for r in case] for case in results] == [["a"] * 4, ["b"] * 4, ["c"] * 4]
    assert [r["member"] for r in results[1]] == [0, 1, 2, 3] and results[2][3]["seed"] == 7
    task = en.ensemble_tasks(_case_figure, ["a"], 2)[1]
    assert pickle.loads(pickle.dumps(task)) == task and en.run_task(task)["member"] == 1
    with pytest.raises(ValueError, match="whole number"):
        en.group(range(5), 2)


@pytest.mark.nominal_trajectory
def test_members_of_a_real_run_differ_in_chaotic_peaks_but_not_in_robust_figures():
    """Rigid frame, the settling and the start of the swing (0.4 s): member 0 is the plain run, bit for bit;
    the perturbed members take other steps and their impact peaks move, the motion does not."""
    params = replace_params(load_params(), {"effects.flexible_frame": False})
    plain = simulate(params, 0.4)
    members = [simulate(params, 0.4, perturbation=p) for p in en.perturbations(4, seed=0)]
    assert np.array_equal(members[0].signals["hub_angle"], plain.signals["hub_angle"])
    assert members[0].stats["steps"] == plain.stats["steps"]
    assert len({m.stats["steps"] for m in members}) > 1                      # another step sequence each
    for m in members[1:]:
        assert np.abs(m.signals["hub_angle"] - plain.signals["hub_angle"]).max() < 1e-4     # rad
        assert not np.array_equal(m.signals["contact_left_y"], plain.signals["contact_left_y"])
    table = en.summarize([m.stats for m in members])
    assert table["contact_fraction_after_actuation.left"].relative_range < 1e-3
