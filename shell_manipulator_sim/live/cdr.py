"""Message bytes without message objects: header stamp and signal values read straight from little-endian CDR
(RawDecoder), header-stamped messages and batch tables written into serialised templates (RawEncoder,
SampleBatchEncoder, TopicEncoder), and rosgraph_msgs/Clock. At kHz rates building and converting a message
object in Python costs more than the numbers; these give the bytes and values the offline bag code does."""
from __future__ import annotations

import math
import struct
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

STRUCT_CODES = {"float64": "d", "float32": "f", "int8": "b", "uint8": "B", "int16": "h", "uint16": "H",
                "int32": "i", "uint32": "I", "int64": "q", "uint64": "Q", "bool": "?", "byte": "B", "char": "B",
                "octet": "B"}
SEC_NS = 1_000_000_000
CDR_LE_HEADER = b"\x00\x01\x00\x00"      # the encapsulation header of little-endian CDR
_STAMP = struct.Struct("<iI")
_U32 = struct.Struct("<I")


def stamp_of(msg: Any) -> float:
    """Header stamp in seconds, with the same float operations as io.bags.stamp_seconds."""
    stamp = msg.header.stamp
    return stamp.sec + stamp.nanosec * 1e-9


def stamp_parts(t_ns: int) -> tuple[int, int]:
    """(sec, nanosec) of a stamp in integer nanoseconds."""
    return divmod(t_ns, SEC_NS)


def encode_clock(t_ns: int) -> bytes:
    """rosgraph_msgs/Clock at `t_ns` as CDR bytes."""
    return CDR_LE_HEADER + _STAMP.pack(*divmod(t_ns, SEC_NS))


def rosbags_deserializer(msg_type: str) -> Callable[[bytes], Any]:
    """bytes -> message object of `msg_type` by rosbags (either byte order)."""
    from ..io.bags import typestore

    ts = typestore()
    return lambda data: ts.deserialize_cdr(data, msg_type)


class RawDecoder:
    """Header stamp and signal values straight from the CDR bytes of a raw subscription, without building a
    message object (the cost that limits a Python subscriber at kHz rates).

    The byte offsets come from the compare core's layout walk (io.fastread.message_layout) of the first
    message of each length, and are re-used for every message whose string and sequence length words match;
    any other message (big-endian, another layout) is deserialised by `deserialize` (bytes -> message object;
    default rosbags, a node passes rclpy's) and read through the SignalSpec. Stamps use the arithmetic of
    io.bags.stamp_seconds, values are the float64 of the field: the numbers are those the offline bag reader
    gives. A signal whose sequence element is absent reads as nan.
    """

    def __init__(self, msg_type: str, signals: Sequence[Any], deserialize: Callable[[bytes], Any] | None = None):
        from ..io.bags import typestore
        from ..io.fastread import flat_path

        self.msg_type, self.signals = msg_type, list(signals)
        self.deserialize = deserialize or rosbags_deserializer(msg_type)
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
            readers.append(None if leaf is None else (struct.Struct("<" + STRUCT_CODES[leaf[1]]), leaf[0]))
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
        msg = self.deserialize(data)
        return stamp_of(msg), [s.read(msg) for s in self.signals]


def _flat(path: Sequence[tuple[str, int | None]]) -> tuple:
    return tuple(x for name, index in path for x in ((name,) if index is None else (name, index)))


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
        self.fields = []
        for path in paths:
            offset, base = layout.leaves[_flat(path)]
            self.fields.append((struct.Struct("<" + STRUCT_CODES[base]), offset))

    def encode(self, t_ns: int, *values: float) -> bytes:
        buf = bytearray(self.template)
        _STAMP.pack_into(buf, 4, *divmod(t_ns, SEC_NS))
        for (packer, offset), value in zip(self.fields, values):
            packer.pack_into(buf, offset, value)
        return bytes(buf)


class TopicEncoder:
    """CDR bytes of one sim topic from a template serialised once (constants and sequence elements in place),
    with the stamp and the signal values packed in: the bytes io.bags.SignalBagWriter.write_topic writes."""

    _CODES = {"float64": "d", "float32": "f"}

    def __init__(self, spec: Any, keys: Sequence[str]):
        from ..io.bags import default_message, typestore
        from ..io.fastread import message_layout

        ts = typestore()
        msg = default_message(spec.msg_type)
        for name, value in spec.constants.items():
            setattr(msg, name, list(value) if isinstance(value, (list, tuple)) else value)
        lengths: dict[str, int] = {}
        for key in keys:
            path = spec.signals[key].path
            if len(path) == 1 and path[0][1] is not None:
                lengths[path[0][0]] = max(lengths.get(path[0][0], 0), path[0][1] + 1)
        for name, length in lengths.items():
            setattr(msg, name, np.full(length, np.nan))
        msg.header.frame_id = spec.frame_id
        self.template = bytes(ts.serialize_cdr(msg, spec.msg_type))
        layout = message_layout(ts.fielddefs, spec.msg_type, self.template)
        self.fields = []
        for key in keys:
            offset, base = layout.leaves[_flat(spec.signals[key].path)]
            self.fields.append((struct.Struct("<" + self._CODES[base]), offset))

    def encode(self, t_ns: int, values: Sequence[float]) -> bytes:
        buf = bytearray(self.template)
        _STAMP.pack_into(buf, 4, *divmod(t_ns, SEC_NS))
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
        buf = bytearray(CDR_LE_HEADER)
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
