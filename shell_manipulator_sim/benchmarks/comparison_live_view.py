"""The comparison node benchmark (benchmarks/comparison_node.py: 6 channels at 2 kHz, 1x, batch output,
SCHED_FIFO 10) twice in one run: without a live view, then with `live_view` attached and watched (a Foxglove
WebSocket client in this process subscribed to every channel of the shipped layout, as the app is when that
layout is open). Target: 0 dropped with the view, p99 (rig message published -> error published) within 20 %
of the figure without it.
"""
from __future__ import annotations

import json
import re
import threading
import time

DESCRIPTION = "comparison node with live_view attached and watched: drops and p99 against the same run without it"
CASE = ("batch", 10)
P99_MARGIN = 1.2


def layout_topics() -> list[str]:
    """Every topic the shipped layout shows (its series and diagnostics panels)."""
    from ..live.view_layout import LAYOUT_FILE
    from ..resources import layouts_dir

    text = (layouts_dir() / LAYOUT_FILE).read_text()
    found = re.findall(r'"(?:value|xValuePath|topicToRender)": "(/[^".]+)', text)
    return sorted(set(found))


class Watcher:
    """A Foxglove WebSocket client subscribed to `topics`, counting what it receives in a thread."""

    def __init__(self, port: int, topics: list[str]):
        import websocket

        self.ws = websocket.create_connection(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"],
                                              timeout=30.0)
        channels: dict[str, int] = {}
        while not set(topics) <= set(channels):
            frame = self.ws.recv()
            if isinstance(frame, str) and json.loads(frame)["op"] == "advertise":
                channels.update({c["topic"]: c["id"] for c in json.loads(frame)["channels"]})
        self.topics = topics
        self.counts = [0] * len(topics)
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": i, "channelId": channels[t]} for i, t in enumerate(topics)]}))
        self.ws.settimeout(0.5)
        self._stop = False
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        import websocket

        while not self._stop:
            try:
                frame = self.ws.recv()
            except websocket.WebSocketTimeoutException:
                continue
            except (websocket.WebSocketConnectionClosedException, OSError):
                return
            if isinstance(frame, bytes) and frame[:1] == b"\x01":
                self.counts[int.from_bytes(frame[1:5], "little")] += 1

    def close(self) -> dict[str, int]:
        self._stop = True
        self._thread.join(timeout=2.0)
        self.ws.close()
        return dict(zip(self.topics, self.counts))


def attach_live_view(domain: int):
    """Start live_view (port 0) and a watcher on the layout's topics; (detach, subscribers added per topic)."""
    from .. import testing
    from .comparison_node import _thread_cpu

    view = testing.NodeProcess(["-m", "shell_manipulator_sim.nodes.live_view", "--ros-args", "-p", "port:=0"],
                               domain_id=domain)
    url = re.compile(r"Foxglove WebSocket server on ws://127\.0\.0\.1:(\d+)")
    deadline = time.monotonic() + 60.0
    while not url.search(view.output):
        if time.monotonic() > deadline or not view.running():
            view.close()
            raise RuntimeError(f"live_view did not start:\n{view.output}")
        time.sleep(0.05)
    watcher = Watcher(int(url.search(view.output).group(1)), layout_topics())
    done: dict = {}

    def detach() -> dict:
        if done:
            return done
        counts = watcher.close()
        cpu = sum(_thread_cpu(view.pid).values())           # the view's CPU over its life
        view.stop()
        shown = re.search(r"(\d+) messages shown, (\d+) thinned", view.output)
        done.update({"frames_received": sum(counts.values()), "topics_watched": len(counts),
                     "view_messages_shown": int(shown.group(1)) if shown else None,
                     "view_messages_thinned": int(shown.group(2)) if shown else None,
                     "view_cpu_s": cpu, "view_exit_code": view.returncode})
        view.close()
        return done

    return detach, 1


def run(quick: bool = False) -> dict:
    from .comparison_node import measure

    duration = 5.0 if quick else 20.0
    output, priority = CASE
    params = {"realtime_priority": priority}
    results = {"without_live_view": measure(duration, 1.0, params, output),
               "with_live_view": measure(duration, 1.0, params, output, attach=attach_live_view)}
    base, view = results["without_live_view"], results["with_live_view"]
    ratio = view["publish_latency_ms_p99"] / base["publish_latency_ms_p99"]
    results["p99_ratio"] = ratio
    ok = view["dropped_messages"] == 0 and ratio <= P99_MARGIN
    print(f"with live_view (watched: {view['attached'].get('frames_received')} frames on "
          f"{view['attached'].get('topics_watched')} topics; the view's CPU {view['attached'].get('view_cpu_s', 0):.2f} s "
          f"in {view['playback_wall_s']:.2f} s of playback): dropped {view['dropped_messages']}, p99 "
          f"{view['publish_latency_ms_p99']:.2f} ms against {base['publish_latency_ms_p99']:.2f} ms without "
          f"(x{ratio:.2f}; target 0 dropped and <= x{P99_MARGIN:g}) -> {'met' if ok else 'NOT met'}", flush=True)
    return results
