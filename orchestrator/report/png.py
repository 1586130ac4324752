"""A figure's pixels as a PNG file: truecolour, 8 bits, each row unfiltered, zlib level 1.

Written here rather than through Pillow (which matplotlib's savefig calls): Pillow's encoder
tries four PNG filters on every row and keeps the best, and has no setting to skip them. A
report's figures are flat colours and antialiased lines, for which no filter compresses as well
or better: on a 10 s run's figures (880 x 440 pixels, 2026-12-23) 3.1 ms a figure against
11.6 ms for Pillow's RGBA at the same level, and 54 kB against 65 kB. The format is the PNG
specification's minimum: the signature, IHDR, pHYs (the resolution), tEXt (the software), IDAT
and IEND, each chunk with its CRC-32.
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np

SIGNATURE = b"\x89PNG\r\n\x1a\n"
TRUECOLOUR = 2  # IHDR colour type: red, green, blue
METRES_PER_INCH = 0.0254


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def png_bytes(rgb: np.ndarray, dpi: float, software: str) -> bytes:
    """The PNG file of an (height, width, 3) array of uint8 colours."""
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f"png_bytes: an (h, w, 3) uint8 array, not {rgb.shape} {rgb.dtype}")
    return _png(np.ascontiguousarray(rgb).view(_COLOUR)[..., 0], dpi, software)


def write_png(path: Path, rgba: np.ndarray, dpi: float, software: str) -> None:
    """An opaque (height, width, 4) RGBA image (a figure's canvas) as a PNG file. Its colours
    are copied a pixel (three bytes) at a time, not a byte at a time as from rgba[..., :3]:
    3.8 ms against 7.1 ms for 880 x 1210 pixels (2026-12-24)."""
    if rgba.ndim != 3 or rgba.shape[2] != 4 or rgba.dtype != np.uint8 or rgba[..., 3].min() != 255:
        raise ValueError(f"write_png: {path}: an opaque (h, w, 4) uint8 RGBA image only")
    pixels = np.ascontiguousarray(rgba).view(_COLOUR_AND_ALPHA)[..., 0]["colour"]
    Path(path).write_bytes(_png(pixels, dpi, software))


_COLOUR = np.dtype("V3")  # a pixel's red, green and blue bytes, as one item
_COLOUR_AND_ALPHA = np.dtype([("colour", _COLOUR), ("alpha", np.uint8)])


def _png(pixels: np.ndarray, dpi: float, software: str) -> bytes:
    """The PNG file of an (height, width) array of _COLOUR items (any strides)."""
    height, width = pixels.shape
    rows = np.empty((height, 1 + 3 * width), dtype=np.uint8)
    rows[:, 0] = 0  # each row's filter: none
    rows[:, 1:].view(_COLOUR)[...] = pixels
    per_metre = round(dpi / METRES_PER_INCH)
    return b"".join(
        [
            SIGNATURE,
            _chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, TRUECOLOUR, 0, 0, 0)),
            _chunk(b"pHYs", struct.pack(">IIB", per_metre, per_metre, 1)),
            _chunk(b"tEXt", b"Software\0" + software.encode("latin-1")),
            _chunk(b"IDAT", zlib.compress(rows.data, 1)),
            _chunk(b"IEND", b""),
        ]
    )
