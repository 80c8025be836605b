"""Tables 6.1-6.3 in the report's layout: the transcribed reference numbers, Markdown, CSV and the comparison."""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest

from gesture_model.report_tables import (
    METRIC_GROUPS,
    PARAMETERS,
    REPORT_TABLE_6_1,
    REPORT_TABLE_6_2,
    REPORT_TABLE_6_3,
    ResultTable,
    TableRow,
    column_names,
    comparison_markdown,
    to_csv,
    to_markdown,
)


def _value(row: TableRow, group: str, parameter: str) -> float:
    return float(row.values[METRIC_GROUPS.index(group), PARAMETERS.index(parameter)])


def test_reference_tables_have_the_reports_rows() -> None:
    assert [r.key for r in REPORT_TABLE_6_1.rows][:3] == [("Remapped", "1"), ("Remapped", "2"), ("Remapped", "3")]
    assert len(REPORT_TABLE_6_1.rows) == 15 and len(REPORT_TABLE_6_2.rows) == 8 and len(REPORT_TABLE_6_3.rows) == 8
    assert {r.group for r in REPORT_TABLE_6_3.rows} == {"Viterbi", "α_t", "γ_t", "α_t × γ_t"}


def test_reference_values_sit_in_the_right_columns() -> None:
    # spot checks against the report's printed tables (chapter 6)
    remapped_3 = REPORT_TABLE_6_1.row("Remapped", "3")
    assert remapped_3 is not None
    assert _value(remapped_3, "CrossCorr", "V") == 0.33
    assert _value(remapped_3, "CrossCorr with DTW", "D") == 0.54
    assert _value(remapped_3, "Err", "C") == 0.52
    assert _value(remapped_3, "Err with DTW", "C") == 0.50
    crf_1 = REPORT_TABLE_6_1.row("Discrete CRF", "1")
    assert crf_1 is not None and _value(crf_1, "Err", "V") == 0.99
    online = REPORT_TABLE_6_3.row("α_t", "Continuous Remapped HMM")
    assert online is not None
    assert _value(online, "CrossCorr", "D") == 0.36 and _value(online, "Err with DTW", "A") == 0.42
    crf_continuous = REPORT_TABLE_6_2.row("", "CRF with Continuous Features")
    assert crf_continuous is not None and _value(crf_continuous, "CrossCorr", "A") == 0.02


def test_table_6_2_remapped_row_equals_table_6_1_c3_row() -> None:
    # the report repeats its c_x = 3 remapped row in Tables 6.2 and 6.3; a transcription slip would break this
    a = REPORT_TABLE_6_1.row("Remapped", "3")
    b = REPORT_TABLE_6_2.row("", "Continuous Remapped HMM")
    c = REPORT_TABLE_6_3.row("Viterbi", "Continuous Remapped HMM")
    assert a is not None and b is not None and c is not None
    np.testing.assert_array_equal(a.values, b.values)
    np.testing.assert_array_equal(b.values, c.values)


def _table() -> ResultTable:
    values = np.arange(20, dtype=float).reshape(4, 5) / 100 - 0.05
    rows = (TableRow("Remapped", "1", values), TableRow("Remapped", "2", values + 0.001),
            TableRow("Joint", "1", values * 2))
    return ResultTable("Table 6.1", "caption", "Model", "c_x", rows)


def test_markdown_layout_has_22_columns_and_groups_once() -> None:
    lines = to_markdown(_table()).splitlines()
    header = next(line for line in lines if line.startswith("| Model"))
    assert header.count("|") == 23  # 22 columns
    assert "CrossCorr with DTW T" in header and "Err with DTW T" in header
    body = [line for line in lines if line.startswith("| ") and not line.startswith("| Model")]
    assert body[0].startswith("| Remapped | 1 | -0.05 | -0.04 |")
    assert body[1].startswith("|  | 2 |")  # group printed only where it changes, as in the report
    assert body[2].startswith("| Joint | 1 |")
    cells = [c.strip() for c in body[0].split("|")[3:-1]]
    assert cells[:2] == ["-0.05", "-0.04"] and cells[10:12] == ["0.050", "0.060"]  # Err with 3 decimals
    assert to_markdown(ResultTable("t", "", "", "", (TableRow("", "r", np.full((4, 5), -1e-4)),))).count(
        "-0.0") == 0  # no negative zero


def test_csv_keeps_full_precision_and_flat_column_names() -> None:
    table = _table()
    rows = list(csv.reader(io.StringIO(to_csv(table))))
    assert rows[0] == ["Model", "c_x", *column_names()]
    assert len(rows) == 4
    parsed = np.array([float(v) for v in rows[2][2:]]).reshape(4, 5)
    np.testing.assert_array_equal(parsed, table.rows[1].values)


def test_comparison_puts_measured_beside_reference() -> None:
    rows = (TableRow("Remapped", "3", np.full((4, 5), 0.123)), TableRow("Other", "9", np.zeros((4, 5))))
    measured = ResultTable("Table 6.1", "", "Model", "c_x", rows)
    text = comparison_markdown(measured, REPORT_TABLE_6_1)
    remapped = next(line for line in text.splitlines() if line.startswith("| Remapped | 3 |"))
    assert "| 0.12 / -0.02 | 0.12 / 0.33 |" in remapped
    assert "| 0.123 / 0.11 | 0.123 / 0.44 |" in remapped  # Err: ours with 3 decimals, the report's as printed
    other = next(line for line in text.splitlines() if "| 9 |" in line)
    assert "0.00 / -" in other  # a row the report does not have
    only_report = next(line for line in text.splitlines() if line.startswith("| Discrete CRF | 1 |"))
    assert "- / 0.99" in only_report
    assert "Levine" in text


def test_row_with_wrong_shape_is_rejected() -> None:
    with pytest.raises(ValueError, match=r"shape \(4, 5\)"):
        TableRow("Remapped", "1", np.zeros((5, 4)))
