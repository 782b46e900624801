"""FRF: validation, CSV and python-control round trips, and clear messages for bad files."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import control
import numpy as np
import pytest

from stagedecouple.drive.drives import FixedHeight
from stagedecouple.errors import InputError
from stagedecouple.experiment.frf import (
    COHERENCE_COLUMNS,
    FRF,
    INPUTS,
    OUTPUTS,
    RESPONSE_COLUMNS,
    UNITS,
    read_frf,
    write_frf,
)
from stagedecouple.loop.frequency import drive_frequency_response
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.plant import plant_state_space

HEADER = "frequency_hz," + ",".join(RESPONSE_COLUMNS)
ROW = "1.0,1,2,3,4,5,6,7,8"


def random_frf(rng: np.random.Generator, n: int = 50, coherence: bool = True, **fields: Any) -> FRF:
    """Awkward floats: many digits, tiny and huge magnitudes, negative zero."""
    f = np.sort(rng.uniform(0.1, 4000.0, n))
    g = rng.standard_normal((2, 2, n)) * 10.0 ** rng.uniform(-12, 3, (2, 2, n))
    g = g + 1j * rng.standard_normal((2, 2, n)) * 1e-7
    g[0, 1, 0] = complex(-0.0, 0.0)
    coh = rng.uniform(0.0, 1.0, (2, 2, n)) if coherence else None
    if coh is not None:
        coh[1, 1, :2] = (0.0, 1.0)
    return FRF(f, g, coherence=coh, **fields)


def same_bits(a: FRF, b: FRF) -> bool:
    arrays = [(a.frequency_hz, b.frequency_hz), (a.response, b.response)]
    if a.coherence is not None or b.coherence is not None:
        assert a.coherence is not None and b.coherence is not None
        arrays.append((a.coherence, b.coherence))
    return all(x.dtype == y.dtype and x.tobytes() == y.tobytes() for x, y in arrays)


def write(tmp_path: Path, text: str, name: str = "frf.csv") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def read_error(path: Path) -> str:
    with pytest.raises(InputError) as info:
        read_frf(path)
    return str(info.value)


# --------------------------------------------------------------------------- the dataclass


def test_fields_are_read_only_copies() -> None:
    f = np.array([1.0, 2.0])
    g = np.ones((2, 2, 2), dtype=complex)
    frf = FRF(f, g)
    f[0] = 0.5
    g[0, 0, 0] = 7.0
    assert frf.frequency_hz[0] == 1.0 and frf.response[0, 0, 0] == 1.0
    with pytest.raises(ValueError, match="read-only"):
        frf.response[0, 0, 0] = 3.0
    with pytest.raises(ValueError, match="read-only"):
        frf.frequency_hz[0] = 3.0
    assert frf.response.dtype == complex and frf.frequency_hz.dtype == float


def test_entries_follow_output_input_layout() -> None:
    g = np.array([[11.0, 12.0], [21.0, 22.0]])[:, :, None] * (1.0 + 0j)
    frf = FRF([5.0], g)
    for name in ("g11", "g12", "g21", "g22"):
        assert frf.entry(name)[0] == float(name[1:])
    with pytest.raises(InputError, match="'g13'"):
        frf.entry("g13")


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"frequency_hz": [[1.0, 2.0]]}, "frequency_hz"),
        ({"frequency_hz": []}, "frequency_hz"),
        ({"frequency_hz": [0.0, 2.0]}, "frequency_hz"),
        ({"frequency_hz": [1.0, np.inf]}, "frequency_hz"),
        ({"frequency_hz": [2.0, 2.0]}, "frequency_hz"),
        ({"frequency_hz": ["a", "b"]}, "frequency_hz"),
        ({"response": np.ones((2, 2, 3))}, "response"),
        ({"response": np.ones((2, 1, 2))}, "response"),
        ({"response": np.full((2, 2, 2), np.nan)}, "response"),
        ({"coherence": np.ones((2, 2, 3))}, "coherence"),
        ({"coherence": np.full((2, 2, 2), 1.5)}, "coherence"),
        ({"coherence": np.full((2, 2, 2), np.nan)}, "coherence"),
        ({"L_fx": np.nan}, "L_fx"),
        ({"L_fx": "0.1"}, "L_fx"),
        ({"sample_rate_hz": 0.0}, "sample_rate_hz"),
        ({"sample_rate_hz": True}, "sample_rate_hz"),
        ({"sample_rate_hz": 3.0}, "sample_rate_hz"),  # 2 Hz is above its Nyquist frequency
        ({"comments": "one string"}, "comments"),
        ({"comments": ("two\nlines",)}, "comments"),
        ({"comments": ("L_fx = 0.1",)}, "comments"),  # would come back as metadata
    ],
)
def test_bad_fields_are_named(kwargs: dict[str, object], field: str) -> None:
    fields: dict[str, object] = {"frequency_hz": [1.0, 2.0], "response": np.ones((2, 2, 2))}
    fields.update(kwargs)
    with pytest.raises(InputError) as info:
        FRF(**fields)  # type: ignore[arg-type]
    assert str(info.value).startswith(field), str(info.value)


def test_equality_compares_every_field() -> None:
    frf = FRF([1.0, 2.0], np.ones((2, 2, 2)), L_fx=0.01)
    assert frf == FRF([1.0, 2.0], np.ones((2, 2, 2)), L_fx=0.01)
    assert frf != FRF([1.0, 2.0], np.ones((2, 2, 2)), L_fx=0.02)
    assert frf != FRF([1.0, 2.0], np.ones((2, 2, 2)), coherence=np.ones((2, 2, 2)), L_fx=0.01)
    assert frf != FRF([1.0, 3.0], np.ones((2, 2, 2)), L_fx=0.01)


def test_select_and_band_keep_metadata_and_coherence() -> None:
    rng = np.random.default_rng(1)
    frf = random_frf(rng, L_fx=-0.05, sample_rate_hz=10e3, comments=("a",))
    cut = frf.band(100.0, 1000.0)
    keep = (frf.frequency_hz >= 100.0) & (frf.frequency_hz <= 1000.0)
    assert np.array_equal(cut.frequency_hz, frf.frequency_hz[keep])
    assert np.array_equal(cut.response, frf.response[:, :, keep])
    assert cut.coherence is not None and frf.coherence is not None
    assert np.array_equal(cut.coherence, frf.coherence[:, :, keep])
    assert (cut.L_fx, cut.sample_rate_hz, cut.comments) == (-0.05, 10e3, ("a",))
    with pytest.raises(InputError, match="no frequency"):
        frf.band(5000.0, 6000.0)
    with pytest.raises(InputError, match="boolean"):
        frf.select(np.arange(frf.frequency_hz.size))


def test_to_dict_is_json_ready() -> None:
    import json

    frf = random_frf(np.random.default_rng(2), n=3, L_fx=0.0, comments=("x",))
    data = json.loads(json.dumps(frf.to_dict()))
    assert data["L_fx"] == 0.0 and data["sample_rate_hz"] is None
    assert np.allclose(data["g21"]["magnitude"], np.abs(frf.entry("g21")))
    assert frf.coherence is not None
    assert data["coherence"]["g12"] == frf.coherence[0, 1].tolist()


# --------------------------------------------------------------------------- CSV round trip


@pytest.mark.parametrize("coherence", [True, False], ids=["coherence", "no-coherence"])
@pytest.mark.parametrize(
    "metadata",
    [
        {},
        {"L_fx": -0.0332, "sample_rate_hz": 10e3},
        {"L_fx": 0.1 + 0.2, "comments": ("measured 2024-05-01", "", "operator = A. B.")},
    ],
    ids=["bare", "L_fx+fs", "comments"],
)
def test_write_read_round_trip_is_exact(
    tmp_path: Path, coherence: bool, metadata: dict[str, Any]
) -> None:
    frf = random_frf(np.random.default_rng(3), coherence=coherence, **metadata)
    path = write_frf(frf, tmp_path / "frf.csv")
    back = read_frf(path)
    assert back == frf
    assert same_bits(back, frf)
    assert (back.L_fx, back.sample_rate_hz, back.comments) == (
        frf.L_fx,
        frf.sample_rate_hz,
        frf.comments,
    )
    assert back.coherence is None if not coherence else back.coherence is not None
    assert [p.name for p in tmp_path.iterdir()] == ["frf.csv"]  # no temporary left behind


def test_negative_zero_survives(tmp_path: Path) -> None:
    frf = FRF([1.0], np.full((2, 2, 1), complex(-0.0, -0.0)))
    back = read_frf(write_frf(frf, tmp_path / "z.csv"))
    assert np.signbit(back.response.real).all() and np.signbit(back.response.imag).all()


def test_reader_accepts_other_column_order_spaces_bom_crlf_and_blank_lines(
    tmp_path: Path,
) -> None:
    columns = ["g22_im", "g22_re", *RESPONSE_COLUMNS[:6], "frequency_hz", *COHERENCE_COLUMNS]
    text = (
        "\ufeff# L_fx = 0.02\r\n"
        "# free text, kept\r\n"
        "#\r\n"
        "# Operator = somebody\r\n"
        + " , ".join(columns)
        + "\r\n\r\n"
        + "8, 7, 1, 2, 3, 4, 5, 6, 10.0, 0.5, 0.6, 0.7, 0.8\r\n"
        + "\r\n"
    )
    frf = read_frf(write(tmp_path, text))
    assert frf.frequency_hz.tolist() == [10.0]
    assert frf.response[:, :, 0].tolist() == [[1 + 2j, 3 + 4j], [5 + 6j, 7 + 8j]]
    assert frf.coherence is not None
    assert frf.coherence[:, :, 0].tolist() == [[0.5, 0.6], [0.7, 0.8]]
    assert frf.L_fx == 0.02 and frf.sample_rate_hz is None
    assert frf.comments == ("free text, kept", "", "Operator = somebody")


# --------------------------------------------------------------------------- python-control


def test_to_control_layout_names_and_rad_per_s() -> None:
    frf = random_frf(np.random.default_rng(4))
    sys = frf.to_control()
    assert isinstance(sys, control.FrequencyResponseData)
    assert (sys.noutputs, sys.ninputs) == (2, 2)
    assert sys.output_labels == list(OUTPUTS) and sys.input_labels == list(INPUTS)
    assert sys.isctime()
    assert np.array_equal(sys.omega, 2.0 * np.pi * frf.frequency_hz)
    assert np.array_equal(sys.frdata, frf.response)


def test_control_evaluates_the_data_at_the_stored_frequencies() -> None:
    frf = random_frf(np.random.default_rng(5))
    sys = frf.to_control()
    omega = 2.0 * np.pi * frf.frequency_hz
    assert np.array_equal(control.frequency_response(sys, omega).complex, frf.response)
    assert np.array_equal(sys(1j * omega), frf.response)
    assert np.array_equal(sys.eval(omega[7]), frf.response[:, :, 7])
    # entry (i, j) is output i over input j
    assert sys(1j * omega[3])[1, 0] == frf.entry("g21")[3]


def test_from_control_round_trip() -> None:
    frf = random_frf(np.random.default_rng(6), n=400, L_fx=0.01, comments=("c",))
    back = FRF.from_control(frf.to_control(), L_fx=0.01, comments=("c",))
    assert np.array_equal(back.response, frf.response)
    # Hz -> rad/s -> Hz: within one ulp (2π f / 2π is not always f) ...
    np.testing.assert_array_max_ulp(back.frequency_hz, frf.frequency_hz, maxulp=1)
    # ... and chosen so that going to control again gives the same omega, bit for bit
    assert np.array_equal(back.to_control().omega, frf.to_control().omega)
    assert back.coherence is None and back.L_fx == 0.01 and back.comments == ("c",)


def test_from_control_of_a_state_space_model_matches_the_library(
    stage: StageParameters,
) -> None:
    """The plant through python-control (ss → frd) equals frequency.py's response."""
    f = np.logspace(0.0, 3.0, 31)
    drive = FixedHeight("cog")
    a = drive.constant_ratios(stage)[0]
    split = np.array([[a, 0.0], [1.0 - a, 0.0], [0.0, 1.0]])  # (f_x, τ_y) → (f_x1, f_x2, τ_y)
    sys = plant_state_space(stage).to_control() * control.ss([], [], [], split)
    frf = FRF.from_control(control.frd(sys, 2.0 * np.pi * f))
    want = drive_frequency_response(stage, [drive], f).response[0]
    np.testing.assert_allclose(frf.frequency_hz, f, rtol=1e-15)
    np.testing.assert_allclose(frf.response, want, rtol=1e-9, atol=0.0)


def test_from_control_sorts_frequencies() -> None:
    g = np.arange(12.0).reshape(2, 2, 3) + 0j
    sys = control.frd(g[:, :, ::-1], [30.0, 20.0, 10.0])  # control keeps this order
    frf = FRF.from_control(sys)
    assert np.all(np.diff(frf.frequency_hz) > 0)
    assert np.array_equal(frf.response, g)


def test_discrete_timebase_carries_the_sample_rate() -> None:
    frf = random_frf(np.random.default_rng(7), sample_rate_hz=10e3)
    sys = frf.to_control(discrete=True)
    assert sys.dt == 1e-4
    assert np.array_equal(sys.eval(sys.omega), frf.response)
    back = FRF.from_control(sys)
    assert back.sample_rate_hz == 10e3
    assert FRF.from_control(frf.to_control()).sample_rate_hz is None
    with pytest.raises(InputError, match="disagrees"):
        FRF.from_control(sys, sample_rate_hz=5e3)
    with pytest.raises(InputError, match="sample_rate_hz"):
        FRF([1.0], np.ones((2, 2, 1))).to_control(discrete=True)


def test_from_control_keeps_the_names_of_other_shapes() -> None:
    data = np.arange(18.0).reshape(3, 2, 3) + 1j
    sys = control.frd(data, [1.0, 2.0, 3.0], outputs=["a", "b", "c"], inputs=["u", "v"])
    frf = FRF.from_control(sys)
    assert frf.outputs == ("a", "b", "c") and frf.inputs == ("u", "v")
    assert np.array_equal(frf.entry("c", "u"), data[2, 0])
    assert np.array_equal(frf.entry("b/v"), data[1, 1])
    back = frf.to_control()
    assert list(back.output_labels) == ["a", "b", "c"]
    assert np.array_equal(back.eval(back.omega), data)
    with pytest.raises(TypeError):
        FRF.from_control(control.tf([1], [1, 1]))


# --------------------------------------------------------------------------- bad files

BAD_FILES: list[tuple[str, str, tuple[str, ...]]] = [
    # (id, file text, pieces the message must contain); "{f}" is the file name
    ("empty", "", ("{f}:", "no header")),
    ("only-comments", "# L_fx = 0.1\n# hello\n", ("{f}:", "no header")),
    ("no-data-rows", f"# x\n{HEADER}\n\n", ("{f}:2:", "no data rows")),
    ("data-without-header", f"{ROW}\n", ("{f}:1:", "header", "frequency_hz,g11_re")),
    (
        "missing-columns",
        "frequency_hz,g11_re,g11_im,g12_re,g12_im,g21_re,g22_re\n1,1,1,1,1,1,1\n",
        ("{f}:1:", "missing columns", "g21_im", "g22_im"),
    ),
    (
        "unknown-column-typo",
        f"#c\n{HEADER.replace('g21_im', 'g21_img')}\n{ROW}\n",
        ("{f}:2:", "unknown column", "'g21_img'", "did you mean 'g21_im'"),
    ),
    ("unknown-extra-column", f"{HEADER},temp_C\n{ROW},21\n", ("{f}:1:", "'temp_C'")),
    ("repeated-column", f"{HEADER},g11_re\n{ROW},1\n", ("{f}:1:", "'g11_re'", "twice")),
    ("trailing-comma-in-header", f"{HEADER},\n{ROW}\n", ("{f}:1:", "empty column name")),
    (
        "some-coherence-columns",
        f"{HEADER},coh_11,coh_12\n{ROW},1,1\n",
        ("{f}:1:", "coherence", "coh_21", "coh_22"),
    ),
    ("too-few-cells", f"{HEADER}\n{ROW}\n2,1,2,3\n", ("{f}:3:", "4 cells", "9 columns")),
    ("too-many-cells", f"# a\n# b\n{HEADER}\n{ROW},9\n", ("{f}:4:", "10 cells", "9 columns")),
    (
        "not-a-number",
        f"# L_fx = 0\n{HEADER}\n{ROW}\n2,1,2,3,4,5,abc,7,8\n",
        ("{f}:4: column g21_im: 'abc' is not a number",),
    ),
    ("empty-cell", f"{HEADER}\n1,1,2,3,4,5,6,,8\n", ("{f}:2: column g22_re:", "empty cell")),
    ("nan", f"{HEADER}\n1,1,2,nan,4,5,6,7,8\n", ("{f}:2: column g12_re:", "'nan'", "finite")),
    ("inf", f"{HEADER}\n1,1,2,3,4,5,6,7,-inf\n", ("{f}:2: column g22_im:", "'-inf'")),
    ("zero-frequency", f"{HEADER}\n0,1,2,3,4,5,6,7,8\n", ("{f}:2: column frequency_hz:", "0.0")),
    (
        "negative-frequency",
        f"{HEADER}\n{ROW}\n-2,1,2,3,4,5,6,7,8\n",
        ("{f}:3: column frequency_hz:", "-2.0", "not positive"),
    ),
    (
        "frequencies-not-increasing",
        f"#\n{HEADER}\n{ROW}\n3,1,2,3,4,5,6,7,8\n\n2,1,2,3,4,5,6,7,8\n",
        ("{f}:6: column frequency_hz:", "2.0", "3.0", "line 4", "strictly increasing"),
    ),
    (
        "repeated-frequency",
        f"{HEADER}\n{ROW}\n{ROW}\n",
        ("{f}:3: column frequency_hz:", "strictly increasing"),
    ),
    (
        "coherence-above-one",
        f"{HEADER},{','.join(COHERENCE_COLUMNS)}\n{ROW},1,1,1,1\n2,1,2,3,4,5,6,7,8,1,1.2,1,1\n",
        ("{f}:3: column coh_12:", "1.2", "[0, 1]"),
    ),
    (
        "coherence-negative",
        f"{HEADER},{','.join(COHERENCE_COLUMNS)}\n{ROW},0,0,0,-0.1\n",
        ("{f}:2: column coh_22:", "-0.1"),
    ),
    ("bad-L_fx", f"# c\n# L_fx = abc\n{HEADER}\n{ROW}\n", ("{f}:2:", "L_fx", "'abc'")),
    ("empty-L_fx", f"# L_fx =\n{HEADER}\n{ROW}\n", ("{f}:1:", "L_fx", "''")),
    (
        "bad-sample-rate",
        f"# sample_rate_hz = -1000\n{HEADER}\n{ROW}\n",
        ("{f}:1:", "sample_rate_hz", "positive", "'-1000'"),
    ),
    (
        "repeated-metadata",
        f"# L_fx = 0.1\n# L_fx = 0.2\n{HEADER}\n{ROW}\n",
        ("{f}:2:", "L_fx", "twice", "line 1"),
    ),
    (
        "misspelt-metadata",
        f"# sample_rate_Hz = 1000\n{HEADER}\n{ROW}\n",
        ("{f}:1:", "'sample_rate_Hz'", "did you mean 'sample_rate_hz'"),
    ),
    (
        "above-nyquist",
        f"# sample_rate_hz = 100\n{HEADER}\n{ROW}\n60,1,2,3,4,5,6,7,8\n",
        ("{f}:4: column frequency_hz:", "60.0", "Nyquist", "50.0", "line 1"),
    ),
    (
        "comment-after-header",
        f"{HEADER}\n# late\n{ROW}\n",
        ("{f}:2:", "before the header"),
    ),
]


@pytest.mark.parametrize(
    ("text", "pieces"), [b[1:] for b in BAD_FILES], ids=[b[0] for b in BAD_FILES]
)
def test_bad_file_message_names_file_line_and_column(
    tmp_path: Path, text: str, pieces: tuple[str, ...]
) -> None:
    path = write(tmp_path, text, name="meas.csv")
    message = read_error(path)
    for piece in pieces:
        assert piece.format(f=path) in message, message
    assert "\n" not in message and "\r" not in message  # one line on stderr
    assert message.startswith(str(path))


def test_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "nowhere.csv"
    message = read_error(path)
    assert message == f"{path}: FRF file not found"


def test_unreadable_file(tmp_path: Path) -> None:
    path = tmp_path / "binary.csv"
    path.write_bytes(b"\xff\xfe\x00garbage")
    assert "cannot read FRF file" in read_error(path)
    assert "cannot read FRF file" in read_error(tmp_path)  # a folder


def test_message_format_matches_the_documented_shape(tmp_path: Path) -> None:
    text = f"# a\n# b\n# c\n# d\n{HEADER}\n{ROW}\n2,1,2,3,4,5,abc,7,8\n"
    message = read_error(write(tmp_path, text))
    assert re.fullmatch(r".*frf\.csv:7: column g21_im: 'abc' is not a number", message)


def test_every_bad_file_message_is_one_line(tmp_path: Path) -> None:
    """All messages, including the ones built from lists of columns, stay on one line."""
    texts = [text for _, text, _ in BAD_FILES]
    texts.append(HEADER.replace("frequency_hz", "freq").replace("_re", "_real") + "\n" + ROW)
    for k, text in enumerate(texts):
        message = read_error(write(tmp_path, text, name=f"f{k}.csv"))
        assert len(message.splitlines()) == 1, message


def test_any_number_of_named_signals() -> None:
    f = np.array([1.0, 2.0, 5.0])
    g = (np.arange(18.0) + 1j).reshape(3, 2, 3)
    frf = FRF(f, g, outputs=("x", "y", "theta_z"), inputs=("f_x", "tau_z"),
              output_units=("m", "m", "rad"), input_units=("N", "N·m"),
              entries=("theta_z/tau_z", "x/f_x"))
    assert frf.entries == ("x/f_x", "theta_z/tau_z")  # in row order
    assert np.array_equal(frf.entry("theta_z", "tau_z"), g[2, 1])
    assert np.isnan(frf.response[1]).all()
    assert frf.unit("theta_z/tau_z") == "rad/(N·m)" and frf.unit("x", "f_x") == "m/N"
    with pytest.raises(InputError, match="no y/f_x"):
        frf.entry("y", "f_x")
    with pytest.raises(InputError, match="unknown input 'tau_y'"):
        frf.entry("x", "tau_y")
    with pytest.raises(InputError, match=r"shaped \[output, input, frequency\] = \(3, 2, 3\)"):
        FRF(f, g[:2], outputs=("x", "y", "theta_z"), inputs=("f_x", "tau_z"))
    kept = frf.select(f > 1.5)
    assert kept.outputs == frf.outputs and kept.input_units == frf.input_units
    assert kept.entries == frf.entries and kept != frf
    data = frf.to_dict()
    assert data["outputs"] == ("x", "y", "theta_z") and data["y/f_x"] is None
    with pytest.raises(InputError, match="2-DOF stage's entries"):
        write_frf(frf, "three.mat")
    # the 2-DOF names are the default, and its entries go by either name
    two = FRF(f, g[:2])
    assert np.array_equal(two.entry("g21"), two.entry("theta_y", "f_x"))
    assert two.position("theta_y/tau_y") == (1, 1) and two.unit("g12") == UNITS["g12"]
    assert FRF(f, g[:2], entries=("theta_y/f_x",)).entries == ("g21",)


def test_a_file_of_named_signals_reads_back_bit_for_bit(tmp_path: Path) -> None:
    rng = np.random.default_rng(5)
    f = np.array([1.0, 2.5, 7.0])
    g = rng.normal(size=(3, 2, 3)) + 1j * rng.normal(size=(3, 2, 3))
    frf = FRF(f, g, coherence=rng.uniform(size=(3, 2, 3)), L_fx=0.01, comments=("six",),
              std=rng.uniform(size=(3, 2, 3)), periods_averaged=4,
              outputs=("x", "y", "theta_z"), inputs=("f_x", "tau_z"),
              output_units=("m", "m", "rad"), input_units=("N", "N·m"),
              entries=("x/f_x", "y/tau_z", "theta_z/tau_z"))
    path = write_frf(frf, tmp_path / "named.csv")
    text = path.read_text()
    assert text.startswith("# outputs = x [m], y [m], theta_z [rad]\n"
                           "# inputs = f_x [N], tau_z [N·m]\n# L_fx = 0.01\n")
    assert "frequency_hz,x/f_x_re,x/f_x_im,y/tau_z_re" in text and "coh_theta_z/tau_z" in text
    assert read_frf(path) == frf
    path.write_text(text.replace("y/tau_z_im", "y/tau_q_im"))
    with pytest.raises(InputError, match=r"unknown column 'y/tau_q_im' \(did you mean"):
        read_frf(path)
    path.write_text(text.replace("# inputs = f_x [N], tau_z [N·m]\n", ""))
    with pytest.raises(InputError, match="needs a '# inputs = …' line"):
        read_frf(path)
    with pytest.raises(InputError, match="would be read back as metadata"):
        FRF(f, g[:2], comments=("outputs = a, b",))
