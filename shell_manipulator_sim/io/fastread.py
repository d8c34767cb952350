"""Fast bag reading: the numbers of `io.bags.read_signals` without deserialising every message.

rosbags' generic deserialiser builds one Python object per message (~80k messages/s). Here:
* raw messages come from the chunks of an indexed MCAP file directly (decompressed with rosbags' own
  function, records indexed by a compiled scan), or, for other storages, from rosbags' raw iterator;
* each topic's raw CDR is decoded with numpy: the byte offsets of the wanted fields are found by walking one
  message against its type definition (the bag's own definitions, as the generic reader uses); every other
  message with the same length and the same string / sequence length words has the same layout, which is
  checked for all of them at once. Messages that do not fit (big-endian, malformed) go to the generic
  deserialiser;
* pieces are put in rosbags' order (log time, then position in the file).
The result is identical to read_signals: same samples, same order, same float conversions, NaN dropped
(tested on mcap, zstd mcap and sqlite3). One leniency: a string field with invalid UTF-8 in an otherwise
well-formed message is not decoded here, so it is not an error here as it is for the generic reader.

    series = read_signals_fast(bag, "rig", progress=bar.update)
    scan = scan_bag(bag)       # per topic: type, count, header-stamp and log-time spans, order problems
"""
from __future__ import annotations

import math
import struct
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numba
import numpy as np

from ..errors import BagError, DataError, one_line
from ..topics import SignalSpec, TopicCatalog, load_topics
from .bags import Series, _open_reader, signals_by_topic, stamp_seconds

BATCH = 32768     # messages per topic held as raw bytes before decoding

_SIZES = {"float64": 8, "float32": 4, "int8": 1, "uint8": 1, "int16": 2, "uint16": 2, "int32": 4, "uint32": 4,
          "int64": 8, "uint64": 8, "bool": 1, "byte": 1, "char": 1, "octet": 1}
_DTYPES = {"float64": "<f8", "float32": "<f4", "int8": "i1", "uint8": "u1", "int16": "<i2", "uint16": "<u2",
           "int32": "<i4", "uint32": "<u4", "int64": "<i8", "uint64": "<u8", "bool": "u1", "byte": "u1",
           "char": "u1", "octet": "u1"}
_U32 = struct.Struct("<I")
STAMP_SEC = ("header", "stamp", "sec")
STAMP_NANOSEC = ("header", "stamp", "nanosec")


class _LayoutError(Exception):
    pass


@dataclass(frozen=True)
class Layout:
    """Byte offsets of the numeric leaves of one message, and the length words its layout depends on."""

    size: int
    leaves: dict[tuple, tuple[int, str]]      # flat path -> (offset, base type)
    length_words: tuple[tuple[int, int], ...]  # (offset, value) of every string length / sequence count


def _kind(kind: Any) -> str:
    return getattr(kind, "name", str(kind))


def message_layout(fielddefs: dict, msg_type: str, raw: bytes) -> Layout:
    """Walk one little-endian CDR message of `msg_type`; _LayoutError if it does not parse exactly."""
    if len(raw) < 4 or raw[0] != 0 or raw[1] != 1:
        raise _LayoutError("not little-endian CDR")
    leaves: dict[tuple, tuple[int, str]] = {}
    words: list[tuple[int, int]] = []
    pos = 4
    size = len(raw)

    def align(p: int, n: int) -> int:
        return p + (-(p - 4)) % n

    def u32(p: int) -> int:
        if p + 4 > size:
            raise _LayoutError("truncated")
        return _U32.unpack_from(raw, p)[0]

    def base(type_name: str, path: tuple) -> None:
        nonlocal pos
        if type_name in ("string", "wstring"):
            pos = align(pos, 4)
            n = u32(pos)
            words.append((pos, n))
            pos += 4 + n * (1 if type_name == "string" else 4)
        else:
            n = _SIZES[type_name]
            pos = align(pos, n)
            leaves[path] = (pos, type_name)
            pos += n

    def walk(type_name: str, prefix: tuple) -> None:
        nonlocal pos
        for name, (kind, detail) in fielddefs[type_name][1]:
            kind = _kind(kind)
            path = prefix + (name,)
            if kind == "BASE":
                base(detail[0], path)
            elif kind == "NAME":
                walk(detail, path)
            elif kind in ("ARRAY", "SEQUENCE"):
                (inner_kind, inner), length = detail
                inner_kind = _kind(inner_kind)
                if kind == "SEQUENCE":
                    pos = align(pos, 4)
                    length = u32(pos)
                    words.append((pos, length))
                    pos += 4
                if inner_kind == "BASE" and inner[0] not in ("string", "wstring"):
                    n = _SIZES[inner[0]]
                    if length:
                        pos = align(pos, n)
                    if length > size:
                        raise _LayoutError("sequence longer than the message")
                    for i in range(length):
                        leaves[path + (i,)] = (pos + i * n, inner[0])
                    pos += length * n
                else:
                    if length > size:
                        raise _LayoutError("sequence longer than the message")
                    for i in range(length):
                        if inner_kind == "BASE":
                            base(inner[0], path + (i,))
                        else:
                            walk(inner, path + (i,))
            else:
                raise _LayoutError(f"field kind {kind}")
            if pos > size:
                raise _LayoutError("truncated")

    walk(msg_type, ())
    if not (pos <= size <= pos + 3):   # the generic deserialiser accepts up to 3 trailing bytes
        raise _LayoutError("size mismatch")
    return Layout(size=size, leaves=leaves, length_words=tuple(words))


def flat_path(spec: SignalSpec) -> tuple:
    out: list = []
    for name, index in spec.path:
        out.append(name)
        if index is not None:
            out.append(index)
    return tuple(out)


def _column(rows: np.ndarray, offset: int, type_name: str) -> np.ndarray:
    """One field of every row as float64 (the same value float() gives on the decoded message)."""
    n = _SIZES[type_name]
    raw = np.ascontiguousarray(rows[:, offset:offset + n])
    return raw.view(_DTYPES[type_name]).reshape(-1).astype(np.float64)


@numba.njit(cache=True)
def _scan_chunk(buf, out_channel, out_log, out_offset, out_length):
    """Index the message records (opcode 0x05) of an uncompressed MCAP chunk: channel id, log time, data
    offset and length. Returns the number of messages, or -1 - position of a malformed record."""
    n = 0
    p = 0
    size = buf.size
    while p < size:
        if p + 9 > size:
            return -1 - p
        op = buf[p]
        length = 0
        for k in range(8):
            length |= np.int64(buf[p + 1 + k]) << (8 * k)
        body = p + 9
        if length < 0 or body + length > size:
            return -1 - p
        if op == 0x05:
            if length < 22:
                return -1 - p
            out_channel[n] = np.int64(buf[body]) | (np.int64(buf[body + 1]) << 8)
            t = np.int64(0)
            for k in range(8):
                t |= np.int64(buf[body + 6 + k]) << (8 * k)
            out_log[n] = t
            out_offset[n] = body + 22
            out_length[n] = length - 22
            n += 1
        p = body + length
    return n


class _Decoded:
    """Per-topic decoded pieces with their order keys (log time, file sequence)."""

    def __init__(self, keys: list[str]):
        self.log: list[np.ndarray] = []
        self.seq: list[np.ndarray] = []
        self.stamps: list[np.ndarray] = []
        self.values: dict[str, list[np.ndarray]] = {k: [] for k in keys}

    def add(self, log, seq, stamps, values) -> None:
        self.log.append(log)
        self.seq.append(seq)
        self.stamps.append(stamps)
        for k, v in values.items():
            self.values[k].append(v)

    def ordered(self, sort: bool) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        if not self.log:
            return np.empty(0), {k: np.empty(0) for k in self.values}
        stamps = np.concatenate(self.stamps)
        values = {k: np.concatenate(v) for k, v in self.values.items()}
        if sort:
            # rosbags' order: by log time, ties by chunk position in the file, then position in the chunk
            order = np.lexsort((np.concatenate(self.seq), np.concatenate(self.log)))
            if np.any(order[1:] < order[:-1]):
                stamps = stamps[order]
                values = {k: v[order] for k, v in values.items()}
        return stamps, values


class _TopicDecoder:
    """Decodes the messages of one topic (given as a byte buffer with offsets and lengths) into stamps and
    the values of its wanted signals; messages that do not fit the fast layout go to the generic path."""

    def __init__(self, reader, topic_name: str, msg_type: str, specs: list[SignalSpec], path: Path):
        self.reader, self.topic, self.msg_type, self.specs, self.path = reader, topic_name, msg_type, specs, path
        self.fielddefs = reader.typestore.fielddefs
        self.paths = {s.key: flat_path(s) for s in specs}
        # a NaN in a scalar field is bad data; in a sequence element it is io.bags' "not recorded" marker
        self.scalar = [s.key for s in specs if all(index is None for _, index in s.path)]
        self.nan_count: dict[str, int] = {k: 0 for k in self.scalar}
        self.nan_first: dict[str, float] = {k: math.inf for k in self.scalar}
        self.out = _Decoded(list(self.paths))
        self.fast_messages = 0
        self.generic_messages = 0

    def decode(self, buf: np.ndarray, offsets: np.ndarray, lengths: np.ndarray, log: np.ndarray,
               seq: np.ndarray) -> None:
        n = offsets.size
        if not n:
            return
        stamps = np.full(n, np.nan)
        values = {k: np.full(n, np.nan) for k in self.paths}
        first = lengths[0]
        groups = [np.arange(n)] if np.all(lengths == first) else [np.flatnonzero(lengths == L)
                                                                  for L in np.unique(lengths)]
        for idx in groups:
            for i in self._decode_group(buf, offsets, int(lengths[idx[0]]), idx, stamps, values):
                raw = buf[offsets[i]:offsets[i] + lengths[i]].tobytes()
                self._decode_generic(raw, int(log[i]), int(i), stamps, values)
        for key in self.scalar:
            bad = np.isnan(values[key])
            if bad.any():
                self.nan_count[key] += int(np.count_nonzero(bad))
                self.nan_first[key] = min(self.nan_first[key], float(stamps[bad].min()))
        self.out.add(log, seq, stamps, values)

    def _decode_group(self, buf, offsets, size, idx, stamps, values) -> np.ndarray:
        """Decode messages idx (all `size` bytes long) sharing the first one's layout; return the rest."""
        o0 = int(offsets[idx[0]])
        try:
            layout = message_layout(self.fielddefs, self.msg_type, buf[o0:o0 + size].tobytes())
        except (_LayoutError, KeyError):
            return idx
        if STAMP_SEC not in layout.leaves or STAMP_NANOSEC not in layout.leaves:
            return idx
        starts = offsets[idx]
        if idx.size > 1 and np.all(np.diff(starts) == size):   # contiguous: a view, no copy
            rows = buf[starts[0]:starts[0] + size * idx.size].reshape(idx.size, size)
        else:
            rows = buf[starts[:, None] + np.arange(size)]
        same = (rows[:, 0] == 0) & (rows[:, 1] == 1)
        for offset, value in layout.length_words:
            same &= np.ascontiguousarray(rows[:, offset:offset + 4]).view("<u4").reshape(-1) == value
        good = idx[same]
        if good.size:
            rows_good = rows if same.all() else rows[same]
            sec_off, sec_type = layout.leaves[STAMP_SEC]
            ns_off, ns_type = layout.leaves[STAMP_NANOSEC]
            # stamp_seconds: sec + nanosec * 1e-9 with the same float operations
            stamps[good] = _column(rows_good, sec_off, sec_type) + _column(rows_good, ns_off, ns_type) * 1e-9
            for key, path in self.paths.items():
                leaf = layout.leaves.get(path)
                if leaf is not None:       # absent (short sequence): nan, dropped like SignalSpec.read
                    values[key][good] = _column(rows_good, *leaf)
            self.fast_messages += int(good.size)
        return idx[~same]

    def _decode_generic(self, raw: bytes, log_time: int, i: int, stamps, values) -> None:
        try:
            msg = self.reader.deserialize(raw, self.msg_type)
        except Exception as exc:
            raise BagError(f"{self.path}: {self.topic}: message at log time {log_time * 1e-9:.6f} s cannot be "
                           f"decoded: {exc.__class__.__name__}") from None
        self.generic_messages += 1
        stamps[i] = stamp_seconds(msg.header.stamp)
        for spec in self.specs:
            values[spec.key][i] = spec.read(msg)

    def series(self, sort: bool) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        stamps, values = self.out.ordered(sort)
        out = {}
        for key, v in values.items():
            keep = ~np.isnan(v)
            out[key] = (stamps[keep], v[keep])
        return out


def _bag_error(path: Path, exc: Exception) -> BagError:
    if isinstance(exc, BagError):
        return exc
    return BagError(f"{path}: cannot read bag: {exc.__class__.__name__}: {one_line(exc)}")


def _mcap_storage(reader):
    """The single indexed MCAP storage of an AnyReader over one bag, or None (then rosbags iterates)."""
    try:
        (bag,) = reader.readers
        directory = bag.storage
        if getattr(directory.metadata, "compression_mode", "") not in ("", None, "none"):
            return None
        (storage,) = directory.storages
        if type(storage).__name__ != "McapReader" or not storage.chunks:
            return None
        return storage
    except Exception:
        return None


def _chunk_sources(reader, path: Path, topics: set[str], progress):
    """(topic, buf, offsets, lengths, log, seq) per topic per chunk, in file order, from an indexed MCAP file;
    None when the bag is not one (the caller falls back to `_generic_sources`)."""
    storage = _mcap_storage(reader)
    if storage is None:
        return None
    from rosbags.rosbag2.storage_mcap import decompress

    channels = {c.id: c.topic for c in storage.connections if c.topic in topics}

    def generate():
        seq0 = 0
        with open(storage.path, "rb") as f:
            for chunk in sorted(storage.chunks, key=lambda c: c.chunk_start_offset):
                if not any(chunk.channel_count.get(cid, 0) for cid in channels):
                    continue
                try:
                    f.seek(chunk.chunk_start_offset + 9 + 24)
                    (crc,) = struct.unpack("<I", f.read(4))
                    f.seek(chunk.chunk_start_offset + 9 + 40 + len(chunk.compression))
                    data = f.read(chunk.compressed_size)
                    if len(data) != chunk.compressed_size:
                        raise BagError(f"{path}: cannot read bag: truncated chunk at byte {chunk.chunk_start_offset}")
                    raw = decompress(data, chunk.compression, chunk.uncompressed_size, crc)
                except Exception as exc:
                    raise _bag_error(path, exc) from None
                buf = np.frombuffer(raw, dtype=np.uint8)
                cap = buf.size // 31 + 1
                ch, log = np.empty(cap, np.int64), np.empty(cap, np.int64)
                off, ln = np.empty(cap, np.int64), np.empty(cap, np.int64)
                n = _scan_chunk(buf, ch, log, off, ln)
                if n < 0:
                    raise BagError(f"{path}: cannot read bag: malformed record in the chunk at byte "
                                   f"{chunk.chunk_start_offset}")
                ch, log, off, ln = ch[:n], log[:n], off[:n], ln[:n]
                seq = seq0 + np.arange(n)
                seq0 += n
                if progress is not None:
                    progress(int(np.count_nonzero(np.isin(ch, list(channels)))))
                for cid, topic in channels.items():
                    mask = ch == cid
                    if mask.any():
                        sel = np.flatnonzero(mask)
                        order = np.argsort(log[sel], kind="stable")   # rosbags sorts each chunk by log time
                        sel = sel[order]
                        yield topic, buf, off[sel], ln[sel], log[sel], seq[sel]

    return generate()


def _generic_sources(reader, path: Path, topics: set[str], progress):
    """The same tuples from rosbags' own message iteration (any storage), in batches per topic."""
    connections = [c for c in reader.connections if c.topic in topics]
    if not connections:
        return
    raws: dict[str, list[bytes]] = {t: [] for t in topics}
    logs: dict[str, list[int]] = {t: [] for t in topics}
    seq0 = 0

    def batch(topic: str):
        nonlocal seq0
        items = raws[topic]
        lengths = np.fromiter(map(len, items), dtype=np.int64, count=len(items))
        offsets = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64)
        buf = np.frombuffer(b"".join(items), dtype=np.uint8)
        log = np.asarray(logs[topic], dtype=np.int64)
        seq = seq0 + np.arange(len(items))
        seq0 += len(items)
        raws[topic], logs[topic] = [], []
        return topic, buf, offsets, lengths, log, seq

    pending = 0
    try:
        for conn, log_time, raw in reader.messages(connections=connections):
            raws[conn.topic].append(raw)
            logs[conn.topic].append(log_time)
            if len(raws[conn.topic]) >= BATCH:
                yield batch(conn.topic)
            pending += 1
            if pending == 8192 and progress is not None:
                progress(pending)
                pending = 0
    except BagError:
        raise
    except Exception as exc:
        raise _bag_error(path, exc) from None
    if progress is not None and pending:
        progress(pending)
    for topic in topics:
        if raws[topic]:
            yield batch(topic)


def sources(reader, path: Path, topics: set[str], progress=None, allow_fast: bool = True):
    """(iterator of decoded-batch sources, whether pieces need sorting by (log time, sequence))."""
    fast = _chunk_sources(reader, path, topics, progress) if allow_fast else None
    if fast is not None:
        return fast, True
    return _generic_sources(reader, path, topics, progress), False


def read_signals_fast(path: str | Path, namespace: str, signals: Iterable[str] | None = None,
                      catalog: TopicCatalog | None = None, required: bool = False,
                      progress: Callable[[int], Any] | None = None, stats: dict | None = None,
                      allow_mcap_index: bool = True, nan_samples: dict | None = None) -> dict[str, Series]:
    """`io.bags.read_signals` with the same arguments and result, decoded in numpy batches.

    progress(n) is called with the number of messages read since the last call; `stats`, if given, receives
    {"messages", "fast_messages", "generic_messages", "chunk_reader"}. `nan_samples`, if given, receives
    {signal: (count, earliest stamp)} for signals in scalar fields that hold NaN (dropped like read_signals
    drops them; NaN in a sequence element means "not recorded" and is not counted). `allow_mcap_index=False` reads through
    rosbags' message iterator even for MCAP files (for tests)."""
    path = Path(path)
    catalog = catalog or load_topics()
    wanted, topics = signals_by_topic(catalog, namespace, signals)
    reader = _open_reader(path)
    try:
        present: dict[str, str] = {}
        for conn in reader.connections:
            present.setdefault(conn.topic, conn.msgtype)
        for conn in reader.connections:
            expected = catalog.by_name(conn.topic)
            if conn.topic in topics and expected is not None and expected.msg_type != conn.msgtype:
                raise BagError(f"{path}: topic {conn.topic} has type {conn.msgtype}, msg_configs says "
                               f"{expected.msg_type}")
        decoders = {name: _TopicDecoder(reader, name, present[name], specs, path)
                    for name, specs in topics.items() if name in present}
        source, needs_sort = sources(reader, path, set(decoders), progress, allow_mcap_index)
        count = 0
        for topic, buf, offsets, lengths, log, seq in source:
            decoders[topic].decode(buf, offsets, lengths, log, seq)
            count += offsets.size
        decoded = {name: d.series(needs_sort) for name, d in decoders.items()}
    finally:
        reader.close()
    if stats is not None:
        stats.update(messages=count, fast_messages=sum(d.fast_messages for d in decoders.values()),
                     generic_messages=sum(d.generic_messages for d in decoders.values()), chunk_reader=needs_sort)
    if nan_samples is not None:
        for d in decoders.values():
            nan_samples.update({k: (n, d.nan_first[k]) for k, n in d.nan_count.items() if n})
    out: dict[str, Series] = {}
    for key in wanted:
        topic, spec = catalog.signal(namespace, key)
        t, v = decoded[topic.name][key] if topic.name in decoded else (np.empty(0), np.empty(0))
        if not t.size:
            if required:
                state = "absent" if topic.name not in present else "present but without this field"
                raise BagError(f"{path}: signal {namespace}.{key} (topic {topic.name}) is {state}")
            continue
        out[key] = Series(t, v, spec.unit, topic.name)
    return out


def read_input_signals(path: str | Path, namespace: str, signals: Iterable[str] | None,
                       catalog: TopicCatalog | None = None, strictly_increasing: bool = False,
                       required: bool = True) -> dict[str, Series]:
    """The signals a computation is driven by (identification data, measured pressures, a refined session):
    `read_signals_fast` (every signal required unless `required` is false), and bad samples an error instead of
    dropped or passed on: NaN in a scalar field, +-inf, stamps going back (or repeating, with
    `strictly_increasing`). The DataError names the bag, the topic, the signal and the time. (NaN in a sequence
    element is io.bags' "not recorded": dropped.)"""
    path = Path(path)
    nan_samples: dict = {}
    series = read_signals_fast(path, namespace, signals, catalog=catalog, required=required, nan_samples=nan_samples)
    for key in series:
        if key in nan_samples:
            count, first = nan_samples[key]
            raise DataError(f"{path}: {series[key].topic}: signal {key} has {count} NaN sample{'s' if count > 1 else ''} "
                            f"(first at t = {first:.6f} s)")
        check_input_series(path, key, series[key], strictly_increasing)
    return series


def check_input_series(path: str | Path, key: str, series: Series, strictly_increasing: bool = False) -> None:
    """DataError naming the bag, topic and time of the first non-finite value or out-of-order stamp (in the
    words of compare.align.check_series, which checks the same without knowing the bag)."""
    bad = ~np.isfinite(series.values)
    if bad.any():
        i = int(np.argmax(bad))
        raise DataError(f"{path}: {series.topic}: non-finite value {series.values[i]} at t = {series.t[i]:.6f} s "
                        f"(signal {key}, {int(bad.sum())} such sample{'s' if bad.sum() > 1 else ''})")
    step = np.diff(series.t)
    back = step <= 0.0 if strictly_increasing else step < 0.0
    if back.any():
        i = int(np.argmax(back))
        what = "goes back" if step[i] < 0 else "repeats"
        raise DataError(f"{path}: {series.topic}: stamps not monotonic: t = {series.t[i + 1]:.9f} s {what} after "
                        f"{series.t[i]:.9f} s (signal {key}, sample {i + 1})")


# ---- whole-bag scan (shell-manipulator info) --------------------------------------------------------------

@dataclass
class TopicScan:
    name: str
    msg_type: str
    count: int = 0
    log_first_ns: int | None = None
    log_last_ns: int | None = None
    has_stamp: bool = False          # the message starts with a Header (or is a Time, like /clock)
    stamp_first: float = math.nan    # in log-time order
    stamp_last: float = math.nan
    stamp_min: float = math.nan
    stamp_max: float = math.nan
    stamps_back: int = 0             # stamps earlier than the previous one (in log-time order)
    largest_jump_back: float = 0.0   # s
    stamps_repeated: int = 0
    median_interval: float = math.nan   # median positive step of the sorted stamps [s]


@dataclass
class BagScan:
    path: Path
    storage: str
    topics: dict[str, TopicScan]
    messages: int

    @property
    def log_first_ns(self) -> int | None:
        vals = [t.log_first_ns for t in self.topics.values() if t.log_first_ns is not None]
        return min(vals) if vals else None

    @property
    def log_last_ns(self) -> int | None:
        vals = [t.log_last_ns for t in self.topics.values() if t.log_last_ns is not None]
        return max(vals) if vals else None


def _starts_with_time(fielddefs: dict, msg_type: str) -> bool:
    """True when the CDR data starts with a builtin_interfaces/Time (directly, as in /clock, or as
    std_msgs/Header.stamp): sec and nanosec sit at bytes 4..12."""
    fields = fielddefs.get(msg_type, (None, []))[1]
    if not fields:
        return False
    _name, (kind, detail) = fields[0]
    return _kind(kind) == "NAME" and detail in ("builtin_interfaces/msg/Time", "std_msgs/msg/Header")


def _storage_name(reader) -> str:
    try:
        storage = reader.readers[0].storage.storages[0]
        return {"McapReader": "mcap", "Sqlite3Reader": "sqlite3"}.get(type(storage).__name__, "unknown")
    except Exception:
        return "unknown"


def scan_bag(path: str | Path, progress: Callable[[int], Any] | None = None) -> BagScan:
    """Every topic's type, message count, log-time span and header-stamp span and order, in one pass."""
    path = Path(path)
    reader = _open_reader(path)
    try:
        fielddefs = reader.typestore.fielddefs
        scans: dict[str, TopicScan] = {}
        for conn in reader.connections:
            if conn.topic not in scans:
                scans[conn.topic] = TopicScan(conn.topic, conn.msgtype,
                                              has_stamp=_starts_with_time(fielddefs, conn.msgtype))
        pieces: dict[str, list] = {name: [] for name in scans}
        source, needs_sort = sources(reader, path, set(scans), progress)
        total = 0
        for topic, buf, offsets, lengths, log, seq in source:
            total += offsets.size
            sec = np.zeros(offsets.size, dtype=np.int64)
            nsec = np.zeros(offsets.size, dtype=np.int64)
            valid = np.zeros(offsets.size, dtype=bool)
            if scans[topic].has_stamp:
                ok = np.flatnonzero(lengths >= 12)
                heads = buf[offsets[ok][:, None] + np.arange(12)]
                little = heads[:, 1] == 1
                ok = ok[little]
                heads = heads[little]
                sec[ok] = np.ascontiguousarray(heads[:, 4:8]).view("<i4").reshape(-1)
                nsec[ok] = np.ascontiguousarray(heads[:, 8:12]).view("<u4").reshape(-1)
                valid[ok] = True
            pieces[topic].append((log, seq, sec, nsec, valid))
        for name, parts in pieces.items():
            scan = scans[name]
            if not parts:
                continue
            log, seq, sec, nsec, valid = (np.concatenate([p[i] for p in parts]) for i in range(5))
            if needs_sort:
                order = np.lexsort((seq, log))
                log, sec, nsec, valid = log[order], sec[order], nsec[order], valid[order]
            scan.count = int(log.size)
            scan.log_first_ns, scan.log_last_ns = int(log[0]), int(log[-1])
            sec, nsec = sec[valid], nsec[valid]
            if sec.size:
                stamp = sec.astype(np.float64) + nsec.astype(np.float64) * 1e-9   # as stamp_seconds
                ns = sec * 1_000_000_000 + nsec                                  # exact, for intervals
                scan.stamp_first, scan.stamp_last = float(stamp[0]), float(stamp[-1])
                scan.stamp_min, scan.stamp_max = float(stamp.min()), float(stamp.max())
                steps = np.diff(ns)
                back = steps < 0
                scan.stamps_back = int(np.count_nonzero(back))
                scan.largest_jump_back = float(-steps[back].min()) * 1e-9 if back.any() else 0.0
                scan.stamps_repeated = int(np.count_nonzero(steps == 0))
                sorted_steps = np.diff(np.sort(ns))
                sorted_steps = sorted_steps[sorted_steps > 0]
                if sorted_steps.size:
                    scan.median_interval = float(np.median(sorted_steps)) * 1e-9
        return BagScan(path=path, storage=_storage_name(reader), topics=scans, messages=total)
    finally:
        reader.close()
