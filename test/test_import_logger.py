"""Real logger files import as they are: one test per quirk (files written in those formats), and a logger folder
in the real format of the rotary vane fleet (rig/fleet.py, every quirk at once) imports unedited."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from shell_manipulator_sim import cli
from shell_manipulator_sim.errors import DataError
from shell_manipulator_sim.io.bags import read_signals
from shell_manipulator_sim.io.importer import import_scales, import_to_bag, relative_signals
from shell_manipulator_sim.io.readers import column_identifier, read_table


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


MAP = """
separator: tab
header: true
time: {column: Sample, unit: sample, rate: 1000}
signals:
  actuator_angle: {expression: "0.001 * Angle", unit: rad}
  pressure_rodless: {expression: PA, unit: bar}
"""


def test_empty_trailing_cells(tmp_path):
    # text columns filled only on the first rows: every later row ends in tabs ("line 9: expected 18 columns, got
    # 17" when the line was stripped); a row that stops early inside the text columns is the same row
    rows = ["Sample\tAngle\tPA\tUnit\tF_Names", "0\t10\t50\tHRA 07\tAngle", "1\t11\t51\t\tPA", "2\t12\t52\t\t",
            "3\t13\t53\t", "4\t14\t54"]
    log = _write(tmp_path / "log.txt", "\n".join(rows) + "\n")
    summary = import_to_bag(log, _write(tmp_path / "map.yaml", MAP), tmp_path / "bag")
    s = read_signals(tmp_path / "bag", "rig")
    np.testing.assert_allclose(s["actuator_angle"].values, 1e-3 * np.arange(10, 15))
    np.testing.assert_allclose(s["pressure_rodless"].values, 1e5 * np.arange(50, 55))
    assert summary.rows == 5 and summary.skipped_columns == ["F_Names", "Unit"]
    # a row that ends before a column the map reads is still an error, naming the line
    log.write_text("\n".join(rows[:3] + ["2\t12"]) + "\n")
    with pytest.raises(DataError, match="line 4: expected 5 columns, got 2"):
        import_to_bag(log, tmp_path / "map.yaml", tmp_path / "bad")
    # extra cells beyond the header are accepted only when empty
    log.write_text("\n".join(rows[:3] + ["2\t12\t52\t\t\t\t"]) + "\n")
    assert import_to_bag(log, tmp_path / "map.yaml", tmp_path / "extra").rows == 3
    log.write_text("\n".join(rows[:3] + ["2\t12\t52\t\t\tx"]) + "\n")
    with pytest.raises(DataError, match="line 4: expected 5 columns, got 6"):
        import_to_bag(log, tmp_path / "map.yaml", tmp_path / "bad")


def test_text_columns_anywhere(tmp_path):
    # text (with spaces) first, in the middle and last; the map reads the numbers around them
    text = "Unit\tSample\tLabel\tAngle\tPA\tNote\n" + "".join(
        f"HRA {k}\t{k}\tVar Accel {k}\t{k}\t{40 + k}\tok then\n" for k in range(4))
    summary = import_to_bag(_write(tmp_path / "log.txt", text), _write(tmp_path / "map.yaml", MAP), tmp_path / "bag")
    s = read_signals(tmp_path / "bag", "rig")
    np.testing.assert_allclose(s["pressure_rodless"].values, 1e5 * (40 + np.arange(4)))
    np.testing.assert_allclose(s["actuator_angle"].t, np.arange(4) / 1000.0, atol=1e-12)
    assert summary.skipped_columns == ["Label", "Note", "Unit"]


def test_sample_index_time_with_a_stated_rate(tmp_path):
    # the index need not start at 0 and the rate is the map's; the time is index / rate
    text = "Sample\tAngle\tPA\n" + "".join(f"{100 + k}\t{k}\t1\n" for k in range(5))
    import_to_bag(_write(tmp_path / "log.txt", text), _write(tmp_path / "map.yaml", MAP.replace("1000", "250")),
                  tmp_path / "bag")
    np.testing.assert_allclose(read_signals(tmp_path / "bag", "rig")["actuator_angle"].t,
                               (100 + np.arange(5)) / 250.0, atol=1e-12)


def test_header_variants(tmp_path):
    # names with units and blanks become identifiers; a logger preamble, a units line, CRLF, a BOM, decimal comma
    assert [column_identifier(n, i) for i, n in enumerate(["P_A [cnt]", "Temp.Oil (degC)", "2nd gauge", "", "Sample"])] \
        == ["P_A_cnt", "Temp_Oil_degC", "c_2nd_gauge", "col4", "Sample"]
    text = ("\ufeffLogger HRA-LOG 3.1\r\nRate: 1000 Hz\r\nSample;Angle [cnt];P A [bar];Unit\r\n-;cnt;bar;\r\n"
            "0;1000;12,5;HRA\r\n1;1001;12,75;\r\n2;1002;13,0;\r\n")
    log = tmp_path / "log.csv"
    log.write_bytes(text.encode("utf-8"))
    map_path = _write(tmp_path / "map.yaml", """
separator: semicolon
skip_lines: 2
header: true
units_line: true
decimal: comma
time: {column: Sample, unit: sample, rate: 1000}
signals:
  actuator_angle: {expression: "0.001 * Angle_cnt", unit: rad}
  pressure_rodless: {expression: P_A_bar, unit: bar}
""")
    import_to_bag(log, map_path, tmp_path / "bag")
    s = read_signals(tmp_path / "bag", "rig")
    np.testing.assert_allclose(s["pressure_rodless"].values, [12.5e5, 12.75e5, 13.0e5])
    np.testing.assert_allclose(s["actuator_angle"].values, [1.0, 1.001, 1.002])
    # a tab-separated file is found by separator: auto (cells may hold blanks)
    table = read_table(_write(tmp_path / "t.txt", "a\tb c\n1\tx y\n2\t\n"), header=True, numeric={"a"})
    np.testing.assert_allclose(table.columns["a"], [1, 2])
    assert table.skipped == ("b_c",)


def test_raw_counts_with_a_stated_or_unknown_scale(tmp_path, capsys):
    text = "Sample\tAngle\tPA\n" + "".join(f"{k}\t{1000 + k}\t{20000 + k}\n" for k in range(4))
    log = _write(tmp_path / "log.txt", text)
    stated = MAP.replace("expression: PA, unit: bar}", "expression: \"0.0061 * PA\", unit: bar}")
    unknown = MAP.replace("expression: PA, unit: bar}", "expression: \"0.0061 * PA\", unit: bar, scale: unknown}")
    summary = import_to_bag(log, _write(tmp_path / "stated.yaml", stated), tmp_path / "stated")
    assert summary.unknown_scales == [] and relative_signals([tmp_path / "stated"]) == []
    # the counts are carried with the factor, and the bag says the factor is a guess
    code = cli.main(["import", str(log), "--map", str(_write(tmp_path / "unknown.yaml", unknown)), "--out",
                     str(tmp_path / "unknown")])
    out = capsys.readouterr().out
    assert code == 0 and "scale unknown (the map's factor is a guess): pressure_rodless" in out
    assert "relative units" in out
    np.testing.assert_allclose(read_signals(tmp_path / "unknown", "rig")["pressure_rodless"].values,
                               0.0061e5 * (20000 + np.arange(4)), rtol=1e-12)
    scales = import_scales(tmp_path / "unknown")
    assert scales["pressure_rodless"] == {"scale": "unknown", "expression": "0.0061 * PA", "unit": "bar"}
    assert scales["actuator_angle"]["scale"] == "stated"
    assert relative_signals([tmp_path / "unknown", tmp_path / "stated"]) == ["pressure_rodless"]
    code = cli.main(["import", str(log), "--map", str(tmp_path / "unknown.yaml"), "--out", str(tmp_path / "j"),
                     "--json"])
    doc = json.loads(capsys.readouterr().out)
    assert code == 0 and doc["relative_units"] == ["pressure_rodless"]


def test_rotary_vane_logger_folder_imports_unedited(tmp_path):
    # the fleet logger's format with every quirk: header names with units, sample-index time, raw counts of
    # encoder, three gauges, accelerations, temperatures, text columns at the end filled on the first rows only
    from shell_manipulator_sim.rig.fleet import HEADER, rotary_vane_logs

    truth = rotary_vane_logs(tmp_path / "unit", seed=3)
    files = sorted((tmp_path / "unit").glob("stroke_*.txt"))
    assert len(files) == 8
    lines = files[0].read_text().splitlines()
    assert lines[0].split("\t") == HEADER and len(HEADER) == 18
    assert lines[20].endswith("\t" * 5) and lines[1].split("\t")[13] == "HRA 07"   # empty trailing cells
    summary = import_to_bag(tmp_path / "unit", "rotary_vane", tmp_path / "bag")
    rows = sum(len(f.read_text().splitlines()) - 1 for f in files)
    assert summary.rows == rows and len(summary.files) == 8
    assert summary.unknown_scales == ["pressure_rod", "pressure_rodless"]
    assert {"P_S_cnt", "Acc_1_cnt", "T_oil_cnt", "Unit", "F_Names", "Comment"} <= set(summary.skipped_columns)
    s = read_signals(tmp_path / "bag", "rig")
    first = lines[1].split("\t")
    assert s["actuator_angle"].values[0] == pytest.approx(int(first[1]) * 2 * np.pi / 65536, rel=1e-12)
    assert s["pressure_rodless"].values[0] == pytest.approx(int(first[2]) * 400e5 / 65535, rel=1e-12)
    # the physics through the counts: at rest p_A = p_B = the mean pressure (within a count and the noise)
    assert s["pressure_rodless"].values[0] == pytest.approx(truth["pressure_mean"], abs=3e4)
    assert s["actuator_angle"].values[0] == pytest.approx(truth["start_angle"], abs=1e-4)
    # one stroke per file: the strokes follow each other with the map's file gap
    shifts = [f["time_shift_s"] for f in summary.files]
    assert shifts[0] == 0.0 and all(b > a for a, b in zip(shifts, shifts[1:]))
