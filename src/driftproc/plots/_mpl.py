"""The one way driftproc's figures get matplotlib and reach disk.

matplotlib is imported on first use only (its import costs about 0.5 s, which the commands that
draw nothing never pay), always with the non-interactive Agg backend, and every figure is written
atomically (a temporary file, then a rename), so an interrupted command leaves no partial figure.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["pyplot", "write_figure"]


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def write_figure(fig, path: str | os.PathLike, *, close: bool = True, **savefig_kw) -> Path:
    """Write ``fig`` to ``path`` atomically (format from the suffix, PNG without one); close it after.

    ``savefig_kw`` go to ``Figure.savefig`` (``dpi``, ``bbox_inches``).
    """
    from driftproc.io.stagefile import atomic_write

    path = Path(path)
    savefig_kw.setdefault("format", path.suffix.lstrip(".").lower() or "png")
    try:
        atomic_write(path, lambda f: fig.savefig(f, **savefig_kw))
    finally:
        if close:
            pyplot().close(fig)
    return path
