"""Sweeps the fuzzer found: impossible grids, unplaceable poles, floats beyond range, a
plot axis twice, a scheduler that is no address: one line, exit 2, before any work."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from stagedecouple.cli.app import main
from stagedecouple.errors import InputError
from stagedecouple.loop.settings import LoopSettings, StepTest
from stagedecouple.studies.sweep import (
    MAX_DESIGNS,
    SweepSpec,
    parse_axis,
    parts_folder,
    pole_range,
    run_chunk,
)


def refused(tmp_path: Path, capsys: pytest.CaptureFixture[str], *argv: str) -> str:
    """Run ``sweep argv``; assert one stderr line, exit 2, no warning, nothing written."""
    out = tmp_path / "x.parquet"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with pytest.raises(SystemExit) as exit_info:
            main(["sweep", *argv, "--duration", "0.05", "--out", str(out)])
    assert exit_info.value.code == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert [str(w.message) for w in caught] == []
    assert not out.exists() and not parts_folder(out).exists()
    return lines[0]


@pytest.mark.parametrize("argv, message", [
    (["--vary", "low=1e308:1:1:log"], "--vary low: START and STOP must be at most 1e+150"),
    (["--vary", "cutoff=1e308:1e-308:1:log"], "--vary cutoff: START and STOP"),
    (["--vary", "pole_hz=1e308:100:10"], "--vary pole_hz: START and STOP"),
    (["--vary", "cutoff=5:20:2", "--pole-hz", "5e-324"], "--pole-hz 5e-324"),
    (["--vary", "cutoff=5:20:2", "--pole-hz", "5e-324", "--continuous"], "underflows"),
    (["--vary", "pole_hz=1e-3:20:5:log"], "--vary pole_hz=0.001:20.0: 0.001 Hz is below"),
    (["--vary", "pole_hz=20:1e100:3:log"], "fastest pole"),
    (["--vary", "K_x1=1e150:1:3", "--vary", "cutoff=5:20:2"],
     "--vary K_x1=1e+150, cutoff=5: the design there cannot be computed"),
    (["--vary", "cutoff=5:20:2", "--vary", "pole_hz=10:20:2", "--plot", "peak_theta_error_urad",
      "--plot-axes", "cutoff,cutoff"], "--plot-axes cutoff,cutoff: name one or two different"),
    (["--vary", "cutoff=1:2:1000000", "--vary", "pole_hz=15:25:1000000"],
     "--vary cutoff (1000000) × --vary pole_hz (1000000) = 1000000000000 designs"),
    (["--vary", "cutoff=1:2:1000", "--vary", "pole_hz=15:25:1000", "--vary", "payload_kg=0:1:1000"],
     "= 1000000000 designs; a sweep takes at most 100000000"),
    (["--vary", "cutoff=1:2:10000", "--vary", "pole_hz=15:25:10000", "--chunk", "10"],
     "--chunk 10: 100000000 designs make 10000000 chunks"),
])
def test_bad_sweeps_are_refused_before_work(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str], message: str
) -> None:
    assert message in refused(tmp_path, capsys, *argv)


def test_a_scheduler_that_is_no_address_is_refused_before_the_progress_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("distributed")
    line = refused(tmp_path, capsys, "--vary", "cutoff=5:20:2", "--scheduler", "not an address")
    assert line.startswith("stagedecouple: error: --scheduler not an address: cannot connect")


def test_the_largest_grid_is_accepted_and_one_more_design_is_not() -> None:
    side = math.isqrt(MAX_DESIGNS)
    assert side * side == MAX_DESIGNS
    axes = (parse_axis(f"cutoff=1:2:{side}"), parse_axis(f"pole_hz=15:25:{side}"))
    assert SweepSpec(axes, chunk_size=1000).size == MAX_DESIGNS
    with pytest.raises(InputError, match=f"{MAX_DESIGNS + side} designs"):
        SweepSpec((*axes[:1], parse_axis(f"pole_hz=15:25:{side + 1}")), chunk_size=1000)


def test_the_slowest_pole_is_where_a_sampled_quadruple_root_is_lost_in_rounding() -> None:
    # a quadruple root is known to ε^¼ relative: z = exp(-ωT) must be further from 1
    low, _ = pole_range(10e3)
    assert 1.0 - math.exp(-2 * math.pi * low / 10e3) == pytest.approx(
        np.finfo(float).eps ** 0.25, rel=1e-3)
    assert pole_range(1e3)[0] == pytest.approx(low / 10)  # scales with the rate
    SweepSpec((parse_axis("cutoff=5:20:2"),), loop=LoopSettings(pole_hz=low * 1.01))  # accepted
    with pytest.raises(InputError, match="below"):
        SweepSpec((parse_axis("cutoff=5:20:2"),), loop=LoopSettings(pole_hz=low * 0.99))
    # the continuous loop's bound: (2π f)⁴ a normal float
    assert (2 * math.pi * pole_range(None)[0]) ** 4 == pytest.approx(np.finfo(float).tiny)


def test_poles_at_or_below_zero_stay_invalid_rows() -> None:
    spec = SweepSpec((parse_axis("pole_hz=-20:20:3"),), test=StepTest(duration_s=0.05))
    rows = run_chunk(spec, 0)
    assert rows["valid"].tolist() == [0.0, 0.0, 1.0]


def test_a_chunk_of_extreme_values_prints_no_runtime_warning() -> None:
    spec = SweepSpec((parse_axis("low=1e150:0:3"),), test=StepTest(duration_s=0.05))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rows = run_chunk(spec, 0)
    assert rows["design"].tolist() == [0, 1, 2]


def test_many_axes_probe_the_extreme_corners_and_each_axis_alone() -> None:
    from stagedecouple.studies.sweep import _corners

    names = ("K_x1", "K_y", "C_x1", "C_y", "J_y", "M_x1", "L_g2")
    spec = SweepSpec(tuple(parse_axis(f"{n}=1:2:3") for n in names), test=StepTest(duration_s=0.05))
    corners = {tuple(int(g) for g in c)
               for c in zip(*np.unravel_index(_corners(spec), spec.shape), strict=True)}
    assert (0,) * 7 in corners and (2,) * 7 in corners and len(corners) == 2 + 2 * 7
    assert (2, 0, 0, 0, 0, 0, 0) in corners and (0, 2, 2, 2, 2, 2, 2) in corners
    two = SweepSpec((parse_axis("cutoff=5:20:4"), parse_axis("pole_hz=15:25:3")))
    assert _corners(two).tolist() == [0, 2, 9, 11]
