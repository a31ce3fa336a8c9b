"""Stage 7 (thesis 5.8; docs/method.md): assemble each fibre with its attachment points and smooth it."""

from __future__ import annotations

import numpy as np

from musclegui.core.method import splines
from musclegui.core.method.attach import arc_lengths, point_at


def assemble(fibres: np.ndarray, window: np.ndarray, start: np.ndarray, end: np.ndarray) -> list[np.ndarray]:
    """Cut every fibre to its arc-length window and join its attachment points.

    Parameters
    ----------
    fibres : (F, M, 3) array
    window : (F, 2) array
        Arc-length window [a, b] kept of each fibre.
    start, end : (F, 3) arrays
        Attachment points.

    Returns
    -------
    list of (k, 3) ndarray
        START attachment, window start, the vertices strictly inside the
        window, window end, END attachment.
    """
    lengths = arc_lengths(fibres)
    pa, _, _ = point_at(fibres, lengths, window[:, 0], from_end=False)
    pb, _, _ = point_at(fibres, lengths, window[:, 1], from_end=True)
    m = fibres.shape[1]
    idx = np.arange(m)
    lo = (lengths <= window[:, :1]).sum(axis=1)           # first vertex strictly inside
    hi = (lengths < window[:, 1:]).sum(axis=1)            # one past the last one
    out: list[np.ndarray] = [None] * len(fibres)  # type: ignore[list-item]
    # Fibres with the same window indices are assembled together.
    keys = lo * (m + 1) + hi
    for key in np.unique(keys):
        rows = np.flatnonzero(keys == key)
        l, h = int(lo[rows[0]]), int(hi[rows[0]])
        body = fibres[rows][:, idx[l:h]]
        stack = np.concatenate([start[rows, None], pa[rows, None], body, pb[rows, None], end[rows, None]], axis=1)
        for r, s in zip(rows, stack):
            out[r] = s
    return out


def smooth(polylines: list[np.ndarray], subdivision: int, method: str) -> list[np.ndarray]:
    """Interpolate each polyline lengthwise, putting IS-1 new points inside each segment.

    Polylines with the same vertex count are fitted as one batch.
    """
    if subdivision <= 1:
        return [np.asarray(p, dtype=float) for p in polylines]
    out: list[np.ndarray] = [None] * len(polylines)  # type: ignore[list-item]
    counts = np.array([len(p) for p in polylines])
    for k in np.unique(counts):
        rows = np.flatnonzero(counts == k)
        batch = np.stack([polylines[r] for r in rows])
        dense = splines.fit(batch, method).subdivide(subdivision)
        for r, d in zip(rows, dense):
            out[r] = d
    return out
