"""Outline rings: self-crossing test and ordering of points given out of order.

An outline is a closed ring of points on a bone. Points that come from a
landmark list of another tool are often not in order along the ring; such a
ring crosses itself and cannot be cut. This module finds crossings in
O(n log n) and puts the points back in order along the bone's surface.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from musclegui.core.errors import Notice
from musclegui.core.mesh.planefit import principal_axes


def view_coords(ring: np.ndarray) -> np.ndarray:
    """2D coordinates of a ring seen along the normal of its best-fit plane."""
    centre, axes = principal_axes(ring)
    return (ring - centre) @ axes[:2].T


#: Most (point, edge) pairs the crossing-number test holds at once: memory stays at a few tens of
#: MB whatever the ring's and the points' counts (an outline of 11,000 points took 2.3 GB).
CROSSING_CHUNK = 1 << 21


def inside_ring(points: np.ndarray, ring: np.ndarray) -> np.ndarray:
    """Whether points, projected onto the ring's best-fit plane, lie inside the ring's polygon.

    Crossing-number test, vectorised over points and edges, in chunks of
    points so that at most :data:`CROSSING_CHUNK` (point, edge) pairs are held.
    """
    centre, axes = principal_axes(ring)
    uv = (np.asarray(ring, float) - centre) @ axes[:2].T
    q = (np.asarray(points, float).reshape(-1, 3) - centre) @ axes[:2].T
    a, b = uv, np.roll(uv, -1, axis=0)
    ya, yb = a[None, :, 1], b[None, :, 1]
    inside = np.zeros(len(q), dtype=bool)
    step = max(1, CROSSING_CHUNK // max(len(uv), 1))
    for lo in range(0, len(q), step):
        chunk = q[lo:lo + step]
        y = chunk[:, None, 1]
        straddle = (ya > y) != (yb > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            x_cross = a[None, :, 0] + (y - ya) * (b[None, :, 0] - a[None, :, 0]) / (yb - ya)
        inside[lo:lo + step] = (np.count_nonzero(straddle & (chunk[:, None, 0] < x_cross), axis=1) % 2) == 1
    return inside


def _orient(p, q, r):
    return np.sign((q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0]))


def candidate_pairs(uv: np.ndarray) -> np.ndarray:
    """Pairs of edges of the closed 2D polygon ``uv`` whose boxes share a grid cell.

    Broad phase of the crossing test: every edge is cut into pieces no longer
    than a grid cell, each piece is registered in the (at most 2 x 2) cells its
    box covers, and edges sharing a cell become candidates. Two edges that
    cross share the cell of their crossing point, so no crossing is missed.
    For a ring of n points the work is O(n log n) (a sort), not the O(n^2) of
    testing every pair. Hand-written because scipy/VTK have no segment-segment
    broad phase in 2D; a KD-tree on midpoints needs a radius as long as the
    longest edge, which degrades to all pairs when one edge is long.

    Returns
    -------
    (p, 2) int ndarray
        Edge index pairs ``i < j``; adjacent edges are left out.
    """
    k = len(uv)
    a, b = uv, np.roll(uv, -1, axis=0)
    length = np.linalg.norm(b - a, axis=1)
    span = float(np.ptp(uv, axis=0).max()) if k else 0.0
    cell = max(float(length.mean()) if k else 0.0, 1e-9 * span, 1e-300)
    pieces = np.maximum(np.ceil(length / cell).astype(np.int64), 1)
    edge = np.repeat(np.arange(k), pieces)
    first = np.repeat(np.cumsum(pieces) - pieces, pieces)
    j = np.arange(len(edge)) - first
    t0, t1 = j / pieces[edge], (j + 1) / pieces[edge]
    p0 = a[edge] + t0[:, None] * (b - a)[edge]
    p1 = a[edge] + t1[:, None] * (b - a)[edge]
    lo = np.floor((np.minimum(p0, p1) - uv.min(0)) / cell).astype(np.int64)
    hi = np.floor((np.maximum(p0, p1) - uv.min(0)) / cell).astype(np.int64)
    cells, owners = [], []
    for dx in (0, 1):
        for dy in (0, 1):
            ok = (lo[:, 0] + dx <= hi[:, 0]) & (lo[:, 1] + dy <= hi[:, 1])
            cells.append((lo[ok, 0] + dx) * (2 ** 31) + lo[ok, 1] + dy)
            owners.append(edge[ok])
    cells, owners = np.concatenate(cells), np.concatenate(owners)
    key = np.unique(cells * k + owners)  # one entry per (cell, edge)
    cells, owners = key // k, key % k
    pairs = []
    for off in range(1, len(cells)):
        same = cells[off:] == cells[:-off]
        if not same.any():
            break
        pairs.append(np.column_stack([owners[:-off][same], owners[off:][same]]))
    if not pairs:
        return np.empty((0, 2), dtype=np.int64)
    pairs = np.sort(np.concatenate(pairs), axis=1)
    pairs = np.unique(pairs, axis=0)
    gap = pairs[:, 1] - pairs[:, 0]
    return pairs[(gap > 1) & ~((pairs[:, 0] == 0) & (pairs[:, 1] == k - 1))]


def first_crossing(uv: np.ndarray) -> tuple[int, int] | None:
    """The first pair of non-adjacent edges of a closed 2D polygon that cross, or None."""
    pairs = candidate_pairs(uv)
    if not len(pairs):
        return None
    a, b = uv, np.roll(uv, -1, axis=0)
    i, j = pairs[:, 0], pairs[:, 1]
    d1, d2 = _orient(a[i], b[i], a[j]), _orient(a[i], b[i], b[j])
    d3, d4 = _orient(a[j], b[j], a[i]), _orient(a[j], b[j], b[i])
    cross = (d1 * d2 < 0) & (d3 * d4 < 0)
    if not cross.any():
        return None
    n = int(np.flatnonzero(cross)[np.lexsort((j[cross], i[cross]))[0]])
    return int(i[n]), int(j[n])


def _nearest_neighbour_tour(points: np.ndarray) -> np.ndarray:
    # Greedy start for 2-opt; O(k^2) time but O(k) memory (no distance matrix).
    k = len(points)
    left = np.ones(k, dtype=bool)
    tour = np.empty(k, dtype=np.int64)
    cur = 0
    for n in range(k):
        tour[n] = cur
        left[cur] = False
        if n == k - 1:
            break
        idx = np.flatnonzero(left)
        cur = int(idx[np.argmin(((points[idx] - points[cur]) ** 2).sum(1))])
    return tour


def _two_opt(points: np.ndarray, tour: np.ndarray, neighbours: int = 10, max_moves: int | None = None) -> np.ndarray:
    """Improve a closed tour by 2-opt moves between each point and its nearest neighbours.

    Hand-written: scipy has no travelling-salesman heuristic. Each round
    evaluates every candidate move at once (vectorised) and applies the best.
    """
    k = len(tour)
    if k < 4:
        return tour
    tour = tour.copy()
    nb = min(neighbours, k - 1)
    _, cand = cKDTree(points).query(points, nb + 1)
    cand = cand[:, 1:]
    max_moves = min(20 * k, 3000) if max_moves is None else max_moves
    pos = np.empty(k, dtype=np.int64)
    for _ in range(max_moves):
        pos[tour] = np.arange(k)
        a = tour
        b = tour[(np.arange(k) + 1) % k]
        c = cand[a]                                     # (k, nb)
        jc = pos[c]
        d = tour[(jc + 1) % k]
        dab = np.linalg.norm(points[a] - points[b], axis=1)[:, None]
        dcd = np.linalg.norm(points[c] - points[d], axis=-1)
        dac = np.linalg.norm(points[a][:, None] - points[c], axis=-1)
        dbd = np.linalg.norm(points[b][:, None] - points[d], axis=-1)
        gain = dab + dcd - dac - dbd
        gain[(c == b[:, None]) | (d == a[:, None])] = 0.0
        best = int(np.argmax(gain))
        if gain.flat[best] <= 1e-12 * max(float(dab.max()), 1e-300):
            break
        i, jj = best // nb, int(jc.flat[best])
        lo, hi = sorted((i, jj))
        tour[lo + 1:hi + 1] = tour[lo + 1:hi + 1][::-1]
    return tour


def surface_tour(points: np.ndarray) -> np.ndarray:
    """Order points on a bone into a short closed ring (nearest neighbour, then 2-opt).

    Distances are straight lines between the points, which lie on the bone:
    between neighbours along a ring this is the distance along the surface to
    first order, whatever the bone's curvature, and it needs nothing from the
    mesh (mesh-edge distances are meaningless on sliver triangles). What fails
    on curved bones is sorting by angle in a plane, where points on opposite
    sides of a bent area project onto each other.

    Returns
    -------
    (k,) int ndarray
        The new order, starting at point 0.
    """
    tour = _two_opt(points, _nearest_neighbour_tour(points))
    start = int(np.argmin(tour))
    tour = np.roll(tour, -start)
    if len(tour) > 2 and tour[1] > tour[-1]:  # keep the given direction where there is one
        tour = np.concatenate([tour[:1], tour[1:][::-1]])
    return tour


def _same_cycle(order: np.ndarray) -> bool:
    k = len(order)
    step = np.diff(np.concatenate([order, order[:1]])) % k
    return bool(np.all(step == 1) or np.all(step == k - 1))


def untangle_outline(outline: np.ndarray, label: str = "outline") -> tuple[np.ndarray, list[Notice]]:
    """Make an outline a simple ring: put points given out of order back in order.

    A ring that crosses itself (seen along the normal of its best-fit plane)
    has its points ordered along the bone's surface by :func:`surface_tour`.
    When that order is the given one, the crossing only came from the view
    (a ring bent round the bone) and the outline is kept as it is.

    Parameters
    ----------
    outline : (k, 3) ndarray
    label : str
        Name used in notices.

    Returns
    -------
    outline : (k, 3) ndarray
        The input itself when it was a simple ring.
    notices : list of Notice
    """
    uv = view_coords(outline)
    hit = first_crossing(uv)
    if hit is None:
        return outline, []
    i, j = hit
    order = surface_tour(outline)
    k = len(outline)
    where = f"between its points {i}-{i + 1} and {j}-{(j + 1) % k}"
    if _same_cycle(order):
        # The order along the bone is the given one: the crossing was an
        # artefact of the view (a ring bent round a bone by more than a half turn).
        return outline, []
    moved = int(np.count_nonzero(order != np.arange(k)))
    still = "" if first_crossing(uv[order]) is None else " (seen from its mean plane it still crosses itself)"
    return outline[order], [Notice("outline-reordered",
                                   f"{label}: the outline crosses itself ({where}); its {k} points were reordered "
                                   f"along the bone's surface ({moved} moved){still}, check the order of its points")]
