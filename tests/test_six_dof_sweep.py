"""Sweeps over 6-DOF designs (issue 23): studies/six_dof_sweep.py and ``sweep --stage six.toml``.

Each row is checked against the design built by hand and stepped on its own
(``stage_loop`` + ``axis_step``, not the sweep's ``axis_steps``); the table goes
through the 2-DOF sweep's chunk, resume and writing machinery.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from stagedecouple.drive.virtual_point import (
    HybridPointDrive,
    PointDrive,
    PointDriveLike,
    break_frequencies_hz,
    distribution_system,
)
from stagedecouple.errors import InputError
from stagedecouple.loop.settings import LoopSettings, StepTest
from stagedecouple.loop.stage_loop import axis_step, stage_loop
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.rigid_body import Actuator, RigidStage
from stagedecouple.model.rigid_file import example_stage, rigid_stage_text, symmetric_stage
from stagedecouple.studies.six_dof_sweep import (
    SixDofAxis,
    SixDofSweepSpec,
    metric_names,
    parse_six_dof_axis,
)
from stagedecouple.studies.sweep import SweepSpec, parse_axis, read_table, run_sweep
from test_cli import assert_one_line_error, run

TEST = StepTest(duration_s=0.05)
"""A short step: every row is a step test of a 27-state loop."""


def _direct(stage: RigidStage, drive: PointDriveLike, *, axis: str = "x", step: float = 1e-4,
            loop: LoopSettings = LoopSettings()) -> dict[str, float]:
    """The row of one design, stepped on its own."""
    r = axis_step(stage_loop(stage, distribution_system(stage, drive), loop=loop), axis, step,
                  test=TEST)
    forces = r["peak_actuator_force_n"]
    return {**r["peak_deviation"], **{f"peak_force_{n}_n": v for n, v in forces.items()},
            "peak_actuator_force_n": max(forces.values()), "stable": float(r["stable"])}


def _assert_row(rows: dict[str, Any], k: int, expected: dict[str, float]) -> None:
    """Row ``k`` is the design stepped on its own: to 1e-9, the agreement of the batched step
    (``axis_steps``) with a design's own (``axis_step``); values in µm, µrad and N."""
    for name, value in expected.items():
        np.testing.assert_allclose(rows[name][k], value, rtol=1e-9, atol=1e-12, err_msg=name)


def test_a_swept_cog_row_is_the_step_of_that_stage() -> None:
    base = example_stage()
    spec = SixDofSweepSpec((parse_six_dof_axis("cog_x=-0.004:0.004:2"),
                            parse_six_dof_axis("cog_z=-0.07:-0.04:2")), stage=base, test=TEST)
    rows = spec.run_chunk(0)
    assert rows["design"].tolist() == [0, 1, 2, 3]
    assert rows["valid"].tolist() == [1.0] * 4
    for k, (cx, cz) in enumerate([(-0.004, -0.07), (-0.004, -0.04), (0.004, -0.07),
                                  (0.004, -0.04)]):
        assert (rows["cog_x"][k], rows["cog_z"][k]) == (cx, cz)
        stage = replace(base, cog_m=(cx, base.cog_m[1], cz))
        _assert_row(rows, k, _direct(stage, HybridPointDrive()))
    # physics: a CoG nearer the CoR couples x less into pitch under the same drive
    assert rows["theta_y_urad"][1] < rows["theta_y_urad"][0]


def test_an_actuator_position_and_a_rotation_step() -> None:
    base = example_stage()
    spec = SixDofSweepSpec((parse_six_dof_axis("actuator.x2.z=-0.08:-0.02:2"),), stage=base,
                           drive=PointDrive("cog"), axis="theta_y", step=5e-5, test=TEST)
    rows = spec.run_chunk(0)
    assert "theta_y_urad" not in rows and "x_um" in rows
    for k, z in enumerate((-0.08, -0.02)):
        moved = tuple(Actuator(a.name, (*a.position_m[:2], z) if a.name == "x2" else
                               a.position_m, a.direction) for a in base.actuators)
        _assert_row(rows, k, _direct(replace(base, actuators=moved), PointDrive("cog"),
                                     axis="theta_y", step=5e-5))


def test_a_cutoff_sweep_is_the_per_design_hybrids() -> None:
    base = example_stage()
    breaks = break_frequencies_hz(base)
    for name, drive_of in (
            ("cutoff", lambda c: HybridPointDrive(cutoff_hz=c)),
            ("cutoff_y", lambda c: HybridPointDrive(cutoff_hz=(breaks[0], c, breaks[2])))):
        spec = SixDofSweepSpec((parse_six_dof_axis(f"{name}=5:40:3"),), stage=base, test=TEST,
                               metrics=("y_um", "theta_y_urad", "theta_x_urad",
                                        "peak_actuator_force_n"))
        rows = spec.run_chunk(0)
        for k, c in enumerate((5.0, 22.5, 40.0)):
            expected = _direct(base, drive_of(c))
            _assert_row(rows, k, {m: expected[m] for m in (*spec.metrics, "stable")})
    # the hybrid's fixed cutoffs: the base drive's, others replaced one by one
    spec = SixDofSweepSpec((parse_six_dof_axis("cutoff_z=30:30:1"),), stage=base, test=TEST,
                           drive=HybridPointDrive(cutoff_hz=(12.0, 14.0, 60.0)))
    _assert_row(spec.run_chunk(0), 0,
                _direct(base, HybridPointDrive(cutoff_hz=(12.0, 14.0, 30.0))))


def test_a_lateral_cog_offset_couples_x_into_yaw_only_when_present() -> None:
    spec = SixDofSweepSpec((parse_six_dof_axis("cog_y=0:0.004:2"),),
                           stage=symmetric_stage(StageParameters()), test=TEST)
    rows = spec.run_chunk(0)
    pitch = rows["theta_y_urad"]
    assert rows["theta_z_urad"][0] < 1e-9 * pitch[0]  # symmetric: no yaw from an x step
    assert rows["theta_z_urad"][1] > 1e-3 * pitch[1]  # CoG 4 mm off in y: an x force yaws


def test_refused_designs_are_rows_and_pole_groups_share_a_loop() -> None:
    base = example_stage()
    stage = replace(base, cog_m=(*base.cog_m[:2], -0.05))
    spec = SixDofSweepSpec((parse_six_dof_axis("pole_hz=-10:30:3"),
                            parse_six_dof_axis("mass_kg=5.3:-1:2")), stage=stage, test=TEST)
    rows = spec.run_chunk(0)
    # pole -10 Hz: refused; a body of -1 kg: refused by the model
    assert rows["valid"].tolist() == [0.0, 0.0, 1.0, 0.0, 1.0, 0.0]
    assert np.isnan(rows["theta_y_urad"][[0, 1, 3, 5]]).all()
    _assert_row(rows, 2, _direct(stage, HybridPointDrive(), loop=LoopSettings(pole_hz=10.0)))
    _assert_row(rows, 4, _direct(stage, HybridPointDrive(), loop=LoopSettings(pole_hz=30.0)))


@pytest.mark.parametrize(("make", "words"), [
    (lambda: SixDofAxis("lfx", -0.05, 0.0, 3), ("--vary lfx: a 2-DOF axis", "cog_x")),
    (lambda: SixDofAxis("payload_kg", 0.0, 1.0, 2), ("--vary payload_kg: a 2-DOF axis",)),
    (lambda: SixDofAxis("L_g2", -0.05, 0.0, 2), ("--vary L_g2: a 2-DOF axis",)),
    (lambda: SixDofAxis("cog_w", 0.0, 1.0, 2), ("--vary cog_w: unknown axis", "actuator.NAME")),
    (lambda: SixDofSweepSpec((parse_six_dof_axis("actuator.q9.z=0:1:2"),)),
     ("--vary actuator.q9.z", "no actuator 'q9'", "x1, x2")),
    (lambda: SixDofSweepSpec((parse_six_dof_axis("cutoff=5:9:2"),), drive=PointDrive("cog")),
     ("--vary cutoff: a cutoff needs the hybrid drive", "CoG")),
    (lambda: SixDofSweepSpec((parse_six_dof_axis("cutoff=5:9:2"),
                              parse_six_dof_axis("cutoff_x=5:9:2"))), ("--vary cutoff_x",)),
    (lambda: SixDofSweepSpec((parse_six_dof_axis("cog_x=0:1:2"),), axis="pitch"),
     ("--axis 'pitch'", "theta_y")),
    (lambda: SixDofSweepSpec((parse_six_dof_axis("cog_x=0:1:2"),), metrics=("peak_f_x1_n",)),
     ("--metric peak_f_x1_n", "theta_y_urad")),
    (lambda: SixDofSweepSpec((parse_axis("cutoff=5:9:2"),)), None),  # a 2-DOF Axis: fine
])
def test_bad_axes_are_refused_in_one_line(make: Any, words: tuple[str, ...] | None) -> None:
    if words is None:
        make()
        return
    with pytest.raises(InputError) as err:
        make()
    text = str(err.value)
    assert "\n" not in text
    for word in words:
        assert word in text, (word, text)


def test_run_sweep_resumes_a_six_dof_sweep(tmp_path: Path) -> None:
    spec = SixDofSweepSpec((parse_six_dof_axis("cog_z=-0.06:-0.04:3"),), test=TEST,
                           metrics=("theta_y_urad",), chunk_size=1)
    whole = run_sweep(spec, tmp_path / "whole.parquet")
    assert (whole.designs, whole.chunks_computed) == (3, 3)

    def stop(done: int, total: int) -> None:
        if done == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(spec, tmp_path / "cut.parquet", progress=stop)
    with pytest.raises(InputError, match="interrupted sweep"):
        run_sweep(spec, tmp_path / "cut.parquet")
    other = replace(spec, axis="y")
    with pytest.raises(InputError, match="different sweep"):
        run_sweep(other, tmp_path / "cut.parquet", resume=True)
    resumed = run_sweep(spec, tmp_path / "cut.parquet", resume=True)
    assert (resumed.chunks_reused, resumed.chunks_computed) == (2, 1)
    a, b = read_table(tmp_path / "whole.parquet"), read_table(tmp_path / "cut.parquet")
    assert list(a) == ["design", "cog_z", "valid", "stable", "theta_y_urad"] == list(b)
    for name in a:
        assert np.array_equal(a[name], b[name]), name


def test_two_workers_give_the_serial_rows(tmp_path: Path) -> None:
    spec = SixDofSweepSpec((parse_six_dof_axis("actuator.z1.x=0.06:0.1:2"),), test=TEST,
                           chunk_size=1)
    run_sweep(spec, tmp_path / "two.csv", fmt="csv", jobs=2)
    rows, serial = read_table(tmp_path / "two.csv"), spec.run_chunk(1)
    assert rows["design"].tolist() == [0, 1]
    for name, _ in spec.part_schema():
        np.testing.assert_allclose(rows[name][1], serial[name][0], rtol=1e-15, err_msg=name)


@pytest.fixture
def six(tmp_path: Path) -> Path:
    path = tmp_path / "six.toml"
    path.write_text(rigid_stage_text(example_stage()))
    return path


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_the_cli_writes_the_table(six: Path, tmp_path: Path, suffix: str,
                                  capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / f"s{suffix}"
    code, _, err = run(capsys, "sweep", "--stage", str(six), "--vary", "cog_y=-0.002:0.002:2",
                       "--vary", "cutoff_x=10:20:2", "--axis", "theta_x", "--step-urad", "50",
                       "--drive", "hybrid", "--duration", "0.05", "--out", str(out), "--json")
    assert code == 0, err
    table = read_table(out)
    stage = example_stage()
    assert list(table) == ["design", "cog_y", "cutoff_x", "valid", "stable",
                           *metric_names(stage, "theta_x")]
    k = 3  # cog_y 2 mm, cutoff_x 20 Hz
    moved = replace(stage, cog_m=(stage.cog_m[0], 0.002, stage.cog_m[2]))
    drive = HybridPointDrive(cutoff_hz=(20.0, *break_frequencies_hz(moved)[1:]))
    _assert_row({n: np.asarray(v, dtype=float) for n, v in table.items()}, k,
                _direct(moved, drive, axis="theta_x", step=50e-6))


@pytest.mark.parametrize(("argv", "words"), [
    (("--vary", "lfx=-0.05:0:3"), ("--vary lfx: a 2-DOF axis",)),
    (("--vary", "K_y=1:2:2"), ("--vary K_y: a 2-DOF axis",)),
    (("--vary", "actuator.w1.z=0:0.01:2"), ("no actuator 'w1'", "x1")),
    (("--vary", "cog_x=0:0.01:2", "--axis", "yaw"), ("--axis", "'yaw'", "theta_z")),
    (("--vary", "cog_x=0:0.01:2", "--axis", "theta_y", "--step-um", "5"),
     ("--step-um", "--step-urad")),
    (("--vary", "cog_x=0:0.01:2", "--payload-height", "0.1"), ("--payload-height",)),
    (("--vary", "cutoff=5:30:2", "--drive", "cog"), ("--vary cutoff", "hybrid")),
    (("--vary", "cog_x=0:0.01:2", "--metric", "peak_theta_error_urad"),
     ("--metric peak_theta_error_urad",)),
    (("--vary", "cog_x=0:0.01:2", "--lfx", "-0.03"), ("--lfx",)),
])
def test_the_cli_refuses_bad_input_in_one_line(six: Path, tmp_path: Path, argv: tuple[str, ...],
                                               words: tuple[str, ...],
                                               capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "sweep", "--stage", str(six), *argv, "--out",
                         str(tmp_path / "s.csv"))
    assert_one_line_error(code, out, err, *words)
    assert not (tmp_path / "s.csv").exists()


def test_the_two_dof_sweep_takes_no_six_dof_options(tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    for extra in (("--axis", "theta_y"), ("--step-urad", "5"), ("--point", "0,0,0")):
        code, out, err = run(capsys, "sweep", "--vary", "cutoff=5:30:2", *extra, "--out",
                             str(tmp_path / "s.csv"))
        assert_one_line_error(code, out, err, extra[0])
    with pytest.raises(InputError, match="--vary cog_x: unknown axis"):
        SweepSpec((parse_axis("cog_x=0:1:2"),))


def test_the_readme_example_runs_as_printed(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    import re
    import shlex

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    section = re.search(r"^## The whole stage \(6-DOF\)\n(.*?)^## ", readme, re.S | re.M)
    assert section
    block = re.search(r"```sh\n(.*?)```", section.group(1), re.S)
    assert block and "sweep --stage six.toml" in block.group(1)
    monkeypatch.chdir(tmp_path)
    for line in block.group(1).strip().splitlines():
        code, _, err = run(capsys, *shlex.split(line)[1:])
        assert code == 0, (line, err)
    table = read_table(tmp_path / "six_sweep.csv")
    assert table["design"].size == 9 and table["stable"].tolist() == [1] * 9
    assert {"theta_y_urad", "peak_force_x1_n", "peak_actuator_force_n"} <= set(table)
