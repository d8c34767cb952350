"""Rig parameter file: typed loading, overrides, and one-line errors with exit code 2."""
from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from shell_manipulator_sim.errors import ConfigError
from shell_manipulator_sim.params import default_params_path, load_params, replace_params

ROOT = Path(__file__).resolve().parent.parent


def cli(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "shell_manipulator_sim.cli", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=120)


def test_default_file_loads_with_reference_values():
    p = load_params()
    assert p.joints.radial_clearance == 2.5e-5 and p.joints.axial_clearance == 1e-4
    # E* for steel on steel, model-reference §2.1: 1.13e11 Pa
    assert p.joints.effective_modulus == pytest.approx(1.13e11, rel=2e-3)
    # areas of a 50/28 mm cylinder, §7.3: 1.963e-3 and 1.348e-3 m^2
    assert p.hydraulics.area_rodless == pytest.approx(1.963e-3, rel=1e-3)
    assert p.hydraulics.area_rod_side == pytest.approx(1.348e-3, rel=1e-3)
    # valve flow gain K_q = Q_N / sqrt(dp_N / 2) = 7.6e-7
    assert p.hydraulics.valve.flow_gain == pytest.approx(7.56e-7, rel=1e-3)
    assert p.motion.initial_angle == pytest.approx(-math.pi)
    assert p.structure.cross_beam_x == pytest.approx(0.90)


def test_frozen():
    p = load_params()
    with pytest.raises(Exception):
        p.joints.radial_clearance = 1.0  # type: ignore[misc]


def test_overrides_and_replace():
    p = load_params(overrides=["joints.radial_clearance=1e-4", "effects.axial_contact=false"])
    assert p.joints.radial_clearance == 1e-4 and p.effects.axial_contact is False
    q = replace_params(p, {"hydraulics.support_stiffness": [6.4e6, 6.4e6, 6.4e6]})
    assert q.hydraulics.support_stiffness == (6.4e6, 6.4e6, 6.4e6)
    assert p.hydraulics.support_stiffness == (6.4e7, 6.4e7, 6.4e7)


def _write_modified(tmp_path: Path, edit) -> Path:
    raw = yaml.safe_load(default_params_path().read_text())
    edit(raw)
    path = tmp_path / "rig.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


BAD = [
    ("unknown key", lambda r: r["joints"].update(clearence=1e-5), "joints.clearence", "unknown key"),
    ("missing key", lambda r: r["hydraulics"].pop("bulk_modulus"), "hydraulics.bulk_modulus", "missing key"),
    ("missing section", lambda r: r.pop("solver"), "solver", "missing key"),
    ("wrong type", lambda r: r["joints"].update(restitution="high"), "joints.restitution", "must be a number"),
    ("wrong bool", lambda r: r["effects"].update(axial_contact=1), "effects.axial_contact", "true or false"),
    ("negative clearance", lambda r: r["joints"].update(radial_clearance=-1e-5), "joints.radial_clearance", ">= 0"),
    ("restitution zero", lambda r: r["joints"].update(restitution=0.0), "joints.restitution", "> 0"),
    ("restitution above one", lambda r: r["joints"].update(restitution=1.2), "joints.restitution", "<= 1"),
    ("bulk modulus", lambda r: r["hydraulics"].update(bulk_modulus=0.0), "hydraulics.bulk_modulus", "> 0"),
    ("bad choice", lambda r: r["joints"].update(contact_law="hertzian"), "joints.contact_law", "must be one of"),
    ("vector length", lambda r: r["hydraulics"].update(support_stiffness=[1e7, 1e7]),
     "hydraulics.support_stiffness", "list of 3"),
    ("cross-field", lambda r: r["hydraulics"].update(rod_diameter=0.06), "hydraulics.rod_diameter", "smaller"),
    ("film law", lambda r: r["friction"].update(K_f=50.0), "friction.K_f", "< 1"),
    ("nan", lambda r: r["joints"].update(contact_length=float("nan")), "joints.contact_length", "finite"),
]


@pytest.mark.parametrize("label,edit,key,fragment", BAD, ids=[b[0] for b in BAD])
def test_bad_parameter_file_is_one_line_exit_2(tmp_path, label, edit, key, fragment):
    path = _write_modified(tmp_path, edit)
    with pytest.raises(ConfigError) as info:
        load_params(path)
    assert info.value.key == key and fragment in info.value.message
    result = cli("params", "--params", str(path))
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert str(path) in lines[0] and key in lines[0] and fragment in lines[0]
    assert result.stdout == ""


def test_bad_override_is_one_line_exit_2():
    result = cli("params", "--set", "joints.radial_clearance=-0.001")
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and "joints.radial_clearance" in result.stderr
    result = cli("params", "--set", "joints.nonexistent=3")
    assert result.returncode == 2 and "joints.nonexistent: unknown key" in result.stderr
    result = cli("params", "--set", "novalue")
    assert result.returncode == 2 and "dotted.key=value" in result.stderr


def test_missing_and_malformed_files(tmp_path):
    result = cli("params", "--params", str(tmp_path / "nope.yaml"))
    assert result.returncode == 2 and "nope.yaml" in result.stderr and "file not found" in result.stderr
    broken = tmp_path / "broken.yaml"
    broken.write_text("joints: {radial_clearance: [1, 2\n")
    result = cli("params", "--params", str(broken))
    assert result.returncode == 2 and "broken.yaml" in result.stderr and "invalid YAML" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    duplicate = tmp_path / "dup.yaml"
    duplicate.write_text(default_params_path().read_text() + "\nsolver: {}\n")
    result = cli("params", "--params", str(duplicate))
    assert result.returncode == 2 and "duplicate key" in result.stderr


def test_params_table_lists_every_parameter():
    result = cli("params")
    assert result.returncode == 0, result.stderr
    for key in ("joints.radial_clearance", "hydraulics.valve.flow_gain" if False else "hydraulics.valve.rated_flow",
                "friction.tau_h0", "effects.dynamic_stiffening", "structure.ramming_mass.position"):
        assert key in result.stdout
    assert "2.5e-05" in result.stdout


def test_params_yaml_round_trip(tmp_path):
    result = cli("params", "--yaml", "--set", "joints.radial_clearance=5e-4")
    assert result.returncode == 0, result.stderr
    path = tmp_path / "resolved.yaml"
    path.write_text(result.stdout)
    assert load_params(path) == load_params(overrides=["joints.radial_clearance=5e-4"])


def test_extensions_neutral_unless_enabled_and_fold_once():
    from shell_manipulator_sim.model.extensions import EXTENSIONS, extension_parameter
    from shell_manipulator_sim.params import apply_parameter_extensions

    base = load_params()
    for name, spec in EXTENSIONS.items():
        for p in spec.parameters:
            assert extension_parameter(base, name, p.key) == p.neutral
            assert p.lower <= p.neutral <= p.upper
    p = load_params(overrides=["extensions.support_stiffness_change={enabled: true, parameters: {scale: 0.1}}",
                               "extensions.friction_drift={enabled: false, parameters: {rate: 0.02}}"])
    assert extension_parameter(p, "friction_drift", "rate") == 0.0   # disabled -> neutral
    folded = apply_parameter_extensions(p)
    assert folded.hydraulics.support_stiffness == pytest.approx((6.4e6, 6.4e6, 6.4e6))
    assert apply_parameter_extensions(folded) == folded


def test_unknown_extension_is_config_error():
    with pytest.raises(ConfigError) as info:
        load_params(overrides=["extensions.magic={enabled: true}"])
    assert info.value.key == "extensions.magic" and "unknown extension" in info.value.message


def test_a_bare_name_loads_a_shipped_alternative_rig_file(tmp_path, monkeypatch):
    """`--params reconstruction` is config/rig_reconstruction.yaml (issue 26); a file of that name in the working
    folder wins, an unknown name stays a missing file."""
    from shell_manipulator_sim.errors import ConfigError
    from shell_manipulator_sim.params import load_params, params_table

    shipped = load_params(default_params_path().parent / "rig_reconstruction.yaml")
    monkeypatch.chdir(tmp_path)
    named = load_params("reconstruction")
    assert params_table(named) == params_table(shipped)
    assert named.structure.ramming_mass.mass != load_params().structure.ramming_mass.mass
    (tmp_path / "reconstruction").write_text(default_params_path().read_text())
    assert params_table(load_params("reconstruction")) == params_table(load_params())
    with pytest.raises(ConfigError, match="file not found"):
        load_params("no_such_rig")
