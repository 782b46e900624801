"""FRF files as analyzers write them (issue 12, item 3): magnitude/phase columns, a subset
of the four entries, MATLAB files; and what identify can fit from a subset."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.io import savemat

from stagedecouple.drive.drives import FixedHeight
from stagedecouple.errors import InputError
from stagedecouple.experiment.frf import ENTRIES, FRF, read_frf, write_frf
from stagedecouple.experiment.identify import DEFAULT_FIT, determinable, identify
from stagedecouple.experiment.measurement import MeasurementSettings, measure_frf, noiseless
from stagedecouple.loop.frequency import response_for_heights
from stagedecouple.model.parameters import StageParameters, save_stage
from test_cli import assert_one_line_error
from test_cli_identify import run

F = np.array([1.0, 2.5, 10.0, 40.0, 100.0])


def model_frf(**fields: object) -> FRF:
    g = response_for_heights(StageParameters(), [-0.033], F)[0]
    coherence = np.linspace(0.5, 1.0, 4 * F.size).reshape(2, 2, F.size)
    return FRF(F, g, coherence=coherence, L_fx=-0.033, **fields)  # type: ignore[arg-type]


def analyzer_text(frf: FRF, entries: tuple[str, ...], form: str) -> str:
    """CSV as an analyzer writes it: magnitude (dB or linear) and phase in degrees."""
    columns = ["frequency_hz"]
    cells: list[np.ndarray] = [frf.frequency_hz]
    for name in entries:
        g = frf.entry(name)
        level = 20 * np.log10(np.abs(g)) if form == "mag_db" else np.abs(g)
        columns += [f"{name}_{form}", f"{name}_phase_deg"]
        cells += [level, np.degrees(np.angle(g))]
    rows = [",".join(repr(float(c[k])) for c in cells) for k in range(F.size)]
    return "# L_fx = -0.033\n" + ",".join(columns) + "\n" + "\n".join(rows) + "\n"


@pytest.mark.parametrize("form", ["mag_db", "mag"])
def test_magnitude_phase_columns_give_the_complex_response(tmp_path: Path, form: str) -> None:
    frf = model_frf()
    path = tmp_path / "analyzer.csv"
    path.write_text(analyzer_text(frf, ENTRIES, form))
    back = read_frf(path)
    assert back.entries == ENTRIES and back.L_fx == -0.033
    assert np.max(np.abs(back.response - frf.response) / np.abs(frf.response)) < 1e-13


def test_a_subset_of_entries(tmp_path: Path) -> None:
    path = tmp_path / "theta.csv"
    path.write_text(analyzer_text(model_frf(), ("g22", "g21"), "mag_db"))
    frf = read_frf(path)
    assert frf.entries == ("g21", "g22")  # in the layout's order
    assert np.isnan(frf.response[0]).all() and np.isfinite(frf.response[1]).all()
    with pytest.raises(InputError, match="no g11: it holds g21, g22"):
        frf.entry("g11")
    again = read_frf(write_frf(frf, tmp_path / "again.csv"))
    assert again == frf
    assert "g11_re" not in (tmp_path / "again.csv").read_text()
    data = json.loads(json.dumps(frf.to_dict(), allow_nan=False))
    assert data["g11"] is None and data["g12"] is None and data["g21"] is not None
    with pytest.raises(InputError, match="all 4 entries"):
        frf.to_control()


def test_mat_files_in_every_form(tmp_path: Path) -> None:
    frf = model_frf(sample_rate_hz=10e3)
    assert read_frf(write_frf(frf, tmp_path / "written.mat")) == frf  # complex vectors
    coh = {f"coh_{n[1:]}": frf.coherence[int(n[1]) - 1, int(n[2]) - 1]  # type: ignore[index]
           for n in ENTRIES}
    split = {f"{n}_re": frf.entry(n).real for n in ENTRIES} | {
        f"{n}_im": frf.entry(n).imag for n in ENTRIES}
    savemat(tmp_path / "split.mat", {"frequency_hz": F, **split, **coh, "L_fx": -0.033,
                                     "sample_rate_hz": 10e3, "operator": "A. B."})
    assert read_frf(tmp_path / "split.mat") == frf
    g21 = frf.entry("g21")
    savemat(tmp_path / "db.mat", {"frequency_hz": F[None, :], "g21_mag_db": 20 * np.log10(
        np.abs(g21)), "g21_phase_deg": np.degrees(np.angle(g21)), "L_fx": -0.033})
    subset = read_frf(tmp_path / "db.mat")
    assert subset.entries == ("g21",) and subset.coherence is None
    assert np.allclose(subset.entry("g21"), g21, rtol=1e-13, atol=0)


BAD = [
    ("frequency_hz,g21_re,g21_im,g21_mag_db,g21_phase_deg\n1,1,1,1,1\n", ("given twice",)),
    ("frequency_hz,g21_mag_db\n1,1\n", ("missing column", "g21_phase_deg")),
    ("frequency_hz,g21_phase_deg\n1,1\n", ("missing column", "g21_mag_db")),
    ("frequency_hz,g21_re,g21_im,coh_11\n1,1,1,1\n", ("coh_11", "g11")),
    ("frequency_hz,g21_re,g21_im,g22_re,g22_im,coh_21\n1,1,1,1,1,1\n", ("coh_22",)),
    ("frequency_hz,g21_mag,g21_phase_deg\n1,1,0\n2,-1,0\n", (":3:", "g21_mag", "negative")),
    ("frequency_hz,coh_11\n1,1\n", ("no transfer function",)),
    ("frequency_hz\n1\n", ("no transfer function",)),
    ("frequency_hz,g21_mag_dB,g21_phase_deg\n1,1,0\n", ("'g21_mag_dB'", "did you mean")),
]


@pytest.mark.parametrize(("text", "words"), BAD, ids=[str(k) for k in range(len(BAD))])
def test_bad_analyzer_files_are_named(tmp_path: Path, text: str, words: tuple[str, ...]
                                      ) -> None:
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(InputError) as info:
        read_frf(path)
    message = str(info.value)
    assert message.startswith(str(path)) and "\n" not in message
    for word in words:
        assert word in message, message


def test_bad_mat_files_are_named(tmp_path: Path) -> None:
    savemat(tmp_path / "typo.mat", {"frequency_hz": F, "g21_rel": F, "g21_im": F})
    with pytest.raises(InputError, match=r"typo\.mat: variable 'g21_rel' is not understood"):
        read_frf(tmp_path / "typo.mat")
    savemat(tmp_path / "short.mat", {"frequency_hz": F, "g21": F[:3] + 0j})
    with pytest.raises(InputError, match="variable g21 has 3 elements"):
        read_frf(tmp_path / "short.mat")


# --------------------------------------------------------------------------- identify


@pytest.mark.parametrize(("entries", "unused", "entangled"), [
    (("g21", "g22"), ("L_m",), ()),
    (("g22",), ("L_m",), ("M_x1",)),
    (("g21",), ("L_m",), ()),
    (("g11",), (), ("M_x1",)),
    (("g12",), (), ("M_x1",)),
    (("g11", "g12"), (), ()),
    (("g11", "g21"), (), ()),
    (("g12", "g22"), (), ()),
    (ENTRIES, (), ()),
])
def test_what_a_subset_determines(entries: tuple[str, ...], unused: tuple[str, ...],
                                  entangled: tuple[str, ...]) -> None:
    """Counting: g21 = (L_fx a11 - M12 s^2)/det fixes 7 numbers and does not hold L_m;
    g22 = a11/det leaves one scale of the x axis; two entries other than g21, g22 fix all."""
    p = StageParameters()
    f = np.geomspace(1.0, 1000.0, 80)
    frf = FRF(f, response_for_heights(p, [-0.033], f)[0], entries=entries, L_fx=-0.033)
    start = p.replace(M_x1=0.1, J_y=0.12, K_y=1000.0, L_g2=-0.04)
    d = determinable(frf, p, start=start)
    assert (d.unused, d.entangled) == (unused, entangled)
    assert set(d.fitted) | set(d.held) == set(DEFAULT_FIT)


def test_identify_fits_what_a_subset_determines() -> None:
    p = StageParameters()
    cfg = noiseless(MeasurementSettings(f_max_hz=200.0, resolution_hz=2.0, periods=1,
                                        spacing="log"))
    full = measure_frf(p, FixedHeight("cor"), settings=cfg)
    theta = FRF(full.frequency_hz, full.response, coherence=full.coherence, L_fx=full.L_fx,
                sample_rate_hz=full.sample_rate_hz, entries=("g21", "g22"))
    start = p.replace(J_y=0.12, K_y=1000.0, L_g2=-0.045, C_x1=500.0, L_m=-0.02)
    ident = identify(theta, known=p, start=start)
    assert ident.converged and ident.held == ("L_m",)
    assert "do not depend on L_m" in ident.note and "L_m = -0.028" in ident.note
    assert ident.parameters.L_m == p.L_m  # held at the known stage's value
    for name in ("J_y", "K_y", "L_g2", "C_x1"):
        assert getattr(ident.parameters, name) == pytest.approx(getattr(p, name), rel=1e-6)


def test_cli_identify_from_theta_only_and_mat_lfx(tmp_path: Path) -> None:
    p = StageParameters()
    cfg = noiseless(MeasurementSettings(f_max_hz=100.0, resolution_hz=2.0, periods=1,
                                        spacing="log"))
    full = measure_frf(p, FixedHeight(-0.033), settings=cfg)
    theta = FRF(full.frequency_hz, full.response, coherence=full.coherence, L_fx=full.L_fx,
                sample_rate_hz=full.sample_rate_hz, entries=("g21", "g22"))
    write_frf(theta, tmp_path / "theta.mat")
    save_stage(p, tmp_path / "stage.toml")
    code, out, err = run("identify", "--frf", str(tmp_path / "theta.mat"), "--stage",
                         str(tmp_path / "stage.toml"), "--json")
    assert code == 0, err
    assert "note: the FRF holds only g21, g22: they do not depend on L_m" in err
    data = json.loads(out)
    assert data["held"] == ["L_m"] and "L_m" not in data["fitted"]
    code, out, err = run("tune", "--frf", str(tmp_path / "theta.mat"), "--lfx", "0")
    assert_one_line_error(code, out, err, "--lfx", "contradicts", "theta.mat", "--force-lfx")
