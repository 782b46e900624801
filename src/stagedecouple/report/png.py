"""PNG files of rendered figures, every row with the same filter: the report's encoder.

A PNG stores each row of pixels *filtered* (as itself, or less its left neighbour, the
row above, their mean or Paeth's predictor), then deflates the whole. Encoders such as
Pillow's try every filter on every row and keep the one whose bytes look smallest; for
the report's figures that choice costs more than the deflating (Pillow took 0.70 s of
CPU for ``reproduce``'s 13 figures, deflating them unfiltered takes 0.24 s). A figure
is mostly flat colour with lines across it, and one filter, *up* (each byte less the
byte above it, modulo 256), leaves it mostly zeros: computed for the whole image at
once in numpy, it gives files 6 % larger than Pillow's (2,529 against 2,375 KiB) in
0.25 s. The pixels are the same; any PNG reader
decodes them (the tests decode with Pillow).
"""

from __future__ import annotations

import struct
import zlib

import numpy as np
from numpy.typing import NDArray

__all__ = ["png_bytes"]

_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_UP = 2
"""The PNG filter type "up" (section 9.2 of the PNG specification)."""
_COLOUR_TYPE = {3: 2, 4: 6}
"""PNG colour type by channels: truecolour (RGB), truecolour with alpha (RGBA)."""


def png_bytes(pixels: NDArray[np.uint8], dpi: float, software: str, level: int = 3) -> bytes:
    """The PNG file of an 8-bit RGB or RGBA image, each row filtered by the row above.

    Parameters
    ----------
    pixels : ndarray of uint8, shape (height, width, 3 or 4)
        The image, top row first; C-contiguous is fastest (a strided view, such as
        the RGB channels of an RGBA buffer, is copied first: numpy's copy of 3-byte
        pixels is about twice Pillow's ``convert("RGB")``).
    dpi : float
        Its resolution, stored as pixels per metre (the ``pHYs`` chunk).
    software : str
        The ``Software`` text (Latin-1).
    level : int
        zlib's compression level, 0–9.

    Returns
    -------
    bytes

    Examples
    --------
    >>> import io, PIL.Image
    >>> rgb = np.zeros((2, 3, 3), dtype=np.uint8); rgb[1, 2] = (255, 0, 0)
    >>> image = PIL.Image.open(io.BytesIO(png_bytes(rgb, 150, "stagedecouple")))
    >>> image.mode, image.size, image.getpixel((2, 1)), image.info["Software"]
    ('RGB', (3, 2), (255, 0, 0), 'stagedecouple')
    """
    height, width, channels = pixels.shape
    if pixels.dtype != np.uint8 or channels not in _COLOUR_TYPE or not height or not width:
        raise ValueError(f"png_bytes takes uint8 RGB or RGBA pixels, at least 1 x 1, got "
                         f"{pixels.dtype} {height} x {width} with {channels} channels")
    flat = pixels.reshape(height, width * channels)  # a copy unless C-contiguous
    rows = np.empty((height, 1 + width * channels), dtype=np.uint8)
    rows[:, 0] = _UP  # the first row's "above" is zeros: itself
    rows[0, 1:] = flat[0]
    np.subtract(flat[1:], flat[:-1], out=rows[1:, 1:])  # modulo 256, as the filter is
    per_metre = round(dpi / 0.0254)
    return b"".join((
        _SIGNATURE,
        _chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, _COLOUR_TYPE[channels],
                                    0, 0, 0)),
        _chunk(b"pHYs", struct.pack(">IIB", per_metre, per_metre, 1)),
        _chunk(b"tEXt", b"Software\0" + software.encode("latin-1")),
        _chunk(b"IDAT", zlib.compress(rows.data, level)),
        _chunk(b"IEND", b""),
    ))


def _chunk(kind: bytes, data: bytes) -> bytes:
    """A PNG chunk: length, type, data and the CRC-32 of type and data."""
    return struct.pack(">I", len(data)) + kind + data + struct.pack(
        ">I", zlib.crc32(kind + data))
