"""A chunk computes its own axis values only, bit for bit the whole axis' (linspace, geomspace)."""

from __future__ import annotations

import numpy as np
import pytest

from stagedecouple.loop.settings import StepTest
from stagedecouple.studies.sweep import Axis, SweepSpec, parse_axis, run_chunk


def bits(a: np.ndarray) -> np.ndarray:
    """The float64 values as their bit patterns (-0.0 differs from 0.0, NaN from NaN)."""
    assert a.dtype == np.float64
    return np.ascontiguousarray(a).view(np.int64)


def picks(count: int) -> np.ndarray:
    """Indices at both ends and in the middle of an axis of ``count`` values."""
    mid = count // 2
    raw = [0, 1, 2, mid - 1, mid, mid + 1, count // 3, count - 3, count - 2, count - 1]
    return np.array(sorted({i for i in raw if 0 <= i < count}), dtype=np.int64)


AXES = [
    Axis("cutoff", 2.0, 100.0, 1_000_003, log=True),
    Axis("cutoff", 100.0, 2.0, 999_999, log=True),  # decreasing
    Axis("K_y", 1e-150, 1e150, 10_007, log=True),
    Axis("pole_hz", 7.0, 7.0, 5, log=True),  # start == stop
    Axis("cutoff", 3.0, 9.0, 1, log=True),
    Axis("cutoff", 3.0, 9.0, 2, log=True),
    Axis("high", 0.0, 0.093, 1_000_001),
    Axis("high", 0.093, -0.011, 777_777),  # decreasing, through 0
    Axis("lfx", -0.0, 1.0, 11),  # -0.0 + 0·step is +0.0 in numpy too
    Axis("lfx", 0.0, 5e-324, 10),  # the step underflows to 0: numpy's other branch
    Axis("M_x1", -1e150, 1e150, 3),
    Axis("payload_kg", 1.5, 1.5, 4),
    Axis("payload_kg", 0.25, 2.0, 1),
]


def axis_id(axis: Axis) -> str:
    return f"{axis.name}-{axis.count}-{'log' if axis.log else 'lin'}"


@pytest.mark.parametrize("axis", AXES, ids=axis_id)
def test_values_at_indices_are_the_whole_axis_bit_for_bit(axis: Axis) -> None:
    full = axis.values
    index = picks(axis.count)
    assert np.array_equal(bits(axis.at(index)), bits(full[index]))
    if axis.count <= 20_000:
        every = np.arange(axis.count, dtype=np.int64)
        assert np.array_equal(bits(axis.at(every)), bits(full))
        shuffled = np.random.default_rng(axis.count).permutation(every)
        assert np.array_equal(bits(axis.at(shuffled)), bits(full[shuffled]))


def test_the_ends_are_start_and_stop_exactly() -> None:
    for axis in (parse_axis("cutoff=0.3:70.1:12345:log"), parse_axis("high=0.011:0.093:9999")):
        ends = axis.at(np.array([0, axis.count - 1], dtype=np.int64))
        assert ends.tolist() == [axis.start, axis.stop]


def one_axis_spec(text: str, chunk: int) -> SweepSpec:
    return SweepSpec((parse_axis(text),), metrics=("peak_theta_error_urad",), chunk_size=chunk,
                     test=StepTest(duration_s=0.01))


@pytest.mark.parametrize("text", ["cutoff=2:100:1000000:log", "high=0:0.093:1000000"])
def test_chunk_rows_hold_the_whole_axis_values(text: str) -> None:
    spec = one_axis_spec(text, chunk=3)  # 333,334 chunks, the last of one design
    full = spec.axes[0].values
    for chunk in (0, 1, spec.n_chunks // 2, spec.n_chunks - 2, spec.n_chunks - 1):
        rows = run_chunk(spec, chunk)
        assert np.array_equal(bits(rows[spec.axes[0].name]), bits(full[rows["design"]]))
    assert run_chunk(spec, spec.n_chunks - 1)["design"].tolist() == [spec.size - 1]


def test_a_grid_chunk_holds_the_product_of_the_whole_axes() -> None:
    spec = SweepSpec((parse_axis("cutoff=2:100:7:log"), parse_axis("high=0:0.093:5")),
                     chunk_size=4, test=StepTest(duration_s=0.01))
    cutoff, high = np.meshgrid(spec.axes[0].values, spec.axes[1].values, indexing="ij")
    rows = [run_chunk(spec, c) for c in range(spec.n_chunks)]
    assert np.array_equal(bits(np.concatenate([r["cutoff"] for r in rows])), bits(cutoff.ravel()))
    assert np.array_equal(bits(np.concatenate([r["high"] for r in rows])), bits(high.ravel()))


def test_a_chunk_never_computes_the_whole_axis(monkeypatch: pytest.MonkeyPatch) -> None:
    """What made a long sweep quadratic: each chunk built all COUNT values of its axis."""
    spec = one_axis_spec("cutoff=2:100:1000000:log", chunk=2)
    expected = spec.axes[0].values[[500_000, 500_001]]

    def whole_axis(self: Axis) -> np.ndarray:
        raise AssertionError(f"the whole axis {self.name} ({self.count} values) was computed")

    monkeypatch.setattr(Axis, "values", property(whole_axis))
    rows = run_chunk(spec, 250_000)
    assert np.array_equal(bits(rows["cutoff"]), bits(expected))
