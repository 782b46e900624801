"""One look for every figure (issue 24): a drive's style, units, legends, ticks and moves."""

from __future__ import annotations

import re

import numpy as np
import pytest
from matplotlib.figure import Figure
from matplotlib.legend import Legend
from matplotlib.lines import Line2D
from matplotlib.text import Text

from stagedecouple.drive.drives import DriveKind, FixedHeight, Hybrid, design_label
from stagedecouple.figures.adaptive import estimate_figure, peaks_figure
from stagedecouple.figures.base import log_scale, save_figure
from stagedecouple.figures.frequency import figure6, figure8_model
from stagedecouple.figures.step import figure10
from stagedecouple.figures.style import (
    LEGEND_FONTSIZE,
    STRATEGY_STYLES,
    axis_label,
    drive_style,
    drive_styles,
    unwrapped_phase_deg,
)
from stagedecouple.model.parameters import StageParameters
from stagedecouple.studies.adaptive_scenario import (
    AdaptiveRun,
    PayloadChange,
    ScenarioSettings,
    run_scenario,
)
from stagedecouple.studies.paper import table2

REPORT_WIDTH_PX = 74 * 16 - 2 * 16 - 2 * 7  # the report's 74rem page, padding and border
"""Widest a figure is shown in the report (px); narrower ones at 96 px an inch."""


@pytest.fixture(scope="module")
def params() -> StageParameters:
    return StageParameters()


@pytest.fixture(scope="module")
def run(params: StageParameters) -> AdaptiveRun:
    cfg = ScenarioSettings(moves=5, payloads=(PayloadChange(3, 1.0, 0.05),))
    return run_scenario(params, params.replace(L_g2=-0.058), settings=cfg, retune=False)


def lines_by_label(fig: Figure) -> dict[str, Line2D]:
    out: dict[str, Line2D] = {}
    for ax in fig.axes:
        for line in ax.get_lines():
            out.setdefault(str(line.get_label()), line)
    return out


def legends(fig: Figure) -> list[Legend]:
    return [*fig.legends, *(ax.get_legend() for ax in fig.axes if ax.get_legend() is not None)]


def test_a_drive_has_one_style_in_every_figure(params: StageParameters) -> None:
    """L_fx = 0 was orange in Fig. 6 and blue in Fig. 8; now one colour (and the CoR's)."""
    f = np.logspace(0, 3, 50)
    fig6, _ = figure6(params, frequency_hz=f)
    fig8, _ = figure8_model(params, frequency_hz=f)
    fig10, _ = figure10(table2(params).responses)
    zero = "$L_{fx}$ = 0.0 mm"
    seen = {(ln.get_color(), str(ln.get_linestyle()))
            for fig in (fig6, fig8, fig10) for ln in [lines_by_label(fig)[zero]]}
    assert seen == {("tab:blue", "-")}
    assert drive_style("CoR", DriveKind.FIXED)["color"] == "tab:blue"
    # the paper-rule hybrid: black dashed in Fig. 8 and in Fig. 10 (where a second one is)
    hybrid = "hybrid (0.0 mm, −51.0 mm, 13.44 Hz)"
    for fig in (fig8, fig10):
        line = lines_by_label(fig)[hybrid]
        assert (line.get_color(), line.get_linestyle()) == ("black", "--")
    styles = {(ln.get_color(), str(ln.get_linestyle())) for ln in lines_by_label(fig10).values()
              if not str(ln.get_label()).startswith("_")}
    assert len(styles) == 6  # six drives, six looks


def test_two_drives_of_one_figure_never_look_alike() -> None:
    labels = ["L_fx = 1.0 mm", "L_fx = 2.0 mm", "L_fx = 3.0 mm", "L_fx = 4.0 mm",
              "hybrid (a)", "hybrid (b)", "hybrid (c)"]
    kinds = [DriveKind.FIXED] * 4 + [DriveKind.HYBRID] * 3
    styles = drive_styles(kinds, len(labels), labels)
    assert len({(s["color"], str(s["linestyle"])) for s in styles}) == len(labels)
    assert drive_styles(kinds, 2, ["L_fx = 0.0 mm", "L_fx = 0.0 mm"])[1]["color"] == "tab:blue"


def test_every_legend_is_readable_at_report_scale(
    params: StageParameters, run: AdaptiveRun
) -> None:
    figures = [figure6(params, frequency_hz=np.logspace(0, 3, 30))[0],
               figure8_model(params, frequency_hz=np.logspace(0, 3, 30))[0],
               figure10(table2(params).responses)[0], peaks_figure(run)[0],
               estimate_figure(run)[0]]
    for fig in figures:
        width_px = fig.get_figwidth() * 96
        scale = min(1.0, REPORT_WIDTH_PX / width_px)
        for legend in legends(fig):
            for text in legend.get_texts():
                assert text.get_fontsize() * scale >= 8.0, (fig, text.get_text())
    assert LEGEND_FONTSIZE >= 8.0


def test_legends_of_the_busy_figures_are_off_the_axes(run: AdaptiveRun) -> None:
    for fig in (peaks_figure(run)[0], estimate_figure(run)[0]):
        assert all(ax.get_legend() is None for ax in fig.axes)
        (legend,) = fig.legends
        fig.draw_without_rendering()  # the constrained layout makes room for it
        box = legend.get_window_extent()
        for ax in fig.axes:
            assert not box.overlaps(ax.get_window_extent()), "the legend covers an axes"


def test_moves_are_counted_from_0_on_integer_ticks(run: AdaptiveRun) -> None:
    """``--payload-at 3:…`` comes before move 3: drawn between moves 2 and 3, not at 4."""
    fig, data = peaks_figure(run)
    assert data.column("move").tolist() == [0.0, 1.0, 2.0, 3.0, 4.0]
    ax = fig.axes[-1]
    marks = [float(ln.get_xdata()[0]) for ln in ax.get_lines() if ln.get_linestyle() == ":"
             and np.ptp(np.asarray(ln.get_xdata(), dtype=float)) == 0.0]
    assert marks == [2.5]
    fig.draw_without_rendering()
    ticks = [t for t in ax.get_xticks() if ax.get_xlim()[0] <= t <= ax.get_xlim()[1]]
    assert ticks and all(float(t).is_integer() for t in ticks)
    assert "Move" in ax.get_xlabel()


def test_each_strategy_has_its_own_look(run: AdaptiveRun) -> None:
    fig, _ = peaks_figure(run)
    drawn = {name: lines_by_label(fig)[name] for name in run.peak_theta_error_urad}
    looks = {(ln.get_color(), str(ln.get_linestyle())) for ln in drawn.values()}
    assert len(looks) == len(drawn)  # "re-tuned" and "adaptive" were both red
    assert drawn["adaptive"].get_color() == STRATEGY_STYLES["adaptive"]["color"]


def test_short_log_ranges_have_plain_decimal_ticks() -> None:
    """A 6–40 µrad axis reads 10, 20, 30, 40, not 6×10⁰ … 4×10¹."""
    fig = Figure()
    ax = fig.subplots()
    ax.plot([0, 1], [6.0, 40.0])
    log_scale(ax, "y")
    ax.set_ylim(6.0, 40.0)
    fig.draw_without_rendering()
    texts = [t.get_text() for t in (*ax.get_yticklabels(), *ax.get_yticklabels(minor=True))
             if t.get_text()]
    assert "10" in texts and "40" in texts
    assert not any("×" in t or "⁰" in t or "¹" in t for t in texts)
    ax.set_ylim(1e-6, 1e-2)  # a long range keeps powers of ten
    fig.draw_without_rendering()
    assert "10⁻⁴" in [t.get_text() for t in ax.get_yticklabels()]


def test_axis_labels_put_units_in_brackets(params: StageParameters, run: AdaptiveRun) -> None:
    """"[µrad]" everywhere, not ", µrad"; "Time [s]", not "time, s"; symbols in mathtext."""
    figures = [peaks_figure(run)[0], estimate_figure(run)[0], figure10(table2(params).responses)[0]]
    for fig in figures:
        texts: list[Text] = [t for ax in fig.axes for t in (ax.xaxis.label, ax.yaxis.label)]
        for text in (t.get_text() for t in texts):
            assert not re.search(r", (s|µrad|mm|N)$", text), text
            assert "θ_y" not in text and "L_g2" not in text and "e_θ" not in text, text
    assert axis_label("Time", "s") == "Time [s]"
    estimate = estimate_figure(run)[0]
    assert estimate.axes[0].get_xlabel() == "Time [s]"
    assert "$L_{g2}$" in estimate.legends[0].get_texts()[0].get_text()


def test_unwrapped_phase_takes_its_branch_at_the_low_end() -> None:
    g = np.exp(1j * np.radians(np.array([[170.0, 185.0, 200.0], [-190.0, -200.0, -210.0]])))
    np.testing.assert_allclose(unwrapped_phase_deg(g), [[170.0, 185.0, 200.0],
                                                         [170.0, 160.0, 150.0]])
    with_gap = np.array([np.nan, -1.0 + 0.1j, -1.0 - 0.1j])  # a missing line, then a wrap
    out = unwrapped_phase_deg(with_gap)
    assert np.isnan(out[0]) and -180.0 < out[1] <= 180.0 and abs(out[2] - out[1]) < 20.0


def test_the_one_label_of_the_paper_rule_hybrid(params: StageParameters, tmp_path: object) -> None:
    """Three names for one design before ('… at 13.44 Hz', '(…, 13.44 Hz)', '(CoR, CoG)')."""
    names = {design_label(Hybrid(), params), design_label(Hybrid(low=0.0, high=params.L_g2),
                                                          params),
             design_label(Hybrid(low=0.0, high=-0.051, cutoff_hz=13.44), params)}
    assert names == {"hybrid (0.0 mm, -51.0 mm, 13.44 Hz)"}
    assert [r.drive for r in table2(params).rows][4] == "hybrid (0.0 mm, -51.0 mm, 13.44 Hz)"
    assert design_label(FixedHeight("cor"), params) == "CoR"
    fig, data = figure10(table2(params).responses)
    assert "theta_y_hybrid_0.0_mm_-51.0_mm_13.44_Hz_rad" in data.columns
    save_figure(fig, data, str(tmp_path), "fig10")


def test_the_sweep_plot_names_its_metric_in_words() -> None:
    """Titled "peak_theta_error_urad over cutoff" before; now words, the unit on the axis."""
    from stagedecouple.figures.sweep import sweep_figure
    from stagedecouple.studies.sweep import SweepSpec, parse_axis, run_chunk

    spec = SweepSpec((parse_axis("cutoff=5:40:3"),))
    fig, _ = sweep_figure(run_chunk(spec, 0), spec.axes, "peak_theta_error_urad")
    ax = fig.axes[0]
    assert "peak_theta_error_urad" not in ax.get_title()
    assert ax.get_title().startswith("Peak |$\\theta_y$ error| over cutoff")
    assert ax.get_ylabel().endswith("[µrad]") and ax.get_xlabel() == "Cutoff [Hz]"


@pytest.mark.parametrize(("searched", "label"), [(False, "MC max"), (True, "worst case found")])
def test_the_comparison_bars_say_what_their_largest_value_is(searched: bool, label: str) -> None:
    """A Monte Carlo maximum is not called a worst case, and no internal goal is drawn."""
    from stagedecouple.figures.adaptive import comparison_figure
    from stagedecouple.studies.adaptive_uncertainty import StrategyRow

    rows = [StrategyRow("CoR", 111.5, 113.7, 134.9, 174.2, searched, 0, 32),
            StrategyRow("adaptive", 6.1, 6.9, 8.8, 11.3, searched, 10, 32)]
    fig, _ = comparison_figure(rows)
    texts = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert texts[-1] == label and not any("goal" in t for t in texts), texts
