"""bag_player node and `shell-manipulator play`: recorded bytes at recorded timing, /clock (log time and header
time bases), late joiner, loop with and without restamping, unknown types skipped, bad input."""
from __future__ import annotations

import struct
import sys

import numpy as np

from shell_manipulator_sim import testing
from shell_manipulator_sim.io.bags import SignalBagWriter, typestore
from shell_manipulator_sim.topics import load_topics

from node_testing import RawSink, bag_messages, error_lines, spin_until_exit, start_node, wait_exit

CATALOG = load_topics()
PISTON = CATALOG.topic("rig", "piston")
PRESSURE = CATALOG.topic("rig", "pressure_rod")
CLOCK = CATALOG.clock()
DEEP = 10000   # the test's own /clock subscriptions keep every tick while the test process is busy


def clock_ns(msg) -> int:
    return msg.clock.sec * 1_000_000_000 + msg.clock.nanosec


def small_bag(path, rate_hz=500.0, duration=1.0, storage="mcap", log_offset=0.0, clock=False):
    t = np.arange(1, int(duration * rate_hz) + 1) / rate_hz
    with SignalBagWriter(path, storage=storage) as bag:
        log = np.round((t + log_offset) * 1e9).astype(np.int64)
        bag.write_topic("rig", "piston", t, {"piston_position": np.sin(t)}, log_times_ns=log)
        bag.write_topic("rig", "pressure_rod", t, {"pressure_rod": 3e6 + t}, log_times_ns=log)
        if clock:
            bag.write_clock(t + 100.0)
    return t


def test_recorded_bytes_timing_and_clock(ros, tmp_path):
    """Bytes exactly as recorded, no faster than recorded (rate 2), /clock every 1 ms of bag time; the bag's
    own /clock is not replayed when the player publishes /clock."""
    from rosgraph_msgs.msg import Clock

    bag = tmp_path / "session"
    t = small_bag(bag, clock=True)
    node = ros.node("observer")
    pistons, pressures = RawSink(node, PISTON), RawSink(node, PRESSURE)
    clocks = []
    node.create_subscription(Clock, CLOCK.name, clocks.append, DEEP)
    player = start_node("bag_player", {"bag_path": bag, "rate": 2.0, "clock": True, "wait_for_subscribers": 1},
                        ros.domain_id)
    try:
        assert ros.spin_until(lambda: len(pistons) == t.size and len(pressures) == t.size, 30.0), player.output
        assert spin_until_exit(ros, player, 15.0) == 0, player.output
        expected_ticks = (round(t[-1] * 1e9) - round(t[0] * 1e9)) // 1_000_000 + 1   # up to the last message
        assert ros.spin_until(lambda: len(clocks) >= expected_ticks, 10.0), (len(clocks), expected_ticks)
    finally:
        player.close()
    assert pistons.data == [raw for _, raw in bag_messages(bag, PISTON.name)]
    assert pressures.data == [raw for _, raw in bag_messages(bag, PRESSURE.name)]
    span = pistons.items[-1][1] - pistons.items[0][1]
    assert span >= 0.95 * (t[-1] - t[0]) / 2.0 - 0.01, span      # never ahead of the recorded timing
    assert span <= (t[-1] - t[0]) / 2.0 + 3.0
    ticks = [clock_ns(m) for m in clocks]
    assert len(ticks) == expected_ticks, player.output
    assert all(b - a == 1_000_000 for a, b in zip(ticks, ticks[1:]))   # 1 kHz of bag time (msg_configs)
    assert ticks[0] >= round(t[0] * 1e9) and ticks[-1] <= round(t[-1] * 1e9)
    assert max(ticks) < 50e9                                          # not the recorded /clock (t + 100 s)
    assert "played" in player.output and not error_lines(player.output)


def test_sqlite3_and_header_clock(ros, tmp_path):
    """A sqlite3 bag whose log times are 1000 s after the header stamps: clock_source=header gives /clock on
    the header time base."""
    from rosgraph_msgs.msg import Clock

    bag = tmp_path / "session_sqlite"
    t = small_bag(bag, rate_hz=200.0, duration=0.5, storage="sqlite3", log_offset=1000.0)
    node = ros.node("observer")
    pistons = RawSink(node, PISTON)
    clocks = []
    node.create_subscription(Clock, CLOCK.name, clocks.append, DEEP)
    player = start_node("bag_player", {"bag_path": bag, "rate": 2.0, "clock": True, "clock_source": "header",
                                       "clock_rate": 200.0,
                                       "wait_for_subscribers": 1, "wait_for_topics": [PISTON.name, CLOCK.name]},
                        ros.domain_id)
    try:
        assert spin_until_exit(ros, player, 20.0) == 0, player.output
        assert ros.spin_until(lambda: len(pistons) == t.size, 5.0)
    finally:
        player.close()
    assert pistons.data == [raw for _, raw in bag_messages(bag, PISTON.name)]
    ticks = np.array([clock_ns(m) for m in clocks]) * 1e-9
    np.testing.assert_allclose(np.diff(ticks), 1 / 200.0, atol=1e-9)
    assert ticks.size == int(round((t[-1] - t[0]) * 200)) + 1
    assert ticks[0] >= t[0] - 1e-9 and ticks[-1] <= t[-1] + 1e-9     # header time base, not log time + 1000 s


def test_late_joiner(ros, tmp_path):
    """A subscriber joining mid-playback gets the rest, in order, and the early one misses nothing."""
    bag = tmp_path / "session"
    t = small_bag(bag, rate_hz=1000.0, duration=1.5)
    early_node, late_node = ros.node("early"), ros.node("late")
    early = RawSink(early_node, PISTON)
    player = start_node("bag_player", {"bag_path": bag, "wait_for_subscribers": 1, "topics": [PISTON.name]},
                        ros.domain_id)
    late = None
    try:
        assert ros.spin_until(lambda: len(early) >= 300, 30.0), player.output
        late = RawSink(late_node, PISTON)
        assert ros.spin_until(lambda: len(early) == t.size, 20.0), player.output
        assert spin_until_exit(ros, player, 10.0) == 0, player.output
        recorded = [raw for _, raw in bag_messages(bag, PISTON.name)]
        assert ros.spin_until(lambda: len(late) > 0 and late.data[-1] == recorded[-1], 10.0), len(late)
    finally:
        player.close()
    assert early.data == recorded
    assert 0 < len(late) <= t.size - 300
    assert late.data == recorded[-len(late):]          # a contiguous tail up to the last message


def test_loop_restamped_and_original(ros, tmp_path):
    """loop: with restamping every pass is shifted by span + one interval (stamps and /clock go on);
    without, the recorded bytes repeat and time jumps back."""
    from rosgraph_msgs.msg import Clock

    bag = tmp_path / "loop"
    t = small_bag(bag, rate_hz=200.0, duration=0.5)
    n = t.size
    node = ros.node("observer")
    restamped, original = RawSink(node, PISTON), RawSink(node, PRESSURE)
    clocks = []
    node.create_subscription(Clock, CLOCK.name, clocks.append, DEEP)
    a = start_node("bag_player", {"bag_path": bag, "loop": True, "rate": 4.0, "clock": True, "clock_rate": 200.0,
                                  "topics": [PISTON.name], "wait_for_subscribers": 1}, ros.domain_id)
    b = start_node("bag_player", {"bag_path": bag, "loop": True, "rate": 4.0, "loop_restamp": False,
                                  "topics": [PRESSURE.name], "wait_for_subscribers": 1}, ros.domain_id)
    try:
        # three passes of each, and /clock into the third pass of the restamped one (ticks, not how many of them
        # arrived: the clock QoS keeps the last 100, so a subscriber that falls behind may miss some)
        assert ros.spin_until(lambda: len(restamped) >= 3 * n and len(original) >= 3 * n and clocks
                              and clock_ns(clocks[-1]) >= restamped.stamps_ns()[2 * n], 40.0), a.output + b.output
        a.stop()
        b.stop()
        assert a.returncode == 0 and b.returncode == 0, a.output + b.output
    finally:
        a.close()
        b.close()
    shift = round((t[-1] - t[0]) * 1e9) + round((t[1] - t[0]) * 1e9)
    s = np.array(restamped.stamps_ns())
    assert np.all(np.diff(s) > 0)
    np.testing.assert_array_equal(s[n:2 * n] - s[:n], shift)
    np.testing.assert_array_equal(s[2 * n:3 * n] - s[:n], 2 * shift)
    recorded = [raw for _, raw in bag_messages(bag, PRESSURE.name)]
    assert original.data[:3 * n] == recorded * 3
    ticks = [clock_ns(m) for m in clocks]
    assert ticks[-1] >= s[2 * n] and all(b > a for a, b in zip(ticks, ticks[1:]))       # time goes on, in order
    assert "time continues" in a.output and "time jumps back" in b.output


def _custom_type_bag(path):
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(get_types_from_msg("float64 value\nint32 count", "nonexistent_pkg/msg/Gauge"))
    custom = store.types["nonexistent_pkg/msg/Gauge"]
    base = typestore()
    from shell_manipulator_sim.io.bags import default_message

    writer = Writer(path, version=9)
    writer.open()
    piston = writer.add_connection(PISTON.name, PISTON.msg_type, typestore=base)
    gauges = [writer.add_connection(name, "nonexistent_pkg/msg/Gauge", typestore=store)
              for name in ("/lab/gauge_a", "/lab/gauge_b")]
    sent = []
    for i in range(50):
        msg = default_message(PISTON.msg_type)
        msg.header.stamp.sec, msg.header.stamp.nanosec = 0, i * 10_000_000
        msg.name, msg.position = ["cylinder_piston"], np.array([0.01 * i])
        raw = bytes(base.serialize_cdr(msg, PISTON.msg_type))
        writer.write(piston, i * 10_000_000, raw)
        sent.append(raw)
        for conn in gauges:
            writer.write(conn, i * 10_000_000 + 1, bytes(store.serialize_cdr(custom(value=1.0, count=i),
                                                                             "nonexistent_pkg/msg/Gauge")))
    writer.close()
    return sent


def test_unknown_type_skipped_with_one_warning(ros, tmp_path):
    bag = tmp_path / "custom"
    sent = _custom_type_bag(bag)
    node = ros.node("observer")
    pistons = RawSink(node, PISTON)
    player = start_node("bag_player", {"bag_path": bag, "rate": 5.0, "wait_for_subscribers": 1,
                                       "wait_for_topics": [PISTON.name]}, ros.domain_id)
    try:
        assert spin_until_exit(ros, player, 20.0) == 0, player.output
        assert ros.spin_until(lambda: len(pistons) == len(sent), 5.0)
    finally:
        player.close()
    assert pistons.data == sent
    warnings = [line for line in player.output.splitlines() if "nonexistent_pkg/msg/Gauge" in line]
    assert len(warnings) == 1 and "[WARN]" in warnings[0] and "/lab/gauge_a" in warnings[0], player.output
    assert not error_lines(player.output)


def test_bad_input_one_error_and_exit_code(domain_id, tmp_path):
    from rosbags.rosbag2 import Writer

    from shell_manipulator_sim.io.bags import default_message

    good = tmp_path / "good"
    small_bag(good, rate_hz=100.0, duration=0.2)
    truncated = tmp_path / "truncated"
    small_bag(truncated, rate_hz=2000.0, duration=1.0)
    data = next(truncated.glob("*.mcap"))
    data.write_bytes(data.read_bytes()[: data.stat().st_size // 2])
    garbage = tmp_path / "garbage"
    garbage.mkdir()
    (garbage / "metadata.yaml").write_text("rosbag2_bagfile_information: {version: 9\n")
    wrong = tmp_path / "wrong_type"
    writer = Writer(wrong, version=9)
    writer.open()
    conn = writer.add_connection(PISTON.name, PRESSURE.msg_type, typestore=typestore())
    writer.write(conn, 1, bytes(typestore().serialize_cdr(default_message(PRESSURE.msg_type), PRESSURE.msg_type)))
    writer.close()
    cases = {
        "missing": ({"bag_path": tmp_path / "nope"}, "no such bag"),
        "truncated": ({"bag_path": truncated}, "truncated"),
        "garbage": ({"bag_path": garbage}, "cannot open bag"),
        "topic": ({"bag_path": good, "topics": ["/rig/nope"]}, "/rig/nope not in the bag"),
        "type": ({"bag_path": wrong}, f"{PISTON.name} has type {PRESSURE.msg_type}, msg_configs says"),
        "rate": ({"bag_path": good, "rate": -1.0}, "rate"),
    }
    procs = {name: start_node("bag_player", params, domain_id) for name, (params, _) in cases.items()}
    try:
        for name, (_, text) in cases.items():
            proc = procs[name]
            code = wait_exit(proc, 30.0)
            errors = error_lines(proc.output)
            assert code == 2, (name, proc.output)
            assert len(errors) == 1 and text.split(":")[0] in proc.output, (name, proc.output)
            if name != "truncated":
                assert text in errors[0], (name, errors)
            assert "Traceback" not in proc.output, (name, proc.output)
    finally:
        for proc in procs.values():
            proc.close()


def test_cli_play(ros, tmp_path):
    bag = tmp_path / "session"
    t = small_bag(bag, rate_hz=400.0, duration=0.5)
    node = ros.node("observer")
    pistons, pressures = RawSink(node, PISTON), RawSink(node, PRESSURE)
    cli = testing.NodeProcess([sys.executable, "-m", "shell_manipulator_sim.cli", "play", str(bag), "--rate", "4",
                               "--topics", PISTON.name, "--wait-for-subscribers", "1", "--ack-timeout", "0.3"], domain_id=ros.domain_id)
    bad = testing.NodeProcess([sys.executable, "-m", "shell_manipulator_sim.cli", "play", str(bag), "--topics",
                               "/rig/nope"], domain_id=ros.domain_id)
    try:
        assert spin_until_exit(ros, cli, 30.0) == 0, cli.output
        assert ros.spin_until(lambda: len(pistons) == t.size, 5.0), cli.output
        assert wait_exit(bad, 30.0) == 2, bad.output
    finally:
        cli.close()
        bad.close()
    assert pistons.data == [raw for _, raw in bag_messages(bag, PISTON.name)]
    assert len(pressures) == 0                      # filtered out
    assert "/rig/nope not in the bag" in bad.output


def test_playback_schedule_without_ros(tmp_path):
    """The timing loop on a fake clock: due times follow log time / rate, ticks follow clock_rate, a repeat's
    shift is the span plus one interval."""
    from shell_manipulator_sim.nodes.bag_player import Playback, plan_playback

    bag = tmp_path / "session"
    t = small_bag(bag, rate_hz=100.0, duration=0.3)
    plan = plan_playback(bag, CATALOG, [PISTON.name])
    now = [0.0]
    published, ticks = [], []
    stop_after = 2 * t.size

    def publish(index, data):
        published.append((now[0], struct.unpack_from("<iI", data, 4)))

    playback = Playback(plan, publish, rate=2.0, loop=True, publish_clock=lambda ns: ticks.append((now[0], ns)),
                        clock_rate=50.0, should_stop=lambda: len(published) >= stop_after,
                        clock=lambda: now[0], sleep=lambda dt: now.__setitem__(0, now[0] + dt))
    summary = playback.run()
    plan.close()
    due = np.array([p[0] for p in published])
    stamps = np.array([sec + nsec * 1e-9 for _, (sec, nsec) in published])
    shift = (t[-1] - t[0]) + (t[1] - t[0])
    np.testing.assert_allclose(due[:t.size], (t - t[0]) / 2.0, atol=1e-9)
    np.testing.assert_allclose(stamps[t.size:], t + shift, atol=1e-9)
    np.testing.assert_allclose(due[t.size:], (t - t[0] + shift) / 2.0, atol=1e-9)
    tick_times = np.array([ns for _, ns in ticks]) * 1e-9
    np.testing.assert_allclose(np.diff(tick_times), 1 / 50.0, atol=1e-9)
    assert summary.shift_ns == round(shift * 1e9)
