"""simulator: the manipulator model run live, publishing the sim topics of msg_configs.

    ros2 run shell_manipulator_sim simulator                                  # valve-driven luffing, real time
    ros2 run shell_manipulator_sim simulator --ros-args -p rate:=0.0          # as fast as possible
    ros2 run shell_manipulator_sim simulator --ros-args -p drive_mode:=pressure
                                                                              # replay: fed by a played rig session
    ros2 run shell_manipulator_sim simulator --ros-args -r __ns:=/rig_a      # topics /rig_a/sim/..., /rig_a/rig/...

Drive modes
    valve     the model's own valve and controller follow the reference luffing (params.motion), then hold
              the end position until the run ends (`duration`, default: until stopped). Paced by `rate`
              against the wall clock, or against the node clock (an external /clock) with use_sim_time;
              `rate: 0` runs as fast as possible. The node is then the time source: it publishes /clock
              (publish_clock auto), so that a consumer with use_sim_time sees the time of the sim stamps;
              in a namespace only with publish_clock:=true (two rigs must not both drive the global /clock).
    pressure  the measured chamber pressures of the rig topics (pressure_rodless, pressure_rod; e.g. a
              session played by bag_player) drive the model: the paper's validation set-up. The rule of
              `compare --simulate` and `simulate --pressures` (model.replay): model time 0 is where both
              pressures are first measured (time_origin first_sample), the outputs are stamped on the rig's
              time base, and the run takes the integration steps of the offline run, so with default
              parameters it gives the offline numbers exactly. The rod pressure is interpolated onto the
              rodless stamps (PressureInput.from_series). The model never runs ahead of its input and never
              integrates across missing input: it waits for the first samples of both pressures, and a gap of
              more than `input_gap` s between stamps (or between a numeric time_origin and the first sample)
              is not integrated (a gap ends the run; the first sample far after time_origin moves the
              origin to it, with a warning). A run ends when `duration` is reached or no input arrived for
              `input_timeout` s; rig stamps going back (a loop without restamping) or a gap end the run, and
              with autostart a new one begins.

Outputs: every sim signal topic at its msg_configs rate (the model's output rate is the highest of them; a
topic with a lower rate takes every k-th sample), header stamp = simulated time (+ the time origin in
pressure mode); /sim/status (DiagnosticArray, latched): run state, real-time factor (achieved and of the
integration alone), solver step, contact states of both joints, input progress, the frame and the signals
it does not model (the rigid frame: strain and elastic tip motion are 0 by construction), published at its
msg_configs rate while the model advances and on every state change (stamps never repeat); with
publish_clock, /clock at its msg_configs rate of simulated time. Topic names are relative to the node's
namespace (/sim/... without one); /clock is global.

Services (std_srvs/Trigger, private to the node): ~/start starts a run (a finished one is reset first),
~/reset stops the current run and resets the model to t = 0 (idle until started).

Parameters (read-only unless marked "settable": `ros2 param set` applies those at once)
    params_file        rig parameter file ("" = config/rig.yaml); refine's extended files work: physics and
                       parameter extensions are part of the model, sensor-side extensions on the pressures are
                       undone on the measured input (refine.measurement.to_true) before it drives the model
    overrides          ["dotted.key=value", ...] applied to the parameter file
    drive_mode         valve | pressure ("" = the file's motion.drive_mode)
    duration           s of simulated time (0 = until stopped in valve mode, until the input ends in pressure
                       mode); settable (applies to the current run)
    rate               pacing factor (1 = real time, 2 = twice as fast; 0 = as fast as possible); valve mode
                       only; settable
    publish_clock      true | false | auto (auto = true in valve mode without use_sim_time and without a
                       namespace: /clock is global, so a namespaced rig publishes it only when asked)
    autostart          start a run when the node is up (default true); settable
    exit_when_done     exit (code 0) when the run has ended, after the subscribers acknowledged everything; settable
    time_origin        "first_sample" (default: where both pressures are first measured, as compare --simulate)
                       or s: rig time of model time 0 in pressure mode
    input_timeout      s without new pressure samples that end a pressure-driven run (0 = never); settable
    input_gap          s: a gap between pressure stamps longer than this is not integrated across (default
                       0.1); settable
    qos_profile        msg_configs (reliable, default) or sensor_data (best effort: takes best-effort
                       publishers too) for the pressure inputs
    wait_for_subscribers          a run waits until each of `wait_for_topics` has this many subscribers
    wait_for_topics               default: every sim signal topic (and /clock when publishing it); names as
                                  in msg_configs (/sim/hub_joint) or resolved (/rig_a/sim/hub_joint)
    wait_for_subscribers_timeout  s; after it the run starts anyway, with a warning (in pressure mode counted
                                  from the first input sample: there is nothing to publish before it)
    tick_period        s between model advances (default 2 ms); max_chunk: s of simulated time per advance
    ack_timeout        s to wait for acknowledgements before exiting (exit_when_done)
    type_check_period  s between checks that the pressure topics' publishers have the msg_configs type

Start-up: the model's compiled code is loaded from numba's cache, or compiled on a first start in a fresh
environment (1-2 minutes, logged); Ctrl-C stops the node at once meanwhile.
"""
from __future__ import annotations

import gc
import math
import os
import sys
import time
from collections.abc import Sequence
from typing import Any

from ..errors import SimulationError, UserError
from ..live.cdr import SEC_NS, encode_clock
from ..live.config import (clock_publishing, flag_value, load_run_params, number_value, parse_publish_clock,
                           parse_time_origin)
from ..live.diagnostics import status_value
from ..live.outputs import apply_output_corrections, chunk_stamps, input_corrections, output_corrections, output_topics
from ..live.pacing import ClockTicks, Pacer, RealTimeFactor, chunk_targets
from ..live.pressure_feed import PressureFeed, extend_input, origin_note, time_origin_for
from ..live.run_status import (DONE, FAILED, IDLE, NOT_MODELLED_RIGID, RUNNING, WAITING, StatusStamps, is_behind,
                               model_values, status_summary)
from ..topics import TopicCatalog, load_topics
from ._common import (EXIT_FAILURE, EXIT_OK, EXIT_USER_ERROR, ManagedNode, NodeConfigError, declare, positive,
                      qos_profile_parameter, raw_decoder, required_message_class, run_node, steady_clock,
                      subscription_qos, wait_for_acks, wrong_publisher_types)

NODE_NAME = "simulator"
DRIVE_MODES = ("valve", "pressure")
FAST_TICK_BUDGET = 0.02        # s of wall time per tick (then services and input get a turn)
INPUT_WARNING_AFTER = 5.0      # s of waiting for the first pressure pair before a warning names the silent topic


class SimulatorNode(ManagedNode):
    def __init__(self, context=None, parameter_overrides=None, catalog: TopicCatalog | None = None):
        super().__init__(NODE_NAME, context=context, parameter_overrides=parameter_overrides or [])
        from ..model.simulation import SIGNAL_COLUMNS

        self.catalog = catalog or load_topics()
        params_file = str(declare(self, "params_file", "", "rig parameter file (default config/rig.yaml)"))
        overrides = declare(self, "overrides", [], "dotted.key=value overrides of the parameter file")
        drive_mode = str(declare(self, "drive_mode", "", "valve or pressure (default: the file's)"))
        duration = declare(self, "duration", 0.0, "s of simulated time (0: until stopped / until the input ends)",
                           on_set=self._set_duration)
        rate = declare(self, "rate", 1.0, "pacing factor (0: as fast as possible); valve mode",
                       on_set=self._set_rate)
        publish_clock = declare(self, "publish_clock", "auto", "publish /clock: true, false or auto", any_type=True)
        self._set_flag("autostart", declare(self, "autostart", True, "start a run at once",
                                            on_set=lambda v: self._set_flag("autostart", v)))
        self._set_flag("exit_when_done", declare(self, "exit_when_done", False, "exit when the run has ended",
                                                 on_set=lambda v: self._set_flag("exit_when_done", v)))
        time_origin = declare(self, "time_origin", "first_sample", "first_sample or s (pressure mode)",
                              any_type=True)
        input_timeout = declare(self, "input_timeout", 2.0, "s without input that end a pressure-driven run",
                                on_set=lambda v: self._set_positive("input_timeout", v, True))
        input_gap = declare(self, "input_gap", 0.1, "s: longer gaps between pressure stamps are not integrated",
                            on_set=lambda v: self._set_positive("input_gap", v, False))
        self.qos_profile = qos_profile_parameter(self)
        self.wait_count = declare(self, "wait_for_subscribers", 0, "subscribers each sim topic needs first")
        wait_topics = declare(self, "wait_for_topics", [], "topics that need the subscribers (default: every "
                              "sim signal topic)")
        wait_timeout = declare(self, "wait_for_subscribers_timeout", 10.0, "s")
        tick = declare(self, "tick_period", 0.002, "s between model advances")
        max_chunk = declare(self, "max_chunk", 0.05, "s of simulated time per advance at most")
        ack_timeout = declare(self, "ack_timeout", 5.0, "s to wait for acknowledgements before exiting")
        type_period = declare(self, "type_check_period", 0.5, "s between publisher type checks")

        if drive_mode and drive_mode not in DRIVE_MODES:
            raise NodeConfigError(f"parameter drive_mode={drive_mode!r}: use {' or '.join(DRIVE_MODES)}")
        self.duration = self._number("duration", duration, allow_zero=True)
        self.rate = self._number("rate", rate, allow_zero=True)
        self.input_timeout = self._number("input_timeout", input_timeout, allow_zero=True)
        self.input_gap = self._number("input_gap", input_gap)
        self.wait_timeout = positive(self, "wait_for_subscribers_timeout", wait_timeout, allow_zero=True)
        self.tick_period = positive(self, "tick_period", tick)
        self.max_chunk = positive(self, "max_chunk", max_chunk)
        self.ack_timeout = positive(self, "ack_timeout", ack_timeout, allow_zero=True)
        type_period = positive(self, "type_check_period", type_period)
        if self.wait_count < 0:
            raise NodeConfigError(f"parameter wait_for_subscribers={self.wait_count!r}: must be an integer >= 0")
        self.time_origin = parse_time_origin(time_origin)
        self.sim_time = bool(self.get_parameter("use_sim_time").value)

        self.params = load_run_params(params_file, overrides, drive_mode)
        self.params_source = params_file or "config/rig.yaml"
        self.mode = self.params.motion.drive_mode
        if self.mode not in DRIVE_MODES:
            raise NodeConfigError(f"{self.params_source}: motion.drive_mode {self.mode!r} is not "
                                  f"{' or '.join(DRIVE_MODES)}")
        self.pressure = self.mode == "pressure"
        self.publish_clock, clock_note = clock_publishing(parse_publish_clock(publish_clock), self.pressure,
                                                          self.sim_time, self.get_namespace())
        if clock_note:
            self.get_logger().info(clock_note)
        if self.publish_clock and self.sim_time:
            raise NodeConfigError("parameter publish_clock: the node cannot publish /clock and follow it "
                                  "(use_sim_time) at once")
        if self.pressure and self.rate != 1.0:
            self.get_logger().info("parameter rate is not used in pressure mode: the input paces the model")
        if self.pressure and self.duration == 0 and self.input_timeout == 0:
            self.get_logger().warning("pressure mode with duration 0 and input_timeout 0: a run never ends")
        if not self.pressure and self.duration == 0 and self.exit_when_done:
            self.get_logger().warning("valve mode with duration 0 runs until stopped: exit_when_done never "
                                      "applies (give a duration)")
        self.corrections = input_corrections(self.params) if self.pressure else {}

        self.output_rate, self.outputs = output_topics(self.catalog, list(SIGNAL_COLUMNS))
        apply_output_corrections(self.outputs, output_corrections(self.params), self.get_logger())
        self._warm_up()

        for out in self.outputs:
            cls = required_message_class(out.spec.msg_type, out.spec.name)
            out.publisher = self.create_publisher(cls, self.topic_name(out.spec.name), out.spec.qos.to_rclpy())
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import DurabilityPolicy

        self.status_spec = self.catalog.topic("sim", "status")
        status_qos = self.status_spec.qos.to_rclpy()
        status_qos.durability = DurabilityPolicy.TRANSIENT_LOCAL     # a late joiner gets the current state
        status_qos.depth = 1
        self.status_pub = self.create_publisher(DiagnosticArray, self.topic_name(self.status_spec.name), status_qos)
        clock_spec = self.catalog.clock()
        self.clock_pub = None
        self.clock_period_ns = int(round(1e9 / clock_spec.rate_hz)) if clock_spec.rate_hz > 0 else 1_000_000
        if self.publish_clock:
            from rosgraph_msgs.msg import Clock

            self.clock_pub = self.create_publisher(Clock, self.topic_name(clock_spec.name), clock_spec.qos.to_rclpy())
            self.watch_sole_publisher(self.clock_pub.topic_name)
        published = {o.spec.name: o.publisher for o in self.outputs}
        if self.clock_pub is not None:
            published[clock_spec.name] = self.clock_pub
        by_any_name = dict(published)
        by_any_name.update({self.resolved_name(n): p for n, p in published.items()})
        unknown = [n for n in wait_topics if n not in by_any_name]
        if unknown:
            raise NodeConfigError(f"parameter wait_for_topics: {', '.join(unknown)} not published "
                                  f"(published: {', '.join(self.resolved_name(n) for n in published)})")
        self.wait_publishers = ({p.topic_name: p for p in (by_any_name[n] for n in wait_topics)} if wait_topics
                                else {p.topic_name: p for p in published.values()})

        # run state
        self.state = IDLE
        self.wait_reason = ""
        self.run_index = 0
        self.sim = None if self.pressure else self._valve_simulator
        self.feed = PressureFeed()
        self.pacer = Pacer()
        self.clock_ticks = ClockTicks(self.clock_period_ns)
        self.origin = 0.0 if not self.pressure else math.nan
        self.input_samples = 0
        self.input_latest = math.nan
        self.input_wall = math.nan
        self.nonfinite_inputs = 0
        self.input_gaps = 0
        self.input_counts = {"a": 0, "b": 0}
        self.messages = 0
        self.last_contact = {"left": 0, "right": 0}
        self.failure = ""
        self._reset_input()
        self._reset_run_counters()
        self.achieved_rtf = RealTimeFactor(time.monotonic(), 0.0)
        self.status_stamps = StatusStamps()
        self.frame = "flexible" if self.params.effects.flexible_frame else "rigid"
        self.not_modelled = () if self.frame == "flexible" else NOT_MODELLED_RIGID

        if self.pressure:
            self._subscribe_inputs()
            self._expected = {self.resolved_name(spec.name): spec.msg_type for spec in self.input_topics}
            self.create_timer(type_period, self._check_types, clock=steady_clock())
        from std_srvs.srv import Trigger

        self.create_service(Trigger, "~/start", self._on_start)
        self.create_service(Trigger, "~/reset", self._on_reset)
        steady = steady_clock()
        self.create_timer(self.tick_period, self._tick, clock=steady)
        status_period = 1.0 / self.status_spec.rate_hz if self.status_spec.rate_hz > 0 else 0.5
        self.create_timer(status_period, self._status_timer, clock=steady)
        gc.freeze()    # start-up objects (numba, rclpy) out of the collector's full passes
        pace = ("paced by the input" if self.pressure else
                "as fast as possible" if self.rate == 0 else
                f"rate {self.rate:g} of {'the node clock (use_sim_time)' if self.sim_time else 'real time'}")
        log = self.get_logger()
        namespace = self.get_namespace()
        log.info(f"simulator ready: {self.mode}-driven, {pace}, {len(self.outputs)} sim topics at up to "
                 f"{self.output_rate:g} Hz{', publishing /clock' if self.publish_clock else ''}"
                 f"{f' in namespace {namespace}' if namespace != '/' else ''} (parameters {self.params_source})")
        if self.not_modelled:
            log.info(f"rigid frame (effects.flexible_frame false): {', '.join(self.not_modelled)} are 0 by "
                     f"construction; overrides:=[effects.flexible_frame=true] models them")
        self._publish_status()
        if self.autostart:
            self._start_run()

    # -- parameters
    def parameters_changed(self) -> None:
        self._publish_status()          # the status shows the values now in use

    def _number(self, name: str, value: Any, allow_zero: bool = False) -> float:
        return number_value(name, value, allow_zero=allow_zero)

    def _set_positive(self, name: str, value: Any, allow_zero: bool) -> None:
        setattr(self, name, self._number(name, value, allow_zero))

    def _set_flag(self, name: str, value: Any) -> None:
        setattr(self, name, flag_value(name, value))

    def _set_rate(self, value: Any) -> None:
        rate = self._number("rate", value, allow_zero=True)
        if self.pressure:
            raise NodeConfigError("parameter rate: not used in pressure mode (the input paces the model)")
        if self.state == RUNNING and self.pacer.origin_ns is not None and rate > 0:
            # go on from here at the new pace: as if the whole run had been paced at it
            self.pacer.rebase(self._pace_now_ns(), self.sim.t, rate)
        self.rate = rate

    def _set_duration(self, value: Any) -> None:
        self.duration = self._number("duration", value, allow_zero=True)
        if self.state in (WAITING, RUNNING):
            self.end_time = self._run_end_time()

    def _run_end_time(self) -> float:
        return self.duration if self.duration > 0 else math.inf

    # -- set-up
    def _warm_up(self) -> None:
        """Build the model once before anything is published or subscribed: this compiles (or loads from
        numba's cache) the step loop, so the first run starts without a pause."""
        from ..model.simulation import PressureInput, Simulator

        log = self.get_logger()
        log.info("preparing the model: compiled code from numba's cache, or compiled now on a first start in "
                 "a fresh environment (1-2 min; Ctrl-C stops)")
        started = time.monotonic()
        if self.pressure:
            h = self.params.hydraulics
            dummy = PressureInput([0.0], [0.5 * h.supply_pressure], [0.5 * h.supply_pressure])
            Simulator(self.params, dummy, output_rate=self.output_rate)
            self._valve_simulator = None
        else:
            self._valve_simulator = Simulator(self.params, output_rate=self.output_rate)
        log.info(f"model ready in {time.monotonic() - started:.1f} s")

    def _subscribe_inputs(self) -> None:
        self.input_topics = []
        for channel, key in (("a", "pressure_rodless"), ("b", "pressure_rod")):
            spec, signal = self.catalog.signal("rig", key)
            cls = required_message_class(spec.msg_type, spec.name)
            decoder = raw_decoder(spec.msg_type, [signal], cls)
            self.create_subscription(cls, self.topic_name(spec.name), self._input_callback(channel, key, decoder),
                                     subscription_qos(spec.qos, self.qos_profile), raw=True)
            self.input_topics.append(spec)

    def _input_callback(self, channel: str, key: str, decoder):
        from ..measure.transforms import true_reading
        from ..rig.sensors import NEUTRAL

        correction = self.corrections.get(key, NEUTRAL)
        counts = self.input_counts
        topic = self.resolved_name(self.catalog.signal("rig", key)[0].name)

        def callback(data: bytes) -> None:
            self.activity += 1
            t, (value,) = decoder.decode(data)
            if not (math.isfinite(t) and math.isfinite(value)):
                # a live stream goes on: the sample is dropped (counted in the status), the first one logged
                if not self.nonfinite_inputs:
                    self.get_logger().warning(f"{topic}: non-finite sample (t = {t!r}, value {value!r}) "
                                              f"dropped; further ones are counted in the status")
                self.nonfinite_inputs += 1
                return
            counts[channel] += 1
            self.input_samples += 1
            self.input_latest = t if not self.input_latest >= t else self.input_latest
            self.input_wall = time.monotonic()
            if self.state not in (WAITING, RUNNING):
                return
            broken = self.feed.break_reason(channel, t, self.input_gap)
            if broken is not None:
                self.input_gaps += broken[1]
                self._input_break(f"{topic}: {broken[0]}")
            if self.state not in (WAITING, RUNNING):
                return
            # a sensor-side extension undone: the physical pressure behind the reading (refine's to_true)
            t_true, value_true = true_reading(t, value, correction)
            self.feed.accept(channel, t, t_true, value_true)

        return callback

    def _input_break(self, what: str) -> None:
        """Stamps going back or a gap: this run ends with the input before it; with autostart a new one
        starts with the input after it."""
        self.get_logger().warning(f"{what}: run {self.run_index} ends"
                                  f"{', a new one starts' if self.autostart else ''}")
        self._end_pressure_run()
        if self.autostart and not self.finished:
            self._reset_model()
            self._start_run()

    def _check_types(self) -> None:
        problems = wrong_publisher_types(self, self._expected)
        if problems:
            self.finish(EXIT_USER_ERROR, "; ".join(problems))

    # -- run control
    def _reset_run_counters(self) -> None:
        self.run_wall_start = math.nan
        self.pacer.clear()
        self.clock_ticks.next_ns = None
        self.end_time = math.inf
        self.wait_since = math.nan
        self.input_warned = False
        self.failure = ""

    def _reset_input(self) -> None:
        self.feed.clear()
        if self.pressure:
            self.origin = math.nan

    def _start_run(self) -> tuple[bool, str]:
        if self.state in (WAITING, RUNNING):
            return False, f"run {self.run_index} is already {self.state}"
        if self.state in (DONE, FAILED):
            self._reset_model()
        self.run_index += 1
        self._reset_run_counters()
        self.end_time = self._run_end_time()
        self.state = WAITING
        self.wait_since = time.monotonic()
        self.wait_reason = "subscribers" if self.wait_count > 0 else ("input" if self.pressure else "")
        self.get_logger().info(f"run {self.run_index} started ({self.mode}-driven"
                               + (f", to {self.end_time:g} s" if math.isfinite(self.end_time) else
                                  ", until the input ends" if self.pressure else ", until stopped") + ")")
        self._publish_status()
        return True, f"run {self.run_index} started"

    def _reset_model(self) -> None:
        self._reset_input()
        self.status_stamps.reset()                  # the model's time starts again
        if self.pressure:
            self.sim = None
        else:
            self.sim.reset()
        self.state = IDLE
        self.wait_reason = ""

    def _begin_running(self) -> None:
        self.state = RUNNING
        self.run_wall_start = time.monotonic()
        self.achieved_rtf.reset(self.run_wall_start, self.sim.t if self.sim is not None else 0.0)
        if self.clock_pub is not None:
            self.clock_ticks.start(int(round(self.origin * 1e9)))
        self._publish_status()

    def _end_run(self, state: str, reason: str = "") -> None:
        if self.state not in (WAITING, RUNNING):
            return
        self.state = state
        t = self.sim.t if self.sim is not None else 0.0
        wall = time.monotonic() - self.run_wall_start if math.isfinite(self.run_wall_start) else 0.0
        stats = self.sim.stats() if self.sim is not None else {}
        compute = stats.get("real_time_factor", math.nan)
        log = self.get_logger()
        if state == FAILED:
            self.failure = reason
            log.error(f"run {self.run_index} failed: {reason}")
            self._publish_status()
            if self.exit_when_done:
                self.finish(EXIT_FAILURE)
            return
        log.info(f"run {self.run_index} {reason or 'done'}: {t:.3f} s simulated in {wall:.3f} s "
                 f"(real-time factor {t / wall if wall > 0 else math.inf:.3g}, integration alone {compute:.3g}), "
                 f"{stats.get('steps', 0)} steps, " + ", ".join(f"{o.spec.name} {o.count}" for o in self.outputs))
        self._publish_status()
        if self.exit_when_done:
            self._wait_for_acks()
            self.finish(EXIT_OK)

    def _end_pressure_run(self) -> None:
        """End of input: pair what is left (the rod pressure held) and simulate up to where both pressures were
        measured (model.replay's end rule)."""
        if self.state in (WAITING, RUNNING):
            self._feed_pressures(final=True)
            if self.state == RUNNING and self.sim is not None:
                end = min(min(self.feed.last.values()) - self.origin, self.end_time, self.feed.end)
                if end > self.sim.t:
                    self._advance_softly(end, budget=math.inf)
                    self._advance(end)
        self._end_run(DONE, "ended with its input")

    def _on_start(self, request, response):
        response.success, response.message = self._start_run()
        return response

    def _on_reset(self, request, response):
        previous = self.state
        t = self.sim.t if self.sim is not None else 0.0
        self._reset_model()
        self._reset_run_counters()
        for out in self.outputs:
            out.count = 0
        response.success = True
        response.message = f"reset (run {self.run_index} was {previous} at t = {t:.6f} s); idle"
        self.get_logger().info(response.message)
        self._publish_status()
        return response

    # -- the loop
    def _tick(self) -> None:
        if self.state not in (WAITING, RUNNING):
            return
        try:
            if self.state == WAITING and not self._ready():
                return
            if self.pressure:
                self._tick_pressure()
            else:
                self._tick_valve()
        except SimulationError as exc:
            self._end_run(FAILED, str(exc))
        except UserError as exc:
            self._end_run(FAILED, str(exc))

    def _ready(self) -> bool:
        """A waiting run: subscribers (wait_for_subscribers), then the start in valve mode."""
        if self.wait_reason == "subscribers":
            if self.pressure and not self.feed.started:
                self.wait_since = time.monotonic()   # nothing to publish yet: the timeout counts from the input
            lacking = [n for n, p in self.wait_publishers.items() if p.get_subscription_count() < self.wait_count]
            if lacking and time.monotonic() - self.wait_since < self.wait_timeout:
                return False
            if lacking:
                self.get_logger().warning(f"after {self.wait_timeout:g} s still fewer than {self.wait_count} "
                                          f"subscriber(s) on {', '.join(lacking)}: running anyway")
            self.wait_reason = "input" if self.pressure else ""
        if not self.pressure:
            if self.sim_time and self.rate > 0 and self.get_clock().now().nanoseconds == 0:
                self.wait_reason = self.catalog.clock().name
                return False
            self.wait_reason = ""
            self._begin_running()
            self.pacer.start(self._pace_now_ns())
            self._advance(self.sim.t)      # the sample at the start, before the clock has moved
        return True

    def _pace_now_ns(self) -> int:
        return self.get_clock().now().nanoseconds if self.sim_time else time.monotonic_ns()

    def _tick_valve(self) -> None:
        sim = self.sim
        if self.rate == 0:
            for to in chunk_targets(lambda: sim.t, self.end_time, self.max_chunk, FAST_TICK_BUDGET,
                                    until_stuck=False):
                self._advance_to(to)
        else:
            # a clock that went back (a restarted /clock) paces from here
            target = min(self.pacer.target(self._pace_now_ns(), sim.t, self.rate), sim.t + self.max_chunk,
                         self.end_time)
            if target > sim.t:
                self._advance_to(target)
        if sim.t >= self.end_time:
            self._end_run(DONE)

    def _advance_to(self, target: float) -> None:
        """Softly (steps independent of where the calls end: the offline run's steps), exactly at the end."""
        self._advance(target, soft=target < self.end_time)

    def _tick_pressure(self) -> None:
        self._feed_pressures()
        if self.sim is None:
            if self.state == WAITING:
                self.wait_reason = "input"
                if not self.input_warned and time.monotonic() - self.wait_since > INPUT_WARNING_AFTER:
                    self.input_warned = True
                    silent = [s.name for s, c in zip(self.input_topics, "ab") if self.feed.first[c] is None]
                    silent = silent or [s.name for s in self.input_topics]
                    self.get_logger().warning(f"run {self.run_index}: after {INPUT_WARNING_AFTER:g} s still no "
                                              f"pressure samples on {', '.join(self.resolved_name(n) for n in silent)}")
            return
        if self.feed.end >= self.end_time:
            self._advance_softly(self.end_time, budget=math.inf)
            self._advance(self.end_time)
            self._end_run(DONE, "reached its duration")
            return
        self._advance_softly(self.feed.end)
        if self.input_timeout > 0 and time.monotonic() - self.input_wall > self.input_timeout:
            self._end_pressure_run()

    def _advance_softly(self, target: float, budget: float = FAST_TICK_BUDGET) -> None:
        """Up to (within a step of) `target` in chunks of max_chunk, for at most `budget` s of wall time."""
        for to in chunk_targets(lambda: self.sim.t, target, self.max_chunk, budget):
            self._advance(to, soft=True)

    def _settle_origin(self) -> None:
        """The run's time origin once both pressures have a first sample (model.replay's rule)."""
        first = self.feed.first
        self.origin, moved = time_origin_for(first["a"], first["b"], self.time_origin, self.input_gap)
        note = origin_note(max(first["a"], first["b"]), self.time_origin, self.input_gap, moved)
        if note is not None:
            getattr(self.get_logger(), note[0])(f"run {self.run_index}: {note[1]}")

    def _feed_pressures(self, final: bool = False) -> None:
        from ..model.simulation import Simulator

        feed = self.feed
        if not feed.started:
            return                              # both pressures are needed for the origin and the pairs
        if not math.isfinite(self.origin):
            self._settle_origin()
        t, p_a, p_b = feed.pairing.take(final)
        if t.size:
            t_model = t - self.origin
            if self.sim is None:
                feed.hold(t_model, p_a, p_b)
            else:
                self.sim.pressure_input = extend_input(self.sim.pressure_input, self.sim.t, t_model, p_a, p_b)
        if self.sim is None and feed.ready(final):
            self.sim = Simulator(self.params, feed.release(), output_rate=self.output_rate)
            self.wait_reason = ""
            self._begin_running()
        if self.sim is not None:
            feed.end = float(self.sim.pressure_input.t[-1])

    def _advance(self, to_t: float, soft: bool = False) -> None:
        chunk = self.sim.advance(to_t, soft=soft)
        n = chunk.t.size
        if self.clock_pub is not None:
            self._publish_clock_until(int(round((self.sim.t + self.origin) * 1e9)))
        if not n:
            return
        stamps, indices = chunk_stamps(chunk.t, self.origin, self.output_rate)
        for out in self.outputs:
            publish = out.publisher.publish
            messages = out.messages(chunk.signals, stamps, indices)
            for raw in messages:
                publish(raw)
            out.count += len(messages)
            self.messages += len(messages)
        self.last_contact = {side: int(states[-1]) for side, states in chunk.contact_state.items()}

    def _publish_clock_until(self, stamp_ns: int) -> None:
        publish = self.clock_pub.publish
        for tick in self.clock_ticks.until(stamp_ns):
            publish(encode_clock(tick))             # rosgraph_msgs/Clock as raw CDR

    # -- status
    def _status_timer(self) -> None:
        """At the status rate while the model advances (a status at an unchanged time says nothing new: the
        latched last one holds)."""
        if self.state == RUNNING:
            self._publish_status(periodic=True)

    def _publish_status(self, periodic: bool = False) -> None:
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        now = time.monotonic()
        sim_t = self.sim.t if self.sim is not None else 0.0
        origin = self.origin if math.isfinite(self.origin) else 0.0
        stamp_ns = int(round((sim_t + origin) * 1e9))
        stamp_ns = self.status_stamps.next(stamp_ns, periodic)
        if stamp_ns is None:
            return
        achieved_rtf = self.achieved_rtf.read(now, sim_t, self.state == RUNNING)
        run_wall = now - self.run_wall_start if math.isfinite(self.run_wall_start) else math.nan
        values: dict[str, Any] = {
            "state": self.state, "waiting_for": self.wait_reason if self.state == WAITING else "",
            "run": self.run_index, "drive_mode": self.mode,
            "sim_time_s": sim_t, "stamp_s": sim_t + origin, "time_origin_s": self.origin,
            "end_time_s": self.end_time, "rate": self.rate,
            "real_time_factor": achieved_rtf,
            "real_time_factor_run": sim_t / run_wall if self.state == RUNNING and run_wall > 0 else math.nan,
            **model_values(self.sim, self.last_contact),
            "messages": self.messages, "frame": self.frame, "not_modelled": ",".join(self.not_modelled),
        }
        if self.pressure:
            values.update(input_samples=self.input_samples, input_latest_s=self.input_latest,
                          input_end_s=(self.feed.end + origin) if self.sim is not None else math.nan,
                          input_pending=self.feed.pairing.pending, input_nonfinite=self.nonfinite_inputs,
                          input_gaps=self.input_gaps)
        if self.failure:
            values["failure"] = self.failure
        status = DiagnosticStatus()
        status.name = f"{self.get_name()}: run"
        status.hardware_id = self.params_source
        behind = is_behind(self.state, not self.pressure, self.rate, achieved_rtf)
        level, status.message = status_summary(self.state, self.wait_reason, sim_t, behind)
        status.level = getattr(DiagnosticStatus, level)
        status.values = [KeyValue(key=k, value=status_value(v)) for k, v in values.items()]
        array = DiagnosticArray()
        sec, nanosec = divmod(stamp_ns, SEC_NS)
        array.header.stamp.sec, array.header.stamp.nanosec = sec, nanosec   # simulated time, like every sim topic
        array.header.frame_id = self.status_spec.frame_id
        array.status = [status]
        self.status_pub.publish(array)
        self.status_stamps.sent(stamp_ns)

    def _wait_for_acks(self) -> None:
        pubs = [o.publisher for o in self.outputs] + [self.status_pub]
        wait_for_acks(self, pubs + ([self.clock_pub] if self.clock_pub is not None else []), self.ack_timeout)

    def close(self, interrupted: bool) -> None:
        if self.state in (WAITING, RUNNING):
            t = self.sim.t if self.sim is not None else 0.0
            self.get_logger().info(f"run {self.run_index} stopped at t = {t:.3f} s ({self.messages} messages)")


def main(args: Sequence[str] | None = None) -> int:
    # Fast DDS sends from the publishing thread unless told otherwise; asynchronously, its own thread does,
    # and this one (which also integrates the model) is free sooner. An explicit setting wins.
    os.environ.setdefault("RMW_FASTRTPS_PUBLICATION_MODE", "ASYNCHRONOUS")

    def factory(context):
        return SimulatorNode(context=context)

    return run_node(factory, args if args is not None else sys.argv, NODE_NAME, executor_kind="events",
                    doc=__doc__)


if __name__ == "__main__":
    sys.exit(main())
