"""The one way driftproc's figures get matplotlib and reach disk.

matplotlib is imported on first use only (its import costs about 0.5 s, which the commands that
draw nothing never pay), always with the non-interactive Agg backend, and every figure is written
atomically (a temporary file, then a rename), so an interrupted command leaves no partial figure.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

__all__ = ["PNG_COMPRESS_LEVEL", "pyplot", "write_figure"]


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


#: zlib level of the PNGs written directly (:func:`write_figure`): 1-3 deflate fast, 4-9 slowly; a
#: run's figures at level 3 take 10-40 ms each and are 5-20 % larger than at PIL's default 6 (20-90 ms)
PNG_COMPRESS_LEVEL = 3

#: matplotlib's savefig settings under which a PNG written from the canvas is what savefig writes
_SAVEFIG_DEFAULTS = {"savefig.dpi": "figure", "savefig.facecolor": "auto", "savefig.edgecolor": "auto",
                     "savefig.transparent": False, "savefig.bbox": None, "savefig.orientation": "portrait"}


def write_figure(fig, path: str | os.PathLike, *, close: bool = True, **savefig_kw) -> Path:
    """Write ``fig`` to ``path`` atomically (format from the suffix, PNG without one); close it after.

    ``savefig_kw`` go to ``Figure.savefig`` (``dpi``, ``bbox_inches``).  A PNG at the figure's
    own dpi with matplotlib's default savefig settings is written from one draw of the canvas
    (savefig draws a laid-out figure twice), as RGB when the figure is opaque (savefig writes
    RGBA), at :data:`PNG_COMPRESS_LEVEL`: the same pixels in about half the time.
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
    from PIL import Image, PngImagePlugin

    canvas = fig.canvas if isinstance(fig.canvas, FigureCanvasAgg) else FigureCanvasAgg(fig)
    canvas.draw()
    rgba = np.asarray(canvas.buffer_rgba())
    img = Image.fromarray(np.ascontiguousarray(rgba[..., :3]) if (rgba[..., 3] == 255).all() else rgba)
    info = PngImagePlugin.PngInfo()  # what savefig writes
    info.add_text("Software", f"Matplotlib version{matplotlib.__version__}, https://matplotlib.org/")
    img.save(f, format="png", compress_level=PNG_COMPRESS_LEVEL, pnginfo=info, dpi=(fig.dpi, fig.dpi))
