"""Sentences of the README that state a finding, computed again from the numbers the tool gives.

Each test reads the sentence as the README prints it and checks it against the simulation
(studies.paper.table2, what `reproduce` prints), so that the text cannot drift from the
numbers.
"""

from __future__ import annotations

import re
from functools import cache
from pathlib import Path

from stagedecouple.loop.settings import LoopSettings
from stagedecouple.model.parameters import StageParameters
from stagedecouple.studies.paper import Table2, table2

README = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
FIXED = 4
"""The first four rows of Table II are the fixed heights; the last is the paper's 16 Hz hybrid."""


def _prose(text: str) -> str:
    return " ".join(text.split())


@cache
def _tables() -> tuple[Table2, Table2]:
    p = StageParameters()
    return table2(p), table2(p, loop=LoopSettings(nominal_model="rigid"))


def _fixed(t: Table2) -> list[float]:
    values = [r.simulated_urad for r in t.rows[:FIXED]]
    assert all(v is not None for v in values)
    return [float(v) for v in values if v is not None]


def _ranking(values: list[float]) -> list[int]:
    return sorted(range(len(values)), key=lambda k: values[k])


def test_the_nominal_model_moves_the_fixed_heights_and_their_ranking() -> None:
    suspended, rigid = _tables()
    a, b = _fixed(suspended), _fixed(rigid)
    shift = max(abs(x - y) for x, y in zip(a, b, strict=True))
    said = re.search(r"moves the fixed heights by up to (\d+) µrad and changes their ranking: "
                     r"(−?\d+) mm and (−?\d+) mm swap places", _prose(README))
    assert said, "the README's sentence on the nominal model"
    assert round(shift) == int(said.group(1))
    swapped = [k for k, (i, j) in enumerate(zip(_ranking(a), _ranking(b), strict=True))
               if i != j]
    moved = sorted({_ranking(a)[k] for k in swapped})
    heights_mm = [-float(said.group(n).replace("−", "")) for n in (2, 3)]
    labels = [suspended.rows[k].drive for k in moved]
    assert len(moved) == 2 and all(f"{h:.1f} mm" in text
                                   for h, text in zip(sorted(heights_mm, reverse=True), labels,
                                                      strict=True)), (labels, heights_mm)


def test_the_model_and_the_experiment_rank_the_cor_and_the_gain() -> None:
    suspended, _ = _tables()
    simulated = _fixed(suspended)
    measured = [r.experiment_urad for r in suspended.rows[:FIXED]]
    assert all(m is not None for m in measured)
    measured_f = [float(m) for m in measured if m is not None]
    # "the CoR is the worst fixed height in simulation and the best measured"
    assert max(range(FIXED), key=lambda k: simulated[k]) == 0
    assert min(range(FIXED), key=lambda k: measured_f[k]) == 0
    hybrid = suspended.rows[-1]
    assert "16.00 Hz" in hybrid.drive and hybrid.simulated_urad and hybrid.experiment_urad
    gain_simulated = min(simulated) / hybrid.simulated_urad
    gain_measured = min(measured_f) / hybrid.experiment_urad
    said = re.search(r"has ([\d.]+) times less error than the best fixed height in simulation, "
                     r"([\d.]+) times measured", _prose(README))
    assert said, "the README's sentence on the gain"
    assert f"{gain_simulated:.1f}" == said.group(1)
    assert f"{gain_measured:.1f}" == said.group(2)
