"""Readers for rig logs: delimited text tables (.csv, .txt) and MATLAB files (.mat).

Both return a `RawTable`: named float64 columns of equal length plus, for every sample, where it came from
(line number for text, index for MAT) so that errors can point at the source. Nothing is resampled or
reordered here.
"""
from __future__ import annotations

import math
import re
from collections.abc import Collection, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import DataError

TABLE_SUFFIXES = (".csv", ".txt", ".dat", ".tsv")
MAT_SUFFIXES = (".mat",)
_IDENTIFIER = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


@dataclass
class RawTable:
    source: Path
    columns: dict[str, np.ndarray]
    locations: np.ndarray          # line number (text, 1-based) or sample index (MAT, 0-based) per row
    location_kind: str             # "line" or "index"
    skipped: tuple[str, ...] = ()  # columns present but not read (not used by the map: text, counters, ...)

    @property
    def names(self) -> list[str]:
        """Every column of the file, read or not."""
        return [*self.columns, *self.skipped]

    @property
    def rows(self) -> int:
        return int(self.locations.size)

    def where(self, row: int) -> str:
        return f"{self.location_kind} {int(self.locations[row])}"


SEPARATORS = ("auto", "comma", "semicolon", "tab", "whitespace")


def _split(line: str, separator: str) -> list[str]:
    if separator == "comma":
        return [cell.strip() for cell in line.split(",")]
    if separator == "semicolon":
        return [cell.strip() for cell in line.split(";")]
    if separator == "tab":           # cells may hold spaces (text columns, "Var Accel 1")
        return [cell.strip() for cell in line.split("\t")]
    return line.split()


def _number(cell: str, decimal_comma: bool = False) -> float:
    if cell == "":
        return math.nan   # an empty cell is a missing value; the importer rejects it where it is used
    return float(cell.replace(",", ".") if decimal_comma else cell)


def column_identifier(name: str, index: int) -> str:
    """A header name as the map can write it: identifiers stay as they are, others ("PA [cnt]", "Temp.Oil",
    "2nd gauge") become identifiers ("PA_cnt", "Temp_Oil", "c_2nd_gauge"); an empty name is col<index+1>."""
    if _IDENTIFIER.match(name):
        return name
    key = re.sub(r"[^A-Za-z0-9_]+", "_", name).strip("_")
    if not key:
        return f"col{index + 1}"
    return key if _IDENTIFIER.match(key) else f"c_{key}"


def _content(line: str, separator: str) -> str:
    """A line without its line end and surrounding blanks, keeping the separators: a row whose last cells
    are empty ends in separators ("...\t12\t\t"), and stripping those would lose its columns."""
    if separator in ("tab", "comma", "semicolon"):
        return line.strip(" \r\n")
    return line.strip()


def read_table(path: Path, separator: str = "auto", header: bool = False, column_names: Sequence[str] = (),
               comment: str = "#", numeric: Collection[str] | None = None, skip_lines: int = 0,
               units_line: bool = False, decimal: str = "point") -> RawTable:
    """Read a delimited table. `separator`: auto, comma, semicolon, tab or whitespace.

    `skip_lines`: lines before the header or the first row that are not part of the table (a logger's
    preamble: device, date, rate). `header`: the first non-comment line holds column names (replaced by
    `column_names` if given; names that are not identifiers are made identifiers, `column_identifier`);
    `units_line`: the line after the header holds units (skipped). Without a header the columns are named by
    `column_names`, or col1, col2, ... Rows with a different number of cells than the header are an error,
    except where the cells missing at the end (or extra empty ones) are columns that are not read: a logger
    that fills its text columns only on the first rows ends the other rows early or with empty cells.
    `numeric`: the columns to read as numbers (default all); the others are skipped unread, so a text column
    (a channel name, a date) anywhere in the row does not stop the import. `decimal`: point or comma (1,5).
    """
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8-sig")
    except FileNotFoundError:
        raise DataError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise DataError(f"{path}: is a directory, not a data file") from None
    except UnicodeDecodeError as exc:
        raise DataError(f"{path}: not a text table (byte {exc.start} is not UTF-8)") from None
    except OSError as exc:
        raise DataError(f"{path}: cannot read: {exc.strerror or exc}") from None
    numbered = list(enumerate(text.splitlines(), start=1))[skip_lines:]
    lines = [(n, line) for n, line in numbered if line.strip() and not (comment and line.strip().startswith(comment))]
    if not lines:
        raise DataError(f"{path}: no data rows")
    if separator == "auto":
        first = lines[1][1] if header and len(lines) > 1 else lines[0][1]
        separator = ("tab" if "\t" in first.strip() else "comma" if "," in first and decimal != "comma" else
                     "semicolon" if ";" in first else "whitespace")
    lines = [(n, _content(line, separator)) for n, line in lines]
    names: list[str]
    if header:
        header_line, lines = lines[0], lines[1:]
        names = [column_identifier(name, i) for i, name in enumerate(_split(header_line[1], separator))]
        if column_names:
            if len(column_names) != len(names):
                raise DataError(f"{path}: line {header_line[0]}: header has {len(names)} columns, "
                                f"the map names {len(column_names)}")
            names = list(column_names)
        if units_line:
            lines = lines[1:]
        if not lines:
            raise DataError(f"{path}: no data rows after the header")
    else:
        names = list(column_names)
    width = len(names) if names else len(_split(lines[0][1], separator))
    if not names:
        names = [f"col{i + 1}" for i in range(width)]
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise DataError(f"{path}: duplicate column name(s) {', '.join(dup)}")
    wanted = [i for i, name in enumerate(names) if numeric is None or name in numeric]
    last_read = max(wanted, default=-1)
    decimal_comma = decimal == "comma"
    data = np.empty((len(lines), len(wanted)))
    locations = np.empty(len(lines), dtype=np.int64)
    for row, (number, line) in enumerate(lines):
        cells = _split(line, separator)
        if len(cells) != width:
            # short: the missing cells are unread columns at the end; long: the extra cells are empty
            fits = last_read < len(cells) < width or (len(cells) > width and not any(cells[width:]))
            if not fits:
                raise DataError(f"{path}: line {number}: expected {width} columns, got {len(cells)}")
            cells = (cells + [""] * width)[:width]
        try:
            data[row] = [_number(cells[i], decimal_comma) for i in wanted]
        except ValueError:
            bad = next(i for i in wanted if not _is_number(cells[i], decimal_comma))
            raise DataError(f"{path}: line {number}: column {names[bad]}: {cells[bad]!r} is not a number") from None
        locations[row] = number
    skipped = tuple(name for i, name in enumerate(names) if i not in set(wanted))
    return RawTable(path, {names[i]: data[:, j].copy() for j, i in enumerate(wanted)}, locations, "line", skipped)


def _is_number(cell: str, decimal_comma: bool = False) -> bool:
    try:
        _number(cell, decimal_comma)
        return True
    except ValueError:
        return False


def read_mat(path: Path) -> RawTable:
    """Read the vector variables of a MATLAB (v4-v7) file. Scalars and matrices are skipped; every vector
    must have the same length (the file's sample count)."""
    import scipy.io

    path = Path(path)
    if not path.exists():
        raise DataError(f"{path}: no such file")
    if path.is_dir():
        raise DataError(f"{path}: is a directory, not a data file")
    try:
        raw = scipy.io.loadmat(str(path), squeeze_me=False, struct_as_record=True)
    except NotImplementedError:
        raise DataError(f"{path}: MATLAB v7.3 (HDF5) files are not supported; save with -v7") from None
    except Exception as exc:  # scipy raises ValueError, TypeError, OSError, ... for corrupt files
        raise DataError(f"{path}: cannot read as a MATLAB file: {exc.__class__.__name__}: {exc}") from None
    columns: dict[str, np.ndarray] = {}
    for name, value in raw.items():
        if name.startswith("__") or not isinstance(value, np.ndarray) or value.dtype.kind not in "biuf":
            continue
        if value.ndim == 2 and min(value.shape) == 1 and max(value.shape) > 1:
            columns[name] = np.asarray(value, dtype=float).ravel()
    if not columns:
        raise DataError(f"{path}: no numeric vector variables")
    lengths = {name: col.size for name, col in columns.items()}
    n = max(lengths.values(), key=list(lengths.values()).count)
    odd = sorted(name for name, size in lengths.items() if size != n)
    for name in odd:  # vectors of another length cannot be a sampled channel of this log
        del columns[name]
    return RawTable(path, columns, np.arange(n, dtype=np.int64), "index")


def data_files(folder: Path) -> list[Path]:
    """The rig logs in a folder (table and MAT suffixes), in natural order (run_2 before run_10)."""
    def key(p: Path):
        return [int(part) if part.isdigit() else part.lower() for part in re.split(r"(\d+)", p.name)]

    files = [p for p in Path(folder).iterdir() if p.is_file() and p.suffix.lower() in TABLE_SUFFIXES + MAT_SUFFIXES
             and not p.name.startswith(".")]
    if not files:
        raise DataError(f"{folder}: no rig logs ({', '.join(TABLE_SUFFIXES + MAT_SUFFIXES)}) in this folder")
    return sorted(files, key=key)


def read_source(path: Path, fmt: str = "auto", **table_options) -> RawTable:
    """Dispatch on `fmt` (auto, table, mat); auto decides by the file suffix."""
    path = Path(path)
    if fmt == "auto":
        suffix = path.suffix.lower()
        if suffix in MAT_SUFFIXES:
            fmt = "mat"
        elif suffix in TABLE_SUFFIXES:
            fmt = "table"
        else:
            raise DataError(f"{path}: unknown file type {path.suffix or '(no suffix)'!r} "
                            f"(use {', '.join(TABLE_SUFFIXES + MAT_SUFFIXES)} or set format in the map)")
    if fmt == "mat":
        return read_mat(path)
    return read_table(path, **table_options)


def is_identifier(name: str) -> bool:
    return bool(_IDENTIFIER.match(name))
