"""The report's PNG encoder: what any reader decodes is the image given (Pillow reads it here)."""

from __future__ import annotations

import io
import zlib

import numpy as np
import PIL.Image
import pytest

from stagedecouple.report.png import png_bytes


def _decoded(png: bytes) -> PIL.Image.Image:
    _check_chunks(png)
    image = PIL.Image.open(io.BytesIO(png))
    image.load()  # decodes every row (Pillow does not check every chunk's CRC)
    return image


def _check_chunks(png: bytes) -> None:
    """The signature, then length, type, data and CRC-32 of each chunk, IHDR first, IEND last."""
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    at, kinds = 8, []
    while at < len(png):
        length = int.from_bytes(png[at:at + 4], "big")
        kind, data = png[at + 4:at + 8], png[at + 8:at + 8 + length]
        crc = int.from_bytes(png[at + 8 + length:at + 12 + length], "big")
        assert crc == zlib.crc32(kind + data), kind
        kinds.append(kind)
        at += 12 + length
    assert at == len(png) and kinds[0] == b"IHDR" and kinds[-1] == b"IEND"


@pytest.mark.parametrize(("channels", "mode"), [(3, "RGB"), (4, "RGBA")])
@pytest.mark.parametrize("shape", [(1, 1), (1, 7), (5, 1), (37, 53)])
def test_pixels_round_trip(channels: int, mode: str, shape: tuple[int, int]) -> None:
    rng = np.random.default_rng(sum(shape) + channels)
    pixels = rng.integers(0, 256, size=(*shape, channels), dtype=np.uint8)  # every wrap of "up"
    image = _decoded(png_bytes(pixels, 150.0, "test"))
    assert image.mode == mode and image.size == (shape[1], shape[0])
    np.testing.assert_array_equal(np.asarray(image), pixels)


def test_a_strided_view_is_encoded_as_its_values() -> None:
    rgba = np.random.default_rng(0).integers(0, 256, size=(20, 30, 4), dtype=np.uint8)
    np.testing.assert_array_equal(np.asarray(_decoded(png_bytes(rgba[..., :3], 72, "t"))),
                                  rgba[..., :3])


def test_resolution_and_software_text() -> None:
    image = _decoded(png_bytes(np.zeros((4, 4, 3), dtype=np.uint8), 150.0, "Matplotlib x"))
    assert image.info["dpi"] == pytest.approx((150.0, 150.0), abs=0.02)  # stored per metre
    assert image.info["Software"] == "Matplotlib x"


def test_every_row_is_filtered_by_the_row_above() -> None:
    pixels = np.random.default_rng(1).integers(0, 256, size=(6, 5, 3), dtype=np.uint8)
    png = png_bytes(pixels, 150.0, "t")
    start = png.index(b"IDAT") + 4
    length = int.from_bytes(png[start - 8:start - 4], "big")
    rows = np.frombuffer(zlib.decompress(png[start:start + length]), dtype=np.uint8)
    rows = rows.reshape(6, 1 + 5 * 3)
    assert (rows[:, 0] == 2).all()  # filter type "up"
    flat = pixels.reshape(6, 15).astype(int)
    np.testing.assert_array_equal(rows[1:, 1:], (flat[1:] - flat[:-1]) % 256)


@pytest.mark.parametrize("pixels", [np.zeros((2, 2, 3)), np.zeros((2, 2, 2), dtype=np.uint8),
                                    np.zeros((0, 2, 3), dtype=np.uint8),
                                    np.zeros((2, 0, 4), dtype=np.uint8)])
def test_rejects_what_is_not_8_bit_rgb_or_rgba(pixels: np.ndarray) -> None:
    with pytest.raises(ValueError, match="uint8 RGB or RGBA"):
        png_bytes(pixels, 150.0, "t")
