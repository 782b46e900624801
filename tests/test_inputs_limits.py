"""Memory bounded by what an input declares, checked before it is read (issue 25).

A compressed MATLAB file of a few hundred kB can inflate to hundreds of MB: its variables'
shapes (scipy.io.whosmat) and what their data inflate to are checked before loadmat, so the
refusal allocates nothing near the declared size (traced by tracemalloc, and loadmat is never
called). A CSV FRF or log is limited in lines, counted on the bytes before it is parsed.
"""

from __future__ import annotations

import functools
import struct
import tracemalloc
import zlib
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest
import scipy.io
from scipy.io import savemat

from stagedecouple.errors import InputError
from stagedecouple.experiment.frf import FRF_LINE_LIMIT, read_frf
from stagedecouple.experiment.logs import (
    LOG_COLUMNS,
    LOG_ROW_LIMIT,
    mat_contents,
    read_log,
    read_mat_variables,
)
from stagedecouple.io.inputs import check_rows, lines_after_header
from test_cli import assert_one_line_error, run

BOMB = 20_000_000
"""Elements of a bomb's variable: 160 MB of zeros inflated, about 160 kB compressed."""
TRACED_MB = 40.0
"""The most memory a refusal may trace (the bomb's file itself is a few hundred kB)."""


def _element(mdtype: int, payload: bytes) -> bytes:
    return struct.pack("<II", mdtype, len(payload)) + payload + b"\0" * (-len(payload) % 8)


@functools.cache
def _deflated_zeros(nbytes: int) -> tuple[bytes, int]:
    """``nbytes`` zero bytes as raw deflate (final block), and their Adler-32 from 1."""
    compress = zlib.compressobj(9, wbits=-15)
    zeros, checksum = bytes(1 << 24), 1
    parts = []
    for start in range(0, nbytes, len(zeros)):
        chunk = zeros[: min(len(zeros), nbytes - start)]
        parts.append(compress.compress(chunk))
        checksum = zlib.adler32(chunk, checksum)
    return b"".join(parts) + compress.flush(), checksum


def _zlib_of(prefix: bytes, nbytes: int) -> bytes:
    """A zlib stream of ``prefix`` then ``nbytes`` zeros; the zeros deflated once a size."""
    compress = zlib.compressobj(9, wbits=-15)
    head = compress.compress(prefix) + compress.flush(zlib.Z_FULL_FLUSH)  # byte-aligned
    zeros, _ = _deflated_zeros(nbytes)
    checksum = zlib.adler32(prefix)
    for start in range(0, nbytes, 1 << 24):  # Adler-32 of the zeros after the prefix
        checksum = zlib.adler32(bytes(min(1 << 24, nbytes - start)), checksum)
    return b"\x78\xda" + head + zeros + struct.pack(">I", checksum)


def write_mat_bomb(path: Path, variables: Sequence[tuple[str, int, int]]) -> Path:
    """A MATLAB 5 file of compressed double vectors of zeros: (name, declared elements, data
    elements) each; data elements beyond the declared shape make a crafted file."""
    header = (b"MATLAB 5.0 MAT-file, test bomb".ljust(116, b" ") + b"\0" * 8
              + struct.pack("<H", 0x0100) + b"IM")
    with open(path, "wb") as f:
        f.write(header)
        for name, declared, stored in variables:
            head = (_element(6, struct.pack("<II", 6, 0))  # mxDOUBLE_CLASS
                    + _element(5, struct.pack("<ii", declared, 1))
                    + _element(1, name.encode()))
            nbytes = 8 * stored
            data = _zlib_of(struct.pack("<II", 14, len(head) + 8 + nbytes) + head
                            + struct.pack("<II", 9, nbytes), nbytes)
            f.write(struct.pack("<II", 15, len(data)) + data)
    return path


@pytest.fixture(scope="module")
def bombs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("bombs")
    small = [(name, 4, 4) for name in LOG_COLUMNS if name != "x_m"]
    return {
        "log": write_mat_bomb(folder / "log.mat", [*small, ("x_m", BOMB, BOMB)]),
        "crafted": write_mat_bomb(folder / "crafted.mat", [*small, ("x_m", 4, BOMB)]),
        "frf": write_mat_bomb(folder / "frf.mat", [("frequency_hz", BOMB, BOMB),
                                                   ("g11", 4, 4)]),
    }


def _refusal_traced(monkeypatch: pytest.MonkeyPatch, read: object, path: Path) -> tuple[
        str, float]:
    """The message of ``read(path)``'s InputError and the peak traced memory, MB; loadmat
    must not be called."""
    def no_loadmat(*args: object, **kwargs: object) -> None:
        raise AssertionError("loadmat was called before the declared sizes were checked")

    monkeypatch.setattr(scipy.io, "loadmat", no_loadmat)
    tracemalloc.start()
    try:
        with pytest.raises(InputError) as caught:
            read(path)  # type: ignore[operator]
        peak = tracemalloc.get_traced_memory()[1] / 1e6
    finally:
        tracemalloc.stop()
    return str(caught.value), peak


def test_the_bomb_is_small_on_disk_and_declares_what_it_inflates_to(
        bombs: dict[str, Path]) -> None:
    assert bombs["log"].stat().st_size < 1_000_000 < 8 * BOMB
    contents = mat_contents("log.mat", bombs["log"].read_bytes())
    assert contents["x_m"].elements == BOMB and contents["x_m"].kind == "double"
    # it is a real bomb: its data inflate to the declared 8 bytes an element
    data, pos = bombs["log"].read_bytes(), 128
    while True:  # the last element: x_m
        size = struct.unpack("<II", data[pos: pos + 8])[1]
        if pos + 8 + size == len(data):
            break
        pos += 8 + size
    inflate, inflated = zlib.decompressobj(), 0
    pending = data[pos + 8:]
    while pending and not inflate.eof:
        inflated += len(inflate.decompress(pending, 1 << 24))
        pending = inflate.unconsumed_tail
    assert inflated > 8 * BOMB


def test_a_compressed_log_bomb_is_refused_from_its_shapes_before_loading(
        monkeypatch: pytest.MonkeyPatch, bombs: dict[str, Path]) -> None:
    message, peak = _refusal_traced(monkeypatch, read_log, bombs["log"])
    assert "x_m" in message and f"{BOMB} samples" in message and str(LOG_ROW_LIMIT) in message
    assert peak < TRACED_MB, peak


def test_a_variable_whose_data_inflate_beyond_its_shape_is_refused(
        monkeypatch: pytest.MonkeyPatch, bombs: dict[str, Path]) -> None:
    message, peak = _refusal_traced(monkeypatch, read_log, bombs["crafted"])
    assert "x_m" in message and "inflates to more than" in message
    assert peak < TRACED_MB, peak


def test_a_compressed_frf_bomb_is_refused_before_loading(
        monkeypatch: pytest.MonkeyPatch, bombs: dict[str, Path]) -> None:
    message, peak = _refusal_traced(monkeypatch, read_frf, bombs["frf"])
    assert "frequency_hz" in message and str(FRF_LINE_LIMIT) in message
    assert "decimate" in message
    assert peak < TRACED_MB, peak


def test_the_cli_refuses_the_bombs_in_one_line(
        capsys: pytest.CaptureFixture[str], tmp_path: Path, bombs: dict[str, Path]) -> None:
    code, out, err = run(capsys, "estimate", "--log", str(bombs["log"]), "--out",
                         str(tmp_path / "frf.csv"))
    assert_one_line_error(code, out, err, str(bombs["log"]), "x_m", str(LOG_ROW_LIMIT))
    code, out, err = run(capsys, "identify", "--lfx", "0", "--frf", str(bombs["frf"]))
    assert_one_line_error(code, out, err, str(bombs["frf"]), "frequency_hz", "decimate")


def test_variables_within_the_limits_read_as_before(tmp_path: Path) -> None:
    path = tmp_path / "a.mat"
    x = np.linspace(0.0, 1.0, 1000)
    savemat(path, {"x": x, "y": x + 1j, "other": np.ones((2000, 2000))}, do_compression=True)
    data = path.read_bytes()
    variables = read_mat_variables("a.mat", data, names=["x", "y"], limit=1000)
    assert sorted(variables) == ["x", "y"]  # "other" (4e6 elements) is neither checked nor read
    np.testing.assert_array_equal(variables["x"].ravel(), x)
    np.testing.assert_array_equal(variables["y"].ravel(), x + 1j)
    with pytest.raises(InputError, match="variable x declares 1000 elements"):
        read_mat_variables("a.mat", data, names=["x"], limit=999)
    with pytest.raises(InputError, match="2000 elements together"):
        read_mat_variables("a.mat", data, names=["x", "y"], limit=1000, total=1999)


def test_a_mat_frf_at_the_line_limit_is_read(tmp_path: Path) -> None:
    f = np.arange(1.0, FRF_LINE_LIMIT + 1.0)
    path = tmp_path / "frf.mat"
    savemat(path, {"frequency_hz": f, "g21": 1e-3 / (1j * f) ** 2}, oned_as="column")
    assert read_frf(path).frequency_hz.size == FRF_LINE_LIMIT
    savemat(path, {"frequency_hz": np.append(f, f[-1] + 1), "g21": 1e-3 / (1j * f[0]) ** 2})
    with pytest.raises(InputError, match=f"more than the {FRF_LINE_LIMIT} accepted"):
        read_frf(path)


def _frf_text(lines: int) -> str:
    rows = "\n".join(f"{k},{-1e-3 / k**2!r},0" for k in range(1, lines + 1))
    return f"# L_fx = 0.0\n\nfrequency_hz,g21_re,g21_im\n{rows}\n"


def test_an_frf_of_too_many_lines_is_refused_in_one_line(
        capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    path = tmp_path / "long.csv"
    path.write_text(_frf_text(FRF_LINE_LIMIT + 1))
    code, out, err = run(capsys, "identify", "--lfx", "0", "--frf", str(path))
    assert_one_line_error(code, out, err, str(path), f"{FRF_LINE_LIMIT + 1} lines",
                          f"more than the {FRF_LINE_LIMIT}", "decimate", "lines × parameters")
    code, out, err = run(capsys, "tune", "--lfx", "0", "--frf", str(path))
    assert_one_line_error(code, out, err, str(path), "decimate")


def test_lines_are_counted_after_the_header_as_the_reader_parses_them(tmp_path: Path) -> None:
    text = _frf_text(FRF_LINE_LIMIT)
    assert lines_after_header(text.encode()) == FRF_LINE_LIMIT
    assert lines_after_header(text.replace("\n", "\r\n").encode()) == FRF_LINE_LIMIT
    check_rows("frf.csv", FRF_LINE_LIMIT, FRF_LINE_LIMIT, "lines", "")  # at the limit: read
    short = tmp_path / "short.csv"
    short.write_text(_frf_text(300))
    assert read_frf(short).frequency_hz.size == lines_after_header(short.read_bytes()) == 300


def test_a_csv_log_of_too_many_rows_is_refused_before_parsing(tmp_path: Path) -> None:
    path = tmp_path / "long.csv"
    header = "# sample_rate_hz = 10000\n# period_samples = 10\n" + ",".join(LOG_COLUMNS) + "\n"
    path.write_bytes(header.encode() + b"x\n" * (LOG_ROW_LIMIT + 1))  # not even numbers
    with pytest.raises(InputError, match=f"{LOG_ROW_LIMIT + 1} lines after the header"):
        read_log(path)


def test_a_mat73_bomb_is_refused_from_its_dataset_shapes(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """HDF5 stores a dataset of zeros as its declared shape and no chunks: a few kB."""
    h5py = pytest.importorskip("h5py")
    path = tmp_path / "log.mat"
    with h5py.File(path, "w", userblock_size=512) as file:
        for name in LOG_COLUMNS:
            shape = (1, BOMB) if name == "x_m" else (1, 4)  # stored transposed: n x 1
            data = file.create_dataset(name, shape=shape, dtype="f8", chunks=(1, 4),
                                       compression="gzip", fillvalue=0.0)
            data.attrs["MATLAB_class"] = np.bytes_("double")
    with path.open("r+b") as handle:
        handle.write(b"MATLAB 7.3 MAT-file".ljust(116) + b"\0" * 8 + b"\x00\x02IM")
    assert path.stat().st_size < 100_000
    assert mat_contents("log.mat", path.read_bytes())["x_m"].shape == (BOMB, 1)
    message, peak = _refusal_traced(monkeypatch, read_log, path)
    assert "x_m" in message and f"{BOMB} samples" in message
    assert peak < TRACED_MB, peak
