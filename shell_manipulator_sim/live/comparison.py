"""The live comparison without ROS: the compared signals (Channel: topics, aligner, statistics, the samples
received since the last pass), the received samples decoded into them, the alignment passes (the compare
core's StreamingAligner; a stamp going back restarts a signal's alignment), the statistics, lag and latency
that follow, and the report in the format of `shell-manipulator compare --json`."""
from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..compare import AlignedPair, ErrorStatistics, StreamingAligner, concatenate, estimate_lag
from ..compare.report import AUTO_TOLERANCE_FACTOR, ComparisonReport
from ..topics import SignalSpec, TopicCatalog, TopicSpec
from .cdr import RawEncoder
from .pairing import monotone_length

AUTO_TOLERANCE_SAMPLES = 51          # sim samples whose median interval sets an "auto" tolerance
PRESSURE_INPUTS = ("pressure_rodless", "pressure_rod")  # the inputs of a pressure-driven simulation


def comparable_signals(catalog: TopicCatalog) -> list[str]:
    """Rig signals that have a sim signal and a comparison error topic (msg_configs order)."""
    return [k for k in catalog.signal_keys("rig")
            if catalog.has_signal("sim", k) and catalog.has_signal("comparison", f"{k}_error")]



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



def make_channel(catalog: TopicCatalog, key: str, report_window: float) -> Channel:
    """The Channel of a comparable signal: its rig, sim and comparison topics from msg_configs."""
    rig_topic, rig_signal = catalog.signal("rig", key)
    sim_topic, sim_signal = catalog.signal("sim", key)
    out_topic, err_signal = catalog.signal("comparison", f"{key}_error")
    _, sim_out = catalog.signal("comparison", f"{key}_sim")
    _, rig_out = catalog.signal("comparison", f"{key}_rig")
    return Channel(key, rig_topic, rig_signal, sim_topic, sim_signal, out_topic,
                   (err_signal.path, sim_out.path, rig_out.path), SampleWindow(report_window))


def pressure_inputs(status_values: dict[str, str], channels: list[Channel]) -> list[str]:
    """The compared signals that drive the simulator whose /sim/status values these are (none unless it
    is pressure-driven): its inputs, not compared (as compare --simulate)."""
    if status_values.get("drive_mode") != "pressure":
        return []
    return [c.key for c in channels if c.key in PRESSURE_INPUTS]


class LiveComparison:
    """The channels of a live comparison fed with received samples, aligned in passes.

    `publish(channel, pair)` is called with the aligned samples of each pass (before their latency is
    taken); `warn(text)` with a stamp that went back and a simulation that started late; `resolve(name)`
    gives a msg_configs topic name as the node sees it (its namespace), for the texts."""

    def __init__(self, channels: list[Channel], *, offset: float, tolerance: float | str | None, interp: str,
                 skip_before: float, max_lag: float, publish: Callable[[Channel, AlignedPair], None],
                 warn: Callable[[str], None], resolve: Callable[[str], str] = str,
                 clock: Callable[[], float] = time.monotonic):
        self.channels = channels
        self.offset, self.tolerance, self.interp = offset, tolerance, interp
        self.skip_before, self.max_lag = skip_before, max_lag
        self.publish, self.warn, self.resolve, self.clock = publish, warn, resolve, clock
        self.messages: dict[str, int] = {}
        self.latency = LatencyRing()
        self.inputs_not_compared: list[str] = []     # set once a pressure-driven simulator is seen
        self._first_rig = math.inf
        self._first_sim = math.inf
        self._late_start_warned = False
        self._lag_next = 0
        for c in channels:
            if tolerance != "auto":
                c.tolerance = tolerance
                c.aligner = self.aligner(c)

    def aligner(self, channel: Channel) -> StreamingAligner:
        return StreamingAligner(offset=self.offset, tolerance=channel.tolerance, interp=self.interp,
                                skip_before=self.skip_before, sim_label=channel.sim_topic.name,
                                rig_label=channel.rig_topic.name)

    def topics(self) -> dict[str, tuple[TopicSpec, list[tuple[Channel, SignalSpec]], str]]:
        """topic name -> (spec, the channels and signals it carries, 'rig' or 'sim')."""
        by_topic: dict[str, tuple[TopicSpec, list[tuple[Channel, SignalSpec]], str]] = {}
        for c in self.channels:
            for role, topic, signal in (("rig", c.rig_topic, c.rig_signal), ("sim", c.sim_topic, c.sim_signal)):
                by_topic.setdefault(topic.name, (topic, [], role))[1].append((c, signal))
        return by_topic

    def receiver(self, name: str, members: list[tuple[Channel, SignalSpec]], role: str,
                 decode: Callable[[bytes], tuple[float, list[float]]]) -> Callable[[bytes], None]:
        """bytes of one message on topic `name` -> its samples appended to the channels it carries (nan: a
        sequence without the field, skipped as io.bags does; +-inf counted and dropped)."""
        counts = self.messages
        counts.setdefault(name, 0)
        is_rig = role == "rig"
        targets = [(channel, channel.rig_t if is_rig else channel.sim_t, channel.rig_v if is_rig else channel.sim_v)
                   for channel, _ in members]
        isinf = math.isinf
        clock = self.clock

        def receive(data: bytes) -> None:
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

        return receive

    # -- alignment passes
    def flush(self) -> None:
        for c in self.channels:
            if c.sim_t or c.rig_t:
                self.flush_channel(c)

    def flush_channel(self, c: Channel) -> None:
        if c.rig_t and c.rig_t[0] < self._first_rig:
            self._first_rig = c.rig_t[0]
        if c.sim_t and c.sim_t[0] < self._first_sim:
            self._first_sim = c.sim_t[0]
            self._check_late_start()
        if c.aligner is None:
            # "auto" tolerance: hold everything until the sim sample interval is known
            if len(c.sim_t) < AUTO_TOLERANCE_SAMPLES:
                return
            self.start_auto(c)
        sim_t, sim_v, rig_t, rig_v = c.sim_t[:], c.sim_v[:], c.rig_t[:], c.rig_v[:]
        del c.sim_t[:], c.sim_v[:], c.rig_t[:], c.rig_v[:]
        # a stamp going back restarts the alignment: feed up to the jump, restart, feed the rest
        while sim_t or rig_t:
            i = monotone_length(sim_t, c.last_sim, strict=True)
            j = monotone_length(rig_t, c.last_rig, strict=False)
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
                self.emit(c, pieces[0] if len(pieces) == 1 else concatenate(pieces))
            sim_t, sim_v, rig_t, rig_v = sim_t[i:], sim_v[i:], rig_t[j:], rig_v[j:]
            if sim_t or rig_t:
                self.restart(c, sim_t[0] if sim_t else None, rig_t[0] if rig_t else None)

    def _check_late_start(self) -> None:
        """The simulation started well after the rig session (the simulator joined late): say so once."""
        late = self._first_sim + self.offset - self._first_rig
        if self._late_start_warned or not math.isfinite(late) or late <= self.skip_before:
            return
        self._late_start_warned = True
        self.warn(f"the simulation starts at {self._first_sim + self.offset:.6f} s, {late:.3f} s after the first "
                  f"rig sample ({self._first_rig:.6f} s): only what follows is compared, and a model started "
                  f"from rest in a moving session is not comparable (start the simulator before the session)")

    def start_auto(self, c: Channel) -> None:
        steps = np.diff(np.asarray(c.sim_t[:AUTO_TOLERANCE_SAMPLES], dtype=float))
        c.tolerance = (AUTO_TOLERANCE_FACTOR * float(np.median(steps))
                       if steps.size and np.all(steps > 0) else None)
        c.aligner = self.aligner(c)

    def restart(self, c: Channel, sim_at: float | None, rig_at: float | None) -> None:
        which = []
        if sim_at is not None:
            which.append(f"{c.sim_topic.name} {c.last_sim:.6f} -> {sim_at:.6f} s")
        if rig_at is not None:
            which.append(f"{c.rig_topic.name} {c.last_rig:.6f} -> {rig_at:.6f} s")
        self.warn(f"{c.key}: stamps went back ({'; '.join(which)}): alignment restarted, statistics kept")
        self.emit(c, c.aligner.finish())
        c.aligner.reset()
        c.received.clear()
        c.last_sim = c.last_rig = -math.inf
        c.jumps += 1

    def emit(self, c: Channel, pair: AlignedPair) -> None:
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
        self.publish(c, pair)
        # receive -> publish latency of these samples (rig samples resolve in order; dropped ones are passed)
        now = self.clock()
        received, delays = c.received, []
        for t in stamps:
            while received and received[0][0] < t:
                received.popleft()
            if received and received[0][0] == t:
                delays.append(now - received.popleft()[1])
        self.latency.extend(delays)

    def finish(self) -> None:
        """End of data (after the last pass): resolve every pending rig sample."""
        for c in self.channels:
            if c.aligner is None and (c.sim_t or c.rig_t):
                self.start_auto(c)   # fewer sim samples than "auto" wants: use what there is
                self.flush_channel(c)
            if c.aligner is not None:
                self.emit(c, c.aligner.finish())

    # -- what is reported
    def update_one_lag(self, lag_window: float) -> None:
        """The lag of one signal over its latest `lag_window` s (the next signal on the next call)."""
        if not self.channels:
            return
        c = self.channels[self._lag_next % len(self.channels)]
        self._lag_next += 1
        t, sim, rig = c.window.latest(lag_window)
        if t.size >= 8:
            c.lag_s = estimate_lag(t, sim, rig, self.max_lag)

    def reported_channels(self) -> list[Channel]:
        return [c for c in self.channels if c.key not in self.inputs_not_compared]

    def has_rig_data(self) -> bool:
        return any(c.rig_samples for c in self.channels)

    def marker(self, final: bool) -> tuple:
        """What the statistics show: a statistics message with the same marker as the last says nothing new."""
        return tuple((c.stats.count, c.rig_samples, c.sim_samples, c.dropped_outside + c.dropped_gap, c.lag_s)
                     for c in self.reported_channels()) + (final,)

    def latest_rig_stamp(self) -> float:
        """The latest rig stamp received: aligned (last_rig) or still waiting for the simulation (rig_t)."""
        return max([c.last_rig for c in self.channels] + [c.rig_t[-1] for c in self.channels if c.rig_t])

    def missing_reason(self, c: Channel) -> str:
        """Why a channel has no compared sample, naming the topic and the field."""
        for role, topic, signal, samples in (("rig", c.rig_topic, c.rig_signal, c.rig_samples),
                                             ("sim", c.sim_topic, c.sim_signal, c.sim_samples)):
            if samples:
                continue
            name = self.resolve(topic.name)
            count = self.messages.get(topic.name, 0)
            if not count:
                return f"no messages on {name}"
            return f"{name}: {count} messages, none with {c.key} ({signal.field})"
        if c.aligner is None or c.stats.count == 0 and not (c.dropped_outside or c.dropped_gap or c.skipped):
            return "no aligned samples yet"
        return (f"no aligned samples ({c.dropped_outside} rig samples outside the simulated span, "
                f"{c.dropped_gap} in sim gaps, {c.skipped} skipped)")

    def channel_values(self, c: Channel) -> dict[str, Any]:
        out: dict[str, Any] = dict(c.stats.as_dict())
        out.update(lag_s=c.lag_s, unit=c.rig_signal.unit, rig_samples=c.rig_samples, sim_samples=c.sim_samples,
                   dropped_outside=c.dropped_outside, dropped_gap=c.dropped_gap, skipped=c.skipped,
                   pending=(c.aligner.pending if c.aligner is not None else 0) + len(c.rig_t),
                   nonfinite=c.nonfinite, jumps=c.jumps, offset_s=self.offset,
                   tolerance_s=c.tolerance if c.tolerance is not None else math.nan)
        return out

    def build_report(self) -> tuple[ComparisonReport, dict[str, str]]:
        """The report of everything compared so far (final after `finish`), and why each other signal is
        missing."""
        report = ComparisonReport(signals={}, offset=self.offset, offset_source="given", interp=self.interp,
                                  skip_before=self.skip_before, max_lag=self.max_lag)
        missing: dict[str, str] = {}
        for c in self.reported_channels():
            if not c.stats.count:
                missing[c.key] = self.missing_reason(c)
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
        return report, missing
