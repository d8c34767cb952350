"""Parameter values of the nodes, checked without ROS: type coercion, the parsed forms of 'auto'-like
values, the rig parameters a node loads. Errors are one line naming the parameter (NodeConfigError)."""
from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from ..errors import ConfigError, UserError


class NodeConfigError(UserError):
    """A node parameter is missing or invalid; the message names the parameter (the log line names the node)."""


TYPE_WORDS = {bool: "true or false", int: "an integer", float: "a number", str: "a string", list: "a list"}


def value_kind(value: Any) -> type:
    for kind in (bool, int, float, str):
        if isinstance(value, kind):
            return kind
    return list


def coerce_value(name: str, value: Any, default: Any, element: type = str) -> Any:
    """A given parameter value in the type of its default where the meaning is clear (an integer for a float
    parameter, a whole float such as 10.0 for an integer one, an empty list of any type for a list), else a
    NodeConfigError naming the parameter."""
    want, got = value_kind(default), value_kind(value)
    if want is got and want is not list:
        return value
    if want is float and got is int:
        return float(value)
    if want is int and got is float and math.isfinite(value) and float(value).is_integer():
        return int(value)
    if want is list and got is list:
        items = list(value)
        if not items:
            return []
        expected = element if not default else value_kind(default[0])
        out = []
        for item in items:
            try:
                out.append(coerce_value(name, item, expected()))
            except NodeConfigError:
                raise NodeConfigError(f"parameter {name}={value!r}: give a list of "
                                      f"{TYPE_WORDS[expected].split(' ', 1)[-1]}s") from None
        return out
    raise NodeConfigError(f"parameter {name}={value!r}: must be {TYPE_WORDS[want]}")


def positive_value(name: str, value: Any, allow_zero: bool = False) -> float:
    """A finite number > 0 (>= 0 with allow_zero) as float, else a NodeConfigError naming the parameter."""
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise NodeConfigError(f"parameter {name}={value!r}: must be a number") from None
    if not math.isfinite(value) or value < 0 or (value == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise NodeConfigError(f"parameter {name}={value!r}: must be a finite number {bound}")
    return value


def number_value(name: str, value: Any, allow_zero: bool = False) -> float:
    """As positive_value, but only for numbers (not the text '3' nor a boolean)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise NodeConfigError(f"parameter {name}={value!r}: must be a number")
    return positive_value(name, value, allow_zero=allow_zero)


def flag_value(name: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise NodeConfigError(f"parameter {name}={value!r}: must be true or false")
    return value


def parse_publish_clock(value: Any) -> bool | None:
    """true / false, or None for auto."""
    if isinstance(value, bool):
        return value
    if isinstance(value, str) and value.strip().lower() in ("auto", "true", "false"):
        text = value.strip().lower()
        return None if text == "auto" else text == "true"
    raise NodeConfigError(f"parameter publish_clock={value!r}: use true, false or auto")


def clock_publishing(setting: bool | None, pressure: bool, sim_time: bool, namespace: str) -> tuple[bool, str]:
    """Whether a simulator publishes the global /clock, and a note when auto decided against it in a namespace.

    auto (setting None): in valve mode without use_sim_time the node is the time source of its stamps, but
    only without a namespace: /clock is global, and two namespaced rigs side by side would both drive it
    (every use_sim_time node would see time go back); a namespaced rig publishes it only when asked."""
    if setting is not None:
        return setting, ""
    if pressure or sim_time:
        return False, ""
    if namespace.strip("/"):
        return False, (f"not publishing the global /clock in namespace {namespace}: rigs side by side would all "
                       f"drive it and time would go back for every use_sim_time node (publish_clock:=true if "
                       f"this rig is the one time source)")
    return True, ""


def parse_time_origin(value: Any) -> float | None:
    """Seconds, or None for 'first_sample'."""
    if isinstance(value, str):
        text = value.strip().lower()
        if text == "first_sample":
            return None
        try:
            value = float(text)
        except ValueError:
            raise NodeConfigError(f"parameter time_origin={value!r}: give seconds or first_sample") from None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(float(value)):
        raise NodeConfigError(f"parameter time_origin={value!r}: give seconds or first_sample")
    return float(value)


def parse_tolerance(value: Any, where: str) -> float | str | None:
    """Seconds, 'auto' or None ('none' or empty)."""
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


def load_node_params(params_file: str, overrides: Sequence[str]):
    """Rig parameters from a node's params_file and overrides parameters (errors name the parameter)."""
    from ..params import load_params

    for item in overrides:
        if "=" not in str(item):
            raise NodeConfigError(f"parameter overrides: {item!r} is not dotted.key=value")
    try:
        return load_params(params_file or None, [str(o) for o in overrides])
    except ConfigError as exc:
        if exc.source == "--set":         # the override itself, not the file
            raise NodeConfigError(f"parameter overrides: {exc.key}: {exc.message}") from None
        raise


def load_run_params(params_file: str, overrides: Sequence[str], drive_mode: str):
    """The rig parameters of the node: file + overrides, motion.drive_mode from the node's parameter."""
    from ..params import replace_params

    params = load_node_params(params_file, overrides)
    if drive_mode and drive_mode != params.motion.drive_mode:
        params = replace_params(params, {"motion.drive_mode": drive_mode})
    return params
