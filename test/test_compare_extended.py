"""An extended parameter file's sensor-side extensions in `compare --simulate` and `simulate --pressures`: the
measured driving pressures are undone into the physical ones before they drive the model, the model outputs are
read as the rig's sensors would record them, so the file gives in compare the error refine computes for it.

The session: the first 0.8 s of the no-load swing (as test_refine_luffing) with a 3 % gain on the rodless
pressure transducer (input side: the replay pushes with 3 % too much force) and a 5 ms hub encoder delay (output
side: a pure view of the hub angle)."""
from __future__ import annotations

import json

import pytest

from shell_manipulator_sim import cli
from shell_manipulator_sim.params import load_params, params_to_yaml, replace_params
from shell_manipulator_sim.rig.config import load_emulation_config
from shell_manipulator_sim.rig.profiles import luffing_overrides
from shell_manipulator_sim.rig.sessions import emulate_session

SESSION, DURATION, SEED = "luffing_noload", 0.8, 42
GAIN, DELAY = 1.03, 0.005
EFFECTS = {"sensor_scale@pressure_rodless": GAIN, "sensor_delay@hub_angle": DELAY}
SCALE = f"extensions.sensor_scale={{enabled: true, signal: pressure_rodless, parameters: {{scale: {GAIN}}}}}"
DELAYED = f"extensions.sensor_delay={{enabled: true, signal: hub_angle, parameters: {{delay: {DELAY}}}}}"


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """The session bag and parameter files: plain (the rig file the session was run with), the input-side
    extension only, the output-side one only, and both (the true effects, written by hand)."""
    tmp = tmp_path_factory.mktemp("compare_extended")
    params = replace_params(load_params(), luffing_overrides(getattr(load_emulation_config().sessions, SESSION)))
    emulate_session(SESSION, EFFECTS, seed=SEED, duration=DURATION).write_bag(tmp / "rig")
    out = {"bag": tmp / "rig", "tmp": tmp}
    for name, overrides in (("plain", []), ("input", [SCALE]), ("output", [DELAYED]), ("both", [SCALE, DELAYED])):
        path = tmp / f"{name}.yaml"
        path.write_text(params_to_yaml(load_params(tmp / "plain.yaml", overrides) if overrides else params))
        out[name] = path
    return out


def _json(capsys, *args) -> dict:
    code = cli.main([str(a) for a in args])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    return json.loads(captured.out.strip().splitlines()[-1])


def _compare(capsys, files, name) -> dict:
    result = _json(capsys, "compare", files["bag"], "--simulate", "--params", files[name],
                   "--signals", "hub_angle,piston_position", "--json", "-q")
    return {k: v["rmse"] for k, v in result["signals"].items()}


def test_extended_file_lowers_compare_error_both_ways(files, capsys):
    rmse = {name: _compare(capsys, files, name) for name in ("plain", "input", "output", "both")}
    # the pressure gain drives the replay off (tens of mrad); undone, the piston follows the rig
    assert rmse["input"]["piston_position"] < 0.01 * rmse["plain"]["piston_position"]
    assert rmse["input"]["hub_angle"] < 0.1 * rmse["plain"]["hub_angle"]
    # what remains on the hub angle is the encoder delay: about |hub rate| * 5 ms, which the view removes
    assert rmse["both"]["hub_angle"] < 0.05 * rmse["input"]["hub_angle"]
    # the delay is a view of the output only: it leaves the piston as it is, with or without the gain
    assert rmse["both"]["piston_position"] == pytest.approx(rmse["input"]["piston_position"], rel=1e-9)
    assert rmse["output"]["piston_position"] == pytest.approx(rmse["plain"]["piston_position"], rel=1e-9)
    assert rmse["output"]["hub_angle"] < rmse["plain"]["hub_angle"]


def test_compare_gives_refines_error_for_the_file(files, capsys):
    """refine's luffing model evaluated with the true effects (what refine reports as error_after when it selects
    them) and compare driven by the same bag with the file holding them agree."""
    from shell_manipulator_sim.refine.effects import Effect
    from shell_manipulator_sim.refine.luffing_session import LuffingSessionModel
    from shell_manipulator_sim.refine.search import evaluate
    from shell_manipulator_sim.refine.session import HOLDOUT

    params = load_params(files["plain"])
    model = LuffingSessionModel(params, [files["bag"]], [files["bag"]], split=1.0)
    truth = (Effect("sensor_scale", (("scale", GAIN),), "pressure_rodless"),
             Effect("sensor_delay", (("delay", DELAY),), "hub_angle"))
    refine_after = evaluate(model, truth, {}).errors(HOLDOUT)
    refine_before = evaluate(model, (), {}).errors(HOLDOUT)
    extended, plain = _compare(capsys, files, "both"), _compare(capsys, files, "plain")
    for s in ("hub_angle", "piston_position"):
        # refine's replay samples the model at the rig's rate (2 kHz), compare at solver.output_rate (1 kHz)
        # and starts at the first pressure stamp: measured 0.3 % apart, 2 % allowed
        assert extended[s] == pytest.approx(refine_after[s]["rmse"], rel=0.02), s
        assert plain[s] == pytest.approx(refine_before[s]["rmse"], rel=0.02), s
        assert extended[s] < 0.01 * plain[s], s


def test_simulate_writes_the_measured_view(files, capsys):
    """simulate --pressures with the extended file: the bag holds what the sensors would record, so comparing it
    (--sim, offset 0) gives compare --simulate's error; the summary stays the physical run's."""
    sim_bag = files["tmp"] / "sim_both"
    summary = _json(capsys, "simulate", "--pressures", files["bag"], "--params", files["both"], "--duration",
                    DURATION, "--out", sim_bag, "--json")
    assert summary["sensor_extensions"] == ["hub_angle", "pressure_rodless"]
    from_bag = _json(capsys, "compare", files["bag"], "--sim", sim_bag, "--offset", "0", "--json", "-q")["signals"]
    direct = _compare(capsys, files, "both")
    plain = _compare(capsys, files, "plain")
    for s in ("hub_angle", "piston_position"):
        # simulate's model time is the bag's stamps, compare's starts at the first one (1 ms): within 20 %
        assert from_bag[s]["rmse"] == pytest.approx(direct[s], rel=0.2), s
        assert from_bag[s]["rmse"] < 0.01 * plain[s], s
    # the written rodless pressure is the model's (physical) one seen through the 3 % gain, i.e. the recording
    # up to its noise; unviewed it would be 3 % below it
    from shell_manipulator_sim.io.bags import read_signals

    recorded = read_signals(files["bag"], "rig")["pressure_rodless"].values
    assert from_bag["pressure_rodless"]["rmse"] < 0.1 * (GAIN - 1.0) * float(abs(recorded).mean())
