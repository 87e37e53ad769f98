"""Plain-text tables for reports (no click, no pandas): columns as wide as their longest cell."""

from __future__ import annotations

__all__ = ["format_table"]


def format_table(header, rows, *, align=None, min_width: int = 0, gap: int = 2) -> str:
    """A text table whose columns widen to their longest cell (long drifter names stay aligned).

    Parameters
    ----------
    header : sequence of str
        Column titles.
    rows : iterable of sequences
        Cells, already formatted as strings (``None`` is shown as ``-``).
    align : str, optional
        One character per column, ``"<"`` (left) or ``">"`` (right); default:
        the first column left, the others right.
    min_width : int
        Smallest column width.
    gap : int
        Spaces between columns.

    Returns
    -------
    str
        Lines joined by newlines, no trailing spaces.

    Examples
    --------
    >>> print(format_table(["drifter", "fixes"], [["D01", "3476"], ["a-very-long-name", "12"]]))
    drifter           fixes
    D01                3476
    a-very-long-name     12

    """
    rows = [["-" if c is None else str(c) for c in r] for r in rows]
    header = [str(h) for h in header]
    n = len(header)
    if any(len(r) != n for r in rows):
        raise ValueError(f"every row needs {n} cells")
    align = align or "<" + ">" * (n - 1)
    widths = [max([min_width, len(header[i])] + [len(r[i]) for r in rows]) for i in range(n)]
    sep = " " * gap
    out = [sep.join(f"{c:{a}{w}}" for c, a, w in zip(line, align, widths)).rstrip()
           for line in [header, *rows]]
    return "\n".join(out)
