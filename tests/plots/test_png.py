"""The figures' own PNG writer (:func:`driftproc.plots._mpl.png_bytes`): Pillow reads back the same pixels."""

from __future__ import annotations

import io

import numpy as np
import pytest
from PIL import Image

from driftproc.plots._mpl import png_bytes


@pytest.mark.parametrize("shape", [(1, 1), (7, 13), (120, 93)])
@pytest.mark.parametrize("opaque", [True, False])
def test_png_bytes_round_trip_through_pillow(shape, opaque):
    rng = np.random.default_rng(sum(shape) + opaque)
    px = rng.integers(0, 256, (*shape, 4), dtype=np.uint8)
    px[: shape[0] // 2] = px[0, 0]  # flat areas and noise, as in a figure
    if opaque:
        px[..., 3] = 255
    img = Image.open(io.BytesIO(png_bytes(px, dpi=110, text={"Software": "driftproc test"})))
    assert img.mode == ("RGB" if opaque else "RGBA") and img.size == (shape[1], shape[0])
    np.testing.assert_array_equal(np.asarray(img), px[..., :3] if opaque else px)
    assert img.info["dpi"] == pytest.approx((110, 110), abs=0.01) and img.info["Software"] == "driftproc test"


def test_png_bytes_of_a_figure_are_no_larger_than_pillows():
    """A figure-like image (white, a few lines and a colour ramp) deflates about as well as Pillow's PNG."""
    px = np.full((400, 600, 4), 255, np.uint8)
    px[50:350, 100] = (0, 0, 0, 255)
    px[200, 50:550] = (31, 119, 180, 255)
    px[100:300, 560:580, :3] = np.linspace(0, 255, 200, dtype=np.uint8)[:, None, None]
    ours = len(png_bytes(px, dpi=110))
    buf = io.BytesIO()
    Image.fromarray(px[..., :3]).save(buf, format="png", compress_level=3)
    assert ours <= 1.02 * len(buf.getvalue())  # measured: 4,749 against 4,816 bytes
