"""The one way driftproc's figures get matplotlib and reach disk.

matplotlib is imported on first use only (its import costs about 0.5 s, which the commands that
draw nothing never pay), always with the non-interactive Agg backend, and every figure is written
atomically (a temporary file, then a rename), so an interrupted command leaves no partial figure.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

__all__ = ["PNG_COMPRESS_LEVEL", "png_bytes", "pyplot", "write_figure"]


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


#: zlib level of the PNGs written directly (:func:`write_figure`): 1-3 deflate a run's figures in
#: 2-9 ms, 6 in 8-30 ms for files 3-10 % smaller
PNG_COMPRESS_LEVEL = 3

#: matplotlib's savefig settings under which a PNG written from the canvas is what savefig writes
_SAVEFIG_DEFAULTS = {"savefig.dpi": "figure", "savefig.facecolor": "auto", "savefig.edgecolor": "auto",
                     "savefig.transparent": False, "savefig.bbox": None, "savefig.orientation": "portrait"}


def write_figure(fig, path: str | os.PathLike, *, close: bool = True, **savefig_kw) -> Path:
    """Write ``fig`` to ``path`` atomically (format from the suffix, PNG without one); close it after.

    ``savefig_kw`` go to ``Figure.savefig`` (``dpi``, ``bbox_inches``).  A PNG at the figure's
    own dpi with matplotlib's default savefig settings is written from one draw of the canvas
    (savefig draws a laid-out figure twice), as RGB when the figure is opaque (savefig writes
    RGBA), by :func:`png_bytes`: the same pixels in about half the time.
    """
    from driftproc.io.stagefile import atomic_write

    path = Path(path)
    savefig_kw.setdefault("format", path.suffix.lstrip(".").lower() or "png")
    direct = _direct_png(fig, savefig_kw)
    try:
        atomic_write(path, (lambda f: _write_png(fig, f)) if direct else (lambda f: fig.savefig(f, **savefig_kw)))
    finally:
        if close:
            pyplot().close(fig)
    return path


def _direct_png(fig, savefig_kw: dict) -> bool:
    import matplotlib

    if savefig_kw.get("format") != "png" or set(savefig_kw) - {"format", "dpi"}:
        return False
    if savefig_kw.get("dpi", fig.dpi) != fig.dpi:
        return False
    rc: Any = matplotlib.rcParams
    return all(rc[k] == v for k, v in _SAVEFIG_DEFAULTS.items())


def _write_png(fig, f) -> None:
    """Draw ``fig`` once with Agg and write its pixels to the binary file ``f`` as PNG."""
    import matplotlib
    import numpy as np
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = fig.canvas if isinstance(fig.canvas, FigureCanvasAgg) else FigureCanvasAgg(fig)
    canvas.draw()
    rgba = np.asarray(canvas.buffer_rgba())
    text = {"Software": f"Matplotlib version{matplotlib.__version__}, https://matplotlib.org/"}  # as savefig
    f.write(png_bytes(rgba, dpi=fig.dpi, text=text))


def png_bytes(rgba, *, dpi: float, text: dict[str, str] | None = None, level: int = PNG_COMPRESS_LEVEL) -> bytes:
    """An 8-bit RGB PNG of ``rgba`` (height x width x 4, uint8) when it is opaque, else RGBA.

    Every row is filtered by its difference from the row above (PNG filter type 2, "Up"), then
    deflated at ``level``: on a figure (large flat areas, lines) as small as Pillow's PNG, whose
    choice of a filter for each row costs 3-4 times as long as the rest (15-25 ms of a run's
    trajectory figure).  ``dpi`` goes into the ``pHYs`` chunk (pixels per metre) as Pillow writes
    it, each ``text`` item into a ``tEXt`` chunk (Latin-1).

    >>> import zlib
    >>> import numpy as np
    >>> px = np.zeros((2, 3, 4), np.uint8); px[..., 3] = 255; px[1, :, 0] = 7
    >>> png = png_bytes(px, dpi=72)
    >>> png[1:4], png[12:16], png[-8:-4]
    (b'PNG', b'IHDR', b'IEND')
    >>> raw = zlib.decompress(png[png.index(b"IDAT") + 4:-16])  # rows: filter type, then R G B per pixel
    >>> list(raw[:10]), list(raw[10:])
    ([2, 0, 0, 0, 0, 0, 0, 0, 0, 0], [2, 7, 0, 0, 7, 0, 0, 7, 0, 0])
    """
    import struct
    import zlib

    import numpy as np

    rgba = np.ascontiguousarray(rgba, dtype=np.uint8)
    h, w = rgba.shape[:2]
    # opaque: every pixel's alpha 255 (as little-endian 32-bit words: at least 0xFF000000)
    opaque = bool((rgba.view(np.dtype("<u4")) >= 0xFF000000).all()) if rgba.size else True
    ch = 3 if opaque else 4
    up = np.empty_like(rgba)  # filter type "Up": each byte less the one above it (mod 256); the first row as it is
    if h:
        up[0] = rgba[0]
        np.subtract(rgba[1:], rgba[:-1], out=up[1:])
    rows = np.empty((h, 1 + w * ch), np.uint8)
    rows[:, 0] = 2
    body = rows[:, 1:].reshape(h, w, ch)
    for c in range(ch):  # a channel at a time: numpy's loops then run along the rows, not over 3 bytes
        body[:, :, c] = up[:, :, c]

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    ppm = int(dpi / 0.0254 + 0.5)
    out = [b"\x89PNG\r\n\x1a\n", chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2 if opaque else 6, 0, 0, 0)),
           chunk(b"pHYs", struct.pack(">IIB", ppm, ppm, 1))]
    out += [chunk(b"tEXt", k.encode("latin-1") + b"\0" + v.encode("latin-1")) for k, v in (text or {}).items()]
    out += [chunk(b"IDAT", zlib.compress(rows.data, level)), chunk(b"IEND", b"")]
    return b"".join(out)
