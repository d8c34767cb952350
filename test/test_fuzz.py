"""Bounded fuzzing (hypothesis, fixed example counts, derandomised, no example database): the import map and
CSV reader, and the YAML loaders (rig parameters, msg_configs, emulation config, rig terms, import maps).

Every input either loads / imports, or raises the project's UserError with a one-line message that names
the file; any other exception is a bug. An import that succeeds writes what it read: strictly increasing
finite stamps, finite values, one message per row.
"""
from __future__ import annotations

import math
import os
import string
import tempfile
from datetime import timedelta
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from shell_manipulator_sim.errors import UserError
from shell_manipulator_sim.yamlio import dump_yaml, load_yaml

ROOT = Path(__file__).resolve().parent.parent
# bounded by default; FUZZ_EXAMPLES=2000 for a longer hunt (the same derandomised sequence, extended)
FUZZ = settings(max_examples=int(os.environ.get("FUZZ_EXAMPLES", "60")), deadline=timedelta(seconds=5), derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def assert_user_error(exc: BaseException, path: Path) -> None:
    text = str(exc)
    assert isinstance(exc, UserError), f"{type(exc).__name__}: {text}"
    assert text and "\n" not in text, repr(text)
    assert str(path) in text or path.name in text, text


# ------------------------------------------------------------------------------------------ CSV import
SIGNAL_UNITS = {  # rig signal -> units of its dimension (a map mostly uses these)
    "piston_position": ["m", "mm"], "pressure_rodless": ["Pa", "bar", "MPa"], "pressure_rod": ["bar"],
    "drive_force": ["N", "kN"], "external_force": ["N"], "hub_angle": ["rad", "deg"], "strain_beam1": ["1"],
}
TIME_UNITS = ["s", "ms", "us", "min"]
WRONG_UNITS = ["", "parsec", "h", "N", "s", "deg"]
COLUMNS = ["t", "x", "p", "f", "q"]
TOKENS = ["1.5", "-2", "3e-3", "1e308", "nan", "inf", "-inf", "", " ", "abc", "0x10", "1,5", "--1", "1e", "+.5"]


def _sometimes(draw, good, bad, odds: int = 12):
    """`good` drawn most of the time, `bad` about one time in `odds` (hypothesis favours the ends of an
    integer range, so the rare branch is a middle value)."""
    return draw(bad) if draw(st.integers(0, odds - 1)) == odds // 2 else draw(good)


@st.composite
def csv_texts(draw, header: bool | None = None, width: int | None = None) -> str:
    """A table with columns t, x, p, ...: header or not, a separator (or a mix), rows of numbers with gaps,
    repeats, steps back, huge times, NaN and garbage, comments, ragged rows, blank lines."""
    separator = _sometimes(draw, st.sampled_from([",", ";", " "]), st.sampled_from(["\t", ", ", ";,", " ;"]))
    width = draw(st.integers(1, 5)) if width is None else width
    rows = draw(st.integers(0, 12))
    lines = []
    if draw(st.booleans()) if header is None else header:
        names = COLUMNS[:width] if draw(st.integers(0, 3)) else list(draw(st.permutations(COLUMNS)))[:width]
        lines.append(separator.join(names))
    t = draw(st.floats(-5.0, 5.0, allow_nan=False))
    for _ in range(rows):
        kind = _sometimes(draw, st.just("step"), st.sampled_from(["gap", "repeat", "back", "huge", "tiny"]))
        t += {"step": 1e-3, "gap": 0.5, "repeat": 0.0, "back": -2e-3, "huge": 3e9, "tiny": 1e-15}[kind]
        cells = [repr(t)]
        for _ in range(width - 1):
            cells.append(_sometimes(draw, st.floats(-1e6, 1e6, allow_nan=False).map(repr), st.sampled_from(TOKENS),
                                    odds=12))
        if draw(st.integers(0, 15)) == 0:
            cells = cells[:-1] if len(cells) > 1 else cells + ["1"]
        lines.append(separator.join(cells))
        if draw(st.integers(0, 10)) == 0:
            lines.append(draw(st.sampled_from(["", "# a comment", "   ", "%% matlab", "\ufeff1,2"])))
    return "\n".join(lines) + draw(st.sampled_from(["", "\n", "\r\n"]))


@st.composite
def expressions(draw) -> str:
    """Mostly linear expressions of the columns and the constant k; sometimes not (products of columns,
    unknown names, unbalanced parentheses, 1e400, division by zero)."""
    operand = st.sampled_from(["x", "x", "2", "0.5", "k", "-x", "(x - 2)", "3e-3 * x"])
    odd = st.sampled_from(["nope", "1e400", "0", "(", ")", "x * p", "1 / 0", "**", "x /", "1e-320"])
    parts = [_sometimes(draw, operand, odd)]
    for _ in range(draw(st.integers(0, 3))):
        parts.append(draw(st.sampled_from(["+", "-", "*", "/"])))
        parts.append(_sometimes(draw, st.sampled_from(["2", "0.5", "k", "x", "1e3", "p"]), odd))
    return " ".join(parts)


@st.composite
def import_maps(draw, header: bool | None = None, width: int = 5) -> dict:
    """A column map, mostly valid, with unknown signals, units of another dimension, missing columns and bad
    expressions mixed in."""
    signals = {}
    keys = draw(st.lists(st.sampled_from(list(SIGNAL_UNITS)), min_size=1, max_size=3, unique=True))
    if draw(st.integers(0, 6)) == 3:
        keys.append(draw(st.sampled_from(["nope", "hub_rate_typo", "tip_deflection"])))
    for key in keys:
        unit = _sometimes(draw, st.sampled_from(SIGNAL_UNITS.get(key, ["1"])), st.sampled_from(WRONG_UNITS))
        body = {"expression": draw(expressions()), "unit": unit}
        if draw(st.booleans()):
            body["optional"] = draw(st.booleans())
        signals[key] = body
    doc = {"time": {"column": _sometimes(draw, st.just("t"), st.sampled_from(["col1", "time", "x"])),
                    "unit": _sometimes(draw, st.sampled_from(TIME_UNITS), st.sampled_from(WRONG_UNITS))},
           "signals": signals,
           "header": draw(st.booleans()) if header is None else _sometimes(draw, st.just(header), st.booleans())}
    if draw(st.booleans()):
        doc["separator"] = draw(st.sampled_from(["auto", "comma", "semicolon", "whitespace", "tab"]))
    if draw(st.integers(0, 3)) == 0 or not doc["header"]:
        doc["columns"] = _sometimes(draw, st.just(COLUMNS[:width]), st.lists(st.sampled_from(COLUMNS + ["col1", "k", "1x"]),
                                                                     max_size=5))
    doc["constants"] = {"k": _sometimes(draw, st.sampled_from([2.0, -1.0, 0.25]), st.sampled_from([1e308, 0.0]))}
    if draw(st.integers(0, 8)) == 4:
        doc[draw(st.sampled_from(["formt", "namespace", "comment", "format"]))] = draw(
            st.sampled_from(["sim", "mat", "#", 3, None]))
    return doc


@st.composite
def import_cases(draw) -> tuple[str, dict]:
    """A table and a map that mostly agree on the header."""
    header = draw(st.booleans())
    width = draw(st.integers(1, 5))
    return draw(csv_texts(header, width)), draw(import_maps(header, width))


@FUZZ
@given(case=import_cases(), suffix=st.sampled_from([".csv", ".csv", ".csv", ".txt", ".dat", ".xlsx"]))
def test_import_csv_and_map(case, suffix):
    text, mapping = case
    from shell_manipulator_sim.io.bags import read_signals
    from shell_manipulator_sim.io.importer import import_to_bag

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        source, map_path, out = tmp / f"log{suffix}", tmp / "map.yaml", tmp / "bag"
        source.write_text(text, encoding="utf-8")
        map_path.write_text(dump_yaml(mapping))
        try:
            summary = import_to_bag(source, map_path, out)
        except Exception as exc:   # noqa: BLE001 - the point: which exception
            text_ = str(exc)
            assert isinstance(exc, UserError), f"{type(exc).__name__}: {text_}"
            assert text_ and "\n" not in text_, repr(text_)
            assert any(str(p) in text_ for p in (source, map_path, out)), text_
            assert not out.exists() and [p.name for p in tmp.iterdir()] == [source.name, map_path.name] or \
                sorted(p.name for p in tmp.iterdir()) == sorted([source.name, map_path.name])
            return
        series = read_signals(out, "rig")
        assert sorted(series) == sorted(summary.signals)
        for key, s in series.items():
            assert len(s) == summary.rows, key
            assert all(math.isfinite(v) for v in s.values), (key, s.values)
            assert all(b > a for a, b in zip(s.t[:-1], s.t[1:])), (key, s.t)


# ------------------------------------------------------------------------------------------ YAML loaders
def _paths(node, prefix=()):
    """Every key path of a parsed YAML document (dict keys and list indices)."""
    out = []
    if isinstance(node, dict):
        for k, v in node.items():
            out.append(prefix + (k,))
            out.extend(_paths(v, prefix + (k,)))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out.append(prefix + (i,))
            out.extend(_paths(v, prefix + (i,)))
    return out


SCALARS = (st.none() | st.booleans() | st.integers(-10**9, 10**9) | st.floats(allow_nan=True, allow_infinity=True)
           | st.text(string.printable, max_size=10)
           | st.sampled_from(["0.025 mm", "1e-5", "yes", "~", "rkf45", "lugre_film", "A", "sensor", "Pa", "rad",
                              "sensor_msgs/msg/JointState", "position[0]", "/clock", "rig"]))
VALUES = st.recursive(SCALARS, lambda inner: st.lists(inner, max_size=3)
                      | st.dictionaries(st.text(string.ascii_lowercase + "_", min_size=1, max_size=8), inner,
                                        max_size=3), max_leaves=6)


@st.composite
def edited_documents(draw, original):
    """The document with a few random edits: a value replaced, a key deleted, renamed or added, a list
    element dropped or duplicated."""
    import copy

    doc = copy.deepcopy(original)
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(doc)
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = doc
        for part in path[:-1]:
            parent = parent[part]
        last = path[-1]
        action = draw(st.sampled_from(["replace", "replace", "delete", "rename", "add", "duplicate"]))
        if action == "replace":
            parent[last] = draw(VALUES)
        elif action == "delete":
            del parent[last]
        elif action == "rename" and isinstance(parent, dict):
            parent[draw(st.text(string.ascii_lowercase, min_size=1, max_size=6))] = parent.pop(last)
        elif action == "add" and isinstance(parent, dict):
            parent[draw(st.text(string.ascii_lowercase + "_", min_size=1, max_size=8))] = draw(VALUES)
        elif action == "duplicate" and isinstance(parent, list):
            parent.append(copy.deepcopy(parent[last]))
    return doc

@st.composite
def damaged_texts(draw, text: str) -> str:
    """The file's text cut, with characters inserted, or replaced by random text."""
    kind = draw(st.sampled_from(["cut", "insert", "random"]))
    if kind == "random":
        return draw(st.text(max_size=200))
    position = draw(st.integers(0, len(text)))
    if kind == "cut":
        return text[:position]
    return text[:position] + draw(st.text(string.printable + "\u00e9\u2028", min_size=1, max_size=8)) + text[position:]


def _load_params(path):
    from shell_manipulator_sim.params import load_params

    return load_params(path)


def _load_topics(path):
    from shell_manipulator_sim.topics import parse_topics

    return parse_topics(load_yaml(path), str(path))   # what load_topics does, without its cache


def _load_emulation(path):
    from shell_manipulator_sim.rig.config import load_emulation_config

    return load_emulation_config(path)


def _load_rig_terms(path):
    from shell_manipulator_sim.identify.rig_terms import load_rig_terms

    return load_rig_terms(path)


def _load_import_map(path):
    from shell_manipulator_sim.io.importer import load_import_map

    return load_import_map(path)


LOADERS = {
    "rig parameters": (ROOT / "config" / "rig.yaml", _load_params),
    "msg_configs": (ROOT / "msg_configs" / "topics.yaml", _load_topics),
    "emulation config": (ROOT / "config" / "emulation.yaml", _load_emulation),
    "rig terms": (ROOT / "config" / "identification" / "shell_cylinder.yaml", _load_rig_terms),
    "import map": (ROOT / "msg_configs" / "imports" / "cylinder_seal_friction.yaml", _load_import_map),
}


def _check_loader(load, text: str) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "file.yaml"
        path.write_text(text, encoding="utf-8")
        try:
            load(path)
        except Exception as exc:   # noqa: BLE001 - the point: which exception
            assert_user_error(exc, path)


@pytest.mark.parametrize("loader", list(LOADERS))
def test_yaml_loader_edits(loader):
    source, load = LOADERS[loader]
    original = load_yaml(source)
    load(source)                                     # the shipped file loads

    @FUZZ
    @given(doc=edited_documents(original))
    def check(doc):
        _check_loader(load, dump_yaml(doc))

    check()


@pytest.mark.parametrize("loader", list(LOADERS))
def test_yaml_loader_damaged_text(loader):
    source, load = LOADERS[loader]
    text = source.read_text()

    @FUZZ
    @given(damaged=damaged_texts(text))
    def check(damaged):
        _check_loader(load, damaged)

    check()


SI_UNITS = {"piston_position": "m", "pressure_rodless": "Pa", "drive_force": "N", "hub_angle": "rad"}


@st.composite
def valid_import_cases(draw) -> tuple[str, dict, list[float], dict]:
    """A well-formed table (any separator, header or not, uneven steps and gaps) with a map in SI units whose
    signals are plain columns: the import must succeed and give back exactly the table."""
    separator = draw(st.sampled_from([",", ";", " ", "\t"]))
    keys = draw(st.lists(st.sampled_from(list(SI_UNITS)), min_size=1, max_size=4, unique=True))
    columns = ["t"] + [f"c{i}" for i in range(len(keys))]
    steps = draw(st.lists(st.sampled_from([1e-3, 5e-4, 0.37, 2.0]), min_size=1, max_size=30))
    t = [draw(st.floats(-5.0, 5.0, allow_nan=False))]
    for step in steps:
        t.append(t[-1] + step)
    values = {key: draw(st.lists(st.floats(-1e6, 1e6, allow_nan=False), min_size=len(t), max_size=len(t)))
              for key in keys}
    header = draw(st.booleans())
    lines = [separator.join(columns)] if header else []
    for i, ti in enumerate(t):
        lines.append(separator.join([repr(ti)] + [repr(values[key][i]) for key in keys]))
    mapping = {"time": {"column": "t", "unit": "s"}, "header": header,
               "signals": {key: {"expression": column, "unit": SI_UNITS[key]}
                           for key, column in zip(keys, columns[1:])}}
    if not header:
        mapping["columns"] = columns
    return "\n".join(lines) + "\n", mapping, t, values


@FUZZ
@given(case=valid_import_cases())
def test_import_of_a_well_formed_table_gives_back_the_table(case):
    """The success path is fuzzed too (the mixed strategies above mostly end in a clean refusal)."""
    text, mapping, t, values = case
    from shell_manipulator_sim.io.bags import read_signals
    from shell_manipulator_sim.io.importer import import_to_bag

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        source, map_path, out = tmp / "log.csv", tmp / "map.yaml", tmp / "bag"
        source.write_text(text, encoding="utf-8")
        map_path.write_text(dump_yaml(mapping))
        summary = import_to_bag(source, map_path, out)
        assert summary.rows == len(t)
        series = read_signals(out, "rig")
        assert sorted(series) == sorted(values)
        for key, s in series.items():
            assert list(s.values) == pytest.approx(values[key], rel=1e-12, abs=1e-9), key
            assert list(s.t) == pytest.approx(t, abs=1e-9), key
