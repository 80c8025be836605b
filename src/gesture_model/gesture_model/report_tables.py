"""Tables 6.1-6.3 of Levine (2009) in the report's layout: measured tables, the report's own numbers, output.

Every table of chapter 6 has one row per model (Table 6.1: per model and input window c_x; Table 6.3:
per selection heuristic and model) and 20 numeric columns: four metric groups of section 6.1 —
CrossCorr, CrossCorr with DTW, Err, Err with DTW — each over the five motion parameters
T, V, D, A, C of section 3.3 (the report's column order).

* :class:`ResultTable` holds such a table; :func:`to_markdown` and :func:`to_csv` write it (a row whose fit
  failed shows ``failed`` in every cell, and the Markdown lists the cause under the table),
  :func:`comparison_markdown` writes measured and reference values side by side ("ours / report").
* :data:`REPORT_TABLE_6_1`, :data:`REPORT_TABLE_6_2`, :data:`REPORT_TABLE_6_3` are the report's numbers,
  transcribed from Levine, S. (2009), *Modeling Body Language from Speech in Natural Conversation*,
  Stanford University, chapter 6, Tables 6.1 (p. 26), 6.2 (p. 28) and 6.3 (p. 30). They are the
  reference to compare with, never a result of this code.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

METRIC_GROUPS: tuple[str, ...] = ("CrossCorr", "CrossCorr with DTW", "Err", "Err with DTW")
PARAMETERS: tuple[str, ...] = ("T", "V", "D", "A", "C")
REPORT_CITATION = ("Levine, S. (2009). Modeling Body Language from Speech in Natural Conversation. "
                   "Stanford University, chapter 6")


@dataclass(frozen=True)
class TableRow:
    """One row: ``group`` (e.g. the model of Table 6.1 or the heuristic of Table 6.3), ``label``, values (4, 5).

    ``values[g, p]`` is metric group ``METRIC_GROUPS[g]`` for parameter ``PARAMETERS[p]``.
    """

    group: str
    label: str
    values: FloatArray
    #: why the fit behind this row failed (its values are then NaN and printed ``failed``)
    failure: str | None = None

    def __post_init__(self) -> None:
        values = np.asarray(self.values, dtype=float)
        if values.shape != (len(METRIC_GROUPS), len(PARAMETERS)):
            raise ValueError(f"row {self.group!r}/{self.label!r}: values must have shape "
                             f"({len(METRIC_GROUPS)}, {len(PARAMETERS)}), got {values.shape}")
        object.__setattr__(self, "values", values)

    @property
    def key(self) -> tuple[str, str]:
        return (self.group, self.label)


@dataclass(frozen=True)
class ResultTable:
    """A chapter-6 table: ``group_header`` / ``label_header`` name the two leading columns."""

    name: str
    caption: str
    group_header: str
    label_header: str
    rows: tuple[TableRow, ...] = field(default_factory=tuple)

    def row(self, group: str, label: str) -> TableRow | None:
        for row in self.rows:
            if row.key == (group, label):
                return row
        return None


#: Markdown digits of the Err groups: in millimetre-based units Err is mostly below 0.05, so two digits hide it
ERR_DIGITS = 3


def _format(value: float, digits: int = 2) -> str:
    if not math.isfinite(value):
        return "n/a"
    text = f"{value:.{digits}f}"
    return text[1:] if text.startswith("-") and float(text) == 0.0 else text


def _group_digits(group: int, digits: int, err_digits: int) -> int:
    return err_digits if METRIC_GROUPS[group].startswith("Err") else digits


def column_names() -> list[str]:
    """Flat names of the 20 numeric columns, e.g. ``"CrossCorr with DTW V"``."""
    return [f"{group} {parameter}" for group in METRIC_GROUPS for parameter in PARAMETERS]


def _header(table: ResultTable) -> list[str]:
    names = [table.group_header, table.label_header]
    for group in METRIC_GROUPS:
        names += [f"{group} {PARAMETERS[0]}", *PARAMETERS[1:]]
    return names


def _markdown_lines(header: Sequence[str], body: Iterable[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(cells) + " |" for cells in body]
    return lines


def to_markdown(table: ResultTable, digits: int = 2, err_digits: int = ERR_DIGITS) -> str:
    """The table as GitHub Markdown, group shown only where it changes (as the report prints it).

    CrossCorr columns with ``digits`` decimals (the report's 2), Err columns with ``err_digits``.
    """
    body = []
    previous = None
    for row in table.rows:
        shown = row.group if row.group != previous else ""
        previous = row.group
        body.append([shown, row.label, *(_cell(row, g, p, _group_digits(g, digits, err_digits))
                                         for g in range(len(METRIC_GROUPS)) for p in range(len(PARAMETERS)))])
    lines = [f"**{table.name}.** {table.caption}", "", *_markdown_lines(_header(table), body)]
    failed = [row for row in table.rows if row.failure]
    if failed:
        lines += ["", *(f"- **failed**: {row.group} {row.label}: {row.failure}".replace("  ", " ") for row in failed)]
    return "\n".join(lines) + "\n"


FAILED_CELL = "failed"


def _cell(row: TableRow, group: int, parameter: int, digits: int) -> str:
    return FAILED_CELL if row.failure else _format(float(row.values[group, parameter]), digits)


def to_csv(table: ResultTable) -> str:
    """The table as CSV: ``group, label`` then the 20 columns of :func:`column_names`, full precision."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow([table.group_header, table.label_header, *column_names()])
    for row in table.rows:
        writer.writerow([row.group, row.label, *((FAILED_CELL,) * row.values.size if row.failure else
                                                 (repr(float(v)) for v in row.values.ravel()))])
    return buffer.getvalue()


def comparison_markdown(measured: ResultTable, reference: ResultTable, digits: int = 2,
                        err_digits: int = ERR_DIGITS) -> str:
    """Measured and reference side by side, every cell ``ours / report``; rows of either table, measured first.

    Rows are matched on (group, label); a row only one table has shows ``-`` for the other. Ours with ``digits``
    decimals (``err_digits`` in the Err columns), the report's as printed (2).
    """
    keys = [row.key for row in measured.rows]
    keys += [row.key for row in reference.rows if row.key not in keys]
    body = []
    previous = None
    for group, label in keys:
        ours, theirs = measured.row(group, label), reference.row(group, label)
        cells = []
        for g in range(len(METRIC_GROUPS)):
            for p in range(len(PARAMETERS)):
                left = _cell(ours, g, p, _group_digits(g, digits, err_digits)) if ours is not None else "-"
                right = _format(float(theirs.values[g, p]), 2) if theirs is not None else "-"
                cells.append(f"{left} / {right}")
        body.append([group if group != previous else "", label, *cells])
        previous = group
    lines = [
        f"**{measured.name}, measured / report.** Each cell: this project's value / the report's value "
        f"({REPORT_CITATION}, {reference.name}).",
        "",
        *_markdown_lines(_header(measured), body),
    ]
    return "\n".join(lines) + "\n"


# -------------------------------------------------------------------------------------- the report's numbers
def _parse_reference(text: Sequence[tuple[str, str, str]], name: str, caption: str, group_header: str,
                     label_header: str) -> ResultTable:
    """Rows ``(group, label, "20 whitespace-separated numbers")`` into a ResultTable."""
    rows = []
    for group, label, numbers in text:
        values = np.array([float(v) for v in numbers.split()], dtype=float)
        if values.size != len(METRIC_GROUPS) * len(PARAMETERS):
            raise ValueError(f"{name}: row {group}/{label} has {values.size} numbers, expected 20")
        rows.append(TableRow(group, label, values.reshape(len(METRIC_GROUPS), len(PARAMETERS))))
    return ResultTable(name, caption, group_header, label_header, tuple(rows))


# Table 6.1 of the report (p. 26): offline (Viterbi) synthesis with input windows c_x = 1..5.
_TABLE_6_1 = (
    ("Remapped", "1",
     "0.00 0.31 0.47 0.29 0.25 0.06 0.40 0.54 0.38 0.34 0.13 0.44 0.03 0.44 0.52 0.12 0.43 0.03 0.43 0.51"),
    ("Remapped", "2",
     "-0.02 0.31 0.44 0.31 0.28 0.06 0.41 0.52 0.41 0.38 0.12 0.44 0.03 0.44 0.52 0.11 0.42 0.03 0.42 0.51"),
    ("Remapped", "3",
     "-0.02 0.33 0.45 0.33 0.30 0.09 0.45 0.54 0.45 0.43 0.11 0.44 0.03 0.43 0.52 0.10 0.42 0.03 0.42 0.50"),
    ("Remapped", "4",
     "0.03 0.29 0.39 0.29 0.27 0.17 0.40 0.49 0.41 0.39 0.11 0.45 0.03 0.45 0.54 0.10 0.43 0.03 0.42 0.51"),
    ("Remapped", "5",
     "-0.08 0.20 0.29 0.21 0.18 0.07 0.36 0.43 0.36 0.35 0.11 0.48 0.03 0.47 0.57 0.09 0.44 0.03 0.43 0.53"),
    ("Joint", "1",
     "0.08 0.25 0.38 0.20 0.16 0.18 0.37 0.48 0.31 0.29 0.10 0.46 0.03 0.46 0.55 0.08 0.45 0.03 0.44 0.53"),
    ("Joint", "2",
     "0.00 0.14 0.18 0.15 0.09 0.17 0.40 0.41 0.41 0.37 0.08 0.53 0.03 0.51 0.61 0.07 0.48 0.02 0.46 0.56"),
    ("Joint", "3",
     "0.01 0.22 0.32 0.23 0.17 0.19 0.42 0.48 0.44 0.41 0.08 0.48 0.03 0.47 0.57 0.07 0.45 0.02 0.42 0.54"),
    ("Joint", "4",
     "0.03 0.19 0.30 0.17 0.15 0.21 0.40 0.50 0.37 0.37 0.08 0.47 0.03 0.50 0.60 0.06 0.41 0.02 0.45 0.56"),
    ("Joint", "5",
     "0.04 0.15 0.22 0.19 0.15 0.24 0.40 0.43 0.40 0.40 0.09 0.54 0.03 0.51 0.60 0.07 0.49 0.02 0.46 0.55"),
    ("Discrete CRF", "1",
     "0.00 0.00 0.00 0.00 0.00 0.00 0.00 0.00 0.00 0.00 0.06 0.99 0.05 0.95 0.55 0.06 0.99 0.05 0.95 0.55"),
    ("Discrete CRF", "2",
     "0.05 0.08 0.17 0.08 0.07 0.21 0.29 0.33 0.28 0.28 0.08 0.44 0.04 0.47 0.50 0.07 0.41 0.03 0.43 0.45"),
    ("Discrete CRF", "3",
     "-0.03 0.20 0.26 0.22 0.20 0.14 0.38 0.41 0.40 0.39 0.09 0.51 0.04 0.52 0.45 0.08 0.46 0.03 0.46 0.38"),
    ("Discrete CRF", "4",
     "-0.10 0.21 0.31 0.21 0.19 0.10 0.40 0.47 0.38 0.38 0.09 0.52 0.03 0.51 0.45 0.08 0.46 0.03 0.47 0.38"),
    ("Discrete CRF", "5",
     "0.01 0.15 0.18 0.15 0.12 0.13 0.28 0.32 0.29 0.27 0.10 0.46 0.04 0.47 0.47 0.09 0.43 0.03 0.44 0.43"),
)

# Table 6.2 of the report (p. 28): the eight models offline, c_x = 3.
_TABLE_6_2 = (
    ("", "Discrete Joint HMM",
     "-0.00 0.23 0.24 0.24 0.22 0.14 0.44 0.43 0.42 0.41 0.09 0.53 0.03 0.52 0.61 0.08 0.48 0.03 0.46 0.55"),
    ("", "Discrete Remapped HMM",
     "0.01 0.29 0.38 0.30 0.27 0.20 0.44 0.51 0.45 0.44 0.11 0.42 0.03 0.48 0.48 0.09 0.38 0.03 0.44 0.44"),
    ("", "CRF with Discrete Features",
     "-0.03 0.20 0.26 0.22 0.20 0.14 0.38 0.41 0.40 0.39 0.09 0.51 0.04 0.52 0.45 0.08 0.46 0.03 0.46 0.38"),
    ("", "Continuous Joint HMM",
     "0.01 0.22 0.32 0.23 0.17 0.19 0.42 0.48 0.44 0.41 0.08 0.48 0.03 0.47 0.57 0.07 0.45 0.02 0.42 0.54"),
    ("", "Cont. Entropic Joint HMM",
     "-0.04 0.21 0.27 0.24 0.19 0.13 0.40 0.42 0.42 0.39 0.08 0.53 0.03 0.52 0.60 0.07 0.49 0.02 0.47 0.56"),
    ("", "Continuous Remapped HMM",
     "-0.02 0.33 0.45 0.33 0.30 0.09 0.45 0.54 0.45 0.43 0.11 0.44 0.03 0.43 0.52 0.10 0.42 0.03 0.42 0.50"),
    ("", "Cont. Entropic Remapped HMM",
     "-0.00 0.31 0.41 0.34 0.29 0.12 0.42 0.50 0.43 0.40 0.11 0.45 0.03 0.44 0.53 0.10 0.44 0.03 0.42 0.51"),
    ("", "CRF with Continuous Features",
     "0.04 0.12 0.12 0.02 0.09 0.15 0.21 0.20 0.13 0.19 0.11 0.44 0.05 0.56 0.48 0.10 0.40 0.05 0.53 0.43"),
)

# Table 6.3 of the report (p. 30): online selection heuristics vs Viterbi, c_x = 3.
_TABLE_6_3 = (
    ("Viterbi", "Continuous Joint HMM",
     "0.01 0.22 0.32 0.23 0.17 0.19 0.42 0.48 0.44 0.41 0.08 0.48 0.03 0.47 0.57 0.07 0.45 0.02 0.42 0.54"),
    ("Viterbi", "Continuous Remapped HMM",
     "-0.02 0.33 0.45 0.33 0.30 0.09 0.45 0.54 0.45 0.43 0.11 0.44 0.03 0.43 0.52 0.10 0.42 0.03 0.42 0.50"),
    ("α_t", "Continuous Joint HMM",
     "0.01 0.16 0.25 0.19 0.12 0.21 0.43 0.46 0.45 0.41 0.08 0.51 0.03 0.48 0.59 0.06 0.46 0.02 0.43 0.55"),
    ("α_t", "Continuous Remapped HMM",
     "-0.01 0.27 0.36 0.26 0.23 0.20 0.48 0.52 0.48 0.48 0.11 0.47 0.03 0.46 0.55 0.09 0.44 0.02 0.42 0.51"),
    ("γ_t", "Continuous Joint HMM",
     "-0.07 0.19 0.27 0.18 0.15 0.12 0.43 0.47 0.38 0.40 0.09 0.51 0.03 0.48 0.59 0.07 0.46 0.02 0.43 0.55"),
    ("γ_t", "Continuous Remapped HMM",
     "0.08 0.21 0.24 0.19 0.19 0.14 0.35 0.36 0.34 0.35 0.09 0.53 0.03 0.51 0.59 0.08 0.50 0.03 0.47 0.56"),
    ("α_t × γ_t", "Continuous Joint HMM",
     "0.01 0.14 0.20 0.17 0.11 0.21 0.37 0.40 0.38 0.36 0.08 0.51 0.03 0.48 0.59 0.06 0.46 0.02 0.43 0.55"),
    ("α_t × γ_t", "Continuous Remapped HMM",
     "-0.02 0.19 0.25 0.19 0.14 0.20 0.40 0.43 0.41 0.39 0.09 0.51 0.03 0.50 0.60 0.07 0.47 0.02 0.45 0.56"),
)

CAPTION_6_1 = ("Offline (Viterbi) synthesis with input windows c_x = 1..5 on the test split; every model "
               "trained on the training split (report: 12 and 7 minutes).")
CAPTION_6_2 = ("Offline synthesis by the eight models, c_x = 3 (1 s); continuous HMMs 48 states, discrete "
               "models 32 output and 64 input clusters, discrete HMMs 32 states.")
CAPTION_6_3 = ("Online synthesis with the selection heuristics argmax alpha_t, argmax gamma_t and "
               "argmax alpha_t x gamma_t (section 5.5), with offline Viterbi for comparison, c_x = 3.")

#: the report's Table 6.1 (models Remapped, Joint, Discrete CRF; label c_x)
REPORT_TABLE_6_1 = _parse_reference(_TABLE_6_1, "Table 6.1", CAPTION_6_1, "Model", "c_x")
#: the report's Table 6.2 (group empty; label the model)
REPORT_TABLE_6_2 = _parse_reference(_TABLE_6_2, "Table 6.2", CAPTION_6_2, "", "Model")
#: the report's Table 6.3 (group the selection heuristic; label the model)
REPORT_TABLE_6_3 = _parse_reference(_TABLE_6_3, "Table 6.3", CAPTION_6_3, "Selection", "Model")
