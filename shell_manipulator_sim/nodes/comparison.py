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
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..compare import AlignedPair, ErrorStatistics, StreamingAligner, concatenate, estimate_lag
from ..compare.report import (AUTO_TOLERANCE_FACTOR, DEFAULT_MAX_LAG, DEFAULT_SKIP_BEFORE, ComparisonReport,
                              write_text_atomic)
from ..errors import DataError, UserError
from ..topics import SignalSpec, TopicCatalog, TopicSpec, load_topics
from ._common import (EXIT_USER_ERROR, ManagedNode, NodeConfigError, RawDecoder, RawEncoder, SampleBatchEncoder,
                      StampSequence, declare, positive, qos_profile_parameter, realtime_priority_parameter,
                      required_message_class, run_node, status_value, steady_clock, subscription_qos,
                      wrong_publisher_types)

NODE_NAME = "comparison"
AUTO_TOLERANCE_SAMPLES = 51          # sim samples whose median interval sets an "auto" tolerance
BATCH_COLUMNS = ("stamp_s", "error", "sim", "rig")   # the columns of the _error_batch messages
PRESSURE_INPUTS = ("pressure_rodless", "pressure_rod")  # the inputs of a pressure-driven simulation


def comparable_signals(catalog: TopicCatalog) -> list[str]:
    """Rig signals that have a sim signal and a comparison error topic (msg_configs order)."""
    return [k for k in catalog.signal_keys("rig")
            if catalog.has_signal("sim", k) and catalog.has_signal("comparison", f"{k}_error")]


def parse_tolerance(value: Any, where: str) -> float | str | None:
    if isinstance(value, str):
        low = value.strip().lower()
        if low == "auto":
            return "auto"
        if low in ("none", ""):
            return None
        try:
            value = float(low)
        except ValueError:
            raise NodeConfigError(f"{where}: give seconds, 'auto' or 'none'") from None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise NodeConfigError(f"{where}: give seconds, 'auto' or 'none'")
    value = float(value)
    if not (value >= 0 and math.isfinite(value)):
        raise NodeConfigError(f"{where}: must be a finite number >= 0")
    return value


class LatencyRing:
    """The latest receive -> publish delays [s] of aligned samples (a fixed ring), for percentiles."""

    def __init__(self, size: int = 1 << 18):
        self._data = np.zeros(size)
        self._n = 0

    def extend(self, delays: list) -> None:
        m = len(delays)
        if not m:
            return
        size = self._data.size
        start = self._n % size
        if m >= size:
            self._data[:] = delays[-size:]
        elif start + m <= size:
            self._data[start:start + m] = delays
        else:
            cut = size - start
            self._data[start:] = delays[:cut]
            self._data[:m - cut] = delays[cut:]
        self._n += m

    def percentiles_ms(self) -> dict[str, float]:
        data = self._data[:min(self._n, self._data.size)]
        if not data.size:
            return {"p50": math.nan, "p99": math.nan, "max": math.nan, "samples": 0}
        p50, p99 = np.percentile(data, [50, 99]) * 1e3
        return {"p50": float(p50), "p99": float(p99), "max": float(data.max() * 1e3), "samples": int(data.size)}


class SampleWindow:
    """The latest aligned samples (t, sim, rig) of one signal, at most `span` seconds, in growable arrays."""

    def __init__(self, span: float):
        self.span = span
        self._t = np.empty(4096)
        self._sim = np.empty(4096)
        self._rig = np.empty(4096)
        self._start = 0
        self._end = 0

    def __len__(self) -> int:
        return self._end - self._start

    def append(self, t: np.ndarray, sim: np.ndarray, rig: np.ndarray) -> None:
        n = t.size
        if not n:
            return
        if self._end + n > self._t.size:
            live = self._end - self._start
            size = self._t.size
            while live + n > size // 2:
                size *= 2
            for name in ("_t", "_sim", "_rig"):
                old = getattr(self, name)
                new = np.empty(size) if size != old.size else old
                new[:live] = old[self._start:self._end]
                setattr(self, name, new)
            self._start, self._end = 0, live
        self._t[self._end:self._end + n] = t
        self._sim[self._end:self._end + n] = sim
        self._rig[self._end:self._end + n] = rig
        self._end += n
        cut = self._t[self._end - 1] - self.span
        if self._t[self._start] < cut:
            self._start += int(np.searchsorted(self._t[self._start:self._end], cut, side="left"))

    def latest(self, seconds: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        start = self._start
        if seconds is not None and self._end > start:
            cut = self._t[self._end - 1] - seconds
            start += int(np.searchsorted(self._t[start:self._end], cut, side="left"))
        sl = slice(start, self._end)
        return self._t[sl].copy(), self._sim[sl].copy(), self._rig[sl].copy()

    def clear(self) -> None:
        self._start = self._end = 0


@dataclass
class Channel:
    """One compared signal: its topics, aligner, statistics and the samples received since the last flush."""

    key: str
    rig_topic: TopicSpec
    rig_signal: SignalSpec
    sim_topic: TopicSpec
    sim_signal: SignalSpec
    out_topic: TopicSpec
    out_fields: tuple[tuple[tuple[str, int | None], ...], ...]   # error, sim, rig paths in the message
    window: SampleWindow
    tolerance: float | None = None
    aligner: StreamingAligner | None = None
    stats: ErrorStatistics = field(default_factory=ErrorStatistics)
    sim_t: list = field(default_factory=list)
    sim_v: list = field(default_factory=list)
    rig_t: list = field(default_factory=list)
    rig_v: list = field(default_factory=list)
    last_sim: float = -math.inf
    last_rig: float = -math.inf
    rig_samples: int = 0
    sim_samples: int = 0
    nonfinite: int = 0
    jumps: int = 0
    received: deque = field(default_factory=deque)   # (rig stamp, receive time) until the sample is resolved
    dropped_outside: int = 0
    dropped_gap: int = 0
    skipped: int = 0
    t_start: float = math.nan
    t_end: float = math.nan
    lag_s: float = math.nan
    publisher: Any = None
    encoder: RawEncoder | None = None
    batch_publisher: Any = None        # None: msg_configs has no batch topic for this signal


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
        self.inputs_not_compared: list[str] = []     # set once a pressure-driven simulator is seen
        unknown = [k for k in keys if k not in available]
        if unknown:
            raise NodeConfigError(f"parameter signals: {', '.join(unknown)} cannot be compared "
                                  f"(comparable: {', '.join(available)})")
        self.channels: list[Channel] = []
        for key in keys:
            rig_topic, rig_signal = self.catalog.signal("rig", key)
            sim_topic, sim_signal = self.catalog.signal("sim", key)
            out_topic, err_signal = self.catalog.signal("comparison", f"{key}_error")
            _, sim_out = self.catalog.signal("comparison", f"{key}_sim")
            _, rig_out = self.catalog.signal("comparison", f"{key}_rig")
            channel = Channel(key, rig_topic, rig_signal, sim_topic, sim_signal, out_topic,
                              (err_signal.path, sim_out.path, rig_out.path), SampleWindow(self.report_window))
            if self.tolerance != "auto":
                channel.tolerance = self.tolerance
                channel.aligner = self._aligner(channel)
            self.channels.append(channel)

        self.messages: dict[str, int] = {}
        self._next_flush = 0.0
        self.latency = LatencyRing()
        _warm_up()          # before subscribing: publishers that see us may start right away
        self._subscribe()
        self._advertise(stats_spec)
        # graph checks on the steady clock: with use_sim_time they must go on when /clock stops. Alignment
        # passes need no timer: take_pending runs one when flush_period has passed, data or not
        # statistics, lag and graph checks on the steady clock: with use_sim_time they must go on when /clock
        # stops (the last statistics carry the final values)
        self._stamps = StampSequence()
        self._published_marker: tuple | None = None
        self._lag_next = 0
        self._statistics_timers: list[Any] = []
        self._start_statistics_timers()
        steady = steady_clock()
        self._expected_types = {self.resolved_name(c.rig_topic.name): c.rig_topic.msg_type for c in self.channels}
        self._expected_types.update({self.resolved_name(c.sim_topic.name): c.sim_topic.msg_type
                                     for c in self.channels})
        self._first_rig = math.inf
        self._first_sim = math.inf
        self._late_start_warned = False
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
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise NodeConfigError(f"parameter {name}={value!r}: must be a number")
        setattr(self, name, positive(self, name, value, allow_zero=allow_zero))

    def _set_flag(self, name: str, value: Any) -> None:
        if not isinstance(value, bool):
            raise NodeConfigError(f"parameter {name}={value!r}: must be true or false")
        setattr(self, name, value)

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

    def _on_sim_status(self, msg) -> None:
        if self.inputs_not_compared or self.requested or not msg.status:
            return
        values = {kv.key: kv.value for kv in msg.status[0].values}
        if values.get("drive_mode") != "pressure":
            return
        inputs = [c.key for c in self.channels if c.key in PRESSURE_INPUTS]
        if not inputs:
            return
        self.inputs_not_compared = inputs
        self.get_logger().info(f"the simulator is pressure-driven: {', '.join(inputs)} are its inputs, not "
                               f"compared (as compare --simulate)")

    # -- set-up
    def _aligner(self, channel: Channel) -> StreamingAligner:
        return StreamingAligner(offset=self.offset, tolerance=channel.tolerance, interp=self.interp,
                                skip_before=self.skip_before, sim_label=channel.sim_topic.name,
                                rig_label=channel.rig_topic.name)

    def _subscribe(self) -> None:
        by_topic: dict[str, tuple[TopicSpec, list[tuple[Channel, SignalSpec]], str]] = {}
        for c in self.channels:
            for role, topic, signal in (("rig", c.rig_topic, c.rig_signal), ("sim", c.sim_topic, c.sim_signal)):
                by_topic.setdefault(topic.name, (topic, [], role))[1].append((c, signal))
        for name, (topic, members, role) in by_topic.items():
            cls = required_message_class(topic.msg_type, name)
            self.messages[name] = 0
            decoder = RawDecoder(topic.msg_type, [signal for _, signal in members], cls)
            # raw: no message object per sample (the decoder reads stamp and values from the CDR bytes); taken
            # by the node itself every poll_period, not dispatched by the executor one message at a time
            self.create_raw_input(cls, self.topic_name(name), subscription_qos(topic.qos, self.qos_profile),
                                  self._callback_for(name, members, role, decoder))

    def _callback_for(self, name: str, members: list[tuple[Channel, SignalSpec]], role: str, decoder: RawDecoder):
        counts = self.messages
        is_rig = role == "rig"
        targets = [(channel, channel.rig_t if is_rig else channel.sim_t, channel.rig_v if is_rig else channel.sim_v)
                   for channel, _ in members]
        decode = decoder.decode
        isinf = math.isinf
        clock = time.monotonic

        def callback(data: bytes) -> None:
            t, values = decode(data)
            now = clock()
            for (channel, target_t, target_v), value in zip(targets, values):
                if value != value:          # nan: a sequence without this field (io.bags drops it too)
                    continue
                if isinf(value):
                    channel.nonfinite += 1
                    continue
                target_t.append(t)
                target_v.append(value)
                if is_rig:
                    channel.rig_samples += 1
                    channel.received.append((t, now))
                else:
                    channel.sim_samples += 1
            counts[name] += 1
            self.activity += 1

        return callback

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
        for c in self.channels:
            if c.sim_t or c.rig_t:
                self._flush_channel(c)

    def _flush_channel(self, c: Channel) -> None:
        if c.rig_t and c.rig_t[0] < self._first_rig:
            self._first_rig = c.rig_t[0]
        if c.sim_t and c.sim_t[0] < self._first_sim:
            self._first_sim = c.sim_t[0]
            self._check_late_start()
        if c.aligner is None:
            # "auto" tolerance: hold everything until the sim sample interval is known
            if len(c.sim_t) < AUTO_TOLERANCE_SAMPLES:
                return
            self._start_auto(c)
        sim_t, sim_v, rig_t, rig_v = c.sim_t[:], c.sim_v[:], c.rig_t[:], c.rig_v[:]
        del c.sim_t[:], c.sim_v[:], c.rig_t[:], c.rig_v[:]
        # a stamp going back restarts the alignment: feed up to the jump, restart, feed the rest
        while sim_t or rig_t:
            i = _monotone_length(sim_t, c.last_sim, strict=True)
            j = _monotone_length(rig_t, c.last_rig, strict=False)
            pieces = []
            if i:
                pieces.append(c.aligner.add_sim(sim_t[:i], sim_v[:i]))
                c.last_sim = sim_t[i - 1]
            if j:
                pieces.append(c.aligner.add_rig(rig_t[:j], rig_v[:j]))
                c.last_rig = rig_t[j - 1]
            # one emit per flush (the rig samples add_sim resolves precede those add_rig resolves)
            pieces = [p for p in pieces if len(p) or p.dropped or p.skipped]
            if pieces:
                self._emit(c, pieces[0] if len(pieces) == 1 else concatenate(pieces))
            sim_t, sim_v, rig_t, rig_v = sim_t[i:], sim_v[i:], rig_t[j:], rig_v[j:]
            if sim_t or rig_t:
                self._restart(c, sim_t[0] if sim_t else None, rig_t[0] if rig_t else None)

    def _check_late_start(self) -> None:
        """The simulation started well after the rig session (the simulator joined late): say so once."""
        late = self._first_sim + self.offset - self._first_rig
        if self._late_start_warned or not math.isfinite(late) or late <= self.skip_before:
            return
        self._late_start_warned = True
        self.get_logger().warning(
            f"the simulation starts at {self._first_sim + self.offset:.6f} s, {late:.3f} s after the first rig "
            f"sample ({self._first_rig:.6f} s): only what follows is compared, and a model started from rest "
            f"in a moving session is not comparable (start the simulator before the session)")

    def _start_auto(self, c: Channel) -> None:
        steps = np.diff(np.asarray(c.sim_t[:AUTO_TOLERANCE_SAMPLES], dtype=float))
        c.tolerance = (AUTO_TOLERANCE_FACTOR * float(np.median(steps))
                       if steps.size and np.all(steps > 0) else None)
        c.aligner = self._aligner(c)

    def _restart(self, c: Channel, sim_at: float | None, rig_at: float | None) -> None:
        which = []
        if sim_at is not None:
            which.append(f"{c.sim_topic.name} {c.last_sim:.6f} -> {sim_at:.6f} s")
        if rig_at is not None:
            which.append(f"{c.rig_topic.name} {c.last_rig:.6f} -> {rig_at:.6f} s")
        self.get_logger().warning(f"{c.key}: stamps went back ({'; '.join(which)}): alignment restarted, "
                                  f"statistics kept")
        self._emit(c, c.aligner.finish())
        c.aligner.reset()
        c.received.clear()
        c.last_sim = c.last_rig = -math.inf
        c.jumps += 1

    def _emit(self, c: Channel, pair: AlignedPair) -> None:
        c.dropped_outside += pair.dropped_outside
        c.dropped_gap += pair.dropped_gap
        c.skipped += pair.skipped
        n = len(pair)
        if not n:
            return
        c.stats.update(pair.error, pair.t)
        c.window.append(pair.t, pair.sim, pair.rig)
        if c.t_start != c.t_start:
            c.t_start = float(pair.t[0])
        c.t_end = float(pair.t[-1])
        stamps = pair.t.tolist()
        batches = c.batch_publisher
        if self.publish_batches and batches is not None and batches.get_subscription_count() > 0:
            batches.publish(self.batch_encoder.encode(pair.t, pair.error, pair.sim, pair.rig))
        if self.publish_errors and c.publisher.get_subscription_count() > 0:   # nobody listening: no work
            publish, encode = c.publisher.publish, c.encoder.encode
            ns = np.rint(pair.t * 1e9).astype(np.int64).tolist()
            for k, error, sim, rig in zip(ns, pair.error.tolist(), pair.sim.tolist(), pair.rig.tolist()):
                publish(encode(k, error, sim, rig))
        # receive -> publish latency of these samples (rig samples resolve in order; dropped ones are passed)
        now = time.monotonic()
        received, delays = c.received, []
        for t in stamps:
            while received and received[0][0] < t:
                received.popleft()
            if received and received[0][0] == t:
                delays.append(now - received.popleft()[1])
        self.latency.extend(delays)

    # -- periodic outputs
    def _update_one_lag(self) -> None:
        if not self.channels:
            return
        c = self.channels[self._lag_next % len(self.channels)]
        self._lag_next += 1
        t, sim, rig = c.window.latest(self.lag_window)
        if t.size >= 8:
            c.lag_s = estimate_lag(t, sim, rig, self.max_lag)

    def reported_channels(self) -> list[Channel]:
        return [c for c in self.channels if c.key not in self.inputs_not_compared]

    def _publish_statistics(self, final: bool = False) -> None:
        """When something changed since the last message (the latched last one holds otherwise); stamped with
        the latest rig stamp received, the session's time base."""
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        channels = self.reported_channels()
        if not any(c.rig_samples for c in self.channels) and not final:
            return                      # no session time yet: the statistics begin with the rig data
        marker = tuple((c.stats.count, c.rig_samples, c.sim_samples, c.dropped_outside + c.dropped_gap, c.lag_s)
                       for c in channels) + (final,)
        if marker == self._published_marker:
            return
        self._published_marker = marker
        # the latest rig stamp: aligned (last_rig) or still waiting for the simulation (rig_t)
        latest = max([c.last_rig for c in self.channels] + [c.rig_t[-1] for c in self.channels if c.rig_t])
        array = DiagnosticArray()
        if math.isfinite(latest):
            stamp_ns = self._stamps.next(int(round(latest * 1e9)))
            array.header.stamp.sec, array.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        else:
            array.header.stamp = self.get_clock().now().to_msg()       # no rig sample yet
        array.header.frame_id = self.stats_frame
        for c in channels:
            status = DiagnosticStatus()
            status.name = f"{self.get_name()}: {c.key}"
            status.hardware_id = self.resolved_name(c.rig_topic.name)
            values = self._channel_values(c)
            if final:
                values["final"] = True
            if c.stats.count:
                status.level = DiagnosticStatus.OK
                status.message = f"rmse {c.stats.rmse:.6g} {c.rig_signal.unit}"
            else:
                # a default signal the data does not carry is no fault; a requested one is
                status.level = DiagnosticStatus.WARN if self.requested else DiagnosticStatus.OK
                status.message = self._missing_reason(c)
            status.values = [KeyValue(key=k, value=status_value(v)) for k, v in values.items()]
            array.status.append(status)
        self.stats_pub.publish(array)

    def _missing_reason(self, c: Channel) -> str:
        """Why a channel has no compared sample, naming the topic and the field."""
        for role, topic, signal, samples in (("rig", c.rig_topic, c.rig_signal, c.rig_samples),
                                             ("sim", c.sim_topic, c.sim_signal, c.sim_samples)):
            if samples:
                continue
            name = self.resolved_name(topic.name)
            count = self.messages.get(topic.name, 0)
            if not count:
                return f"no messages on {name}"
            return f"{name}: {count} messages, none with {c.key} ({signal.field})"
        if c.aligner is None or c.stats.count == 0 and not (c.dropped_outside or c.dropped_gap or c.skipped):
            return "no aligned samples yet"
        return (f"no aligned samples ({c.dropped_outside} rig samples outside the simulated span, "
                f"{c.dropped_gap} in sim gaps, {c.skipped} skipped)")

    def _channel_values(self, c: Channel) -> dict[str, Any]:
        out: dict[str, Any] = dict(c.stats.as_dict())
        out.update(lag_s=c.lag_s, unit=c.rig_signal.unit, rig_samples=c.rig_samples, sim_samples=c.sim_samples,
                   dropped_outside=c.dropped_outside, dropped_gap=c.dropped_gap, skipped=c.skipped,
                   pending=(c.aligner.pending if c.aligner is not None else 0) + len(c.rig_t),
                   nonfinite=c.nonfinite, jumps=c.jumps, offset_s=self.offset,
                   tolerance_s=c.tolerance if c.tolerance is not None else math.nan)
        return out

    def _check_types(self) -> None:
        problems = wrong_publisher_types(self, self._expected_types)
        if problems:
            self.finish(EXIT_USER_ERROR, "; ".join(problems))

    # -- the report
    def build_report(self) -> tuple[ComparisonReport, dict]:
        """The report of everything compared so far (final after `finish_alignment`)."""
        report = ComparisonReport(signals={}, offset=self.offset, offset_source="given", interp=self.interp,
                                  skip_before=self.skip_before, max_lag=self.max_lag)
        missing: dict[str, str] = {}
        for c in self.reported_channels():
            if not c.stats.count:
                missing[c.key] = self._missing_reason(c)
                continue
            t, sim, rig = c.window.latest()
            lag = estimate_lag(t, sim, rig, self.max_lag)
            entry = dict(c.stats.as_dict())
            interval = float(np.median(np.diff(t))) if t.size > 1 else 0.0
            entry.update(lag_s=lag, lag_at_bound=bool(math.isfinite(lag) and abs(lag) >= self.max_lag - interval),
                         unit=c.rig_signal.unit, tolerance_s=c.tolerance, dropped_outside=c.dropped_outside,
                         dropped_gap=c.dropped_gap, skipped=c.skipped, rig_samples=c.rig_samples,
                         t_start=c.t_start, t_end=c.t_end, sim_samples=c.sim_samples,
                         pending=c.aligner.pending if c.aligner is not None else len(c.rig_t),
                         nonfinite=c.nonfinite, jumps=c.jumps,
                         window_t_start=float(t[0]) if t.size else math.nan, window_samples=int(t.size))
            report.signals[c.key] = entry
            report.pairs[c.key] = AlignedPair(t, sim, rig, sim - rig, self.offset)
            report.statistics[c.key] = c.stats
            report.units[c.key] = c.rig_signal.unit
        extra = {"source": NODE_NAME, "messages": dict(self.messages), "missing": missing,
                 "present": [k for k in report.signals], "inputs_not_compared": list(self.inputs_not_compared),
                 "namespace": self.get_namespace(),
                 "latency_ms": self.latency.percentiles_ms(),
                 "report_window_s": self.report_window, "wall_time_s": time.monotonic() - self.started}
        return report, extra

    def finish_alignment(self) -> None:
        """End of data: take what is buffered, then resolve every pending rig sample."""
        self.take_pending()
        self._flush()
        for c in self.channels:
            if c.aligner is None and (c.sim_t or c.rig_t):
                self._start_auto(c)   # fewer sim samples than "auto" wants: use what there is
                self._flush_channel(c)
            if c.aligner is not None:
                self._emit(c, c.aligner.finish())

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
        for c in self.reported_channels():
            if not c.stats.count:
                log.info(f"{c.key}: not compared: {self._missing_reason(c)}")
                continue
            s = c.stats
            log.info(f"{c.key}: {s.count} compared of {c.rig_samples} rig samples, rmse {s.rmse:.6g} "
                     f"{c.rig_signal.unit} (dropped {c.dropped_outside + c.dropped_gap}, skipped {c.skipped})")
        for written in self.write_report():
            log.info(f"report: {written}")


    def _wait_for_statistics_acks(self) -> None:
        from ._common import wait_for_acks

        wait_for_acks(self, [self.stats_pub], 1.0)


def _warm_up() -> None:
    """Load what the first statistics update and lag scan would otherwise load mid-stream (the numba
    accumulator from its cache, scipy.signal: together about a second on first use)."""
    t = np.arange(64) * 1e-3
    ErrorStatistics().update(np.sin(t), t)
    estimate_lag(t, np.sin(40 * t), np.sin(40 * t + 0.1), 5e-3)


def _monotone_length(stamps: list, last: float, strict: bool) -> int:
    """How many leading stamps continue `last` without going back (strict: without repeating either)."""
    prev = last
    for i, t in enumerate(stamps):
        if t < prev or (strict and t == prev):
            return i
        prev = t
    return len(stamps)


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
