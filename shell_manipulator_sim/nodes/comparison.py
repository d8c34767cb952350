"""comparison: simulation against rig, live. Subscribes to the sim and rig topics of msg_configs, aligns each
signal on header stamps with the compare core's StreamingAligner (offset, tolerance, linear or nearest, the
first `skip_before` s skipped), feeds the errors into the core's ErrorStatistics, and publishes

* per rig sample, on the signal's comparison topic (Vector3Stamped, stamp = rig stamp): x = sim - rig,
  y = simulation at the rig stamp, z = rig sample (fields as declared in msg_configs);
* per alignment pass, on the signal's `_error_batch` topic (Float64MultiArray, rows stamp_s, error, sim, rig):
  the same samples, one message per pass instead of one per sample (what keeps up with 2 kHz on 6 channels:
  each message costs ~20 us of CPU on either side in Fast DDS, measured);
* every `statistics_period` s of wall time (also with use_sim_time, so the final values come when /clock has
  stopped), when something changed, and once more at the end with the final values: /comparison/statistics
  (DiagnosticArray, latched, stamped with the latest rig stamp: the session's time base, as the error
  topics): one status per signal with count, rmse, mae, max_abs, mean, std, lag_s (over the last
  `lag_window` s), drops and pending samples;
* at shutdown, or when the `~/write_report` service (std_srvs/Trigger) is called, the report: JSON in the
  format of `shell-manipulator compare --json` (plus node counters; `present`: the signals compared,
  `missing`: every other comparable signal with why, e.g. "/rig/hub_joint: 4001 messages, none with
  hub_rate (velocity[0])") and the CSV on one time base.

Default signals: every comparable signal the data has. A pressure-driven simulator (its /sim/status says
drive_mode pressure) is driven by the rig pressures, so they are its inputs and are not compared (as in
`compare --simulate`); a signal the messages do not carry is reported as missing, not as an error. When the
simulation starts more than `skip_before` s after the first rig sample (the simulator joined the session
late), a warning says so. Topic names are relative to the node's namespace (/rig/..., /sim/...,
/comparison/... without one).

Because the aligner and the statistics are the ones `shell-manipulator compare` uses, a bag played through
this node gives the offline statistics (same samples, same arithmetic). Rig samples wait until the
simulation has passed their stamp (minus the offset); a rig or sim stamp that goes back (a bag played in a
loop without restamping) restarts that signal's alignment, and the statistics go on accumulating.

Parameters (read-only unless marked "settable": `ros2 param set` applies those at once)
    signals            signal keys to compare (default: every rig signal with a sim signal and a comparison topic
                       that the data carries)
    offset             s; rig time = sim time + offset
    tolerance          s, "auto" (3 median sim sample intervals, from the first 50 sim samples) or "none"
    interp             linear or nearest
    skip_before        s of the simulation's start not compared (default: the offline default, 0.2)
    max_lag            s, lag scan range
    lag_window         s of the latest aligned samples used for the periodic lag estimate (default 2; a scan
                       over 10k samples holds the data path for ~2-10 ms); settable
    report_window      s of aligned samples kept for the report's lag and CSV (statistics cover everything)
    statistics_period  s of wall time (default: the msg_configs rate of /comparison/statistics); settable
    flush_period       s between alignment passes over the samples received (batching keeps up with 2 kHz)
    poll_period        s between batches of received messages (default 1 ms)
    publish_errors     publish the per-sample error topics; settable
    publish_batches    publish the per-pass batch topics; settable
    report_path        JSON report file ("" = none); settable
    csv_path           CSV file ("" = none); csv_rate Hz (0 = the highest rig rate); both settable
    qos_profile        msg_configs (reliable, default) or sensor_data (best effort: takes best-effort
                       publishers too) for the subscriptions
    type_check_period  s between checks that the publishers of the subscribed topics have the msg_configs type
    realtime_priority  0 (default) or 1..99: SCHED_FIFO for the node's threads, so that a busy machine (the
                       player, a plotter) cannot keep it waiting for a time slice; needs CAP_SYS_NICE

Speed: raw subscriptions that no executor sees, taken by the node from the readers' queues every
`poll_period` and decoded straight from the CDR bytes; raw error messages from a serialised template, one
batch message per signal per alignment pass; alignment in batches (at most every `flush_period`, from the
data path); lag scans one signal at a time; timers and the service on the EventsExecutor; start-up objects
frozen out of the garbage collector. The report
also gives the receive -> publish latency percentiles of the aligned samples (`latency_ms`).
"""
from __future__ import annotations

import gc
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..compare import AlignedPair, ErrorStatistics, estimate_lag
from ..compare.report import DEFAULT_MAX_LAG, DEFAULT_SKIP_BEFORE, ComparisonReport, write_text_atomic
from ..errors import DataError, UserError
from ..live.cdr import RawEncoder, SampleBatchEncoder
from ..live.comparison import Channel, LiveComparison, comparable_signals, make_channel, pressure_inputs
from ..live.config import flag_value, number_value, parse_tolerance
from ..live.diagnostics import StampSequence, status_value
from ..topics import TopicCatalog, TopicSpec, load_topics
from ._common import (EXIT_USER_ERROR, ManagedNode, NodeConfigError, declare, positive, qos_profile_parameter,
                      raw_decoder, realtime_priority_parameter, required_message_class, run_node, steady_clock,
                      subscription_qos, wait_for_acks, wrong_publisher_types)

NODE_NAME = "comparison"
BATCH_COLUMNS = ("stamp_s", "error", "sim", "rig")   # the columns of the _error_batch messages


class ComparisonNode(ManagedNode):
    def __init__(self, context=None, parameter_overrides=None, catalog: TopicCatalog | None = None):
        super().__init__(NODE_NAME, context=context, parameter_overrides=parameter_overrides or [])
        self.catalog = catalog or load_topics()
        stats_spec = self.catalog.topic("comparison", "statistics")
        keys = declare(self, "signals", [], "signal keys to compare (default: all comparable the data has)")
        self.requested = bool(keys)
        self.offset = declare(self, "offset", 0.0, "s; rig time = sim time + offset")
        tolerance = declare(self, "tolerance", "auto", "s, auto or none", any_type=True)
        self.interp = declare(self, "interp", "linear", "linear or nearest")
        self.skip_before = declare(self, "skip_before", DEFAULT_SKIP_BEFORE, "s of the simulation start skipped")
        self.max_lag = declare(self, "max_lag", DEFAULT_MAX_LAG, "s, lag scan range")
        self.lag_window = declare(self, "lag_window", 2.0, "s of recent samples for the periodic lag",
                                  on_set=lambda v: self._set_positive("lag_window", v))
        self.report_window = declare(self, "report_window", 300.0, "s of samples kept for the report lag and CSV")
        default_period = 1.0 / stats_spec.rate_hz if stats_spec.rate_hz > 0 else 1.0
        self.statistics_period = declare(self, "statistics_period", default_period, "s of wall time",
                                         on_set=self._set_statistics_period)
        self.flush_period = declare(self, "flush_period", 0.004, "s between alignment passes")
        self.poll_period = declare(self, "poll_period", 0.001, "s between batches of received messages")
        self.publish_errors = declare(self, "publish_errors", True, "publish the per-sample error topics",
                                      on_set=lambda v: self._set_flag("publish_errors", v))
        self.publish_batches = declare(self, "publish_batches", True, "publish the per-pass batch topics",
                                       on_set=lambda v: self._set_flag("publish_batches", v))
        self.report_path = declare(self, "report_path", "", "JSON report file",
                                   on_set=lambda v: self._set_path("report_path", v))
        self.csv_path = declare(self, "csv_path", "", "CSV file", on_set=lambda v: self._set_path("csv_path", v))
        self.csv_rate = declare(self, "csv_rate", 0.0, "Hz; 0 = the highest rig rate",
                                on_set=lambda v: self._set_positive("csv_rate", v, allow_zero=True))
        type_period = declare(self, "type_check_period", 0.5, "s between publisher type checks")
        self.qos_profile = qos_profile_parameter(self)
        for flag in ("publish_errors", "publish_batches"):
            self._set_flag(flag, getattr(self, flag))
        for pname in ("report_path", "csv_path"):
            self._set_path(pname, getattr(self, pname))

        self.offset = float(self.offset)
        if not math.isfinite(self.offset):
            raise NodeConfigError(f"parameter offset={self.offset!r}: must be finite")
        self.tolerance = parse_tolerance(tolerance, f"parameter tolerance={tolerance!r}")
        if self.interp not in ("linear", "nearest"):
            raise NodeConfigError(f"parameter interp={self.interp!r}: use linear or nearest")
        self.skip_before = positive(self, "skip_before", self.skip_before, allow_zero=True)
        for pname in ("max_lag", "report_window", "flush_period"):
            setattr(self, pname, positive(self, pname, getattr(self, pname)))
        for pname in ("lag_window", "statistics_period"):
            self._set_positive(pname, getattr(self, pname))
        self._set_positive("csv_rate", self.csv_rate, allow_zero=True)
        self.poll_period = positive(self, "poll_period", self.poll_period)
        type_period = positive(self, "type_check_period", type_period)

        available = comparable_signals(self.catalog)
        keys = list(dict.fromkeys(keys)) or available
        unknown = [k for k in keys if k not in available]
        if unknown:
            raise NodeConfigError(f"parameter signals: {', '.join(unknown)} cannot be compared "
                                  f"(comparable: {', '.join(available)})")
        self.comparison = LiveComparison(
            [make_channel(self.catalog, key, self.report_window) for key in keys], offset=self.offset,
            tolerance=self.tolerance, interp=self.interp, skip_before=self.skip_before, max_lag=self.max_lag,
            publish=self._publish_pair, warn=self.warn, resolve=self.resolved_name)
        self.channels: list[Channel] = self.comparison.channels
        self.messages: dict[str, int] = self.comparison.messages
        self.latency = self.comparison.latency
        self._next_flush = 0.0
        _warm_up()          # before subscribing: publishers that see us may start right away
        self._subscribe()
        self._advertise(stats_spec)
        # graph checks on the steady clock: with use_sim_time they must go on when /clock stops. Alignment
        # passes need no timer: take_pending runs one when flush_period has passed, data or not
        # statistics, lag and graph checks on the steady clock: with use_sim_time they must go on when /clock
        # stops (the last statistics carry the final values)
        self._stamps = StampSequence()
        self._published_marker: tuple | None = None
        self._statistics_timers: list[Any] = []
        self._start_statistics_timers()
        steady = steady_clock()
        self._expected_types = {self.resolved_name(c.rig_topic.name): c.rig_topic.msg_type for c in self.channels}
        self._expected_types.update({self.resolved_name(c.sim_topic.name): c.sim_topic.msg_type
                                     for c in self.channels})
        self._watch_simulator()
        self.create_timer(type_period, self._check_types, clock=steady)
        from std_srvs.srv import Trigger

        self.create_service(Trigger, "~/write_report", self._on_write_report)
        self.started = time.monotonic()
        # the modules and objects of start-up (numba, scipy, rclpy) never become garbage: keep them out of the
        # collector's full passes, which would otherwise stall the data path for milliseconds
        gc.freeze()
        # last: the middleware's threads exist now
        self.realtime_priority = realtime_priority_parameter(
            self, "SCHED_FIFO priority of the node's threads (0 = off; 1..99 needs CAP_SYS_NICE)")
        self.get_logger().info(
            f"comparing {', '.join(c.key for c in self.channels)}"
            f"{'' if self.requested else ' where the data has them'} (offset {self.offset:g} s, tolerance "
            f"{self.tolerance if self.tolerance is not None else 'none'}, {self.interp}, first "
            f"{self.skip_before:g} s skipped)")

    # -- parameters
    def _set_positive(self, name: str, value: Any, allow_zero: bool = False) -> None:
        setattr(self, name, number_value(name, value, allow_zero=allow_zero))

    def _set_flag(self, name: str, value: Any) -> None:
        setattr(self, name, flag_value(name, value))

    def _set_path(self, name: str, value: Any) -> None:
        if not isinstance(value, str):
            raise NodeConfigError(f"parameter {name}={value!r}: must be a path")
        if value and not Path(value).parent.is_dir():
            raise NodeConfigError(f"parameter {name}: directory {Path(value).parent} does not exist")
        setattr(self, name, value)

    def _set_statistics_period(self, value: Any) -> None:
        self._set_positive("statistics_period", value)
        self._start_statistics_timers()

    def _start_statistics_timers(self) -> None:
        for timer in self._statistics_timers:
            self.destroy_timer(timer)
        steady = steady_clock()
        # one signal's lag per tick, so a lag scan never holds the executor for all signals at once
        self._statistics_timers = [
            self.create_timer(self.statistics_period, self._publish_statistics, clock=steady),
            self.create_timer(self.statistics_period / max(len(self.channels), 1), self._update_one_lag,
                              clock=steady)]

    def _watch_simulator(self) -> None:
        """The simulator's latched status: a pressure-driven one takes the rig pressures as its inputs."""
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import DurabilityPolicy

        spec = self.catalog.topic("sim", "status")
        qos = spec.qos.to_rclpy()
        qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
        qos.depth = 1
        self.create_subscription(DiagnosticArray, self.topic_name(spec.name), self._on_sim_status, qos)

    @property
    def inputs_not_compared(self) -> list[str]:
        return self.comparison.inputs_not_compared

    def _on_sim_status(self, msg) -> None:
        if self.inputs_not_compared or self.requested or not msg.status:
            return
        inputs = pressure_inputs({kv.key: kv.value for kv in msg.status[0].values}, self.channels)
        if not inputs:
            return
        self.comparison.inputs_not_compared = inputs
        self.get_logger().info(f"the simulator is pressure-driven: {', '.join(inputs)} are its inputs, not "
                               f"compared (as compare --simulate)")

    # -- set-up
    def _subscribe(self) -> None:
        for name, (topic, members, role) in self.comparison.topics().items():
            cls = required_message_class(topic.msg_type, name)
            decoder = raw_decoder(topic.msg_type, [signal for _, signal in members], cls)
            receive = self.comparison.receiver(name, members, role, decoder.decode)

            def callback(data: bytes, receive=receive) -> None:
                receive(data)
                self.activity += 1

            # raw: no message object per sample (the decoder reads stamp and values from the CDR bytes); taken
            # by the node itself every poll_period, not dispatched by the executor one message at a time
            self.create_raw_input(cls, self.topic_name(name), subscription_qos(topic.qos, self.qos_profile), callback)

    def _advertise(self, stats_spec: TopicSpec) -> None:
        from diagnostic_msgs.msg import DiagnosticArray

        from rclpy.qos import DurabilityPolicy

        stats_qos = stats_spec.qos.to_rclpy()
        stats_qos.durability = DurabilityPolicy.TRANSIENT_LOCAL     # a late joiner gets the latest values
        stats_qos.depth = 1
        self.stats_pub = self.create_publisher(DiagnosticArray, self.topic_name(stats_spec.name), stats_qos)
        self.stats_frame = stats_spec.frame_id
        for c in self.channels:
            cls = required_message_class(c.out_topic.msg_type, c.out_topic.name)
            c.publisher = self.create_publisher(cls, self.topic_name(c.out_topic.name), c.out_topic.qos.to_rclpy())
            c.encoder = RawEncoder(c.out_topic.msg_type, c.out_topic.frame_id, c.out_fields)
            batch_key = f"{c.key}_error_batch"
            if any(t.key == batch_key for t in self.catalog.topics("comparison")):
                spec = self.catalog.topic("comparison", batch_key)
                cls = required_message_class(spec.msg_type, spec.name)
                c.batch_publisher = self.create_publisher(cls, self.topic_name(spec.name), spec.qos.to_rclpy())
        self.batch_encoder = SampleBatchEncoder(BATCH_COLUMNS)

    # -- the data path
    def take_pending(self) -> int:
        """Take the messages that arrived (see ManagedNode.take_pending), then align what they and earlier
        ones bring if flush_period has passed since the last pass (a pass costs ~30 us per signal whatever
        its length, measured: batching passes is what lets the node keep up)."""
        taken = super().take_pending()
        if time.monotonic() >= self._next_flush:
            self._flush()
        return taken

    def _flush(self) -> None:
        self._next_flush = time.monotonic() + self.flush_period
        self.comparison.flush()

    def _publish_pair(self, c: Channel, pair: AlignedPair) -> None:
        """The aligned samples of one pass: a batch message, and one error message per sample (to topics with
        subscribers only: nobody listening, no work)."""
        batches = c.batch_publisher
        if self.publish_batches and batches is not None and batches.get_subscription_count() > 0:
            batches.publish(self.batch_encoder.encode(pair.t, pair.error, pair.sim, pair.rig))
        if self.publish_errors and c.publisher.get_subscription_count() > 0:
            publish, encode = c.publisher.publish, c.encoder.encode
            ns = np.rint(pair.t * 1e9).astype(np.int64).tolist()
            for k, error, sim, rig in zip(ns, pair.error.tolist(), pair.sim.tolist(), pair.rig.tolist()):
                publish(encode(k, error, sim, rig))

    # -- periodic outputs
    def _update_one_lag(self) -> None:
        self.comparison.update_one_lag(self.lag_window)

    def reported_channels(self) -> list[Channel]:
        return self.comparison.reported_channels()

    def _publish_statistics(self, final: bool = False) -> None:
        """When something changed since the last message (the latched last one holds otherwise); stamped with
        the latest rig stamp received, the session's time base."""
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        channels = self.reported_channels()
        marker = self.comparison.marker(final)
        if marker == self._published_marker:
            return
        self._published_marker = marker
        latest = self.comparison.latest_rig_stamp()
        array = DiagnosticArray()
        if math.isfinite(latest):
            stamp_ns = self._stamps.next(int(round(latest * 1e9)))
            array.header.stamp.sec, array.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        else:
            array.header.stamp = self.get_clock().now().to_msg()       # no rig sample yet
        array.header.frame_id = self.stats_frame
        # first a summary (also before any data: the node is there and says what it waits for), then one
        # status per compared signal only (a signal never compared has no statistics)
        compared = [c for c in channels if c.stats.count]
        summary = DiagnosticStatus(name=f"{self.get_name()}: compared", hardware_id=self.get_fully_qualified_name())
        summary.level = DiagnosticStatus.OK if compared or not (self.requested or final) else DiagnosticStatus.WARN
        summary.message = (f"{len(compared)} of {len(channels)} signals compared" if compared else
                           "nothing compared yet" if not final else "nothing compared")
        summary.values = [KeyValue(key="compared", value=",".join(c.key for c in compared)), *[
            KeyValue(key=f"not compared: {c.key}", value=self._missing_reason(c)) for c in channels if not c.stats.count]]
        if final:
            summary.values.append(KeyValue(key="final", value="true"))
        array.status.append(summary)
        for c in compared:
            status = DiagnosticStatus()
            status.name = f"{self.get_name()}: {c.key}"
            status.hardware_id = self.resolved_name(c.rig_topic.name)
            values = self._channel_values(c)
            if final:
                values["final"] = True
            status.level = DiagnosticStatus.OK
            status.message = f"rmse {c.stats.rmse:.6g} {c.rig_signal.unit}"
            status.values = [KeyValue(key=k, value=status_value(v)) for k, v in values.items()]
            array.status.append(status)
        self.stats_pub.publish(array)

    def _missing_reason(self, c: Channel) -> str:
        return self.comparison.missing_reason(c)

    def _channel_values(self, c: Channel) -> dict[str, Any]:
        return self.comparison.channel_values(c)

    def _check_types(self) -> None:
        problems = wrong_publisher_types(self, self._expected_types)
        if problems:
            self.finish(EXIT_USER_ERROR, "; ".join(problems))

    # -- the report
    def build_report(self) -> tuple[ComparisonReport, dict]:
        """The report of everything compared so far (final after `finish_alignment`)."""
        report, missing = self.comparison.build_report()
        extra = {"source": NODE_NAME, "messages": dict(self.messages), "missing": missing,
                 "present": [k for k in report.signals], "inputs_not_compared": list(self.inputs_not_compared),
                 "namespace": self.get_namespace(),
                 "latency_ms": self.latency.percentiles_ms(),
                 "report_window_s": self.report_window, "wall_time_s": time.monotonic() - self.started,
                 "warnings": list(self.warnings)}
        return report, extra

    def finish_alignment(self) -> None:
        """End of data: take what is buffered, then resolve every pending rig sample."""
        self.take_pending()
        self._flush()
        self.comparison.finish()

    def write_report(self) -> list[str]:
        from ..jsonio import to_json

        if not self.report_path and not self.csv_path:
            return []
        report, extra = self.build_report()
        written = []
        if self.report_path:
            data = report.to_dict()
            data.update(extra)
            text = to_json(data)
            write_text_atomic(self.report_path, lambda f: f.write(text + "\n"))
            written.append(self.report_path)
        if self.csv_path:
            if not report.pairs:
                self.get_logger().warning(f"no CSV written to {self.csv_path}: no aligned samples")
            else:
                try:
                    rows = report.write_csv(self.csv_path, rate=self.csv_rate or None)
                    written.append(f"{self.csv_path} ({rows} rows)")
                except DataError as exc:
                    self.get_logger().warning(f"no CSV written to {self.csv_path}: {exc}")
        return written

    def _on_write_report(self, request, response):
        try:
            self._flush()
            self._publish_statistics()
            written = self.write_report()
            response.success = bool(written)
            response.message = ("wrote " + ", ".join(written)) if written else "no report_path or csv_path set"
        except UserError as exc:
            response.success, response.message = False, str(exc)
        return response

    def close(self, interrupted: bool) -> None:
        self.finish_alignment()
        self._publish_statistics(final=True)
        self._wait_for_statistics_acks()
        log = self.get_logger()
        channels = self.reported_channels()
        if channels and not any(c.stats.count for c in channels):
            self.warn("nothing compared: " + "; ".join(f"{c.key}: {self._missing_reason(c)}" for c in channels))
        for c in channels:
            if not c.stats.count:
                log.info(f"{c.key}: not compared: {self._missing_reason(c)}")
                continue
            s = c.stats
            log.info(f"{c.key}: {s.count} compared of {c.rig_samples} rig samples, rmse {s.rmse:.6g} "
                     f"{c.rig_signal.unit} (dropped {c.dropped_outside + c.dropped_gap}, skipped {c.skipped})")
        for written in self.write_report():
            log.info(f"report: {written}")


    def _wait_for_statistics_acks(self) -> None:
        wait_for_acks(self, [self.stats_pub], 1.0)


def _warm_up() -> None:
    """Load what the first statistics update and lag scan would otherwise load mid-stream (the numba
    accumulator from its cache, scipy.signal: together about a second on first use)."""
    t = np.arange(64) * 1e-3
    ErrorStatistics().update(np.sin(t), t)
    estimate_lag(t, np.sin(40 * t), np.sin(40 * t + 0.1), 5e-3)


def main(args: Sequence[str] | None = None) -> int:
    # Fast DDS's default synchronous publication: sending a batch message in this thread (~20 us, measured)
    # costs less than waking its asynchronous sender thread for it, which took 0.6 s of CPU per 5 s of
    # 1x playback even for the ~1k batch messages/s (measured). RMW_FASTRTPS_PUBLICATION_MODE still wins.
    def factory(context):
        return ComparisonNode(context=context)

    return run_node(factory, args if args is not None else sys.argv, NODE_NAME, executor_kind="events",
                    doc=__doc__)


if __name__ == "__main__":
    sys.exit(main())
