"""README "Live comparison in six commands": the commands as written there, run as a user types them (ros2
run -> python -m shell_manipulator_sim.nodes.<node>, shell-manipulator -> python -m shell_manipulator_sim.cli),
and the live numbers with default parameters equal `compare --simulate` on the same session (issue 16's
done-when: hub angle RMSE to 1e-9 rad), as does `compare --sim` of `simulate --pressures`. A Foxglove
WebSocket client on ws://127.0.0.1:8765 (what the README opens) sees the played rig session thinned to the
view's display rate on its stamps, the simulation and the comparison's errors."""
from __future__ import annotations

import json
import re
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np

from shell_manipulator_sim import testing

from foxglove_client import FoxgloveClient
from node_testing import bag_messages, error_lines, wait_exit, wait_for_log

ROOT = Path(__file__).resolve().parent.parent
SECTION = "## Live comparison in six commands"


def readme_commands() -> list[list[str]]:
    text = (ROOT / "README.md").read_text()
    section = text[text.index(SECTION):]
    block = re.search(r"```\n(.*?)```", section, re.S).group(1)
    return [shlex.split(line) for line in block.strip().splitlines()]


def as_argv(words: list[str]) -> list[str]:
    if words[:3] == ["ros2", "run", "shell_manipulator_sim"]:
        return ["-m", f"shell_manipulator_sim.nodes.{words[3]}", *words[4:]]
    assert words[0] == "shell-manipulator", words
    return [sys.executable, "-m", "shell_manipulator_sim.cli", *words[1:]]


def test_six_commands_and_live_equals_offline(domain_id, tmp_path):
    commands = readme_commands()
    assert len(commands) == 6
    (tmp_path / "bags").symlink_to(ROOT / "bags")
    ready = ["simulator ready", "comparing", "recording", "Foxglove WebSocket server on ws://127.0.0.1:8765"]
    watched = ["/rig/hub_joint", "/sim/hub_joint", "/comparison/hub_angle_error", "/comparison/statistics"]
    procs = []
    client = None
    try:
        for words, text in zip(commands[:4], ready):
            procs.append(testing.NodeProcess(as_argv(words), domain_id=domain_id, cwd=tmp_path))
            assert wait_for_log(procs[-1], text, 120.0), procs[-1].output
        client = FoxgloveClient(8765)                       # the README's ws://127.0.0.1:8765
        assert client.wait_advertised(41), client.channels.keys()
        client.subscribe(watched)
        for topic in watched:                               # the server has taken the subscriptions
            assert wait_for_log(procs[3], f"subscribed to {topic}", 30.0), procs[3].output
        player = testing.NodeProcess(as_argv(commands[4]), domain_id=domain_id, cwd=tmp_path)
        procs.append(player)
        assert wait_exit(player, 60.0) == 0, player.output
        assert wait_for_log(procs[0], "ended with its input", 30.0), procs[0].output
        for proc in procs[:4]:
            proc.stop()                                   # Ctrl-C
            assert proc.returncode == 0, proc.output
    finally:
        if client is not None:
            client.close()
        for proc in procs:
            proc.close()
    for proc in procs:
        assert not error_lines(proc.output), proc.output
        warnings = [line for line in proc.output.splitlines()
                    if "[WARN]" in line and "still no pressure samples" not in line]
        assert not warnings, proc.output
    # the view: the rig session on the 20 ms grid of its stamps (display_rate 50 Hz), the model, the errors
    from shell_manipulator_sim.live.view_channels import Thinning, header_stamp_ns

    # (best-effort subscriptions: on a loaded machine the view may lose messages, never the comparison; how many
    # it loses depends on the load -- 94 of 101 slots beside a CPU-bound process in CI -- so what is asserted is
    # what holds at any load: the rig's own bytes, in order, at most one per 20 ms slot of stamps; the complete
    # grid is checked with reliable subscriptions in test_node_live_view)
    rig = [raw for _, raw in bag_messages(ROOT / "bags" / "luffing_load_clean", "/rig/hub_joint")]
    thinning = Thinning([20_000_000])
    expected = [raw for raw in rig if thinning.admit(0, header_stamp_ns(raw))]
    shown = client.messages("/rig/hub_joint")
    positions = {raw: i for i, raw in enumerate(rig)}
    assert all(raw in positions for raw in shown) and sorted(shown, key=positions.get) == shown
    stamps = np.array([header_stamp_ns(raw) for raw in shown])
    slots = (stamps - header_stamp_ns(rig[0])) // 20_000_000
    assert np.all(np.diff(slots) > 0) and len(expected) >= len(shown) > 10, (len(shown), len(expected))
    assert client.count("/sim/hub_joint") > 10 and client.count("/comparison/hub_angle_error") > 10
    assert client.count("/comparison/statistics") >= 1
    live = json.loads((tmp_path / "live_report.json").read_text())
    assert live["present"], (live["missing"], procs[1].output[-3000:], procs[0].output[-2000:])
    offline = subprocess.run(as_argv(commands[5]) + ["--json", "--quiet"], cwd=tmp_path, capture_output=True,
                             text=True, timeout=300)
    assert offline.returncode == 0, offline.stderr
    offline = json.loads(offline.stdout.strip().splitlines()[-1])
    # the recording is the session: the offline run of step 5 is that of the original bag
    session, original = tmp_path / "session_1", ROOT / "bags" / "luffing_load_clean"
    for name in ("/rig/hub_joint", "/rig/pressure_rodless", "/rig/pressure_rod"):
        assert [r for _, r in bag_messages(session, name)] == [r for _, r in bag_messages(original, name)]
    assert set(live["present"]) == set(offline["signals"]) == {"hub_angle", "piston_position", "strain_beam1",
                                                                "strain_beam2"}
    assert live["inputs_not_compared"] == offline["inputs_not_compared"] == ["pressure_rodless", "pressure_rod"]
    assert "none with hub_rate" in live["missing"]["hub_rate"]
    for key, entry in offline["signals"].items():
        assert live["signals"][key]["count"] == entry["count"], key
        assert abs(live["signals"][key]["rmse"] - entry["rmse"]) <= 1e-9 * (1.0 if key == "hub_angle" else 1e-3), \
            (key, live["signals"][key]["rmse"], entry["rmse"])
    hub_live, hub_offline = live["signals"]["hub_angle"]["rmse"], offline["signals"]["hub_angle"]["rmse"]
    print(f"hub angle RMSE: live {hub_live!r} rad, compare --simulate {hub_offline!r} rad")

    # simulate --pressures writes the run on the rig's time base: compare --sim takes it at offset 0
    sim_bag = tmp_path / "sim_run"
    run = subprocess.run([sys.executable, "-m", "shell_manipulator_sim.cli", "simulate", "--pressures",
                          str(session), "--out", str(sim_bag), "--json"], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert json.loads(run.stdout.strip().splitlines()[-1])["time_origin_s"] == 0.001
    third = subprocess.run([sys.executable, "-m", "shell_manipulator_sim.cli", "compare", str(session), "--sim",
                            str(sim_bag), "--json", "--quiet"], capture_output=True, text=True, timeout=300)
    assert third.returncode == 0, third.stderr
    third = json.loads(third.stdout.strip().splitlines()[-1])
    assert third["offset_s"] == 0.0 and third["offset_note"]
    assert set(third["signals"]) == set(offline["signals"])
    assert abs(third["signals"]["hub_angle"]["rmse"] - hub_offline) <= 1e-9
