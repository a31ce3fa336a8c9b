"""Where the harmonic method's fibres end: one attachment point each, spread over the END area.

A streamline lands on its END area where the flow takes it
(:func:`~musclegui.core.method.harmonic.field.end_points`). Streamlines
converge where the flow narrows, and the voxels that take the flow out reach
past a small area's rim, so on a small insertion many land on or near the
rim. Ended on the nearest of points spread over the area (as they were until
25 Dec 2026), 137 pairs of the iliacus's 164 harmonic fibres shared an end
point; ended on the closest point of the patch, 19 pairs still did (on the
rim's corners). A muscle's fibres insert over the whole area, and a fibre
model with coincident ends is degenerate.

With the ``"flux"`` boundary, whose outflow is spread evenly over each END
area's voxels, the ends are spread as the thesis spreads them (stage 6): each END area
gets a fresh stratified, area-weighted point per fibre that reached it, and
each fibre takes one by the thesis's assignment (distance times bend, from
where it landed and in the direction it arrived). The move from the landing
point to the fibre's own point is then taken up along the fibre's last
stretch, in a linear ramp over :data:`TAIL_STEPS` grid steps (or three times
the move, if longer; never past the fibre's start), so the fibre does not
kink at its end. The ramp is hand-written (no library bends a polyline's
tail onto a point). With ``"potential"`` the fibres keep their landing
points, where they meet the area at right angles (the boundary's purpose);
the trust check names those that share one (``fibres-share-ends``).
"""

from __future__ import annotations

import numpy as np
import pyvista as pv

from musclegui.core.cache import EngineCache
from musclegui.core.method.areas import sample_attachment_points
from musclegui.core.method.matching import assign
from musclegui.core.progress import Progress

__all__ = ["TAIL_STEPS", "spread_ends", "bend_tails"]

#: Grid steps over which a fibre's last stretch takes up the move from its landing point to its own point.
TAIL_STEPS = 6.0


def spread_ends(paths: list[np.ndarray], landing: np.ndarray, end_area: np.ndarray, end_meshes: list[pv.PolyData],
                rngs: list[np.random.Generator], cache: EngineCache | None = None,
                progress: Progress | None = None) -> np.ndarray:
    """Each fibre's own point on its END area, nearest (by the thesis's cost) to where it landed.

    Parameters
    ----------
    paths : list of (k, 3) ndarray
        The traced paths (their last point is the fibre's arrival direction's end).
    landing : (n, 3) ndarray
        Where each path lands on its area (NaN for a path that reached none).
    end_area : (n,) int ndarray
        Index into ``end_meshes``, -1 for none.
    end_meshes : list of pyvista.PolyData
        The END areas' patches.
    rngs : list of numpy.random.Generator
        One per END area, for its points.
    cache : EngineCache, optional
        Keeps each patch's triangle map between runs.
    progress : Progress, optional
        Polled by the assignment (cancel).

    Returns
    -------
    (n, 3) ndarray
        NaN where ``end_area`` is -1.
    """
    out = np.full((len(paths), 3), np.nan)
    for k, mesh in enumerate(end_meshes):
        mine = np.flatnonzero(end_area == k)
        if not len(mine):
            continue
        points = sample_attachment_points(mesh, len(mine), rngs[k], cache)
        arrived = np.array([paths[i][-1] for i in mine])
        # The thesis's cost of a fibre end p1 and a point b: |p1 b| times the angle between the
        # fibre's last direction (p2 -> p1) and p1 -> b; here p1 is the landing point, p2 the path's end.
        out[mine] = points[assign(landing[mine], arrived, points, progress=progress)]
    return out


def bend_tails(paths: list[np.ndarray], landing: np.ndarray, ends: np.ndarray, step: float) -> list[np.ndarray]:
    """The paths with their last stretch moved, in a ramp, by each fibre's move from ``landing`` to ``ends``.

    A point at arc length ``s`` before the landing point (along the path and
    its last run to the landing point) moves by ``max(0, 1 - s / R)`` of the
    move, with ``R`` the larger of :data:`TAIL_STEPS` steps and three times
    the move, but at most the path's whole length, so its first point stays.
    Paths with NaN ends are returned as they are.

    Returns
    -------
    list of (k, 3) ndarray
        New arrays; ``paths`` is not changed.
    """
    out = list(paths)
    todo = np.flatnonzero(np.isfinite(ends[:, 0]))
    if not len(todo):
        return out
    sizes = np.array([len(paths[i]) for i in todo])
    flat = np.concatenate([paths[i] for i in todo]).astype(float)
    fid = np.repeat(np.arange(len(todo)), sizes)
    last = np.cumsum(sizes) - 1
    seg = np.zeros(len(flat))                     # seg[i]: from point i to the next one of its fibre
    seg[:-1] = np.linalg.norm(np.diff(flat, axis=0), axis=1)
    seg[last] = np.linalg.norm(landing[todo] - flat[last], axis=1)   # the last point's run to its landing
    # Arc length from each point to its fibre's landing point: the suffix sums within each fibre.
    total = np.cumsum(seg[::-1])[::-1]
    after = np.zeros(len(todo))
    after[:-1] = total[last[:-1] + 1]
    from_end = total - after[fid]
    move = ends[todo] - landing[todo]
    reach = np.maximum(TAIL_STEPS * step, 3.0 * np.linalg.norm(move, axis=1))
    reach = np.minimum(reach, from_end[last - sizes + 1])             # never past the first point
    w = np.clip(1.0 - from_end / np.maximum(reach[fid], 1e-300), 0.0, 1.0)
    bent = flat + w[:, None] * move[fid]
    for i, part in zip(todo, np.split(bent, np.cumsum(sizes)[:-1])):
        out[i] = part
    return out
