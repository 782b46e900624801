"""Tests of stagedecouple.io.tables: the three renderings say the same numbers."""

from __future__ import annotations

import csv
import io
import math

import pytest

from stagedecouple.io.tables import Table, format_cell, table_of


def _table() -> Table:
    return table_of(
        [("drive", "drive"), ("peak_urad", "peak |θ| [µrad]"), ("force_n", "force <N>")],
        [["CoR", 111.52345678901234, 3.0], ["exact", 1.2e-7, None], ["bad", math.inf, math.nan]],
    )


def test_csv_keeps_full_precision_and_empty_cells() -> None:
    rows = list(csv.reader(io.StringIO(_table().to_csv())))
    assert rows[0] == ["drive", "peak_urad", "force_n"]
    assert float(rows[1][1]) == 111.52345678901234  # reads back exactly
    assert rows[2] == ["exact", "1.2e-07", ""]
    assert rows[3] == ["bad", "inf", ""]


def test_markdown_escapes_bars_and_rounds() -> None:
    lines = _table().to_markdown(digits=3).splitlines()
    assert lines[0] == "| drive | peak \\|θ\\| [µrad] | force <N> |"
    assert lines[1] == "|---|---:|---:|"
    assert lines[2] == "| CoR | 112 | 3 |"
    assert len(lines) == 5


def test_html_escapes_markup() -> None:
    text = _table().to_html()
    assert "force &lt;N&gt;" in text and ">111.5</td>" in text
    assert text.count("<tr>") == 4


def test_rows_must_fit_the_columns() -> None:
    with pytest.raises(ValueError, match="2 cells for 3 columns"):
        table_of([("a", "a"), ("b", "b"), ("c", "c")], [[1.0, 2.0]])
    with pytest.raises(ValueError, match="one header per column"):
        Table(("a", "b"), ("a",), ())


@pytest.mark.parametrize(("value", "digits", "text"),
                         [(0.1 + 0.2, 0, "0.30000000000000004"), (-math.inf, 3, "-inf"),
                          ("CoG", 3, "CoG"), (12345.0, 2, "1.2e+04")])
def test_format_cell(value: float | str, digits: int, text: str) -> None:
    assert format_cell(value, digits) == text
