"""Numbers for people and files: a small table as CSV, Markdown and HTML, and JSON floats.

Used by the report for the tables it writes beside its figures; the CSV
keeps full precision (``repr``), the Markdown and HTML a few significant digits.
:meth:`Table.to_html` is the report's one table renderer: numbers through
:func:`format_number` (positional notation, ``×10ⁿ`` only outside 10⁻³…10⁶), and
with ``compact=True`` the columns that hold one value in every row stated once
above the table instead of repeated. :func:`json_float` is how every ``to_dict``
turns inf and NaN into null.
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


_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def format_number(value: Cell, digits: int = 4) -> str:
    """A cell for people: ``digits`` significant digits, positional between 10⁻³ and 10⁶.

    Integer parts are never rounded away (``12345`` stays ``12345``); outside
    10⁻³ ≤ |x| < 10⁶ the number is written ``1.2×10⁻⁷``. Strings are kept, None
    and NaN are empty, infinities are ``∞`` and ``−∞``.

    Parameters
    ----------
    value : str, float or None
        The cell.
    digits : int, optional
        Significant digits (at least 1; default 4).

    Examples
    --------
    >>> [format_number(v, 3) for v in (3050.4, 856.2, 0.0123456, 1.2e-7, 0.0)]
    ['3050', '856', '0.0123', '1.2×10⁻⁷', '0']
    >>> format_number(float("inf")), format_number(None), format_number("CoR")
    ('∞', '', 'CoR')
    """
    if value is None:
        return ""
    if isinstance(value, str):
        return value
    x = float(value)
    if math.isnan(x):
        return ""
    if math.isinf(x):
        return "∞" if x > 0 else "−∞"
    if x == 0.0:
        return "0"
    digits = max(1, int(digits))
    exponent = math.floor(math.log10(abs(x)))
    if -3 <= exponent < 6:
        decimals = max(0, digits - 1 - exponent)
        text = f"{x:.{decimals}f}"
        if "." in text:
            text = text.rstrip("0").rstrip(".")
        return "0" if float(text) == 0.0 else text
    mantissa, power = f"{x:.{digits - 1}e}".split("e")
    mantissa = mantissa.rstrip("0").rstrip(".") if "." in mantissa else mantissa
    return f"{mantissa}×10{str(int(power)).translate(_SUPERSCRIPT)}"


def _exponent(value: Cell) -> int | None:
    """The decimal exponent of a finite non-zero number in positional range, else None."""
    if value is None or isinstance(value, str):
        return None
    x = float(value)
    if not math.isfinite(x) or x == 0.0:
        return None
    e = math.floor(math.log10(abs(x)))
    return e if -3 <= e < 6 else None


def _column_decimals(values: Sequence[Cell], digits: int) -> int | None:
    """One number of decimals for a column: the fewest its cells need for ``digits``
    significant digits (so 111.5 and 90.02 read 111.5 and 90.0), None if no number; 0 for a
    column of whole numbers (177 and 195 read 177 and 195, as counts and the paper print them)."""
    exps = [e for e in (_exponent(v) for v in values) if e is not None]
    if exps and all(float(v).is_integer() for v in values
                    if v is not None and not isinstance(v, str) and _exponent(v) is not None):
        return 0
    return min(max(0, digits - 1 - e) for e in exps) if exps else None


def _aligned(value: Cell, digits: int, decimals: int | None) -> str:
    """A cell with the column's decimals, but never fewer than 2 significant digits."""
    e = _exponent(value)
    if e is None or decimals is None or isinstance(value, str) or value is None:
        return format_number(value, digits)
    if decimals == 0 and float(value).is_integer():  # a column of whole numbers: 8, not 8.0
        return f"{float(value):.0f}"
    return f"{float(value):.{max(decimals, 1 - e)}f}"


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

    def constant_columns(self, digits: int = 4) -> tuple[int, ...]:
        """Indices of the columns (not the first) whose cells read the same in every row.

        Only a table of at least two rows has constant columns.

        Parameters
        ----------
        digits : int, optional
            Significant digits the cells are compared at (default 4).

        Examples
        --------
        >>> t = table_of([("d", "d"), ("a", "a"), ("b", "b")], [["x", 1.0, 2.0], ["y", 1.0, 3.0]])
        >>> t.constant_columns()
        (1,)
        """
        if len(self.rows) < 2:
            return ()
        return tuple(j for j in range(1, len(self.columns))
                     if len({format_number(r[j], digits) for r in self.rows}) == 1)

    def to_html(self, *, digits: int = 4, compact: bool = False, caption: str = "",
                align: bool = True) -> str:
        """An HTML ``<table>`` (in a ``<div class="table">``), numbers by :func:`format_number`.

        Numbers are right-aligned (class ``num``), a column with one number of
        decimals (the fewest that give its cells ``digits`` significant digits, at
        least two significant digits a cell); the first column (a name) does not
        wrap. With ``compact``, the columns of :meth:`constant_columns` are stated
        once in a line above the table ("Same for every row: …") and left out.

        Parameters
        ----------
        digits : int, optional
            Significant digits of the numbers (default 4).
        compact : bool, optional
            State constant columns once above the table (default no).
        caption : str, optional
            A ``<caption>`` (plain text, escaped).
        align : bool, optional
            One number of decimals a column (default); False formats each cell on
            its own (a column of different quantities).

        Examples
        --------
        >>> t = table_of([("d", "drive"), ("a", "a [m]"), ("b", "b")],
        ...              [["x", 1.0, 2.0], ["y", 1.0, 3e-9]])
        >>> text = t.to_html(compact=True)
        >>> "Same for every row: a [m] = 1" in text, text.count("<th>"), "3×10⁻⁹" in text
        (True, 2, True)
        >>> t = table_of([("d", "d"), ("v", "v")], [["a", 111.52], ["b", 90.02], ["c", 0.00139]])
        >>> [c.split(">")[1].split("<")[0] for c in t.to_html().split("<td")[1:]][1::2]
        ['111.5', '90.0', '0.0014']
        """
        constant = set(self.constant_columns(digits)) if compact else set()
        keep = [j for j in range(len(self.columns)) if j not in constant]
        parts = ['<div class="table">']
        if constant:
            same = "; ".join(f"{html.escape(self.headers[j])} = "
                             f"{html.escape(format_number(self.rows[0][j], digits))}"
                             for j in sorted(constant))
            parts.append(f'<p class="constants">Same for every row: {same}.</p>')
        parts.append("<table>")
        if caption:
            parts.append(f"<caption>{html.escape(caption)}</caption>")
        parts.append("<thead><tr>" + "".join(f"<th>{html.escape(self.headers[j])}</th>"
                                             for j in keep) + "</tr></thead><tbody>")
        decimals = {j: _column_decimals([r[j] for r in self.rows], digits) if align else None
                    for j in keep}
        for row in self.rows:
            cells = []
            for j in keep:
                value = row[j]
                cls = "name" if j == 0 else ("num" if not isinstance(value, str) else "text")
                text = _aligned(value, digits, decimals[j])
                cells.append(f'<td class="{cls}">{html.escape(text)}</td>')
            parts.append("<tr>" + "".join(cells) + "</tr>")
        parts.append("</tbody></table></div>")
        return "".join(parts)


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
