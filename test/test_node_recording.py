"""Crash-safe recording (issue 16, item 12): the recorder killed with SIGKILL mid-session leaves a bag at
bag_path that reads back everything up to its last checkpoint (<= flush_period); a kill during a checkpoint
write (a truncated summary) is restored by `shell-manipulator reindex`; io.recording round trips."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from shell_manipulator_sim.io.bags import bag_contents, read_signals
from shell_manipulator_sim.topics import load_topics

from node_testing import RawSink, bag_messages, spin_until_quiet, start_node, wait_for_log

CATALOG = load_topics()
ROOT = Path(__file__).resolve().parent.parent
LUFFING = ROOT / "bags" / "luffing_load_clean"
RIG_HUB = CATALOG.topic("rig", "hub_joint")
FLUSH_PERIOD = 0.5


def checkpointed(bag: Path) -> int:
    """The hub messages a reader sees in the bag right now (its metadata.yaml: the last checkpoint)."""
    try:
        return bag_contents(bag).topics.get(RIG_HUB.name, ("", 0))[1]
    except Exception:  # between the recorder's start and its first checkpoint
        return 0


def test_recorder_killed_mid_session_keeps_what_it_flushed(ros, tmp_path):
    """SIGKILL while a session plays (looped, so the kill is mid-session however loaded the machine): the bag
    at bag_path opens as it is and holds, per topic, the session's messages in order, at least everything its
    last checkpoint before the kill (every flush_period) held."""
    bag = tmp_path / "session"
    recorder = start_node("recorder", {"bag_path": bag, "topics": ["rig"], "flush_period": FLUSH_PERIOD},
                          ros.domain_id)
    observer = ros.node("observer")
    seen = RawSink(observer, RIG_HUB)          # what the player sent, in order
    player = None
    checkpoints = []
    try:
        assert wait_for_log(recorder, "recording", 30.0), recorder.output
        player = start_node("bag_player", {"bag_path": LUFFING, "wait_for_subscribers": 2, "loop": True,
                                           "wait_for_topics": [RIG_HUB.name]}, ros.domain_id)
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline:          # watch the bag as a reader would, until 3 checkpoints
            ros.spin_for(0.05)
            count = checkpointed(bag)
            if count and (not checkpoints or count > checkpoints[-1]):
                checkpoints.append(count)
            if len(checkpoints) >= 3 and count >= 1500:
                break
        os.killpg(recorder.pgid, signal.SIGKILL)
        recorder.wait(10.0)
        recorded = [raw for _, raw in bag_messages(bag, RIG_HUB.name)]   # the bag does not change any more
        # the session goes on (looped) past what the killed recorder holds: wait for it here, not for a time
        assert ros.spin_until(lambda: len(seen) > len(recorded), 30.0), (len(seen), len(recorded))
        player.stop()
        assert spin_until_quiet(ros, seen)
    finally:
        if player is not None:
            player.close()
        recorder.close()
    assert recorder.returncode == -signal.SIGKILL
    assert len(checkpoints) >= 3, checkpoints                     # periodic: readable while it records
    contents = bag_contents(bag)                                  # opens as it is: no reindex needed
    assert contents.custom.get("shell_manipulator_sim.recording") == "open"
    assert checkpoints[-1] <= len(recorded) < len(seen), (checkpoints, len(recorded), len(seen))
    assert recorded == seen.data[:len(recorded)]                  # the session's start, in order, intact
    first_pass = {name: [r for _, r in bag_messages(LUFFING, name)] for name in contents.topics}
    for name, (msg_type, count) in contents.topics.items():
        n = min(count, len(first_pass[name]))
        assert n > 0 and [r for _, r in bag_messages(bag, name)][:n] == first_pass[name][:n], name
    signals = read_signals(bag, "rig")
    assert len(signals["hub_angle"]) == len(recorded)


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "shell_manipulator_sim.cli", *args], capture_output=True,
                          text=True, timeout=120)


def test_reindex_restores_a_recording_killed_while_writing(tmp_path):
    """A kill inside a checkpoint write: the file ends in a torn summary. `info` says what to do, `reindex`
    keeps every complete chunk and the bag reads again; a bag cut inside a chunk (rosbags' own writer, zstd)
    keeps the chunks before the cut."""
    from shell_manipulator_sim.io.recording import McapRecording

    bag = tmp_path / "torn"
    recording = McapRecording(bag)
    messages = {name: bag_messages(LUFFING, name) for name in (RIG_HUB.name, CATALOG.topic("rig", "piston").name)}
    for i in range(3000):
        for name, msgs in messages.items():
            recording.write(name, CATALOG.by_name(name).msg_type, *msgs[i])
        if i in (999, 1999):
            recording.checkpoint()
    recording.write(RIG_HUB.name, RIG_HUB.msg_type, *messages[RIG_HUB.name][3000])
    recording.abort()                                     # messages 2000.. never checkpointed
    mcap = bag / "torn.mcap"
    os.truncate(mcap, mcap.stat().st_size - 60)           # the footer torn off
    broken = run_cli("info", str(bag))
    assert broken.returncode == 2 and "cannot open bag" in broken.stderr
    (bag / "metadata.yaml").unlink()                      # and no metadata either (as a killed rosbags writer)
    broken = run_cli("info", str(bag))
    assert broken.returncode == 2 and "reindex" in broken.stderr and broken.stderr.count("\n") == 1
    result = run_cli("reindex", str(bag), "--json")
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout.strip().splitlines()[-1])
    assert report["counts"] == {name: 2000 for name in messages}
    for name, msgs in messages.items():
        assert [r for _, r in bag_messages(bag, name)] == [r for _, r in msgs[:2000]]
    assert run_cli("info", str(bag)).returncode == 0

    cut = tmp_path / "cut"
    cut.mkdir()
    source = next(LUFFING.glob("*.mcap"))
    data = source.read_bytes()
    (cut / source.name).write_bytes(data[: int(len(data) * 0.6)])
    result = run_cli("reindex", str(cut), "--json")
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout.strip().splitlines()[-1])
    assert 0 < report["messages"] < sum(c for _, c in bag_contents(LUFFING).topics.values())
    assert "ends inside a record" in report["stopped"]
    for name, count in report["counts"].items():
        assert [r for _, r in bag_messages(cut, name)] == [r for _, r in bag_messages(LUFFING, name)][:count]


def test_recording_reads_as_rosbags_writes_it(tmp_path):
    """The in-place writer's bag: same messages, types, log times and metadata as the rosbags writer's."""
    from shell_manipulator_sim.io.recording import McapRecording

    bag = tmp_path / "copy"
    recording = McapRecording(bag, sync=False)
    names = sorted(bag_contents(LUFFING).topics)
    expected = {}
    for name in names:
        expected[name] = bag_messages(LUFFING, name)
    merged = sorted((log, name, raw) for name, msgs in expected.items() for log, raw in msgs)
    for k, (log, name, raw) in enumerate(merged):
        recording.write(name, CATALOG.by_name(name).msg_type, log, raw)
        if k % 5000 == 4999:
            recording.checkpoint()
    recording.close()
    assert bag_contents(bag).topics == bag_contents(LUFFING).topics
    assert bag_contents(bag).custom["shell_manipulator_sim.recording"] == "closed"
    for name in names:
        assert bag_messages(bag, name) == expected[name]
    a, b = read_signals(bag, "rig"), read_signals(LUFFING, "rig")
    for key in b:
        np.testing.assert_array_equal(a[key].t, b[key].t)
        np.testing.assert_array_equal(a[key].values, b[key].values)
