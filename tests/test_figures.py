"""Tests of figures.frequency: layout, the CSV behind each figure, and the physics it shows."""

from __future__ import annotations

import csv
import threading
from pathlib import Path

import numpy as np
import pytest
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from stagedecouple.drive.drives import DriveKind, FixedHeight, Hybrid
from stagedecouple.errors import InputError
from stagedecouple.figures.base import FigureData, PlainLogFormatter, column_slug, save_figure
from stagedecouple.figures.frequency import (
    FIGURE6_HEIGHTS,
    bode_figure,
    figure6,
    figure8_measured,
    figure8_model,
    magnitude_column,
    phase_column,
)
from stagedecouple.figures.style import legend_label
from stagedecouple.loop.frequency import FrequencyResponse, drive_frequency_response
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.plant import break_frequency_hz

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
FIG6_LABELS = [
    "L_fx = 21.0 mm",
    "L_fx = 0.0 mm",
    "L_fx = -33.0 mm",
    "L_fx = -51.0 mm",
    "L_fx = -78.0 mm",
]
"""The drive labels (Drive.label); legends show them in mathtext (legend_label)."""
FIG8_FIXED = ["L_fx = 0.0 mm", "L_fx = -15.0 mm", "L_fx = -33.0 mm", "L_fx = -51.0 mm"]


@pytest.fixture(scope="module")
def params() -> StageParameters:
    return StageParameters()


@pytest.fixture(scope="module")
def freqs() -> np.ndarray:
    return np.logspace(0, 3, 200)


def legend_texts(fig: Figure) -> list[str]:
    """The legend labels of a figure, from a figure legend or the first axes' legend."""
    legends = list(fig.legends)
    for ax in fig.axes:
        legend = ax.get_legend()
        if legend is not None:
            legends.append(legend)
    assert len(legends) == 1, "one legend per figure"
    return [t.get_text() for t in legends[0].get_texts()]


def data_lines(ax: Axes) -> list[Line2D]:
    """The lines of an axes that carry a design (not markers such as the break frequency)."""
    return [ln for ln in ax.get_lines() if not str(ln.get_label()).startswith("_")]


def read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    with path.open(newline="", encoding="utf-8") as handle:
        rows = list(csv.reader(handle))
    return rows[0], np.array(rows[1:], dtype=float)


# --- layout ---------------------------------------------------------------------------------


def test_figure6_layout(params: StageParameters) -> None:
    fig, data = figure6(params)
    assert isinstance(fig, Figure)
    assert len(fig.axes) == 2
    mag, phase = fig.axes
    assert len(data_lines(mag)) == 5
    assert legend_texts(fig) == [legend_label(t) for t in FIG6_LABELS]
    assert legend_texts(fig)[2] == "$L_{fx}$ = −33.0 mm"
    assert mag.get_xscale() == "log" and phase.get_xscale() == "log"
    assert "dB" in mag.get_ylabel() and "rad/N" in mag.get_ylabel()
    assert "deg" in phase.get_ylabel()
    assert "Hz" in phase.get_xlabel()
    # default frequencies: 1000 points, 1 Hz to 1 kHz, log spaced
    f = data.column("frequency_hz")
    assert f.size == 1000
    assert f[0] == pytest.approx(1.0) and f[-1] == pytest.approx(1000.0)
    assert np.allclose(np.diff(np.log10(f)), np.log10(f[1] / f[0]))


def test_log_frequency_axes_are_labelled_in_plain_text(params: StageParameters) -> None:
    fig, _ = figure6(params)
    for ax in fig.axes:
        labels = ax.xaxis.get_major_formatter().format_ticks([1.0, 10.0, 100.0, 1000.0])
        assert labels == ["10⁰", "10¹", "10²", "10³"]  # no mathtext to parse
    minor = PlainLogFormatter(labelOnlyBase=False)  # labels between decades too
    assert minor(30.0) == "3×10¹" and minor(-0.002) == "−2×10⁻³"


def test_figure8_model_layout(params: StageParameters, freqs: np.ndarray) -> None:
    fig, data = figure8_model(params, cutoff_hz=16.0, frequency_hz=freqs)
    assert len(fig.axes) == 8  # four entries, a magnitude and a phase panel each
    for ax in fig.axes:
        assert len(data_lines(ax)) == 5
    texts = legend_texts(fig)
    assert texts[:4] == [legend_label(t) for t in FIG8_FIXED]
    assert texts[4] == "hybrid (0.0 mm, −51.0 mm, 16.00 Hz)"
    assert "16 Hz" in fig.get_suptitle()
    titles = [ax.get_title() for ax in fig.axes[::2]]
    assert [t[:3] for t in titles] == ["(a)", "(b)", "(c)", "(d)"]
    assert "g_{21}" in titles[2]
    # 1 frequency column + 4 entries × 5 designs × (magnitude, phase)
    assert len(data.columns) == 1 + 4 * 5 * 2
    assert data.n_rows == freqs.size


def test_figure8_default_cutoff_is_the_break_frequency(
    params: StageParameters, freqs: np.ndarray
) -> None:
    fig, _ = figure8_model(params, frequency_hz=freqs)
    fb = break_frequency_hz(params)
    assert f"{fb:.4g} Hz" in fig.get_suptitle()
    assert legend_texts(fig)[-1] == f"hybrid (0.0 mm, −51.0 mm, {fb:.2f} Hz)"


def test_bode_figure_generic(params: StageParameters, freqs: np.ndarray) -> None:
    drives = [FixedHeight("cor"), FixedHeight("cog"), Hybrid(cutoff_hz=16.0)]
    response = drive_frequency_response(params, drives, freqs)
    fig, data = bode_figure(response, entries=["g22", "g11", "g21"], title="three")
    assert len(fig.axes) == 6
    assert fig.get_suptitle() == "three"
    assert legend_texts(fig) == [legend_label(t) for t in response.labels]
    assert "g_{22}" in fig.axes[0].get_title() and "g_{21}" in fig.axes[4].get_title()
    assert data.columns[1] == "g22_CoR_mag_rad_per_Nm"
    assert data.columns[2] == "g22_CoR_phase_deg"


@pytest.mark.parametrize("entries", [[], ["g31"], ["G21"]])
def test_bode_figure_rejects_bad_entries(
    params: StageParameters, freqs: np.ndarray, entries: list[str]
) -> None:
    response = drive_frequency_response(params, [FixedHeight("cor")], freqs)
    with pytest.raises(InputError):
        bode_figure(response, entries=entries)


def test_plotted_lines_are_the_response_in_db(params: StageParameters, freqs: np.ndarray) -> None:
    fig, _ = figure6(params, frequency_hz=freqs)
    response = drive_frequency_response(params, [FixedHeight(h) for h in FIGURE6_HEIGHTS], freqs)
    g21 = response.entry("g21")
    lines = data_lines(fig.axes[0])
    for i, line in enumerate(lines):
        assert np.allclose(np.asarray(line.get_xdata()), freqs)
        assert np.allclose(np.asarray(line.get_ydata()), 20 * np.log10(np.abs(g21[i])))


# --- data and CSV ---------------------------------------------------------------------------


def test_figure6_csv_matches_frequency_response(
    params: StageParameters, freqs: np.ndarray, tmp_path: Path
) -> None:
    _, data = figure6(params, frequency_hz=freqs)
    path = data.to_csv(tmp_path / "fig6.csv")
    header, rows = read_csv(path)
    slugs = [column_slug(label) for label in FIG6_LABELS]
    expected = ["frequency_hz"]
    for slug in slugs:
        expected += [magnitude_column("g21", slug), phase_column("g21", slug)]
    assert header == expected
    assert header[1] == "g21_L_fx_21.0_mm_mag_rad_per_N"
    assert rows.shape == (freqs.size, len(expected))
    assert np.array_equal(rows[:, 0], freqs)  # written to round-trip exactly

    response = drive_frequency_response(params, [FixedHeight(h) for h in FIGURE6_HEIGHTS], freqs)
    g21 = response.entry("g21")
    for i, slug in enumerate(slugs):
        mag = rows[:, header.index(magnitude_column("g21", slug))]
        phase = rows[:, header.index(phase_column("g21", slug))]
        np.testing.assert_allclose(mag, np.abs(g21[i]), rtol=1e-14)
        # unwrapped phase from a start in (−180°, 180°], equal to the angle of g21
        assert -180.0 < phase[0] <= 180.0 and np.all(np.abs(np.diff(phase)) < 180.0)
        np.testing.assert_allclose(np.exp(1j * np.radians(phase)), g21[i] / np.abs(g21[i]),
                                   atol=1e-9)


def test_figure6_shows_the_cor_cog_trade_off(params: StageParameters) -> None:
    """The paper's trade-off: CoR (L_fx = 0) wins at low frequency, CoG (L_g2) above the break."""
    _, data = figure6(params)
    f = data.column("frequency_hz")
    cor = data.column(magnitude_column("g21", column_slug("L_fx = 0.0 mm")))
    cog = data.column(magnitude_column("g21", column_slug("L_fx = -51.0 mm")))
    assert cor[0] < cog[0]  # 1 Hz
    assert cor[-1] > cog[-1]  # 1 kHz
    fb = break_frequency_hz(params)
    below, above = f < 0.9 * fb, f > 1.1 * fb
    assert np.all(cor[below] < cog[below])
    assert np.all(cor[above] > cog[above])
    # and the curves cross at the break frequency
    crossing = f[np.flatnonzero(np.diff(np.sign(cor - cog)))]
    assert crossing.size == 1
    assert crossing[0] == pytest.approx(fb, rel=0.01)


def test_figure8_hybrid_beats_both_fixed_drives_over_a_wide_band(
    params: StageParameters,
) -> None:
    _, data = figure8_model(params, cutoff_hz=16.0)
    f = data.column("frequency_hz")
    hyb = data.column(magnitude_column("g21", column_slug("hybrid (0.0 mm, -51.0 mm, 16.00 Hz)")))
    cor = data.column(magnitude_column("g21", column_slug("L_fx = 0.0 mm")))
    cog = data.column(magnitude_column("g21", column_slug("L_fx = -51.0 mm")))
    band = (f > 5.0) & (f < 1000.0)
    assert np.all(hyb[band] < np.minimum(cor[band], cog[band]))
    # the drive leaves the τ_y column alone: g12 and g22 are the same for every design
    for entry in ("g12", "g22"):
        mags = [data.column(c) for c in data.columns if c.startswith(entry) and "_mag_" in c]
        assert len(mags) == 5
        for m in mags[1:]:
            np.testing.assert_allclose(m, mags[0], rtol=1e-12)


def test_figure_data_validation() -> None:
    with pytest.raises(InputError, match="appears twice"):
        FigureData(("a", "a"), np.zeros((2, 2)))
    with pytest.raises(InputError, match="CSV-safe"):
        FigureData(("a,b",), np.zeros((2, 1)))
    with pytest.raises(InputError, match="shaped"):
        FigureData(("a", "b"), np.zeros((2, 3)))
    with pytest.raises(InputError, match="length"):
        FigureData.from_columns({"a": [1.0], "b": [1.0, 2.0]})
    data = FigureData.from_columns({"a": [1.0, 2.0]})
    with pytest.raises(ValueError):
        data.values[0, 0] = 5.0  # read-only
    with pytest.raises(InputError, match="no figure data column"):
        data.column("b")
    assert data.to_dict() == {"a": [1.0, 2.0]}


def test_duplicate_labels_get_unique_columns(params: StageParameters, freqs: np.ndarray) -> None:
    response = drive_frequency_response(params, [FixedHeight("cor"), FixedHeight("cor")], freqs)
    _, data = bode_figure(response, entries=["g21"])
    assert data.columns[1:] == (
        "g21_CoR_mag_rad_per_N", "g21_CoR_phase_deg",
        "g21_CoR_2_mag_rad_per_N", "g21_CoR_2_phase_deg",
    )


# --- files ----------------------------------------------------------------------------------


def test_save_figure_writes_png_and_csv(
    params: StageParameters, freqs: np.ndarray, tmp_path: Path
) -> None:
    fig, data = figure8_model(params, cutoff_hz=16.0, frequency_hz=freqs)
    out = tmp_path / "new" / "folder"
    paths = save_figure(fig, data, out, "fig8")
    assert paths == [out / "fig8.png", out / "fig8.csv"]
    assert paths[0].read_bytes()[:8] == PNG_MAGIC
    header, rows = read_csv(paths[1])
    assert tuple(header) == data.columns
    np.testing.assert_array_equal(rows, data.values)
    assert sorted(p.name for p in out.iterdir()) == ["fig8.csv", "fig8.png"]  # no temp files


def test_save_figure_overwrites(params: StageParameters, tmp_path: Path) -> None:
    fig, data = figure6(params, frequency_hz=[1.0, 10.0])
    save_figure(fig, data, tmp_path, "f")
    fig2, data2 = figure6(params, frequency_hz=[1.0, 10.0, 100.0])
    _, csv_path = save_figure(fig2, data2, tmp_path, "f")
    assert read_csv(csv_path)[1].shape[0] == 3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.csv", "f.png"]


@pytest.mark.parametrize("name", ["", "a/b", "..", "x\\y"])
def test_save_figure_rejects_paths_as_names(
    params: StageParameters, tmp_path: Path, name: str
) -> None:
    fig, data = figure6(params, frequency_hz=[1.0, 10.0])
    with pytest.raises(InputError, match="figure name"):
        save_figure(fig, data, tmp_path, name)


def test_figures_are_thread_safe(params: StageParameters, tmp_path: Path) -> None:
    """No pyplot state: figures can be built and saved from several threads at once."""
    errors: list[BaseException] = []

    def work(k: int) -> None:
        try:
            fig, data = figure6(params, frequency_hz=np.logspace(0, 3, 50))
            save_figure(fig, data, tmp_path, f"fig{k}")
        except BaseException as err:  # pragma: no cover - reported below
            errors.append(err)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    for k in range(4):
        assert (tmp_path / f"fig{k}.png").read_bytes()[:8] == PNG_MAGIC


# --- one set of conventions -----------------------------------------------------------------


def test_every_bode_phase_is_one_unwrapped_curve_from_the_low_end(
    params: StageParameters,
) -> None:
    """The hybrid's g21 falls to about −706°: one curve, never cut into pieces at ±180°."""
    fig, data = figure8_model(params, cutoff_hz=16.0)
    response = drive_frequency_response(params, [*(FixedHeight(h) for h in (0.0, -0.015, -0.033,
                                                                     -0.051)),
                                           Hybrid(low=0.0, high=params.L_g2, cutoff_hz=16.0)],
                                  data.column("frequency_hz"))
    phases = [c for c in data.columns if c.endswith("_phase_deg")]
    assert len(phases) == 20
    for name in phases:
        p = data.column(name)
        assert -180.0 < p[0] <= 180.0, name  # the branch chosen at the low end
        assert np.max(np.abs(np.diff(p))) < 180.0, name  # continuous: no jump of a turn
    hybrid = data.column(phase_column("g21", column_slug("hybrid (0.0 mm, -51.0 mm, 16.00 Hz)")))
    assert hybrid.min() < -700.0  # it turns twice: no longer cut into three pieces
    g = response.entry("g21")[-1]
    np.testing.assert_allclose(np.exp(1j * np.radians(hybrid)), g / np.abs(g), atol=1e-9)
    ax = fig.axes[5]  # (c)'s phase: the axis holds the whole curve, ticks on 180° steps
    lo, hi = ax.get_ylim()
    assert lo <= hybrid.min() and hi >= 180.0
    ticks = [t for t in ax.get_yticks() if lo <= t <= hi]
    assert all(t % 180.0 == 0.0 for t in ticks)
    for line in data_lines(ax):
        y = np.asarray(line.get_ydata(), dtype=float)
        assert np.all(np.isfinite(y)) and np.max(np.abs(np.diff(y))) < 180.0


def test_a_measured_phase_stays_on_its_models_branch(params: StageParameters) -> None:
    """Noise about −180° no longer flips to +180°: one measurement is one trace."""
    f = np.logspace(0, 3, 300)
    model = drive_frequency_response(params, [FixedHeight("cor")], f)
    rng = np.random.default_rng(1)
    noisy = model.response * np.exp(1j * rng.normal(0.0, 0.4, model.response.shape))
    measured = FrequencyResponse(f, noisy, model.labels, kinds=model.kinds)
    _, data = figure8_measured(measured, model)
    for name in ("g11", "g12", "g22"):
        drawn = data.column(phase_column(name, "CoR"))
        ref = data.column("model_" + phase_column(name, "CoR"))
        assert -180.0 < ref[0] <= 180.0
        assert np.max(np.abs(drawn - ref)) < 180.0  # never a turn away from the model
        wrapped = np.degrees(np.angle(noisy[0, int(name[1]) - 1, int(name[2]) - 1]))
        assert np.ptp(wrapped[f > 300.0]) > 300.0  # the wrapped phase would have flipped


def test_styles_follow_the_drive_kind_not_the_label(
    params: StageParameters, freqs: np.ndarray
) -> None:
    response = drive_frequency_response(params, [FixedHeight("cor"), Hybrid()], freqs)
    # a fixed height whose label starts with "hybrid" is still a fixed height
    renamed = FrequencyResponse(response.frequency_hz, response.response,
                                ("hybrid-looking name", "other"), kinds=response.kinds)
    assert response.kinds == (DriveKind.FIXED, DriveKind.HYBRID)
    fig, _ = bode_figure(renamed, entries=["g21"])
    fixed, hybrid = data_lines(fig.axes[0])
    assert fixed.get_linestyle() == "-" and fixed.get_color() != "black"
    assert hybrid.get_linestyle() == "--" and hybrid.get_color() == "black"


def test_measured_and_model_differ_in_colour_and_marker(params: StageParameters) -> None:
    f = np.logspace(0, 2, 40)
    r = drive_frequency_response(params, [FixedHeight("cor"), Hybrid(cutoff_hz=16.0)], f)
    coherence = np.full(r.response.shape, 0.9)
    fig, data = figure8_measured(r, r, coherence=coherence)
    assert len(fig.axes) == 12  # magnitude, phase and coherence of each entry
    mag = fig.axes[0]
    measured = [ln for ln in mag.get_lines() if ln.get_marker() not in (None, "None", "")]
    model = [ln for ln in mag.get_lines() if ln.get_linestyle() == ":"]
    assert len(measured) == 2 and len(model) == 2
    assert {ln.get_color() for ln in measured}.isdisjoint({ln.get_color() for ln in model})
    assert all(m.get_zorder() > n.get_zorder() for m in measured for n in model)  # on top
    texts = legend_texts(fig)
    assert texts[-1] == "model of the measurement" and texts[0].endswith("(measured)")
    coh_ax = fig.axes[2]
    assert coh_ax.get_ylim()[0] < 0.0 < 1.0 < coh_ax.get_ylim()[1]
    np.testing.assert_array_equal(data.column("g11_CoR_coherence"), 0.9)
