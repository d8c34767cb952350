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
import math
import os
import signal
import struct
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future
from rclpy.type_support import check_is_valid_msg_type

from ..errors import UserError

EXIT_OK = 0
EXIT_USER_ERROR = UserError.exit_code
EXIT_FAILURE = 1


class NodeConfigError(UserError):
    """A node parameter is missing or invalid; the message names the parameter (the log line names the node)."""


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


def stamp_of(msg: Any) -> float:
    """Header stamp in seconds, with the same float operations as io.bags.stamp_seconds."""
    stamp = msg.header.stamp
    return stamp.sec + stamp.nanosec * 1e-9


# ------------------------------------------------------------------------------------- raw CDR access
_STRUCT_CODES = {"float64": "d", "float32": "f", "int8": "b", "uint8": "B", "int16": "h", "uint16": "H",
                 "int32": "i", "uint32": "I", "int64": "q", "uint64": "Q", "bool": "?", "byte": "B", "char": "B",
                 "octet": "B"}
_STAMP = struct.Struct("<iI")
_U32 = struct.Struct("<I")


class RawDecoder:
    """Header stamp and signal values straight from the CDR bytes of a raw subscription, without building a
    message object (the cost that limits a Python subscriber at kHz rates).

    The byte offsets come from the compare core's layout walk (io.fastread.message_layout) of the first
    message of each length, and are re-used for every message whose string and sequence length words match;
    any other message (big-endian, another layout) is deserialised by rclpy and read through the SignalSpec.
    Stamps use the arithmetic of io.bags.stamp_seconds, values are the float64 of the field: the numbers are
    those the offline bag reader gives. A signal whose sequence element is absent reads as nan.
    """

    def __init__(self, msg_type: str, signals: Sequence[Any], cls: type):
        from ..io.bags import typestore
        from ..io.fastread import flat_path

        self.msg_type, self.signals, self.cls = msg_type, list(signals), cls
        self.fielddefs = typestore().fielddefs
        self.paths = [flat_path(s) for s in self.signals]
        self._layouts: dict[int, tuple | None] = {}

    def _layout(self, data: bytes) -> tuple | None:
        from ..io.fastread import message_layout

        try:
            layout = message_layout(self.fielddefs, self.msg_type, data)
        except Exception:  # not little-endian CDR, or not this type: no fast path for this length
            return None
        if layout.leaves.get(("header", "stamp", "sec"), (None,))[0] != 4:
            return None
        readers = []
        for path in self.paths:
            leaf = layout.leaves.get(path)
            readers.append(None if leaf is None else (struct.Struct("<" + _STRUCT_CODES[leaf[1]]), leaf[0]))
        return tuple(layout.length_words), tuple(readers)

    def decode(self, data: bytes) -> tuple[float, list[float]]:
        """(t [s], values) of one message; values[i] is nan where signals[i] is absent."""
        size = len(data)
        try:
            entry = self._layouts[size]
        except KeyError:
            entry = self._layouts[size] = self._layout(data)
        if entry is not None and not self._matches(data, entry[0]):
            entry = self._layout(data)     # same length, another layout: use (and keep) this one
            if entry is not None:
                self._layouts[size] = entry
        if entry is None:
            return self._decode_generic(data)
        sec, nanosec = _STAMP.unpack_from(data, 4)
        values = [math.nan if r is None else float(r[0].unpack_from(data, r[1])[0]) for r in entry[1]]
        return sec + nanosec * 1e-9, values

    @staticmethod
    def _matches(data: bytes, words: tuple) -> bool:
        if data[1] != 1:
            return False
        for offset, value in words:
            if _U32.unpack_from(data, offset)[0] != value:
                return False
        return True

    def _decode_generic(self, data: bytes) -> tuple[float, list[float]]:
        from rclpy.serialization import deserialize_message

        msg = deserialize_message(data, self.cls)
        return stamp_of(msg), [s.read(msg) for s in self.signals]


class RawEncoder:
    """CDR bytes of a header-stamped message with a few numeric leaves set, from a template serialised once
    (a raw publish costs a fraction of building and converting a message object)."""

    def __init__(self, msg_type: str, frame_id: str, paths: Sequence[Sequence[tuple[str, int | None]]]):
        from ..io.bags import default_message, typestore
        from ..io.fastread import message_layout

        ts = typestore()
        msg = default_message(msg_type)
        msg.header.frame_id = frame_id
        self.template = bytes(ts.serialize_cdr(msg, msg_type))
        layout = message_layout(ts.fielddefs, msg_type, self.template)
        flat = [tuple(x for name, index in p for x in ((name,) if index is None else (name, index))) for p in paths]
        self.fields = []
        for path in flat:
            offset, base = layout.leaves[path]
            self.fields.append((struct.Struct("<" + _STRUCT_CODES[base]), offset))

    def encode(self, t_ns: int, *values: float) -> bytes:
        buf = bytearray(self.template)
        _STAMP.pack_into(buf, 4, *divmod(t_ns, 1_000_000_000))
        for (packer, offset), value in zip(self.fields, values):
            packer.pack_into(buf, offset, value)
        return bytes(buf)


class SampleBatchEncoder:
    """CDR bytes of a std_msgs/Float64MultiArray holding rows of equal-length columns: layout.dim =
    [("sample", rows, rows * columns), (columns label, columns, columns)], data_offset 0, data row-major.

    Written directly (little-endian CDR) because building a message object costs more than the numbers."""

    ROW_LABEL = "sample"

    def __init__(self, columns: Sequence[str]):
        self.columns = tuple(columns)
        self._label = ",".join(self.columns).encode()

    @staticmethod
    def _align(buf: bytearray, size: int) -> None:
        while (len(buf) - 4) % size:    # CDR aligns from the end of the 4-byte encapsulation header
            buf.append(0)

    def encode(self, *columns: np.ndarray) -> bytes:
        """One message from `columns` (1-D arrays of one length, in the order given to the constructor)."""
        if len(columns) != len(self.columns):
            raise ValueError(f"{len(columns)} columns given, {len(self.columns)} declared")
        rows, width = len(columns[0]), len(columns)
        buf = bytearray(b"\x00\x01\x00\x00")
        buf += _U32.pack(2)
        for label, size, stride in ((self.ROW_LABEL.encode(), rows, rows * width), (self._label, width, width)):
            buf += _U32.pack(len(label) + 1) + label + b"\0"
            self._align(buf, 4)
            buf += struct.pack("<II", size, stride)
        buf += struct.pack("<II", 0, rows * width)          # data_offset, then the length of data
        if rows:                                            # the first float64 aligns (an empty array: no pad)
            self._align(buf, 8)
        table = np.empty((rows, width), dtype="<f8")
        for j, column in enumerate(columns):
            table[:, j] = column
        buf += table.tobytes()
        return bytes(buf)


# ----------------------------------------------------------------------------------------- parameters
_ARRAY_TYPES = {str: Parameter.Type.STRING_ARRAY, float: Parameter.Type.DOUBLE_ARRAY,
                int: Parameter.Type.INTEGER_ARRAY, bool: Parameter.Type.BOOL_ARRAY}


def declare(node: Node, name: str, default: Any, description: str, *, element: type = str,
            dynamic: bool = False) -> Any:
    """Declare a parameter and return its value. An empty list default is declared with a typed array
    (rclpy would otherwise make it a byte array and reject a list of strings from a params file);
    `dynamic` accepts any type (a value like 'auto' or 0.003)."""
    descriptor = ParameterDescriptor(description=description, dynamic_typing=dynamic)
    if isinstance(default, (list, tuple)) and not default:
        node.declare_parameter(name, _ARRAY_TYPES[element], descriptor)
        try:
            value = node.get_parameter(name).value
        except Exception:  # ParameterUninitializedException: not given
            return []
        return list(value) if value is not None else []
    node.declare_parameter(name, default, descriptor)
    value = node.get_parameter(name).value
    return list(value) if isinstance(value, (list, tuple)) else value


def positive(node: Node, name: str, value: float, allow_zero: bool = False) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise NodeConfigError(f"parameter {name}={value!r}: must be a number") from None
    if not math.isfinite(value) or value < 0 or (value == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise NodeConfigError(f"parameter {name}={value!r}: must be a finite number {bound}")
    return value


def set_realtime_priority(priority: int) -> str | None:
    """Put every thread of this process (the Python thread and the middleware's) under SCHED_FIFO at
    `priority`; threads started later inherit it. Returns why not, or None. On a machine that the player,
    a plotter and the node share, a node that must answer within milliseconds otherwise waits behind them
    for a time slice (Linux keeps 5 % of each core for other work under RT throttling)."""
    if not hasattr(os, "sched_setscheduler"):
        return "SCHED_FIFO is not available on this platform"
    try:
        tasks = os.listdir("/proc/self/task")
    except OSError:
        tasks = [str(threading.get_native_id())]
    try:
        for tid in tasks:
            os.sched_setscheduler(int(tid), os.SCHED_FIFO, os.sched_param(priority))
    except PermissionError:
        return "not permitted (needs CAP_SYS_NICE or an rtprio limit, e.g. in /etc/security/limits.conf)"
    except OSError as exc:
        return str(exc)
    return None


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


# ----------------------------------------------------------------------------------------------- nodes
def status_value(value: Any) -> str:
    """A diagnostic KeyValue's text: floats round-trip (repr), NaN as nan, booleans as YAML does, None empty."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if value != value else repr(value)
    if value is None:
        return ""
    return str(value)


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


class ManagedNode(Node):
    """A Node that can end its own run: `finish(code)` (done, or failed with one logged error line)."""

    def __init__(self, name: str, **kwargs: Any):
        super().__init__(name, **kwargs)
        self.finished = False
        self.exit_code = EXIT_OK
        self.activity = 0   # bumped by callbacks: the drain loop stops when it no longer changes
        self.done = Future()   # completed by finish() or a stop signal: the spin loop returns
        self.raw_inputs: list[RawInput] = []

    def create_raw_input(self, msg_type: type, topic: str, qos, callback: Callable[[bytes], None]) -> "RawInput":
        """A raw subscription that no executor sees: `take_pending` hands its messages to `callback`.

        At kHz rates the executor's per-message work (a middleware listener event, a dispatch, a Python call
        through the task machinery) costs more than the callback; taking straight from the reader's queue, a
        batch at a time, does not (spin_batched calls take_pending every poll period)."""
        from rclpy.impl.implementation_singleton import rclpy_implementation

        check_is_valid_msg_type(msg_type)
        with self.handle:
            handle = rclpy_implementation.Subscription(self.handle, msg_type, topic, qos.get_c_qos_profile())
        source = RawInput(topic, msg_type, handle, callback)
        self.raw_inputs.append(source)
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


class StopRequest:
    """SIGINT / SIGTERM set a flag (main thread only; elsewhere signals keep their current meaning)."""

    def __init__(self) -> None:
        self.requested = False
        self.signal_name = ""
        self.futures: list[Future] = []   # completed on a stop, so a spin waiting on them returns
        self._previous: dict[int, Any] = {}
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._previous[sig] = signal.signal(sig, self._handle)

    def _handle(self, signum: int, frame: Any) -> None:
        # a repeated signal changes nothing: the drain is bounded, and finalising must not be interrupted
        self.requested = True
        self.signal_name = signal.Signals(signum).name
        for future in self.futures:
            if not future.done():
                future.set_result(None)

    def __call__(self) -> bool:
        return self.requested

    def restore(self) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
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


def run_node(factory: Callable[..., ManagedNode], args: Sequence[str] | None, name: str,
             executor_kind: str = "events", drain_on_stop: bool = True) -> int:
    """init -> node -> spin (or node.run) -> drain -> close -> shutdown; returns the exit code.

    `factory(context=...)` builds the node; a UserError there or later is one logged error line and exit
    code 2. A node with a `run(should_stop)` method drives itself (the player); others are spun."""
    stop = StopRequest()
    context = rclpy.Context()
    rclpy.init(args=list(args) if args is not None else sys.argv, context=context,
               signal_handler_options=SignalHandlerOptions.NO)
    node: ManagedNode | None = None
    executor = None
    code = EXIT_OK
    interrupted = False
    try:
        try:
            node = factory(context=context)
        except UserError as exc:
            rclpy.logging.get_logger(name).error(str(exc))
            return EXIT_USER_ERROR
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
        stop.restore()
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
    return code
