"""comparison node: the player -> comparison chain gives the offline `shell-manipulator compare` numbers (and
CSV) exactly; error topics, statistics on sim time, the report service; in-process: chunking does not change
anything, nearest + auto tolerance, a jump back restarts the alignment; bad input."""
from __future__ import annotations

import json
import math
import os
import struct
import subprocess
import sys

import numpy as np
import pytest

from shell_manipulator_sim.compare import compare_sessions
from shell_manipulator_sim.io.bags import read_signals
from shell_manipulator_sim.topics import load_topics

from node_testing import (RawSink, bag_messages, error_lines, spin_until_exit, start_node, wait_exit,
                          wait_for_log, write_session)

CATALOG = load_topics()
SIGNALS = ["hub_angle", "hub_rate", "piston_position", "pressure_rodless", "strain_beam1"]
STAT_KEYS = ("count", "rmse", "mae", "max_abs", "mean", "std", "t_max_abs", "lag_s", "dropped_outside",
             "dropped_gap", "skipped", "rig_samples", "t_start", "t_end")


def assert_same_statistics(node: dict, offline: dict, keys=STAT_KEYS) -> None:
    for key in keys:
        a, b = node[key], offline[key]
        if isinstance(b, float) or isinstance(a, float):
            assert a == pytest.approx(b, rel=1e-12, abs=1e-300), key
        else:
            assert a == b, key


def batch_rows(data: bytes) -> np.ndarray:
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import Float64MultiArray

    msg = deserialize_message(data, Float64MultiArray)
    assert [(d.label, d.size) for d in msg.layout.dim] == [("sample", len(msg.data) // 4),
                                                           ("stamp_s,error,sim,rig", 4)]
    return np.asarray(msg.data).reshape(-1, 4)


def test_player_to_comparison_equals_offline_compare(ros, tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray
    from std_srvs.srv import Trigger

    bag = tmp_path / "session"
    write_session(bag, duration=2.0, rig_rate=1000.0, sim_rate=500.0, offset=0.25, signals=SIGNALS)
    report, csv = tmp_path / "node.json", tmp_path / "node.csv"
    node_proc = start_node("comparison", {"offset": 0.25, "tolerance": 0.003, "report_path": report,
                                          "csv_path": csv, "use_sim_time": True, "statistics_period": 0.5},
                           ros.domain_id)
    pair = compare_sessions(read_signals(bag, "sim"), read_signals(bag, "rig"), offset=0.25, tolerance=0.003,
                            signals=["hub_angle"]).pairs["hub_angle"]
    observer = ros.node("observer")
    error_spec = CATALOG.topic("comparison", "hub_angle_error")
    stats_spec = CATALOG.topic("comparison", "statistics")
    errors = RawSink(observer, error_spec)
    batches = RawSink(observer, CATALOG.topic("comparison", "hub_angle_error_batch"))
    statistics = []
    stats_sub = observer.create_subscription(DiagnosticArray, stats_spec.name, statistics.append, 100)
    client = observer.create_client(Trigger, "/comparison/write_report")
    try:
        assert ros.spin_until(lambda: errors.sub.get_publisher_count() >= 1 and stats_sub.get_publisher_count() >= 1,
                              20.0), node_proc.output
        player = start_node("bag_player", {"bag_path": bag, "clock": True, "wait_for_subscribers": 1,
                                           "ack_timeout": 5.0}, ros.domain_id)
        try:
            assert spin_until_exit(ros, player, 40.0) == 0, player.output
        finally:
            player.close()
        # a burst the observer's transport could not take right away is resent on the next heartbeat
        assert ros.spin_until(lambda: len(errors) >= len(pair), 20.0), (len(errors), len(pair))
        assert ros.spin_until(lambda: sum(len(batch_rows(d)) for d in batches.data) >= len(pair), 10.0)
        assert client.wait_for_service(timeout_sec=10.0)
        future = client.call_async(Trigger.Request())
        assert ros.spin_until(future.done, 10.0)
        assert future.result().success, future.result().message
        mid_report = json.loads(report.read_text())     # what the service wrote, before the end of data
        node_proc.stop()
        assert node_proc.returncode == 0, node_proc.output
    finally:
        node_proc.close()
    final = json.loads(report.read_text())
    offline_csv = tmp_path / "offline.csv"
    cli = subprocess.run([sys.executable, "-m", "shell_manipulator_sim.cli", "compare", str(bag), "--sim", str(bag),
                          "--offset", "0.25", "--tolerance", "0.003", "--csv", str(offline_csv), "--json"],
                         capture_output=True, text=True, timeout=120)
    assert cli.returncode == 0, cli.stderr
    offline = json.loads(cli.stdout.strip().splitlines()[-1])
    assert set(final["signals"]) == set(offline["signals"]) == set(SIGNALS)
    for key in SIGNALS:
        assert_same_statistics(final["signals"][key], offline["signals"][key])
        assert final["signals"][key]["count"] > 1500
        assert 0 < mid_report["signals"][key]["count"] <= final["signals"][key]["count"]
    assert final["offset_s"] == 0.25 and final["interp"] == "linear"
    assert csv.read_text() == offline_csv.read_text()                     # the same table, byte for byte
    assert "pressure_rod" in final["missing"] and "piston_velocity" in final["missing"]
    # the error series of one signal: every aligned sample, x = sim - rig, y = sim, z = rig
    values = np.array([struct.unpack_from("<3d", raw, len(raw) - 24) for raw in errors.data])
    np.testing.assert_array_equal(errors.stamps_ns(), np.rint(pair.t * 1e9).astype(np.int64))
    np.testing.assert_array_equal(values, np.column_stack([pair.error, pair.sim, pair.rig]))
    # the same series in batches, one message per alignment pass: rows stamp_s, error, sim, rig
    rows = np.concatenate([batch_rows(d) for d in batches.data])
    np.testing.assert_array_equal(rows, np.column_stack([pair.t, pair.error, pair.sim, pair.rig]))
    assert 1 < len(batches) < len(pair) / 2, len(batches)          # passes batch several samples
    # statistics stamped with the latest rig stamp (the session time base), one status per signal
    assert statistics, node_proc.output
    # (the summary before any data has no session time yet: the node clock's, 0 with use_sim_time before /clock)
    stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in statistics if len(m.status) > 1]
    assert all(0.0 < s < 10.0 for s in stamps), stamps
    tables = [{s.name.split(": ", 1)[1]: {kv.key: kv.value for kv in s.values} for s in m.status} for m in statistics]
    # a summary first, then only the signals compared so far (none before the data: "nothing compared yet")
    assert all(next(iter(table)) == "compared" for table in tables)
    assert all(set(table) - {"compared"} == set(filter(None, table["compared"]["compared"].split(",")))
               and all(int(table[k]["count"]) > 0 for k in set(table) - {"compared"}) for table in tables)
    assert set(tables[-1]) == {"compared", *SIGNALS}
    tables = [table for table in tables if "hub_angle" in table]
    counts = [int(table["hub_angle"]["count"]) for table in tables]
    assert counts == sorted(counts) and counts[-1] > 0          # running statistics only grow
    latest = tables[-1]["hub_angle"]
    assert float(latest["rmse"]) > 0 and float(latest["max_abs"]) >= float(latest["mae"]) > 0
    assert not error_lines(node_proc.output)


# ------------------------------------------------------------------------------------ in-process
def make_node(ros, **params):
    from rclpy.parameter import Parameter

    from shell_manipulator_sim.nodes.comparison import ComparisonNode

    overrides = [Parameter(k, value=v) for k, v in params.items()]
    node = ComparisonNode(context=ros.context, parameter_overrides=overrides)
    ros.add(node)
    return node


def feed(node, bag, flush_every=None, rng=None):
    """The bag's messages into the node's subscription callbacks, in bag order, flushing at random points."""
    callbacks = {s.topic_name: s.callback for s in node.raw_inputs}
    topics = [name for name in callbacks if name in {t.name for t in CATALOG.topics()}]
    messages = sorted((log, name, raw) for name in topics for log, raw in bag_messages(bag, name))
    node.flush_period = 1e9          # no flushes from the data path: this test decides when
    node._next_flush = math.inf
    for i, (_, name, raw) in enumerate(messages):
        callbacks[name](raw)
        if flush_every and rng.random() < 1.0 / flush_every:
            node._flush()
    return len(messages)


def test_chunking_nearest_and_auto_tolerance_match_offline(ros, tmp_path):
    bag = tmp_path / "session"
    write_session(bag, duration=1.5, signals=["hub_angle", "pressure_rodless"])
    offline = compare_sessions(read_signals(bag, "sim"), read_signals(bag, "rig"), offset=0.0, tolerance="auto",
                               interp="nearest")
    reports = []
    for flush_every in (3, 400):
        node = make_node(ros, interp="nearest", signals=["hub_angle", "pressure_rodless"])
        feed(node, bag, flush_every, np.random.default_rng(flush_every))
        node.finish_alignment()
        reports.append(node.build_report()[0])
    for report in reports:
        assert set(report.signals) == {"hub_angle", "pressure_rodless"}
        for key, entry in report.signals.items():
            assert_same_statistics(entry, offline.signals[key])
            assert entry["tolerance_s"] == pytest.approx(offline.signals[key]["tolerance_s"], rel=1e-12)
            np.testing.assert_array_equal(report.pairs[key].error, offline.pairs[key].error)


def test_jump_back_restarts_alignment(ros, tmp_path):
    """The same pass twice (a loop without restamping): each pass is aligned like a session of its own and the
    statistics add up."""
    bag = tmp_path / "session"
    write_session(bag, duration=0.8, signals=["piston_position"])
    offline = compare_sessions(read_signals(bag, "sim"), read_signals(bag, "rig"), offset=0.0, tolerance=0.003)
    node = make_node(ros, tolerance=0.003, signals=["piston_position"])
    feed(node, bag, 50, np.random.default_rng(1))
    node._flush()
    feed(node, bag, 50, np.random.default_rng(2))
    node.finish_alignment()
    entry = node.build_report()[0].signals["piston_position"]
    single = offline.signals["piston_position"]
    assert entry["jumps"] == 1
    assert entry["count"] == 2 * single["count"] and entry["skipped"] == 2 * single["skipped"]
    assert entry["rig_samples"] == 2 * single["rig_samples"]
    twice = offline.statistics["piston_position"].copy().merge(offline.statistics["piston_position"])
    for key in ("rmse", "mae", "max_abs", "mean", "std"):
        assert entry[key] == pytest.approx(getattr(twice, key), rel=1e-9)


def test_sample_window_keeps_the_latest_span():
    from shell_manipulator_sim.live.comparison import SampleWindow

    window = SampleWindow(span=2.0)
    t = np.arange(20000) * 1e-3
    rng = np.random.default_rng(0)
    i = 0
    while i < t.size:
        n = int(rng.integers(1, 700))
        window.append(t[i:i + n], 2 * t[i:i + n], 3 * t[i:i + n])
        i += n
        kept, sim, rig = window.latest()
        assert kept[-1] == t[min(i, t.size) - 1] and kept[0] >= kept[-1] - 2.0 - 1e-12
        np.testing.assert_array_equal(sim, 2 * kept)
        np.testing.assert_array_equal(rig, 3 * kept)
    recent = window.latest(0.5)[0]
    assert recent[0] >= t[-1] - 0.5 - 1e-12 and recent.size == 501


# ----------------------------------------------------------------------------------------- bad input
def test_bad_input(ros):
    from std_msgs.msg import String

    piston = CATALOG.topic("rig", "piston")
    signals = start_node("comparison", {"signals": ["nope"]}, ros.domain_id)
    tolerance = start_node("comparison", {"tolerance": "soon"}, ros.domain_id)
    wrong = start_node("comparison", {"signals": ["piston_position"]}, ros.domain_id)
    node = ros.node("wrong_type_source")
    pub = node.create_publisher(String, piston.name, 10)
    try:
        for proc in (signals, tolerance, wrong):
            assert wait_exit(proc, 20.0) == 2, proc.output
    finally:
        for proc in (signals, tolerance, wrong):
            proc.close()
        node.destroy_publisher(pub)
    for proc, text in ((signals, "parameter signals: nope cannot be compared"),
                       (tolerance, "parameter tolerance='soon': give seconds, 'auto' or 'none'"),
                       (wrong, f"topic {piston.name} is published with type std_msgs/msg/String")):
        errors = error_lines(proc.output)
        assert len(errors) == 1 and text in errors[0], proc.output
        assert "Traceback" not in proc.output


def test_raw_decoder_matches_the_message_fields():
    """Stamps and values read from the CDR bytes equal those of the deserialised message, for the fast
    layout, another layout of the same type (longer name list, so other offsets) and big-endian CDR."""
    from rclpy.serialization import deserialize_message

    from shell_manipulator_sim.io.bags import default_message, typestore
    from shell_manipulator_sim.live.cdr import RawEncoder
    from shell_manipulator_sim.nodes._common import message_class, raw_decoder

    ts = typestore()
    topic = CATALOG.topic("rig", "hub_joint")
    decoder = raw_decoder(topic.msg_type, list(topic.signals.values()), message_class(topic.msg_type))
    cases = []
    for names, position, velocity, little in ((["luffing_hub"], [0.25], [], True),
                                              (["luffing_hub"], [0.5], [-1.5], True),
                                              (["a_much_longer_joint_name", "b"], [0.75, 9.0], [2.5, 8.0], True),
                                              (["luffing_hub"], [1.25], [3.5], False)):
        msg = default_message(topic.msg_type)
        msg.header.stamp.sec, msg.header.stamp.nanosec = 7, 123456789
        msg.name, msg.position, msg.velocity = names, np.array(position), np.array(velocity)
        raw = bytes(ts.serialize_cdr(msg, topic.msg_type, little_endian=little))
        cases.append((raw, position[0], velocity[0] if velocity else math.nan))
    for raw, position, velocity in cases * 2:          # twice: layouts come from the cache the second time
        t, (angle, rate) = decoder.decode(raw)
        assert t == 7 + 123456789 * 1e-9
        assert angle == position and (rate == velocity or (math.isnan(rate) and math.isnan(velocity)))
    out = CATALOG.topic("comparison", "hub_angle_error")
    encoder = RawEncoder(out.msg_type, out.frame_id, [s.path for s in out.signals.values()])
    msg = deserialize_message(encoder.encode(12_000_000_001, -1.0, 2.0, 3.0), message_class(out.msg_type))
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (12, 1)
    assert (msg.vector.x, msg.vector.y, msg.vector.z) == (-1.0, 2.0, 3.0) and msg.header.frame_id == out.frame_id


def test_batch_encoder_gives_the_multiarray_rclpy_and_rosbags_read():
    """Rows of a batch message, as rclpy and rosbags deserialise them, for 0, 1 and an odd number of rows (the
    float64 data must be 8-aligned whatever the label lengths)."""
    from shell_manipulator_sim.io.bags import typestore
    from shell_manipulator_sim.live.cdr import SampleBatchEncoder

    rng = np.random.default_rng(3)
    for columns in (("stamp_s", "error", "sim", "rig"), ("t", "value")):
        encoder = SampleBatchEncoder(columns)
        for rows in (0, 1, 7):
            table = rng.standard_normal((rows, len(columns)))
            raw = encoder.encode(*table.T)
            if columns[0] == "stamp_s":
                np.testing.assert_array_equal(batch_rows(raw), table)
            msg = typestore().deserialize_cdr(raw, "std_msgs/msg/Float64MultiArray")
            assert [(d.label, d.size, d.stride) for d in msg.layout.dim] == [
                ("sample", rows, rows * len(columns)), (",".join(columns), len(columns), len(columns))]
            np.testing.assert_array_equal(np.asarray(msg.data).reshape(rows, len(columns)), table)


def _scheduling_policies(pid: int) -> list[int]:
    """The scheduling policy (0 ordinary, 1 SCHED_FIFO) of each thread of a process, from /proc."""
    policies = []
    for tid in os.listdir(f"/proc/{pid}/task"):
        with open(f"/proc/{pid}/task/{tid}/stat") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()
        policies.append(int(fields[38]))      # field 41 of stat(5), counted from the state field (3)
    return policies


def test_realtime_priority_puts_every_thread_under_sched_fifo(ros):
    """realtime_priority: every thread of the node (Python and middleware) under SCHED_FIFO where the process may
    (root or CAP_SYS_NICE), else one warning and ordinary scheduling; 0 leaves all threads ordinary."""
    plain = start_node("comparison", {}, ros.domain_id)
    fifo = start_node("comparison", {"realtime_priority": 5}, ros.domain_id)
    try:
        for proc in (plain, fifo):
            assert wait_for_log(proc, "comparing", 30.0), proc.output
        assert set(_scheduling_policies(plain.pid)) == {0}
        policies = _scheduling_policies(fifo.pid)
        if os.geteuid() == 0:
            assert len(policies) > 3 and set(policies) == {1}, policies
            assert "realtime_priority" not in fifo.output, fifo.output
        else:
            assert set(policies) == {0} and "realtime_priority=5: not permitted" in fifo.output, fifo.output
    finally:
        plain.close()
        fifo.close()
