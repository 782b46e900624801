"""The report's 6-DOF section: its table is the task plant at the crossover, its findings say
what the table's numbers say, and reproduce writes it."""

from __future__ import annotations

import csv
import io
import re
from functools import cache

import numpy as np
import pytest

from stagedecouple.drive.virtual_point import (
    ExactPointDrive,
    HybridPointDrive,
    PointDrive,
    break_frequencies_hz,
    task_response,
)
from stagedecouple.io.tables import format_number
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.rigid_file import example_stage, example_stage_text
from stagedecouple.report import reproduce as report
from stagedecouple.report.html import Page, render_report
from stagedecouple.report.sections import SectionOutput
from stagedecouple.report.six_dof import EXACT_BOUND, six_dof_findings, six_dof_section

FORCES = ("f_x", "f_y", "f_z")
ROTATIONS = ("theta_x", "theta_y", "theta_z")
OWN = {"theta_x": "tau_x", "theta_y": "tau_y", "theta_z": "tau_z"}
DRIVES = ["CoR", "CoG", "combined CoG", "hybrid (CoR, CoG)", "exact"]


@cache
def section() -> SectionOutput:
    return six_dof_section(StageParameters())


def rows() -> dict[str, dict[str, float]]:
    text = next(f for f in section().files if f.name == "six_dof_crossover.csv").data.decode()
    return {r["drive"]: {k: float(v) for k, v in r.items() if k != "drive"}
            for r in csv.DictReader(io.StringIO(text))}


def test_the_section_writes_its_figure_table_and_stage_file() -> None:
    out = section()
    assert [f.name for f in out.all_files()] == [
        "six_dof_coupling.png", "six_dof_coupling.csv", "six_dof_crossover.csv",
        "six_dof_crossover.md", "six_dof_stage.toml"]
    stage_file = next(f for f in out.files if f.name == "six_dof_stage.toml")
    assert stage_file.data.decode() == example_stage_text()
    assert out.figures[0].png[:4] == b"\x89PNG"
    # the section does not depend on the 2-DOF stage it is given
    assert six_dof_section(StageParameters(M_x2=6.0)).context["table"] == out.context["table"]


def test_the_table_is_the_task_plant_at_each_break_frequency() -> None:
    st = example_stage()
    breaks = break_frequencies_hz(st)
    table = rows()
    assert list(table) == DRIVES
    for drive in (PointDrive("cor"), PointDrive("cog"), HybridPointDrive()):
        for j, force in enumerate(FORCES):
            r = task_response(st, drive, [breaks[j]])
            own = abs(r.entry(f"{'xyz'[j]}/{force}")[0])
            rel = max(abs(r.entry(f"{o}/{force}")[0])
                      / np.sqrt(own * abs(r.entry(f"{o}/{OWN[o]}")[0])) for o in ROTATIONS)
            norm = np.sqrt(sum(abs(r.entry(f"{o}/{force}")[0]) ** 2 for o in ROTATIONS))
            assert table[drive.label][f"rotation_per_{force}"] == pytest.approx(rel, rel=1e-12)
            assert table[drive.label][f"rotation_urad_per_n_{force}"] == pytest.approx(
                1e6 * norm, rel=1e-12)
    for force in FORCES:  # the crossover: the CoR's and the CoG's magnitudes are equal there
        assert table["CoR"][f"rotation_urad_per_n_{force}"] == pytest.approx(
            table["CoG"][f"rotation_urad_per_n_{force}"], rel=1e-9)


def test_the_findings_say_what_the_numbers_say() -> None:
    table = rows()
    hybrid, exact = section().context["findings"]
    below = all(table["hybrid (CoR, CoG)"][f"rotation_per_{f}"]
                < min(table["CoR"][f"rotation_per_{f}"], table["CoG"][f"rotation_per_{f}"])
                for f in FORCES)
    assert below  # the acceptance of issue 23 on the example stage
    assert hybrid.startswith("The hybrid's force→rotation coupling is below both the CoR's and "
                             "the CoG's at the crossover on every force axis")
    for f in FORCES:
        listed = (f"{f}: {format_number(table['hybrid (CoR, CoG)'][f'rotation_per_{f}'], 2)} "
                  f"against {format_number(table['CoR'][f'rotation_per_{f}'], 2)} and "
                  f"{format_number(table['CoG'][f'rotation_per_{f}'], 2)}")
        assert listed in hybrid
    ratio = max(table["hybrid (CoR, CoG)"][f"rotation_per_{f}"]
                / min(table["CoR"][f"rotation_per_{f}"], table["CoG"][f"rotation_per_{f}"])
                for f in FORCES)
    assert f"at most {format_number(ratio, 2)} of the smaller" in hybrid
    worst = max(table["exact"][f"rotation_per_{f}"] for f in FORCES)
    assert worst <= EXACT_BOUND
    assert exact == (f"The exact drive's is {format_number(worst, 2)} at most, ≤ 1×10⁻¹² "
                     f"relative on every force axis (round-off).")


def test_the_findings_change_with_the_numbers() -> None:
    drives = (PointDrive("cor"), PointDrive("cog"), HybridPointDrive(), ExactPointDrive())
    c = np.array([[0.5, 0.4, 0.02], [0.45, 0.39, 0.02], [0.1, 0.5, 0.003], [1e-16, 2e-9, 0.0]])
    hybrid, exact = six_dof_findings(drives, c)
    assert "is not below both" in hybrid and "on f_y (" in hybrid
    assert exact.startswith("The exact drive's is 2×10⁻⁹ at most, above 1×10⁻¹²")


def test_reproduce_lists_and_renders_the_section() -> None:
    keys = [s.key for s in report.SECTIONS]
    assert keys.index("six_dof") == keys.index("assumptions") - 1
    s = report.SECTIONS[keys.index("six_dof")]
    assert s.title == "The whole stage (6-DOF)"
    page = Page("0", "stagedecouple reproduce --out r", "2026-01-01 00:00:00 UTC", "Table I", ())
    html = render_report(page, [(s, section())])
    assert '<section id="six_dof">' in html and "The whole stage (6-DOF)" in html
    assert 'id="figure-six_dof_coupling"' in html and 'href="six_dof_stage.toml"' in html
    for finding in section().context["findings"]:
        assert re.sub(r"'", "&#39;", finding) in html
