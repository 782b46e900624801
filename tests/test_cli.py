"""Tests of the ``stagedecouple`` command line (stagedecouple.cli.app).

Most tests call :func:`stagedecouple.cli.app.main` in-process and read its output
with ``capsys``; a few run the real program (``python -m stagedecouple`` and
the installed console script) to prove that no traceback reaches the user.
The numbers printed are checked against the library functions behind them.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from conftest import SECOND_STAGE
from stagedecouple.cli import app as cli
from stagedecouple.cli import model as cli_model
from stagedecouple.drive.drives import parse_drive, ratio_for_height
from stagedecouple.io.manifest import MANIFEST_NAME
from stagedecouple.loop.closed import closed_loop
from stagedecouple.loop.frequency import drive_frequency_response
from stagedecouple.loop.settings import CONTINUOUS
from stagedecouple.loop.timeresp import loop_step_response
from stagedecouple.model.parameters import StageParameters, parameter_names, save_stage
from stagedecouple.model.plant import break_frequency_hz

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
GIJ = ("g11", "g12", "g21", "g22")
STEP_KEYS = {
    "peak_theta_error_urad",
    "x_final_um",
    "x_overshoot_percent",
    "settling_time_s",
    "peak_force_n",
    "stable",
}
COMMANDS = ("params", "frf", "bode", "step", "reproduce", "measure", "identify", "tune", "scan",
            "export", "excitation", "estimate", "adapt", "explore",
            "robust", "optimize", "sweep")


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    """``main(argv)`` in-process: (exit code, stdout, stderr).

    Anything but a normal return or :class:`SystemExit` propagates, so a test
    fails on an exception the command line let through (a traceback for the user).
    """
    try:
        cli.main(list(argv))
    except SystemExit as exc:
        code = exc.code
    else:
        code = 0
    out, err = capsys.readouterr()
    if code is None:
        code = 0
    assert isinstance(code, int), f"exit code {code!r} is not an integer"
    return code, out, err


def run_json(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[dict, str]:
    code, out, err = run(capsys, *argv, "--json")
    assert code == 0, err
    return json.loads(out), err


def assert_one_line_error(code: int, out: str, err: str, *words: str) -> None:
    """Exit 2, nothing on stdout, exactly one line on stderr that names the problem."""
    assert code == 2, (code, out, err)
    assert out == ""
    lines = err.splitlines()
    assert len(lines) == 1, err
    line = lines[0]
    assert line.startswith("stagedecouple: error: "), line
    assert "Traceback" not in err
    for word in words:
        assert word in line, (word, line)


def stage_toml(path: Path, **edits: object) -> Path:
    """A stage file of Table I with some entries changed.

    An edit ``None`` drops the key; a string is written as a raw TOML value;
    anything else with ``repr``.
    """
    values: dict[str, object] = dict(StageParameters().to_dict())
    lines = ["[stage]"]
    for key, value in {**values, **edits}.items():
        if value is None:
            continue
        lines.append(f"{key} = {value if isinstance(value, str) else repr(value)}")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def frf_expected(params: StageParameters, freqs: list[float], **drive: object) -> dict:
    data = drive_frequency_response(params, [parse_drive(**drive)], freqs).to_dict()  # type: ignore[arg-type]
    data.pop("label")
    return data


def program_env() -> dict[str, str]:
    env = dict(os.environ)
    env.setdefault("MPLBACKEND", "Agg")
    return env


# --------------------------------------------------------------------------- params


def test_params_json_has_every_parameter_and_the_derived_values(
    capsys: pytest.CaptureFixture[str],
) -> None:
    data, err = run_json(capsys, "params")
    p = StageParameters()
    assert err == ""
    assert set(data) >= {*parameter_names(), "a_cor", "a_cog", "break_frequency_hz"}
    for key in parameter_names():
        assert data[key] == getattr(p, key), key
    assert data["a_cor"] == pytest.approx(ratio_for_height(p, 0.0), rel=1e-12)
    assert data["a_cog"] == pytest.approx(ratio_for_height(p, p.L_g2), rel=1e-12)
    assert data["break_frequency_hz"] == pytest.approx(break_frequency_hz(p), rel=1e-12)
    if "pitch_stiffness" in data:
        assert data["pitch_stiffness"] == pytest.approx(p.pitch_stiffness, rel=1e-12)
    # the paper's numbers: a = 0.7879 for the CoR, 0.2727 for the CoG, break at 13.44 Hz
    assert round(data["a_cor"], 4) == 0.7879
    assert round(data["a_cog"], 4) == 0.2727
    assert round(data["break_frequency_hz"], 2) == 13.44


def test_params_with_a_stage_file_shows_that_stage(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    path = tmp_path / "second.toml"
    save_stage(SECOND_STAGE, path)
    data, _ = run_json(capsys, "params", "--stage", str(path))
    table1, _ = run_json(capsys, "params")
    for key in parameter_names():
        assert data[key] == getattr(SECOND_STAGE, key), key
    assert data["a_cor"] == pytest.approx(ratio_for_height(SECOND_STAGE, 0.0), rel=1e-12)
    assert data["a_cog"] == pytest.approx(
        ratio_for_height(SECOND_STAGE, SECOND_STAGE.L_g2), rel=1e-12
    )
    assert data["break_frequency_hz"] == pytest.approx(break_frequency_hz(SECOND_STAGE), rel=1e-12)
    for key in ("M_x2", "L_g2", "a_cor", "a_cog", "break_frequency_hz"):
        assert data[key] != pytest.approx(table1[key], rel=1e-3), key


@pytest.mark.parametrize("params", [StageParameters(), SECOND_STAGE], ids=["table1", "second"])
def test_params_table_lists_every_value(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, params: StageParameters
) -> None:
    path = tmp_path / "stage.toml"
    save_stage(params, path)
    code, out, err = run(capsys, "params", "--stage", str(path))
    assert code == 0, err
    table = {line.split()[0]: float(line.split()[1]) for line in out.splitlines()}
    want = {
        **params.to_dict(),
        "a_cor": ratio_for_height(params, 0.0),
        "a_cog": ratio_for_height(params, params.L_g2),
        "break_frequency_hz": break_frequency_hz(params),
    }
    for key, value in want.items():
        assert table[key] == pytest.approx(value, rel=1e-5), key  # printed with 6 digits


def test_params_shows_a_stage_with_the_cog_at_the_cor(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    path = stage_toml(tmp_path / "cog_at_cor.toml", L_g2=0.0)
    code, out, err = run(capsys, "params", "--stage", str(path), "--json")
    assert code == 0, err
    assert json.loads(out.replace("NaN", "null"))["L_g2"] == 0.0


# --------------------------------------------------------------------------- frf


FRF_DRIVES: list[tuple[list[str], dict[str, object]]] = [
    (["--drive", "cor"], {"name": "cor"}),
    (["--drive", "cog"], {"name": "cog"}),
    (["--drive", "hybrid"], {"name": "hybrid"}),
    (["--drive", "HYBRID", "--cutoff", "16"], {"name": "hybrid", "cutoff_hz": 16.0}),
    (["--drive", "hybrid", "--form", "c"], {"name": "hybrid", "form": "c"}),
    (["--lfx", "-0.033"], {"height": -0.033}),
    (["--lfx", "0"], {"height": 0.0}),
]


@pytest.mark.parametrize(("argv", "drive"), FRF_DRIVES, ids=[" ".join(a) for a, _ in FRF_DRIVES])
def test_frf_json_equals_the_library(
    capsys: pytest.CaptureFixture[str], argv: list[str], drive: dict[str, object]
) -> None:
    data, _ = run_json(capsys, "frf", *argv, "--freq", "1", "10", "100")
    assert list(data) == ["frequency_hz", *GIJ]
    assert data["frequency_hz"] == [1.0, 10.0, 100.0]
    for name in GIJ:
        assert set(data[name]) == {"magnitude", "phase_deg"}, name
        assert len(data[name]["magnitude"]) == len(data[name]["phase_deg"]) == 3
    assert data == frf_expected(StageParameters(), [1.0, 10.0, 100.0], **drive)


def test_frf_several_values_after_one_flag_equal_repeated_flags(
    capsys: pytest.CaptureFixture[str],
) -> None:
    one_flag, _ = run_json(capsys, "frf", "--drive", "hybrid", "--freq", "1", "10", "100")
    repeated, _ = run_json(
        capsys, "frf", "--drive", "hybrid", "--freq", "1", "--freq", "10", "--freq", "100"
    )
    mixed, _ = run_json(capsys, "frf", "--freq", "1", "10", "--drive", "hybrid", "--freq", "100")
    assert one_flag == repeated == mixed
    assert one_flag["frequency_hz"] == [1.0, 10.0, 100.0]
    two, _ = run_json(capsys, "frf", "--drive", "cor", "--freq", "1", "--freq", "10")
    assert two["frequency_hz"] == [1.0, 10.0]
    assert two == frf_expected(StageParameters(), [1.0, 10.0], name="cor")


def test_frf_the_cutoff_changes_the_hybrid(capsys: pytest.CaptureFixture[str]) -> None:
    default, _ = run_json(capsys, "frf", "--drive", "hybrid", "--freq", "10")
    at_16, _ = run_json(capsys, "frf", "--drive", "hybrid", "--cutoff", "16", "--freq", "10")
    at_break, _ = run_json(
        capsys,
        "frf",
        "--drive",
        "hybrid",
        "--cutoff",
        repr(break_frequency_hz(StageParameters())),
        "--freq",
        "10",
    )
    assert default["g21"]["magnitude"] != at_16["g21"]["magnitude"]
    assert default["g21"]["magnitude"] == pytest.approx(at_break["g21"]["magnitude"], rel=1e-12)
    assert default["g12"] == at_16["g12"]  # τ_y does not go through the split


def test_frf_with_a_stage_file(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    path = tmp_path / "second.toml"
    save_stage(SECOND_STAGE, path)
    data, _ = run_json(
        capsys, "frf", "--stage", str(path), "--drive", "hybrid", "--freq", "3", "30"
    )
    assert data == frf_expected(SECOND_STAGE, [3.0, 30.0], name="hybrid")
    assert data != frf_expected(StageParameters(), [3.0, 30.0], name="hybrid")


def test_frf_table(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "frf", "--drive", "cog", "--freq", "1", "10", "100")
    assert code == 0, err
    lines = out.splitlines()
    assert lines[0].startswith("# CoG")
    assert lines[1].split()[0] == "frequency_hz"
    rows = [[float(v) for v in line.split()] for line in lines[2:]]
    assert [r[0] for r in rows] == [1.0, 10.0, 100.0]
    want = frf_expected(StageParameters(), [1.0, 10.0, 100.0], name="cog")
    for k, row in enumerate(rows):
        for j, name in enumerate(GIJ):
            assert row[1 + 2 * j] == pytest.approx(want[name]["magnitude"][k], rel=1e-4)
            assert row[2 + 2 * j] == pytest.approx(want[name]["phase_deg"][k], abs=0.01)


@pytest.mark.parametrize("lfx", ["0.05", "-0.1"])
def test_frf_notes_a_height_outside_the_motors(
    capsys: pytest.CaptureFixture[str], lfx: str
) -> None:
    data, err = run_json(capsys, "frf", "--lfx", lfx, "--freq", "10")
    p = StageParameters()
    a = ratio_for_height(p, float(lfx))
    assert not 0.0 <= a <= 1.0
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("note: ")
    assert f"a = {a:.4g}" in lines[0]
    assert "outside [0, 1]" in lines[0]
    assert data == frf_expected(p, [10.0], height=float(lfx))  # a note, not an error


@pytest.mark.parametrize(
    "argv", [["--lfx", "-0.033"], ["--lfx", "0.021"], ["--drive", "hybrid"], ["--drive", "cor"]]
)
def test_frf_no_note_inside_the_motors(capsys: pytest.CaptureFixture[str], argv: list[str]) -> None:
    _, err = run_json(capsys, "frf", *argv, "--freq", "10")
    assert err == ""


# --------------------------------------------------------------------------- bode


def test_bode_writes_figures_and_csvs(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    out_dir = tmp_path / "new" / "bode"  # created, parents too
    code, out, err = run(capsys, "bode", "--out", str(out_dir), "--cutoff", "16")
    assert code == 0, err
    names = ("fig6.png", "fig6.csv", "fig8.png", "fig8.csv")
    assert sorted(p.name for p in out_dir.iterdir()) == sorted([*names, MANIFEST_NAME])
    for name in names:
        data = (out_dir / name).read_bytes()
        if name.endswith(".png"):
            assert data.startswith(PNG_MAGIC)
        else:
            header = data.decode("utf-8").splitlines()[0]
            assert header.startswith("frequency_hz"), header
            assert len(data.decode("utf-8").splitlines()) > 10
    assert sorted(Path(line).name for line in out.splitlines()) == sorted(names)
    assert "fig6" in err and "fig8" in err


# --------------------------------------------------------------------------- step


def test_step_json_equals_the_library(capsys: pytest.CaptureFixture[str]) -> None:
    data, err = run_json(capsys, "step", "--drive", "hybrid")
    assert err == ""
    assert set(data) >= STEP_KEYS
    assert set(data["peak_force_n"]) == {"f_x1", "f_x2"}
    assert data["stable"] is True
    assert data["sampled"] is True
    assert data["sample_rate_hz"] == 10e3
    p = StageParameters()
    loop = closed_loop(p, parse_drive(name="hybrid"))
    want = loop_step_response(loop)
    for key, value in want.metrics.to_dict().items():
        assert data[key] == pytest.approx(value, rel=1e-9), key
    assert data["x_final_um"] == pytest.approx(100.0, rel=1e-3)
    assert 0.0 < data["peak_theta_error_urad"] < 50.0  # the hybrid's small error
    assert data["settling_time_s"] < 0.4
    assert data["peak_force_n"]["f_x1"] > 0.0 and data["peak_force_n"]["f_x2"] > 0.0


def test_step_continuous_and_sampled_differ_a_little(capsys: pytest.CaptureFixture[str]) -> None:
    sampled, _ = run_json(capsys, "step", "--drive", "cor")
    continuous, _ = run_json(capsys, "step", "--drive", "cor", "--continuous")
    assert sampled["sampled"] is True and continuous["sampled"] is False
    assert continuous["sample_rate_hz"] is None
    assert sampled["peak_theta_error_urad"] != continuous["peak_theta_error_urad"]
    assert sampled["peak_theta_error_urad"] == pytest.approx(
        continuous["peak_theta_error_urad"], rel=0.05
    )
    p = StageParameters()
    loop = closed_loop(p, parse_drive(name="cor"), loop=CONTINUOUS)
    want = loop_step_response(loop)
    assert continuous["peak_theta_error_urad"] == pytest.approx(
        want.metrics.peak_theta_error_urad, rel=1e-9
    )


def test_step_options_change_the_test(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    half, _ = run_json(capsys, "step", "--lfx", "-0.033", "--step-um", "50", "--duration", "0.3")
    full, _ = run_json(capsys, "step", "--lfx", "-0.033")
    assert half["x_final_um"] == pytest.approx(50.0, rel=1e-3)
    assert half["peak_theta_error_urad"] == pytest.approx(
        full["peak_theta_error_urad"] / 2, rel=1e-6
    )
    path = tmp_path / "second.toml"
    save_stage(SECOND_STAGE, path)
    other, _ = run_json(capsys, "step", "--lfx", "-0.033", "--stage", str(path))
    assert other["peak_theta_error_urad"] != pytest.approx(full["peak_theta_error_urad"], rel=1e-3)


def test_step_table(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "step", "--drive", "cog")
    assert code == 0, err
    table = {line.split()[0]: line.split(maxsplit=1)[1] for line in out.splitlines()}
    assert table["drive_label"] == "CoG"
    assert table["drive"] == "kind fixed, lfx_m -0.051"
    assert table["nominal_model"] == "suspended"
    assert table["stable"] == "True"
    assert "f_x1" in table["peak_force_n"] and "f_x2" in table["peak_force_n"]
    assert float(table["x_final_um"]) == pytest.approx(100.0, rel=1e-3)


def test_step_out_writes_png_and_csv(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    out_dir = tmp_path / "step"
    code, _, err = run(capsys, "step", "--drive", "hybrid", "--out", str(out_dir))
    assert code == 0, err
    assert sorted(p.name for p in out_dir.iterdir()) == [MANIFEST_NAME, "step.csv", "step.png"]
    assert (out_dir / "step.png").read_bytes().startswith(PNG_MAGIC)
    lines = (out_dir / "step.csv").read_text(encoding="utf-8").splitlines()
    header = lines[0].split(",")
    assert header[0] == "time_s"
    assert any(h.startswith("f_x1") for h in header) and any(h.startswith("f_x2") for h in header)
    assert len(lines) > 1000  # 0.4 s at 10 kHz
    assert "step.png" in err and "step.csv" in err


def test_step_unstable_loop_says_so_and_exits_1(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(
        capsys, "step", "--drive", "cor", "--pole-hz", "2000", "--sample-rate", "1000", "--json"
    )
    assert code == 1
    data = json.loads(out)
    assert data["stable"] is False
    assert data["peak_theta_error_urad"] is None
    assert err.startswith("warning: ")
    assert "unstable" in err.lower()
    assert "Traceback" not in err


# --------------------------------------------------------------------------- bad input


Case = Callable[[Path], list[str]]


def _file(**edits: object) -> Case:
    return lambda tmp: ["params", "--stage", str(stage_toml(tmp / "stage.toml", **edits))]


def _raw(text: str) -> Case:
    def make(tmp: Path) -> list[str]:
        path = tmp / "stage.toml"
        path.write_text(text, encoding="utf-8")
        return ["params", "--stage", str(path)]

    return make


def _argv(*argv: str) -> Case:
    return lambda tmp: list(argv)


def _existing_file(command: str, *argv: str) -> Case:
    def make(tmp: Path) -> list[str]:
        path = tmp / "afile"
        path.write_text("keep me", encoding="utf-8")
        return [command, "--out", str(path), *argv]

    return make


BAD_INPUT: dict[str, tuple[Case, tuple[str, ...]]] = {
    "missing stage file": (
        lambda tmp: ["params", "--stage", str(tmp / "nope.toml")],
        ("nope.toml", "not found"),
    ),
    "malformed TOML": (_raw("[stage\nM_x1 = 1\n"), ("stage.toml", "malformed TOML")),
    "malformed value": (_raw("[stage]\nM_x1 = = 1\n"), ("stage.toml", "malformed TOML")),
    "no [stage] table": (_raw("M_x1 = 1.0\n"), ("stage.toml", "M_x1")),
    "empty stage file": (_raw(""), ("stage.toml", "[stage]")),
    "stage is a folder": (lambda tmp: ["params", "--stage", str(tmp)], ("cannot read",)),
    "missing key": (_file(K_y=None), ("stage.toml", "missing key", "K_y")),
    "unknown key": (_file(M_x3=1.0), ("stage.toml", "unknown key", "M_x3", "M_x2")),
    "non-number": (_file(M_x2='"heavy"'), ("stage.toml", "M_x2", "number")),
    "boolean": (_file(C_y="true"), ("stage.toml", "C_y", "number")),
    "infinite": (_file(J_y="inf"), ("stage.toml", "J_y", "finite")),
    "zero mass": (_file(M_x2=0.0), ("stage.toml", "M_x2", "positive")),
    "negative mass": (_file(M_x1=-0.1), ("stage.toml", "M_x1", "positive")),
    "negative damping": (_file(C_y=-1.0), ("stage.toml", "C_y", "negative")),
    "motors at one height": (_file(L_fx1=-0.078), ("stage.toml", "L_fx1", "L_fx2")),
    "statically unstable pitch": (
        _file(L_g2=0.1, K_y=1.0),
        ("stage.toml", "statically unstable", "K_y"),
    ),
    "stage error in frf": (
        lambda tmp: [
            "frf",
            "--drive",
            "cor",
            "--freq",
            "1",
            "--stage",
            str(stage_toml(tmp / "stage.toml", C_x1=-1.0)),
        ],
        ("stage.toml", "C_x1"),
    ),
    "stage error in step": (
        lambda tmp: ["step", "--drive", "cor", "--stage", str(stage_toml(tmp / "s.toml", J_y=0.0))],
        ("s.toml", "J_y"),
    ),
    "stage error in bode": (
        lambda tmp: ["bode", "--out", str(tmp / "o"), "--stage", str(tmp / "none.toml")],
        ("none.toml",),
    ),
    "stage error in reproduce": (
        lambda tmp: ["reproduce", "--out", str(tmp / "o"), "--stage", str(tmp / "none.toml")],
        ("none.toml",),
    ),
    "both --drive and --lfx": (
        _argv("frf", "--drive", "cor", "--lfx", "0", "--freq", "1"),
        ("--drive", "--lfx"),
    ),
    "neither --drive nor --lfx": (_argv("frf", "--freq", "1"), ("--drive", "--lfx")),
    "neither, step": (_argv("step"), ("--drive", "--lfx")),
    "unknown drive": (_argv("frf", "--drive", "cop", "--freq", "1"), ("unknown drive", "cop")),
    "--cutoff with cor": (
        _argv("frf", "--drive", "cor", "--cutoff", "16", "--freq", "1"),
        ("--cutoff", "hybrid"),
    ),
    "--cutoff with --lfx": (_argv("step", "--lfx", "0", "--cutoff", "16"), ("--cutoff",)),
    "--cutoff 0": (_argv("frf", "--drive", "hybrid", "--cutoff", "0", "--freq", "1"), ("cutoff",)),
    "--lfx nan": (_argv("frf", "--lfx", "nan", "--freq", "1"), ("nan",)),
    "--freq 0": (_argv("frf", "--drive", "cor", "--freq", "0"), ("frequency", "positive")),
    "--freq -1": (_argv("frf", "--drive", "cor", "--freq", "-1"), ("frequency", "-1")),
    "--freq nan": (_argv("frf", "--drive", "cor", "--freq", "nan"), ("frequency", "nan")),
    "--freq inf among good": (
        _argv("frf", "--drive", "cor", "--freq", "1", "inf"),
        ("frequency", "inf"),
    ),
    "--freq abc": (_argv("frf", "--drive", "cor", "--freq", "abc"), ("--freq",)),
    "--freq without value": (_argv("frf", "--drive", "cor", "--freq"), ("--freq",)),
    "missing --freq": (_argv("frf", "--drive", "cor"), ("Missing option", "--freq")),
    "unknown option": (_argv("frf", "--drive", "cor", "--freq", "1", "--frequ", "2"), ("--frequ",)),
    "unknown option, params": (_argv("params", "--jsn"), ("--jsn",)),
    "unknown command": (_argv("reproduse"), ("reproduse",)),
    "--form x": (_argv("frf", "--drive", "hybrid", "--form", "x", "--freq", "1"), ("--form",)),
    "--form x, step": (_argv("step", "--drive", "hybrid", "--form", "x"), ("--form",)),
    "--pole-hz 0": (_argv("step", "--drive", "cor", "--pole-hz", "0"), ("--pole-hz",)),
    "--sample-rate 0": (_argv("step", "--drive", "cor", "--sample-rate", "0"), ("--sample-rate",)),
    "--duration -1": (_argv("step", "--drive", "cor", "--duration", "-1"), ("duration",)),
    "--step-um nan": (_argv("step", "--drive", "cor", "--step-um", "nan"), ("step",)),
    "--step-um abc": (_argv("step", "--drive", "cor", "--step-um", "abc"), ("--step-um",)),
    "bode --out file": (_existing_file("bode"), ("--out", "afile", "not a folder")),
    "step --out file": (_existing_file("step", "--drive", "cor"), ("--out", "afile", "folder")),
    "reproduce --out file": (_existing_file("reproduce"), ("--out", "afile", "folder")),
    "bode without --out": (_argv("bode"), ("--out",)),
}


@pytest.mark.parametrize("case", list(BAD_INPUT), ids=list(BAD_INPUT))
def test_bad_input_is_one_line_and_exit_2(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, case: str
) -> None:
    make, words = BAD_INPUT[case]
    argv = make(tmp_path)
    before = {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    code, out, err = run(capsys, *argv)
    assert_one_line_error(code, out, err, *words)
    after = {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    assert after == before  # nothing written, nothing replaced


@pytest.mark.parametrize(
    "argv", [["bode"], ["step", "--drive", "cor"], ["reproduce"]], ids=["bode", "step", "reproduce"]
)
def test_out_below_an_existing_file(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, argv: list[str]
) -> None:
    (tmp_path / "afile").write_text("x", encoding="utf-8")
    code, out, err = run(capsys, *argv, "--out", str(tmp_path / "afile" / "sub"))
    assert_one_line_error(code, out, err, "afile")


def test_numerical_failure_is_one_line(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    def fail(*args: object, **kwargs: object) -> None:
        raise np.linalg.LinAlgError("Singular matrix")

    monkeypatch.setattr(cli_model, "drive_frequency_response", fail)
    code, out, err = run(capsys, "frf", "--drive", "cor", "--freq", "1")
    assert code == 2  # exit 1 is only for an unstable loop or an unconverged fit
    assert out == ""
    assert err.splitlines() == [
        "stagedecouple: error: numerical failure: Singular matrix (for the values given)"]


def test_ctrl_c_exits_130_without_traceback(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    def interrupt(*args: object, **kwargs: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(cli_model, "drive_frequency_response", interrupt)
    code, out, err = run(capsys, "frf", "--drive", "cor", "--freq", "1")
    assert code == 130
    assert out == ""
    assert "Traceback" not in err


# --------------------------------------------------------------------------- help


@pytest.mark.parametrize("command", ["", *COMMANDS])
def test_help(capsys: pytest.CaptureFixture[str], command: str) -> None:
    code, out, err = run(capsys, *([command] if command else []), "--help")
    assert code == 0, err
    assert err == ""
    assert out.startswith("Usage: stagedecouple")
    assert "--help" in out
    if command:
        assert "--stage" in out or command == "estimate"  # estimate reads a log, not a stage
    else:
        for name in COMMANDS:
            assert name in out


@pytest.mark.parametrize(
    ("command", "options"),
    [
        ("frf", ("--freq", "--drive", "--lfx", "--cutoff", "--form", "--json")),
        ("step", ("--continuous", "--pole-hz", "--sample-rate", "--out", "--json")),
        ("bode", ("--out", "--cutoff")),
        ("reproduce", ("--out", "--force")),
        ("params", ("--json",)),
    ],
)
def test_help_lists_the_options(
    capsys: pytest.CaptureFixture[str], command: str, options: tuple[str, ...]
) -> None:
    _, out, _ = run(capsys, command, "--help")
    for option in options:
        assert option in out, option


def test_top_level_help_summaries_are_not_cut_at_fig(capsys: pytest.CaptureFixture[str]) -> None:
    _, out, _ = run(capsys, "--help")
    summaries = {}
    for line in out.split("Commands:")[1].splitlines():
        words = line.split()
        if words and words[0] in COMMANDS:
            summaries[words[0]] = " ".join(words[1:])
    assert set(summaries) == set(COMMANDS)
    for name, text in summaries.items():
        assert not text.endswith("Fig."), (name, text)


def test_no_arguments_shows_the_help(capsys: pytest.CaptureFixture[str]) -> None:
    _, out, err = run(capsys)
    assert "error" not in err
    assert "Commands:" in (out + err).splitlines()


# --------------------------------------------------------------------------- real processes


def _program(kind: str) -> list[str]:
    if kind == "module":
        return [sys.executable, "-m", "stagedecouple"]
    bindir = str(Path(sys.executable).parent)
    script = shutil.which("stagedecouple", path=bindir + os.pathsep + os.environ.get("PATH", ""))
    if script is None:
        pytest.skip("the stagedecouple console script is not installed")
    return [script]


@pytest.mark.parametrize("kind", ["module", "script"])
def test_real_program_prints_json(kind: str) -> None:
    r = subprocess.run(
        [*_program(kind), "frf", "--drive", "hybrid", "--freq", "1", "10", "100", "--json"],
        capture_output=True,
        text=True,
        timeout=120,
        env=program_env(),
        check=False,
    )
    assert r.returncode == 0, r.stderr
    assert r.stderr == ""
    assert json.loads(r.stdout) == frf_expected(
        StageParameters(), [1.0, 10.0, 100.0], name="hybrid"
    )


@pytest.mark.parametrize("kind", ["module", "script"])
def test_real_program_bad_input_has_no_traceback(kind: str, tmp_path: Path) -> None:
    path = stage_toml(tmp_path / "typo.toml", M_x3=5.3)
    r = subprocess.run(
        [*_program(kind), "params", "--stage", str(path)],
        capture_output=True,
        text=True,
        timeout=120,
        env=program_env(),
        check=False,
    )
    assert_one_line_error(r.returncode, r.stdout, r.stderr, "typo.toml", "M_x3")


def test_real_program_unstable_step_has_no_traceback() -> None:
    r = subprocess.run(
        [
            *_program("module"),
            "step",
            "--drive",
            "cor",
            "--pole-hz",
            "2000",
            "--sample-rate",
            "1000",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        env=program_env(),
        check=False,
    )
    assert r.returncode == 1
    assert "Traceback" not in r.stderr
    assert "warning" in r.stderr
    assert "stable                   False" in r.stdout


def test_real_program_usage_error_has_no_traceback() -> None:
    r = subprocess.run(
        [*_program("module"), "frf", "--drive", "cor", "--freq", "abc"],
        capture_output=True,
        text=True,
        timeout=120,
        env=program_env(),
        check=False,
    )
    assert_one_line_error(r.returncode, r.stdout, r.stderr, "--freq")


def test_json_floats_are_plain_numbers(capsys: pytest.CaptureFixture[str]) -> None:
    """Strict JSON: no NaN or Infinity tokens that other tools cannot parse."""
    for argv in (
        ["params"],
        ["frf", "--drive", "cog", "--freq", "0.1", "1e4"],
        ["step", "--drive", "cog", "--duration", "0.1"],
    ):
        code, out, err = run(capsys, *argv, "--json")
        assert code == 0, err

        data = json.loads(out, parse_constant=_refuse_constant)
        assert all(math.isfinite(v) for v in _floats(data))


def _refuse_constant(token: str) -> float:
    raise AssertionError(f"non-standard JSON number {token}")


def _floats(data: object) -> list[float]:
    if isinstance(data, dict):
        return [v for x in data.values() for v in _floats(x)]
    if isinstance(data, list):
        return [v for x in data for v in _floats(x)]
    if isinstance(data, float):
        return [data]
    return []
