"""--resume trusts no part blindly: a damaged, forged, foreign or other-version part is
recomputed (one line saying why), and the table is byte for byte the clean run's."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import stagedecouple
from stagedecouple.cli.app import main
from stagedecouple.loop.settings import StepTest
from stagedecouple.studies.sweep import (
    RECORDS_NAME,
    SweepSpec,
    parse_axis,
    parts_folder,
    run_sweep,
)

SPEC = SweepSpec((parse_axis("cutoff=4:60:6"), parse_axis("pole_hz=15:25:4")),
                 metrics=("peak_theta_error_urad", "peak_motor_force_n"), chunk_size=4,
                 test=StepTest(duration_s=0.05))
"""24 designs in 6 chunks."""

STOP_AFTER = 4
"""Chunks an interrupted run finishes."""


@pytest.fixture(scope="module")
def clean(tmp_path_factory: pytest.TempPathFactory) -> dict[str, bytes]:
    """The tables of an uninterrupted run, as bytes."""
    folder = tmp_path_factory.mktemp("clean")
    run_sweep(SPEC, folder / "s.parquet")
    run_sweep(SPEC, folder / "s.csv", fmt="csv")
    return {fmt: (folder / f"s.{fmt}").read_bytes() for fmt in ("parquet", "csv")}


def interrupted(out: Path) -> Path:
    """Run the sweep into ``out`` and interrupt it after :data:`STOP_AFTER` chunks."""

    def progress(done: int, total: int) -> None:
        if done == STOP_AFTER:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(SPEC, out, progress=progress)
    parts = parts_folder(out)
    assert len(list(parts.glob("chunk-*.parquet"))) == STOP_AFTER and not out.exists()
    return parts


def part(parts: Path, chunk: int) -> Path:
    return parts / f"chunk-{chunk:07d}.parquet"


def records(parts: Path) -> list[dict[str, object]]:
    return [json.loads(line) for line in (parts / RECORDS_NAME).read_text().splitlines()]


def rewrite_record(parts: Path, chunk: int, **changes: object) -> None:
    """Change the record of ``chunk`` (what a forger who knew of the records would do)."""
    lines = [({**r, **changes} if r["chunk"] == chunk else r) for r in records(parts)]
    (parts / RECORDS_NAME).write_text("".join(json.dumps(r) + "\n" for r in lines))


def record_as_is(parts: Path, chunk: int) -> None:
    """Give the part's record the sha256 of the part as it is now."""
    import hashlib

    rewrite_record(parts, chunk, sha256=hashlib.sha256(part(parts, chunk).read_bytes())
                   .hexdigest())


def forge_metric(parts: Path) -> None:  # a valid part of this sweep, one number changed
    table = pq.read_table(part(parts, 1))
    i = table.column_names.index("peak_theta_error_urad")
    values = table.column(i).to_pylist()
    values[0] = 0.001
    pq.write_table(table.set_column(i, "peak_theta_error_urad", pa.array(values)), part(parts, 1))


def truncate(parts: Path) -> None:  # a power cut in the middle of a write
    data = part(parts, 1).read_bytes()
    part(parts, 1).write_bytes(data[: len(data) // 2])


def empty(parts: Path) -> None:
    part(parts, 1).write_bytes(b"")


def wrong_schema(parts: Path) -> None:  # a part of another sweep, recorded as this one's
    table = pq.read_table(part(parts, 1)).drop_columns(["peak_motor_force_n"])
    pq.write_table(table, part(parts, 1))
    record_as_is(parts, 1)


def one_row(parts: Path) -> None:  # the field test's 1-row part, recorded as this one's
    pq.write_table(pq.read_table(part(parts, 1)).slice(0, 1), part(parts, 1))
    record_as_is(parts, 1)


def other_designs(parts: Path) -> None:  # chunk 2's rows under chunk 1's name
    part(parts, 1).write_bytes(part(parts, 2).read_bytes())
    record_as_is(parts, 1)


def other_version_part(parts: Path) -> None:
    rewrite_record(parts, 1, version="0.0.1")


def no_record(parts: Path) -> None:  # cut off between the part's rename and its record
    (parts / RECORDS_NAME).write_text("".join(json.dumps(r) + "\n" for r in records(parts)
                                              if r["chunk"] != 1))


def torn_record(parts: Path) -> None:  # the power cut landed in the last record's line
    text = (parts / RECORDS_NAME).read_text()
    lines = text.splitlines(keepends=True)
    (parts / RECORDS_NAME).write_text("".join(lines[:-1]) + lines[-1][: len(lines[-1]) // 2])


DAMAGES: dict[str, tuple[Callable[[Path], None], str]] = {
    "forged": (forge_metric, "sha256 differs"),
    "truncated": (truncate, "not a readable Parquet file"),
    "empty": (empty, "not a readable Parquet file"),
    "wrong-schema": (wrong_schema, "columns"),
    "one-row": (one_row, "holds 1 rows, chunk 1 has 4"),
    "other-designs": (other_designs, "holds designs 8..11, chunk 1 is designs 4..7"),
    "other-version": (other_version_part, "written by stagedecouple 0.0.1"),
    "no-record": (no_record, "no record"),
}


@pytest.mark.parametrize("name", list(DAMAGES))
def test_a_bad_part_is_recomputed_to_the_clean_table(
    tmp_path: Path, clean: dict[str, bytes], name: str
) -> None:
    damage, reason = DAMAGES[name]
    out = tmp_path / "s.parquet"
    parts = interrupted(out)
    damage(parts)
    lines: list[str] = []
    result = run_sweep(SPEC, out, resume=True, notice=lines.append)
    assert len(lines) == 1 and reason in lines[0] and "chunk-0000001.parquet" in lines[0]
    assert (result.chunks_reused, result.chunks_computed) == (STOP_AFTER - 1, 3)
    assert out.read_bytes() == clean["parquet"]
    assert not parts.exists()


def test_a_torn_record_is_no_record_and_the_next_starts_on_its_own_line(
    tmp_path: Path, clean: dict[str, bytes]
) -> None:
    out = tmp_path / "s.csv"

    def progress(done: int, total: int) -> None:
        if done == STOP_AFTER:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(SPEC, out, fmt="csv", progress=progress)
    parts = parts_folder(out)
    torn = records(parts)[-1]["chunk"]
    torn_record(parts)

    def stop_again(done: int, total: int) -> None:  # interrupted again, the torn one redone
        if done == STOP_AFTER:
            raise KeyboardInterrupt

    lines: list[str] = []
    with pytest.raises(KeyboardInterrupt):
        run_sweep(SPEC, out, fmt="csv", resume=True, progress=stop_again, notice=lines.append)
    assert len(lines) == 1 and "no record" in lines[0] and f"{torn:07d}" in lines[0]
    *_, fragment, last = (parts / RECORDS_NAME).read_text().splitlines()
    assert json.loads(last)["chunk"] == torn  # recomputed and recorded on a line of its own
    assert fragment.startswith('{"chunk": ') and not fragment.endswith("}")
    lines.clear()
    result = run_sweep(SPEC, out, fmt="csv", resume=True, notice=lines.append)
    assert lines == [] and result.chunks_reused == STOP_AFTER
    assert out.read_bytes() == clean["csv"]


def test_parts_of_another_version_are_all_recomputed(
    tmp_path: Path, clean: dict[str, bytes], monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "s.parquet"
    with monkeypatch.context() as patch:
        patch.setattr(stagedecouple, "__version__", "0.0.1")
        parts = interrupted(out)
    assert json.loads((parts / "spec.json").read_text())["stagedecouple_version"] == "0.0.1"
    lines: list[str] = []
    result = run_sweep(SPEC, out, resume=True, notice=lines.append)
    assert len(lines) == 1 and "stagedecouple 0.0.1" in lines[0] and "all of them" in lines[0]
    assert (result.chunks_reused, result.chunks_computed) == (0, SPEC.n_chunks)
    assert out.read_bytes() == clean["parquet"]


def test_good_parts_are_reused_silently(tmp_path: Path, clean: dict[str, bytes]) -> None:
    out = tmp_path / "s.parquet"
    interrupted(out)
    lines: list[str] = []
    result = run_sweep(SPEC, out, resume=True, notice=lines.append)
    assert lines == [] and (result.chunks_reused, result.chunks_computed) == (STOP_AFTER, 2)
    assert out.read_bytes() == clean["parquet"]


def test_the_cli_says_one_line_a_bad_part_and_finishes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["sweep", "--vary", "cutoff=4:60:6", "--vary", "pole_hz=15:25:4", "--metric",
            "peak_theta_error_urad", "peak_motor_force_n", "--chunk", "4", "--duration", "0.05"]
    main([*argv, "--out", str(tmp_path / "clean.parquet")])
    out = tmp_path / "s.parquet"
    interrupted(out)
    empty(parts_folder(out))
    truncated = part(parts_folder(out), 2)
    truncated.write_bytes(truncated.read_bytes()[:100])
    capsys.readouterr()
    main([*argv, "--out", str(out), "--resume"])
    err = capsys.readouterr().err
    notices = [line for line in err.splitlines() if line.startswith("--resume:")]
    assert len(notices) == 2 and all("not a readable Parquet file" in n for n in notices)
    assert "Traceback" not in err and "(2 chunks found done)" in err
    assert out.read_bytes() == (tmp_path / "clean.parquet").read_bytes()


def test_parts_of_a_version_before_records_are_all_recomputed(
    tmp_path: Path, clean: dict[str, bytes]
) -> None:
    out = tmp_path / "s.parquet"
    parts = interrupted(out)
    (parts / "spec.json").write_text(SPEC.to_json())  # as the spec was stored before 25
    (parts / RECORDS_NAME).unlink()
    lines: list[str] = []
    result = run_sweep(SPEC, out, resume=True, notice=lines.append)
    assert len(lines) == 1 and "a version that kept none" in lines[0]
    assert result.chunks_reused == 0 and out.read_bytes() == clean["parquet"]
