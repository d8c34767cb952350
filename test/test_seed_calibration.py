"""Calibration of the G-tagged parameters against the seed's figures (studies/seed_calibration.py): parameter
mapping, residuals against the seed's numbers, and the MELPSO search on a synthetic rig with a known optimum
(the map is injectable, so the machinery is tested without hundreds of simulations)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from shell_manipulator_sim.studies import seed_calibration as sc
from shell_manipulator_sim.params import load_params

CONFIG = Path(__file__).resolve().parent.parent / "config"
RECONSTRUCTION = CONFIG / "rig_reconstruction.yaml"     # the G-tagged values before the calibration (issue 26)


@pytest.fixture(scope="module")
def params():
    return load_params()


def test_values_round_trip_with_list_components(params):
    values = {"structure.ramming_mass.position.0": 0.7, "hydraulics.rod_attachment.0": 0.3,
              "joints.axial_stiffness": 1e8}
    p = sc.apply_values(params, values)
    assert list(p.structure.ramming_mass.position) == [0.7, params.structure.ramming_mass.position[1]]
    assert list(p.hydraulics.rod_attachment) == [0.3, params.hydraulics.rod_attachment[1]]
    got = sc.current_values(p)
    for k, v in values.items():
        assert got[k] == pytest.approx(v)
    for cp in sc.PARAMETERS:                      # the defaults lie inside the stated bounds
        assert cp.lower <= sc.current_values(params)[cp.key] <= cp.upper, cp.key
        assert cp.to_physical(cp.to_unit(0.5 * (cp.lower + cp.upper))) == pytest.approx(0.5 * (cp.lower + cp.upper))


def _seed_figures(**change):
    fig = {f"peak_radial_N.{s}.c{c}": v for s in ("left", "right") for c, v in zip(("0.025", "0.1", "0.5"),
                                                                                     sc.SEED_PEAKS[s])}
    fig.update({"axial_over_radial.left": 0.1, "axial_over_radial.right": 0.2, "right_permanent_contact_s": 0.7,
                "left_contact_after_actuation": 1.0})
    fig.update(change)
    return fig


def test_residuals_vanish_at_the_seeds_figures():
    res = sc.residuals(_seed_figures(), 2.0)
    assert sc.cost(res) == pytest.approx(0.0, abs=1e-24)
    # a peak 10 % high, an axial ratio of 0.5 (twice "far less"), no permanent contact by the end (2 s)
    res = sc.residuals(_seed_figures(**{"peak_radial_N.left.c0.1": 3650.0 * 1.1, "axial_over_radial.right": 0.5,
                                        "right_permanent_contact_s": math.inf}), 2.0)
    assert res["peak_radial_N.left.c0.1"] == pytest.approx(math.log(1.1))
    assert res["axial_over_radial.right"] == pytest.approx(math.log(2.0))
    assert res["right_permanent_contact_s"] == pytest.approx((2.0 - 0.7) / 0.7)
    assert sc.residuals({"failed": 1.0}, 2.0) == {"failed": 10.0}
    # weights leave figures out of the cost
    others = sc.cost(res) - res["axial_over_radial.right"] ** 2
    assert sc.cost(res, {"axial_over_radial.right": 0.0}) == pytest.approx(others)


def synthetic_map(optimum_mass=95.0, optimum_ka=2e8):
    """A stand-in for the simulator: peaks scale with (mass / optimum)^0.8 and the axial peak with
    sqrt(K_a / optimum) so that the seed's numbers are met exactly at (optimum_mass, optimum_ka)."""
    def run(task: sc.RunTask) -> dict:
        p = task.parameters
        m, ka = p["structure"]["ramming_mass"]["mass"], p["joints"]["axial_stiffness"]
        k = sc.CLEARANCES.index(task.clearance)
        scale = (m / optimum_mass) ** 0.8 * (1.0 + 1e-3 * task.member)   # members differ a little
        radial = {s: sc.SEED_PEAKS[s][k] * scale for s in ("left", "right")}
        axial = {s: 0.25 * radial[s] * math.sqrt(ka / optimum_ka) for s in ("left", "right")}
        return {"ok": True, "radial": radial, "axial": axial, "right_permanent_s": 0.7, "left_contact": 1.0,
                "right_contact": 0.9}

    def mapper(function, tasks):
        assert function is sc.run_task
        return [run(t) for t in tasks]
    return mapper


def test_calibration_finds_the_synthetic_optimum_and_sensitivity_points_the_right_way(tmp_path):
    # started from the reconstruction: the calibrated defaults have the ramming mass at its upper bound, where
    # the sensitivity's upper point is the start itself
    params = load_params(RECONSTRUCTION)
    cal = sc.SeedCalibration(params, members=2, parameters=[cp for cp in sc.PARAMETERS
                                                              if cp.key in ("structure.ramming_mass.mass",
                                                                            "joints.axial_stiffness",
                                                                            "structure.hub_mass")])
    mapper = synthetic_map()
    sens = cal.sensitivity(mapper)
    mass = sens["parameters"]["structure.ramming_mass.mass"]
    assert mass["upper"]["figures"]["peak_radial_N.left.c0.025"] > sens["start"]["figures"]["peak_radial_N.left.c0.025"]
    assert mass["lower"]["figures"]["peak_radial_N.left.c0.025"] < sens["start"]["figures"]["peak_radial_N.left.c0.025"]
    hub = sens["parameters"]["structure.hub_mass"]     # the synthetic rig ignores it
    assert hub["upper"]["figures"] == hub["lower"]["figures"]
    result = cal.calibrate(mapper, particles=8, iterations=12, seed=1)
    assert result.best.cost < 1e-2 * result.start.cost
    assert result.best.values["structure.ramming_mass.mass"] == pytest.approx(95.0, rel=0.02)
    assert result.best.values["joints.axial_stiffness"] <= 2e8 * 1.05   # ratio <= 0.25: a hinge, no penalty below
    assert result.evaluations == len(result.history) and result.evaluations >= 8 * 12
    text = sc.calibrated_params_yaml(params, result)
    path = tmp_path / "rig_seed_calibrated.yaml"
    path.write_text(text)
    loaded = load_params(path)
    assert loaded.structure.ramming_mass.mass == pytest.approx(result.best.values["structure.ramming_mass.mass"])
    assert loaded.effects.flexible_frame and text.startswith("# Rig parameters calibrated")
    assert result.to_json()["best"]["cost"] == result.best.cost


def test_rejected_parameter_sets_are_bad_points_not_errors(params):
    cal = sc.SeedCalibration(params, members=1)
    # B beyond beam 1 makes the flexible frame refuse the geometry (ConfigError in the task)
    out = sc.run_task(cal._tasks({**cal.start_values(), "hydraulics.rod_attachment.0": 2.0})[0])
    assert out["ok"] is False and "rod_attachment" in out["error"]
    assert sc.set_figures([[out]]) == {"failed": 1.0}


def test_default_file_changes_only_calibrated_parameters_within_their_bounds(params):
    """The defaults (config/rig.yaml) are the reconstruction with the calibrated G-tagged values: every other
    value, the seed's stated ones included, unchanged; each calibrated line of the file tagged so."""
    from shell_manipulator_sim.params import params_table

    values = sc.current_values(params)
    for cp in sc.PARAMETERS:
        assert cp.lower <= values[cp.key] <= cp.upper, cp.key
    reconstruction = load_params(RECONSTRUCTION)
    base = {row[0]: row[1] for row in params_table(reconstruction)}
    changed = {row[0] for row in params_table(params) if base.get(row[0]) != row[1]}
    allowed = {cp.key.rsplit(".", 1)[0] if cp.key.rsplit(".", 1)[-1].isdigit() else cp.key for cp in sc.PARAMETERS}
    assert changed == allowed, changed ^ allowed       # every calibrated parameter moved, nothing else
    assert not params.effects.flexible_frame           # the default frame stays rigid (fast); the seed's is flexible
    tagged = [line for line in (CONFIG / "rig.yaml").read_text().splitlines()
              if "[G, calibrated: study seed --calibrate]" in line and not line.lstrip().startswith("#")]
    assert len(tagged) == len(sc.PARAMETERS)


def test_calibrated_axial_force_is_far_less_than_the_radial(params):
    """The mechanism of docs/seed-fidelity.md §2 in one pair of runs (c = 0.025 mm, loaded, 2 s): with the
    reconstruction the splaying frame rattles its hubs against the flanges (axial peaks above the radial on the
    right); the calibrated (default) stiffer frame and softer annulus bring both below a quarter of the radial peaks."""
    from shell_manipulator_sim.model.simulation import simulate
    from shell_manipulator_sim.params import replace_params

    flexible = {"effects.flexible_frame": True}
    ratios = {}
    for name, p in (("reconstruction", load_params(RECONSTRUCTION, flexible.items())),
                    ("calibrated", replace_params(params, flexible))):
        st = simulate(p, 2.0).stats
        ratios[name] = {s: st["max_axial_force_N"][s] / st["max_radial_force_N"][s] for s in ("left", "right")}
    assert ratios["reconstruction"]["right"] > 1.0
    assert max(ratios["calibrated"].values()) < sc.FAR_LESS


def test_defaults_with_the_flexible_frame_give_the_seeds_fig_21_left_peaks_and_axial_far_less(params):
    """Issue 26, done when: the defaults (config/rig.yaml, the seed-calibrated set) with the seed's flexible
    frame, loaded, 2 s: the Fig. 21 left peaks within 10 % of the seed's at c = 0.025 / 0.1 / 0.5 mm (measured
    3050 / 3522 / 3920 N: -6 / -4 / +3 %), growing with the clearance on both joints, and at the design
    clearance the axial peaks below 0.2 of the radial ones (measured 218 / 113 N: 0.07 / 0.09)."""
    from shell_manipulator_sim.model.simulation import simulate
    from shell_manipulator_sim.params import replace_params

    stats = {c: simulate(replace_params(params, {"effects.flexible_frame": True,
                                                 "joints.radial_clearance": c}), 2.0).stats for c in sc.CLEARANCES}
    for k, c in enumerate(sc.CLEARANCES):
        assert stats[c]["max_radial_force_N"]["left"] == pytest.approx(sc.SEED_PEAKS["left"][k], rel=0.10), c
    for side in ("left", "right"):
        peaks = [stats[c]["max_radial_force_N"][side] for c in sc.CLEARANCES]
        assert peaks[0] < peaks[1] < peaks[2], (side, peaks)
    design = stats[sc.CLEARANCES[0]]
    for side in ("left", "right"):
        assert design["max_axial_force_N"][side] < 0.2 * design["max_radial_force_N"][side], side
