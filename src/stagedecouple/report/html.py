"""report.html from Jinja2 templates: the page, one template block a section.

``templates/report.html.j2`` is the page (header with the package version and the
exact command, table of contents, the sections in order, the list of files);
``templates/sections/<key>.html.j2`` is a section's block, reading its
context as ``c``. Every table goes through the one table renderer,
:meth:`stagedecouple.io.tables.Table.to_html` (the ``table`` global), every
figure through the ``figure`` global (embedded PNG, caption, links to the PNG
and its CSV), numbers through the ``num`` filter
(:func:`~stagedecouple.io.tables.format_number`). Autoescaping is on: the
data functions return plain text.
"""

from __future__ import annotations

import base64
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cache
from typing import Any

import jinja2
from markupsafe import Markup, escape

from stagedecouple._compiled import in_use
from stagedecouple.figures.style import DPI
from stagedecouple.io.tables import Table, format_number
from stagedecouple.report.sections import FigureFile, Section, SectionOutput


@dataclass(frozen=True)
class Page:
    """What the page template reads besides the sections.

    Parameters
    ----------
    version : str
        The package version.
    command : str
        The command line that made the report.
    generated : str
        When (UTC, ISO 8601).
    stage : str
        Where the stage came from ("Table I" or the stage file).
    files : tuple of str
        Every file of the results folder, for the list of files.
    """

    version: str
    command: str
    generated: str
    stage: str
    files: tuple[str, ...]


@cache
def environment() -> jinja2.Environment:
    """The Jinja2 environment of the report's templates (package data, autoescaped).

    Examples
    --------
    >>> "report.html.j2" in environment().list_templates()
    True
    """
    env = jinja2.Environment(
        loader=jinja2.PackageLoader("stagedecouple.report", "templates"),
        autoescape=True,
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
    )
    env.filters["num"] = lambda value, digits=4: format_number(value, digits)
    env.globals["kernels"] = in_use  # the header's compiled units, as --version names them
    return env


def render_table(table: Table, *, name: str | None = None, digits: int = 4,
                 compact: bool = True, align: bool = True) -> Markup:
    """A table as HTML through :meth:`Table.to_html`, with links to its CSV and Markdown.

    Parameters
    ----------
    table : Table
        The table.
    name : str, optional
        Its file stem in the results folder (``name.csv``, ``name.md``), for the links.
    digits : int, optional
        Significant digits (default 4).
    compact : bool, optional
        State constant columns once above the table (default yes).
    align : bool, optional
        One number of decimals a column (default yes).

    Examples
    --------
    >>> from stagedecouple.io.tables import table_of
    >>> str(render_table(table_of([("a", "a")], [[1.0]]), name="t"))[:20]
    '<div class="table"><'
    """
    out = table.to_html(digits=digits, compact=compact, align=align)
    if name:
        out += (f'<p class="files">Data: <a href="{escape(name)}.csv">{escape(name)}.csv</a> · '
                f'<a href="{escape(name)}.md">{escape(name)}.md</a></p>')
    return Markup(out)  # to_html escapes every cell and header


def render_figure(figure: FigureFile) -> Markup:
    """A figure as an embedded PNG with its caption and links to ``name.png``/``name.csv``.

    The image is a link to ``name.png`` too: on a narrow window, where the figure is shrunk to
    the page, a click shows it at full size.

    Parameters
    ----------
    figure : FigureFile
        The figure.

    Examples
    --------
    >>> str(render_figure(FigureFile("f", b"png", b"csv", "A & B.")))[:44]
    '<figure id="figure-f"><a href="f.png" title='
    """
    data = base64.b64encode(figure.png).decode("ascii")
    size = ""
    if figure.png[12:16] == b"IHDR":  # shown at the figure's size in inches (96 CSS px each)
        width = int.from_bytes(figure.png[16:20], "big") * 96 // DPI
        size = f' width="{width}"'

    caption = f"{escape(figure.caption)} " if figure.caption else ""
    return Markup(
        f'<figure id="figure-{escape(figure.name)}"><a href="{escape(figure.name)}.png" '
        f'title="{escape(figure.name)}.png at full size">'
        f'<img src="data:image/png;base64,{data}"{size} alt="{escape(figure.name)}"></a>'
        f'<figcaption>{caption}<span class="files">'
        f'<a href="{escape(figure.name)}.png">{escape(figure.name)}.png</a> · '
        f'<a href="{escape(figure.name)}.csv">{escape(figure.name)}.csv</a></span>'
        f"</figcaption></figure>"
    )


def render_report(page: Page, sections: Sequence[tuple[Section, SectionOutput]]) -> str:
    """The whole report.html.

    Parameters
    ----------
    page : Page
        Version, command, time, stage and files.
    sections : sequence of (Section, SectionOutput)
        The sections in order, each with what its data function returned.

    Examples
    --------
    >>> from stagedecouple.model.parameters import StageParameters
    >>> from stagedecouple.report.reproduce import SECTIONS
    >>> page = Page("0.1.0", "stagedecouple reproduce --out r", "2026-01-01T00:00:00Z",
    ...             "Table I", ())
    >>> s = next(s for s in SECTIONS if s.key == "assumptions")
    >>> text = render_report(page, [(s, s.build(StageParameters()))])
    >>> text.startswith("<!DOCTYPE html>"), "stagedecouple reproduce --out r" in text
    (True, True)
    """
    figures: dict[str, FigureFile] = {f.name: f for _, out in sections for f in out.figures}

    def figure(name: str) -> Markup:
        return render_figure(figures[name])

    def table(t: Table, name: str | None = None, digits: int = 4,
              compact: bool = True, align: bool = True) -> Markup:
        return render_table(t, name=name, digits=digits, compact=compact, align=align)

    entries: list[Mapping[str, Any]] = [
        {"key": s.key, "title": s.title, "c": out.context} for s, out in sections
    ]
    template = environment().get_template("report.html.j2")
    return template.render(page=page, sections=entries, figure=figure, table=table)
