"""Numbers for people and files: a small table as CSV, Markdown and HTML, and JSON floats.

Used by the report for the tables it writes beside its figures; the CSV
keeps full precision (``repr``), the Markdown and HTML a few significant digits.
:func:`json_float` is how every ``to_dict`` turns inf and NaN into null.
"""

from __future__ import annotations

import csv
import html
import io
import math
from collections.abc import Sequence
from dataclasses import dataclass

Cell = str | float | None


def json_float(x: float | None) -> float | None:
    """``x`` as a float, or None when it is None, inf or NaN (JSON has neither).

    Parameters
    ----------
    x : float or None
        The number.

    Examples
    --------
    >>> json_float(2), json_float(float("inf")), json_float(None)
    (2.0, None, None)
    """
    return None if x is None or not math.isfinite(x) else float(x)


def format_cell(value: Cell, digits: int) -> str:
    """A cell as text: strings as they are, ``None``/NaN empty, numbers to ``digits`` digits.

    Parameters
    ----------
    value : str, float or None
        The cell.
    digits : int
        Significant digits of a number; 0 for full precision (:func:`repr`).

    Examples
    --------
    >>> format_cell(3.14159, 3), format_cell(None, 3), format_cell(float("inf"), 3)
    ('3.14', '', 'inf')
    """
    if value is None:
        return ""
    if isinstance(value, str):
        return value
    x = float(value)
    if math.isnan(x):
        return ""
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return repr(x) if digits <= 0 else f"{x:.{digits}g}"


@dataclass(frozen=True)
class Table:
    """Rows of cells under two kinds of header: ``columns`` (CSV) and ``headers`` (people).

    Parameters
    ----------
    columns : tuple of str
        Machine names of the columns, with their unit (``peak_urad``), for CSV.
    headers : tuple of str
        The same for people (``peak [µrad]``), one per column.
    rows : tuple of tuple
        The cells (str, float or None), one per column.

    Examples
    --------
    >>> t = Table(("drive", "peak_urad"), ("drive", "peak [µrad]"), (("CoR", 111.52),))
    >>> print(t.to_markdown(digits=3), end="")
    | drive | peak [µrad] |
    |---|---:|
    | CoR | 112 |
    >>> print(t.to_csv(), end="")
    drive,peak_urad
    CoR,111.52
    """

    columns: tuple[str, ...]
    headers: tuple[str, ...]
    rows: tuple[tuple[Cell, ...], ...]

    def __post_init__(self) -> None:
        if len(self.columns) != len(self.headers):
            raise ValueError("a table needs one header per column")
        for row in self.rows:
            if len(row) != len(self.columns):
                raise ValueError(f"a row has {len(row)} cells for {len(self.columns)} columns")

    def to_csv(self) -> str:
        """CSV with the ``columns`` as header, numbers at full precision."""
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(self.columns)
        writer.writerows([format_cell(c, 0) for c in row] for row in self.rows)
        return buffer.getvalue()

    def _text_rows(self, digits: int) -> list[list[str]]:
        return [[format_cell(c, digits) for c in row] for row in self.rows]

    def to_markdown(self, digits: int = 4) -> str:
        """A Markdown table, the first column left-aligned and the others right-aligned.

        Parameters
        ----------
        digits : int, optional
            Significant digits of the numbers (default 4).
        """
        def escape(text: str) -> str:
            return text.replace("|", "\\|")

        lines = ["| " + " | ".join(escape(h) for h in self.headers) + " |",
                 "|---|" + "---:|" * (len(self.headers) - 1)]
        lines += ["| " + " | ".join(escape(c) for c in row) + " |"
                  for row in self._text_rows(digits)]
        return "\n".join(lines) + "\n"

    def to_html(self, digits: int = 4) -> str:
        """An HTML ``<table>`` in a horizontally scrolling ``<div>``.

        Parameters
        ----------
        digits : int, optional
            Significant digits of the numbers (default 4).
        """
        head = "".join(f"<th>{html.escape(h)}</th>" for h in self.headers)
        body = "".join(
            "<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>"
            for row in self._text_rows(digits)
        )
        return f'<div style="overflow-x: auto"><table><tr>{head}</tr>{body}</table></div>'


def table_of(columns: Sequence[tuple[str, str]], rows: Sequence[Sequence[Cell]]) -> Table:
    """A :class:`Table` from ``(column, header)`` pairs and rows.

    Parameters
    ----------
    columns : sequence of (str, str)
        ``(column, header)`` pairs: the CSV name and the people's header.
    rows : sequence of sequence
        The cells (str, float or None), one per column.

    Examples
    --------
    >>> table_of([("a_m", "a [m]")], [[1.0]]).headers
    ('a [m]',)
    """
    return Table(tuple(c for c, _ in columns), tuple(h for _, h in columns),
                 tuple(tuple(r) for r in rows))
