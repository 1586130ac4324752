"""Our PNG writer against Pillow's reader (which checks every chunk's CRC) and matplotlib's
own savefig of the same figure."""

from __future__ import annotations

import io
import struct
import zlib

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from PIL import Image

from orchestrator.report.png import png_bytes, write_png


def _decoded(data: bytes) -> Image.Image:
    image = Image.open(io.BytesIO(data))
    image.load()  # every chunk read, CRCs checked
    return image


def test_pixels_resolution_and_software_come_back_through_pillow():
    rgb = np.random.default_rng(2).integers(0, 256, size=(37, 53, 3), dtype=np.uint8)
    image = _decoded(png_bytes(rgb, 110.0, "wdpr-cosim test"))
    assert image.mode == "RGB" and image.size == (53, 37)
    assert np.array_equal(np.asarray(image), rgb)
    assert image.info["Software"] == "wdpr-cosim test"
    assert image.info["dpi"] == pytest.approx((110.0, 110.0), abs=0.01)


def test_a_figure_written_here_has_the_pixels_of_matplotlibs_savefig(tmp_path):
    fig = Figure(figsize=(4, 2))
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    ax.plot(np.linspace(0, 1, 500), np.sin(np.linspace(0, 20, 500)), lw=0.8, label="sin")
    ax.set_title("a title")
    ax.legend()
    saved = io.BytesIO()
    fig.savefig(saved, format="png", dpi=110)
    fig.set_dpi(110)
    fig.canvas.draw()
    write_png(tmp_path / "ours.png", np.asarray(fig.canvas.buffer_rgba()), 110, "test")
    ours = _decoded((tmp_path / "ours.png").read_bytes())
    theirs = _decoded(saved.getvalue()).convert("RGB")
    assert ours.size == theirs.size == (440, 220)
    assert np.array_equal(np.asarray(ours), np.asarray(theirs))


def test_a_corrupted_chunk_fails_its_crc_in_pillow():
    data = bytearray(png_bytes(np.zeros((4, 4, 3), dtype=np.uint8), 100, "x"))
    idat = data.index(b"IDAT")
    (length,) = struct.unpack(">I", data[idat - 4 : idat])
    data[idat + 4 + length - 1] ^= 0xFF  # the last byte of the compressed rows
    with pytest.raises((SyntaxError, OSError, zlib.error)):
        _decoded(bytes(data))


@pytest.mark.parametrize(
    "bad", [np.zeros((4, 4), np.uint8), np.zeros((4, 4, 4), np.uint8), np.zeros((4, 4, 3))]
)
def test_anything_but_an_rgb_uint8_image_is_refused_with_its_shape(bad):
    with pytest.raises(ValueError, match=r"\(h, w, 3\) uint8 array, not"):
        png_bytes(bad, 100, "x")


def test_a_transparent_image_is_refused_rather_than_written_without_its_alpha(tmp_path):
    rgba = np.full((4, 4, 4), 255, dtype=np.uint8)
    rgba[1, 2, 3] = 128
    with pytest.raises(ValueError, match="opaque"):
        write_png(tmp_path / "x.png", rgba, 100, "x")
    assert not (tmp_path / "x.png").exists()
