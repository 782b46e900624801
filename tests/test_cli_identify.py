"""Tests of ``stagedecouple identify`` and ``stagedecouple tune`` (issue 4).

The measurement is the virtual experiment run through the command line
(``stagedecouple measure``, default band and noise) on a stage that is not
Table I; the stage file given to ``identify`` is Table I with only the known
values (M_x2, g, L_fx1, L_fx2) of the measured stage, so the fit has to find
the other eight from a start tens of percent away.
"""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import pytest

from conftest import SECOND_STAGE
from stagedecouple.cli import app as cli
from stagedecouple.drive.drives import FixedHeight, ratio_for_height
from stagedecouple.experiment.frf import FRF, write_frf
from stagedecouple.experiment.identify import DEFAULT_FIT
from stagedecouple.experiment.measurement import MeasurementSettings, measure_frf, noiseless
from stagedecouple.model.parameters import StageParameters, save_stage
from stagedecouple.model.plant import break_frequency_hz
from test_cli import assert_one_line_error

TRUE = SECOND_STAGE
HEIGHT = -0.033
TABLE_I_KEYS = ["M_x1", "C_x1", "K_x1", "M_x2", "J_y", "C_y", "K_y", "L_m", "L_g2"]
TUNE_KEYS = {"a_cor", "a_cog", "cutoff_hz", "L_g2"}


def run(*argv: str) -> tuple[int, str, str]:
    """``main(argv)`` in-process: (exit code, stdout, stderr).

    Output is captured by hand (not ``capsys``) so module-scoped fixtures can
    run the command once for several tests. Anything but a normal return or
    :class:`SystemExit` propagates: the user would have seen a traceback.
    """
    out, err = io.StringIO(), io.StringIO()
    code: object = 0
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            cli.main(list(argv))
        except SystemExit as exc:
            code = 0 if exc.code is None else exc.code
    assert isinstance(code, int), code
    assert "Traceback" not in err.getvalue()
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The true stage file, the known-values stage file and one default measurement."""
    folder = tmp_path_factory.mktemp("identify")
    paths = {"true": folder / "true.toml", "known": folder / "known.toml",
             "measured": folder / "measured.csv", "folder": folder}
    save_stage(TRUE, paths["true"])
    known = StageParameters().replace(M_x2=TRUE.M_x2, g=TRUE.g, L_fx1=TRUE.L_fx1,
                                      L_fx2=TRUE.L_fx2)
    save_stage(known, paths["known"])
    code, _, err = run("measure", "--stage", str(paths["true"]), "--lfx", str(HEIGHT),
                       "--out", str(paths["measured"]))
    assert code == 0, err
    return paths


@pytest.fixture(scope="module")
def identified(files: dict[str, Path]) -> tuple[int, str, str]:
    """``identify --json`` of the default measurement, run once."""
    return run("identify", "--frf", str(files["measured"]), "--stage", str(files["known"]),
               "--json")


def edited(files: dict[str, Path], name: str, old: str, new: str) -> Path:
    """A copy of the measured file with the first ``old`` replaced by ``new``."""
    text = files["measured"].read_text()
    assert old in text
    path = files["folder"] / name
    path.write_text(text.replace(old, new, 1))
    return path


# --------------------------------------------------------------------------- identify


def test_identify_json_recovers_the_measured_stage(identified: tuple[int, str, str]) -> None:
    code, out, err = identified
    assert code == 0, err
    data = json.loads(out)
    assert list(data["parameters"]) == TABLE_I_KEYS
    assert set(data["standard_errors"]) == set(DEFAULT_FIT)
    assert data["converged"] is True
    assert data["L_fx"] == HEIGHT
    for name in DEFAULT_FIT:  # the bound: 3 %, M_x1 20 %
        rel = abs(data["parameters"][name] / getattr(TRUE, name) - 1.0)
        assert rel < (0.20 if name == "M_x1" else 0.03), (name, rel)
        assert data["standard_errors"][name] > 0.0
    assert data["parameters"]["M_x2"] == TRUE.M_x2  # known, from the stage file
    assert data["break_frequency_hz"] == pytest.approx(break_frequency_hz(TRUE), rel=0.02)
    assert 0.0 < data["residual"] < 0.01
    # progress and the outcome go to stderr
    lines = err.splitlines()
    assert any(line.startswith("fit: ") and "evaluations, cost" in line for line in lines), err
    assert any("converged after" in line for line in lines), err
    assert "times what the FRF's noise explains" in lines[-1] and "consistent" in lines[-1], err


def test_identify_table(files: dict[str, Path]) -> None:
    """Two parameters fitted, the other seven from the stage file (here the true stage)."""
    code, out, _ = run("identify", "--frf", str(files["measured"]), "--stage",
                       str(files["true"]), "--fit", "L_g2,K_y")
    assert code == 0
    rows = {line.split()[0]: line.split()[1:] for line in out.splitlines()
            if line and not line.startswith("#")}
    assert rows["parameter"] == ["value", "std.", "error", "relative", "unit"]
    for name in TABLE_I_KEYS:
        assert name in rows, name
    value, se, rel, percent, unit = rows["L_g2"]
    assert float(value) == pytest.approx(TRUE.L_g2, rel=0.01)
    assert float(rel) == pytest.approx(100.0 * float(se) / abs(float(value)), rel=0.01)
    assert (percent, unit) == ("%", "m")
    assert rows["K_y"][-1] == "N·m/rad"
    assert rows["J_y"][1] == "known"  # not fitted: the stage file's value
    assert float(rows["J_y"][0]) == TRUE.J_y
    assert rows["converged"] == ["yes"]
    assert float(rows["break_frequency_hz"][0]) > 0.0


def test_lfx_option_overrides_the_file_only_when_forced(
    files: dict[str, Path], identified: tuple[int, str, str]
) -> None:
    mislabelled = edited(files, "mislabelled.csv", f"# L_fx = {HEIGHT!r}", "# L_fx = 0.0")
    code, out, err = run("identify", "--frf", str(mislabelled), "--stage", str(files["known"]),
                         "--lfx", str(HEIGHT), "--json")
    assert_one_line_error(code, out, err, "--lfx", "contradicts", "--force-lfx")
    code, out, err = run("identify", "--frf", str(mislabelled), "--stage", str(files["known"]),
                         "--lfx", str(HEIGHT), "--force-lfx", "--json")
    assert code == 0, err
    assert json.loads(out) == json.loads(identified[1])  # the same data at the same height
    # believed, the wrong header contradicts the logged forces and the motor heights
    code, out, err = run("identify", "--frf", str(mislabelled), "--stage", str(files["known"]),
                         "--json")
    assert_one_line_error(code, out, err, str(mislabelled), f"L_fx = {1e3 * HEIGHT:.1f} mm",
                          "told L_fx = 0.0 mm", "motor heights L_fx1 = ", "L_fx2 = ")


# --------------------------------------------------------------------------- tune


def test_tune_json(files: dict[str, Path]) -> None:
    code, out, err = run("tune", "--frf", str(files["measured"]), "--stage", str(files["known"]),
                         "--json")
    assert code == 0, err
    data = json.loads(out)
    assert TUNE_KEYS <= set(data)
    assert data["converged"] is True
    assert data["a_cor"] == pytest.approx(ratio_for_height(TRUE, 0.0), rel=1e-12)
    assert data["a_cog"] == pytest.approx(ratio_for_height(TRUE, TRUE.L_g2), rel=0.01)
    assert data["cutoff_hz"] == pytest.approx(break_frequency_hz(TRUE), rel=0.02)
    assert data["L_g2"] == pytest.approx(TRUE.L_g2, rel=0.03)
    assert "converged after" in err


# --------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    ("case", "old", "new", "after_header", "words"),
    [
        ("unknown column", "g21_im,", "g21_imag,", 0, ("unknown column", "'g21_imag'")),
        ("non-numeric cell", "\n2.0,", "\n2.0,abc", 2, ("not a number",)),
        ("frequency not increasing", "\n3.0,", "\n1.5,", 3, ("strictly increasing",)),
    ],
)
def test_a_bad_frf_file_names_the_file_and_line(
    files: dict[str, Path], case: str, old: str, new: str, after_header: int,
    words: tuple[str, ...]
) -> None:
    path = edited(files, f"{case.replace(' ', '_')}.csv", old, new)
    lines = path.read_text().splitlines()
    header = next(k for k, line in enumerate(lines, start=1) if not line.startswith("#"))
    for command in ("identify", "tune"):
        result = run(command, "--frf", str(path), "--stage", str(files["known"]))
        assert_one_line_error(*result, str(path), *words, f":{header + after_header}:")


def test_a_missing_frf_file(files: dict[str, Path]) -> None:
    path = files["folder"] / "absent.csv"
    assert_one_line_error(*run("identify", "--frf", str(path)), str(path), "not found")


def test_a_file_without_l_fx_needs_the_option(files: dict[str, Path]) -> None:
    path = edited(files, "no_lfx.csv", f"# L_fx = {HEIGHT!r}\n", "")
    for command in ("identify", "tune"):
        result = run(command, "--frf", str(path), "--stage", str(files["known"]))
        assert_one_line_error(*result, str(path), "L_fx", "--lfx")


def test_a_non_finite_lfx_option(files: dict[str, Path]) -> None:
    result = run("identify", "--frf", str(files["measured"]), "--lfx", "nan")
    assert_one_line_error(*result, "--lfx", "nan")


@pytest.mark.parametrize(
    ("fit", "words"),
    [
        ("K_y,g", ("g cannot be fitted", "K_y - M_x2 g L_g2")),
        ("M_x1,M_x2,L_g2,J_y", ("cannot all be fitted", "M_x2 L_g2")),
        ("L_g2,L_fx1", ("L_fx1 cannot be fitted",)),
        ("L_g2,Jy", ("unknown parameter 'Jy'", "did you mean 'J_y'")),
    ],
)
def test_a_fit_set_the_data_cannot_determine_is_refused(
    files: dict[str, Path], fit: str, words: tuple[str, ...]
) -> None:
    result = run("identify", "--frf", str(files["measured"]), "--stage", str(files["known"]),
                 "--fit", fit)
    assert_one_line_error(*result, *words)


# --------------------------------------------------------------------------- non-convergence


def test_a_fit_that_does_not_converge_exits_1_with_results(tmp_path: Path) -> None:
    """Data 100,000 times too compliant push the masses onto the bounds of the search."""
    settings = noiseless(MeasurementSettings(f_max_hz=200.0, resolution_hz=2.0, periods=1))
    frf = measure_frf(StageParameters(), FixedHeight(0.0), settings=settings)
    path = write_frf(FRF(frf.frequency_hz, frf.response * 1e5, coherence=frf.coherence, L_fx=0.0,
                         sample_rate_hz=frf.sample_rate_hz), tmp_path / "scaled.csv")
    code, out, err = run("identify", "--frf", str(path), "--json")
    assert code == 1, err
    data = json.loads(out)  # the results are still printed
    assert data["converged"] is False
    assert set(data["parameters"]) == set(TABLE_I_KEYS)
    assert "did not converge" in err and "bound" in err
    code, out, err = run("tune", "--frf", str(path))
    assert code == 1, err
    assert "did not converge" in err


def test_plot_draws_the_fit_beside_the_measurement(files: dict[str, Path]) -> None:
    plot = files["folder"] / "fit.png"
    for command in ("identify", "tune"):
        plot.unlink(missing_ok=True)
        code, _, err = run(command, "--frf", str(files["measured"]), "--stage",
                           str(files["known"]), "--plot", str(plot))
        assert code == 0, err
        assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"wrote {plot}" in err
    # an existing file is kept without --force, a wrong extension is refused before any work
    code, out, err = run("identify", "--frf", str(files["measured"]), "--plot", str(plot))
    assert_one_line_error(code, out, err, str(plot), "--force")
    code, out, err = run("identify", "--frf", str(files["measured"]), "--plot",
                         str(files["folder"] / "fit.jpg"))
    assert_one_line_error(code, out, err, "--plot", ".jpg")
