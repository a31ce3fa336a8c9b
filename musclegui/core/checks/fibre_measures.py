"""Measures of a set of fibre polylines, for stage 8's quality figures (:mod:`musclegui.core.checks.quality`).

Points at fractions of each fibre's arc length, the neighbouring fibres that
pass through each other, a uniform sample of the muscle's volume and its
distance to the nearest fibre (coverage), and the fibres' turns. Each works
on the fibres as given, one fibre's points after the other, and is
vectorised over all of them; :func:`~musclegui.core.checks.quality.assess`
flattens the fibres once and hands the flat arrays (``_flat``) to those that
take them.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from musclegui.core.angles import to_degrees
from musclegui.core.mesh.geometry import INSIDE_DIRECTION, MeshQuery, inside_spans

#: Share of each fibre's length, at each end, left out of the inside checks (the ends run to the bone).
END_SHARE = 0.05
#: Equal segments each fibre is resampled to for :attr:`~musclegui.core.checks.quality.Quality.turn_p95`.
TURN_SEGMENTS = 20


def _fractions(pts: np.ndarray, fid: np.ndarray, n: int):
    """Arc-length fraction of every point along its fibre, and each fibre's length.

    ``pts`` are the fibres' points one fibre after the other, ``fid`` the fibre of each.
    """
    seg = np.zeros(len(pts))
    seg[1:] = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    starts = np.flatnonzero(np.concatenate([[True], fid[1:] != fid[:-1]]))
    seg[starts] = 0.0  # no segment joins one fibre's last point to the next one's first
    cum = np.cumsum(seg)
    sizes = np.diff(np.append(starts, len(pts)))
    cum -= np.repeat(cum[starts], sizes)
    length = np.zeros(n)
    length[fid[starts + sizes - 1]] = cum[starts + sizes - 1]
    return cum / np.maximum(length[fid], 1e-300), length


def _flatten(fibres: list[np.ndarray]):
    """All fibre points, the fibre of each, its arc-length fraction, the fibres' sizes, first points and lengths."""
    sizes = np.fromiter((len(f) for f in fibres), dtype=np.int64, count=len(fibres))
    pts = np.concatenate(fibres).astype(float)
    fid = np.repeat(np.arange(len(fibres)), sizes)
    frac, length = _fractions(pts, fid, len(fibres))
    return pts, fid, frac, sizes, np.cumsum(sizes) - sizes, length


def points_at(fibres: list[np.ndarray], fractions: np.ndarray) -> np.ndarray:
    """Each fibre's point at the given fractions of its arc length, (F, len(fractions), 3)."""
    pts, fid, frac, *_ = _flatten(fibres)
    return _points_at(pts, fid, frac, len(fibres), fractions)


def _points_at(pts, fid, frac, n, fractions) -> np.ndarray:
    # fibre index * 2 + fraction grows along the flattened points, so one interpolation serves every fibre.
    key = 2.0 * fid + frac
    want = (2.0 * np.arange(n)[:, None] + np.asarray(fractions)[None, :]).ravel()
    out = np.column_stack([np.interp(want, key, pts[:, k]) for k in range(3)])
    return out.reshape(n, len(fractions), 3)


def grid_neighbours(layer: np.ndarray, column: np.ndarray) -> np.ndarray:
    """Pairs of fibres next to each other in the volume's grid: same layer and next column, or same column and next layer."""
    layer, column = np.asarray(layer), np.asarray(column)
    ok = column >= 0
    if not ok.any():
        return np.empty((0, 2), dtype=np.int64)
    grid = np.full((int(layer[ok].max()) + 1, int(column[ok].max()) + 1), -1, dtype=np.int64)
    grid[layer[ok], column[ok]] = np.flatnonzero(ok)
    pairs = [np.column_stack([grid[:, :-1].ravel(), grid[:, 1:].ravel()]),
             np.column_stack([grid[:-1, :].ravel(), grid[1:, :].ravel()])]
    pairs = np.concatenate(pairs)
    return pairs[(pairs >= 0).all(axis=1)]


def crossing_pairs(fibres: list[np.ndarray], layer: np.ndarray, column: np.ndarray,
                   samples: int = 19, _flat=None) -> np.ndarray:
    """Neighbouring fibres of the grid that pass through each other over their inner 90 %.

    Two fibres next to each other in the grid (:func:`grid_neighbours`) are
    compared at ``samples`` fractions of their lengths (5 % apart by
    default), by the part across them of the vector from one to the other.
    Where one passes through the other, that vector
    reverses from one sample to the next, swinging through or next to zero
    (the chord between the two vectors passes within a quarter of their
    length of zero), so the pair crosses there. A pair that only twists
    round each other turns its vector round zero and is not counted. Fibres
    that are not grid neighbours are not compared: the volume is built
    layer by layer, so a fibre reaches a non-neighbour only by first
    crossing a neighbour, which this catches.

    Returns
    -------
    (C, 2) int ndarray
        The crossing pairs.
    """
    pairs = grid_neighbours(layer, column)
    if not len(pairs):
        return pairs
    fractions = np.linspace(END_SHARE, 1 - END_SHARE, samples)
    at = points_at(fibres, fractions) if _flat is None else _points_at(*_flat, len(fibres), fractions)  # (F, S, 3)
    sep = at[pairs[:, 1]] - at[pairs[:, 0]]                       # (C, S, 3)
    # Only the part across the fibres counts: at the same fraction of their
    # lengths two fibres may also be a little apart along their run.
    tangent = np.gradient(at, axis=1)
    tangent = tangent[pairs[:, 0]] + tangent[pairs[:, 1]]
    tangent /= np.maximum(np.sqrt(np.einsum("csk,csk->cs", tangent, tangent)), 1e-300)[..., None]
    sep -= np.einsum("csk,csk->cs", sep, tangent)[..., None] * tangent
    # A pass-through: between two samples the vector swings through (or next to)
    # zero, i.e. the chord from one to the next passes within a quarter of their
    # length of the origin. A pair that twists turns the vector round instead.
    # Squared lengths throughout: |a + t ab|^2 = |a|^2 + 2 t a.ab + t^2 |ab|^2.
    a, b = sep[:, :-1], sep[:, 1:]
    ab = b - a
    aa, bb = np.einsum("csk,csk->cs", a, a), np.einsum("csk,csk->cs", b, b)
    a_ab, abab = np.einsum("csk,csk->cs", a, ab), np.einsum("csk,csk->cs", ab, ab)
    t = np.clip(-a_ab / np.maximum(abab, 1e-300), 0, 1)
    closest = aa + t * (2.0 * a_ab + t * abab)
    swapped = ((np.einsum("csk,csk->cs", a, b) < 0) & (closest < 0.0625 * np.maximum(aa, bb))).any(axis=1)
    return pairs[swapped]


#: Two fibres closer than this share of the fibres' local spacing to each other ...
MERGE_SHARE = 0.1
#: ... at this share of their inner samples or more run as one (:func:`merging_pairs`).
MERGE_OVER = 0.5


def merging_pairs(fibres: list[np.ndarray], samples: int = 19, _flat=None) -> np.ndarray:
    """Pairs of fibres that run as one over half their inner 90 % or more.

    Each fibre is sampled at ``samples`` fractions of its length (5 % apart
    by default, as for :func:`crossing_pairs`). At each fraction the local
    spacing is the median distance between each fibre and its nearest
    neighbour in the belly (the fibres' points at half their lengths); a
    pair is closer than :data:`MERGE_SHARE` of it at :data:`MERGE_OVER` of
    the fractions or more. Such fibres duplicate each other: streamlines of
    the harmonic field converge where the flow narrows, and a fibre count,
    a density or an FE export would count the one path twice. The grid's
    fibres (the thesis's method) keep their spacing: no pair of them merges
    on any bundled sample. Only pairs close at half their length are
    looked at, which a pair close over half its length is unless it parts
    and meets again.

    Returns
    -------
    (M, 2) int ndarray
        The merging pairs, each as (lower index, higher index), sorted.

    Examples
    --------
    Three parallel fibres 1 mm apart, and a fourth 0.02 mm from the first:

    >>> import numpy as np
    >>> line = np.column_stack([np.zeros(11), np.zeros(11), np.linspace(0, 10, 11)])
    >>> fibres = [line + [x, 0, 0] for x in (0.0, 1.0, 2.0, 0.02)]
    >>> merging_pairs(fibres).tolist()
    [[0, 3]]
    """
    n = len(fibres)
    if n < 3:
        return np.zeros((0, 2), dtype=np.int64)
    fractions = np.linspace(END_SHARE, 1 - END_SHARE, samples)
    at = points_at(fibres, fractions) if _flat is None else _points_at(*_flat, n, fractions)  # (F, S, 3)
    belly = at[:, samples // 2]
    tree = _tree(belly)
    neighbour = tree.query(belly, k=2)[1][:, 1]
    local = np.median(np.linalg.norm(at - at[neighbour], axis=2), axis=0)  # (S,)
    pairs = tree.query_pairs(MERGE_SHARE * local[samples // 2], output_type="ndarray")
    if not len(pairs):
        return np.zeros((0, 2), dtype=np.int64)
    apart = np.linalg.norm(at[pairs[:, 0]] - at[pairs[:, 1]], axis=2)  # (P, S)
    merged = (apart < MERGE_SHARE * local[None, :]).mean(axis=1) >= MERGE_OVER
    found = pairs[merged].astype(np.int64)  # each (i, j) with i < j, as query_pairs gives them
    return found[np.lexsort((found[:, 1], found[:, 0]))]


#: Two fibre ends closer than this share of the muscle's bounding-box diagonal are one point (:func:`shared_ends`).
SAME_POINT = 1e-6


def shared_ends(starts: np.ndarray, ends: np.ndarray, tol: float) -> np.ndarray:
    """Pairs of fibres that start, or end, on one point (closer than ``tol``).

    A fibre model needs each end on its own point: a finite-element mesher
    merges coincident ends, and two fibres on one insertion point are one
    attachment counted twice. The thesis's ends never coincide (each takes
    its own attachment point); streamlines of the harmonic field that
    converge onto an area can.

    Parameters
    ----------
    starts, ends : (F, 3) ndarray
        Each fibre's first and last points.
    tol : float

    Returns
    -------
    (M, 2) int ndarray
        Each pair once, as (lower index, higher index), sorted.

    Examples
    --------
    >>> import numpy as np
    >>> starts = np.array([[0.0, 0, 0], [1.0, 0, 0], [2.0, 0, 0]])
    >>> ends = np.array([[0.0, 0, 9], [1.0, 0, 9], [0.0, 0, 9]])
    >>> shared_ends(starts, ends, 1e-9).tolist()
    [[0, 2]]
    """
    found = [_tree(p).query_pairs(tol, output_type="ndarray") for p in (starts, ends) if len(p) > 1]
    found = np.unique(np.concatenate(found).astype(np.int64), axis=0) if found else np.zeros((0, 2), np.int64)
    return found.reshape(-1, 2)


def interior_sample(query: MeshQuery, count: int, lines: int, rng: np.random.Generator) -> np.ndarray:
    """Points spread uniformly through the muscle's volume.

    Parallel lines with uniformly random origins across the muscle's
    bounding box are cast through it; points are drawn uniformly along the
    lines' inside parts, so each line gets points in proportion to its
    inside length and the sample is uniform in volume. Cheaper and exact
    compared to rejection sampling with an inside test.
    """
    lo, hi = query.bounds[:, 0], query.bounds[:, 1]
    # The inside test's direction: the triangles binned across it for that test serve these lines too.
    d = INSIDE_DIRECTION
    helper = np.array([1.0, 0.0, 0.0])
    u = np.cross(d, helper)
    u /= np.linalg.norm(u)
    v = np.cross(d, u)
    corners = np.array(np.meshgrid(*zip(lo, hi))).T.reshape(-1, 3) - query.center
    cu, cv = corners @ u, corners @ v
    origins = (query.center + np.outer(rng.uniform(cu.min(), cu.max(), lines), u)
               + np.outer(rng.uniform(cv.min(), cv.max(), lines), v))
    ray, t, sign = query.cast(origins, d)
    if len(ray) < 2:
        return np.empty((0, 3))
    inside = inside_spans(ray, sign)
    seg_lo, seg_len, seg_ray = t[:-1][inside], (t[1:] - t[:-1])[inside], ray[:-1][inside]
    if not len(seg_len) or seg_len.sum() <= 0:
        return np.empty((0, 3))
    cum = np.cumsum(seg_len)
    s = rng.uniform(0.0, cum[-1], count)
    k = np.searchsorted(cum, s, side="right").clip(0, len(cum) - 1)
    along = seg_lo[k] + (s - (cum[k] - seg_len[k]))
    return origins[seg_ray[k]] + np.outer(along, d)


def _tree(points: np.ndarray) -> cKDTree:
    """A k-d tree for one set of queries: unbalanced and uncompacted, which builds twice as fast."""
    return cKDTree(points, balanced_tree=False, compact_nodes=False)


def distance_to_fibres(points: np.ndarray, fibre_points: np.ndarray, fibre: np.ndarray, k: int = 4) -> np.ndarray:
    """Distance from each point to the nearest fibre segment.

    Segments join consecutive points of the same fibre; the ``k`` segments
    with the nearest midpoints are measured exactly.
    """
    same = fibre[1:] == fibre[:-1]
    a, b = fibre_points[:-1][same], fibre_points[1:][same]
    if not len(a):
        return cKDTree(fibre_points).query(points)[0]
    k = min(k, len(a))
    _, idx = _tree(0.5 * (a + b)).query(points, k=k)
    idx = idx.reshape(len(points), k)
    sa, sb = a[idx], b[idx]                                       # (N, k, 3)
    ab = sb - sa
    t = np.einsum("nkj,nkj->nk", points[:, None] - sa, ab) / np.maximum(np.einsum("nkj,nkj->nk", ab, ab), 1e-300)
    away = points[:, None] - (sa + np.clip(t, 0.0, 1.0)[..., None] * ab)
    return np.sqrt(np.einsum("nkj,nkj->nk", away, away).min(axis=1))


def _largest_turn(pts: np.ndarray, fid: np.ndarray) -> float:
    """Largest turning angle (radians) at an interior vertex of the flattened fibres; 0 without one."""
    seg = np.diff(pts, axis=0)
    ok = fid[1:] == fid[:-1]
    both = ok[:-1] & ok[1:]
    s0, s1 = seg[:-1][both], seg[1:][both]
    n2 = np.einsum("ij,ij->i", s0, s0) * np.einsum("ij,ij->i", s1, s1)
    good = n2 > 0
    if not good.any():
        return 0.0
    # The angle grows as its cosine falls: one arccos, of the least cosine.
    cos = np.einsum("ij,ij->i", s0[good], s1[good]) / np.sqrt(n2[good])
    return float(np.arccos(np.clip(cos.min(), -1.0, 1.0)))


def turn_percentile(fibres: list[np.ndarray], q: float = 95.0, segments: int = TURN_SEGMENTS, _flat=None) -> float:
    """Percentile ``q`` of the turn (degrees) between successive segments of the fibres resampled to ``segments``."""
    if not fibres:
        return float("nan")
    fractions = np.linspace(0.0, 1.0, segments + 1)
    at = points_at(fibres, fractions) if _flat is None else _points_at(*_flat, len(fibres), fractions)
    seg = np.diff(at, axis=1)
    a, b = seg[:, :-1], seg[:, 1:]
    norm = np.sqrt(np.einsum("fsk,fsk->fs", a, a) * np.einsum("fsk,fsk->fs", b, b))
    ok = norm > 0
    if not ok.any():
        return 0.0
    cos = np.einsum("fsk,fsk->fs", a, b)[ok] / norm[ok]
    return float(np.percentile(to_degrees(np.arccos(np.clip(cos, -1.0, 1.0))), q))
