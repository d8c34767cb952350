"""One number per model (issue 21 item 1): identify-friction, refine's "before" (--no-calibrate) and compare
--simulate give the same RMSE and the same noise floor for the same model, data and compared signal -- on the
EMPS drive (the pulses file as validation / held out) and on the seal bench (NAP310, 1 + 5 bar fitted, 7 bar
validation / held out). Skipped, naming the path, where ../shared/data is absent."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from shell_manipulator_sim.identify.fit import identify_friction
from shell_manipulator_sim.identify.params_file import write_params_file
from shell_manipulator_sim.io.importer import import_to_bag
from shell_manipulator_sim.params import load_params
from shell_manipulator_sim.refine.core import build_session_model
from shell_manipulator_sim.refine.friction_errors import friction_comparison
from shell_manipulator_sim.refine.session import FIT, HOLDOUT

ROOT = Path(__file__).resolve().parent.parent
IMPORTS = ROOT / "msg_configs" / "imports"
SIGNAL = "cylinder_friction"


def _import(shared_data, root: Path, files: dict[str, str], folder: str, mapping: str) -> dict[str, Path]:
    from conftest import require_shared

    out = {}
    for name, file in files.items():
        import_to_bag(require_shared(shared_data / folder / file), IMPORTS / mapping, root / name)
        out[name] = root / name
    return out


def _rmse(records) -> float:
    e = np.concatenate([r.residual(SIGNAL) for r in records])
    return float(np.sqrt(np.mean(e * e)))


def _pooled(entries: list[dict], key: str) -> float:
    """The RMS over several sessions of per-session RMS values (count-weighted squares)."""
    n = np.array([e["count"] for e in entries], dtype=float)
    return float(np.sqrt(np.sum(n * np.array([e[key] for e in entries]) ** 2) / np.sum(n)))


def _same_number(fit_bags, validation_bag, rig_terms, tmp_path):
    params = load_params()
    result = identify_friction(fit_bags if len(fit_bags) > 1 else fit_bags[0], rig_terms, params=params,
                               validation_bag=validation_bag)
    file = tmp_path / "id.yaml"
    write_params_file(file, params, result, rig_terms)
    identified = load_params(file)
    assert identified.force_balance.differentiator == result.data["differentiator"] == "central"
    assert identified.force_balance.min_speed == pytest.approx(result.data["min_speed"], rel=1e-12)
    fit_rmse, fit_floor = result.rmse_N, result.noise["conditioned"]["floor"]
    val_rmse, val_floor = result.validation["rmse_N"], result.validation["noise"]["conditioned"]["floor"]
    assert result.noise["conditioned"]["rmse"] == pytest.approx(fit_rmse, rel=1e-9)
    # refine's "before", not calibrated: the file's model on the fit sessions and the held-out one
    sm = build_session_model(fit_bags, [validation_bag], identified, calibrate=False)
    assert "as the identification (force_balance.differentiator)" in sm.plan
    floors = sm.noise_floors()
    before = {part: _rmse(sm.predict((), {}, part)) for part in (FIT, HOLDOUT)}
    assert before[FIT] == pytest.approx(fit_rmse, rel=1e-6)
    assert before[HOLDOUT] == pytest.approx(val_rmse, rel=1e-6)
    assert floors[FIT][SIGNAL].rms == pytest.approx(fit_floor, rel=1e-6)
    assert floors[HOLDOUT][SIGNAL].rms == pytest.approx(val_floor, rel=1e-6)
    # compare --simulate, one session at a time (the fit sessions' pooled RMS is identify's fit RMSE)
    fitted = [friction_comparison(b, identified)["signals"][SIGNAL] for b in fit_bags]
    held = friction_comparison(validation_bag, identified)["signals"][SIGNAL]
    assert _pooled(fitted, "rmse") == pytest.approx(fit_rmse, rel=1e-6)
    assert _pooled(fitted, "noise_floor") == pytest.approx(fit_floor, rel=1e-6)
    assert held["rmse"] == pytest.approx(val_rmse, rel=1e-6)
    assert held["noise_floor"] == pytest.approx(val_floor, rel=1e-6)
    assert math.isfinite(held["noise_ratio"]) and held["noise_ratio"] > 2.0      # structure is left: not noise
    return result, sm


def test_emps_one_number_in_identify_refine_and_compare(shared_data, tmp_path):
    bags = _import(shared_data, tmp_path, {"estimation": "DATA_EMPS.mat", "validation": "DATA_EMPS_PULSES.mat"},
                   "emps", "emps.yaml")
    result, sm = _same_number([bags["estimation"]], bags["validation"], "emps", tmp_path)
    # the identified parameters stay the published ones (Janot et al. 2019: M 95.11 kg, Fv 203.5, Fc 20.39)
    assert result.parameters["moving_mass"] == pytest.approx(95.11, rel=0.02)
    assert result.parameters["k2"] == pytest.approx(203.5, rel=0.02)
    assert result.parameters["F_c"] == pytest.approx(20.39, rel=0.02)
    # and the figures this gives (README): 2.33 N against 0.13 N, 4.05 N against 0.097 N on the pulses
    assert result.rmse_N == pytest.approx(2.33, abs=0.02) and result.validation["rmse_N"] == pytest.approx(4.05, abs=0.03)


def test_seal_one_number_in_identify_refine_and_compare(shared_data, tmp_path):
    bags = _import(shared_data, tmp_path, {f"NAP310_{p}bar": f"friction/NAP310_{p}bar.csv" for p in (1, 5, 7)},
                   "cylinder_seal_friction", "cylinder_seal_friction.yaml")
    _same_number([bags["NAP310_1bar"], bags["NAP310_5bar"]], bags["NAP310_7bar"], "cylinder_seal", tmp_path)


def test_calibration_keeps_the_identified_parameters_on_their_own_data(shared_data, tmp_path):
    """refine's default on the identification's own sessions calibrates the base with every candidate; the base
    calibrated alone is the identification (EMPS: the mass stays 95.1 kg, not 100.5 kg as under the tracking
    differentiator), and the report says how far calibration moved each parameter."""
    from shell_manipulator_sim.refine.search import calibrate_base

    bags = _import(shared_data, tmp_path, {"estimation": "DATA_EMPS.mat", "validation": "DATA_EMPS_PULSES.mat"},
                   "emps", "emps.yaml")
    params = load_params()
    result = identify_friction(bags["estimation"], "emps", params=params)
    file = tmp_path / "id.yaml"
    write_params_file(file, params, result, "emps")
    sm = build_session_model([bags["estimation"]], [bags["validation"]], load_params(file), calibrate=None)
    assert sm.settings.calibrate
    calibration = calibrate_base(sm)
    for name in ("moving_mass", "F_c", "k2", "offset"):
        assert calibration[name] == pytest.approx(result.parameters[name], rel=0.01, abs=0.05), name
