"""The README's "The whole stage (6-DOF)" section: its Python block runs, every number in its
prose is the tool's."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from stagedecouple.drive.virtual_point import break_frequencies_hz
from stagedecouple.figures.coupling import coupling_drives, crossover_couplings
from stagedecouple.io.tables import format_number
from stagedecouple.model.rigid_file import example_stage

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")


def section() -> str:
    match = re.search(r"^## The whole stage \(6-DOF\)\n(.*?)^## ", README, re.S | re.M)
    assert match, "the README has no 6-DOF section"
    return match.group(1)


def prose() -> str:
    text = re.sub(r"```\w*\n.*?```", "", section(), flags=re.S)
    return " ".join(text.split())


def test_the_python_block_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    block = re.search(r"```python\n(.*?)```", section(), re.S)
    assert block
    monkeypatch.chdir(tmp_path)
    exec(compile(block.group(1), "README.md", "exec"), {})
    assert (tmp_path / "six_dof" / "coupling.png").read_bytes()[:4] == b"\x89PNG"
    assert (tmp_path / "six_dof" / "coupling.csv").stat().st_size > 0


def test_the_break_frequencies_and_the_stage() -> None:
    st = example_stage()
    fx, fy, fz = (format_number(float(f), 4) for f in break_frequencies_hz(st))
    assert fx == fy
    assert f"The break frequencies are {fx} Hz on f_x and f_y and {fz} Hz on f_z." in prose()
    x, y, _ = (format_number(1e3 * float(v), 2) for v in st.cog_m)
    assert f"the CoG {x} mm and {y.replace('-', '−')} mm off the axis, " \
           f"{len(st.actuators)} actuators, {len(st.sensors)} sensors" in prose()


def test_the_crossover_sentence_is_the_table() -> None:
    c = crossover_couplings(example_stage(), coupling_drives())
    cor, cog, _, hybrid, _ = ([format_number(float(v), 2) for v in row] for row in c)

    def three(v: list[str]) -> str:
        return f"{v[0]}, {v[1]} and {v[2]}"

    assert (f"the hybrid's force→rotation coupling is {three(hybrid)} on f_x, f_y and f_z, "
            f"against {three(cor)} for the CoR drive and {three(cog)} for the CoG drive: below "
            f"both on every force axis.") in prose()
    assert np.all(c[3] < np.minimum(c[0], c[1]))
    assert float(c[4].max()) < 1e-15
    assert "The exact drive's stays below 1e-12 (round-off: under 1e-15)." in prose()


def test_every_number_in_the_prose_is_checked_above() -> None:
    """Only the numbers the tests above compare, and the paper's equation and figure numbers."""
    checked = {"13.44", "61.8", "3", "−2", "8", "6", "0.094", "0.081", "0.0031", "0.5", "0.42",
               "0.018", "0.45", "0.39", "1e-12", "1e-15"}
    references = {"1", "3", "7", "6"}  # Fig. 1, eqs. (3)–(7), 6-DOF and 6 × 6
    numbers = re.findall(r"(?<![\w.])[−-]?\d+(?:\.\d+)?(?:e-\d+)?", prose())
    assert set(numbers) <= checked | references, set(numbers) - checked - references
    assert (ROOT / "docs" / "images" / "six_dof_coupling_map.png").is_file()
