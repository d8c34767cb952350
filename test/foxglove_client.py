"""A plain WebSocket client of the Foxglove WebSocket protocol (websocket-client, subprotocol foxglove.sdk.v1),
as far as a viewer needs it: the advertised channels, subscriptions, and the message data received per topic.
A thread reads every frame as it comes (the server drops the oldest data of a client that does not read)."""
from __future__ import annotations

import json
import struct
import threading
import time

import websocket


class FoxgloveClient:
    def __init__(self, port: int, host: str = "127.0.0.1", timeout: float = 20.0):
        self.ws = websocket.create_connection(f"ws://{host}:{port}", subprotocols=["foxglove.sdk.v1"],
                                              timeout=timeout)
        self.subprotocol = self.ws.subprotocol
        self.server_info: dict = {}
        self.channels: dict[str, dict] = {}
        self.by_subscription: dict[int, str] = {}
        self.received: dict[str, list[bytes]] = {}
        self.error: BaseException | None = None
        self._lock = threading.Lock()
        self._closing = False
        self._reader = threading.Thread(target=self._read_all, daemon=True)
        self._reader.start()

    def _read_all(self) -> None:
        try:
            while not self._closing:
                try:
                    frame = self.ws.recv()
                except websocket.WebSocketTimeoutException:
                    continue
                if frame:                       # '' when the server closes the connection
                    self._file(frame)
        except (websocket.WebSocketConnectionClosedException, OSError) as exc:
            if not self._closing:
                self.error = exc
        except BaseException as exc:           # a frame that is not the protocol: the waiting test fails on it
            self.error = exc

    def _file(self, frame) -> None:
        with self._lock:
            if isinstance(frame, str):
                op = json.loads(frame)
                if op["op"] == "serverInfo":
                    self.server_info = op
                elif op["op"] == "advertise":
                    self.channels.update({c["topic"]: c for c in op["channels"]})
                return
            # MessageData: op 0x01, uint32 subscription id, uint64 log time, payload
            assert frame[0] == 0x01, frame[:1]
            subscription = struct.unpack_from("<I", frame, 1)[0]
            self.received.setdefault(self.by_subscription[subscription], []).append(bytes(frame[13:]))

    def messages(self, topic: str) -> list[bytes]:
        with self._lock:
            return list(self.received.get(topic, []))

    def count(self, topic: str) -> int:
        with self._lock:
            return len(self.received.get(topic, []))

    def wait(self, predicate, timeout: float = 60.0) -> bool:
        """Wait until predicate() holds (the reader thread fills the tables); False after `timeout`."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            if self.error is not None:
                raise AssertionError(f"connection lost: {self.error!r}")
            time.sleep(0.01)
        return bool(predicate())

    def wait_advertised(self, count: int, timeout: float = 60.0) -> bool:
        return self.wait(lambda: len(self.channels) >= count, timeout)

    def subscribe(self, topics) -> None:
        subs = []
        with self._lock:
            for topic in topics:
                sid = len(self.by_subscription) + 1
                self.by_subscription[sid] = topic
                subs.append({"id": sid, "channelId": self.channels[topic]["id"]})
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    def close(self) -> None:
        self._closing = True
        try:
            self.ws.close()
        finally:
            self._reader.join(timeout=5.0)
