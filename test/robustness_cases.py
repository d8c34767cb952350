"""Bad inputs of the robustness suite (test_robustness*.py), made in a directory the test gives.

Bags: a small good rig session (and its sim counterpart) written with io.bags.SignalBagWriter, then damaged
the way real files go wrong: the mcap cut short, bytes overwritten, metadata.yaml deleted, no messages, a
needed topic left out, a configured topic name carrying another message type (written with rosbags' Writer
directly), NaN / inf samples, stamps out of order, the clock (and the stamps) jumping back.

YAML: a good file (a shipped one) edited: an unknown key, a value with a unit, a value out of range, a
syntax error, cut short, absent.

Each maker returns (path, text): `text` is what the one error line must contain (the thing it names).
"""
from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from shell_manipulator_sim.io.bags import SignalBagWriter, default_message, stamp_fields, typestore
from shell_manipulator_sim.topics import load_topics
from shell_manipulator_sim.yamlio import dump_yaml, load_yaml

ROOT = Path(__file__).resolve().parent.parent
CATALOG = load_topics()

RATE = 1000.0          # Hz: small bags, still enough samples for conditioning and alignment
DURATION = 1.0         # s
RIG_SIGNALS = {        # signal -> topic key (rig and sim)
    "piston_position": "piston", "pressure_rodless": "pressure_rodless", "pressure_rod": "pressure_rod",
    "hub_angle": "hub_joint", "strain_beam1": "strain_beam1",
}
PRESSURE_TOPIC = CATALOG.topic("rig", "pressure_rodless")
PISTON_TOPIC = CATALOG.topic("rig", "piston")


def signal_values(key: str, t: np.ndarray) -> np.ndarray:
    """Smooth, physically sized signals: a 1 Hz stroke of the piston, pressures around 4 and 2 MPa."""
    wave = np.sin(2 * np.pi * 1.0 * t) + 0.3 * np.sin(2 * np.pi * 3.0 * t + 0.5)
    if key == "piston_position":
        return 0.05 + 0.03 * wave
    if key == "pressure_rodless":
        return 4.0e6 + 1.0e6 * wave
    if key == "pressure_rod":
        return 2.0e6 - 0.5e6 * wave
    if key == "hub_angle":
        return -math.pi + 0.2 * wave
    return 1e-4 * wave


def stamps(duration: float = DURATION, rate: float = RATE) -> np.ndarray:
    return np.arange(1, int(round(duration * rate)) + 1) / rate


def write_rig_bag(path: Path, namespace: str = "rig", signals=tuple(RIG_SIGNALS), t: np.ndarray | None = None,
                  edit: Callable[[str, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None,
                  clock: np.ndarray | None = None, compress: bool = False) -> Path:
    """A session of `signals` on one time base; `edit(key, t, values) -> (t, values)` damages a signal."""
    t = stamps() if t is None else t
    by_topic: dict[str, tuple[np.ndarray, dict]] = {}
    for key in signals:
        tt, values = t, signal_values(key, t)
        if edit is not None:
            tt, values = edit(key, tt.copy(), values.copy())
        entry = by_topic.setdefault(RIG_SIGNALS[key], (tt, {}))
        entry[1][key] = values
    with SignalBagWriter(path, compress=compress) as bag:
        for topic, (tt, values) in by_topic.items():
            # log times in increasing order, as a recorder writes them, whatever the header stamps do
            log = np.round((np.arange(tt.size) + 1) / RATE * 1e9).astype(np.int64)
            bag.write_topic(namespace, topic, tt, values, log_times_ns=log)
        if clock is not None:
            # as recorded: log times increase while the clock's content goes back
            ts = typestore()
            spec = CATALOG.clock()
            Clock, Time = ts.types[spec.msg_type], ts.types["builtin_interfaces/msg/Time"]
            for k, tc in enumerate(clock):
                sec, nanosec = stamp_fields(float(tc))
                bag.write_message(spec, int(round((k + 1) / RATE * 1e9)), Clock(clock=Time(sec=sec, nanosec=nanosec)))
    return path


def write_sim_bag(path: Path) -> Path:
    """The simulation counterpart of the good rig bag (same signals, slightly different)."""
    t = np.arange(0, int(round(DURATION * RATE)) + 1) / RATE
    with SignalBagWriter(path) as bag:
        for key, topic in RIG_SIGNALS.items():
            bag.write_topic("sim", topic, t, {key: 1.01 * signal_values(key, t)})
    return path


def _mcap(bag: Path) -> Path:
    return next(bag.glob("*.mcap"))


# ------------------------------------------------------------------------------------------ bag damage
def bag_missing(tmp: Path, namespace: str = "rig") -> tuple[Path, str]:
    path = tmp / f"no_such_bag_{namespace}"
    return path, str(path)


def bag_truncated(tmp: Path, namespace: str = "rig") -> tuple[Path, str]:
    path = write_rig_bag(tmp / f"truncated_{namespace}", namespace)
    data = _mcap(path)
    data.write_bytes(data.read_bytes()[: data.stat().st_size // 2])
    return path, str(path)


def bag_overwritten(tmp: Path, namespace: str = "rig") -> tuple[Path, str]:
    """Bytes in the middle of the data overwritten (a bad sector, a botched copy)."""
    path = write_rig_bag(tmp / f"overwritten_{namespace}", namespace)
    data = _mcap(path)
    raw = bytearray(data.read_bytes())
    middle = len(raw) // 3
    raw[middle:middle + 64] = b"\xa5" * 64
    data.write_bytes(bytes(raw))
    return path, str(path)


def bag_no_metadata(tmp: Path, namespace: str = "rig") -> tuple[Path, str]:
    path = write_rig_bag(tmp / f"no_metadata_{namespace}", namespace)
    (path / "metadata.yaml").unlink()
    return path, "metadata"


def bag_garbage_metadata(tmp: Path, namespace: str = "rig") -> tuple[Path, str]:
    path = write_rig_bag(tmp / f"garbage_metadata_{namespace}", namespace)
    (path / "metadata.yaml").write_text("rosbag2_bagfile_information: {version: 9\n")
    return path, "metadata.yaml"


def bag_empty(tmp: Path, namespace: str = "rig") -> tuple[Path, str]:
    path = tmp / f"empty_{namespace}"
    with SignalBagWriter(path):
        pass
    return path, str(path)


def bag_missing_topic(tmp: Path, namespace: str = "rig") -> tuple[Path, str]:
    """Everything but the rodless-chamber pressure (needed by identify-friction, --pressures, refine)."""
    path = write_rig_bag(tmp / f"missing_topic_{namespace}", namespace,
                         signals=[k for k in RIG_SIGNALS if k != "pressure_rodless"])
    return path, "pressure_rodless"


def bag_wrong_type(tmp: Path, namespace: str = "rig") -> tuple[Path, str]:
    """The good session, but the rod-chamber pressure topic (a configured name every bag-reading entry point
    needs) carries JointState messages; written with rosbags' Writer directly."""
    from rosbags.rosbag2 import Writer

    t = stamps()
    path = tmp / f"wrong_type_{namespace}"
    target = CATALOG.topic(namespace, "pressure_rod")
    wrong = CATALOG.topic(namespace, "piston").msg_type
    writer = Writer(path, version=9)
    writer.open()
    ts = typestore()
    conns = {}
    for topic_key in dict.fromkeys(RIG_SIGNALS.values()):
        topic = CATALOG.topic(namespace, topic_key)
        msg_type = wrong if topic.name == target.name else topic.msg_type
        conns[topic.name] = (writer.add_connection(topic.name, msg_type, typestore=ts), msg_type)
    for ti in t:
        for conn, msg_type in conns.values():
            msg = default_message(msg_type)
            ns = int(round(ti * 1e9))
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
            writer.write(conn, ns, bytes(ts.serialize_cdr(msg, msg_type)))
    writer.close()
    return path, f"{target.name} has type {wrong}"


def _nan_in_pressure(key, t, values):
    if key == "pressure_rodless":
        values[t.size // 2] = math.nan
    return t, values


def bag_nan(tmp: Path, namespace: str = "rig") -> tuple[Path, str]:
    """One NaN in a scalar field (the rodless-chamber pressure)."""
    return write_rig_bag(tmp / f"nan_{namespace}", namespace, edit=_nan_in_pressure), "NaN"


def _inf_everywhere(key, t, values):
    values[t.size // 2] = math.inf
    return t, values


def bag_inf(tmp: Path, namespace: str = "rig") -> tuple[Path, str]:
    """+inf at mid-session in every signal (in a JointState position too, where NaN would mean 'absent')."""
    return write_rig_bag(tmp / f"inf_{namespace}", namespace, edit=_inf_everywhere), "inf"


def _shuffled(key, t, values):
    i = t.size // 2
    t[[i, i + 1]] = t[[i + 1, i]]              # two samples swapped: the stamps go back by one interval
    return t, values


def bag_non_monotonic(tmp: Path, namespace: str = "rig") -> tuple[Path, str]:
    return write_rig_bag(tmp / f"non_monotonic_{namespace}", namespace, edit=_shuffled), "back|not increasing"


def _restart(key, t, values):
    t[t.size // 2:] -= 0.4                     # the DAQ clock restarts 0.4 s back at mid-session
    return t, values


def bag_clock_back(tmp: Path, namespace: str = "rig") -> tuple[Path, str]:
    """/clock and the header stamps jump back by 0.4 s at mid-session (a replay restarted, a clock reset)."""
    t = stamps()
    clock = t.copy()
    clock[t.size // 2:] -= 0.4
    return write_rig_bag(tmp / f"clock_back_{namespace}", namespace, edit=_restart, clock=clock), \
        "back|not increasing"


BAG_CASES: dict[str, Callable[..., tuple[Path, str]]] = {
    "missing": bag_missing, "truncated": bag_truncated, "overwritten": bag_overwritten,
    "no_metadata": bag_no_metadata, "garbage_metadata": bag_garbage_metadata, "empty": bag_empty,
    "missing_topic": bag_missing_topic, "wrong_type": bag_wrong_type, "nan": bag_nan, "inf": bag_inf,
    "non_monotonic": bag_non_monotonic, "clock_back": bag_clock_back,
}


# ----------------------------------------------------------------------------------------- YAML damage
def set_dotted(data, dotted: str, value) -> None:
    """data[a][b][c] = value for "a.b.c" ("topics.0.rate_hz": list indices too); parents must exist."""
    parts = dotted.split(".")
    node = data
    for part in parts[:-1]:
        node = node[int(part)] if isinstance(node, list) else node[part]
    last = parts[-1]
    if isinstance(node, list):
        node[int(last)] = value
    else:
        node[last] = value


def yaml_cases(source: Path, tmp: Path, edits: dict[str, tuple[str, object, str]]) -> dict[str, tuple[Path, str]]:
    """Bad versions of the YAML file `source` in `tmp`: `edits` maps a case name to (dotted key, new value,
    text the error line must contain) applied to the parsed file; then the generic damage every loader
    must name: a syntax error, the file cut in half, absent, empty, not a mapping, not text.

    Returns {case: (path, expected text)}; every error line must also name the file."""
    tmp.mkdir(parents=True, exist_ok=True)
    stem = source.stem
    cases: dict[str, tuple[Path, str]] = {}
    for name, (dotted, value, expected) in edits.items():
        data = load_yaml(source)
        set_dotted(data, dotted, value)
        path = tmp / f"{stem}_{name}.yaml"
        path.write_text(dump_yaml(data))
        cases[name] = (path, expected)
    text = source.read_text()
    syntax = tmp / f"{stem}_syntax.yaml"
    syntax.write_text(text + "\n  - [unclosed: {\n")
    cases["syntax"] = (syntax, "invalid YAML")
    cut = tmp / f"{stem}_cut.yaml"
    cut.write_text(text[: len(text) // 2])          # mid-line: a missing key, a bad value or a syntax error
    cases["truncated"] = (cut, "")
    cases["missing"] = (tmp / f"{stem}_missing.yaml", "file not found")
    empty = tmp / f"{stem}_empty.yaml"
    empty.write_text("")
    cases["empty"] = (empty, "must be a mapping")
    listing = tmp / f"{stem}_list.yaml"
    listing.write_text("- 1\n- 2\n")
    cases["not_mapping"] = (listing, "must be a mapping")
    binary = tmp / f"{stem}_binary.yaml"
    binary.write_bytes(b"\xff\xfe\x00\x81 not text")
    cases["binary"] = (binary, "cannot read")
    return cases


def snapshot(directory: Path) -> dict[str, tuple[int, int]]:
    """Every file below `directory` (hidden and temporary ones too) with its size and mtime."""
    out = {}
    for p in sorted(directory.rglob("*")):
        st = p.lstat()
        out[str(p.relative_to(directory))] = (st.st_size, st.st_mtime_ns) if p.is_file() else (0, 0)
    return out
