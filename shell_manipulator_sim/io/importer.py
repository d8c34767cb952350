"""Import rig logs (CSV/TXT tables, MAT files) into a rosbag2 of rig signals, by a column-map YAML.

A map (msg_configs/imports/*.yaml) says how to read the file, which column is time and in which unit, and,
per signal of msg_configs (namespace rig), a linear expression of columns and named constants with the unit
of its result:

    format: auto                    # auto (by suffix) | table | mat
    separator: auto                 # auto | comma | semicolon | tab | whitespace   (tables)
    skip_lines: 0                   # a logger's preamble before the header (tables)
    header: false                   # first non-comment line holds column names (tables; "PA [cnt]" -> PA_cnt)
    units_line: false               # the line after the header holds units (tables)
    decimal: point                  # point | comma (1,25)
    columns: [time_ms, force_N]     # names of the columns (tables without header, or renaming)
    time: {column: time_ms, unit: ms}   # or {column: Sample, unit: sample, rate: 2000}, or {rate: 2000} (row number)
    constants: {gtau: 35.15}
    signals:
      drive_force: {expression: "gtau * vir", unit: N}
      external_force: {expression: pulses_N, unit: N, optional: true}   # skipped when a column is absent
      pressure_rod: {expression: "6.1e-3 * PB_cnt", unit: bar, scale: unknown}  # raw counts, factor a guess

Raw counts are carried as counts times their scale factor: `scale: stated` (the default) says the factor is
the sensor's calibration; `scale: unknown` says it is a guess (a nominal full scale), so everything derived
from that signal is in relative units. The bag records each signal's scale in its metadata
(`IMPORT_SCALES_KEY`, read back by `import_scales`), and identification and diagnosis say so.
Rows of a logger that fills its text columns only on the first rows end early or with empty cells; that is
accepted where the missing cells are columns the map does not read.

Columns the map does not use are not read (text columns, counters). Several files (or a folder) go into one bag
one after the other; a file whose time restarts is shifted to begin `file_gap` (1 s) after the previous one.
Samples are written as recorded: non-uniform sampling and gaps are kept, nothing is resampled. Every check
(units, expression, columns, NaN, strictly increasing time) happens before the bag is opened, and the bag is
written atomically, so a bad map or file leaves nothing behind.
"""
from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from .. import resources, units
from ..errors import ConfigError, DataError
from ..topics import TopicCatalog, load_topics
from ..typed_config import build, spec
from ..yamlio import load_yaml
from .readers import RawTable, is_identifier, read_source

NAMESPACE = "rig"
IMPORT_SCALES_KEY = "shell_manipulator_sim.import.scales"   # bag custom_data: JSON {signal: {scale, ...}}
SAMPLE_UNIT = "sample"          # a time column that counts samples: t = value / rate
FILE_GAP = 1.0                  # s between files whose times restart (one stroke per file)


# ------------------------------------------------------------------------------------------- the map
@dataclass(frozen=True)
class TimeColumn:
    column: str = spec(default="", doc="name of the time column (empty: the row number, with `rate`)")
    unit: str = spec(default="s", doc="unit of the time column (s, ms, us, ...; sample: a sample index, with `rate`)")
    rate: float = spec("Hz", ge=0.0, default=0.0, doc="sample rate of a sample-index time (unit sample, or no column)")

    @property
    def sample_index(self) -> bool:
        return not self.column or self.unit == SAMPLE_UNIT


@dataclass(frozen=True)
class SignalColumn:
    expression: str = spec(doc="linear expression of columns and constants, e.g. '35.15 * vir - 3.2'")
    unit: str = spec(doc="unit of the expression's value; converted to the msg_configs unit of the signal")
    optional: bool = spec(default=False, doc="skip the signal when one of its columns is absent")
    scale: Literal["stated", "unknown"] = spec(
        default="stated", doc="stated: the expression's factor is the sensor's calibration; unknown: a guess "
                              "(raw counts of an uncalibrated channel): values and what follows are relative")


@dataclass(frozen=True)
class ImportMapFile:
    time: TimeColumn
    signals: Mapping[str, SignalColumn]
    description: str = spec(default="")
    format: Literal["auto", "table", "mat"] = spec(default="auto")
    separator: Literal["auto", "comma", "semicolon", "tab", "whitespace"] = spec(default="auto")
    header: bool = spec(default=False)
    skip_lines: int = spec(ge=0, default=0, doc="lines before the header or the first row (a logger's preamble)")
    units_line: bool = spec(default=False, doc="the line after the header holds units (skipped)")
    decimal: Literal["point", "comma"] = spec(default="point", doc="decimal mark of the numbers")
    columns: tuple[str, ...] = spec(default=[])
    comment: str = spec(default="#")
    namespace: Literal["rig"] = spec(default="rig", doc="imported logs are rig recordings")
    constants: Mapping[str, float] = spec(default={})
    file_gap: float = spec("s", gt=0.0, default=FILE_GAP,
                           doc="several files: the pause put between files whose times restart")


@dataclass(frozen=True)
class LinearForm:
    """constant + sum(coefficient * column)."""

    coefficients: Mapping[str, float]
    constant: float

    def evaluate(self, columns: Mapping[str, np.ndarray], n: int) -> np.ndarray:
        out = np.full(n, self.constant, dtype=float)
        for name, coefficient in self.coefficients.items():
            out += coefficient * columns[name]
        return out


@dataclass(frozen=True)
class SignalRule:
    signal: str
    form: LinearForm
    factor: float          # to the msg_configs unit: value * factor + offset
    offset: float
    optional: bool


@dataclass(frozen=True)
class ImportMap:
    path: Path
    raw: ImportMapFile
    time_factor: float
    rules: tuple[SignalRule, ...]

    def needed_columns(self, rule: SignalRule) -> list[str]:
        return list(rule.form.coefficients)

    def used_columns(self) -> set[str]:
        """The columns the map reads (time and every expression's); the others are skipped unread."""
        used = {c for rule in self.rules for c in rule.form.coefficients}
        if self.raw.time.column:
            used.add(self.raw.time.column)
        return used


# ------------------------------------------------------------------------- linear expression parser
_TOKEN = re.compile(r"\s*(?:(?P<number>(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)|(?P<name>[A-Za-z_][A-Za-z0-9_]*)"
                    r"|(?P<op>[-+*/()]))")


class _ExpressionError(ValueError):
    pass


def _tokens(text: str) -> list[tuple[str, str]]:
    out, pos = [], 0
    text = text.rstrip()
    while pos < len(text):
        match = _TOKEN.match(text, pos)
        if not match or match.end() == pos:
            raise _ExpressionError(f"unexpected {text[pos:].strip()[:12]!r}")
        kind = match.lastgroup
        out.append((kind, match.group(kind)))
        pos = match.end()
    return out


def parse_linear(text: str, constants: Mapping[str, float]) -> LinearForm:
    """Parse a linear expression (+ - * / parentheses, numbers, names); names not in `constants` are
    columns. Products of two column terms and division by a column are rejected (not linear)."""
    tokens = _tokens(str(text))
    position = 0

    def peek() -> tuple[str, str] | None:
        return tokens[position] if position < len(tokens) else None

    def take() -> tuple[str, str]:
        nonlocal position
        if position >= len(tokens):
            raise _ExpressionError("unexpected end")
        position += 1
        return tokens[position - 1]

    # a linear form while parsing: (dict column -> coefficient, constant)
    def add(a, b, sign=1.0):
        coefficients = dict(a[0])
        for k, v in b[0].items():
            coefficients[k] = coefficients.get(k, 0.0) + sign * v
        return coefficients, a[1] + sign * b[1]

    def scale(a, s):
        return {k: v * s for k, v in a[0].items()}, a[1] * s

    def expression():
        value = term()
        while (tok := peek()) is not None and tok[1] in "+-":
            take()
            value = add(value, term(), 1.0 if tok[1] == "+" else -1.0)
        return value

    def term():
        value = factor()
        while (tok := peek()) is not None and tok[1] in "*/":
            take()
            right = factor()
            if tok[1] == "*":
                if value[0] and right[0]:
                    raise _ExpressionError("product of two columns is not linear")
                value = scale(right, value[1]) if not value[0] else scale(value, right[1])
            else:
                if right[0]:
                    raise _ExpressionError("division by a column is not linear")
                if right[1] == 0.0:
                    raise _ExpressionError("division by zero")
                value = scale(value, 1.0 / right[1])
        return value

    def factor():
        kind, text_ = take()
        if kind == "number":
            if not math.isfinite(float(text_)):
                raise _ExpressionError(f"number {text_} is out of range")
            return {}, float(text_)
        if kind == "name":
            if text_ in constants:
                return {}, float(constants[text_])
            return {text_: 1.0}, 0.0
        if text_ == "-":
            return scale(factor(), -1.0)
        if text_ == "+":
            return factor()
        if text_ == "(":
            value = expression()
            if take()[1] != ")":
                raise _ExpressionError("missing ')'")
            return value
        raise _ExpressionError(f"unexpected {text_!r}")

    if not tokens:
        raise _ExpressionError("empty expression")
    result = expression()
    if position != len(tokens):
        raise _ExpressionError(f"unexpected {tokens[position][1]!r}")
    return LinearForm({k: v for k, v in result[0].items()}, result[1])


# ------------------------------------------------------------------------------------- map loading
def shipped_maps_dir() -> Path:
    return resources.msg_configs_dir() / "imports"


def resolve_map_path(map_path: str | Path) -> Path:
    """A map file, or the name of a shipped map (emps, cylinder_seal_friction)."""
    path = Path(map_path)
    if path.exists() or path.suffix:
        return path
    shipped = shipped_maps_dir() / f"{path.name}.yaml"
    return shipped if shipped.exists() else path


def _unit_hint(target_unit: str) -> str:
    si = units.si_unit(target_unit)
    same = [u for u in units.known_units() if units.si_unit(u) == si]
    return f"known units of this dimension: {', '.join(same)}"


def load_import_map(map_path: str | Path, catalog: TopicCatalog | None = None) -> ImportMap:
    """Read and check a column map (units, expressions, signals exist in msg_configs); ConfigError if bad."""
    path = resolve_map_path(map_path)
    source = str(path)
    raw_yaml = load_yaml(path)
    if not isinstance(raw_yaml, Mapping):
        raise ConfigError(source, "", "must be a mapping")
    raw = build(ImportMapFile, raw_yaml, source)
    catalog = catalog or load_topics()
    if raw.time.sample_index:
        if not raw.time.rate > 0.0:
            what = "a sample-index time (unit sample)" if raw.time.column else "time without a column (the row number)"
            raise ConfigError(source, "time.rate", f"{what} needs the sample rate in Hz")
        time_factor, time_offset = 1.0 / raw.time.rate, 0.0
    else:
        if not units.is_known(raw.time.unit):
            raise ConfigError(source, "time.unit", f"unknown unit {raw.time.unit!r} ({_unit_hint('s')}, or "
                                                   f"{SAMPLE_UNIT} with a rate)")
        try:
            time_factor, time_offset = units.conversion(raw.time.unit, "s")
        except ValueError:
            raise ConfigError(source, "time.unit", f"{raw.time.unit!r} is not a time unit ({_unit_hint('s')}, or "
                                                   f"{SAMPLE_UNIT} with a rate)") from None
        if raw.time.rate:
            raise ConfigError(source, "time.rate", f"only a sample-index time (unit {SAMPLE_UNIT}) has a rate")
    for name in raw.constants:
        if not is_identifier(name):
            raise ConfigError(source, f"constants.{name}", "must be an identifier (letters, digits, _)")
    for i, name in enumerate(raw.columns):
        if not is_identifier(name):
            raise ConfigError(source, f"columns[{i}]", f"{name!r} must be an identifier (letters, digits, _)")
        if name in raw.constants:
            raise ConfigError(source, f"columns[{i}]", f"{name!r} is also a constant")
    if not raw.signals:
        raise ConfigError(source, "signals", "no signals to import")
    rules = []
    for signal, body in raw.signals.items():
        key = f"signals.{signal}"
        if not catalog.has_signal(raw.namespace, signal):
            known = ", ".join(catalog.signal_keys(raw.namespace))
            raise ConfigError(source, key, f"no signal {signal!r} in msg_configs namespace {raw.namespace} "
                                           f"(known: {known})")
        _, target = catalog.signal(raw.namespace, signal)
        if not units.is_known(body.unit):
            raise ConfigError(source, f"{key}.unit", f"unknown unit {body.unit!r} ({_unit_hint(target.unit)})")
        try:
            factor, offset = units.conversion(body.unit, target.unit)
        except ValueError:
            raise ConfigError(source, f"{key}.unit", f"cannot convert {body.unit} to {target.unit}, the unit of "
                                                     f"{signal} ({_unit_hint(target.unit)})") from None
        try:
            form = parse_linear(body.expression, raw.constants)
        except _ExpressionError as exc:
            raise ConfigError(source, f"{key}.expression", f"{body.expression!r}: {exc}") from None
        rules.append(SignalRule(signal, form, factor, offset, body.optional))
    if time_offset != 0.0:  # no time unit has an offset; guard against a future units table entry
        raise ConfigError(source, "time.unit", "time units with an offset are not supported")
    return ImportMap(path, raw, time_factor, tuple(rules))


# ----------------------------------------------------------------------------------------- import
@dataclass
class ImportSummary:
    source: Path
    map_path: Path
    out_bag: Path
    counts: dict[str, int]                 # topic name -> messages written
    signals: list[str]                     # imported signal keys
    skipped: list[str] = field(default_factory=list)   # optional signals whose columns are absent
    rows: int = 0
    t_start: float = math.nan
    t_end: float = math.nan
    files: list[dict] = field(default_factory=list)    # per file: file, rows, time_shift_s
    skipped_columns: list[str] = field(default_factory=list)   # columns the map does not use (not read)
    scales: dict[str, dict] = field(default_factory=dict)      # signal -> {scale, expression, unit}

    @property
    def unknown_scales(self) -> list[str]:
        return sorted(k for k, v in self.scales.items() if v["scale"] == "unknown")

    def as_dict(self) -> dict:
        return {"source": str(self.source), "map": str(self.map_path), "out": str(self.out_bag),
                "counts": self.counts, "signals": self.signals, "skipped": self.skipped, "rows": self.rows,
                "t_start": self.t_start, "t_end": self.t_end, "files": self.files,
                "skipped_columns": self.skipped_columns, "scales": self.scales,
                "relative_units": self.unknown_scales}


def import_scales(bag) -> dict[str, dict]:
    """The scale of each imported signal of a bag ({signal: {scale: stated|unknown, expression, unit}}); empty
    for a bag that was not imported (emulated, recorded: SI by construction)."""
    import json

    from .bags import bag_contents

    text = bag_contents(bag).custom.get(IMPORT_SCALES_KEY)
    return json.loads(text) if text else {}


def relative_signals(bags) -> list[str]:
    """The signals of the bags whose scale is unknown (their values and what follows from them are relative)."""
    out: set[str] = set()
    for bag in bags:
        if isinstance(bag, (str, Path)):
            out.update(k for k, v in import_scales(bag).items() if v.get("scale") == "unknown")
    return sorted(out)


def _missing(table: RawTable, names: list[str]) -> list[str]:
    return [n for n in names if n not in table.columns]


def _check_finite(table: RawTable, column: str, used_by: str) -> None:
    values = table.columns[column]
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        row = int(bad[0])
        raise DataError(f"{table.source}: {table.where(row)}: column {column} ({used_by}) is {values[row]} "
                        f"({bad.size} non-finite value{'s' if bad.size > 1 else ''})")


def convert_table(table: RawTable, import_map: ImportMap) -> tuple[np.ndarray, dict[str, np.ndarray], list[str]]:
    """(time [s], {signal: values in the msg_configs unit}, skipped optional signals); DataError if bad."""
    raw = import_map.raw
    names = ", ".join(table.names)
    if raw.time.column:
        if raw.time.column not in table.columns:
            raise DataError(f"{table.source}: time column {raw.time.column!r} (map {import_map.path}) not found; "
                            f"columns: {names}")
        _check_finite(table, raw.time.column, "time")
        t = table.columns[raw.time.column] * import_map.time_factor
    else:                  # no time column: the row number / rate
        t = np.arange(table.rows, dtype=float) * import_map.time_factor
    if t.size == 0:
        raise DataError(f"{table.source}: no samples")
    from .bags import MAX_STAMP_S

    huge = np.flatnonzero(np.abs(t) >= MAX_STAMP_S)
    if huge.size:
        row = int(huge[0])
        raise DataError(f"{table.source}: {table.where(row)}: time {raw.time.column or '(row)'} = "
                        f"{t[row]:g} s is beyond a ROS time stamp (|t| < 2^31 s; map {import_map.path})")
    steps = np.diff(t)
    bad = np.flatnonzero(~(steps > 0.0))
    if bad.size:
        row = int(bad[0]) + 1
        raise DataError(f"{table.source}: {table.where(row)}: time is not increasing "
                        f"({raw.time.column} = {table.columns[raw.time.column][row]:g} {raw.time.unit} after "
                        f"{table.columns[raw.time.column][row - 1]:g} {raw.time.unit})")
    signals: dict[str, np.ndarray] = {}
    skipped: list[str] = []
    for rule in import_map.rules:
        needed = import_map.needed_columns(rule)
        missing = _missing(table, needed)
        if missing:
            if rule.optional:
                skipped.append(rule.signal)
                continue
            raise DataError(f"{table.source}: column {missing[0]!r} needed by signals.{rule.signal} "
                            f"(map {import_map.path}) not found; columns: {names}")
        for column in needed:
            _check_finite(table, column, f"signal {rule.signal}")
        with np.errstate(over="ignore", invalid="ignore"):
            values = rule.form.evaluate(table.columns, t.size) * rule.factor + rule.offset
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:     # finite columns, but the expression overflows (a huge constant or coefficient)
            row = int(bad[0])
            raise DataError(f"{table.source}: {table.where(row)}: signals.{rule.signal} "
                            f"({import_map.raw.signals[rule.signal].expression!r}, map {import_map.path}) is "
                            f"{values[row]} ({bad.size} non-finite value{'s' if bad.size > 1 else ''})")
        signals[rule.signal] = values
    if not signals:
        raise DataError(f"{table.source}: none of the map's signals can be imported (map {import_map.path})")
    return t, signals, skipped


def read_log(source: Path, import_map: ImportMap) -> tuple[np.ndarray, dict[str, np.ndarray], list[str], RawTable]:
    """One rig log converted by the map: (t [s], signals, skipped optional signals, the table)."""
    raw = import_map.raw
    table = read_source(Path(source), raw.format, separator=raw.separator, header=raw.header,
                        column_names=raw.columns, comment=raw.comment, numeric=import_map.used_columns(),
                        skip_lines=raw.skip_lines, units_line=raw.units_line, decimal=raw.decimal)
    t, signals, skipped = convert_table(table, import_map)
    return t, signals, skipped, table


def expand_sources(sources) -> list[Path]:
    """Files as given, a folder as the rig logs in it (natural order); every file once."""
    from .readers import data_files

    out: list[Path] = []
    for source in ([sources] if isinstance(sources, (str, Path)) else list(sources)):
        path = Path(source)
        out.extend(data_files(path) if path.is_dir() else [path])
    seen = set()
    for p in out:
        key = p.resolve()
        if key in seen:
            raise DataError(f"{p}: given twice")
        seen.add(key)
    if not out:
        raise DataError("import: no files")
    return out


def import_to_bag(source, map_path: Path, out_bag: Path, storage: str = "mcap") -> ImportSummary:
    """Import one rig log, several, or a folder of them into a new bag of rig signals; returns what was
    written. Several files follow each other in time: a file whose time does not continue after the previous
    one's last sample (each file starting at 0: one stroke per file) is shifted to start `file_gap` after it."""
    from .bags import SignalBagWriter

    catalog = load_topics()
    import_map = load_import_map(map_path, catalog)
    raw = import_map.raw
    files = expand_sources(source)
    times, parts, file_rows, shifts = [], [], [], []
    skipped_all: list[str] = []
    skipped_columns: set[str] = set()
    end = -math.inf
    for path in files:
        t, signals, skipped, table = read_log(path, import_map)
        skipped_columns.update(table.skipped)
        if parts and set(signals) != set(parts[0]):
            differ = sorted(set(signals) ^ set(parts[0]))
            raise DataError(f"{path}: records {', '.join(differ)} unlike {files[0]} (every file of one import must "
                            f"hold the same signals)")
        shift = 0.0
        if t[0] <= end:
            shift = end + raw.file_gap - t[0]
            t = t + shift
        times.append(t)
        parts.append(signals)
        file_rows.append(int(t.size))
        shifts.append(shift)
        end = float(t[-1])
        skipped_all = skipped
    t = np.concatenate(times)
    from .bags import MAX_STAMP_S

    if np.abs(t).max() >= MAX_STAMP_S:
        raise DataError(f"{files[-1]}: the files' times run beyond a ROS time stamp (|t| < 2^31 s)")
    signals = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    by_topic: dict[str, dict[str, np.ndarray]] = {}
    for signal, values in signals.items():
        topic, _ = catalog.signal(raw.namespace, signal)
        by_topic.setdefault(topic.key, {})[signal] = values
    # log time = stamp, shifted when the log starts before 0 (a pre-trigger): log times cannot be negative
    log_ns = np.round((t - min(float(t[0]), 0.0)) * 1e9).astype(np.int64)
    scales = {k: {"scale": raw.signals[k].scale, "expression": raw.signals[k].expression,
                  "unit": raw.signals[k].unit} for k in signals}
    import json

    with SignalBagWriter(out_bag, catalog, storage=storage) as bag:
        for topic_key, values in by_topic.items():
            bag.write_topic(raw.namespace, topic_key, t, values, log_times_ns=log_ns)
        bag.set_custom_data(IMPORT_SCALES_KEY, json.dumps(scales, sort_keys=True))
        counts = dict(bag.counts)
    summary = ImportSummary(files[0] if len(files) == 1 else Path(str(source)), import_map.path, Path(out_bag),
                            counts, list(signals), skipped_all, int(t.size), float(t[0]), float(t[-1]))
    summary.files = [{"file": str(f), "rows": n, "time_shift_s": sh} for f, n, sh in zip(files, file_rows, shifts)]
    summary.skipped_columns = sorted(skipped_columns)
    summary.scales = scales
    return summary
