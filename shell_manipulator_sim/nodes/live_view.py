"""live_view: the sim, rig and comparison topics of its namespace served to the Foxglove app over the Foxglove
WebSocket protocol (foxglove-sdk), each with its ROS 2 schema; the bytes pass untouched (cdr).

    ros2 run shell_manipulator_sim live_view
    # Foxglove: Open connection -> Foxglove WebSocket -> ws://127.0.0.1:8765; Layouts -> Import from file ->
    # share/shell_manipulator_sim/layouts/live_comparison.json

Parameters
    host            address to serve on (default 127.0.0.1: only this machine; another address is logged as a
                    warning, since the protocol has no authentication)
    port            TCP port (default 8765; 0: a free port, logged)
    display_rate    per-topic display rate in Hz of session time (default 50; 0: every message); a topic above
                    it is thinned on its header stamps, status and statistics pass whole. Settable at run time.
    channel_names   relative (default: /sim/hub_joint, the names of the shipped layout and of recorded bags,
                    in any namespace) or resolved (/rig_a/sim/hub_joint)
    namespaces      which msg_configs namespaces to bridge (default [sim, rig, comparison])
    errors_from     batch (default): the per-sample /comparison/<signal>_error channels are shown from the
                    comparison's _error_batch topics (the same numbers and bytes), so an open view does not make
                    the comparison publish its 2 kHz per-sample topics; sample: subscribe to those topics
    qos_profile     sensor_data (default: best effort, see below) or msg_configs (reliable: every message reaches
                    the view, which a slow view then costs its publishers in resends)
    poll_period     s between takes of what arrived (default 0.02)

The subscriptions are best effort (by default) and relative to the node's namespace (in /rig_a: /rig_a/sim/...): a slow
view never holds back a reliable publisher's deliveries to the comparison or the recorder, and thinning only
decides what the view shows (live/view_channels.py); nothing is taken or converted for a channel no client
subscribes to. Two rigs side by side: one live_view per namespace, each
on its own port, each opened with the same layout.
"""
from __future__ import annotations

import ipaddress
import sys
import time
from collections.abc import Sequence

from ..live.view_channels import (BRIDGED_NAMESPACES, CHANNEL_NAMES, MESSAGE_ENCODING, SCHEMA_ENCODING,
                                  Thinning, batch_rows, error_sample_encoder, error_topic_of_batch, header_stamp_ns,
                                  thinning_interval_ns, view_channels)
from ..topics import TopicCatalog, load_topics
from ._common import (QOS_PROFILES, ManagedNode, NodeConfigError, declare, positive, required_message_class,
                      run_node, subscription_qos)

NODE_NAME = "live_view"
DEFAULT_HOST, DEFAULT_PORT, DEFAULT_DISPLAY_RATE = "127.0.0.1", 8765, 50.0
ERRORS_FROM = ("batch", "sample")


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class SubscriptionLog:
    """The server's client events in the log (foxglove.websocket.ServerListener): who watches which topic."""

    def __init__(self, logger):
        self.logger = logger

    def on_subscribe(self, client, channel) -> None:
        self.logger.info(f"client {client.id} subscribed to {channel.topic}")

    def on_unsubscribe(self, client, channel) -> None:
        self.logger.info(f"client {client.id} unsubscribed from {channel.topic}")


class LiveView(ManagedNode):
    def __init__(self, context=None, parameter_overrides=None, catalog: TopicCatalog | None = None):
        super().__init__(NODE_NAME, context=context, parameter_overrides=parameter_overrides or [])
        import foxglove

        self.catalog = catalog or load_topics()
        host = str(declare(self, "host", DEFAULT_HOST, "address to serve on (loopback by default)"))
        port = declare(self, "port", DEFAULT_PORT, "TCP port of the Foxglove WebSocket server (0: any free)")
        rate = positive(self, "display_rate", declare(self, "display_rate", DEFAULT_DISPLAY_RATE,
                                                      "per-topic display rate [Hz of session time], 0: all",
                                                      on_set=self._set_display_rate), allow_zero=True)
        channel_names = declare(self, "channel_names", "relative", "relative (/sim/...) or resolved names")
        namespaces = declare(self, "namespaces", list(BRIDGED_NAMESPACES), "msg_configs namespaces to bridge")
        errors_from = declare(self, "errors_from", "batch", "per-sample error channels from the batch topics "
                              "(batch) or from the per-sample topics (sample)")
        self.qos_profile = declare(self, "qos_profile", "sensor_data", "sensor_data (best effort) or msg_configs")
        if self.qos_profile not in QOS_PROFILES:
            raise NodeConfigError(f"parameter qos_profile={self.qos_profile!r}: use {' or '.join(QOS_PROFILES)}")
        self.poll_period = positive(self, "poll_period", declare(self, "poll_period", 0.02,
                                                                 "s between takes of what arrived"))
        if not 0 <= port <= 65535:
            raise NodeConfigError(f"parameter port={port}: must be 0..65535")
        if errors_from not in ERRORS_FROM:
            raise NodeConfigError(f"parameter errors_from={errors_from!r}: use {' or '.join(ERRORS_FROM)}")
        if channel_names not in CHANNEL_NAMES:
            raise NodeConfigError(f"parameter channel_names={channel_names!r}: use {' or '.join(CHANNEL_NAMES)}")
        try:
            self.channels = view_channels(self.catalog, rate, self.get_namespace(), channel_names, namespaces)
        except ValueError as exc:
            raise NodeConfigError(f"parameter namespaces={namespaces!r}: {exc}") from None
        self.thinning = Thinning([c.min_interval_ns for c in self.channels])
        self.context_fg = foxglove.Context()       # one per node: two views in one process stay apart
        self.fg_channels = [
            foxglove.Channel(c.channel_name, message_encoding=MESSAGE_ENCODING, context=self.context_fg,
                             schema=foxglove.Schema(name=c.spec.msg_type, encoding=SCHEMA_ENCODING,
                                                    data=c.schema.encode()),
                             metadata={"ros_topic": self.resolved_name(c.spec.name)})
            for c in self.channels]
        index_of = {c.spec.name: i for i, c in enumerate(self.channels)}
        # batch: the per-sample error channel of each batch topic, fed from it instead of its own topic
        derived = {}
        if errors_from == "batch":
            for c in self.channels:
                error = error_topic_of_batch(self.catalog, c.spec)
                if error is not None and error.name in index_of:
                    derived[c.spec.name] = index_of[error.name]
        fed = set(derived.values())
        for index, view in enumerate(self.channels):
            if index in fed:
                continue
            cls = required_message_class(view.spec.msg_type, view.spec.name)
            callback = (self._batch_forwarder(index, derived[view.spec.name]) if view.spec.name in derived
                        else self._forwarder(index))
            self.create_raw_input(cls, self.topic_name(view.spec.name),
                                  subscription_qos(view.spec.qos, self.qos_profile), callback)
        try:
            self.server = foxglove.start_server(name=f"shell_manipulator_sim {self.get_fully_qualified_name()}",
                                                host=host, port=port, context=self.context_fg,
                                                server_listener=SubscriptionLog(self.get_logger()))
        except Exception as exc:   # the SDK raises its own error types (address in use, bad host)
            raise NodeConfigError(f"parameters host={host!r} port={port}: cannot serve: {exc}") from None
        self.url = f"ws://{host}:{self.server.port}"
        log = self.get_logger()
        if not is_loopback(host):
            log.warning(f"serving on {host}, beyond this machine: the Foxglove WebSocket protocol has no "
                        f"authentication (default host {DEFAULT_HOST})")
        log.info(f"Foxglove WebSocket server on {self.url}: {len(self.channels)} channels "
                 f"({', '.join(namespaces)} of {self.get_namespace()}), display rate "
                 f"{'all messages' if not rate else f'{rate:g} Hz'}")

    def _forwarder(self, index: int):
        view, channel = self.channels[index], self.fg_channels[index]
        admit, log_message, has_sinks = self.thinning.admit, channel.base.log, channel.has_sinks
        stamp = header_stamp_ns if view.has_header else (lambda _data: time.monotonic_ns())

        def forward(data: bytes) -> None:
            self.activity += 1
            if has_sinks() and admit(index, stamp(data)):
                log_message(data, None, None)

        return forward

    def _batch_forwarder(self, index: int, error_index: int):
        """A batch topic: the batch to its own channel, its rows as per-sample messages to the error channel."""
        forward_batch = self._forwarder(index)
        channel = self.fg_channels[error_index]
        admit, log_message, has_sinks = self.thinning.admit, channel.base.log, channel.has_sinks
        encode = error_sample_encoder(self.catalog, self.channels[error_index].spec).encode

        def forward(data: bytes) -> None:
            forward_batch(data)
            if not has_sinks():
                return
            for stamp_s, error, sim, rig in batch_rows(data).tolist():
                t_ns = round(stamp_s * 1e9)
                if admit(error_index, t_ns):
                    log_message(encode(t_ns, error, sim, rig), None, None)

        return forward

    def _set_display_rate(self, value) -> None:
        rate = positive(self, "display_rate", value, allow_zero=True)
        self.thinning.reset([thinning_interval_ns(c.spec, rate) for c in self.channels])

    def close(self, interrupted: bool) -> None:
        self.server.stop()
        passed, thinned = sum(self.thinning.passed), sum(self.thinning.thinned)
        self.get_logger().info(f"{self.url}: {passed} messages shown, {thinned} thinned")


def main(args: Sequence[str] | None = None) -> int:
    def factory(context):
        return LiveView(context=context)

    return run_node(factory, args if args is not None else sys.argv, NODE_NAME, doc=__doc__)


if __name__ == "__main__":
    sys.exit(main())
