"""Tests of stagedecouple.figures.loop and of the loop-analysis part of ``reproduce``."""

from __future__ import annotations

import csv
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from matplotlib.axes import Axes
from matplotlib.lines import Line2D

from stagedecouple.drive.drives import FixedHeight, Hybrid
from stagedecouple.errors import InputError
from stagedecouple.figures.frequency import column_slug, save_figure
from stagedecouple.figures.loop import interaction_figure, sensitivity_figure
from stagedecouple.loop.analysis import LoopAnalysis, loop_analysis
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.plant import break_frequency_hz
from stagedecouple.report.reproduce import ReproduceResult, reproduce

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
    labels = legend_labels(s_x)
    assert len(labels) == len(analyses) == len(data_lines(s_x)) == len(data_lines(t_x))
    for label, a in zip(labels, analyses, strict=True):
        m = a.x.margins
        assert label.startswith(a.label)
        assert f"PM {m.phase_margin_deg:.1f}°" in label
        assert f"MM {m.modulus_margin:.2f}" in label
        assert f"{20 * math.log10(m.peak_sensitivity):.1f} dB" in label
    # the θ_y loop is the same for every drive: one line, one entry
    (theta_label,) = legend_labels(s_t)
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
    assert r"\delta_1" in ax_dom.get_ylabel() and "rad/m" in ax_dom.get_ylabel()
    assert ax_dom.get_xlabel() == "Frequency [Hz]"
    assert legend_labels(ax_rga) == [a.label for a in analyses]
    assert len(data_lines(ax_rga)) == len(data_lines(ax_dom)) == len(analyses)
    # the dominance threshold δ1 = 1 is drawn as a horizontal line
    flat = [ln for ln in ax_dom.get_lines() if np.allclose(np.asarray(ln.get_ydata()), 1.0)]
    assert len(flat) == 1


def test_interaction_csv_equals_analysis(analyses: list[LoopAnalysis]) -> None:
    _, data = interaction_figure(analyses)
    assert len(data.columns) == 1 + 2 * len(analyses)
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


def test_interaction_hybrid_below_fixed_heights(analyses: list[LoopAnalysis]) -> None:
    """The point of the paper, as the figure shows it: the hybrid couples least."""
    _, data = interaction_figure(analyses)
    cor, low, hybrid, _ = (data.column(f"delta1_{column_slug(a.label)}_rad_per_m").max()
                           for a in analyses)
    assert hybrid < min(cor, low) / 3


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


# --------------------------------------------------------------------------- reproduce


@pytest.fixture(scope="module")
def reproduced(
    tmp_path_factory: pytest.TempPathFactory,
) -> tuple[ReproduceResult, list[str]]:
    steps: list[str] = []
    out = tmp_path_factory.mktemp("reproduce") / "results"
    result = reproduce(StageParameters(), out, progress=lambda i, n, what: steps.append(what))
    return result, steps


def read_margins(folder: Path) -> list[dict[str, str]]:
    with (folder / "loop_margins.csv").open(newline="") as handle:
        return list(csv.DictReader(handle))


def test_reproduce_writes_loop_files(reproduced: tuple[ReproduceResult, list[str]]) -> None:
    result, steps = reproduced
    assert LOOP_FILES <= set(result.files)
    for name in LOOP_FILES:
        assert (result.folder / name).stat().st_size > 0
    assert (result.folder / "loop_sensitivity.png").read_bytes()[:8] == PNG_MAGIC
    assert any(s.startswith("loop analysis") for s in steps)
    assert any("sensitivity" in s for s in steps) and any("interaction" in s for s in steps)
    assert steps[-1] == "report.html"


def test_loop_margins_csv(
    reproduced: tuple[ReproduceResult, list[str]], params: StageParameters
) -> None:
    result, _ = reproduced
    rows = read_margins(result.folder)
    labels = [r["drive"] for r in rows]
    f_break = break_frequency_hz(params)
    assert labels == [
        "L_fx = 0.0 mm", "L_fx = -15.0 mm", "L_fx = -33.0 mm", "L_fx = -51.0 mm",
        f"hybrid (0.0 mm, -51.0 mm) at {f_break:.2f} Hz", "hybrid (0.0 mm, -51.0 mm, 16.00 Hz)",
    ]
    assert labels == [r.drive for r in result.table2.rows]  # the rows of Table II
    for row in rows:
        for loop in ("x", "theta_y"):
            pm = float(row[f"{loop}_phase_margin_deg"])
            mm = float(row[f"{loop}_modulus_margin"])
            assert 0 < pm < 180 and 0 < mm <= 1
            assert float(row[f"{loop}_peak_sensitivity"]) == pytest.approx(1 / mm, rel=1e-6)
            assert float(row[f"{loop}_gain_crossover_hz"]) > 0
            gm = row[f"{loop}_gain_margin"]
            assert gm == "inf" or float(gm) > 0
        assert float(row["max_column1_dominance_rad_per_m"]) > 0
        assert 1.0 <= float(row["column1_dominance_hz"]) <= 1000.0
        assert float(row["max_rga11_deviation"]) >= 0


def test_loop_margins_match_the_analysis(
    reproduced: tuple[ReproduceResult, list[str]], params: StageParameters
) -> None:
    result, _ = reproduced
    cor = read_margins(result.folder)[0]
    a = loop_analysis(params, FixedHeight(0.0), np.logspace(0, 3, 601))
    assert float(cor["x_phase_margin_deg"]) == pytest.approx(a.x.margins.phase_margin_deg,
                                                             rel=1e-6)
    assert float(cor["theta_y_modulus_margin"]) == pytest.approx(
        a.theta.margins.modulus_margin, rel=1e-6)
    assert float(cor["max_rga11_deviation"]) == pytest.approx(
        float(np.abs(a.rga_11 - 1).max()), rel=1e-2)


def test_loop_margins_md(reproduced: tuple[ReproduceResult, list[str]]) -> None:
    result, _ = reproduced
    lines = (result.folder / "loop_margins.md").read_text().splitlines()
    table = [ln for ln in lines if ln.startswith("|")]
    assert len(table) == 2 + 6
    # escaped pipes keep the number of cells per row equal
    cells = {len(ln.replace("\\|", "").split("|")) for ln in table}
    assert len(cells) == 1


def test_report_has_loop_section(reproduced: tuple[ReproduceResult, list[str]]) -> None:
    result, _ = reproduced
    text = (result.folder / "report.html").read_text()
    assert "<h2>Loop analysis</h2>" in text
    assert 'alt="loop_sensitivity"' in text and 'alt="loop_interaction"' in text
    section = text[text.index("<h2>Loop analysis</h2>"):text.index("<h2>Beyond the paper</h2>")]
    assert section.count("<tr>") == 1 + 6
    rows = read_margins(result.folder)
    best = min(rows, key=lambda r: float(r["max_column1_dominance_rad_per_m"]))
    assert f"most diagonally dominant drive is {best['drive']}" in section
