"""The live comparison node at 1x playback of a session with 2 kHz rig sensors on 6 channels (plus the 1 kHz
simulation of the same 6 signals): 18k messages/s into the node.

One run per case of CASES: the error output the bench subscribes to, "batch" (the node's `_error_batch` topics,
one message per signal per alignment pass) or "sample" (the per-sample `_error` topics, 12k messages/s out of
the node), and the node's `realtime_priority` (SCHED_FIFO 10, or 0: ordinary scheduling, where the node waits
for time slices behind the player on a 2-core machine). The target's configuration is batch with SCHED_FIFO.

The session is a bag written here; it is played (from memory) by the bag_player's own timing loop
(nodes.bag_player.Playback) in this process, which notes the system time each rig message was sent; one
polling thread here takes the error messages with their middleware timestamps (when the node published each,
when it arrived). The node runs in its own process as `python -m shell_manipulator_sim.nodes.comparison`.
Printed: messages/s, dropped messages (sent vs processed by the node, from its report) and the latency
percentiles rig message sent -> error published, over every error of every channel. Target: 0 dropped,
p99 <= 10 ms.
"""
from __future__ import annotations

import gc
import json
import os
import shutil
import struct
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

DESCRIPTION = "comparison node keeps up with 1x playback: 6 channels at 2 kHz (drops, latency p50/p99)"
CHANNELS = (("hub_joint", "hub_angle"), ("piston", "piston_position"), ("pressure_rodless", "pressure_rodless"),
            ("pressure_rod", "pressure_rod"), ("strain_beam1", "strain_beam1"), ("strain_beam2", "strain_beam2"))
RIG_RATE, SIM_RATE = 2000.0, 1000.0
TOLERANCE = 3e-3
SKIP_BEFORE = 0.2
DOMAIN_ENV = "SHELL_MANIPULATOR_SIM_BENCH_DOMAIN"
# (error output the bench subscribes to, the node's realtime_priority): the node's _error_batch topics (one
# message per signal per pass) or its per-sample _error topics; SCHED_FIFO 10 or ordinary scheduling
CASES = (("batch", 10), ("batch", 0), ("sample", 10))


def _signal(key: str, t: np.ndarray, rng: np.random.Generator, noise: float) -> np.ndarray:
    scale = {"hub_angle": 0.3, "piston_position": 0.05, "pressure_rodless": 4e6, "pressure_rod": 2e6,
             "strain_beam1": 3e-4, "strain_beam2": 2e-4}[key]
    base = 5e6 if key.startswith("pressure") else 0.0
    shape = np.sin(2 * np.pi * 0.7 * t) + 0.3 * np.sin(2 * np.pi * 3.1 * t + 0.4)
    return base + scale * (shape + noise * rng.standard_normal(t.size))


def write_session(path: Path, duration: float, seed: int = 1) -> dict:
    from ..io.bags import Series, SignalBagWriter

    rng = np.random.default_rng(seed)
    t_rig = np.arange(1, int(duration * RIG_RATE) + 1) / RIG_RATE
    t_sim = np.arange(0, int(duration * SIM_RATE) + 1) / SIM_RATE
    series: dict[str, tuple] = {}
    with SignalBagWriter(path) as bag:
        for key, signal in CHANNELS:
            rig = _signal(signal, t_rig, rng, 0.02)
            sim = _signal(signal, t_sim - 0.003, rng, 0.0)     # the simulation leads the rig by 3 ms
            bag.write_topic("sim", key, t_sim, {signal: sim})
            bag.write_topic("rig", key, t_rig, {signal: rig})
            series[signal] = (Series(t_sim, sim), Series(t_rig, rig))
    return series


def _thread_cpu(pid: int) -> dict[str, float]:
    """CPU seconds (user + system) per thread name of a process (Linux /proc)."""
    out: dict[str, float] = {}
    tick = os.sysconf("SC_CLK_TCK")
    try:
        tasks = os.listdir(f"/proc/{pid}/task")
    except FileNotFoundError:
        return out
    for tid in tasks:
        try:
            with open(f"/proc/{pid}/task/{tid}/stat") as fh:
                text = fh.read()
        except FileNotFoundError:
            continue
        name = text[text.index("(") + 1:text.rindex(")")]
        fields = text[text.rindex(")") + 2:].split()
        out[name] = out.get(name, 0.0) + (int(fields[11]) + int(fields[12])) / tick
    return out


def run(quick: bool = False, rate: float = 1.0, node_params: dict | None = None,
        cases: tuple[tuple[str, int], ...] = CASES) -> dict:
    """One playback per case of CASES. `rate`: playback speed (1 = the target); `node_params`: extra
    comparison-node parameters (tuning runs)."""
    results = {}
    for output, priority in cases:
        params = {"realtime_priority": priority, **(node_params or {})}
        results[f"{output}_rt{priority}"] = measure(5.0 if quick else 20.0, rate, params, output)
    for name, result in results.items():
        ok = result["dropped_messages"] == 0 and result["publish_latency_ms_p99"] <= 10.0
        print(f"{name}: 0 dropped and p99 <= 10 ms -> {'met' if ok else 'NOT met'} (dropped "
              f"{result['dropped_messages']}, p99 {result['publish_latency_ms_p99']:.2f} ms)", flush=True)
    return results


def _batch_rows(data: bytes) -> np.ndarray:
    """The (n, 4) rows of a raw _error_batch message as the node writes it (live.cdr.SampleBatchEncoder):
    n = dim[0].size, at byte 20 after the "sample" label; the data are the trailing 4n float64."""
    rows = struct.unpack_from("<I", data, 20)[0]
    return np.frombuffer(data, "<f8", rows * 4, len(data) - rows * 32).reshape(rows, 4)


def measure(duration: float, rate: float, node_params: dict | None, output: str,
            attach: Callable[[int], tuple[Callable[[], dict], int]] | None = None) -> dict:
    """One playback of a `duration` s session; the bench subscribes to the `output` ("batch" or "sample")
    error topics of every channel. `attach(domain)`: starts more consumers (a live view) once the node runs and
    returns (a function that ends them and returns their numbers, kept under "attached"; how many subscribers
    they add to each played topic, which the playback then waits for)."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from .. import testing
    from ..compare import align
    from ..nodes._common import message_class
    from ..nodes.bag_player import Playback, iter_plan, plan_playback
    from ..topics import load_topics

    testing.enter_private_network()      # as root: nothing here can reach beyond loopback
    domain = int(os.environ.get(DOMAIN_ENV, "88"))
    testing.apply_ros_environment(domain)
    catalog = load_topics()
    work = Path(tempfile.mkdtemp(prefix="bench-comparison-"))
    node = None
    context = None
    detach = None
    attached: dict = {}
    try:
        started = time.perf_counter()
        series = write_session(work / "session", duration)
        print(f"session: {duration:g} s, 6 rig topics at {RIG_RATE:g} Hz + 6 sim topics at {SIM_RATE:g} Hz "
              f"(written in {time.perf_counter() - started:.1f} s)", flush=True)
        expected = {k: len(align(sim, rig, 0.0, TOLERANCE, skip_before=SKIP_BEFORE)) for k, (sim, rig) in series.items()}
        report_path = work / "report.json"
        node = testing.NodeProcess(
            ["-m", "shell_manipulator_sim.nodes.comparison", "--ros-args",
             "-p", f"signals:=[{','.join(s for _, s in CHANNELS)}]", "-p", f"tolerance:={TOLERANCE}",
             "-p", f"skip_before:={SKIP_BEFORE}", "-p", f"report_path:={report_path}",
             *[arg for k, v in (node_params or {}).items() for arg in ("-p", f"{k}:={v}")]], domain_id=domain)

        subscribers = 1
        if attach is not None:
            detach, extra = attach(domain)
            subscribers += extra
        context = rclpy.Context()
        rclpy.init(args=[], context=context, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
        bench = rclpy.create_node("comparison_bench", context=context)
        plan = plan_playback(work / "session", catalog)
        publishers = []
        rig_index: dict[int, str] = {}
        for i, topic in enumerate(plan.topics):
            spec = catalog.by_name(topic.name)
            publishers.append(bench.create_publisher(message_class(topic.msg_type), topic.name, spec.qos.to_rclpy()))
            if spec.namespace == "rig":
                rig_index[i] = next(s for s in spec.signals)
        # the error messages are taken straight from the subscriptions' queues by one polling thread (no
        # executor: this process also plays the session, and each callback dispatch would cost it CPU),
        # with the middleware's timestamps: when the node published each and when it reached this process
        received: dict[str, list[tuple[int, int, int]]] = {s: [] for _, s in CHANNELS}   # (stamp, source, received) ns
        subs = []
        for _, signal in CHANNELS:
            key = f"{signal}_error_batch" if output == "batch" else f"{signal}_error"
            out = catalog.topic("comparison", key)
            subs.append((bench.create_subscription(message_class(out.msg_type), out.name, lambda _: None,
                                                   out.qos.to_rclpy(), raw=True), received[signal]))
        stop_spin = threading.Event()
        message_counts = [[0] for _ in subs]

        def poll() -> None:
            takers = [(sub.handle.take_message, sub.msg_type, sink, count)
                      for (sub, sink), count in zip(subs, message_counts)]
            while not stop_spin.is_set() and context.ok():
                time.sleep(0.005)      # the latencies come from the middleware's stamps, not from this loop
                for take, msg_type, sink, count in takers:
                    while (item := take(msg_type, True)) is not None:
                        data, info = item
                        count[0] += 1
                        source, arrived = info["source_timestamp"], info["received_timestamp"]
                        if output == "batch":
                            rows = _batch_rows(data)
                            stamps = np.rint(rows[:, 0] * 1e9).astype(np.int64).tolist()
                            sink.extend((ns, source, arrived) for ns in stamps)
                        else:
                            sec, nanosec = struct.unpack_from("<iI", data, 4)
                            sink.append((sec * 1_000_000_000 + nanosec, source, arrived))

        poller = threading.Thread(target=poll, daemon=True)
        poller.start()
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline and not (all(p.get_subscription_count() >= subscribers for p in publishers)
                                                   and all(s.get_publisher_count() >= 1 for s, _ in subs)):
            time.sleep(0.01)
        if not all(p.get_subscription_count() >= subscribers for p in publishers):
            raise RuntimeError(f"the comparison node did not subscribe within 30 s:\n{node.output}")

        sent: dict[str, dict[int, int]] = {s: {} for _, s in CHANNELS}     # rig stamp -> system time sent [ns]
        sent_counts = {t.name: 0 for t in plan.topics}
        raw_publishers = [p.handle for p in publishers]

        def publish(index: int, data: bytes) -> None:
            raw_publishers[index].publish_raw(data)
            signal = rig_index.get(index)
            if signal is not None:
                sec, nanosec = struct.unpack_from("<iI", data, 4)
                sent[signal][sec * 1_000_000_000 + nanosec] = time.time_ns()
            sent_counts[plan.topics[index].name] += 1

        # from memory: reading the bag while playing would take CPU from the node on a small machine
        in_memory = list(iter_plan(plan, plan.start_ns))
        playback = Playback(plan, publish, rate=rate, source=lambda p, start: iter(in_memory))
        cpu_before, own_before = _thread_cpu(node.pid), _thread_cpu(os.getpid())
        gc.collect()
        gc.disable()     # a full collection over the growing sent/received tables would stall the player
        try:
            summary = playback.run()
        finally:
            gc.enable()
        cpu_after, own_after = _thread_cpu(node.pid), _thread_cpu(os.getpid())
        total_sent = sum(sent_counts.values())
        for pub in publishers:
            pub.wait_for_all_acked(rclpy.duration.Duration(seconds=10))
        want = sum(expected.values())
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline and sum(len(v) for v in received.values()) < want:
            time.sleep(0.02)
        node.stop()
        if detach is not None:
            attached, detach = detach(), None
        stop_spin.set()
        poller.join(timeout=2.0)
        if not report_path.is_file():
            raise RuntimeError(f"the comparison node wrote no report:\n{node.output}")
        report = json.loads(report_path.read_text())

        published, delivered = [], []
        for signal, items in received.items():
            table = sent[signal]
            for ns, source_ns, received_ns in items:
                if ns in table:
                    published.append(source_ns - table[ns])
                    delivered.append(received_ns - table[ns])
        pub = np.array(published) * 1e-6
        dlv = np.array(delivered) * 1e-6

        def pct(a, q):
            return float(np.percentile(a, q)) if a.size else float("nan")
        processed = sum(report["messages"].values())
        rig_processed = {k: report["signals"].get(k, {}).get("rig_samples", 0) for _, k in CHANNELS}
        rig_sent = {k: len(v) for k, v in sent.items()}
        errors_out = {k: report["signals"].get(k, {}).get("count", 0) for _, k in CHANNELS}
        errors_received = sum(len(v) for v in received.values())
        result = {
            "output": output, "rate": rate, "node_params": dict(node_params or {}),
            "duration_s": duration, "messages_sent": total_sent, "send_rate_msg_s": total_sent / summary.wall_s,
            "playback_wall_s": summary.wall_s, "messages_processed": processed,
            "dropped_messages": total_sent - processed,
            "rig_dropped": sum(rig_sent[k] - rig_processed[k] for k in rig_sent),
            "errors_expected": want, "errors_published": sum(errors_out.values()),
            "errors_received": errors_received, "error_messages_received": sum(count[0] for count in message_counts),
            # the target's measure: rig message published -> error published (middleware stamps, every channel)
            "publish_latency_ms_p50": pct(pub, 50), "publish_latency_ms_p90": pct(pub, 90),
            "publish_latency_ms_p99": pct(pub, 99),
            "publish_latency_ms_max": float(pub.max()) if pub.size else float("nan"),
            "delivery_latency_ms_p50": pct(dlv, 50), "delivery_latency_ms_p99": pct(dlv, 99),
            "player_lateness_ms_p99": summary.late_percentile(99) * 1e3,
            "node_latency_ms_p50": report.get("latency_ms", {}).get("p50"),
            "node_latency_ms_p99": report.get("latency_ms", {}).get("p99"),
            "node_latency_ms_max": report.get("latency_ms", {}).get("max"),
            "cpu_count": os.cpu_count(), "load_average_1min": os.getloadavg()[0], "attached": attached,
        }
        wall = summary.wall_s
        priority = (node_params or {}).get("realtime_priority", 0)
        print(f"[{output} output, realtime_priority {priority}, rate {rate:g}] sent {total_sent} messages in {wall:.2f} s "
              f"({result['send_rate_msg_s']:.0f} msg/s in, {result['error_messages_received'] / wall:.0f} error "
              f"messages/s back carrying {errors_received / wall:.0f} errors/s)")
        print(f"processed by the node: {processed} -> dropped {result['dropped_messages']} (rig samples dropped "
              f"{result['rig_dropped']}); errors expected {want}, published {result['errors_published']}, "
              f"received {errors_received}")
        print(f"latency rig message published -> error published: p50 {result['publish_latency_ms_p50']:.2f} ms, "
              f"p90 {result['publish_latency_ms_p90']:.2f} ms, p99 {result['publish_latency_ms_p99']:.2f} ms, "
              f"max {result['publish_latency_ms_max']:.2f} ms (target p99 <= 10 ms); -> error delivered to this "
              f"process: p50 {result['delivery_latency_ms_p50']:.2f} ms, p99 {result['delivery_latency_ms_p99']:.2f} "
              f"ms (player lateness p99 {result['player_lateness_ms_p99']:.2f} ms; load average "
              f"{result['load_average_1min']:.2f} on {result['cpu_count']} cores)", flush=True)
        print(f"inside the node (rig message received -> error published): p50 {result['node_latency_ms_p50']:.2f} ms, "
              f"p99 {result['node_latency_ms_p99']:.2f} ms, max {result['node_latency_ms_max']:.2f} ms", flush=True)
        short = {name: sent_counts[name] - report["messages"].get(name, 0) for name in sent_counts
                 if sent_counts[name] != report["messages"].get(name, 0)}
        if short:
            print("messages not processed by the node, per topic: "
                  + ", ".join(f"{name} {count}" for name, count in short.items()), flush=True)
        busy = {name: cpu_after.get(name, 0.0) - cpu_before.get(name, 0.0) for name in cpu_after}
        result["node_cpu_s"] = sum(busy.values())
        result["node_cpu_fraction"] = result["node_cpu_s"] / wall
        top = sorted(busy.items(), key=lambda kv: -kv[1])[:4]
        own = {name: own_after.get(name, 0.0) - own_before.get(name, 0.0) for name in own_after}
        result["bench_cpu_s"] = sum(own.values())
        own_top = sorted(own.items(), key=lambda kv: -kv[1])[:4]
        print(f"node CPU during playback: {result['node_cpu_s']:.2f} s in {wall:.2f} s "
              f"({', '.join(f'{n} {v:.2f} s' for n, v in top)}); this process (player + receiver): "
              f"{result['bench_cpu_s']:.2f} s ({', '.join(f'{n} {v:.2f} s' for n, v in own_top)})", flush=True)
        bench.destroy_node()
        plan.close()
        return result
    finally:
        if detach is not None:
            detach()
        if node is not None:
            node.close()
        if context is not None:
            rclpy.try_shutdown(context=context)
        shutil.rmtree(work, ignore_errors=True)
