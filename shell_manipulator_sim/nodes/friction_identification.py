"""friction_identification: cylinder friction identified from a recorded bag or a window of live rig topics.

    ros2 run shell_manipulator_sim friction_identification --ros-args -p bag_path:=bags/friction_id_clean \\
        -p out_path:=identified.yaml
    ros2 run shell_manipulator_sim friction_identification --ros-args -p window:=30.0   # live rig topics

Runs the identification of `shell-manipulator identify-friction` (identify.identify_data: conditioning, force
balance of the rig terms file, MELPSO / DE runs, polish, uncertainty), logs its progress (data, each run, the
result), publishes the result on the latched /identification/friction_parameters (DiagnosticArray: a summary
status with the fit errors, then one status per parameter with value, unit, std error, free, identifiable)
and writes the rig parameter file with the identified friction section (`out_path`, atomically; the file
`load_params` reads, as `identify-friction --out` writes it). The node stays up afterwards so that late
subscribers receive the latched result (exit_when_done: exit once published and written).

Parameters
    bag_path          rosbag2 with the rig signals the rig terms need (piston_position, pressures / forces)
    window            s of live rig topics (header-stamp span) to collect instead of a bag (0 = use bag_path)
    rig_terms         force-balance rig terms: a file or a shipped name in config/identification (default: the
                      params_file's force_balance.rig_terms, else shell_cylinder); `rig` is the old name
    model             lugre_film | lugre | stribeck | coulomb_viscous ("" = the rig terms' default model)
    method            auto | ls | melpso | de (auto: least squares for models linear in their parameters)
    runs, seed        independent runs with seeds seed .. seed + runs - 1
    particles, iterations, polish   optimiser settings (as the CLI's --particles, --iterations, --no-polish)
    params_file, overrides          the base rig parameters the written file extends ("" = config/rig.yaml)
    out_path          parameter file to write ("" = none)
    exit_when_done    exit (code 0) after publishing and writing
    type_check_period s between checks that the live topics' publishers have the msg_configs type (window mode)
    qos_profile       msg_configs (reliable, default) or sensor_data (best effort: takes best-effort publishers
                      too) for the live rig topics

All parameters are read-only. Topic names are relative to the node's namespace.
"""
from __future__ import annotations

import math
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import UserError
from ..topics import TopicCatalog, load_topics
from ..live.cdr import RawDecoder
from ..live.diagnostics import status_value
from ._common import (EXIT_FAILURE, EXIT_OK, EXIT_USER_ERROR, ManagedNode, NodeConfigError, declare, positive,
                      qos_profile_parameter, raw_decoder, required_message_class, run_node, steady_clock,
                      subscription_qos, wrong_publisher_types)

NODE_NAME = "friction_identification"
PROGRESS_PERIOD = 1.0        # s between progress lines while a live window fills


def parameter_units(params, motion: str = "linear") -> dict[str, str]:
    """Units of the friction parameters and force-balance terms along the rig terms' motion (linear, rotary)."""
    from ..identify.names import balance_units, friction_units

    return {**friction_units(motion), **balance_units(motion)}


def result_statuses(result, units: dict[str, str], name: str, source: str, out_path: str):
    """The DiagnosticStatus list of an IdentificationResult: summary first, then one per parameter."""
    from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

    def kv(key: str, value: Any) -> KeyValue:
        return KeyValue(key=key, value=status_value(value))

    summary = DiagnosticStatus()
    summary.name = f"{name}: fit"
    summary.hardware_id = source
    summary.level = DiagnosticStatus.WARN if result.unidentifiable else DiagnosticStatus.OK
    summary.message = (f"{result.model} ({result.method}, {len(result.runs)} run(s)): mean |error| "
                       f"{result.mean_abs_error_N:.4g} N, RMSE {result.rmse_N:.4g} N")
    summary.values = [kv(k, v) for k, v in {
        "model": result.model, "method": result.method, "runs": len(result.runs),
        "film_form": result.film_form, "zeta_reading": result.zeta_reading,
        "mean_abs_error_N": result.mean_abs_error_N, "rmse_N": result.rmse_N,
        "evaluations": result.evaluations, "wall_time_s": result.wall_time_s,
        "matching_points": result.data.get("matching_points"), "duration_s": result.data.get("duration_s"),
        "free": ",".join(result.free), "unidentifiable": ",".join(result.unidentifiable),
        "at_bounds": ",".join(result.at_bounds), "source": source, "params_file": out_path}.items()]
    out = [summary]
    for pname, value in result.parameters.items():
        status = DiagnosticStatus()
        status.name = f"{name}: {pname}"
        status.hardware_id = source
        free = pname in result.free
        reason = result.identifiability.get(pname, "")
        status.level = DiagnosticStatus.WARN if reason else DiagnosticStatus.OK
        status.message = f"{value:.6g} {units.get(pname, '')}".strip() + ("" if free else " (held)")
        status.values = [kv("value", value), kv("unit", units.get(pname, "")),
                         kv("std_error", result.std_errors.get(pname, math.nan)), kv("free", free),
                         kv("identifiable", not reason), kv("reason", reason)]
        out.append(status)
    return out


class LiveWindow:
    """Samples of the signals the rig terms need, until every one spans `window` s of header stamps."""

    def __init__(self, signals: Sequence[str], window: float):
        self.signals, self.window = list(signals), window
        self.clear()

    def clear(self) -> None:
        self.t: dict[str, list[float]] = {k: [] for k in self.signals}
        self.v: dict[str, list[float]] = {k: [] for k in self.signals}

    def add(self, key: str, t: float, value: float) -> bool:
        """False when the stamp goes back (the collection should restart)."""
        ts = self.t[key]
        if ts and t < ts[-1]:
            return False
        ts.append(t)
        self.v[key].append(value)
        return True

    def span(self, key: str) -> float:
        ts = self.t[key]
        return ts[-1] - ts[0] if len(ts) > 1 else 0.0

    @property
    def full(self) -> bool:
        return all(self.span(k) >= self.window for k in self.signals)

    def series(self, catalog: TopicCatalog) -> dict:
        from ..io.bags import Series

        out = {}
        for key in self.signals:
            topic, spec = catalog.signal("rig", key)
            out[key] = Series(np.asarray(self.t[key]), np.asarray(self.v[key]), spec.unit, topic.name)
        return out


class FrictionIdentificationNode(ManagedNode):
    def __init__(self, context=None, parameter_overrides=None, catalog: TopicCatalog | None = None):
        super().__init__(NODE_NAME, context=context, parameter_overrides=parameter_overrides or [])
        from ..identify.data import load_identification_data, required_signals
        from ..identify.fit import DEFAULT_RIG_TERMS, METHODS, MODEL_PARAMETERS, differentiator_for, resolve_method
        from ..identify.rig_terms import load_rig_terms
        from ..live.config import load_node_params

        self.catalog = catalog or load_topics()
        self.bag_path = str(declare(self, "bag_path", "", "rosbag2 with the rig signals"))
        window = declare(self, "window", 0.0, "s of live rig topics to collect (0: use bag_path)")
        rig_terms = str(declare(self, "rig_terms", "", "force-balance rig terms: file or shipped name (default: the "
                                                        "params_file's force_balance.rig_terms, else shell_cylinder)"))
        old_rig = str(declare(self, "rig", "", "deprecated name of rig_terms"))
        self.model = str(declare(self, "model", "", "friction model (default: the rig terms')"))
        self.method = str(declare(self, "method", "auto", "auto, ls, melpso or de"))
        self.runs = declare(self, "runs", 1, "independent runs")
        self.seed = declare(self, "seed", 0, "seed of the first run")
        self.particles = declare(self, "particles", 50, "swarm / population size")
        self.iterations = declare(self, "iterations", 300, "iterations / generations")
        self.polish = bool(declare(self, "polish", True, "local least-squares polish after each run"))
        params_file = str(declare(self, "params_file", "", "base rig parameter file (default config/rig.yaml)"))
        overrides = declare(self, "overrides", [], "dotted.key=value overrides of the parameter file")
        self.out_path = str(declare(self, "out_path", "", "parameter file to write"))
        self.exit_when_done = bool(declare(self, "exit_when_done", False, "exit once published and written"))
        type_period = declare(self, "type_check_period", 0.5, "s between publisher type checks")
        self.qos_profile = qos_profile_parameter(self)

        self.window = positive(self, "window", window, allow_zero=True)
        type_period = positive(self, "type_check_period", type_period)
        if bool(self.bag_path) == (self.window > 0):
            raise NodeConfigError("parameters bag_path and window: give one of them (a bag, or seconds of live "
                                  "rig topics)")
        if self.method not in METHODS:
            raise NodeConfigError(f"parameter method={self.method!r}: use {' or '.join(METHODS)}")
        for pname, low in (("runs", 1), ("seed", 0), ("particles", 4), ("iterations", 1)):
            value = getattr(self, pname)
            if value < low:
                raise NodeConfigError(f"parameter {pname}={value!r}: must be an integer >= {low}")
        if self.out_path and not Path(self.out_path).parent.is_dir():
            raise NodeConfigError(f"parameter out_path: directory {Path(self.out_path).parent} does not exist")
        self.params = load_node_params(params_file, overrides)
        if old_rig:
            self.get_logger().warning("parameter rig is deprecated: use rig_terms (the same thing)")
        rig = rig_terms or old_rig or self.params.force_balance.rig_terms or DEFAULT_RIG_TERMS
        self.terms = load_rig_terms(rig)
        self.rig_source = rig
        self.model = self.model or self.terms.default_model
        if self.model not in MODEL_PARAMETERS:
            raise NodeConfigError(f"parameter model={self.model!r}: use {', '.join(MODEL_PARAMETERS)}")
        try:
            self.method = resolve_method(self.method, self.model, self.terms)
        except UserError as exc:
            raise NodeConfigError(f"parameter method: {exc}") from None
        self.units = parameter_units(self.params, self.terms.motion)

        spec = self.catalog.topic("identification", "friction_parameters")
        from diagnostic_msgs.msg import DiagnosticArray

        self.result_spec = spec
        self.publisher = self.create_publisher(DiagnosticArray, self.topic_name(spec.name), spec.qos.to_rclpy())
        self.result = None
        self._live_subscriptions = []
        self.error: tuple[int, str] | None = None
        self.thread: threading.Thread | None = None
        self.published = False
        self.started = time.monotonic()
        log = self.get_logger()
        if self.bag_path:
            self.source = self.bag_path
            log.info(f"reading {self.bag_path} (rig terms {self.rig_source})")
            data = load_identification_data(self.bag_path, self.terms, differentiator_for(self.method))
            self._start_fit(data)
        else:
            self.source = f"live window of {self.window:g} s"
            self.live = LiveWindow(required_signals(self.terms), self.window)
            self._subscribe(type_period)
            log.info(f"collecting {self.window:g} s of {', '.join(self.live.signals)} (rig terms {self.rig_source})")
        self.create_timer(0.05, self._poll, clock=steady_clock())

    # -- live window
    def _subscribe(self, type_period: float) -> None:
        by_topic: dict[str, tuple[Any, list]] = {}
        for key in self.live.signals:
            topic, signal = self.catalog.signal("rig", key)
            by_topic.setdefault(topic.name, (topic, []))[1].append((key, signal))
        self.subscriptions_: list[Any] | None = []
        self._live_subscriptions: list[Any] = []
        self._expected = {}
        for name, (topic, members) in by_topic.items():
            cls = required_message_class(topic.msg_type, name)
            decoder = raw_decoder(topic.msg_type, [s for _, s in members], cls)
            keys = [k for k, _ in members]
            self._live_subscriptions.append(self.create_subscription(
                cls, self.topic_name(name), self._callback(self.resolved_name(name), keys, decoder),
                subscription_qos(topic.qos, self.qos_profile), raw=True))
            self._expected[self.resolved_name(name)] = topic.msg_type
        self._type_timer = self.create_timer(type_period, self._check_types, clock=steady_clock())
        self._progress_timer = self.create_timer(PROGRESS_PERIOD, self._log_progress, clock=steady_clock())

    def _callback(self, name: str, keys: list[str], decoder: RawDecoder) -> Callable[[bytes], None]:
        def callback(data: bytes) -> None:
            self.activity += 1
            if self.subscriptions_ is None:
                return
            t, values = decoder.decode(data)
            for key, value in zip(keys, values):
                if value != value:        # a sequence without this field
                    continue
                if not self.live.add(key, t, value):
                    self.get_logger().warning(f"{name}: stamps went back to {t:.6f} s: collecting the window "
                                              f"again")
                    self.live.clear()
                    self.live.add(key, t, value)
            if self.live.full:
                self.subscriptions_ = None       # taken apart by _poll: not from inside its own callback

        return callback

    def _log_progress(self) -> None:
        if self.subscriptions_ is None:
            return
        spans = ", ".join(f"{k} {self.live.span(k):.2f} s" for k in self.live.signals)
        self.get_logger().info(f"collected {spans} of {self.window:g} s")

    def _check_types(self) -> None:
        problems = wrong_publisher_types(self, self._expected)
        if problems:
            self.finish(EXIT_USER_ERROR, "; ".join(problems))

    def _window_complete(self) -> None:
        from ..identify.data import condition
        from ..identify.fit import differentiator_for

        for sub in self._live_subscriptions:
            self.destroy_subscription(sub)
        self._live_subscriptions = []
        self.destroy_timer(self._type_timer)
        self.destroy_timer(self._progress_timer)
        signals = self.live.series(self.catalog)
        counts = ", ".join(f"{k} {len(s)}" for k, s in signals.items())
        self.get_logger().info(f"window complete ({counts} samples)")
        try:
            data = condition(signals, self.terms, self.source, differentiator_for(self.method))
        except UserError as exc:
            self.finish(EXIT_USER_ERROR, str(exc))
            return
        self._start_fit(data)

    # -- the fit (in a worker thread: the executor keeps serving while it runs)
    def _start_fit(self, data) -> None:
        self.get_logger().info(
            f"identifying {self.model} by {self.method}: {data.t.size} samples at {1.0 / data.dt:g} Hz "
            f"({data.t[-1] - data.t[0]:.2f} s), {data.n_match} matching points; {self.runs} run(s) of "
            f"{self.particles} particles x {self.iterations} iterations")
        self.thread = threading.Thread(target=self._fit, args=(data,), name="identification", daemon=True)
        self.thread.start()

    def _mapper(self, function, tasks):
        """The runs one after another, each logged (identify.fit takes any map-like callable)."""
        tasks = list(tasks)
        for i, task in enumerate(tasks, 1):
            if self.finished:
                raise _Cancelled()
            run = function(task)
            self.get_logger().info(f"run {i}/{len(tasks)} (seed {run.seed}): mean |error| "
                                   f"{run.mean_abs_error_N:.4g} N, RMSE {run.rmse_N:.4g} N, {run.evaluations} "
                                   f"evaluations, {run.wall_time_s:.2f} s")
            yield run

    def _fit(self, data) -> None:
        from ..identify.fit import identify_data

        try:
            # an unidentifiable parameter's std error overflows to inf: reported as such, not as a warning
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                result, _ = identify_data(data, self.terms, self.params, self.model, self.method, self.runs,
                                          self.seed, self.particles, self.iterations, self.polish,
                                          mapper=self._mapper)
            self.result = result
        except _Cancelled:
            pass
        except UserError as exc:
            self.error = (EXIT_USER_ERROR, str(exc))
        except Exception as exc:  # a failed fit: one line, not a traceback in the log
            self.error = (EXIT_FAILURE, f"identification failed: {exc.__class__.__name__}: {exc}")

    def _poll(self) -> None:
        if self.window > 0 and self.subscriptions_ is None and self._live_subscriptions:
            self._window_complete()
        if self.error is not None:
            code, message = self.error
            self.error = None
            self.finish(code, message)
            return
        if self.result is None or self.published:
            return
        self.published = True
        self._publish(self.result)

    def _publish(self, result) -> None:
        from diagnostic_msgs.msg import DiagnosticArray

        log = self.get_logger()
        if self.out_path:
            from ..identify.params_file import write_params_file

            write_params_file(Path(self.out_path), self.params, result, self.rig_source)
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        array.header.frame_id = self.result_spec.frame_id
        array.status = result_statuses(result, self.units, self.get_name(), self.source, self.out_path)
        self.publisher.publish(array)
        free = ", ".join(f"{n} {result.parameters[n]:.6g}" for n in result.free)
        log.info(f"identified {result.model}: {free}; mean |error| {result.mean_abs_error_N:.4g} N, RMSE "
                 f"{result.rmse_N:.4g} N ({time.monotonic() - self.started:.1f} s)")
        if result.unidentifiable:
            log.warning(f"not identifiable from this record: {', '.join(result.unidentifiable)}")
        log.info(f"published on {self.result_spec.name} (latched)"
                 + (f"; wrote {self.out_path}" if self.out_path else ""))
        if self.exit_when_done:
            from rclpy.duration import Duration

            self.publisher.wait_for_all_acked(Duration(seconds=5))
            self.finish(EXIT_OK)

    def close(self, interrupted: bool) -> None:
        if self.thread is not None and self.thread.is_alive():
            self.get_logger().info("stopped before the identification finished")
        elif not self.published and self.bag_path == "" and getattr(self, "subscriptions_", None) is not None:
            spans = ", ".join(f"{k} {self.live.span(k):.2f} s" for k in self.live.signals)
            self.get_logger().info(f"stopped while collecting ({spans} of {self.window:g} s)")


class _Cancelled(Exception):
    pass


def main(args: Sequence[str] | None = None) -> int:
    def factory(context):
        return FrictionIdentificationNode(context=context)

    return run_node(factory, args if args is not None else sys.argv, NODE_NAME, executor_kind="events",
                    doc=__doc__)


if __name__ == "__main__":
    sys.exit(main())
