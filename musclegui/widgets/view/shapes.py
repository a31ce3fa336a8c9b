"""The polydata the view's actors are drawn from, and the look the builder's parts share.

Small pyvista shapes made in NumPy (polylines, segments, many lines in one
polydata), the lighter colour of a handle, and the handle size and
highlight colour that the guides, the result and the editing markers agree on.
"""

from __future__ import annotations

import numpy as np
import pyvista as pv

#: Size (pixels) of point handles; overlays are drawn larger around them.
HANDLE_SIZE = 13.0
#: What the user picked (a fibre, a split): the same yellow on the result and on the split mark.
HIGHLIGHT_COLOUR = "#ffe600"


def polyline(points: np.ndarray, closed: bool = False) -> pv.PolyData:
    pts = np.asarray(points, float)
    n = len(pts)
    if n == 0:
        return pv.PolyData()
    if n == 1:
        return pv.PolyData(pts)
    ids = list(range(n)) + ([0] if closed and n > 2 else [])
    return pv.PolyData(pts, lines=np.array([len(ids)] + ids))


def segments(a: np.ndarray, b: np.ndarray) -> pv.PolyData:
    """Line segments a[i] -> b[i]."""
    n = len(a)
    if n == 0:
        return pv.PolyData()
    pts = np.empty((2 * n, 3))
    pts[0::2], pts[1::2] = a, b
    lines = np.column_stack([np.full(n, 2), np.arange(0, 2 * n, 2), np.arange(1, 2 * n, 2)]).ravel()
    return pv.PolyData(pts, lines=lines)


def many_polylines(lines: list[np.ndarray]) -> pv.PolyData:
    lines = [np.asarray(l, float) for l in lines if len(l) >= 2]
    if not lines:
        return pv.PolyData()
    sizes = np.fromiter((len(l) for l in lines), dtype=np.int64, count=len(lines))
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    cells = np.empty(sizes.sum() + len(sizes), dtype=np.int64)
    heads = starts + np.arange(len(sizes))
    cells[heads] = sizes
    mask = np.ones(len(cells), bool)
    mask[heads] = False
    cells[mask] = np.arange(sizes.sum())
    return pv.PolyData(np.concatenate(lines), lines=cells)


def lighter(colour, amount: float = 0.55) -> tuple:
    """``colour`` mixed with white: handles read as distinct from their line."""
    c = np.asarray(colour, float)[:3]
    return tuple(c + (1.0 - c) * amount)
