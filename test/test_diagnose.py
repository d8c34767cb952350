"""diagnose: healthy units like the baseline, a faulty unit's effect named with its size, the baseline's
weaknesses said; identify-friction says what the data identify and refuses what it cannot identify."""
from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from shell_manipulator_sim import cli

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def fleet(tmp_path_factory):
    """Two healthy baseline units, a healthy unit and a damaged gear tooth to check: logger files, imported."""
    from shell_manipulator_sim.io.importer import import_to_bag
    from shell_manipulator_sim.rig.fleet import rotary_vane_logs, unit_truth

    root = tmp_path_factory.mktemp("fleet")
    plan = {"healthy_a": (0, None), "healthy_b": (1, None), "healthy_c": (2, None), "gear": (4, "gear_tooth")}
    bags, truths = {}, {}
    for name, (seed, fault) in plan.items():
        truths[name] = rotary_vane_logs(root / "logs" / name, seed, unit_truth(seed, 1.0, fault))
        import_to_bag(root / "logs" / name, "rotary_vane", root / name)
        bags[name] = str(root / name)
    return root, bags, truths


@pytest.fixture(scope="module")
def diagnosis(fleet):
    import contextlib
    import io

    root, bags, _ = fleet
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli.main(["diagnose", "--baseline", bags["healthy_a"], bags["healthy_b"], "--units",
                         bags["healthy_c"], bags["gear"], "--json", "--plots", str(root / "plots"),
                         "--out-baseline", str(root / "baseline.yaml")])
    return code, out.getvalue(), root


def test_healthy_like_the_baseline_and_the_gear_tooth_named(diagnosis, fleet):
    code, stdout, root = diagnosis
    assert code == 0
    doc = json.loads(stdout)                       # exactly one JSON document on stdout
    _, _, truths = fleet
    baseline = doc["baseline"]
    # the thresholds are the healthy units' own spread: 2 x the larger distance of a healthy unit from its own model,
    # and each parameter's spread over the healthy units (floored at 2 % of its level)
    assert baseline["threshold"] == pytest.approx(2.0 * max(baseline["own"].values()), rel=1e-12)
    values = [v["F_c"] for v in baseline["unit_parameters"].values()]
    assert baseline["parameter_mean"]["F_c"] == pytest.approx(sum(values) / 2, rel=1e-12)
    assert baseline["parameter_spread"]["F_c"] >= 0.02 * baseline["parameter_mean"]["F_c"]
    assert any("relative units" in w for w in baseline["weaknesses"])      # the gauges' scale is unknown
    assert any("2 healthy units" in w for w in baseline["weaknesses"])
    assert doc["relative_units"] is True
    units = {u["unit"]: u for u in doc["units"]}
    healthy = units["healthy_c"]
    assert healthy["verdict"] == "like the baseline" and healthy["effect"] is None and healthy["candidates"] == []
    assert healthy["structure_ratio"] <= 1.0 and max(abs(z) for z in healthy["parameter_z"].values()) <= 5.0
    gear = units["gear"]
    assert gear["verdict"] == "differs" and gear["effect"]["label"] == "gear_mesh_ripple"
    p = gear["effect"]["params"]
    truth = truths["gear"]
    # the ripple's amplitude and phase against the injected ones (unit-to-unit spread and the gauges' own gain
    # errors of 0.2 % move them little); measured 6.17 / 0.69 rad on this fleet
    assert math.hypot(p["sine"], p["cosine"]) == pytest.approx(truth["ripple"], rel=0.1)
    assert math.atan2(p["cosine"], p["sine"]) == pytest.approx(truth["ripple_phase"], abs=0.1)
    # found in the structure (the unit's own model leaves the ripple), so its friction level was calibrated first
    assert gear["structure_ratio"] > 1.5 and gear["effect"]["calibrated"] is True
    assert gear["distance_with_effect"] < gear["threshold"] and gear["sure"] == "high"
    assert sorted(Path(f).name for f in doc["figures"]) == ["diagnose_gear.png", "diagnose_healthy_c.png"]
    assert all((root / "plots" / Path(f).name).stat().st_size > 0 for f in doc["figures"])
    header = (root / "baseline.yaml").read_text().splitlines()[:6]
    assert any(line.startswith("# they cannot determine the displacement itself") for line in header)


def test_an_effect_on_what_the_baseline_did_not_identify_is_its_weakness(diagnosis):
    from shell_manipulator_sim.diagnose.check import BASELINE_WEAK, baseline_guard

    gear = next(u for u in json.loads(diagnosis[1])["units"] if u["unit"] == "gear")
    assert baseline_guard(gear, ("F_c", "k2")) == gear            # the ripple touches neither
    weak = baseline_guard(gear, ("sine",))
    assert weak["verdict"] == BASELINE_WEAK and weak["sure"] == "low" and "did not identify" in weak["why"]


def test_one_healthy_unit_is_a_weakness_said(fleet, tmp_path):
    from shell_manipulator_sim.diagnose.baseline import ONE_UNIT_SPREAD, build_baseline

    _, bags, _ = fleet
    baseline = build_baseline({"a": (bags["healthy_a"],)}, "rotary_vane", tmp_path)
    assert any("one healthy unit" in w for w in baseline.weaknesses)
    # no spread to read: the stand-in is 10 % of each level (an offset: of the friction level)
    assert baseline.parameter_spread["k2"] >= ONE_UNIT_SPREAD * baseline.parameter_mean["k2"]
    assert baseline.parameter_spread["offset"] >= ONE_UNIT_SPREAD * baseline.parameters["F_c"] * 0.999


def test_identify_friction_says_what_the_balance_determines(fleet, tmp_path, capsys):
    _, bags, _ = fleet
    out = tmp_path / "id.yaml"
    assert cli.main(["identify-friction", bags["healthy_a"], "--rig-terms", "rotary_vane", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "note: these rig terms determine the friction torque and the inertia" in text
    assert "they cannot determine the displacement itself" in text
    summary = [line for line in text.splitlines() if line.startswith("identified: ")]
    assert summary == ["identified: F_c, k2, moving_mass, offset; relative units (pressure_rod, pressure_rodless of "
                       "unknown scale)"]
    header = out.read_text().splitlines()
    assert header[1].endswith("rig terms rotary_vane") and "N*m" in header[1]
    assert "# relative units: pressure_rod, pressure_rodless of unknown scale (import map)" in header


def test_identify_friction_refuses_a_luffing_session(tmp_path, capsys):
    code = cli.main(["identify-friction", str(ROOT / "bags" / "luffing_load_clean"), "--out", str(tmp_path / "id.yaml")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1
    assert err[0].startswith("error: identify-friction: nothing identified (")
    assert "luffing_load_clean is a luffing session (hub_angle recorded), not a friction session" in err[0]
    assert not (tmp_path / "id.yaml").exists()


def test_diagnose_bad_input_is_one_line(fleet, capsys):
    _, bags, _ = fleet
    code = cli.main(["diagnose", "--baseline", bags["healthy_a"], "--units", bags["healthy_a"]])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "also a baseline unit" in err[0]
    code = cli.main(["diagnose", "--baseline", "x=nowhere_bag", "--units", bags["gear"]])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "nowhere_bag: no such bag" in err[0]
