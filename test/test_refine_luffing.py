"""refine on luffing sessions of the manipulator model with an undeclared effect: joint viscous damping,
support stiffness change, sensor effects (pressure-driven replay), valve dead band and clearance change
(valve-driven: the valve is bypassed by a pressure replay, and a clearance change shows there only as a slow
drift of a few effective samples); a clean session selects nothing; the extended file drives `compare`.

Sessions are the first 0.8 s of the 55 deg no-load swing (0.6 s compared after the seed's 0.2 s), to keep the suite
fast."""
from __future__ import annotations

import json

import pytest

from shell_manipulator_sim import cli
from shell_manipulator_sim.model.extensions import EXTENSIONS
from shell_manipulator_sim.params import load_params, params_to_yaml, replace_params
from shell_manipulator_sim.refine import SessionSignals, refine_sessions
from shell_manipulator_sim.refine.effects import Effect
from shell_manipulator_sim.refine.search import evaluate
from shell_manipulator_sim.refine.session import HOLDOUT
from shell_manipulator_sim.rig.config import load_emulation_config
from shell_manipulator_sim.rig.profiles import luffing_overrides
from shell_manipulator_sim.rig.sessions import emulate_session

SESSION = "luffing_noload"
DURATION = 0.8
FIT_SEED, HOLDOUT_SEED = 41, 42

# (injected effect, magnitude, replay drive)
# (joint_viscous_damping = 100 N m s/rad, pressure replay, runs through the command: test_command_...)
CASES = [
    ("support_stiffness_change", 0.05, "pressure"),
    ("sensor_delay@hub_angle", 0.005, "pressure"),
    ("valve_dead_band", 0.05, "valve"),
    ("clearance_change", 10.0, "valve"),
]


@pytest.fixture(scope="module")
def params():
    """The rig file the session was run with: config/rig.yaml with the session's settings (no shell)."""
    return replace_params(load_params(), luffing_overrides(getattr(load_emulation_config().sessions, SESSION)))


def _session(effects: dict, seed: int, name: str) -> SessionSignals:
    return SessionSignals(name, emulate_session(SESSION, effects, seed=seed, duration=DURATION).signals)


def _geometric_mean_ratio(after: dict, before: dict) -> float:
    import math

    logs = [math.log(after[s]["rmse"] / before[s]["rmse"]) for s in before]
    return math.exp(sum(logs) / len(logs))


@pytest.mark.parametrize("label, magnitude, drive", CASES, ids=[c[0] for c in CASES])
def test_refine_names_the_injected_luffing_effect(params, label, magnitude, drive):
    run = refine_sessions([_session({label: magnitude}, FIT_SEED, "fit")],
                          [_session({label: magnitude}, HOLDOUT_SEED, "holdout")], params, drive=drive)
    r = run.result
    top = r.candidates[0]
    assert label in [top["label"], *top["equivalent_to"]], [c["label"] for c in r.candidates[:3]]
    # selected: the first or, where the first is of an implausible size, a plausible equivalent (a tenfold
    # clearance is the catalogue's clearance_change = 10 and the rig parameter joints.radial_clearance at 10x)
    assert len(r.selected) == 1 and r.selected[0] in [top["label"], *top["equivalent_to"]]
    if top["label"] == label:
        (value,) = top["params"].values()
        assert value == pytest.approx(magnitude, rel=0.1)
    # no compared signal's held-out error grows (a hub encoder delay leaves the piston alone), their geometric
    # mean falls at least by half
    assert all(r.holdout_error_after[s]["rmse"] <= 1.02 * r.holdout_error_before[s]["rmse"] for s in r.signals)
    assert _geometric_mean_ratio(r.holdout_error_after, r.holdout_error_before) <= 0.5
    # and removes at least 90 % of the error the true extended model would remove on the held-out session
    name, _, signal = label.partition("@")
    truth = evaluate(run.model, (Effect(name, ((EXTENSIONS[name].parameters[0].key, magnitude),), signal),), {})
    for s, floor in truth.errors(HOLDOUT).items():
        before, after = r.holdout_error_before[s]["rmse"], r.holdout_error_after[s]["rmse"]
        assert after - floor["rmse"] <= 0.1 * (before - floor["rmse"]), (s, before, after, floor["rmse"])


@pytest.mark.parametrize("drive", ["pressure", "valve"])
def test_clean_luffing_session_selects_nothing(params, drive):
    run = refine_sessions([_session({}, FIT_SEED, "fit")], [_session({}, HOLDOUT_SEED, "holdout")], params,
                          drive=drive)
    r = run.result
    assert r.selected == []
    # the best candidate fails a margin (in a pressure replay the fit data's noise-driven drift can be fitted,
    # the held-out session's cannot)
    assert not r.candidates[0]["passes"]
    # the strain channels of the rigid frame carry no prediction and are left out; pressures drive the replay
    assert set(r.signals) == ({"hub_angle", "piston_position"} if drive == "pressure" else
                              {"hub_angle", "piston_position", "pressure_rodless", "pressure_rod"})
    if drive == "pressure":
        assert any("valve_dead_band: not tried" in n for n in r.notes)
        # the replay of a clean session is the model up to the sensors: hub angle within 1 mrad
        assert r.holdout_error_before["hub_angle"]["rmse"] < 1e-3


def test_command_extended_file_drives_compare(params, tmp_path, capsys):
    rig_file = tmp_path / "rig_noload.yaml"
    rig_file.write_text(params_to_yaml(params))
    bags = {}
    for name, seed in (("fit", FIT_SEED), ("holdout", HOLDOUT_SEED)):
        session = emulate_session(SESSION, {"joint_viscous_damping": 100.0}, seed=seed, duration=DURATION)
        session.write_bag(tmp_path / name)
        bags[name] = tmp_path / name
    out = tmp_path / "refined.yaml"
    code = cli.main(["refine", str(bags["fit"]), "--holdout", str(bags["holdout"]), "--params", str(rig_file),
                     "--out", str(out), "--json", "-q"])
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert code == 0 and result["selected"] == ["joint_viscous_damping"] and result["model_out"] == str(out)
    assert result["kind"] == "luffing" and set(result["error_before"]) == {"hub_angle", "piston_position"}
    top = result["candidates"][0]
    assert top["name"] == "joint_viscous_damping" and top["params"]["coefficient"] == pytest.approx(100.0, rel=0.02)
    for s in ("hub_angle", "piston_position"):
        assert result["holdout_error_after"][s]["rmse"] < 0.01 * result["holdout_error_before"][s]["rmse"]
    written = load_params(out).extensions["joint_viscous_damping"].parameters["coefficient"]
    assert written == top["params"]["coefficient"]
    # simulate takes the file unchanged (valve-driven, the damping slows the swing)
    from shell_manipulator_sim.model.simulation import simulate

    base_run, extended_run = simulate(params, duration=0.6), simulate(load_params(out), duration=0.6)
    assert abs(extended_run.signals["hub_angle"][-1] - params.motion.initial_angle) < \
        abs(base_run.signals["hub_angle"][-1] - params.motion.initial_angle)
    # compare, driven by the held-out session's pressures, with the base and with the extended file
    errors = {}
    for label, file in (("base", rig_file), ("extended", out)):
        code = cli.main(["compare", str(bags["holdout"]), "--simulate", "--params", str(file), "--signals",
                         "hub_angle,piston_position", "--json", "-q"])
        assert code == 0
        errors[label] = json.loads(capsys.readouterr().out.strip().splitlines()[-1])["signals"]["hub_angle"]["rmse"]
    assert errors["extended"] < 0.01 * errors["base"]
    # refine's own held-out numbers are compare's (same replay, same skip, header stamps)
    assert errors["extended"] == pytest.approx(result["holdout_error_after"]["hub_angle"]["rmse"], rel=0.05)


def test_two_effect_session_selects_both(params):
    """Two undeclared effects at once, one on a driving pressure, one on a compared output: a 3 % rodless
    transducer gain and a 5 ms hub encoder delay (0.6 s session). Alone, the gain is matched as well by a
    constant force or a rod-side gain (each leaves the delay's share, and the gain leans on it), so only
    fitting the two together, with the first one's stand-ins tried, gives both."""
    effects = {"sensor_scale@pressure_rodless": 1.03, "sensor_delay@hub_angle": 0.005}
    sessions = [SessionSignals(name, emulate_session(SESSION, effects, seed=seed, duration=0.6).signals)
                for name, seed in (("fit", FIT_SEED), ("holdout", HOLDOUT_SEED))]
    run = refine_sessions([sessions[0]], [sessions[1]], params, max_effects=2)   # 3 selects the same two, one round later
    r = run.result
    assert sorted(r.selected) == sorted(effects)
    for e in r.selected_effects:
        (value,) = e["params"].values()
        assert value == pytest.approx(effects[f"{e['name']}@{e['signal']}"], rel=0.02), e
    # the held-out error falls by more than 99 % on both signals, to within three times the true effects' error:
    # measured on the seed-calibrated defaults 2.35x (hub angle, 3.70e-5 vs 1.57e-5 rad) and 2.53x (piston), with
    # the values within 0.2 % of the truth; on the reconstruction (config/rig_reconstruction.yaml), where the
    # bound was 2x, 1.11x / 1.06x (2.88e-5 vs 2.60e-5 rad): refine's error stays, the truth's is lower here
    truth = evaluate(run.model, (Effect("sensor_scale", (("scale", 1.03),), "pressure_rodless"),
                                 Effect("sensor_delay", (("delay", 0.005),), "hub_angle")), {}).errors(HOLDOUT)
    for s in r.signals:
        assert r.holdout_error_after[s]["rmse"] < 0.01 * r.holdout_error_before[s]["rmse"], s
        assert r.holdout_error_after[s]["rmse"] < 3.0 * truth[s]["rmse"], s
