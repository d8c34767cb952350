"""simulator node: valve-driven run -> recorder (counts, rates, stamps, the offline `simulate` values; a late
joiner), pressure-driven by the bag_player playing a rig session (hub angle against the rig and the offline
pressure-driven simulation), never ahead of its input, sim time (/clock published, /clock followed),
start/reset services, bad input."""
from __future__ import annotations

import re
import struct
from pathlib import Path

import numpy as np
import pytest

from shell_manipulator_sim.io.bags import read_signals
from shell_manipulator_sim.topics import load_topics

from node_testing import (RawSink, assert_one_error_line_each, bag_messages, error_lines, spin_until_exit,
                          spin_until_quiet, start_node, wait_exit, wait_for_log)

CATALOG = load_topics()
ROOT = Path(__file__).resolve().parent.parent
LUFFING = ROOT / "bags" / "luffing_load_clean"
HUB = CATALOG.topic("sim", "hub_joint")
PISTON = CATALOG.topic("sim", "piston")
STATUS = CATALOG.topic("sim", "status")
CLOCK = CATALOG.clock()
RIG_PA, RIG_PB = CATALOG.topic("rig", "pressure_rodless"), CATALOG.topic("rig", "pressure_rod")
SIM_SIGNAL_TOPICS = [t for t in CATALOG.topics("sim") if t.signals]
DEEP = 10000
HUB_ANGLE_RIG_BOUND_DEG = 0.05     # pressure-driven replay vs the rig's encoder (offline: 0.0073 deg measured)
PACE_SLACK_S = 0.005               # system vs monotonic clock over a 2 s run (NTP slews by < 0.5 ms/s)
REPLAY_BOUND_RAD = 1e-5            # node vs offline pressure-driven simulation (chunking only: 5e-7 measured)


def decode(sink: RawSink, spec):
    from rclpy.serialization import deserialize_message

    from shell_manipulator_sim.nodes._common import message_class

    cls = message_class(spec.msg_type)
    return [deserialize_message(raw, cls) for raw in sink.data]


def hub_series(sink: RawSink) -> tuple[np.ndarray, np.ndarray]:
    msgs = decode(sink, HUB)
    t = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in msgs])
    return t, np.array([m.position[0] for m in msgs])


def status_tables(messages) -> list[dict[str, str]]:
    return [{kv.key: kv.value for kv in m.status[0].values} for m in messages]


def offline_pressure_run(pressures_bag: Path, until: float | None = None):
    from shell_manipulator_sim.model.simulation import PressureInput, simulate
    from shell_manipulator_sim.params import load_params, replace_params

    rig = read_signals(pressures_bag, "rig", ["pressure_rodless", "pressure_rod"], required=True)
    if until is not None:
        for key, s in rig.items():
            keep = s.t <= until + 1e-12
            rig[key] = type(s)(s.t[keep], s.values[keep], s.unit, s.topic)
    inputs = PressureInput.from_series(rig["pressure_rodless"], rig["pressure_rod"])
    params = replace_params(load_params(), {"motion.drive_mode": "pressure"})
    return simulate(params, duration=float(inputs.t[-1]), pressure_input=inputs)


# ------------------------------------------------------------------------------------------ valve
def test_valve_run_recorded_matches_offline_simulate(ros, tmp_path):
    """Every sim signal topic at its msg_configs rate (header stamps strictly increasing on its grid, received
    no faster than real time), values those of an offline `simulate`; a late joiner gets a contiguous tail."""
    from shell_manipulator_sim.model.simulation import simulate
    from shell_manipulator_sim.params import load_params

    duration = 2.0        # long enough for the late joiner to be discovered on a loaded machine
    bag = tmp_path / "sim_run"
    recorder = start_node("recorder", {"bag_path": bag, "topics": ["sim"]}, ros.domain_id)
    observer = ros.node("observer")
    early = RawSink(observer, PISTON)
    late = None
    sim = None
    try:
        assert wait_for_log(recorder, "recording", 30.0), recorder.output
        sim = start_node("simulator", {"duration": duration, "exit_when_done": True, "wait_for_subscribers": 1},
                         ros.domain_id)
        assert ros.spin_until(lambda: len(early) >= 300, 60.0), sim.output
        late = RawSink(observer, HUB)
        assert spin_until_exit(ros, sim, 30.0) == 0, sim.output
        recorder.stop()
        assert recorder.returncode == 0, recorder.output
    finally:
        if sim is not None:
            sim.close()
        recorder.close()
    n = int(round(duration * 1000)) + 1
    assert spin_until_quiet(ros, early) and spin_until_quiet(ros, late)      # take what is still queued here
    # never faster than real time (slower only when the machine cannot keep up; the node logs what it achieved)
    achieved = float(re.search(r"run 1 done: .* \(real-time factor ([0-9.]+)", sim.output).group(1))
    assert 0.0 < achieved <= 1.02, sim.output
    # the system time at which the run started (its log line), before the pace's origin
    started = float(re.search(r"\[INFO\] \[([0-9.]+)\] \[simulator\]: run 1 started", sim.output).group(1))
    params = load_params()
    offline = simulate(params, duration=duration)
    signals = read_signals(bag, "sim")
    for spec in SIM_SIGNAL_TOPICS:
        messages = bag_messages(bag, spec.name)
        expected = int(round(duration * spec.rate_hz)) + 1
        assert len(messages) == expected, (spec.name, len(messages), sim.output)
        stamps = np.array([struct.unpack_from("<iI", raw, 4) for _, raw in messages])
        stamps_ns = stamps[:, 0].astype(np.int64) * 1_000_000_000 + stamps[:, 1]
        np.testing.assert_array_equal(np.diff(stamps_ns), round(1e9 / spec.rate_hz))   # monotonic, on the grid
        assert stamps_ns[0] == 0 and stamps_ns[-1] == round(duration * 1e9)
        # paced at rate 1: the node's own real-time factor (asserted above, <= 1.02) is the measure of its pace;
        # here that the recording was received paced, not at once: no sample arrived before the wall time of
        # its stamp after the run started (receive times, the recorder's log times, may come later and in
        # bursts: a late match, a stalled reader catching up; never earlier). An unpaced node sends the whole
        # run within a fraction of a second of its start. The slack covers system vs monotonic clock.
        logs = np.array([log for log, _ in messages]) * 1e-9
        after_due = logs - stamps_ns * 1e-9 - started
        assert after_due.min() >= -PACE_SLACK_S, (spec.name, after_due.min(), achieved)
    assert offline.t.size == n
    for key, series in signals.items():
        np.testing.assert_allclose(series.t, offline.t, rtol=0, atol=1e-9)
        # the node advances softly in the chunks real time gives it, then exactly to the end: the steps of
        # one offline advance, so the same numbers (a chunked run whose steps were clipped at the chunk ends
        # differed by up to 3 % of the range in the radial contact forces)
        np.testing.assert_array_equal(series.values, offline.signals[key], err_msg=key)
    # late joiner: a contiguous tail up to the last message, nothing out of order
    recorded = [raw for _, raw in bag_messages(bag, HUB.name)]
    assert 0 < len(late) < n - 250
    assert late.data == recorded[-len(late):]
    assert early.data == [raw for _, raw in bag_messages(bag, PISTON.name)]
    assert not error_lines(sim.output) and "run 1 done" in sim.output


# --------------------------------------------------------------------------------------- pressure
def test_pressure_driven_by_played_rig_session(ros, tmp_path):
    """bag_player plays a rig luffing session with /clock; the simulator (use_sim_time) is driven by its
    chamber pressures: the hub angle follows the rig's encoder and equals the offline replay of
    `compare --simulate` (model.replay: the same time origin and the same integration steps) exactly."""
    from diagnostic_msgs.msg import DiagnosticArray

    from shell_manipulator_sim.measure.replay import replay_pressures
    from shell_manipulator_sim.params import load_params, replace_params

    observer = ros.node("observer")
    hub = RawSink(observer, HUB)
    statuses = []
    observer.create_subscription(DiagnosticArray, STATUS.name, statuses.append, 100)
    rig = read_signals(LUFFING, "rig", ["pressure_rodless", "pressure_rod"])
    p_a, p_b = rig["pressure_rodless"], rig["pressure_rod"]
    span = float(p_a.t[-1]) - float(p_a.t[0])      # the node's arithmetic: the last stamp minus the origin
    sim = start_node("simulator", {"drive_mode": "pressure", "use_sim_time": True, "exit_when_done": True,
                                   "duration": span, "input_timeout": 5.0, "wait_for_subscribers": 1,
                                   "ack_timeout": 30.0, "wait_for_topics": [HUB.name]}, ros.domain_id)
    player = None
    try:
        assert ros.spin_until(lambda: hub.sub.get_publisher_count() >= 1, 60.0), sim.output
        player = start_node("bag_player", {"bag_path": LUFFING, "clock": True, "wait_for_subscribers": 1,
                                           "wait_for_topics": [RIG_PA.name, RIG_PB.name], "ack_timeout": 5.0},
                            ros.domain_id)
        assert spin_until_exit(ros, player, 60.0) == 0, player.output
        assert spin_until_exit(ros, sim, 30.0) == 0, sim.output
        assert ros.spin_until(lambda: bool(statuses) and "done" in statuses[-1].status[0].message, 5.0)
    finally:
        if player is not None:
            player.close()
        sim.close()
    replay = replay_pressures(replace_params(load_params(), {"motion.drive_mode": "pressure"}), p_a, p_b)
    offline = replay.result
    # the samples are in this process's reader (acknowledged) but a loaded machine may not have handed them all
    # to the callback yet when the status says done: take the rest before comparing
    ros.spin_until(lambda: len(hub) >= offline.t.size, 30.0)
    t, angle = hub_series(hub)
    np.testing.assert_array_equal(np.round(t * 1e9).astype(np.int64), np.round(replay.rig_time * 1e9).astype(np.int64))
    np.testing.assert_array_equal(angle, offline.signals["hub_angle"])     # the offline steps: the same numbers
    rig = read_signals(LUFFING, "rig", ["hub_angle"])["hub_angle"]
    inside = (t >= rig.t[0]) & (t <= rig.t[-1])
    rig_error = np.degrees(np.abs(angle[inside] - np.interp(t[inside], rig.t, rig.values)))
    assert rig_error.max() <= HUB_ANGLE_RIG_BOUND_DEG, rig_error.max()
    assert np.ptp(angle) > np.radians(50)                 # the 55 deg swing itself, not a model at rest
    table = status_tables(statuses)[-1]
    assert table["drive_mode"] == "pressure" and int(table["input_samples"]) == 2 * 4001
    assert float(table["sim_time_s"]) == pytest.approx(offline.t[-1], abs=1e-9)
    assert float(table["time_origin_s"]) == p_a.t[0]
    assert "reached its duration" in sim.output and not error_lines(sim.output)


EXTENDED_EXTENSIONS = """extensions:
  joint_viscous_damping: {enabled: true, parameters: {coefficient: 20.0}}
  measurement_offset: {enabled: true, signal: pressure_rodless, parameters: {offset: 2.0e+4}}
  sensor_delay: {enabled: true, signal: pressure_rod, parameters: {delay: 0.002}}
"""
ROD_DELAY, RODLESS_OFFSET = 0.002, 2.0e4


def extended_replay(params, t_a, p_a, t_b, p_b):
    """Offline replay of measured pressures through a file's sensor extensions: the physical pressure behind a
    reading is p(t - delay) = (reading(t) - offset) / scale (refine.measurement.to_true)."""
    from shell_manipulator_sim.model.simulation import PressureInput, simulate

    inputs = PressureInput(t_a, p_a - RODLESS_OFFSET, np.interp(t_a, t_b - ROD_DELAY, p_b))
    return simulate(params, duration=float(t_a[-1]), pressure_input=inputs)


def test_never_ahead_of_its_input_with_an_extended_parameter_file(ros, tmp_path):
    """Pressures published by the test in steps: the model stops at the last paired sample (a rodless sample
    waits for the rod sample at or after it) and ends with its input; a refine-style extended parameter file
    (a physics extension, sensor-side extensions on both pressures) gives the offline replay of that input."""
    from sensor_msgs.msg import FluidPressure

    from shell_manipulator_sim.params import load_params, replace_params

    extended = tmp_path / "extended.yaml"
    text = (ROOT / "config" / "rig.yaml").read_text()
    assert text.count("extensions: {}") == 1
    extended.write_text(text.replace("extensions: {}", EXTENDED_EXTENSIONS))
    observer = ros.node("feeder")
    hub = RawSink(observer, HUB)
    pubs = {spec.name: observer.create_publisher(FluidPressure, spec.name, spec.qos.to_rclpy())
            for spec in (RIG_PA, RIG_PB)}
    recorded = {spec.name: bag_messages(LUFFING, spec.name) for spec in (RIG_PA, RIG_PB)}
    stamps = {name: np.array([struct.unpack_from("<iI", raw, 4) for _, raw in msgs]) for name, msgs in recorded.items()}
    stamp_s = {name: s[:, 0] + s[:, 1] * 1e-9 for name, s in stamps.items()}
    t_a, t_b = stamp_s[RIG_PA.name], stamp_s[RIG_PB.name]
    sent = {name: 0 for name in pubs}

    def send(name, until):
        msgs = recorded[name]
        while sent[name] < len(msgs) and stamp_s[name][sent[name]] <= until + 1e-12:
            pubs[name].publish(msgs[sent[name]][1])
            sent[name] += 1

    def last_stamp():
        return hub.stamps_ns()[-1] * 1e-9 if len(hub) else -1.0

    def model_end(a_until, b_until):
        """The last output sample once pairs up to these stamps exist (rod stamps shifted by the delay)."""
        end = t_a[(t_a <= a_until + 1e-12) & (t_a <= t_b[t_b <= b_until + 1e-12][-1] - ROD_DELAY + 1e-12)][-1]
        return np.floor(end * 1000 + 1e-6) / 1000

    sim = start_node("simulator", {"drive_mode": "pressure", "params_file": extended, "exit_when_done": True,
                                   "input_timeout": 2.5, "wait_for_subscribers": 1, "wait_for_topics": [HUB.name],
                                   "time_origin": 0.0}, ros.domain_id)
    try:
        assert ros.spin_until(lambda: all(p.get_subscription_count() >= 1 for p in pubs.values())
                              and hub.sub.get_publisher_count() >= 1, 60.0), sim.output
        send(RIG_PA.name, 0.3)
        send(RIG_PB.name, 0.3)
        first = model_end(0.3, 0.3)                              # 0.298 s: the rod reading is 2 ms late
        # up to the input, not beyond: the model stops short of the last input sample by less than a step
        # (it advances softly, taking the offline steps), so the output sample at that stamp may come later
        assert ros.spin_until(lambda: last_stamp() >= first - 1e-3 - 1e-9, 20.0), (last_stamp(), sim.output)
        ros.spin_for(0.3)
        reached = last_stamp()
        assert first - 1e-3 - 1e-9 <= reached <= first + 1e-9, (reached, first)
        send(RIG_PA.name, 0.45)                                  # rodless ahead, the rod pressure not yet there
        ros.spin_for(0.3)
        assert last_stamp() == reached
        send(RIG_PB.name, 0.45)
        second = model_end(0.45, 0.45)
        assert ros.spin_until(lambda: last_stamp() >= second - 1e-9, 20.0), last_stamp()
        assert spin_until_exit(ros, sim, 20.0) == 0, sim.output   # input_timeout: the rest, rod pressure held
    finally:
        sim.close()
    assert last_stamp() == pytest.approx(0.45, abs=1e-9)         # the end of the rodless input, no further
    params = replace_params(load_params(extended), {"motion.drive_mode": "pressure"})
    rig = read_signals(LUFFING, "rig", ["pressure_rodless", "pressure_rod"])
    a, b = rig["pressure_rodless"], rig["pressure_rod"]
    ka, kb = a.t <= 0.45 + 1e-12, b.t <= 0.45 + 1e-12
    offline = extended_replay(params, a.t[ka], a.values[ka], b.t[kb], b.values[kb])
    t, angle = hub_series(hub)
    np.testing.assert_allclose(t, offline.t, rtol=0, atol=1e-9)
    assert np.abs(angle - offline.signals["hub_angle"]).max() <= REPLAY_BOUND_RAD
    # neither extension is a no-op here: the base model, or the uncorrected readings, give another angle
    from shell_manipulator_sim.model.simulation import PressureInput, simulate

    base = offline_pressure_run(LUFFING, until=0.45)
    uncorrected = simulate(params, duration=float(a.t[ka][-1]), pressure_input=PressureInput(
        a.t[ka], a.values[ka], np.interp(a.t[ka], b.t[kb], b.values[kb])))
    for other in (base, uncorrected):
        assert np.abs(angle - other.signals["hub_angle"]).max() > 10 * REPLAY_BOUND_RAD
    assert "ended with its input" in sim.output and not error_lines(sim.output)


# --------------------------------------------------------------------------------------- sim time
def test_sim_time_published_and_followed(ros):
    """rate 0: as fast as possible with /clock every 1 ms of simulated time; use_sim_time + rate 2: the model
    follows an external /clock at twice its pace and stops when it stops."""
    from rosgraph_msgs.msg import Clock

    observer = ros.node("observer")
    clocks = []
    observer.create_subscription(Clock, CLOCK.name, clocks.append, DEEP)
    fast_hub = RawSink(observer, HUB)
    fast = start_node("simulator", {"rate": 0.0, "duration": 0.5, "exit_when_done": True,
                                    "wait_for_subscribers": 1, "wait_for_topics": [HUB.name]}, ros.domain_id)
    try:
        assert spin_until_exit(ros, fast, 60.0) == 0, fast.output
        assert ros.spin_until(lambda: len(fast_hub) >= 501 and clocks and clocks[-1].clock.nanosec == 500_000_000,
                              10.0), (len(clocks), len(fast_hub))
    finally:
        fast.close()
    ticks = np.array([m.clock.sec * 1_000_000_000 + m.clock.nanosec for m in clocks])
    # every 1 ms of simulated time, 0 .. 0.5 s; the clock QoS keeps the last 100, so a subscriber that falls
    # behind a burst may miss intermediate ticks (a sim-time follower needs only the latest)
    assert np.all(ticks % 1_000_000 == 0) and np.all(np.diff(ticks) > 0) and ticks[-1] == 500_000_000
    assert len(ticks) >= 100
    assert fast_hub.stamps_ns() == list(range(0, 500_000_001, 1_000_000))
    assert "publishing /clock" in fast.output and "as fast as possible" in fast.output

    # the test is the clock now
    node = ros.node("clock_source")
    clock_pub = node.create_publisher(Clock, CLOCK.name, CLOCK.qos.to_rclpy())
    hub = RawSink(node, HUB)
    follower = start_node("simulator", {"rate": 2.0, "duration": 0.6, "use_sim_time": True,
                                        "exit_when_done": True, "wait_for_subscribers": 1,
                                        "wait_for_topics": [HUB.name]}, ros.domain_id)
    now = [10_000_000_000]

    def tick_until(ns):
        while now[0] < ns:
            now[0] += 1_000_000
            msg = Clock()
            msg.clock.sec, msg.clock.nanosec = divmod(now[0], 1_000_000_000)
            clock_pub.publish(msg)

    def last():
        return hub.stamps_ns()[-1] if len(hub) else -1

    try:
        assert ros.spin_until(lambda: hub.sub.get_publisher_count() >= 1
                               and clock_pub.get_subscription_count() >= 1, 60.0), follower.output
        ros.spin_for(0.2)
        assert len(hub) == 0                                  # no /clock yet: the run waits for it
        tick_until(now[0] + 1_000_000)                        # the first tick starts the run
        assert ros.spin_until(lambda: len(hub) >= 1, 10.0), follower.output
        tick_until(now[0] + 150_000_000)                      # 0.15 s of clock = 0.3 s of model time
        # the model stops short of the clock's time by less than a step (it advances softly: the offline
        # steps), so the output sample at exactly 0.3 s may come with the next tick
        assert ros.spin_until(lambda: last() >= 299_000_000, 20.0), (last(), follower.output)
        ros.spin_for(0.4)                                    # the clock stands still: so does the model
        assert last() <= 302_000_000, last()
        tick_until(now[0] + 200_000_000)
        assert spin_until_exit(ros, follower, 30.0) == 0, follower.output
        assert ros.spin_until(lambda: last() == 600_000_000, 5.0), last()
    finally:
        follower.close()
    assert hub.stamps_ns() == list(range(0, 600_000_001, 1_000_000))
    assert not error_lines(follower.output)


# --------------------------------------------------------------------------------------- services
def test_start_and_reset_services(ros):
    from std_srvs.srv import Trigger

    observer = ros.node("operator")
    hub = RawSink(observer, HUB)
    start = observer.create_client(Trigger, "/simulator/start")
    reset = observer.create_client(Trigger, "/simulator/reset")
    sim = start_node("simulator", {"autostart": False}, ros.domain_id)

    def call(client):
        future = client.call_async(Trigger.Request())
        assert ros.spin_until(future.done, 10.0)
        return future.result()

    try:
        assert start.wait_for_service(timeout_sec=60.0) and reset.wait_for_service(timeout_sec=10.0), sim.output
        assert ros.spin_until(lambda: hub.sub.get_publisher_count() >= 1, 10.0)
        ros.spin_for(0.3)
        assert len(hub) == 0                                      # autostart false: idle
        first = call(start)
        assert first.success and "run 1 started" in first.message
        assert ros.spin_until(lambda: len(hub) >= 300, 20.0), sim.output
        again = call(start)
        assert not again.success and "already" in again.message
        result = call(reset)
        assert result.success and "idle" in result.message
        # reset: nothing more published (once the samples sent before the reset have all been taken here; a
        # node still publishing at 1 kHz never goes quiet)
        assert spin_until_quiet(ros, hub, quiet=0.5, timeout=20.0)
        stopped = len(hub)
        ros.spin_for(0.5)
        assert len(hub) == stopped
        second = call(start)
        assert second.success and "run 2 started" in second.message
        assert ros.spin_until(lambda: len(hub) >= stopped + 200, 20.0)
        sim.stop()
        assert sim.returncode == 0, sim.output
    finally:
        sim.close()
    t, angle = hub_series(hub)
    runs = np.split(np.arange(t.size), np.nonzero(np.diff(t) < 0)[0] + 1)
    assert len(runs) == 2 and t[runs[1][0]] == 0.0                # the second run starts again at t = 0
    assert np.all(np.diff(t[runs[0]]) > 0) and np.all(np.diff(t[runs[1]]) > 0)
    m = min(len(runs[0]), len(runs[1]))
    np.testing.assert_allclose(angle[runs[1][:m]], angle[runs[0][:m]], rtol=0, atol=1e-7)   # same run again
    assert not error_lines(sim.output)


# -------------------------------------------------------------------------------------- bad input
def test_bad_input(ros, tmp_path):
    from std_msgs.msg import String

    truncated = tmp_path / "truncated_rig.yaml"
    text = (ROOT / "config" / "rig.yaml").read_text()
    truncated.write_text(text[: text.index("solver:")])
    cases = {
        "missing file": ({"params_file": str(tmp_path / "nope.yaml")}, "nope.yaml"),
        "truncated file": ({"params_file": str(truncated)}, "solver"),
        "override key": ({"overrides": ["joints.nope=1"]}, "joints.nope"),
        "override form": ({"overrides": ["joints.radial_clearance"]}, "is not dotted.key=value"),
        "drive mode": ({"drive_mode": "turbo"}, "parameter drive_mode='turbo'"),
        "clock": ({"publish_clock": True, "use_sim_time": True}, "parameter publish_clock"),
        "wrong type": ({"drive_mode": "pressure"}, f"topic {RIG_PB.name} is published with type std_msgs/msg/String"),
        # not bad input but a diverging model: one error line naming time and contact, exit code 1
        "diverged": ({"overrides": ["solver.penetration_limit=1.0e-9"], "rate": 0.0, "exit_when_done": True},
                     "run 1 failed: t = "),
    }
    node = ros.node("wrong_type_source")
    pub = node.create_publisher(String, RIG_PB.name, 10)
    procs = {name: start_node("simulator", params, ros.domain_id) for name, (params, _) in cases.items()}
    try:
        for name, proc in procs.items():
            code = wait_exit(proc, 60.0)
            assert code == (1 if name == "diverged" else 2), (name, proc.output)
    finally:
        for proc in procs.values():
            proc.close()
        node.destroy_publisher(pub)
    assert_one_error_line_each(procs, {name: text for name, (_, text) in cases.items()})


def test_sensor_extensions_shape_the_published_outputs():
    """An extended file's sensor-side extensions make the published sim signals read like the rig's sensors:
    gain and offset per signal, a sensor delay shifting the stamps of that sensor's message."""
    import logging

    from shell_manipulator_sim.model.simulation import SIGNAL_COLUMNS
    from shell_manipulator_sim.live.outputs import apply_output_corrections, output_corrections, output_topics
    from shell_manipulator_sim.params import load_params
    from shell_manipulator_sim.topics import load_topics

    params = load_params(overrides=[
        "extensions.sensor_scale={enabled: true, signal: hub_angle, parameters: {scale: 1.02}}",
        "extensions.sensor_delay={enabled: true, signal: piston_position, parameters: {delay: 0.004}}",
        "extensions.measurement_offset={enabled: true, signal: pressure_rod, parameters: {offset: 3.0e+4}}"])
    _, outputs = output_topics(load_topics(), list(SIGNAL_COLUMNS))
    apply_output_corrections(outputs, output_corrections(params), logging.getLogger("test"))
    by_key = {out.spec.key: out for out in outputs}
    hub, piston, rod = by_key["hub_joint"], by_key["piston"], by_key["pressure_rod"]
    assert hub.scales[hub.keys.index("hub_angle")] == 1.02 and hub.scales[hub.keys.index("hub_rate")] == 1.0
    assert piston.delay_ns == 4_000_000 and hub.delay_ns == 0
    assert rod.offsets == [3.0e4] and by_key["pressure_rodless"].offsets == [0.0]
    neutral_outputs = output_topics(load_topics(), list(SIGNAL_COLUMNS))[1]
    apply_output_corrections(neutral_outputs, output_corrections(load_params()), logging.getLogger("test"))
    assert all(out.delay_ns == 0 and set(out.scales) <= {1.0} and not any(out.offsets) for out in neutral_outputs)
