"""The 6-DOF coupling map figure: what it draws is the task plant's coupling, per drive."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from matplotlib.lines import Line2D

from stagedecouple.drive.drives import DriveKind
from stagedecouple.drive.virtual_point import (
    ExactPointDrive,
    HybridPointDrive,
    PointDrive,
    break_frequencies_hz,
    task_response,
)
from stagedecouple.errors import InputError
from stagedecouple.figures.base import save_figure, unique_slugs
from stagedecouple.figures.coupling import (
    coupling_drives,
    coupling_figure,
    crossover_couplings,
    force_couplings,
)
from stagedecouple.figures.style import drive_style
from stagedecouple.model.rigid_body import RigidStage
from stagedecouple.model.rigid_file import example_stage
from test_rigid_body import random_stage

F = np.geomspace(2.0, 500.0, 40)
AXES = ("x", "y", "z", "theta_x", "theta_y", "theta_z")


def relative(stage: RigidStage, drive: object, out: str, force: str, f: np.ndarray) -> np.ndarray:
    """|out/force| / √(|own axis of force / force| · |out / its own input|), from the entries."""
    r = task_response(stage, drive, f)  # type: ignore[arg-type]
    own_in = {"x": "f_x", "y": "f_y", "z": "f_z", "theta_x": "tau_x", "theta_y": "tau_y",
              "theta_z": "tau_z"}
    axis = {"f_x": "x", "f_y": "y", "f_z": "z"}[force]
    return np.asarray(np.abs(r.entry(f"{out}/{force}")) / np.sqrt(
        np.abs(r.entry(f"{axis}/{force}")) * np.abs(r.entry(f"{out}/{own_in[out]}"))))


def data_lines(ax: object) -> list[Line2D]:
    return [ln for ln in ax.get_lines() if not str(ln.get_label()).startswith("_")]  # type: ignore[attr-defined]


def test_layout_lines_and_csv_are_the_coupling_of_the_task_plant() -> None:
    st = example_stage()
    fig, data = coupling_figure(st, frequency_hz=F)
    assert len(fig.axes) == 6
    drawn = ["CoR", "CoG", "combined CoG", "hybrid (CoR, CoG)"]  # the exact drive is not drawn
    for ax in fig.axes:
        assert [str(ln.get_label()) for ln in data_lines(ax)] == drawn
    for d, drive in enumerate(coupling_drives()[:4]):
        for j, force in enumerate(("f_x", "f_y", "f_z")):
            entries = {o: relative(st, drive, o, force, F) for o in AXES if o != AXES[j]}
            rot = np.max([entries[o] for o in AXES[3:]], axis=0)
            trans = np.max([entries[o] for o in AXES[:3] if o != AXES[j]], axis=0)
            np.testing.assert_allclose(data_lines(fig.axes[j])[d].get_ydata(), rot, rtol=1e-12)
            np.testing.assert_allclose(data_lines(fig.axes[3 + j])[d].get_ydata(), trans,
                                       rtol=1e-12)
            slug = unique_slugs([x.label for x in coupling_drives()])[d]
            for o, v in entries.items():
                np.testing.assert_allclose(data.column(f"{slug}_{o}_per_{force}"), v, rtol=1e-12)
            np.testing.assert_allclose(data.column(f"{slug}_rotation_per_{force}"), rot,
                                       rtol=1e-12)
    np.testing.assert_array_equal(data.column("frequency_hz"), F)
    assert len(data.columns) == 1 + 5 * (15 + 6)


def test_the_exact_drive_is_round_off_in_the_csv_and_named_in_the_legend() -> None:
    fig, data = coupling_figure(example_stage(), frequency_hz=F)
    exact = [c for c in data.columns if c.startswith("exact_")]
    assert len(exact) == 21
    assert max(float(data.column(c).max()) for c in exact) < 1e-12
    texts = [t.get_text() for t in fig.legends[0].get_texts()]
    assert len(texts) == 5 and texts[-1].startswith("exact (below 1e-1")
    assert "not drawn" in texts[-1]


def test_one_style_per_drive_as_every_figure_draws_it() -> None:
    fig, _ = coupling_figure(example_stage(), frequency_hz=F)
    lines = data_lines(fig.axes[0])
    assert lines[0].get_color() == drive_style("CoR", DriveKind.FIXED)["color"]
    assert lines[1].get_color() == drive_style("CoG", DriveKind.FIXED)["color"]
    hybrid = drive_style("hybrid (CoR, CoG)", DriveKind.HYBRID)
    assert (lines[3].get_color(), lines[3].get_linestyle()) == (hybrid["color"], "--")
    keys = {(ln.get_color(), ln.get_linestyle()) for ln in lines}
    assert len(keys) == len(lines)  # no two drives alike


def test_break_frequencies_are_marked_in_each_column() -> None:
    st = example_stage()
    fig, _ = coupling_figure(st, frequency_hz=F)
    breaks = break_frequencies_hz(st)
    for k, ax in enumerate(fig.axes):
        marks = [ln for ln in ax.get_lines() if str(ln.get_label()).startswith("_")]
        assert any(np.allclose(ln.get_xdata(), breaks[k % 3]) for ln in marks)


@pytest.mark.parametrize("seed", [11, 12])
def test_hybrid_below_both_and_exact_vanishes_at_the_crossover_on_random_stages(
        seed: int) -> None:
    st = random_stage(np.random.default_rng(seed))
    drives = (PointDrive("cor"), PointDrive("cog"), HybridPointDrive(), ExactPointDrive())
    c = crossover_couplings(st, drives)
    assert np.all(c[2] < np.minimum(c[0], c[1]))
    assert c[3].max() < 1e-12
    # the table's numbers are the map's at the break frequency of each axis
    breaks = break_frequencies_hz(st)
    for j, force in enumerate(("f_x", "f_y", "f_z")):
        f = np.array([breaks[j]])
        want = max(float(relative(st, drives[2], o, force, f)[0]) for o in AXES[3:])
        assert c[2, j] == pytest.approx(want, rel=1e-12)


def test_force_couplings_need_the_task_plant_and_a_drive_is_needed() -> None:
    from stagedecouple.drive.virtual_point import actuator_response

    with pytest.raises(InputError, match="task plant"):
        force_couplings(actuator_response(example_stage(), [10.0]))
    with pytest.raises(InputError, match="at least one drive"):
        coupling_figure(example_stage(), drives=[])
    rot, trans = force_couplings(task_response(example_stage(), PointDrive("cor"), F))
    assert rot.shape == trans.shape == (3, F.size)


def test_saved_through_save_figure(tmp_path: Path) -> None:
    fig, data = coupling_figure(example_stage(), frequency_hz=F[:5], title="example stage")
    paths = save_figure(fig, data, tmp_path, "six_dof_coupling")
    assert [p.name for p in paths] == ["six_dof_coupling.png", "six_dof_coupling.csv"]
    assert paths[0].read_bytes()[:4] == b"\x89PNG"
    assert paths[1].read_text().splitlines()[0].split(",")[:2] == ["frequency_hz",
                                                                   "CoR_y_per_f_x"]


def test_an_exact_drive_on_another_model_is_drawn() -> None:
    """Only round-off is left off the scale: the exact drive computed on a wrong model is not."""
    st = example_stage()
    wrong = ExactPointDrive(model=random_stage(np.random.default_rng(4)))
    fig, _ = coupling_figure(st, drives=[PointDrive("cor"), wrong], frequency_hz=F)
    assert [str(ln.get_label()) for ln in data_lines(fig.axes[0])] == ["CoR",
                                                                      "exact (on a model)"]
    assert not any("not drawn" in t.get_text() for t in fig.legends[0].get_texts())
