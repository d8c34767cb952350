"""Plumbing shared by the nodes: typed parameters, message classes from type names, graph type checks, and
the main loop (init with argv, spin, a stop on SIGINT/SIGTERM that drains what has arrived, finalise, exit
code).

Why our own signal handlers instead of rclpy's: rclpy's handler shuts the context down at once, so messages
already received but not yet taken would be lost and the recorder could not write them; here a signal only
sets a flag, the loop takes what is queued (`drain`), then the node finalises (bag, report) and rclpy shuts
down. Why `spin_once` in a loop instead of `executor.spin()`: the EventsExecutor's `spin()` does not return
when the context is shut down (measured: it hangs at 100 % CPU).
"""
from __future__ import annotations

import importlib
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterUninitializedException)
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future
from rclpy.type_support import check_is_valid_msg_type

from ..errors import UserError
from ..live.scheduling import set_realtime_priority
from ..live.cdr import RawDecoder
from ..live.config import NodeConfigError, coerce_value, positive_value

EXIT_OK = 0
EXIT_USER_ERROR = UserError.exit_code
EXIT_FAILURE = 1


# ------------------------------------------------------------------------------------------- messages
def message_class(type_name: str) -> type | None:
    """The rclpy message class of 'pkg/msg/Name', or None when its interface package is not importable."""
    parts = type_name.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts):
        return None
    package, kind, name = parts
    try:
        cls = getattr(importlib.import_module(f"{package}.{kind}"), name)
        check_is_valid_msg_type(cls)
    except Exception:  # ImportError, AttributeError, no type support, a service type, ...
        return None
    return cls


def required_message_class(type_name: str, topic: str) -> type:
    cls = message_class(type_name)
    if cls is None:
        raise UserError(f"{topic}: message type {type_name} is not importable as an rclpy message")
    return cls


def raw_decoder(msg_type: str, signals: Sequence[Any], cls: type) -> RawDecoder:
    """A RawDecoder whose other layouts (big-endian CDR, ...) rclpy deserialises into `cls`."""
    from rclpy.serialization import deserialize_message

    return RawDecoder(msg_type, signals, lambda data: deserialize_message(data, cls))


# ----------------------------------------------------------------------------------------- parameters
_ARRAY_TYPES = {str: Parameter.Type.STRING_ARRAY, float: Parameter.Type.DOUBLE_ARRAY,
                int: Parameter.Type.INTEGER_ARRAY, bool: Parameter.Type.BOOL_ARRAY}
def declare(node: Node, name: str, default: Any, description: str, *, element: type = str,
            any_type: bool = False, on_set: Callable[[Any], Any] | None = None) -> Any:
    """Declare a parameter and return its value.

    * Read-only unless `on_set` is given: `ros2 param set` is refused rather than answered "successful" while
      nothing changes. With `on_set`, a set at run time calls on_set(value), which applies it or raises
      NodeConfigError (the set is refused with that reason); such parameters accept any type (on_set checks).
    * A value given with the other numeric type (10 for a float, 10.0 for an integer) is converted where the
      meaning is clear, otherwise one NodeConfigError line (not rclpy's InvalidParameterTypeException).
    * An empty-list default is declared as a typed, initialised empty array, so `ros2 param get/dump` answer
      (rclpy infers a byte array from [] and leaves a typed declaration without a value "not set").
    * `any_type`: a value like 'auto' or 0.003 (the caller parses it)."""
    dynamic = any_type or on_set is not None
    overrides = getattr(node, "_parameter_overrides", {})
    given = overrides.get(name)
    if given is not None and not dynamic:
        value = coerce_value(name, given.value, default, element)
        if isinstance(default, (list, tuple)) and not value:
            overrides.pop(name)                    # an empty list given: the (typed) empty default
        else:
            overrides[name] = Parameter(name, value=value)
    descriptor = ParameterDescriptor(description=description, dynamic_typing=dynamic)
    try:
        if isinstance(default, (list, tuple)) and not default and not dynamic:
            array = _ARRAY_TYPES[element]
            node.declare_parameter(name, array, descriptor)
            try:
                initialised = node.get_parameter(name).type_ == array     # given: an override
            except ParameterUninitializedException:
                initialised = False
            if not initialised:
                node.set_parameters([Parameter(name, array, [])])
            node.set_descriptor(name, ParameterDescriptor(description=description, read_only=True,
                                                          type=array.value))
            value = node.get_parameter(name).value
        else:
            descriptor.read_only = on_set is None
            node.declare_parameter(name, default, descriptor)
            value = node.get_parameter(name).value
    except (InvalidParameterTypeException, InvalidParameterValueException) as exc:
        raise NodeConfigError(f"parameter {name}: {' '.join(str(exc).split())}") from None
    if on_set is not None:
        getattr(node, "parameter_setters", {})[name] = on_set
    return list(value) if isinstance(value, (list, tuple)) else value


def positive(node: Node, name: str, value: float, allow_zero: bool = False) -> float:
    return positive_value(name, value, allow_zero)


def realtime_priority_parameter(node: Node, description: str) -> int:
    """The `realtime_priority` parameter (0 = ordinary scheduling, 1..99 = SCHED_FIFO), applied at once; a
    refusal is one warning and ordinary scheduling."""
    value = declare(node, "realtime_priority", 0, description)
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 99:
        raise NodeConfigError(f"parameter realtime_priority={value!r}: give an integer 0..99 (0 = off)")
    if value:
        problem = set_realtime_priority(value)
        if problem:
            node.get_logger().warning(f"realtime_priority={value}: {problem}; running with ordinary scheduling")
            return 0
    return value


def steady_clock():
    """A steady clock for timers that must run in wall time whatever use_sim_time says."""
    from rclpy.clock import Clock, ClockType

    return Clock(clock_type=ClockType.STEADY_TIME)


# ------------------------------------------------------------------------------------------ the graph
def wrong_publisher_types(node: Node, expected: Mapping[str, str]) -> list[str]:
    """One line per topic of `expected` (name -> type) that has a publisher of another type."""
    problems = []
    for name, msg_type in expected.items():
        try:
            infos = node.get_publishers_info_by_topic(name)
        except Exception:  # the context is going down
            return problems
        others = sorted({i.topic_type for i in infos if i.topic_type != msg_type})
        if others:
            problems.append(f"topic {name} is published with type {', '.join(others)}, "
                            f"msg_configs says {msg_type}")
    return problems


# ------------------------------------------------------------------------------------ names and QoS
QOS_PROFILES = ("msg_configs", "sensor_data")


def global_topics() -> tuple[str, ...]:
    """Topics global by ROS convention: msg_configs' clock (/clock), /parameter_events, /rosout."""
    from ..topics import load_topics

    return (load_topics().clock().name, "/parameter_events", "/rosout")


def relative_name(name: str) -> str:
    """The name to create an endpoint with: msg_configs names (/sim/hub_joint) relative to the node's
    namespace (sim/hub_joint: /rig_a/sim/hub_joint in /rig_a, unchanged without a namespace), except the
    global ones (/clock)."""
    return name if name in global_topics() else name.lstrip("/")


def qos_profile_parameter(node: Node) -> str:
    """The `qos_profile` parameter of a subscribing node: msg_configs (its QoS, reliable) or sensor_data
    (best effort, as rclpy's sensor-data profile: takes reliable and best-effort publishers alike)."""
    value = declare(node, "qos_profile", "msg_configs", "QoS of the subscriptions: msg_configs (reliable) or "
                    "sensor_data (best effort: also takes best-effort publishers)")
    if value not in QOS_PROFILES:
        raise NodeConfigError(f"parameter qos_profile={value!r}: use {' or '.join(QOS_PROFILES)}")
    return value


def subscription_qos(spec_qos, profile: str):
    """The rclpy QoSProfile of an input: the msg_configs one, best effort with `sensor_data` (same depth)."""
    from rclpy.qos import ReliabilityPolicy

    qos = spec_qos.to_rclpy()
    if profile == "sensor_data":
        qos.reliability = ReliabilityPolicy.BEST_EFFORT
    return qos


def _qos_text(qos) -> str:
    name = getattr(qos.reliability, "name", str(qos.reliability)).lower()
    return f"{name}/{getattr(qos.durability, 'name', str(qos.durability)).lower()}"


class QosWatch:
    """Incompatible QoS on a node's topics, each (endpoint, peer) logged once: a reliable subscription and a
    best-effort publisher (or a transient-local request and a volatile offer) never connect, and neither
    side would otherwise say so. Checked on the graph (publishers' and subscribers' offered / requested QoS),
    which also covers the raw inputs that have no event callbacks."""

    def __init__(self, node: Node):
        self.node = node
        self.endpoints: list[tuple[str, str, Any]] = []     # ("subscription" | "publisher", resolved name, qos)
        self.reported: set = set()

    def add(self, kind: str, resolved: str, qos: Any) -> None:
        from rclpy.qos import QoSProfile

        if isinstance(qos, int):
            qos = QoSProfile(depth=qos)
        self.endpoints.append((kind, resolved, qos))

    @staticmethod
    def problem(offered, requested) -> str:
        """Why a publisher offering `offered` and a subscription requesting `requested` do not connect ("" if
        they do): the two policies msg_configs sets (the graph reports the others in another form)."""
        from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

        problems = []
        if offered.reliability == ReliabilityPolicy.BEST_EFFORT and requested.reliability == ReliabilityPolicy.RELIABLE:
            problems.append("a best-effort publisher and a reliable subscription")
        if (offered.durability == DurabilityPolicy.VOLATILE
                and requested.durability == DurabilityPolicy.TRANSIENT_LOCAL):
            problems.append("a volatile publisher and a transient-local subscription")
        return " and ".join(problems)

    def check(self) -> list[str]:
        node, lines = self.node, []
        me = (node.get_name(), node.get_namespace())
        for kind, name, qos in self.endpoints:
            try:
                peers = (node.get_publishers_info_by_topic(name) if kind == "subscription"
                         else node.get_subscriptions_info_by_topic(name))
            except Exception:  # the context is going down
                return lines
            for info in peers:
                if (info.node_name, info.node_namespace) == me:
                    continue
                pub, sub = (info.qos_profile, qos) if kind == "subscription" else (qos, info.qos_profile)
                reason = self.problem(pub, sub)
                if not reason:
                    continue
                key = (kind, name, bytes(info.endpoint_gid))
                if key in self.reported:
                    continue
                self.reported.add(key)
                peer = f"{info.node_namespace.rstrip('/')}/{info.node_name}"
                role = "publisher" if kind == "subscription" else "subscriber"
                advice = (" (qos_profile:=sensor_data takes best-effort publishers)"
                          if kind == "subscription" and "best-effort" in reason else "")
                line = (f"{name}: incompatible QoS with the {role} of {peer}: {reason} "
                        f"(offered {_qos_text(pub)}, requested {_qos_text(sub)}): nothing passes between "
                        f"them{advice}")
                getattr(node, "warn", node.get_logger().warning)(line)
                lines.append(line)
        return lines


# ----------------------------------------------------------------------------------------------- nodes
def wait_for_acks(node: Node, publishers: Sequence[Any], timeout: float) -> None:
    """Before a node ends: let every reliable subscriber acknowledge what was published (at most `timeout` s in
    all; 0 = don't wait), or log which topic did not."""
    from rclpy.duration import Duration

    if timeout <= 0:
        return
    deadline = time.monotonic() + timeout
    for pub in publishers:
        remaining = max(deadline - time.monotonic(), 0.0)
        if not pub.wait_for_all_acked(Duration(nanoseconds=int(remaining * 1e9))):
            node.get_logger().warning(f"{pub.topic_name}: not every subscriber acknowledged within {timeout:g} s")
            return


class RawInput:
    """A raw subscription taken by its node (ManagedNode.take_pending), not by an executor."""

    __slots__ = ("topic_name", "msg_type", "handle", "callback")

    def __init__(self, topic_name: str, msg_type: type, handle: Any, callback: Callable[[bytes], None]):
        self.topic_name, self.msg_type, self.handle, self.callback = topic_name, msg_type, handle, callback


SOLE_PUBLISHER_CHECK_PERIOD = 0.5     # s between graph checks of a global topic's publishers (a cheap query)


class ManagedNode(Node):
    """A Node that can end its own run: `finish(code)` (done, or failed with one logged error line).

    Also: topic names relative to its namespace (`topic_name`), parameters set at run time through the
    setters `declare(..., on_set=...)` registers, and incompatible QoS on its topics logged once (QosWatch,
    checked every QOS_CHECK_PERIOD s on the steady clock). Every warning given through `warn` is kept in
    `warnings` (the comparison's report carries them). use_sim_time is read when a node starts (its timers,
    pacing and stamps are set up for one clock): a change at run time is refused, not answered "successful"."""

    QOS_CHECK_PERIOD = 2.0

    def __init__(self, name: str, **kwargs: Any):
        self.parameter_setters: dict[str, Callable[[Any], Any]] = {}
        self.qos_watch: QosWatch | None = None
        super().__init__(name, **kwargs)
        self.qos_watch = QosWatch(self)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.create_timer(self.QOS_CHECK_PERIOD, self.qos_watch.check, clock=steady_clock())
        self.finished = False
        self.exit_code = EXIT_OK
        self.activity = 0   # bumped by callbacks: the drain loop stops when it no longer changes
        self.done = Future()   # completed by finish() or a stop signal: the spin loop returns
        self.raw_inputs: list[RawInput] = []
        self.warnings: list[str] = []

    def warn(self, text: str) -> None:
        """A warning logged and kept (once per text) for the node's report."""
        if text not in self.warnings:
            self.warnings.append(text)
            self.get_logger().warning(text)

    def watch_sole_publisher(self, resolved: str) -> None:
        """Warn once when `resolved` (a global topic this node publishes, /clock) has another publisher."""
        me = (self.get_name(), self.get_namespace())

        def check() -> None:
            try:
                infos = self.get_publishers_info_by_topic(resolved)
            except Exception:  # the context is going down
                return
            others = [f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in infos
                      if (i.node_name, i.node_namespace) != me]
            if others:
                self.warn(f"{resolved} has other publishers ({', '.join(sorted(others))}): time goes back for every "
                          f"use_sim_time node; let one node publish it (publish_clock:=false on the others)")

        self.create_timer(SOLE_PUBLISHER_CHECK_PERIOD, check, clock=steady_clock())

    # -- names, QoS, parameters
    def topic_name(self, name: str) -> str:
        """A msg_configs topic name as this node creates its endpoint (relative_name)."""
        return relative_name(name)

    def resolved_name(self, name: str) -> str:
        """The full name of a msg_configs topic for this node (/rig_a/sim/hub_joint in /rig_a)."""
        return self.resolve_topic_name(relative_name(name))

    def _qos_event(self, status) -> None:
        if self.qos_watch is not None:
            self.qos_watch.check()

    def create_publisher(self, msg_type, topic, qos_profile, **kwargs):
        if self.qos_watch is not None and "event_callbacks" not in kwargs:
            from rclpy.event_handler import PublisherEventCallbacks

            # the watch reports it (once, with both sides' QoS) instead of rclpy's default line
            kwargs["event_callbacks"] = PublisherEventCallbacks(incompatible_qos=self._qos_event)
        pub = super().create_publisher(msg_type, topic, qos_profile, **kwargs)
        if self.qos_watch is not None:
            self.qos_watch.add("publisher", pub.topic_name, qos_profile)
        return pub

    def create_subscription(self, msg_type, topic, callback, qos_profile, **kwargs):
        if self.qos_watch is not None and "event_callbacks" not in kwargs:
            from rclpy.event_handler import SubscriptionEventCallbacks

            kwargs["event_callbacks"] = SubscriptionEventCallbacks(incompatible_qos=self._qos_event)
        sub = super().create_subscription(msg_type, topic, callback, qos_profile, **kwargs)
        if self.qos_watch is not None:
            self.qos_watch.add("subscription", sub.topic_name, qos_profile)
        return sub

    def _on_set_parameters(self, parameters):
        from rcl_interfaces.msg import SetParametersResult

        for parameter in parameters:
            if parameter.name == "use_sim_time" and parameter.value != self.get_parameter("use_sim_time").value:
                return SetParametersResult(successful=False, reason=(
                    "use_sim_time is read when the node starts: restart it with "
                    f"--ros-args -p use_sim_time:={'true' if parameter.value else 'false'}"))
        for parameter in parameters:
            setter = self.parameter_setters.get(parameter.name)
            if setter is None:
                continue
            try:
                setter(parameter.value)
            except UserError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
            self.get_logger().info(f"parameter {parameter.name} set to {parameter.value!r}")
        if any(p.name in self.parameter_setters for p in parameters):
            self.parameters_changed()
        return SetParametersResult(successful=True)

    def parameters_changed(self) -> None:
        """After settable parameters were applied (a node whose state topic shows them republishes it)."""

    def create_raw_input(self, msg_type: type, topic: str, qos, callback: Callable[[bytes], None]) -> "RawInput":
        """A raw subscription that no executor sees: `take_pending` hands its messages to `callback`.

        At kHz rates the executor's per-message work (a middleware listener event, a dispatch, a Python call
        through the task machinery) costs more than the callback; taking straight from the reader's queue, a
        batch at a time, does not (spin_batched calls take_pending every poll period)."""
        from rclpy.impl.implementation_singleton import rclpy_implementation

        check_is_valid_msg_type(msg_type)
        with self.handle:
            handle = rclpy_implementation.Subscription(self.handle, msg_type, topic, qos.get_c_qos_profile())
        source = RawInput(self.resolve_topic_name(topic), msg_type, handle, callback)
        self.raw_inputs.append(source)
        if self.qos_watch is not None:
            self.qos_watch.add("subscription", source.topic_name, qos)
        return source

    def take_pending(self) -> int:
        """Hand every message waiting in the raw inputs' queues to their callbacks; returns how many."""
        taken = 0
        for source in self.raw_inputs:
            take, msg_type, callback = source.handle.take_message, source.msg_type, source.callback
            while (item := take(msg_type, True)) is not None:
                callback(item[0])
                taken += 1
        return taken

    def destroy_node(self) -> None:
        for source in self.raw_inputs:
            source.handle.destroy_when_not_in_use()
        self.raw_inputs.clear()
        super().destroy_node()

    def finish(self, code: int = EXIT_OK, error: str | None = None) -> None:
        if error and not self.finished:
            self.get_logger().error(error)
        if not self.finished or code != EXIT_OK:
            self.exit_code = code if self.exit_code == EXIT_OK else self.exit_code
        self.finished = True
        if not self.done.done():
            self.done.set_result(code)

    def close(self, interrupted: bool) -> None:
        """Finalise outputs (bag, report); called once after spinning ends, before rclpy shuts down."""


RESEND_PERIOD = 0.5     # s between re-sent stop signals while the node is still being built
STOP_GRACE = 2.0        # s after a stop by a signal in which the same signal again is absorbed


class StopRequest:
    """SIGINT / SIGTERM set a flag (main thread only; elsewhere signals keep their current meaning).

    While `starting` (the node is being built: loading or compiling the model with numba can take minutes on
    a first start) a signal raises KeyboardInterrupt instead, so Ctrl-C takes effect at once rather than after
    the build, when the node would start running."""

    def __init__(self) -> None:
        self.starting = False
        self.requested = False
        self.signal_name = ""
        self.futures: list[Future] = []   # completed on a stop, so a spin waiting on them returns
        self._resender: threading.Thread | None = None
        self._previous: dict[int, Any] = {}
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._previous[sig] = signal.signal(sig, self._handle)

    def _handle(self, signum: int, frame: Any) -> None:
        # a repeated signal changes nothing: the drain is bounded, and finalising must not be interrupted
        self.requested = True
        self.signal_name = signal.Signals(signum).name
        if self.starting:
            # the KeyboardInterrupt can land where Python swallows it (a __del__ of llvmlite during numba's
            # compilation: "Exception ignored in ..."), so the signal is re-sent until the build is left
            self._resend(signum)
            raise KeyboardInterrupt(self.signal_name)
        for future in self.futures:
            if not future.done():
                future.set_result(None)

    def _resend(self, signum: int) -> None:
        if self._resender is not None:
            return
        main = threading.main_thread().ident

        def resend() -> None:
            while True:
                time.sleep(RESEND_PERIOD)
                if not self.starting:
                    return
                signal.pthread_kill(main, signum)

        self._resender = threading.Thread(target=resend, name="stop-while-starting", daemon=True)
        self._resender.start()

    def __call__(self) -> bool:
        return self.requested

    def restore(self) -> None:
        """Hand the signals back; after a stop by a signal, first absorb the same signal for STOP_GRACE s: Ctrl-C
        on `ros2 launch` reaches each node twice (the terminal signals the whole process group, launch forwards
        another), and the second must not become a KeyboardInterrupt in the teardown."""
        until = time.monotonic() + STOP_GRACE if self.requested else 0.0
        for sig, previous in self._previous.items():
            if not until:
                signal.signal(sig, previous)
                continue

            def absorb(signum: int, frame: Any, previous: Any = previous) -> None:
                if time.monotonic() < until:
                    return
                signal.signal(signum, previous)
                if callable(previous):
                    previous(signum, frame)
                elif previous == signal.SIG_DFL:
                    os.kill(os.getpid(), signum)

            signal.signal(sig, absorb)
        self._previous.clear()


def make_executor(kind: str, context):
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


def drain(executor, node: ManagedNode, idle: float = 0.1, limit: float = 3.0) -> None:
    """Take what has already arrived: spin until no callback ran for `idle` seconds (at most `limit`)."""
    deadline = time.monotonic() + limit
    last, quiet_since = node.activity, time.monotonic()
    while time.monotonic() < deadline:
        node.take_pending()
        executor.spin_once(timeout_sec=0.02)
        if node.activity != last:
            last, quiet_since = node.activity, time.monotonic()
        elif time.monotonic() - quiet_since >= idle:
            return


def spin_batched(executor, node: ManagedNode, context, stop: StopRequest, period: float,
                 executor_period: float = 0.01) -> None:
    """Take what arrived every `period` seconds, all at once, instead of waking for every message.

    At kHz message rates the per-event wake-ups (a futex wait and a context switch in this thread, for each
    message) cost more than the callbacks themselves; sleeping `period` between batches adds at most that to
    the latency. The node's raw inputs are taken every period; the executor (timers, services, ordinary
    subscriptions such as /clock with use_sim_time) every `executor_period`, everything it has ready each
    time: spin_until_future_complete with a zero timeout drains the ready events (~110 us of CPU when there
    are none, measured), where spin_once takes one, which falls behind a 1 kHz /clock."""
    spin_until = executor.spin_until_future_complete
    sleep = time.sleep
    take_pending = node.take_pending
    clock = time.monotonic
    next_service = clock()
    while context.ok() and not stop.requested and not node.finished:
        sleep(period)
        take_pending()
        if clock() >= next_service:
            next_service = clock() + executor_period
            spin_until(node.done, timeout_sec=0.0)


def wants_help(args: Sequence[str] | None) -> bool:
    """-h / --help among the node's own arguments (before --ros-args)."""
    argv = list(args if args is not None else sys.argv)[1:]
    if "--ros-args" in argv:
        argv = argv[:argv.index("--ros-args")]
    return any(a in ("-h", "--help") for a in argv)


def print_help(doc: str | None, name: str) -> int:
    """The node's docstring (usage and every parameter) on stdout; exit code 0."""
    text = (doc or f"{name}: no description").strip("\n")
    try:
        print(text.rstrip() + "\n\nROS arguments follow --ros-args: -p name:=value, --params-file FILE, "
              "-r __ns:=/namespace, -r __node:=name, ...", flush=True)
    except BrokenPipeError:        # `--help | head`: the reader has gone, which is fine
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return EXIT_OK


def run_node(factory: Callable[..., ManagedNode], args: Sequence[str] | None, name: str,
             executor_kind: str = "events", drain_on_stop: bool = True, doc: str | None = None) -> int:
    """init -> node -> spin (or node.run) -> drain -> close -> shutdown; returns the exit code.

    `factory(context=...)` builds the node; a UserError there or later is one logged error line and exit
    code 2; a stop signal while it builds ends the node at once (exit code 0). A node with a
    `run(should_stop)` method drives itself (the player); others are spun. -h / --help before --ros-args
    prints `doc` and exits 0."""
    if wants_help(args):
        return print_help(doc, name)
    stop = StopRequest()
    context = rclpy.Context()
    rclpy.init(args=list(args) if args is not None else sys.argv, context=context,
               signal_handler_options=SignalHandlerOptions.NO)
    node: ManagedNode | None = None
    executor = None
    code = EXIT_OK
    interrupted = False
    try:
        stop.starting = True
        try:
            node = factory(context=context)
        except UserError as exc:
            rclpy.logging.get_logger(name).error(str(exc))
            return EXIT_USER_ERROR
        except KeyboardInterrupt:
            stop.starting = False      # first: the re-sent stop (StopRequest._resend) must not interrupt this
            rclpy.logging.get_logger(name).info(f"stopped by {stop.signal_name or 'SIGINT'} while starting")
            return EXIT_OK
        except Exception as exc:
            stop.starting = False
            if not stop.requested:
                raise
            # the signal's KeyboardInterrupt landed inside a library that turned it into its own error (numba,
            # interrupted while compiling, raises "no compiled object yet"): the stop is what happened
            rclpy.logging.get_logger(name).info(
                f"stopped by {stop.signal_name or 'SIGINT'} while starting (the interrupted build ended with "
                f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})")
            return EXIT_OK
        finally:
            stop.starting = False
        if stop.requested:     # a signal between the build and here
            node.get_logger().info(f"stopped by {stop.signal_name} while starting")
            return EXIT_OK
        executor = make_executor(executor_kind, context)
        executor.add_node(node)
        stop.futures.append(node.done)
        try:
            if hasattr(node, "run"):
                node.run(stop)
            elif getattr(node, "poll_period", 0.0) > 0:
                spin_batched(executor, node, context, stop, node.poll_period)
            else:
                # stays in the executor's C++ loop between callbacks (spin_once per event costs a Python
                # round trip each); returns on finish() or a stop signal, or every 0.25 s to look at the context
                while context.ok() and not stop.requested and not node.finished:
                    executor.spin_until_future_complete(node.done, timeout_sec=0.25)
                if stop.requested and drain_on_stop and not node.finished:
                    drain(executor, node)
        except KeyboardInterrupt:
            interrupted = True
        except ExternalShutdownException:
            interrupted = True
        except UserError as exc:
            node.finish(EXIT_USER_ERROR, str(exc))
        interrupted = interrupted or stop.requested
        try:
            node.close(interrupted)
        except UserError as exc:
            node.finish(EXIT_USER_ERROR, str(exc))
        code = node.exit_code
        if stop.requested:
            node.get_logger().info(f"stopped by {stop.signal_name}")
    finally:
        # the handlers stay until the node is torn down, then absorb a repeated stop for a while (restore):
        # `ros2 launch` forwards Ctrl-C to nodes that the terminal's SIGINT already reached (seen: live_view's
        # traceback from a KeyboardInterrupt in the executor's shutdown)
        if executor is not None:
            try:
                executor.shutdown(timeout_sec=1.0)
            except Exception:
                pass
        if node is not None:
            try:
                node.destroy_node()
            except Exception:
                pass
        rclpy.try_shutdown(context=context)
        stop.restore()
        if stop.requested and (args is None or args is sys.argv):
            # the node's own process, ending on a stop signal: a repeated one is ignored to the end. Python's
            # finalisation puts its handlers back to the default (a kill: exit code -2 under ros2 launch),
            # but leaves an ignored signal ignored
            for sig in (signal.SIGINT, signal.SIGTERM):
                signal.signal(sig, signal.SIG_IGN)
    return code
