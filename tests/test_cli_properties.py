"""The command-line contract, property-based: malformed input in, one line and exit 2 out.

hypothesis feeds option values (numbers of every magnitude, non-numbers, underscores,
non-finite), stage files (missing, unknown and mistyped keys, extreme values, design
tables) and FRF files (corrupted lines) to the CLI in-process. Every outcome must be
either exit 2 with exactly one line on stderr naming what the user typed (the option, or
the file), or success with strict, finite JSON (exit 1 only for an unstable loop).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from stagedecouple.model.parameters import StageParameters, parameter_names
from test_cli import run

SETTINGS = settings(max_examples=40, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture])

numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64).map(repr),
    st.integers(-10**30, 10**30).map(str),
    st.sampled_from(["0", "-0", "1e-320", "5e-324", "1e308", "1_0", "0x10", "", "abc", "nan",
                     "inf", "-inf", "1e999", "9" * 400]),
)


def _check_outcome(code: int, out: str, err: str, names: tuple[str, ...],
                   numbers: tuple[str, ...] = ()) -> None:
    """Exit 2 and one line naming one of ``names``; or success with finite strict JSON
    whose ``numbers`` (top-level keys) are numbers, not null (a non-finite result)."""
    assert "Traceback" not in err, err
    assert "Warning" not in err, err  # no Python warning reaches stderr
    if code == 2:
        lines = err.strip().splitlines()
        assert len(lines) == 1, err
        assert lines[0].startswith("stagedecouple: error: "), lines[0]
        # an unstable loop is a documented outcome, whatever option caused it
        assert any(name in lines[0] for name in (*names, "UNSTABLE")), (names, lines[0])
        return
    assert code in (0, 1), (code, err)
    if code == 1 and not out:  # nothing run: an unstable loop (exit 1 is documented for it)
        assert "UNSTABLE" in err or "did not converge" in err, err
        return
    data = json.loads(out, parse_constant=lambda c: pytest.fail(f"non-JSON constant {c}"))

    def finite(value: object) -> None:
        if isinstance(value, float):
            assert math.isfinite(value)
        elif isinstance(value, dict):
            for v in value.values():
                finite(v)
        elif isinstance(value, list):
            for v in value:
                finite(v)

    finite(data)
    if code == 0:
        for key in numbers:
            assert isinstance(data[key], (int, float)), (key, data[key])


STEP_OPTIONS = ["--pole-hz", "--sample-rate", "--duration", "--step-um", "--cutoff", "--lfx",
                "--filter-order", "--low", "--high"]


@SETTINGS
@given(option=st.sampled_from(STEP_OPTIONS), value=numbers)
def test_step_options(option: str, value: str, capsys: pytest.CaptureFixture[str]) -> None:
    drive = [] if option == "--lfx" else ["--drive", "hybrid"]
    code, out, err = run(capsys, "step", *drive, option, value, "--duration", "0.05", "--json")
    _check_outcome(code, out, err, (option, "--duration"),
                   ("peak_theta_error_urad", "x_final_um", "peak_torque_nm"))


@SETTINGS
@given(option=st.sampled_from(["--pole-hz", "--sample-rate", "--duration", "--cutoff",
                               "--chunk", "--jobs", "--payload-height", "--filter-order"]),
       value=numbers)
def test_sweep_options(option: str, value: str, tmp_path_factory: pytest.TempPathFactory,
                       capsys: pytest.CaptureFixture[str]) -> None:
    out_file = tmp_path_factory.mktemp("sweep") / "s.csv"
    code, out, err = run(capsys, "sweep", "--vary", "K_y=1000:1400:2", option, value,
                         "--duration", "0.05", "--out", str(out_file), "--json")
    _check_outcome(code, out, err, (option, "--duration", "--out"))


@SETTINGS
@given(option=st.sampled_from(["--seed", "--periods", "--noise-x-nm", "--noise-theta-urad",
                               "--pole-hz", "--f-min", "--f-max", "--resolution",
                               "--sample-rate"]), value=numbers)
def test_measure_options(option: str, value: str, tmp_path_factory: pytest.TempPathFactory,
                         capsys: pytest.CaptureFixture[str]) -> None:
    out_file = tmp_path_factory.mktemp("measure") / "frf.csv"
    given = {"--f-max": "50", "--resolution": "5", "--periods": "1", option: value}
    code, _, err = run(capsys, "measure", "--lfx", "0",
                       *(word for pair in given.items() for word in pair), "--out", str(out_file))
    if code == 0:
        assert out_file.is_file()
        return
    _check_outcome(code, "{}", err, (option, "--periods", "--f-max", "--resolution", "--f-min",
                                     "--sample-rate"))


stage_values = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                         st.integers(-10**20, 10**20), st.text(max_size=5), st.booleans())


@st.composite
def stage_files(draw: st.DrawFn) -> str:
    """A stage file with some keys dropped, changed, mistyped, added, or a design table."""
    values: dict[str, object] = dict(StageParameters().to_dict())
    for name in draw(st.lists(st.sampled_from(parameter_names()), max_size=3)):
        action = draw(st.sampled_from(["drop", "change"]))
        if action == "drop":
            values.pop(name, None)
        else:
            values[name] = draw(stage_values)
    if draw(st.booleans()):
        values[draw(st.sampled_from(["M_x3", "Lg2", "k_y"]))] = 1.0
    lines = ["[stage]"] + [f"{k} = {json.dumps(v)}" for k, v in values.items()]
    extra = draw(st.sampled_from(["", '[drive]\nkind = "hybrid"\norder = 9\n',
                                  '[drive]\nkind = "fixed"\nlfx_m = -0.02\n',
                                  "[loop]\npole_hz = 0\n", "[loop]\npole_hz = 25.0\n",
                                  "[other]\nx = 1\n"]))
    return "\n".join(lines) + "\n" + extra


@SETTINGS
@given(text=stage_files())
def test_stage_files(text: str, tmp_path_factory: pytest.TempPathFactory,
                     capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path_factory.mktemp("stage") / "stage.toml"
    path.write_text(text.replace("NaN", "nan").replace("Infinity", "inf"), encoding="utf-8")
    code, out, err = run(capsys, "step", "--stage", str(path), "--drive", "cor",
                         "--duration", "0.05", "--json")
    _check_outcome(code, out, err, (str(path),))


@pytest.fixture(scope="module")
def frf_lines(tmp_path_factory: pytest.TempPathFactory) -> list[str]:
    from stagedecouple.drive.drives import FixedHeight
    from stagedecouple.experiment.frf import write_frf
    from stagedecouple.experiment.measurement import MeasurementSettings, measure_frf

    path: Path = tmp_path_factory.mktemp("frf") / "frf.csv"
    cfg = MeasurementSettings(f_max_hz=60.0, resolution_hz=5.0, periods=1)
    write_frf(measure_frf(StageParameters(), FixedHeight(0.0), settings=cfg), path)
    return path.read_text(encoding="utf-8").splitlines()


@SETTINGS
@given(line=st.integers(0, 15), replacement=st.one_of(
    st.sampled_from(["", "# L_fx = nope", "# L_fx = 1e999", "1,2,3", "x,y", "nan,nan",
                     "frequency_hz,g11_re", "# sample_rate_hz = -1"]),
    st.text(max_size=30)))
def test_frf_files(line: int, replacement: str, frf_lines: list[str],
                   tmp_path_factory: pytest.TempPathFactory,
                   capsys: pytest.CaptureFixture[str]) -> None:
    lines = list(frf_lines)
    lines[min(line, len(lines) - 1)] = replacement.replace("\n", " ").replace("\r", " ")
    path = tmp_path_factory.mktemp("bad") / "frf.csv"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    code, out, err = run(capsys, "tune", "--frf", str(path), "--json")
    _check_outcome(code, out, err, (str(path), "--frf"))


# --- the options and commands of the finished contract (bode, frf, scan, robust, tune, --out)

@settings(SETTINGS, max_examples=15)  # each writes a PNG
@given(option=st.sampled_from(["--f-min", "--f-max", "--points", "--lfx", "--cutoff"]),
       value=numbers)
def test_bode_options(option: str, value: str, tmp_path_factory: pytest.TempPathFactory,
                      capsys: pytest.CaptureFixture[str]) -> None:
    out_dir = tmp_path_factory.mktemp("bode") / "b"
    drive = ["--lfx"] if option == "--lfx" else ["--drive", "hybrid"]
    argv = [*drive] if option == "--lfx" else [*drive, option]
    points = [] if option == "--points" else ["--points", "20"]
    code, out, err = run(capsys, "bode", *argv, value, *points, "--out", str(out_dir), "--json")
    _check_outcome(code, out, err, (option, "--f-max", "--f-min"))
    if code == 0:
        assert (out_dir / "bode.csv").is_file()


@SETTINGS
@given(option=st.sampled_from(["--freq", "--f-min", "--f-max", "--points", "--lfx"]),
       value=numbers)
def test_frf_options(option: str, value: str, capsys: pytest.CaptureFixture[str]) -> None:
    drive = [] if option == "--lfx" else ["--drive", "cor"]
    grid = [] if option == "--freq" else ["--points", "5"] if option != "--points" else []
    code, out, err = run(capsys, "frf", *drive, option, value, *grid, "--json")
    _check_outcome(code, out, err, (option, "--f-max", "--f-min", "--freq", "--lfx"))
    if code == 0:
        data = json.loads(out)
        assert all(isinstance(m, float) for m in data["g21"]["magnitude"])


@SETTINGS
@given(option=st.sampled_from(["--distance-mm", "--velocity-mm-s", "--acceleration", "--jerk",
                               "--window-ms", "--pole-hz", "--sample-rate"]), value=numbers)
def test_scan_options(option: str, value: str, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "scan", "--drive", "cor", option, value, "--json")
    _check_outcome(code, out, err, (option,), ("ma_theta_urad", "msd_theta_urad"))


ROBUST_SETTINGS = settings(SETTINGS, max_examples=25)


@ROBUST_SETTINGS
@given(option=st.sampled_from(["--tolerance", "--payload-shift", "--samples", "--seed",
                               "--pole-hz"]), value=numbers)
def test_robust_options(option: str, value: str, capsys: pytest.CaptureFixture[str]) -> None:
    samples = [] if option == "--samples" else ["--samples", "3"]
    code, out, err = run(capsys, "robust", "--drive", "cor", *samples, option, value, "--json")
    if option == "--samples" and code == 0:
        assert json.loads(out)["n_samples"] <= 10**6
    _check_outcome(code, out, err, (option, "--samples"))


@ROBUST_SETTINGS
@given(option=st.sampled_from(["--pole-hz", "--sample-rate", "--filter-order", "--lfx"]),
       value=numbers)
def test_tune_options(option: str, value: str, frf_lines: list[str],
                      tmp_path_factory: pytest.TempPathFactory,
                      capsys: pytest.CaptureFixture[str]) -> None:
    folder = tmp_path_factory.mktemp("tune")
    frf = folder / "frf.csv"
    frf.write_text("\n".join(frf_lines) + "\n", encoding="utf-8")
    code, out, err = run(capsys, "tune", "--frf", str(frf), option, value, "--json",
                         "--out", str(folder / "t.toml"))
    _check_outcome(code, out, err, (option, str(frf)), ("cutoff_hz", "L_g2"))
    if code == 0:
        assert (folder / "t.toml").is_file()


@SETTINGS
@given(name=st.text(st.characters(min_codepoint=33, max_codepoint=126,
                                  exclude_characters="/\\"), min_size=1, max_size=12),
       command=st.sampled_from(["sweep", "frf", "measure", "params"]))
def test_out_file_names(name: str, command: str, tmp_path_factory: pytest.TempPathFactory,
                        capsys: pytest.CaptureFixture[str]) -> None:
    """Any file name: its extension gives a format or it is refused naming --out; the file
    written is in the format its extension says."""
    folder = tmp_path_factory.mktemp("out")
    argv = {"sweep": ["--vary", "cutoff=5:20:2", "--duration", "0.05"],
            "frf": ["--drive", "cor", "--freq", "1", "10"],
            "measure": ["--lfx", "0", "--f-max", "30", "--resolution", "10", "--periods", "1"],
            "params": []}[command]
    code, _, err = run(capsys, command, *argv, "--out", str(folder / name))
    if code == 2:
        _check_outcome(code, "{}", err, ("--out",))
        assert list(folder.iterdir()) == []  # refused before any work
        return
    assert code == 0, err
    suffix = Path(name).suffix.lower()
    assert suffix in {"sweep": (".csv", ".parquet"), "frf": (".csv",), "measure": (".csv",),
                      "params": (".toml",)}[command]
    head = (folder / name).read_bytes()[:4]
    assert (head == b"PAR1") == (suffix == ".parquet")
