"""Sweeps: the same table whatever the backend and chunking; resumable; bad rows are rows."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from stagedecouple.cli.app import main
from stagedecouple.drive.drives import Hybrid
from stagedecouple.io.manifest import write_manifest
from stagedecouple.loop.batch import designs_from, evaluate
from stagedecouple.loop.settings import LoopSettings, StepTest
from stagedecouple.model.parameters import StageParameters, with_payload
from stagedecouple.studies.sweep import (
    PARTS_MANIFEST,
    SweepSpec,
    parse_axis,
    parts_folder,
    read_table,
    run_chunk,
    run_sweep,
)

SPEC = SweepSpec(
    (parse_axis("cutoff=4:60:6"), parse_axis("payload_kg=0:1.5:4")),
    metrics=("peak_theta_error_urad", "peak_motor_force_n", "peak_g21_rad_per_n"),
    payload_height_m=0.03, chunk_size=5, test=StepTest(duration_s=0.2),
)


def tables_equal(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> bool:
    return sorted(a) == sorted(b) and all(np.array_equal(a[k], b[k], equal_nan=True) for k in a)


@pytest.fixture(scope="module")
def serial_table(tmp_path_factory: pytest.TempPathFactory) -> dict[str, np.ndarray]:
    out = tmp_path_factory.mktemp("serial") / "s.parquet"
    run_sweep(SPEC, out)
    return read_table(out)


def test_rows_are_the_designs_in_grid_order(serial_table: dict[str, np.ndarray]) -> None:
    assert serial_table["design"].tolist() == list(range(SPEC.size))
    cutoff, payload = np.meshgrid(np.linspace(4, 60, 6), np.linspace(0, 1.5, 4), indexing="ij")
    assert np.allclose(serial_table["cutoff"], cutoff.ravel())
    assert np.allclose(serial_table["payload_kg"], payload.ravel())


def test_a_row_equals_its_design_evaluated_alone(serial_table: dict[str, np.ndarray]) -> None:
    for i in (0, 7, 23):
        stage = with_payload(StageParameters(), float(serial_table["payload_kg"][i]), 0.03)
        drive = Hybrid(low=0.0, high="cog", cutoff_hz=float(serial_table["cutoff"][i]))
        alone = evaluate(designs_from([stage], [drive], pole_hz=20.0), metrics=SPEC.metrics,
                         test=StepTest(duration_s=0.2))
        for name in SPEC.metrics:
            assert serial_table[name][i] == pytest.approx(alone[name][0], rel=1e-12)


def test_chunking_does_not_change_the_table(tmp_path: Path,
                                            serial_table: dict[str, np.ndarray]) -> None:
    other = SweepSpec(SPEC.axes, metrics=SPEC.metrics, payload_height_m=0.03, chunk_size=7,
                      test=StepTest(duration_s=0.2))
    run_sweep(other, tmp_path / "c.parquet")
    assert tables_equal(read_table(tmp_path / "c.parquet"), serial_table)


def test_the_pool_gives_the_same_table(tmp_path: Path, serial_table: dict[str, np.ndarray]) -> None:
    run_sweep(SPEC, tmp_path / "j.parquet", jobs=2)
    assert tables_equal(read_table(tmp_path / "j.parquet"), serial_table)


def test_local_cluster_gives_the_same_table(tmp_path: Path,
                                            serial_table: dict[str, np.ndarray]) -> None:
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        run_sweep(SPEC, tmp_path / "d.parquet", scheduler=cluster.scheduler_address)
    assert tables_equal(read_table(tmp_path / "d.parquet"), serial_table)
    assert not parts_folder(tmp_path / "d.parquet").exists()


def test_csv_holds_the_same_numbers(tmp_path: Path, serial_table: dict[str, np.ndarray]) -> None:
    run_sweep(SPEC, tmp_path / "s.csv", fmt="csv")
    table = read_table(tmp_path / "s.csv")
    for k in serial_table:
        assert np.allclose(table[k], serial_table[k], rtol=1e-15, equal_nan=True)


def test_unphysical_and_unstable_designs_are_rows(tmp_path: Path) -> None:
    # a CoG above the CoR on a soft pitch spring: statically unstable for K_y < 2.6 N·m/rad;
    # and poles too fast for a 1 kHz loop
    spec = SweepSpec((parse_axis("K_y=1:5:5"), parse_axis("pole_hz=20:400:2")),
                     stage=StageParameters(L_g2=0.05), loop=LoopSettings(sample_rate_hz=1e3),
                     test=StepTest(duration_s=0.1))
    rows = run_chunk(spec, 0)
    pitch = rows["K_y"] - 5.3 * 9.80665 * 0.05
    assert np.array_equal(rows["valid"] > 0, pitch > 0)
    assert (rows["valid"] == 0).any() and (rows["valid"] == 1).any()
    assert np.all(np.isnan(rows["peak_theta_error_urad"][rows["valid"] == 0]))
    unstable = (rows["valid"] == 1) & (rows["stable"] == 0)
    assert unstable.any()
    assert np.all(np.isnan(rows["peak_theta_error_urad"][unstable]))
    good = (rows["valid"] == 1) & (rows["stable"] == 1)
    assert np.all(np.isfinite(rows["peak_theta_error_urad"][good]))


def test_an_existing_sweep_is_not_overwritten_or_mixed(tmp_path: Path) -> None:
    out = tmp_path / "s.parquet"
    spec = SweepSpec((parse_axis("cutoff=5:20:2"),), test=StepTest(duration_s=0.1))
    run_sweep(spec, out)
    with pytest.raises(ValueError, match="exists; use --force"):
        run_sweep(spec, out)
    parts = parts_folder(tmp_path / "t.parquet")
    parts.mkdir()
    write_manifest(parts, PARTS_MANIFEST)  # the parts of another sweep of this toolkit
    (parts / "spec.json").write_text("{}")
    with pytest.raises(ValueError, match="different sweep"):
        run_sweep(spec, tmp_path / "t.parquet", resume=True)
    with pytest.raises(ValueError, match="interrupted sweep"):
        run_sweep(spec, tmp_path / "t.parquet")


def test_killed_sweep_resumes_to_the_same_table(tmp_path: Path) -> None:
    args = ["sweep", "--vary", "cutoff=2:80:40", "--vary", "pole_hz=15:25:30", "--chunk", "20",
            "--duration", "0.3"]
    full = tmp_path / "full.parquet"
    main([*args, "--out", str(full)])
    out = tmp_path / "resumed.parquet"
    parts = parts_folder(out)
    proc = subprocess.Popen([sys.executable, "-m", "stagedecouple", *args, "--out", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(list(parts.glob("chunk-*.parquet"))) < 5:
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done = len(list(parts.glob("chunk-*.parquet")))
    assert 5 <= done < 60, "the sweep must really have been interrupted"
    assert not out.exists()
    with pytest.raises(SystemExit) as exit_info:
        main([*args, "--out", str(out)])  # without --resume: refused
    assert exit_info.value.code == 2
    main([*args, "--out", str(out), "--resume"])
    assert tables_equal(read_table(out), read_table(full))
    assert not parts.exists()


@pytest.mark.parametrize("argv, message", [
    (["--vary", "foo=1:2:3"], "unknown axis"),
    (["--vary", "cutoff=1:2"], "NAME=START:STOP:COUNT"),
    (["--vary", "cutoff=a:2:3"], "must be numbers"),
    (["--vary", "lfx=-0.05:0:3", "--drive", "hybrid"], "does not apply"),
    (["--vary", "cutoff=5:20:2", "--metric", "nonsense"], "unknown metric"),
    (["--vary", "cutoff=5:20:2", "--jobs", "0"], "--jobs"),
    (["--vary", "cutoff=5:20:2", "--drive", "cor", "--filter-order", "2"], "--filter-order"),
    (["--vary", "cutoff=5:20:2", "--vary", "pole_hz=10:20:2", "--vary", "pole_hz=10:30:2"],
     "--vary pole_hz: an axis is given twice"),
])
def test_bad_sweeps_are_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str], message: str
) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(["sweep", *argv, "--out", str(tmp_path / "x.parquet")])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_cli_plot_and_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "p.parquet"
    main(["sweep", "--vary", "cutoff=5:40:4", "--vary", "high=-0.06:-0.04:3", "--out", str(out),
          "--metric", "peak_theta_error_urad", "peak_motor_force_n", "--plot", "peak_motor_force_n",
          "--json"])
    assert (tmp_path / "p_peak_motor_force_n.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert '"designs": 12' in capsys.readouterr().out
    assert sorted(read_table(out)) == ["cutoff", "design", "high", "peak_motor_force_n",
                                       "peak_theta_error_urad", "stable", "valid"]
