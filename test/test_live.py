"""The nodes' ROS-free logic (shell_manipulator_sim/live/) against numbers, without rclpy: pressure pairing,
pacing and /clock ticks, the time origin, the pressure feed, status stamps and texts, parameter values,
message bytes, sim outputs and the live comparison."""
from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from shell_manipulator_sim.io.bags import typestore
from shell_manipulator_sim.live import cdr, config, diagnostics, outputs, pacing, pairing, pressure_feed, run_status
from shell_manipulator_sim.live.comparison import LiveComparison, make_channel, pressure_inputs
from shell_manipulator_sim.topics import load_topics

CATALOG = load_topics()


def test_live_imports_neither_rclpy_nor_the_nodes():
    code = ("import sys, pkgutil, importlib, shell_manipulator_sim.live as live\n"
            "for m in pkgutil.iter_modules(live.__path__): importlib.import_module(f'{live.__name__}.{m.name}')\n"
            "print(sorted(k for k in sys.modules if k.split('.')[0] == 'rclpy' or k.startswith('shell_manipulator_sim.nodes')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


# ------------------------------------------------------------------------------------------ pairing
def test_pairing_releases_rodless_stamps_once_the_rod_pressure_brackets_them():
    p = pairing.PressurePairing()
    for t, v in ((0.000, 10.0), (0.001, 11.0), (0.002, 12.0)):
        assert p.add("a", t, v)
    assert p.take()[0].size == 0                    # no rod sample yet: nothing can be paired
    p.add("b", 0.0005, 100.0)
    p.add("b", 0.0015, 200.0)
    t, p_a, p_b = p.take()
    np.testing.assert_array_equal(t, [0.000, 0.001])
    np.testing.assert_array_equal(p_a, [10.0, 11.0])
    np.testing.assert_allclose(p_b, [100.0, 150.0])     # held before the first rod sample, then interpolated
    assert p.pending == 1
    assert p.take()[0].size == 0                    # 0.002 s waits for a rod sample at or after it
    t, p_a, p_b = p.take(final=True)                # end of input: the last rod pressure held
    np.testing.assert_array_equal(t, [0.002])
    np.testing.assert_array_equal(p_b, [200.0])
    assert not p.add("a", 0.0015, 1.0)             # going back
    assert p.add("a", 0.002, 1.0) and p.duplicates == 1 and p.pending == 0


def test_monotone_length_stops_where_stamps_go_back():
    stamps = [1.0, 2.0, 2.0, 3.0, 1.0, 4.0]
    assert pairing.monotone_length(stamps, 0.0, strict=True) == 2
    assert pairing.monotone_length(stamps, 0.0, strict=False) == 4
    assert pairing.monotone_length(stamps, 1.0, strict=True) == 0
    assert pairing.monotone_length([], 5.0, strict=False) == 0


# ------------------------------------------------------------------------------------------- pacing
def test_pacer_targets_for_given_clock_readings():
    pacer = pacing.Pacer()
    pacer.start(10_000_000_000)
    # a clock read every 0.25 s at rate 2: the model is due 0.5 s further each time
    due = [pacer.target(10_000_000_000 + k * 250_000_000, 0.0, 2.0) for k in range(5)]
    assert due == pytest.approx([0.0, 0.5, 1.0, 1.5, 2.0], abs=1e-12)
    # rate changed to 0.5 at 11 s with the model at 2.0 s: from there on as if always paced at 0.5
    pacer.rebase(11_000_000_000, 2.0, 0.5)
    assert pacer.origin_ns == 7_000_000_000
    assert pacer.target(11_000_000_000, 2.0, 0.5) == pytest.approx(2.0)
    assert pacer.target(13_000_000_000, 2.0, 0.5) == pytest.approx(3.0)
    # a clock that went back (a restarted /clock at 1 s, model at 3.0 s): the pace goes on from the model's time
    assert pacer.target(1_000_000_000, 3.0, 0.5) == pytest.approx(3.0)
    assert pacer.origin_ns == 1_000_000_000 - 6_000_000_000
    assert pacer.target(2_000_000_000, 3.0, 0.5) == pytest.approx(3.5)


class FakeModel:
    """A model position that a soft advance moves to its target, or short of it by `short` (less than a step)."""

    def __init__(self, short: float = 0.0):
        self.t, self.short, self.calls = 0.0, short, []

    def advance(self, to: float) -> None:
        self.calls.append(to)
        self.t = max(self.t, to - self.short)


def test_chunk_targets_within_a_budget_of_a_given_clock():
    readings = iter(k * 0.003 for k in range(100))          # each clock reading 3 ms after the last
    clock = lambda: next(readings)                          # noqa: E731
    model = FakeModel()
    for to in pacing.chunk_targets(lambda: model.t, 1.0, 0.05, budget=0.02, clock=clock):
        model.advance(to)
    # a reading at the start, then one before each chunk: 3, 6, .., 18 ms are within the 20 ms, 21 ms is not
    assert model.calls == pytest.approx([0.05, 0.10, 0.15, 0.20, 0.25, 0.30])
    model = FakeModel()
    for to in pacing.chunk_targets(lambda: model.t, 0.12, 0.05, budget=math.inf):
        model.advance(to)
    assert model.calls == pytest.approx([0.05, 0.10, 0.12])  # the last chunk ends at the target
    model = FakeModel(short=1e-4)                            # soft: stops short of each chunk by 0.1 ms
    for to in pacing.chunk_targets(lambda: model.t, 0.0502, 0.05, budget=math.inf):
        model.advance(to)
    # 0.0499 after the first; the second reaches its end (to >= target): done, within a step of the target
    assert model.calls == pytest.approx([0.05, 0.0502]) and model.t == pytest.approx(0.0501)
    stuck = FakeModel()
    stuck.advance = lambda to: stuck.calls.append(to)        # a chunk that does not move the model: stop
    assert list(pacing.chunk_targets(lambda: stuck.t, 1.0, 0.05, budget=math.inf)) == [0.05]


def test_clock_ticks_are_released_once_the_model_reaches_them():
    ticks = pacing.ClockTicks(1_000_000)
    assert ticks.until(5_000_000) == []                                 # not started
    ticks.start(2_000_000_000)
    assert ticks.until(2_003_500_000) == [2_000_000_000, 2_001_000_000, 2_002_000_000, 2_003_000_000]
    assert ticks.until(2_003_900_000) == []
    assert ticks.until(2_004_000_000) == [2_004_000_000]


def test_real_time_factor_between_readings():
    rtf = pacing.RealTimeFactor(0.0, 0.0)
    rtf.reset(10.0, 0.0)
    assert rtf.read(12.0, 1.0, True) == 0.5
    assert rtf.read(12.0, 1.5, True) == 0.5       # no wall time passed: the last value holds
    assert rtf.read(13.0, 3.5, True) == 2.0
    assert math.isnan(rtf.read(14.0, 3.5, False))


# --------------------------------------------------------------------------------- time origin, feed
def test_time_origin_rule():
    assert pressure_feed.time_origin_for(1.0, 1.2, None, 0.1) == (1.2, False)      # first_sample
    assert pressure_feed.time_origin_for(1.0, 1.2, 1.15, 0.1) == (1.15, False)     # given, input close after it
    assert pressure_feed.time_origin_for(1.0, 1.2, 1.0, 0.1) == (1.2, True)        # given, input 0.2 s later
    assert pressure_feed.origin_note(1.2, None, 0.1, False)[0] == "info"
    assert pressure_feed.origin_note(1.15, 1.15, 0.1, False) is None
    level, text = pressure_feed.origin_note(1.2, 1.0, 0.1, True)
    assert level == "warning" and "0.200000 s after time_origin 1 s" in text


def test_pressure_feed_breaks_holds_and_releases():
    feed = pressure_feed.PressureFeed()
    assert not feed.started
    feed.accept("a", 1.000, 1.000, 5e6)
    assert feed.break_reason("a", 1.05, 0.1) is None
    assert feed.break_reason("a", 0.9, 0.1) == ("stamps went back (1.000000 -> 0.900000 s)", False)
    reason, gap = feed.break_reason("a", 1.2, 0.1)
    assert gap and reason.startswith("no samples from 1.000000 to 1.200000 s")
    assert feed.break_reason("b", 50.0, 0.1) is None                    # a channel's first sample
    feed.accept("b", 1.002, 1.002, 2e6)
    assert feed.started and feed.first == {"a": 1.0, "b": 1.002}
    feed.hold(np.array([-0.002, -0.001]), np.array([1.0, 2.0]), np.array([3.0, 4.0]))
    assert not feed.ready(final=False) and feed.ready(final=True)       # no sample at model time 0 yet
    feed.hold(np.array([0.0]), np.array([5.0]), np.array([6.0]))
    assert feed.ready(final=False)
    held = feed.release()
    np.testing.assert_array_equal(held.t, [-0.002, -0.001, 0.0])
    np.testing.assert_array_equal(held.p_B, [3.0, 4.0, 6.0])
    assert feed.pending is None and not feed.ready(final=True)
    feed.clear()
    assert not feed.started and feed.end == -math.inf and feed.pairing.pending == 0


def test_extend_input_keeps_a_window_from_just_before_the_model_time():
    from shell_manipulator_sim.model.simulation import PressureInput

    t = np.arange(4) * 1e-3
    inputs = PressureInput(t, t + 1.0, t + 2.0)
    grown = pressure_feed.extend_input(inputs, 0.0025, np.array([4e-3, 5e-3]), np.array([7.0, 8.0]),
                                       np.array([9.0, 9.5]), window=4)
    # 6 samples > window 4: from two before the bracket of 2.5 ms (the sample at 1 ms) on
    np.testing.assert_allclose(grown.t, [1e-3, 2e-3, 3e-3, 4e-3, 5e-3])
    np.testing.assert_allclose(grown.p_A, [1.001, 1.002, 1.003, 7.0, 8.0])
    small = pressure_feed.extend_input(PressureInput(t, t, t), 0.0025, np.array([4e-3]), np.array([0.0]),
                                       np.array([0.0]), window=8)
    assert len(small) == 5 and small.t[0] == 0.0


# -------------------------------------------------------------------------------------- status texts
def test_status_stamps_never_repeat():
    stamps = run_status.StatusStamps()
    assert stamps.next(100, periodic=True) == 100
    stamps.sent(100)
    assert stamps.next(100, periodic=True) is None           # nothing moved: no periodic status
    assert stamps.next(100, periodic=False) == 101            # a state change at the same time
    stamps.sent(101)
    assert stamps.next(90, periodic=False) == 102
    assert stamps.next(500, periodic=True) == 500
    stamps.reset()
    assert stamps.next(0, periodic=True) == 0
    sequence = diagnostics.StampSequence()
    assert [sequence.next(n) for n in (5, 5, 3, 9)] == [5, 6, 7, 9]


def test_status_summary_and_values():
    assert run_status.status_summary("waiting", "input", 1.23456, False) == ("WARN", "waiting for input, t = 1.235 s")
    assert run_status.status_summary("running", "", 2.0, True) == ("WARN", "running, t = 2.000 s, behind real time")
    assert run_status.status_summary("running", "", 2.0, False) == ("OK", "running, t = 2.000 s")
    assert run_status.status_summary("failed", "", 0.5, False)[0] == "ERROR"
    assert run_status.is_behind("running", True, 1.0, 0.85) and not run_status.is_behind("running", True, 1.0, 0.95)
    assert not run_status.is_behind("running", False, 1.0, 0.1) and not run_status.is_behind("done", True, 1.0, 0.1)
    assert not run_status.is_behind("running", True, 0.0, 0.1)          # as fast as possible: never behind
    values = run_status.model_values(None, {"left": 1, "right": 3})
    assert values["contact_left_name"] == "line contact" and values["steps"] == 0
    assert values["contact_right_name"] == "line + annular-plane contact" and math.isnan(values["solver_step_s"])
    assert [diagnostics.status_value(v) for v in (True, False, math.nan, 0.1, None, 7)] == [
        "true", "false", "nan", "0.1", "", "7"]


# ------------------------------------------------------------------------------------ parameter values
def test_parameter_values():
    assert config.coerce_value("rate", 10, 1.0) == 10.0 and isinstance(config.coerce_value("rate", 10, 1.0), float)
    assert config.coerce_value("n", 10.0, 1) == 10 and isinstance(config.coerce_value("n", 10.0, 1), int)
    assert config.coerce_value("l", [], ["x"]) == [] and config.coerce_value("l", [1, 2.0], [0.5]) == [1.0, 2.0]
    with pytest.raises(config.NodeConfigError, match=r"parameter n=10\.5: must be an integer"):
        config.coerce_value("n", 10.5, 1)
    with pytest.raises(config.NodeConfigError, match="give a list of numbers"):
        config.coerce_value("l", ["a"], [0.5])
    assert config.parse_time_origin("first_sample") is None and config.parse_time_origin(" 1.5 ") == 1.5
    with pytest.raises(config.NodeConfigError, match="give seconds or first_sample"):
        config.parse_time_origin("soon")
    assert config.parse_publish_clock("AUTO") is None and config.parse_publish_clock("false") is False
    assert config.parse_tolerance("none", "w") is None and config.parse_tolerance("auto", "w") == "auto"
    assert config.parse_tolerance(2, "w") == 2.0
    with pytest.raises(config.NodeConfigError, match="w: must be a finite number >= 0"):
        config.parse_tolerance(-1.0, "w")
    assert config.positive_value("x", "3") == 3.0
    with pytest.raises(config.NodeConfigError, match=r"parameter x='3': must be a number"):
        config.number_value("x", "3")
    with pytest.raises(config.NodeConfigError, match="must be a finite number > 0"):
        config.number_value("x", 0)
    with pytest.raises(config.NodeConfigError, match="must be true or false"):
        config.flag_value("f", 1)


# ---------------------------------------------------------------------------------------- message bytes
def test_raw_decoder_reads_stamps_and_values_from_either_byte_order():
    ts = typestore()
    topic = CATALOG.topic("rig", "hub_joint")
    decoder = cdr.RawDecoder(topic.msg_type, list(topic.signals.values()))      # rosbags for other layouts
    cases = []
    for names, position, velocity, little in ((["luffing_hub"], [0.25], [], True),
                                              (["a_much_longer_joint_name", "b"], [0.75, 9.0], [2.5, 8.0], True),
                                              (["luffing_hub"], [1.25], [3.5], False)):
        msg = _joint_state(topic.msg_type, names, position, velocity)
        raw = bytes(ts.serialize_cdr(msg, topic.msg_type, little_endian=little))
        cases.append((raw, position[0], velocity[0] if velocity else math.nan))
    for raw, position, velocity in cases * 2:
        t, (angle, rate) = decoder.decode(raw)
        assert t == 7 + 123456789 * 1e-9 and angle == position
        assert rate == velocity or (math.isnan(rate) and math.isnan(velocity))


def _joint_state(msg_type, names, position, velocity):
    from shell_manipulator_sim.io.bags import default_message

    msg = default_message(msg_type)
    msg.header.stamp.sec, msg.header.stamp.nanosec = 7, 123456789
    msg.name, msg.position, msg.velocity = names, np.array(position), np.array(velocity)
    return msg


def test_encoders_write_what_rosbags_reads():
    ts = typestore()
    out = CATALOG.topic("comparison", "hub_angle_error")
    encoder = cdr.RawEncoder(out.msg_type, out.frame_id, [s.path for s in out.signals.values()])
    msg = ts.deserialize_cdr(encoder.encode(12_000_000_001, -1.0, 2.0, 3.0), out.msg_type)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (12, 1) and msg.header.frame_id == out.frame_id
    assert (msg.vector.x, msg.vector.y, msg.vector.z) == (-1.0, 2.0, 3.0)
    clock = ts.deserialize_cdr(cdr.encode_clock(1_500_000_000), "rosgraph_msgs/msg/Clock")
    assert (clock.clock.sec, clock.clock.nanosec) == (1, 500_000_000)
    assert cdr.stamp_parts(3_000_000_007) == (3, 7)


def test_output_topic_messages_decimated_and_stamped_on_the_rig_time_base():
    spec = CATALOG.topic("sim", "hub_joint")
    keys = ["hub_angle", "hub_rate"]
    topic = outputs.OutputTopic(spec, keys, 4, cdr.TopicEncoder(spec, keys))
    t = np.arange(10) * 1e-3                             # model times of a chunk at 1 kHz
    signals = {"hub_angle": 0.1 * np.arange(10), "hub_rate": -np.arange(10.0)}
    stamps, indices = outputs.chunk_stamps(t, 100.0, 1000.0)
    assert indices == list(range(10)) and stamps[3] == 100_003_000_000
    messages = topic.messages(signals, stamps, indices)
    assert len(messages) == 3                            # samples 0, 4 and 8
    ts = typestore()
    decoded = [ts.deserialize_cdr(m, spec.msg_type) for m in messages]
    assert [(d.header.stamp.sec, d.header.stamp.nanosec) for d in decoded] == [(100, 0), (100, 4_000_000),
                                                                                (100, 8_000_000)]
    reader = cdr.RawDecoder(spec.msg_type, [spec.signals[k] for k in keys])
    assert [reader.decode(m)[1] for m in messages] == [[0.0, -0.0], [0.4, -4.0], [0.8, -8.0]]
    topic.delay_ns = 4_000_000                           # a sensor delay shifts the whole message
    assert reader.decode(topic.messages(signals, stamps, indices)[0])[0] == pytest.approx(100.004, abs=1e-9)


# ---------------------------------------------------------------------------------- live comparison
def _comparison(tolerance=0.002, skip_before=0.0, clock=None):
    published, warnings = [], []
    channel = make_channel(CATALOG, "piston_position", report_window=10.0)
    live = LiveComparison([channel], offset=0.0, tolerance=tolerance, interp="linear", skip_before=skip_before,
                          max_lag=0.01, publish=lambda c, pair: published.append((c.key, pair)),
                          warn=warnings.append, resolve=lambda name: "/rig_a" + name,
                          clock=clock or (lambda: 0.0))
    decode = lambda sample: sample               # noqa: E731 (samples given as (t, values), not bytes)
    sim = live.receiver(channel.sim_topic.name, [(channel, channel.sim_signal)], "sim", decode)
    rig = live.receiver(channel.rig_topic.name, [(channel, channel.rig_signal)], "rig", decode)
    return live, channel, sim, rig, published, warnings


def test_live_comparison_pairs_rig_samples_at_their_stamps():
    now = [1.0]
    live, channel, sim, rig, published, warnings = _comparison(clock=lambda: now[0])
    for k in range(11):                          # sim at 0..10 ms: 2 t; rig at 0.5..9.5 ms: 2 t + 0.1
        sim((k * 1e-3, [2 * k * 1e-3]))
    for k in range(10):
        rig(((k + 0.5) * 1e-3, [2 * (k + 0.5) * 1e-3 + 0.1]))
    rig((10.5e-3, [0.0]))                        # after the last sim sample: waits
    assert not published
    now[0] = 1.25
    live.flush()
    (key, pair), = published
    assert key == "piston_position"
    np.testing.assert_allclose(pair.t, (np.arange(10) + 0.5) * 1e-3)
    np.testing.assert_allclose(pair.sim, 2 * pair.t, atol=1e-15)
    np.testing.assert_allclose(pair.error, -0.1, atol=1e-12)
    assert channel.stats.count == 10 and channel.stats.rmse == pytest.approx(0.1)
    assert live.latency.percentiles_ms()["p50"] == pytest.approx(250.0)
    assert live.channel_values(channel)["pending"] == 1 and live.latest_rig_stamp() == 10.5e-3
    assert live.messages == {channel.sim_topic.name: 11, channel.rig_topic.name: 11}
    # the simulation's stamps go back (a loop without restamping): that signal's alignment restarts
    sim((0.0, [0.0]))
    live.flush()
    assert channel.jumps == 1 and len(warnings) == 1 and "stamps went back" in warnings[0]
    assert channel.stats.count == 10                  # statistics kept
    live.finish()
    report, missing = live.build_report()
    assert missing == {} and report.signals["piston_position"]["count"] == 10
    assert report.signals["piston_position"]["dropped_outside"] == channel.dropped_outside == 1


def test_live_comparison_auto_tolerance_late_start_and_missing_reasons():
    live, channel, sim, rig, published, warnings = _comparison(tolerance="auto", skip_before=0.2)
    assert live.missing_reason(channel) == f"no messages on /rig_a{channel.rig_topic.name}"
    rig((0.0, [1.0]))
    for k in range(60):                          # the simulation starts 0.5 s after the rig session
        sim((0.5 + k * 2e-3, [0.0]))
    live.flush()
    assert channel.tolerance == pytest.approx(3 * 2e-3)    # 3 median sim intervals of the first 51 samples
    assert len(warnings) == 1 and "0.500 s after the first rig sample" in warnings[0]
    rig((1.0, [0.0]))
    rig((1.0, [math.inf]))                      # +-inf: counted, dropped
    assert channel.nonfinite == 1
    assert pressure_inputs({"drive_mode": "pressure"}, [channel]) == []
    pressure = make_channel(CATALOG, "pressure_rod", 1.0)
    assert pressure_inputs({"drive_mode": "pressure"}, [channel, pressure]) == ["pressure_rod"]
    assert pressure_inputs({"drive_mode": "valve"}, [channel, pressure]) == []
