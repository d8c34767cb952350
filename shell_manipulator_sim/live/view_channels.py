"""What the live view (nodes/live_view.py) bridges to Foxglove, without ROS: one channel per msg_configs topic
of the sim, rig and comparison namespaces, its ROS 2 schema (the .msg text with its dependencies, as rosbag2
writes it into mcap: schema encoding ros2msg, message encoding cdr, so the bytes go through untouched), and
the display-rate thinning.

Thinning: a topic whose catalog rate is above the display rate is passed at most once per 1/display_rate of
its header stamps (the session's time base, the one the comparison aligns on: sim and rig are thinned on the
same grid); a stamp that goes back (a new run, a looped bag) starts the grid again. Messages without a header
(the comparison's _error_batch arrays) are thinned on their arrival time. A topic at or below the display rate
(status, statistics) passes whole. Thinning decides what the view shows, never what the other nodes get: the
view's subscriptions are best effort (nodes/live_view.py), so a slow view cannot hold back a reliable
publisher's deliveries to the comparison or the recorder.
"""
from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass

from ..topics import TopicCatalog, TopicSpec

BRIDGED_NAMESPACES = ("sim", "rig", "comparison")
SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"
CHANNEL_NAMES = ("relative", "resolved")
HEADERLESS_TYPES = ("std_msgs/msg/Float64MultiArray",)
_STAMP = struct.Struct("<iI")       # std_msgs/Header.stamp after the 4-byte CDR encapsulation header


@dataclass(frozen=True)
class ViewChannel:
    """One bridged topic: the msg_configs spec, the Foxglove channel name, schema and thinning interval."""

    spec: TopicSpec
    channel_name: str
    schema: str
    has_header: bool
    min_interval_ns: int       # 0: every message passes


def message_definition(msg_type: str) -> str:
    """The ros2msg schema text of a type: its .msg text, then each dependency after a line of 80 '=' and
    'MSG: pkg/msg/Name' (what rosbag2 and the Foxglove app read)."""
    from ..io.bags import typestore

    text, _ = typestore().generate_msgdef(msg_type, ros_version=2)
    return text


def bridged_topics(catalog: TopicCatalog, namespaces: Sequence[str] = BRIDGED_NAMESPACES) -> list[TopicSpec]:
    unknown = [ns for ns in namespaces if ns not in BRIDGED_NAMESPACES]
    if unknown:
        raise ValueError(f"namespaces {unknown}: the live view bridges {', '.join(BRIDGED_NAMESPACES)}")
    return [spec for ns in namespaces for spec in catalog.topics(ns)]


def view_channels(catalog: TopicCatalog, display_rate_hz: float, node_namespace: str = "",
                  channel_names: str = "relative",
                  namespaces: Sequence[str] = BRIDGED_NAMESPACES) -> list[ViewChannel]:
    """The channels of a live view in `node_namespace` ('/rig_a' or ''). `channel_names` relative: the
    msg_configs names (/sim/hub_joint), so the one shipped layout and the recorded bags fit every rig's view;
    resolved: the full ROS name (/rig_a/sim/hub_joint). display_rate_hz 0: no thinning."""
    if channel_names not in CHANNEL_NAMES:
        raise ValueError(f"channel_names {channel_names!r}: use {' or '.join(CHANNEL_NAMES)}")
    prefix = node_namespace.rstrip("/") if channel_names == "resolved" else ""
    schemas: dict[str, str] = {}
    out = []
    for spec in bridged_topics(catalog, namespaces):
        if spec.msg_type not in schemas:
            schemas[spec.msg_type] = message_definition(spec.msg_type)
        out.append(ViewChannel(spec=spec, channel_name=prefix + spec.name, schema=schemas[spec.msg_type],
                               has_header=spec.msg_type not in HEADERLESS_TYPES,
                               min_interval_ns=thinning_interval_ns(spec, display_rate_hz)))
    return out


def thinning_interval_ns(spec: TopicSpec, display_rate_hz: float) -> int:
    """The least stamp step shown of a topic at a display rate: 0 (all) at rate 0 or a topic not above it."""
    if not display_rate_hz >= 0:
        raise ValueError(f"display rate {display_rate_hz!r}: must be >= 0")
    if display_rate_hz == 0 or spec.rate_hz <= display_rate_hz:
        return 0
    return int(round(1e9 / display_rate_hz))


def header_stamp_ns(data: bytes) -> int:
    """The header stamp of a raw CDR message whose first field is a std_msgs/Header."""
    sec, nanosec = _STAMP.unpack_from(data, 4)
    return sec * 1_000_000_000 + nanosec


class Thinning:
    """Per-channel display-rate thinning (see the module docstring). `admit(i, t_ns)` says whether message
    time t_ns of channel i is shown; `passed` and `thinned` count both outcomes per channel."""

    def __init__(self, intervals_ns: Sequence[int]):
        self.reset(intervals_ns)

    def reset(self, intervals_ns: Sequence[int]) -> None:
        """New intervals (a display rate set at run time): the grids start again, the counts stay."""
        if hasattr(self, "passed") and len(intervals_ns) != len(self.passed):
            raise ValueError("one interval per channel")
        self.intervals = list(intervals_ns)
        self.next_ns: list[int | None] = [None] * len(self.intervals)
        self.last_ns: list[int | None] = [None] * len(self.intervals)
        if not hasattr(self, "passed"):
            self.passed = [0] * len(self.intervals)
            self.thinned = [0] * len(self.intervals)

    def admit(self, index: int, t_ns: int) -> bool:
        interval = self.intervals[index]
        if interval:
            due, last = self.next_ns[index], self.last_ns[index]
            if due is not None and last is not None and last <= t_ns < due:
                self.thinned[index] += 1
                return False
            # on the grid t0 + k interval from the first stamp of the run (a late message does not shift it)
            if due is None or t_ns < last or t_ns >= due + interval:
                self.next_ns[index] = t_ns + interval
            else:
                self.next_ns[index] = due + interval
            self.last_ns[index] = t_ns
        self.passed[index] += 1
        return True


# ------------------------------------------------------------------------ errors shown from the batches
# The comparison publishes its per-sample /comparison/<signal>_error topics only while someone subscribes to
# them (2 kHz per signal, about a core on a small machine for six signals), the _error_batch ones (one message
# per alignment pass, the same numbers) likewise. The view takes the batches and shows the per-sample channels
# from them: the comparison's load does not change because a view is open.
def batch_rows(data: bytes):
    """The (n, 4) rows stamp_s, error, sim, rig of a raw _error_batch message (std_msgs/Float64MultiArray as
    nodes/comparison.py writes it: layout.dim[0] = ("sample", n, 4n), data row-major, the trailing 4n
    float64)."""
    import numpy as np

    label = struct.unpack_from("<I", data, 8)[0]                 # dim count at 4, then the first label
    offset = 12 + label
    offset += (-(offset - 4)) % 4                                  # CDR aligns from the encapsulation header
    rows = struct.unpack_from("<I", data, offset)[0]
    return np.frombuffer(data, "<f8", rows * 4, len(data) - rows * 32).reshape(rows, 4)


def error_sample_encoder(catalog: TopicCatalog, error: TopicSpec):
    """The comparison's own encoder of its per-sample error message (x = sim - rig, y = sim, z = rig, stamped
    with the rig stamp; live/cdr.RawEncoder): the batch's float64 stamps rounded to ns as the comparison rounds
    them, so the view's bytes are the comparison's."""
    from .cdr import RawEncoder

    base = error.key[:-len("_error")]
    paths = [catalog.signal("comparison", f"{base}_{part}")[1].path for part in ("error", "sim", "rig")]
    return RawEncoder(error.msg_type, error.frame_id, paths)


def error_topic_of_batch(catalog: TopicCatalog, batch: TopicSpec) -> TopicSpec | None:
    """/comparison/hub_angle_error for /comparison/hub_angle_error_batch (None for any other topic)."""
    if batch.namespace != "comparison" or not batch.key.endswith("_error_batch"):
        return None
    return catalog.topic("comparison", batch.key[:-len("_batch")])
