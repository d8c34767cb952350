"""The topic catalogue (msg_configs/topics.yaml): the one place topic names, types and field meanings live.

    catalog = load_topics()
    spec = catalog.topic("sim", "hub_joint")           # TopicSpec: name /sim/hub_joint, type, rate, QoS
    topic, signal = catalog.signal("rig", "pressure_rod")
    value = signal.read(msg)                            # float (nan when a sequence field is short)

Validation checks every type against the Jazzy typestore (rosbags), every field path against the message
definition (numeric leaf), units against `units.py`, that every signal message has a header, and that
names are unique.
"""
from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

from . import resources, units
from .errors import ConfigError
from .yamlio import load_yaml

_NUMERIC = {"float64", "float32", "int8", "int16", "int32", "int64", "uint8", "uint16", "uint32", "uint64"}
_QOS_KEYS = {"reliability": {"reliable", "best_effort"}, "durability": {"volatile", "transient_local"},
             "history": {"keep_last", "keep_all"}}
_PATH_PART = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)(?:\[(\d+)\])?$")
GLOBAL_NAMESPACE = "global"


@dataclass(frozen=True)
class QosSpec:
    name: str
    reliability: str
    durability: str
    history: str
    depth: int

    def to_rclpy(self):
        """The rclpy QoSProfile (imports rclpy, so only nodes call this)."""
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

        return QoSProfile(
            reliability=ReliabilityPolicy.RELIABLE if self.reliability == "reliable" else ReliabilityPolicy.BEST_EFFORT,
            durability=(DurabilityPolicy.TRANSIENT_LOCAL if self.durability == "transient_local"
                        else DurabilityPolicy.VOLATILE),
            history=HistoryPolicy.KEEP_LAST if self.history == "keep_last" else HistoryPolicy.KEEP_ALL,
            depth=self.depth,
        )


@dataclass(frozen=True)
class SignalSpec:
    key: str
    field: str
    unit: str
    description: str
    path: tuple[tuple[str, int | None], ...]

    def read(self, msg: Any) -> float:
        """The signal's value in `msg` (rosbags or rclpy message object); nan if a sequence is too short."""
        node = msg
        for name, index in self.path:
            node = getattr(node, name)
            if index is not None:
                if len(node) <= index:
                    return math.nan
                node = node[index]
        return float(node)


@dataclass(frozen=True)
class TopicSpec:
    key: str
    namespace: str
    name: str
    msg_type: str
    frame_id: str
    rate_hz: float
    qos: QosSpec
    constants: Mapping[str, Any]
    signals: Mapping[str, SignalSpec] = field(default_factory=dict)


class TopicCatalog:
    """All topics by (namespace, key), by full name, and all signals by (namespace, signal key)."""

    def __init__(self, topics: list[TopicSpec], namespaces: Mapping[str, str], source: str):
        self.source = source
        self.namespaces = dict(namespaces)
        self._topics = list(topics)
        self._by_key = {(t.namespace, t.key): t for t in topics}
        self._by_name = {t.name: t for t in topics}
        self._signals = {(t.namespace, s): (t, spec) for t in topics for s, spec in t.signals.items()}

    def topics(self, namespace: str | None = None) -> list[TopicSpec]:
        return [t for t in self._topics if namespace is None or t.namespace == namespace]

    def topic(self, namespace: str, key: str) -> TopicSpec:
        try:
            return self._by_key[(namespace, key)]
        except KeyError:
            raise ConfigError(self.source, f"{namespace}.{key}", "no such topic in msg_configs") from None

    def by_name(self, name: str) -> TopicSpec | None:
        return self._by_name.get(name)

    def signal(self, namespace: str, signal_key: str) -> tuple[TopicSpec, SignalSpec]:
        try:
            return self._signals[(namespace, signal_key)]
        except KeyError:
            raise ConfigError(self.source, f"{namespace}.{signal_key}", "no such signal in msg_configs") from None

    def signal_keys(self, namespace: str) -> list[str]:
        return [s for (ns, s) in self._signals if ns == namespace]

    def has_signal(self, namespace: str, signal_key: str) -> bool:
        return (namespace, signal_key) in self._signals

    def clock(self) -> TopicSpec:
        return self.topic(GLOBAL_NAMESPACE, "clock")


def default_topics_path() -> Path:
    return resources.msg_configs_dir() / "topics.yaml"


@lru_cache(maxsize=8)
def _cached(path: str) -> TopicCatalog:
    return parse_topics(load_yaml(path), path)


def load_topics(path: str | Path | None = None) -> TopicCatalog:
    """Load and validate the catalogue (cached per path: it is read once per process)."""
    return _cached(str(Path(path) if path is not None else default_topics_path()))


def _fielddefs():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY).fielddefs


def _parse_path(text: str, msg_type: str, fielddefs, fail) -> tuple[tuple[str, int | None], ...]:
    parts = []
    current = msg_type
    pieces = text.split(".")
    for depth, piece in enumerate(pieces):
        match = _PATH_PART.match(piece)
        if not match:
            fail(f"bad field path {text!r}")
        name, index = match.group(1), match.group(2)
        fields = dict(fielddefs[current][1])
        if name not in fields:
            fail(f"{current} has no field {name!r}")
        kind, detail = fields[name]
        kind = getattr(kind, "name", kind)
        last = depth == len(pieces) - 1
        if kind in ("SEQUENCE", "ARRAY"):
            if index is None:
                fail(f"field {name!r} of {current} is a sequence: give an index, e.g. {name}[0]")
            (inner_kind, inner), _ = detail
            inner_kind = getattr(inner_kind, "name", inner_kind)
            if inner_kind == "BASE":
                if not last or inner[0] not in _NUMERIC:
                    fail(f"field {text!r} of {msg_type} is not numeric")
            else:
                current = inner
        elif kind == "BASE":
            if index is not None or not last or detail[0] not in _NUMERIC:
                fail(f"field {text!r} of {msg_type} is not a numeric scalar")
        else:  # nested message
            if last:
                fail(f"field {text!r} of {msg_type} is a message, not a number")
            current = detail
        parts.append((name, int(index) if index is not None else None))
    return tuple(parts)


def parse_topics(raw: Any, source: str = "<topics>") -> TopicCatalog:
    def fail(key: str, message: str):
        raise ConfigError(source, key, message)

    if not isinstance(raw, Mapping):
        fail("", "must be a mapping")
    for key in raw:
        if key not in ("version", "namespaces", "qos", "topics"):
            fail(str(key), "unknown key")
    for key in ("version", "namespaces", "qos", "topics"):
        if key not in raw:
            fail(key, "missing key")
    if raw["version"] != 1:
        fail("version", f"unsupported version {raw['version']!r} (expected 1)")
    namespaces = raw["namespaces"]
    if not isinstance(namespaces, Mapping) or not namespaces:
        fail("namespaces", "must be a non-empty mapping of name -> description")
    for name in namespaces:
        if not isinstance(name, str) or not re.match(r"^[a-z][a-z0-9_]*$", name):
            fail(f"namespaces.{name}", "must be a lower-case identifier")
    allowed_namespaces = set(namespaces) | {GLOBAL_NAMESPACE}

    qos_profiles: dict[str, QosSpec] = {}
    if not isinstance(raw["qos"], Mapping):
        fail("qos", "must be a mapping")
    for name, body in raw["qos"].items():
        where = f"qos.{name}"
        if not isinstance(body, Mapping):
            fail(where, "must be a mapping")
        for key in body:
            if key not in (*_QOS_KEYS, "depth"):
                fail(f"{where}.{key}", "unknown key")
        values = {}
        for key, choices in _QOS_KEYS.items():
            if key not in body:
                fail(f"{where}.{key}", "missing key")
            if not isinstance(body[key], str) or body[key] not in choices:
                fail(f"{where}.{key}", f"must be one of {', '.join(sorted(choices))}, got {body[key]!r}")
            values[key] = body[key]
        depth = body.get("depth")
        if isinstance(depth, bool) or not isinstance(depth, int) or depth < 1:
            fail(f"{where}.depth", f"must be a positive integer, got {depth!r}")
        qos_profiles[name] = QosSpec(name=name, depth=depth, **values)

    fielddefs = _fielddefs()
    topics: list[TopicSpec] = []
    seen_names: dict[str, str] = {}
    seen_signals: dict[tuple[str, str], str] = {}
    if not isinstance(raw["topics"], list):
        fail("topics", "must be a list")
    required = ("key", "name", "namespaces", "type", "frame_id", "rate_hz", "qos", "signals")
    for i, entry in enumerate(raw["topics"]):
        where = f"topics[{i}]"
        if not isinstance(entry, Mapping):
            fail(where, "must be a mapping")
        label = f"topics[{entry.get('key', i)}]"
        for key in entry:
            if key not in (*required, "constants"):
                fail(f"{label}.{key}", "unknown key")
        for key in required:
            if key not in entry:
                fail(f"{label}.{key}", "missing key")
        key, msg_type = entry["key"], entry["type"]
        if not isinstance(key, str) or not re.match(r"^[a-z][a-z0-9_]*$", key):
            fail(f"{label}.key", "must be a lower-case identifier")
        if not isinstance(msg_type, str) or msg_type not in fielddefs:
            fail(f"{label}.type", f"unknown message type {msg_type!r} (not in the Jazzy common interfaces)")
        field_names = {name for name, _ in fielddefs[msg_type][1]}
        if entry["signals"] and "header" not in field_names:
            fail(f"{label}.type", f"{msg_type} has no header: every signal message must carry a stamp")
        if not isinstance(entry["namespaces"], list) or not entry["namespaces"]:
            fail(f"{label}.namespaces", "must be a non-empty list")
        if not all(isinstance(n, str) for n in entry["namespaces"]):
            fail(f"{label}.namespaces", "must be a list of namespace names")
        if not isinstance(entry["qos"], str) or entry["qos"] not in qos_profiles:
            fail(f"{label}.qos", f"unknown QoS profile {entry['qos']!r}")
        if not isinstance(entry["frame_id"], str):
            fail(f"{label}.frame_id", "must be a string")
        rates = entry["rate_hz"]
        if not isinstance(rates, Mapping):
            fail(f"{label}.rate_hz", "must be a mapping of namespace -> Hz")
        constants = entry.get("constants", {}) or {}
        if not isinstance(constants, Mapping):
            fail(f"{label}.constants", "must be a mapping of field -> value")
        for name in constants:
            if name not in field_names:
                fail(f"{label}.constants.{name}", f"{msg_type} has no field {name!r}")
        if not isinstance(entry["signals"], Mapping):
            fail(f"{label}.signals", "must be a mapping")
        signals: dict[str, SignalSpec] = {}
        for signal_key, body in entry["signals"].items():
            swhere = f"{label}.signals.{signal_key}"
            if not isinstance(body, Mapping):
                fail(swhere, "must be a mapping")
            for k in body:
                if k not in ("field", "unit", "description"):
                    fail(f"{swhere}.{k}", "unknown key")
            for k in ("field", "unit", "description"):
                if k not in body:
                    fail(f"{swhere}.{k}", "missing key")
            if not units.is_known(str(body["unit"])):
                fail(f"{swhere}.unit", f"unknown unit {body['unit']!r}")
            path = _parse_path(str(body["field"]), msg_type, fielddefs, lambda m, w=swhere: fail(f"{w}.field", m))
            signals[signal_key] = SignalSpec(signal_key, str(body["field"]), str(body["unit"]),
                                             str(body["description"]), path)
        for namespace in entry["namespaces"]:
            if namespace not in allowed_namespaces:
                fail(f"{label}.namespaces", f"unknown namespace {namespace!r}")
            if namespace not in rates:
                fail(f"{label}.rate_hz.{namespace}", "missing key")
            rate = rates[namespace]
            if isinstance(rate, bool) or not isinstance(rate, (int, float)) or rate < 0:
                fail(f"{label}.rate_hz.{namespace}", f"must be a number >= 0, got {rate!r}")
            name = entry["name"]
            if namespace == GLOBAL_NAMESPACE:
                if not str(name).startswith("/"):
                    fail(f"{label}.name", "a global topic name must be absolute")
                full = str(name)
            else:
                if not re.match(r"^[a-z][a-z0-9_]*$", str(name)):
                    fail(f"{label}.name", "must be a relative lower-case name")
                full = f"/{namespace}/{name}"
            if full in seen_names:
                fail(f"{label}.name", f"{full} is declared twice")
            seen_names[full] = key
            for signal_key in signals:
                if (namespace, signal_key) in seen_signals:
                    fail(f"{label}.signals.{signal_key}", f"signal {signal_key} already carried by "
                         f"/{namespace}/{seen_signals[(namespace, signal_key)]}")
                seen_signals[(namespace, signal_key)] = str(name)
            topics.append(TopicSpec(key=key, namespace=namespace, name=full, msg_type=msg_type,
                                    frame_id=entry["frame_id"], rate_hz=float(rate), qos=qos_profiles[entry["qos"]],
                                    constants=dict(constants), signals=dict(signals)))
        for namespace in rates:
            if namespace not in entry["namespaces"]:
                fail(f"{label}.rate_hz.{namespace}", "rate for a namespace the topic is not in")
    return TopicCatalog(topics, namespaces, source)
