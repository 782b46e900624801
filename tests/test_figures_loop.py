"""Tests of stagedecouple.figures.loop and of the loop-analysis part of ``reproduce``."""

from __future__ import annotations

import csv
import dataclasses
import io
import math
from pathlib import Path

import numpy as np
import pytest
from matplotlib.axes import Axes
from matplotlib.lines import Line2D

from stagedecouple.drive.drives import FixedHeight, Hybrid
from stagedecouple.errors import InputError
from stagedecouple.figures.base import column_slug, save_figure
from stagedecouple.figures.loop import interaction_figure, scaled_dominance, sensitivity_figure
from stagedecouple.figures.style import legend_label
from stagedecouple.loop.analysis import LoopAnalysis, loop_analysis
from stagedecouple.loop.gains import sampled_loop_systems
from stagedecouple.loop.settings import LoopSettings
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.plant import break_frequency_hz
from stagedecouple.report.loop import SAMPLE_RATE_HZ, loop_section
from stagedecouple.report.sections import SectionOutput

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
LOOP_FILES = {
    "loop_sensitivity.png", "loop_sensitivity.csv", "loop_interaction.png",
    "loop_interaction.csv", "loop_margins.csv", "loop_margins.md",
}


@pytest.fixture(scope="module")
def params() -> StageParameters:
    return StageParameters()


@pytest.fixture(scope="module")
def freqs() -> np.ndarray:
    return np.logspace(-1, 3, 81)


@pytest.fixture(scope="module")
def analyses(params: StageParameters, freqs: np.ndarray) -> list[LoopAnalysis]:
    drives = [FixedHeight("cor"), FixedHeight(-0.051), Hybrid(), Hybrid(cutoff_hz=16.0)]
    return [loop_analysis(params, d, freqs) for d in drives]


def legend_labels(ax: Axes) -> list[str]:
    legend = ax.get_legend()
    assert legend is not None
    return [t.get_text() for t in legend.get_texts()]


def data_lines(ax: Axes) -> list[Line2D]:
    """The curves of an axes (not reference lines or markers): more than two points."""
    return [ln for ln in ax.get_lines() if len(np.asarray(ln.get_xdata())) > 2]


# --------------------------------------------------------------------------- sensitivity


def test_sensitivity_layout(analyses: list[LoopAnalysis]) -> None:
    fig, _ = sensitivity_figure(analyses)
    assert len(fig.axes) == 4
    s_x, s_t, t_x, t_t = fig.axes
    assert "x" in s_x.get_title() and r"\theta_y" in s_t.get_title()
    for ax in fig.axes:
        assert ax.get_xscale() == "log"
    assert "|S|" in s_x.get_ylabel() and "dB" in s_x.get_ylabel()
    assert "|T|" in t_x.get_ylabel() and "dB" in t_x.get_ylabel()
    assert t_x.get_xlabel() == "Frequency [Hz]"
    # the x loop differs per drive: one line and one legend entry each
    labels = legend_labels(t_x)  # under the column, off the curves
    assert len(labels) == len(analyses) == len(data_lines(s_x)) == len(data_lines(t_x))
    for label, a in zip(labels, analyses, strict=True):
        m = a.x.margins
        assert label.startswith(legend_label(a.label))
        assert f"PM {m.phase_margin_deg:.1f}°" in label
        assert f"MM {m.modulus_margin:.2f}" in label
        assert f"{20 * math.log10(m.peak_sensitivity):.1f} dB" in label
    # the θ_y loop is the same for every drive: one line, one entry
    (theta_label,) = legend_labels(t_t)
    assert theta_label.startswith("all drives (identical)")
    assert f"PM {analyses[0].theta.margins.phase_margin_deg:.1f}°" in theta_label
    assert len(data_lines(s_t)) == len(data_lines(t_t)) == 1


def test_sensitivity_lines_styles_differ(analyses: list[LoopAnalysis]) -> None:
    fig, _ = sensitivity_figure(analyses)
    styles = {(ln.get_color(), str(ln.get_linestyle())) for ln in data_lines(fig.axes[0])}
    assert len(styles) == len(analyses)


def test_sensitivity_lines_are_db_of_s_and_t(analyses: list[LoopAnalysis]) -> None:
    fig, _ = sensitivity_figure(analyses)
    a = analyses[2]
    s_line = data_lines(fig.axes[0])[2]
    t_line = data_lines(fig.axes[2])[2]
    np.testing.assert_allclose(s_line.get_ydata(), 20 * np.log10(np.abs(a.x.sensitivity)))
    np.testing.assert_allclose(
        t_line.get_ydata(), 20 * np.log10(np.abs(a.x.complementary_sensitivity))
    )


def test_sensitivity_csv_equals_analysis(
    analyses: list[LoopAnalysis], freqs: np.ndarray
) -> None:
    _, data = sensitivity_figure(analyses)
    assert data.columns[0] == "frequency_hz"
    assert len(data.columns) == 1 + 4 * len(analyses)
    np.testing.assert_array_equal(data.column("frequency_hz"), freqs)
    k = 40  # 10 Hz
    for a in analyses:
        slug = column_slug(a.label)
        for name, loop in (("x", a.x), ("theta_y", a.theta)):
            lg = loop.loop_gain[k]
            assert data.column(f"S_{name}_{slug}_mag")[k] == pytest.approx(abs(1 / (1 + lg)))
            assert data.column(f"T_{name}_{slug}_mag")[k] == pytest.approx(abs(lg / (1 + lg)))
        s = data.column(f"S_x_{slug}_mag")
        t = data.column(f"T_x_{slug}_mag")
        # the grid peak of |S| is the analysis's and at most the exact peak 1/MM
        assert s.max() == pytest.approx(a.x.peak_sensitivity)
        assert s.max() <= a.x.margins.peak_sensitivity * (1 + 1e-9)
        # S + T = 1 bounds the magnitudes: | |S| − |T| | ≤ 1
        assert np.all(np.abs(s - t) <= 1 + 1e-12)


# --------------------------------------------------------------------------- interaction


def test_interaction_layout(analyses: list[LoopAnalysis]) -> None:
    fig, _ = interaction_figure(analyses)
    assert len(fig.axes) == 2
    ax_rga, ax_dom = fig.axes
    for ax in fig.axes:
        assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
    assert r"\lambda_{11}" in ax_rga.get_ylabel()
    # a unit-free measure: √(δ1 δ2), not δ1 in rad/m
    assert r"\sqrt{\delta_1\delta_2}" in ax_dom.get_ylabel() and "rad/m" not in ax_dom.get_ylabel()
    assert ax_dom.get_xlabel() == "Frequency [Hz]"
    assert legend_labels(ax_rga) == [legend_label(a.label) for a in analyses]
    assert len(data_lines(ax_rga)) == len(data_lines(ax_dom)) == len(analyses)
    # the threshold √(δ1 δ2) = 1 is drawn as a horizontal line
    flat = [ln for ln in ax_dom.get_lines() if np.allclose(np.asarray(ln.get_ydata()), 1.0)]
    assert len(flat) == 1


def test_interaction_csv_equals_analysis(analyses: list[LoopAnalysis]) -> None:
    _, data = interaction_figure(analyses)
    assert len(data.columns) == 1 + 3 * len(analyses)
    for a in analyses:
        slug = column_slug(a.label)
        g = a.plant
        np.testing.assert_allclose(data.column(f"rga11_minus_1_{slug}_abs"),
                                   np.abs(a.rga_11 - 1.0))
        lam11 = g[0, 0] * g[1, 1] / (g[0, 0] * g[1, 1] - g[0, 1] * g[1, 0])
        np.testing.assert_allclose(data.column(f"rga11_minus_1_{slug}_abs"),
                                   np.abs(lam11 - 1.0), rtol=1e-6, atol=1e-12)
        np.testing.assert_allclose(data.column(f"delta1_{slug}_rad_per_m"),
                                   np.abs(g[1, 0]) / np.abs(g[0, 0]), rtol=1e-12)
        scaled = np.sqrt(np.abs(g[1, 0] * g[0, 1]) / np.abs(g[0, 0] * g[1, 1]))
        np.testing.assert_allclose(data.column(f"scaled_dominance_{slug}"), scaled, rtol=1e-12)


def test_scaled_dominance_does_not_depend_on_units(analyses: list[LoopAnalysis]) -> None:
    """x in mm and θ_y in µrad make δ1 10³ larger; √(δ1 δ2) stays what it was."""
    a = analyses[0]
    scale = np.array([[1e3], [1e6]])[:, :, None]  # outputs in mm and µrad
    d = a.column_dominance
    g = a.plant * scale
    delta1 = np.abs(g[1, 0]) / np.abs(g[0, 0])
    delta2 = np.abs(g[0, 1]) / np.abs(g[1, 1])
    np.testing.assert_allclose(delta1, 1e3 * d[0], rtol=1e-12)
    np.testing.assert_allclose(np.sqrt(delta1 * delta2), scaled_dominance(a), rtol=1e-12)


def test_interaction_hybrid_below_fixed_heights(analyses: list[LoopAnalysis]) -> None:
    """The point of the paper, as the figure shows it: the hybrid couples least."""
    _, data = interaction_figure(analyses)
    cor, low, hybrid, _ = (data.column(f"scaled_dominance_{column_slug(a.label)}").max()
                           for a in analyses)
    assert hybrid < min(cor, low) / 2  # √(δ1 δ2): δ2 is the same for every drive


# --------------------------------------------------------------------------- errors, files


@pytest.mark.parametrize("make", [sensitivity_figure, interaction_figure])
def test_empty_and_mixed_grids_are_refused(
    make: object, params: StageParameters, analyses: list[LoopAnalysis]
) -> None:
    assert callable(make)
    with pytest.raises(InputError, match="at least one"):
        make([])
    other = loop_analysis(params, FixedHeight("cog"), np.logspace(0, 2, 5))
    with pytest.raises(InputError, match="same frequency grid"):
        make([analyses[0], other])


def test_duplicate_labels_get_unique_columns(analyses: list[LoopAnalysis]) -> None:
    twin = dataclasses.replace(analyses[1], label=analyses[0].label)
    _, data = sensitivity_figure([analyses[0], twin])
    assert len(set(data.columns)) == len(data.columns) == 9


def test_save_writes_png_and_csv(analyses: list[LoopAnalysis], tmp_path: Path) -> None:
    for name, make in (("s", sensitivity_figure), ("i", interaction_figure)):
        png, csv_path = save_figure(*make(analyses), tmp_path, name)
        assert png.read_bytes()[:8] == PNG_MAGIC
        header = csv_path.read_text().splitlines()[0]
        assert header.startswith("frequency_hz,")


# --------------------------------------------------------------------------- the report


@pytest.fixture(scope="module")
def section(params: StageParameters) -> SectionOutput:
    return loop_section(params)


def margins_rows(out: SectionOutput) -> list[dict[str, str]]:
    text = next(f.data for f in out.files if f.name == "loop_margins.csv").decode()
    return list(csv.DictReader(io.StringIO(text)))


def test_loop_section_files(section: SectionOutput) -> None:
    names = {f.name for f in section.all_files()}
    assert LOOP_FILES <= names
    assert all(f.png[:8] == PNG_MAGIC for f in section.figures)


def test_loop_margins_are_those_of_the_sampled_loop(
    section: SectionOutput, params: StageParameters
) -> None:
    rows = margins_rows(section)
    f_break = break_frequency_hz(params)
    assert [r["drive"] for r in rows] == [
        "L_fx = 0.0 mm", "L_fx = -15.0 mm", "L_fx = -33.0 mm", "L_fx = -51.0 mm",
        f"hybrid (0.0 mm, -51.0 mm, {f_break:.2f} Hz)", "hybrid (0.0 mm, -51.0 mm, 16.00 Hz)",
    ]
    cor = rows[0]
    a = loop_analysis(params, FixedHeight(0.0), np.logspace(0, 3, 601))
    for row in rows:
        for loop in ("x", "theta_y"):
            assert 0 < float(row[f"{loop}_phase_margin_deg"]) < 180
            assert 0 < float(row[f"{loop}_modulus_margin"]) <= 1
            # the hold's delay gives a phase crossover below Nyquist: a finite gain margin
            assert 20.0 < float(row[f"{loop}_gain_margin_db"]) < 80.0
            assert 100.0 < float(row[f"{loop}_phase_crossover_hz"]) < 5000.0
    # the sampled loop loses about ω_c T/2 of phase (the hold's half-sample delay)
    fc = float(cor["x_gain_crossover_hz"])
    lag = 360.0 * fc * 0.5 / SAMPLE_RATE_HZ
    assert float(cor["x_phase_margin_deg"]) == pytest.approx(
        a.x.margins.phase_margin_deg - lag, abs=0.1)


def test_sampled_loop_gain_against_python_control(params: StageParameters) -> None:
    """The oracle: python-control's ZOH of the plant, Tustin of c1 and the split, in series."""
    import control

    from stagedecouple.loop.closed import controller_system
    from stagedecouple.loop.design import design_axis_controllers
    from stagedecouple.model.plant import plant_state_space

    dt, drive = 1e-4, FixedHeight(-0.033)
    f = np.array([1.0, 20.0, 300.0, 2000.0])
    # the report's margins read these
    sx, st = sampled_loop_systems(params, drive, loop=LoopSettings(sample_rate_hz=1.0 / dt))
    lx, lt = sx.frequency_response(f)[0, 0], st.frequency_response(f)[0, 0]
    p = plant_state_space(params)
    plant = control.c2d(control.ss(p.A, p.B, p.C, p.D), dt, "zoh")
    sp = drive.split(params)
    split = control.c2d(control.ss(sp.A, sp.B, sp.C, sp.D), dt, "tustin")
    c1, c2 = (controller_system(c) for c in design_axis_controllers(params))
    k1 = control.c2d(control.ss(c1.A, c1.B, c1.C, c1.D), dt, "tustin")
    k2 = control.c2d(control.ss(c2.A, c2.B, c2.C, c2.D), dt, "tustin")
    z = np.exp(2j * np.pi * f * dt)
    ref_x = [complex((plant[0, 0:2] * split * k1)(zi)) for zi in z]
    ref_t = [complex((plant[1, 2] * k2)(zi)) for zi in z]
    np.testing.assert_allclose(lx, ref_x, rtol=1e-8)
    np.testing.assert_allclose(lt, ref_t, rtol=1e-8)


def test_loop_findings_are_computed(section: SectionOutput) -> None:
    rows = margins_rows(section)
    best = min(rows, key=lambda r: float(r["max_scaled_dominance"]))
    text = " ".join(section.context["findings"])
    assert f"least interacting drive is {best['drive']}" in text
    assert f"{min(float(r['x_phase_margin_deg']) for r in rows):.1f}°" in text
