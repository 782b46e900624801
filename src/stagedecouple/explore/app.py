"""The explorer's Bokeh document: controls on the left, what they do on the right.

One :class:`Explorer` a browser session. Every control change calls
:func:`~stagedecouple.explore.compute.explore` on the server (the package's own
kernel) and replaces the data of the plots in one update; the browser only
draws. Shown: the four g_ij (magnitude and phase, the phase unwrapped along frequency
from a start in (−180°, 180°] as in every figure; the drive in its own style beside CoR
and CoG in theirs, thinner, the styles of :mod:`stagedecouple.figures.style`), the step
test of Fig. 9/10 (x_m and θ_y), the two motor forces and the pitch torque, and the step
metrics as ``stagedecouple step`` prints them (4 significant digits).

Test hooks: every control and readout has a Bokeh ``name`` (``drive``, ``lfx``,
``low``, ``high``, ``at_break``, ``cutoff``, ``order``, ``form``,
``payload_mass``, ``payload_height``, ``pole_hz``, ``stage``; ``peak_theta``,
``metrics``, ``status``), so BokehJS's documented
``Bokeh.documents[0].get_model_by_name(name)`` finds it in the page. The page measures
itself: from a control's change to the frame drawn after the server's answer, shown under
the status and kept in ``window.__sdRoundTrips`` (ms).
"""

from __future__ import annotations

import html
import logging
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from bokeh.document import Document
from bokeh.layouts import column, gridplot
from bokeh.models import ColumnDataSource, CustomJS, Range1d
from bokeh.models.annotations import Span
from bokeh.models.widgets import Checkbox, Div, RadioButtonGroup, Select, Slider, TextInput
from bokeh.plotting import figure
from jinja2 import Template
from numpy.typing import NDArray

from stagedecouple._typing import ComplexArray, FloatArray
from stagedecouple.drive.drives import design_label
from stagedecouple.errors import InputError
from stagedecouple.explore.compute import (
    DRIVE_KINDS,
    FREQUENCY_HZ,
    STEP_DURATION_S,
    STEP_M,
    Exploration,
    controls_of,
    drive_of,
    explore,
    shown,
)
from stagedecouple.explore.stagefiles import MAX_NAME, load_stage_in, stage_folder
from stagedecouple.figures.style import drive_style, phase_range, unwrapped_phase_deg, web_line
from stagedecouple.loop.design_file import Design, LoopSettings
from stagedecouple.loop.frequency import UNITS
from stagedecouple.model.parameters import StageParameters

__all__ = ["Explorer", "load_stage_file", "make_document"]

KIND_LABELS: dict[str, str] = {"cor": "CoR (fixed at the CoR)", "cog": "CoG (fixed at the CoG)",
               "fixed": "fixed height L_fx", "hybrid": "hybrid CoR/CoG (Fig. 7)",
               "exact": "exact decoupling"}
_KIND_OPTIONS: list[str | tuple[Any, str]] = [(k, KIND_LABELS[k]) for k in DRIVE_KINDS]
FORMS = ("d", "c")
TOOLS = "pan,wheel_zoom,box_zoom,reset,save"
REFERENCE_LABELS = {"cor": "CoR", "cog": "CoG"}
MAX_TEXT = 64
CONTROLS_WIDTH = 330
"""The width of the controls' column, px (its labels fit in it)."""
BODE_WIDTH = 400
"""The width of one Bode plot, px; two a row."""
TIME_WIDTH = 2 * BODE_WIDTH
"""The width of the time plots and readouts, px: the Bode grid's."""
EVERY_DRIVE_COLOUR = "#444444"
"""g12 and g22 (the τ_y column, which no split of f_x touches): one curve for every drive, in
none of the drives' colours."""
"""The longest text a height box takes, characters."""

_log = logging.getLogger("stagedecouple.explore")

REFERENCE_LINES = {ref: web_line(drive_style(label, None))
                   for ref, label in REFERENCE_LABELS.items()}
"""The CoR and CoG reference lines in their styles of every figure (blue, red)."""


PAGE = Template("""{% extends base %}
{% block contents %}
<div style="display: flex; gap: 18px; align-items: flex-start; padding: 8px">
  <div style="flex: 0 0 {{ controls_width }}px">{{ embed(roots.controls) }}</div>
  <div>
    {{ embed(roots.peak_theta) }}
    {{ embed(roots.metrics) }}
    {{ embed(roots.status) }}
    <div id="sd-round-trip" style="font: 12px sans-serif; color: #777; min-height: 15px;
                                 margin: 0 5px 4px"></div>
    {{ embed(roots.plots) }}
  </div>
</div>
{% endblock %}
""")
"""The page: the controls on the left; the readouts, then the plots, on the right (Bokeh's
own page template extended, each root embedded by name)."""


SENT_JS = """
if (window.__sdSent == null) window.__sdSent = performance.now();
"""
"""In the page: a control changed (the first change since the last answer starts the clock;
the server's own echoes of controls, which come with its answer, do not)."""

SHOWN_JS = """
const sent = window.__sdSent;
window.__sdSent = null;
if (sent == null) return;
requestAnimationFrame(() => {  // after this frame's plots are painted
  const ms = performance.now() - sent;
  (window.__sdRoundTrips = window.__sdRoundTrips || []).push(ms);
  const el = document.getElementById("sd-round-trip");
  if (el) el.textContent = "last change: " + ms.toFixed(0) + " ms from the control to the "
                           + "page drawn again (round trip)";
});
"""
"""In the page: the server's answer arrived (the status text always changes); the round trip
to the next painted frame is shown under the status and kept in ``window.__sdRoundTrips``."""


def load_stage_file(text: str, stage_dir: str | Path | None = None) -> Design:
    """The design file the stage-file box names (empty: Table I), inside the stage folder only.

    Parameters
    ----------
    text : str
        What the box holds: a name relative to ``stage_dir`` (or an absolute path inside
        it), or empty for Table I.
    stage_dir : str or pathlib.Path, optional
        The folder stage files are read from; the working folder by default. A name
        outside it, missing or a link out of it gives one message that says nothing of
        that file (:func:`~stagedecouple.explore.stagefiles.load_stage_in`).

    Examples
    --------
    >>> load_stage_file("").stage == StageParameters()
    True
    """
    folder = stage_folder(Path.cwd() if stage_dir is None else stage_dir, "stage folder")
    return load_stage_in(folder, text.strip())


DISPLAY_SAMPLES = 2001
"""At most this many samples of a step signal are sent to the page (every 2nd of the
4001 of a 0.4 s test at 10 kHz); the readouts come from every sample."""


def _shown_array(values: FloatArray) -> NDArray[np.float32]:
    """Plot data in single precision: half the bytes on the wire, far below a pixel."""
    return np.asarray(values, dtype=np.float32)


def _phase(g: ComplexArray) -> FloatArray:
    """Phase in degrees unwrapped along frequency, from a start in (−180°, 180°] (one curve)."""
    return unwrapped_phase_deg(g)


def _time_window(e: Exploration) -> float:
    """The span of the time plots, s: the action (3.5 settling times of x, at least 0.15 s;
    θ_y settles later than x), in steps of 50 ms; the whole test is a pan or zoom away."""
    settle = e.step.metrics.settling_time_s
    if settle is None:
        return STEP_DURATION_S
    return float(min(STEP_DURATION_S, max(0.15, np.ceil(3.5 * settle / 0.05) * 0.05)))


class Explorer:
    """The controls, plots and readouts of one session, and the update between them.

    A value that no control of that kind can hold (an option index out of range, a
    non-finite or out-of-range number, a drive not offered, too long a text) is refused
    where it enters: the control goes back to its last value and the status line says
    so. Any other failure of a change is shown there too; the session goes on.

    Parameters
    ----------
    stage_path : str
        The stage file to start from (its ``[drive]`` and ``[loop]`` too), a name in
        ``stage_dir``; empty: Table I.
    stage_dir : str or pathlib.Path, optional
        The only folder the stage-file box reads from; the working folder by default.

    Examples
    --------
    >>> e = Explorer()
    >>> e.widget("drive").value, e.widget("peak_theta").text
    ('hybrid', 'peak |θ_y error| <b>15.07</b> µrad')
    >>> e.widget("form").active = 7  # no such choice: refused, the session goes on
    >>> e.widget("form").active, "form" in e.widget("status").text
    (0, True)
    """

    def __init__(self, *, stage_path: str = "", stage_dir: str | Path | None = None) -> None:
        self._quiet = False
        self.updates = 0
        folder = Path.cwd() if stage_dir is None else Path(stage_dir)
        self.stage_dir = folder.absolute()  # gone since the server started: nothing is read
        try:  # checked when the server started, but a file can change (or go) since
            self.stage_dir = stage_folder(folder, "stage folder")
            self.design = load_stage_in(self.stage_dir, stage_path.strip())
            error = None
        except (InputError, OSError) as err:
            self.design, error = Design(StageParameters()), f"{err} (showing Table I)"
        self.last_compute_ms = float("nan")
        self._widgets: dict[str, Any] = {}
        self._build_controls(stage_path)
        self._build_plots()
        try:
            self._apply_design(self.design)
            self.refresh()
        except Exception as err:  # the page still opens and says what failed
            self._failed(err)
        if error is not None:
            self._status(error=error)
        # separate roots: a readout's new text re-lays out its own small root, not the plots
        self.roots = (
            column(*self._controls, width=CONTROLS_WIDTH, name="controls"),
            self.widget("peak_theta"), self.widget("metrics"), self.widget("status"),
            column(self._bode, self._time, name="plots"),
        )

    # ------------------------------------------------------------------ widgets

    def widget(self, name: str) -> Any:
        """The control or readout of that ``name`` (the test hooks' names).

        Parameters
        ----------
        name : str
            The Bokeh model's ``name``, e.g. ``"cutoff"`` or ``"peak_theta"``.
        """
        return self._widgets[name]

    def _add(self, model: Any) -> Any:
        self._widgets[model.name] = model
        return model

    def _build_controls(self, stage_path: str) -> None:
        add = self._add
        self._controls = [
            Div(text="<h2 style='margin:0'>stagedecouple explore</h2>"),
            add(TextInput(name="stage", title="Stage file (TOML; empty: Table I)",
                          value=stage_path, width=CONTROLS_WIDTH - 10)),
            Div(text=f"read from {html.escape(str(self.stage_dir))} only (--stage-dir)",
                width=CONTROLS_WIDTH - 10,
                styles={"font-size": "12px", "color": "#666", "overflow-wrap": "anywhere",
                        "margin-top": "-4px"}),
            add(Select(name="drive", title="Drive", value="hybrid",
                       options=_KIND_OPTIONS)),
            add(TextInput(name="lfx", title="Fixed height L_fx (mm above the CoR, cor, cog)",
                          value="0")),
            add(TextInput(name="low", title="Hybrid height below the cutoff (mm, cor, cog)",
                          value="cor")),
            add(TextInput(name="high", title="Hybrid height above the cutoff (mm, cor, cog)",
                          value="cog")),
            add(Checkbox(name="at_break", label="cutoff at the break frequency of g21",
                         active=True)),
            add(Slider(name="cutoff", title="Hybrid cutoff (Hz)", start=0.5, end=100.0,
                       step=0.01, value=13.44, format="0[.]00")),
            Div(text="Complementary filter order"),
            add(RadioButtonGroup(name="order", labels=["1", "2", "3", "4"], active=0)),
            Div(text="Hybrid block diagram"),
            add(RadioButtonGroup(name="form", labels=["Fig. 7(d)", "Fig. 7(c)"], active=0)),
            add(Slider(name="payload_mass", title="Payload mass (kg)", start=0.0, end=10.0,
                       step=0.01, value=0.0)),
            add(Slider(name="payload_height", title="Payload CoG height (mm above the CoR)",
                       start=-150.0, end=150.0, step=0.5, value=0.0)),
            add(Slider(name="pole_hz", title="Closed-loop poles of c1, c2 (Hz)", start=1.0,
                       end=100.0, step=0.1, value=20.0)),
        ]
        for name in ("drive", "lfx", "low", "high", "payload_mass", "payload_height", "pole_hz"):
            self.widget(name).on_change("value", self._guarded(name, "value", self._changed))
        for name in ("order", "form", "at_break"):
            self.widget(name).on_change("active", self._guarded(name, "active", self._changed))
        self.widget("cutoff").on_change("value",
                                        self._guarded("cutoff", "value", self._cutoff_moved))
        self.widget("stage").on_change("value",
                                       self._guarded("stage", "value", self._stage_changed))
        sent = CustomJS(code=SENT_JS)  # one a document: a model belongs to one
        for name in ("drive", "lfx", "low", "high", "cutoff", "payload_mass", "payload_height",
                     "pole_hz", "stage"):
            self.widget(name).js_on_change("value", sent)
        for name in ("order", "form", "at_break"):
            self.widget(name).js_on_change("active", sent)

    def _build_plots(self) -> None:
        add = self._add
        self._freq = ColumnDataSource(data={"f": _shown_array(FREQUENCY_HZ)})
        self._refs = ColumnDataSource(data={"f": _shown_array(FREQUENCY_HZ)})  # the stage's
        self._refs_of: StageParameters | None = None
        self._step = ColumnDataSource(data={"t": np.zeros(1)})
        self._peak = ColumnDataSource(data={"t": [], "theta_urad": []})
        self._cutoff_line = Span(location=13.44, dimension="height", line_dash="dotted",
                                 line_color="#d62728", line_width=1)
        f_range = Range1d(start=float(FREQUENCY_HZ[0]), end=float(FREQUENCY_HZ[-1]))
        cells: list[list[Any]] = [[], [], [], []]
        self._phase_plots: dict[str, Any] = {}
        self._drive_lines: list[Any] = []
        for i, name in enumerate(("g11", "g12", "g21", "g22")):
            every = "" if name in ("g11", "g21") else ", every drive"  # the τ_y column
            mag = figure(title=f"|{name}| [{UNITS[name]}]{every}", x_axis_type="log",
                         y_axis_type="log", x_range=f_range, width=BODE_WIDTH, height=200,
                         tools=TOOLS)
            phase = figure(title=f"∠{name} [°]{every}", x_axis_type="log", x_range=f_range,
                           y_range=Range1d(start=-195, end=195), width=BODE_WIDTH, height=180,
                           tools=TOOLS)
            phase.yaxis.ticker = [-180, -90, 0, 90, 180]
            phase.xaxis.axis_label = "Frequency [Hz]"
            self._phase_plots[name] = phase
            drawn: dict[str, Any] = {"legend_label": "this drive"} if name == "g11" else {}
            if name in ("g11", "g21"):  # the drive chooses the f_x column only
                for ref in ("cor", "cog"):
                    ref_legend: dict[str, Any] = (
                        {"legend_label": REFERENCE_LABELS[ref]} if name == "g11" else {})
                    mag.line("f", f"{name}_mag_{ref}", source=self._refs, line_width=1,
                             line_alpha=0.7, **REFERENCE_LINES[ref], **ref_legend)
                    phase.line("f", f"{name}_phase_{ref}", source=self._refs, line_width=1,
                               line_alpha=0.7, **REFERENCE_LINES[ref])
                mag.add_layout(self._cutoff_line)
            # g12, g22 (the τ_y column) depend on the stage only: their plots repaint with it
            source = self._freq if name in ("g11", "g21") else self._refs
            colour = "#1f77b4" if name in ("g11", "g21") else EVERY_DRIVE_COLOUR
            lines = (mag.line("f", f"{name}_mag", source=source, line_color=colour,
                              line_width=2, **drawn),
                     phase.line("f", f"{name}_phase", source=source, line_color=colour,
                                line_width=2))
            if name in ("g11", "g21"):
                self._drive_lines.extend(lines)
            if name == "g11":
                mag.legend.location = "bottom_left"
                mag.legend.label_text_font_size = "8pt"
            cells[2 * (i // 2)].append(mag)
            cells[2 * (i // 2) + 1].append(phase)
        self._bode = gridplot(cells, toolbar_location="right")

        self._t_range = Range1d(start=0.0, end=STEP_DURATION_S)
        x = figure(title="x_m [µm] (step of 100 µm in x*, dotted)", width=TIME_WIDTH,
                   height=190,
                   x_range=self._t_range, tools=TOOLS)
        x.add_layout(Span(location=STEP_M * 1e6, dimension="width", line_color="#9a9a9a",
                          line_dash="dotted"))
        x.line("t", "x_um", source=self._step, color="#1f77b4", line_width=2)
        theta = figure(title="θ_y [µrad] (Fig. 10); circle: the peak |θ_y error|",
                       width=TIME_WIDTH, height=190,
                       x_range=self._t_range, tools=TOOLS)
        theta.line("t", "theta_urad", source=self._step, color="#d62728", line_width=2)
        theta.scatter("t", "theta_urad", source=self._peak, color="#d62728", size=8,
                      fill_color="white", line_width=2)  # where |θ_y error| peaks
        forces = figure(title="Motor forces f_x1, f_x2 [N] and pitch torque τ_y [N·m]",
                        width=TIME_WIDTH, height=220, x_range=self._t_range, tools=TOOLS)
        for key, colour, label in (("f_x1", "#1f77b4", "f_x1 [N]"),
                                   ("f_x2", "#ff7f0e", "f_x2 [N]"),
                                   ("tau_y", "#2ca02c", "τ_y [N·m]")):
            forces.line("t", key, source=self._step, color=colour, line_width=1.5,
                        legend_label=label)
        forces.legend.location = "top_right"
        forces.xaxis.axis_label = "Time [s]"
        self._time = column(x, theta, forces)

        add(Div(name="peak_theta", text="", width=TIME_WIDTH, styles={"font-size": "18px"}))
        add(Div(name="metrics", text="", width=TIME_WIDTH))
        add(Div(name="status", text="", width=TIME_WIDTH)).js_on_change("text",
                                                                 CustomJS(code=SHOWN_JS))

    # ------------------------------------------------------------------ state

    def _apply_design(self, design: Design) -> None:
        """Set the controls to a stage file's ``[drive]`` and ``[loop]`` (no update)."""
        self._quiet = True
        try:
            if design.drive is not None:
                c = controls_of(design.drive)
                self.widget("drive").value = c["kind"]
                for key in ("lfx", "low", "high"):
                    if key in c:
                        self.widget(key).value = c[key]
                if c["kind"] == "hybrid":
                    self.widget("at_break").active = c["cutoff_hz"] is None
                    if c["cutoff_hz"] is not None:
                        self._set_cutoff(float(c["cutoff_hz"]))
                    self.widget("order").active = int(c["filter_order"]) - 1
                    self.widget("form").active = FORMS.index(c["form"])
            if design.loop is not None:
                self.widget("pole_hz").value = design.loop.pole_hz
        finally:
            self._quiet = False

    def _set_cutoff(self, value: float) -> None:
        slider = self.widget("cutoff")
        slider.start = min(slider.start, value)
        slider.end = max(slider.end, value)
        slider.value = value

    def _refusal(self, name: str, value: Any) -> str | None:
        """Why ``value`` cannot be a value of control ``name`` (None: it can)."""
        w = self.widget(name)
        if name == "drive":
            ok = value in DRIVE_KINDS
        elif name in ("lfx", "low", "high"):
            ok = isinstance(value, str) and "\x00" not in value and len(value) <= MAX_TEXT
        elif name == "stage":
            ok = isinstance(value, str) and len(value) <= MAX_NAME
        elif name in ("order", "form"):
            ok = (isinstance(value, int) and not isinstance(value, bool)
                  and 0 <= value < len(w.labels))
        elif name == "at_break":
            ok = isinstance(value, bool)
        else:  # the sliders; the cutoff's range grows with a stage file's cutoff
            ok = (isinstance(value, int | float) and not isinstance(value, bool)
                  and math.isfinite(value) and (0.0 < value <= 1e6 if name == "cutoff"
                                                else w.start <= value <= w.end))
        if ok:
            return None
        return f"{name}: refused {value!r:.60} (not a value this control takes)"

    def _guarded(self, name: str, attr: str,
                 handler: Callable[[str, Any, Any], None]) -> Callable[[str, Any, Any], None]:
        """``handler`` behind the check of the value where it enters, and any failure shown."""

        def callback(attr_: str, old: Any, new: Any) -> None:
            try:
                why = None if self._quiet else self._refusal(name, new)
                if why is None:
                    handler(attr_, old, new)
                    return
                self._quiet = True
                try:
                    setattr(self.widget(name), attr, old)  # back to the last value
                finally:
                    self._quiet = False
                self._status(error=f"{why}; kept {_old(self.widget(name))}")
            except Exception as err:  # a bug must not end the session: say it, go on
                self._failed(err, name)

        return callback

    def _failed(self, err: Exception, name: str | None = None) -> None:
        """An unexpected failure on the status line (and one line on the server's stderr)."""
        self._quiet = False
        what = "the page" if name is None else f"the change of {name}"
        text = f"{what} failed ({type(err).__name__}: {err}); the next change is computed afresh"
        _log.warning("%s", text)
        self._status(error=text)

    def _changed(self, attr: str, old: Any, new: Any) -> None:
        if not self._quiet:
            self.refresh()

    def _cutoff_moved(self, attr: str, old: Any, new: Any) -> None:
        if self._quiet:
            return
        self._quiet = True  # moving the cutoff by hand leaves the break frequency
        self.widget("at_break").active = False
        self._quiet = False
        self.refresh()

    def _stage_changed(self, attr: str, old: Any, new: str) -> None:
        try:
            self.design = load_stage_in(self.stage_dir, new.strip())
        except (InputError, OSError) as err:
            self._status(error=str(err))
            return
        self._apply_design(self.design)
        self.refresh()

    def loop_settings(self) -> LoopSettings:
        """The loop: the pole control, the stage file's sample rate and nominal model."""
        base = self.design.loop or LoopSettings()
        return LoopSettings(pole_hz=float(self.widget("pole_hz").value),
                            sample_rate_hz=base.sample_rate_hz,
                            nominal_model=base.nominal_model)

    def compute(self) -> Exploration:
        """The exploration of the controls as they are (raises InputError on bad input)."""
        w = self.widget
        kind = str(w("drive").value)
        drive = drive_of(
            kind, lfx=str(w("lfx").value), low=str(w("low").value), high=str(w("high").value),
            cutoff_hz=None if w("at_break").active else float(w("cutoff").value),
            filter_order=int(w("order").active) + 1, form=FORMS[int(w("form").active)])
        return explore(self.design.stage, drive,
                       payload_mass_kg=float(w("payload_mass").value),
                       payload_height_m=float(w("payload_height").value) / 1e3,
                       loop=self.loop_settings())

    def refresh(self) -> None:
        """Recompute with the controls as they are and show the result (or the error)."""
        kind = str(self.widget("drive").value)
        self.widget("lfx").disabled = kind != "fixed"
        for name in ("low", "high", "at_break", "order", "form"):
            self.widget(name).disabled = kind != "hybrid"
        self.widget("cutoff").disabled = kind != "hybrid" or bool(self.widget("at_break").active)
        start = time.perf_counter()
        try:
            e = self.compute()
        except (InputError, np.linalg.LinAlgError) as err:
            self._status(error=str(err))
            return
        self.last_compute_ms = (time.perf_counter() - start) * 1e3
        self._show(e)

    def _show(self, e: Exploration) -> None:
        fr = e.frequency
        f = _shown_array(fr.frequency_hz)
        freq: dict[str, Any] = {"f": f}
        for name in ("g11", "g21"):
            g = fr.entry(name)
            freq[f"{name}_mag"] = _shown_array(np.abs(g[0]))
            freq[f"{name}_phase"] = _shown_array(_phase(g[0]))
        self._freq.data = freq
        label = design_label(e.drive, e.stage)
        line = web_line(drive_style(label, e.drive.kind))
        for renderer in self._drive_lines:  # the drive in its style of every figure
            renderer.glyph.line_color = line["line_color"]
            renderer.glyph.line_dash = line["line_dash"]
        if e.stage != self._refs_of:  # CoR, CoG, g12 and g22 change with the stage only
            refs: dict[str, Any] = {"f": f}
            for name, designs in (("g11", ((1, "_cor"), (2, "_cog"))),
                                  ("g21", ((1, "_cor"), (2, "_cog"))),
                                  ("g12", ((0, ""),)), ("g22", ((0, ""),))):
                g = fr.entry(name)
                for j, suffix in designs:
                    refs[f"{name}_mag{suffix}"] = _shown_array(np.abs(g[j]))
                    refs[f"{name}_phase{suffix}"] = _shown_array(_phase(g[j]))
            self._refs.data = refs
            self._refs_of = e.stage
        for name, plot in self._phase_plots.items():  # each axis holds its whole curves
            drawn = [np.asarray(v) for k, v in {**self._refs.data, **freq}.items()
                     if k.startswith(f"{name}_phase")]
            lo, hi, step = phase_range(drawn)
            plot.y_range.start, plot.y_range.end = lo, hi
            plot.yaxis.ticker = [float(t) for t in np.arange(
                step * math.ceil(lo / step), hi + 1e-9, step)]
        s = e.step.signals
        every = max(1, -(-e.step.time_s.size // DISPLAY_SAMPLES))
        self._step.data = {
            "t": _shown_array(e.step.time_s[::every]),
            "x_um": _shown_array(s["x_m"][::every] * 1e6),
            "theta_urad": _shown_array(s["theta_y"][::every] * 1e6),
            **{k: _shown_array(s[k][::every]) for k in ("f_x1", "f_x2", "tau_y")},
        }
        ok = bool(np.all(np.isfinite(s["e_theta"])))
        k = int(np.argmax(np.abs(s["e_theta"]))) if ok else 0
        self._peak.data = {"t": e.step.time_s[k:k + 1] if ok else [],
                           "theta_urad": s["theta_y"][k:k + 1] * 1e6 if ok else []}
        cutoff = e.cutoff_hz
        self._cutoff_line.visible = cutoff is not None
        if cutoff is not None:
            self._cutoff_line.location = cutoff
            if self.widget("at_break").active:
                self._quiet = True
                self._set_cutoff(round(cutoff, 2))
                self._quiet = False
        self._t_range.end = _time_window(e)
        m = e.step.metrics
        self.widget("peak_theta").text = (
            "peak |θ_y error| <b>unstable</b> (the closed loop is unstable)"
            if m.peak_theta_error_urad is None
            else f"peak |θ_y error| <b>{shown(m.peak_theta_error_urad)}</b> µrad")
        forces = m.peak_force_n or {}
        rows = [
            ("drive", html.escape(label)),
            ("loop", html.escape(e.stability.describe())),
            ("loop sampled at", "continuous" if e.loop.sample_rate_hz is None
             else f"{e.loop.sample_rate_hz / 1e3:g} kHz"),
            ("break frequency of g21", f"{shown(e.break_frequency_hz)} Hz"),
            ("stage M_x2, L_g2, J_y", f"{shown(e.stage.M_x2)} kg, "
             f"{shown(e.stage.L_g2 * 1e3)} mm, {shown(e.stage.J_y)} kg·m²"),
            ("x overshoot", f"{shown(m.x_overshoot_percent)} %"),
            ("settling time (±2 %)", f"{shown(m.settling_time_s)} s"),
            ("peak f_x1, f_x2", f"{shown(forces.get('f_x1'))} N, {shown(forces.get('f_x2'))} N"),
            ("peak τ_y", f"{shown(m.peak_torque_nm)} N·m"),
        ]
        self.widget("metrics").text = (
            "<table style='border-collapse:collapse;font-size:13px'>"
            + "".join(f"<tr><td style='padding:0 12px 0 0;color:#555'>{k}</td><td>{v}</td></tr>"
                      for k, v in rows)
            + "</table>")
        self._status(notes=e.notes)

    def _status(self, error: str | None = None, notes: tuple[str, ...] = ()) -> None:
        parts = [f"<span style='color:#b00020'>{html.escape(error)}</span>"] if error else []
        parts += [f"<span style='color:#8a6d00'>note: {html.escape(n)}</span>" for n in notes]
        self.updates += 1  # the text always changes, so the page sees every answer
        parts.append(f"<span style='color:#777'>update {self.updates}: computed in "
                     f"{self.last_compute_ms:.1f} ms (stagedecouple kernel)</span>")
        self.widget("status").text = "<br>".join(parts)


def _old(w: Any) -> str:
    """What a control holds now, as the refusal names it."""
    if isinstance(w, RadioButtonGroup) and w.active is not None:
        return repr(w.labels[w.active])
    return repr(w.active if isinstance(w, Checkbox) else w.value)[:60]


def make_document(doc: Document, *, stage_path: str = "",
                  stage_dir: str | Path | None = None) -> None:
    """Fill a Bokeh document with an explorer (the server calls it once a browser session).

    Parameters
    ----------
    doc : bokeh.document.Document
        The session's document.
    stage_path : str
        The stage file to start from, a name in ``stage_dir``; empty: Table I.
    stage_dir : str or pathlib.Path, optional
        The only folder the stage-file box reads from; the working folder by default.

    Examples
    --------
    >>> doc = Document()
    >>> make_document(doc)
    >>> doc.get_model_by_name("drive").value
    'hybrid'
    """
    explorer = Explorer(stage_path=stage_path, stage_dir=stage_dir)
    doc.title = "stagedecouple explore"
    for root in explorer.roots:
        doc.add_root(root)
    doc.template = PAGE
    doc.template_variables["controls_width"] = CONTROLS_WIDTH
