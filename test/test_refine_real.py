"""refine on measured data (../shared/data): the EMPS drive (the validation file held out) and the TU Delft
pneumatic seal bench (some chamber pressures fitted, the others held out). Skipped, naming the path, where the
data are absent."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from shell_manipulator_sim.identify.rig_terms import FreeValue, load_rig_terms
from shell_manipulator_sim.io.importer import import_to_bag
from shell_manipulator_sim.params import load_params
from shell_manipulator_sim.refine import refine_sessions

ROOT = Path(__file__).resolve().parent.parent
IMPORTS = ROOT / "msg_configs" / "imports"
SIGNAL = "cylinder_friction"


@pytest.fixture(scope="module")
def emps_bags(shared_data, tmp_path_factory):
    from conftest import require_shared

    root = tmp_path_factory.mktemp("emps")
    bags = {}
    for name, file in (("estimation", "DATA_EMPS.mat"), ("validation", "DATA_EMPS_PULSES.mat")):
        import_to_bag(require_shared(shared_data / "emps" / file), IMPORTS / "emps.yaml", root / name)
        bags[name] = root / name
    return bags


def test_emps_asymmetric_coulomb_or_offset_is_found(emps_bags):
    # the current model: symmetric Coulomb + viscous friction and the inertia, calibrated to the estimation
    # file; the published model adds a force offset (-3.16 N), the data description an asymmetric Coulomb level
    terms = dataclasses.replace(load_rig_terms("emps"), offset=FreeValue(0.0))
    run = refine_sessions([emps_bags["estimation"]], [emps_bags["validation"]], load_params(), rig_terms=terms,
                          calibrate=True, model="coulomb_viscous")
    r = run.result
    found = {"direction_asymmetric_friction", "constant_force_offset", "measurement_offset@drive_force"}
    # (or a richer friction law of the structure source: LuGre's presliding and lag at the reversals)
    laws = {"friction.model=stribeck", "friction.model=lugre", "friction.model=lugre_film"}
    assert r.candidates[0]["label"] in found | laws, [c["label"] for c in r.candidates[:4]]
    assert len(r.selected) == 1 and r.selected[0] in found | laws
    # the calibrated base is the published inverse dynamic model's (Janot et al. 2019: Fc 20.4 N, Fv 203.5 N s/m)
    assert r.calibration_before["F_c"] == pytest.approx(20.4, rel=0.1)
    assert r.calibration_before["k2"] == pytest.approx(203.5, rel=0.1)
    # the validation file's error drops (by the selection margin at least), the estimation file's by > 10 %
    before, after = r.holdout_error_before[SIGNAL]["rmse"], r.holdout_error_after[SIGNAL]["rmse"]
    assert after <= 0.98 * before
    assert r.error_after[SIGNAL]["rmse"] <= 0.9 * r.error_before[SIGNAL]["rmse"]
    # both effects are found; each says the drive needs more force in one direction than the other
    by_label = {c["label"]: c for c in r.candidates}
    assert by_label["constant_force_offset"]["relative_fit"] < 0.9
    assert by_label["constant_force_offset"]["params"]["force"] == pytest.approx(3.16, abs=1.0)
    assert by_label["direction_asymmetric_friction"]["relative_fit"] < 0.9
    assert by_label["direction_asymmetric_friction"]["params"]["negative_scale"] > 1.05


@pytest.fixture(scope="module")
def seal_bags(shared_data, tmp_path_factory):
    from conftest import require_shared

    root = tmp_path_factory.mktemp("seal")
    bags = {}
    for bar in range(1, 8):
        source = require_shared(shared_data / "cylinder_seal_friction" / "friction" / f"Kidney_lc_{bar}bar.csv")
        import_to_bag(source, IMPORTS / "cylinder_seal_friction.yaml", root / f"kidney_{bar}bar")
        bags[bar] = root / f"kidney_{bar}bar"
    return bags


def test_seal_friction_pressure_dependence_is_found_on_held_out_pressures(seal_bags):
    # fit 1, 4, 7 bar, hold out 2, 3, 5, 6 bar; the current model: one Coulomb + viscous friction for all
    # pressures, calibrated to the fit files (the reference pressure of the extension: their mean, ~4 bar)
    run = refine_sessions([seal_bags[b] for b in (1, 4, 7)], [seal_bags[b] for b in (2, 3, 5, 6)], load_params(),
                          rig_terms="cylinder_seal", calibrate=True, model="coulomb_viscous", max_effects=2)
    r = run.result
    assert "pressure_dependent_friction" in r.selected, r.selected
    effect = next(e for e in r.selected_effects if e["name"] == "pressure_dependent_friction")
    c, reference = effect["params"]["coefficient"], effect["settings"]["reference_pressure"]
    assert 3e5 < reference < 5e5
    # friction grows with the chamber pressure (README: 10.7 N at 1 bar to 36.8 N at 7 bar for Kidney_lc)
    growth = (1 + c * (7e5 - reference)) / (1 + c * (1e5 - reference))
    assert growth > 1.5
    # the held-out pressures' error falls (by 19 %: a second effect, a 16 % rodless-pressure gain predicted forward,
    # took it to -32 % before issue 21 by rescaling the compared force itself; a pressure gain is now undone where
    # a measured force carries the compared force's units, and gains nothing)
    before, after = r.holdout_error_before[SIGNAL]["rmse"], r.holdout_error_after[SIGNAL]["rmse"]
    assert after < 0.85 * before
    # each selection passed both margins, and the pressure dependence alone also lowers the held-out error
    for rnd in r.rounds:
        if rnd["selected"]:
            chosen = next(c for c in rnd["candidates"] if c["label"] == rnd["selected"])
            assert chosen["passes"]
    first = {c["label"]: c for c in r.rounds[0]["candidates"]}
    assert first["pressure_dependent_friction"]["relative_holdout"] < 0.95


def test_seal_workflow_with_defaults_hands_identification_to_refine(shared_data, tmp_path):
    # issue 15's "done when": a seal type the project has no settings for (NAP310), 1 + 5 bar fitted and 3 + 7
    # bar held out, as a user runs it: import, identify-friction on the fit files, refine continuing from the
    # parameter file it wrote -- no --model, --min-speed, --set, --calibrate. The model comes from the rig terms
    # (coulomb_viscous), the speed window from the sessions' velocity noise, the pressure effect's reference from
    # the fit sessions. Measured: pressure_dependent_friction, held-out RMSE 2.65 -> 0.66 N (-75 %)
    import json

    from conftest import require_shared
    from shell_manipulator_sim import cli
    from shell_manipulator_sim.params import load_params

    bags = {}
    for bar in (1, 3, 5, 7):
        source = require_shared(shared_data / "cylinder_seal_friction" / "friction" / f"NAP310_{bar}bar.csv")
        bags[bar] = str(tmp_path / f"NAP310_{bar}bar")
        assert cli.main(["import", str(source), "--map", "cylinder_seal_friction", "--out", bags[bar]]) == 0
    identified = tmp_path / "identified.yaml"
    assert cli.main(["identify-friction", bags[1], bags[5], "--rig-terms", "cylinder_seal", "--out",
                     str(identified), "--plots", str(tmp_path / "figures")]) == 0
    assert (tmp_path / "figures" / "friction_identification.png").stat().st_size > 10_000
    p = load_params(identified)
    assert p.force_balance.rig_terms == "cylinder_seal" and p.friction.model == "coulomb_viscous"
    assert set(p.force_balance.sessions) == {"NAP310_1bar", "NAP310_5bar"}
    assert "offset" in p.force_balance.values and "area_rodless_error" in p.force_balance.values
    refined = tmp_path / "refined.yaml"
    import contextlib
    import io

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        assert cli.main(["refine", bags[1], bags[5], "--holdout", bags[3], bags[7], "--params", str(identified),
                         "--out", str(refined), "--json", "--quiet"]) == 0
    # the first line says what the run uses and why (with --json on stderr: stdout is the document alone)
    plan = err.getvalue().strip().splitlines()[0]
    assert plan.startswith("refine: friction session(s) (guessed") and "model coulomb_viscous" in plan
    assert "rig terms cylinder_seal (the parameter file's force_balance.rig_terms)" in plan
    assert "conditioning: the least-squares Butterworth and central differences, as the identification" in plan
    assert "compared speeds >=" in plan and "the identification's compared speed" in plan
    r = json.loads(out.getvalue())
    assert "pressure_dependent_friction" in r["selected"], r["selected"]
    before, after = r["holdout_error_before"][SIGNAL]["rmse"], r["holdout_error_after"][SIGNAL]["rmse"]
    assert after <= 0.5 * before, (before, after)
    # the reference of the pressure effect is the fit sessions' mean pressure (1 and 5 bar gauge), not 5 MPa
    effect = next(e for e in r["selected_effects"] if e["name"] == "pressure_dependent_friction")
    assert 1e5 < effect["settings"]["reference_pressure"] < 5e5
    assert effect["params"]["coefficient"] > 0        # the seal squeezes harder at higher pressure
    # the refined file continues the chain: the rig terms, the calibrated force balance, the effect
    q = load_params(refined)
    assert q.force_balance.rig_terms == "cylinder_seal"
    assert q.extensions["pressure_dependent_friction"].parameters["reference_pressure"] == pytest.approx(
        effect["settings"]["reference_pressure"])
