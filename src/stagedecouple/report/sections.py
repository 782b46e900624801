"""What a section of the report is: a data function and a template block.

A :class:`Section` names its template (``templates/sections/<key>.html.j2``), its
heading (the table of contents lists it) and its data function, a plain
module-level function ``build(params) -> SectionOutput``. The data function
computes everything the section shows and returns the files it wants written
(figures as PNG bytes with their CSV, tables as CSV and Markdown) and the
context its template reads. It writes nothing itself, so sections can run in
worker processes side by side (:func:`stagedecouple.report.reproduce.reproduce`)
and the results folder is still written by one process, atomically.

Adding a section is one template file plus one data function, and one entry in
:data:`stagedecouple.report.reproduce.SECTIONS`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import KW_ONLY, dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

from stagedecouple.model.parameters import StageParameters

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from stagedecouple.figures.base import FigureData


@dataclass(frozen=True)
class OutputFile:
    """One file of the results folder, as bytes.

    Parameters
    ----------
    name : str
        The file name (no folder).
    data : bytes
        Its contents.
    """

    name: str
    data: bytes


@dataclass(frozen=True)
class FigureFile:
    """A figure of a section: its PNG and CSV files and the caption under it.

    Parameters
    ----------
    name : str
        The file stem: ``name.png`` and ``name.csv``.
    png : bytes
        The rendered figure.
    csv : bytes
        The numbers drawn (:meth:`FigureData.to_csv` form).
    caption : str
        One line under the figure (plain text).
    """

    name: str
    png: bytes
    csv: bytes
    caption: str = ""

    @property
    def files(self) -> tuple[OutputFile, OutputFile]:
        """``name.png`` and ``name.csv``."""
        return OutputFile(f"{self.name}.png", self.png), OutputFile(f"{self.name}.csv", self.csv)


@dataclass(frozen=True)
class SectionOutput:
    """What a section's data function returns.

    Parameters
    ----------
    context : mapping
        What the section's template reads (any picklable values).
    figures : tuple of FigureFile
        Its figures, in the order shown; the template refers to them by name.
    files : tuple of OutputFile
        Its other files (tables' CSV and Markdown, stage files…).
    """

    _: KW_ONLY
    context: Mapping[str, Any] = field(default_factory=dict)
    figures: tuple[FigureFile, ...] = ()
    files: tuple[OutputFile, ...] = ()

    def all_files(self) -> tuple[OutputFile, ...]:
        """Every file of the section: each figure's PNG and CSV, then the others."""
        return tuple(f for fig in self.figures for f in fig.files) + self.files


Build = Callable[[StageParameters], SectionOutput]


@dataclass(frozen=True)
class Deferred:
    """A data function named by its module and name, imported when it is first called.

    :data:`~stagedecouple.report.reproduce.SECTIONS` names its data functions this way
    so that importing the report imports none of them (nor matplotlib and scipy behind
    them): the command starts its worker processes at once and each imports only what
    its own sections need. It pickles as two strings, so it runs in a spawned worker too.

    Parameters
    ----------
    module : str
        The module, ``"stagedecouple.report.paper"``.
    name : str
        The function in it, ``"stage_section"``.

    Examples
    --------
    >>> build = Deferred("stagedecouple.report.paper", "stage_section")
    >>> sorted(build(StageParameters()).context)
    ['parameters']
    """

    module: str
    name: str

    def resolve(self) -> Build:
        """The function itself (its module imported now)."""
        import importlib

        build: Build = getattr(importlib.import_module(self.module), self.name)
        return build

    def __call__(self, params: StageParameters) -> SectionOutput:
        return self.resolve()(params)


def merged(outputs: Sequence[SectionOutput]) -> SectionOutput:
    """One section's output from its parts': the contexts joined, figures and files in order.

    Parameters
    ----------
    outputs : sequence of SectionOutput
        The parts' outputs, in the order their figures are shown; their context keys
        must differ.

    Raises
    ------
    ValueError
        Two parts set one context key.

    Examples
    --------
    >>> merged([SectionOutput(context={"a": 1}), SectionOutput(context={"b": 2})]).context
    {'a': 1, 'b': 2}
    """
    context: dict[str, Any] = {}
    for out in outputs:
        common = set(context) & set(out.context)
        if common:
            raise ValueError(f"two parts of a section set {sorted(common)}")
        context.update(out.context)
    return SectionOutput(context=context, figures=tuple(f for o in outputs for f in o.figures),
                         files=tuple(f for o in outputs for f in o.files))


@dataclass(frozen=True)
class Parts:
    """A data function in parts that need nothing of each other, run side by side.

    Called, it runs the parts in turn and returns :func:`merged` of their outputs;
    :func:`~stagedecouple.report.reproduce.reproduce` with workers runs each part as
    a task of its own and merges them the same way, so a long section need not hold
    one worker while the other waits.

    Parameters
    ----------
    parts : tuple of callable
        ``build(params) -> SectionOutput`` each (module-level or :class:`Deferred`).

    Examples
    --------
    >>> both = Parts((Deferred("stagedecouple.report.paper", "assumptions_section"),
    ...               Deferred("stagedecouple.report.paper", "stage_section")))
    >>> "parameters" in both(StageParameters()).context
    True
    """

    parts: tuple[Build, ...]

    def __call__(self, params: StageParameters) -> SectionOutput:
        return merged([part(params) for part in self.parts])


@dataclass(frozen=True)
class Section:
    """One section of the report.

    Parameters
    ----------
    key : str
        Its template, ``templates/sections/<key>.html.j2``, and its HTML id.
    title : str
        Its heading, listed in the table of contents.
    build : callable
        ``build(params) -> SectionOutput``, a module-level function, a
        :class:`Deferred` one or :class:`Parts` of them (it may run in another process).
    progress : str
        What the progress line says when it is done.
    """

    key: str
    title: str
    build: Build
    progress: str


@dataclass(frozen=True)
class PrintedTable:
    """A table as the command line prints it: its Markdown and its JSON form.

    What a worker sends back instead of the object it came from (Table II of the
    report), so that the process writing the folder need not import the modules
    that computed it.

    Parameters
    ----------
    markdown : str
        ``to_markdown()`` of the table.
    data : mapping
        ``to_dict()`` of the table (JSON types only).

    Examples
    --------
    >>> t = PrintedTable("| a |\\n", {"a": 1.0})
    >>> t.to_markdown(), t.to_dict()
    ('| a |\\n', {'a': 1.0})
    """

    markdown: str
    data: Mapping[str, Any]

    def to_markdown(self) -> str:
        """The Markdown table."""
        return self.markdown

    def to_dict(self) -> dict[str, Any]:
        """The JSON form (a copy)."""
        return dict(self.data)


class _Tabular(Protocol):
    """Anything with a CSV and a Markdown form (:class:`~stagedecouple.io.tables.Table`, …)."""

    def to_csv(self) -> str: ...

    def to_markdown(self) -> str: ...


PNG_COMPRESS_LEVEL = 3
"""zlib level of the report's PNG files (:func:`~stagedecouple.report.png.png_bytes`):
level 6 makes the report's figures 7 % smaller in 2.7 times the time."""


def render_png(fig: Figure) -> bytes:
    """The figure as PNG bytes at :data:`~stagedecouple.figures.style.DPI`.

    The same pixels as ``fig.savefig(..., dpi=DPI)`` (for figures with no ticks on
    top, whose titles are placed without measuring the axes), drawn once instead of twice:
    ``savefig`` of a figure with a layout engine draws it once without rendering to
    lay it out and then again; here the layout is computed at the output resolution
    and the figure drawn once (the figure keeps that layout, its engine set to none).
    An opaque figure (every alpha 255, as the report's white ones are) is written as
    RGB rather than RGBA: the same colours, a quarter less to compress; every row is
    filtered the same way (:func:`~stagedecouple.report.png.png_bytes`, a third of
    Pillow's time). The PNG keeps matplotlib's ``Software`` text and the DPI.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.

    Examples
    --------
    >>> from matplotlib.figure import Figure
    >>> fig = Figure(figsize=(1, 1), layout="constrained")
    >>> _ = fig.subplots().plot([0, 1])
    >>> png = render_png(fig)
    >>> png[:4], fig.get_constrained_layout()
    (b'\\x89PNG', False)
    >>> import io, PIL.Image
    >>> PIL.Image.open(io.BytesIO(png)).mode
    'RGB'
    """
    import matplotlib
    import numpy as np
    import PIL.Image
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from stagedecouple.figures.style import DPI
    from stagedecouple.report.png import png_bytes

    fig.set_dpi(DPI)
    canvas = FigureCanvasAgg(fig)
    for ax in fig.axes:
        # titles at the top of the axes, as rcParams["axes.titley"] = 1.0 puts them: where the
        # automatic placement puts them too when no axis has ticks on top (the report's), and
        # it measures every axis in the row at each pass of the layout and the draw (13 %)
        setattr(ax, "_autotitlepos", False)  # noqa: B010
    engine = fig.get_layout_engine()
    if engine is not None:
        engine.execute(fig)
        fig.set_layout_engine("none")
    canvas.draw()  # type: ignore[no-untyped-call]
    buffer_rgba = canvas.buffer_rgba()  # type: ignore[no-untyped-call]
    rgba = np.asarray(buffer_rgba)
    size = (rgba.shape[1], rgba.shape[0])
    opaque = bool(rgba[..., 3].min() == 255)
    image = PIL.Image.frombuffer("RGBA", size, buffer_rgba, "raw", "RGBA", 0, 1)
    if opaque:
        image = image.convert("RGB")  # PIL's copy: a quarter of numpy's strided one
    software = f"Matplotlib version{matplotlib.__version__}, https://matplotlib.org/"
    return png_bytes(np.asarray(image), fig.dpi, software, PNG_COMPRESS_LEVEL)


def figure_file(name: str, pair: tuple[Figure, FigureData], caption: str = "") -> FigureFile:
    """A figure and its data as a :class:`FigureFile` (rendered now).

    Parameters
    ----------
    name : str
        The file stem.
    pair : (Figure, FigureData)
        What a figure function returns.
    caption : str, optional
        One line under the figure.

    Examples
    --------
    >>> from matplotlib.figure import Figure
    >>> from stagedecouple.figures.base import FigureData
    >>> fig = Figure(figsize=(1, 1))
    >>> f = figure_file("a", (fig, FigureData.from_columns({"x": [1.0]})), "A line.")
    >>> [o.name for o in f.files], f.csv
    (['a.png', 'a.csv'], b'x\\n1.0\\n')
    """
    fig, data = pair
    return FigureFile(name, render_png(fig), data.to_csv_text().encode("utf-8"), caption)


def table_files(name: str, table: _Tabular) -> tuple[OutputFile, OutputFile]:
    """``name.csv`` and ``name.md`` of a table.

    Parameters
    ----------
    name : str
        The file stem.
    table : Table or any object with ``to_csv`` and ``to_markdown``
        The table.

    Examples
    --------
    >>> from stagedecouple.io.tables import table_of
    >>> [f.name for f in table_files("t", table_of([("a", "a")], [[1.0]]))]
    ['t.csv', 't.md']
    """
    return (OutputFile(f"{name}.csv", table.to_csv().encode("utf-8")),
            OutputFile(f"{name}.md", table.to_markdown().encode("utf-8")))
