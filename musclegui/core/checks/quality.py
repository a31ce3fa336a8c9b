"""Stage 8 (ours, not the thesis's): say whether a decomposition can be trusted.

Every run ends here. :func:`assess` measures the figures a user checks
before trusting the fibres (:class:`Quality`) and raises two notices:

``area-far``
    An attachment area's outline lies outside the muscle, farther than
    ``Parameters.area_far_tolerance``: the outline was probably drawn on the
    wrong face or the wrong bone, and the fibres will run out of the muscle
    to reach it.
``fibres-outside``
    Fibres leave the muscle by more than :data:`OUTSIDE_TOLERANCE` over their
    inner 90 %, tendon runs left out (they leave it where it ends, by design).

Everything is vectorised: the inside test is :meth:`MeshQuery.contains`
(parallel rays, binned once per mesh), distances come from
:meth:`MeshQuery.distance` on the few points found outside, and the
nearest-fibre searches use :class:`scipy.spatial.cKDTree`.
"""

from __future__ import annotations

from dataclasses import MISSING, asdict, dataclass, field, fields

import numpy as np
from scipy.spatial import cKDTree

from musclegui.core.angles import to_degrees
from musclegui.core.errors import Notice
from musclegui.core.mesh.geometry import INSIDE_DIRECTION, MeshQuery, inside_spans
from musclegui.core.model import Decomposition, MuscleCase, Side
from musclegui.core.progress import Progress, polling
from musclegui.core.checks.validate import surface_distances

#: Fibre points leaving the muscle by more than this (mm) make a ``fibres-outside`` notice.
OUTSIDE_TOLERANCE = 0.5
#: Share of each fibre's length, at each end, left out of the inside checks (the ends run to the bone).
END_SHARE = 0.05
#: Fewest fibre points the checks may be cut down to (or 12 per fibre, if more); see :func:`assess`.
MAX_POINTS = 8000
#: Parallel lines cast through the muscle, and points sampled on their inside parts, for coverage.
COVERAGE_LINES = 200
COVERAGE_POINTS = 400
#: Points per inside-test call, between two cancel polls.
CHUNK = 4000
#: Muscle vertices the area-far check measures outlines against before it asks for exact distances.
VERTEX_BOUND = 1024
#: Fibres shown by name in a notice.
SHOWN = 10
#: An end this close to its area's cut patch (a fraction of the patch's diagonal) is on it.
RING_TOLERANCE = 1e-3
#: Equal segments each fibre is resampled to for :attr:`Quality.turn_p95`.
TURN_SEGMENTS = 20


@dataclass
class Quality:
    """The figures a user checks before trusting a decomposition.

    Lengths and distances are in the muscle's units (mm, or m for a muscle
    in metres); angles in degrees.

    Attributes
    ----------
    inside_fraction : float
        Share of the fibre points inside the muscle or within
        :data:`OUTSIDE_TOLERANCE` of its surface (the top and bottom layers
        lie on it), over each fibre's inner 90 % of length (the ends run out
        to the bone by design).
    points_checked : int
        Fibre points the inside test looked at: the smoothed fibres'
        vertices and the middles of their segments, where a fibre bulges out
        of the muscle (every k-th point instead for runs of more than
        :data:`MAX_POINTS` points and 12 per fibre).
    ends_in_ring : dict of str to float or None
        Per side (``"START"``, ``"END"``), the share of the fibre ends that lie
        on their own area as the engine cut it: inside the ring it used (the
        reordered one, when the outline was given out of order), on the
        bone's surface, or on the band of a line attachment; within
        :data:`RING_TOLERANCE` of the cut patch. None for a side without
        fibres.
    spacing_min, spacing_median : float
        Nearest-neighbour distances between the fibres where they cross the
        belly (each fibre's point at half its length).
    crossing_pairs : int
        Neighbouring fibres of the grid that swap sides over their inner
        90 % (:func:`crossing_pairs`).
    coverage_p95 : float
        95th percentile of the distance from a seeded uniform sample of points
        inside the muscle to the nearest fibre (its polyline through the
        points looked at).
    length_min, length_median, length_max : float
        Fibre lengths, attachment segments included.
    bend_max : float
        Largest bend at an attachment (degrees).
    bends_over_threshold : int
        Fibres whose bend at either attachment is over the pennation threshold.
    inner_bend_max : float
        Largest turn between two consecutive segments inside a fibre (degrees).
    fascicle_inside_fraction : float
        :attr:`inside_fraction` over the fascicles only (the points not on a
        tendon run, :mod:`musclegui.core.method.tendon`), the whole fibre length.
    turn_p95 : float
        95th percentile of the turn (degrees) between successive segments of
        every fibre resampled to :data:`TURN_SEGMENTS` equal segments: how
        sharply the fibres bend at the scale of their own length, whatever
        the smoothing's subdivision.
    tendon_fibres : int
        Fibres with a tendon run at either end.
    area_fibres : dict of str to dict
        Per area (``"START 0"``, ...): ``fibres`` attached there, their
        ``share`` of the side, and the share ``asked`` for (None where the
        side was matched freely).
    """

    inside_fraction: float
    points_checked: int
    ends_in_ring: dict
    spacing_min: float
    spacing_median: float
    crossing_pairs: int
    coverage_p95: float
    length_min: float
    length_median: float
    length_max: float
    bend_max: float
    bends_over_threshold: int
    inner_bend_max: float
    fascicle_inside_fraction: float = float("nan")
    turn_p95: float = float("nan")
    tendon_fibres: int = 0
    area_fibres: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """Plain, JSON-ready values."""
        def plain(v):
            if isinstance(v, dict):
                return {k: plain(x) for k, x in v.items()}
            if isinstance(v, (float, np.floating)):
                return float(v) if np.isfinite(v) else None  # JSON has no NaN
            return v
        return {k: plain(v) for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, data: dict) -> "Quality":
        """The figures :meth:`to_dict` wrote (a saved project's); None back to NaN.

        Raises
        ------
        ValueError
            If a figure is missing or not a number.
        """
        def number(name):
            v = data.get(name)
            if v is None:
                return float("nan")
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ValueError(f"quality figure {name!r} is not a number: {v!r}")
            return float(v)
        ends = data.get("ends_in_ring")
        if not isinstance(ends, dict):
            raise ValueError("quality figure 'ends_in_ring' is not a mapping of side to share")
        values = {}
        for f in fields(cls):
            if f.name not in data and (f.default is not MISSING or f.default_factory is not MISSING):
                continue  # a figure added after the project was saved
            if f.name == "ends_in_ring":
                values[f.name] = {str(k): (None if v is None else number_or_none(v, k)) for k, v in ends.items()}
            elif f.name == "area_fibres":
                values[f.name] = _area_fibres(data.get(f.name))
            elif f.type in ("int", int):
                values[f.name] = int(number(f.name)) if data.get(f.name) is not None else 0
            else:
                values[f.name] = number(f.name)
        return cls(**values)


def number_or_none(v, name) -> float:
    """A saved figure as a float; ValueError when it is not a number."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ValueError(f"quality figure {name!r} is not a number: {v!r}")
    return float(v)


def _area_fibres(data) -> dict:
    """The saved per-area counts, checked: {label: {"fibres": int, "share": float, "asked": float|None}}."""
    if not isinstance(data, dict):
        raise ValueError("quality figure 'area_fibres' is not a mapping of area to counts")
    out = {}
    for label, entry in data.items():
        if not isinstance(entry, dict):
            raise ValueError(f"quality figure 'area_fibres' of {label!r} is not a mapping")
        fibres = entry.get("fibres")
        if isinstance(fibres, bool) or not isinstance(fibres, int):
            raise ValueError(f"quality figure 'area_fibres' of {label!r} has no whole fibre count")
        asked = entry.get("asked")
        out[str(label)] = {"fibres": fibres, "share": number_or_none(entry.get("share"), "share"),
                           "asked": None if asked is None else number_or_none(asked, "asked")}
    return out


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


def _areas_far(case: MuscleCase, result: Decomposition, query: MeshQuery, scale: float) -> list[Notice]:
    """``area-far`` notices: areas whose outline lies off the muscle (every area's points in one call)."""
    notices: list[Notice] = []
    far_tol = result.params.area_far_tolerance * scale
    rings, owners = [], []
    for k, area in enumerate(case.areas):
        pts = area.outline if area.outline is not None and len(area.outline) else None
        if pts is None and k < len(result.area_meshes) and result.area_meshes[k].n_points:
            pts = np.asarray(result.area_meshes[k].points)[:: max(1, result.area_meshes[k].n_points // 200)]
        if pts is not None:
            rings.append(np.asarray(pts, dtype=float))
            owners.append(np.full(len(pts), k))
    if rings:
        owner = np.concatenate(owners)
        ring_points = np.concatenate(rings)
        # The test ray's nearest crossing bounds a point's distance from above: a point whose
        # bound is within the tolerance cannot make the median exceed it, so only the others
        # need an exact distance (usually none: most outlines touch the muscle).
        # The outlines rarely change between two runs on one muscle (live mode moves guides):
        # their distances are kept in the query's memo, by content and tolerance.
        memo = query.memo.setdefault("outline distances", {})
        key = (ring_points.tobytes(), far_tol)
        if key not in memo:
            inside, away = query.contains(ring_points, reach=True)
            # A second bound, for the outlines beyond the muscle's ends, whose test rays miss it: the
            # distance to the nearest of up to VERTEX_BOUND of the muscle's vertices (surface points).
            count = max(64, min(VERTEX_BOUND, 4_000_000 // len(ring_points)))  # a long outline: fewer, less memory
            some = query.points[:: max(1, len(query.points) // count)]
            # |a - b|^2 as |a|^2 + |b|^2 - 2 a.b: one matrix product instead of a (P, V, 3) difference.
            # Its rounding is far below a micrometre here, and the tolerance is millimetres.
            square = (np.einsum("ij,ij->i", ring_points, ring_points)[:, None] - 2.0 * ring_points @ some.T
                      + np.einsum("ij,ij->i", some, some)[None]).min(axis=1)
            near_vertex = np.sqrt(np.maximum(square, 0.0))
            away = np.minimum(away, near_vertex)
            # Exact distances never exceed their bounds, so an area whose bounds' median is within
            # the tolerance cannot fire: only the others' outside points need them.
            exact = ~inside & (away > far_tol)
            for k in np.unique(owner[exact]):
                mine = (owner == k) & ~inside
                if np.median(away[mine]) <= far_tol:
                    exact[mine] = False
            if exact.any():
                away[exact] = query.distance(ring_points[exact])
            if len(memo) > 64:
                memo.clear()  # a long session of outline edits: keep the memo small
            memo[key] = inside, away
        inside, away = memo[key]
        for k in np.unique(owner):
            out = away[(owner == k) & ~inside]
            if not len(out) or np.median(out) <= far_tol:
                continue
            unit = "m" if scale != 1.0 else "mm"
            notices.append(Notice(
                "area-far",
                f"{case.areas[k].label}: its outline lies {np.median(out):.3g} {unit} outside the muscle "
                f"(median of the outline points outside it; farthest {out.max():.3g} {unit}), more than the "
                f"tolerance {far_tol:.3g} {unit}: the outline may be on the wrong face or the wrong bone, and "
                "fibres run outside the muscle to reach it", area=int(k)))
    return notices


def assess(case: MuscleCase, result: Decomposition, query: MeshQuery, scale: float = 1.0,
           progress: Progress | None = None) -> tuple[Quality, list[Notice]]:
    """Measure a decomposition and say where it cannot be trusted.

    Parameters
    ----------
    case : MuscleCase
        The case it was made from (its areas' outlines and labels).
    result : Decomposition
        Fibres, their areas (``start_area_global``/``end_area_global``), angles.
    query : MeshQuery
        Of the muscle the run used.
    scale : float
        1 for a muscle in mm, 1e-3 for one in metres (the tolerances are in mm).
    progress : Progress, optional
        Polled for cancel between the checks.

    Returns
    -------
    quality : Quality
    notices : list of Notice
        ``area-far`` and ``fibres-outside``, when they apply.
    """
    progress = polling(progress)
    params = result.params
    notices: list[Notice] = []
    fibres = result.fibres
    n = len(fibres)

    if n == 0:
        notices += _areas_far(case, result, query, scale)
        nan = float("nan")
        empty = Quality(nan, 0, {"START": None, "END": None}, nan, nan, 0, nan, nan, nan, nan, nan, 0, nan)
        return empty, notices

    sizes = np.fromiter((len(f) for f in fibres), dtype=np.int64, count=n)
    every = np.concatenate(fibres, dtype=float)
    progress()
    step_vec = np.diff(every, axis=0)
    along = np.concatenate([[0.0], np.cumsum(np.sqrt(np.einsum("ij,ij->i", step_vec, step_vec)))])
    ends = np.cumsum(sizes)
    firsts = ends - sizes   # each fibre's first point, in ``every``
    # Per point of ``every``: on the fascicle (True) or on a tendon run, as the run marked it.
    marks = np.concatenate(result.in_muscle).astype(bool) \
        if result.in_muscle is not None and len(result.in_muscle) == n else None
    length = along[ends - 1] - along[ends - sizes]
    # The smoothed fibres' vertices and the middles of their segments (IS points
    # apart): the smoothing passes through the vertices, and a fibre that bulges
    # out of the muscle does it between them. Large runs take fewer. Everything
    # below looks at these points only.
    step = max(1, params.interpolation_subdivision // 2)
    limit = max(MAX_POINTS, 12 * n)
    stride = step * max(1, int(np.ceil(len(every) / step / limit)))
    if stride > step and params.interpolation_subdivision % stride == 0:
        stride += 1  # never only the vertices
    fibre_of = np.repeat(np.arange(n), sizes)
    start_of = firsts[fibre_of]     # each point's fibre's first point, in ``every``
    local = np.arange(len(every)) - start_of
    coarse = local % stride == 0
    coarse[ends - 1] = True
    # Where the points lie far apart (the straight runs out to the bones), every point counts:
    # a stride in points would leave millimetres unlooked at, just where fibres leave the muscle.
    seg = np.diff(along)
    seg[ends[:-1] - 1] = 0.0  # no segment from one fibre's last point to the next one's first
    spread = np.zeros(len(every), dtype=bool)
    if len(seg):
        long = seg > 2.0 * np.median(seg)
        spread[:-1] |= long
        spread[1:] |= long
    coarse |= spread
    # The inside test looks at the vertices too: stage 5 puts them inside the
    # muscle only where the top grid lies on it (over a cleft it may not).
    pts, fid = every[coarse], fibre_of[coarse]
    progress()
    frac, _ = _fractions(pts, fid, n)
    first = np.flatnonzero(np.concatenate([[True], fid[1:] != fid[:-1]]))
    sizes = np.diff(np.append(first, len(pts)))
    inner = (frac >= END_SHARE) & (frac <= 1 - END_SHARE)
    check, check_fid = pts[inner], fid[inner]
    check_at = np.flatnonzero(coarse)[inner]  # each checked point's index in ``every``
    inside, gap = np.zeros(len(check), dtype=bool), np.zeros(len(check))
    chunks = range(0, len(check), CHUNK)
    for c, lo in enumerate(chunks):
        # In pieces, so that a large run can still be cancelled here.
        progress(0.05 + 0.3 * c / len(chunks))
        inside[lo:lo + CHUNK], gap[lo:lo + CHUNK] = query.contains(check[lo:lo + CHUNK], reach=True)
    progress(0.35)
    # After the fibres' inside test: the outlines' points then go through the triangle bins it built.
    notices += _areas_far(case, result, query, scale)
    progress(0.4)

    # Fibres that leave the muscle. A point whose test ray meets the surface
    # within the tolerance is at most that far from it; only the others need
    # an exact distance (the top and bottom layers lie on the surface).
    out_tol = OUTSIDE_TOLERANCE * scale
    worst = np.zeros(n)
    # Tendon runs leave the muscle where it ends, by design: the notice is about the fascicles. Only
    # the runs built as tendons count so; an outside stretch of the thesis's run is a fibre leaving.
    tendon_point = np.zeros(len(every), dtype=bool)
    if marks is not None and result.tendon_ends is not None:
        built = np.asarray(result.tendon_ends, dtype=bool)
        at_end = (along - along[start_of]) > 0.5 * length[fibre_of]
        tendon_point = ~marks & built[fibre_of, at_end.astype(np.int64)]
    near = inside | (gap <= out_tol)
    far = np.flatnonzero(~near)
    if len(far):
        dist = np.empty(len(far))
        for lo in range(0, len(far), CHUNK):
            progress()
            dist[lo:lo + CHUNK] = query.distance(check[far[lo:lo + CHUNK]])  # outside: not ``inside``
        np.maximum.at(worst, check_fid[far], np.where(tendon_point[check_at[far]], 0.0, dist))
        near[far] = dist <= out_tol
        # An excursion peaks between the points looked at as often as on one: around each
        # point found outside, every point up to the next ones looked at is measured too, so
        # that the notice gives the largest distance (few points, and none on a clean run).
        out = check_at[far[dist > out_tol]]
        out = out[~tendon_point[out]]
        if len(out):
            progress()
            window = (out[:, None] + np.arange(1 - stride, stride)[None]).clip(
                start_of[out][:, None], ends[fibre_of[out]][:, None] - 1)
            window = np.setdiff1d(window.ravel(), check_at)
            share = (along[window] - along[start_of[window]]) / np.maximum(length[fibre_of[window]], 1e-300)
            window = window[(share >= END_SHARE) & (share <= 1 - END_SHARE) & ~tendon_point[window]]
            if len(window):
                w_inside, w_gap = query.contains(every[window], reach=True)
                w_far = window[~w_inside & (w_gap > out_tol)]
                if len(w_far):
                    np.maximum.at(worst, fibre_of[w_far], query.distance(every[w_far]))
    leaving = np.flatnonzero(worst > out_tol)
    if len(leaving):
        unit = "m" if scale != 1.0 else "mm"
        shown = ", ".join(map(str, leaving[:SHOWN])) + (" ..." if len(leaving) > SHOWN else "")
        notices.append(Notice(
            "fibres-outside",
            f"{len(leaving)} fibre(s) leave the muscle by more than {out_tol:.3g} {unit} over their inner 90 %"
            f"{' (tendon runs left out)' if tendon_point.any() else ''}, "
            f"by up to {worst.max():.3g} {unit} (fibre {int(np.argmax(worst))}): fibres {shown}",
            fibres=tuple(int(i) for i in leaving)))
    progress(0.5)

    # Ends on their own area as the engine cut it, per side, and how the fibres were shared out.
    ends_in_ring, area_fibres = _ends_on_areas(case, result, every[firsts], every[ends - 1])
    progress(0.6)

    # Spacing in the belly and crossings.
    past = np.flatnonzero(frac >= 0.5)
    _, at = np.unique(fid[past], return_index=True)
    mid = pts[past[at]]
    if n > 1:
        nn = _tree(mid).query(mid, k=2)[0][:, 1]
        spacing_min, spacing_median = float(nn.min()), float(np.median(nn))
    else:
        spacing_min = spacing_median = float("nan")
    crossings = crossing_pairs(fibres, result.layer, result.column, _flat=(pts, fid, frac))
    progress(0.8)

    # Coverage of the volume.
    # The sample depends on the muscle and the seed only: a query kept between runs (the
    # GUI's cache, live mode) keeps it too, in its own memo.
    memo = query.memo.setdefault("coverage sample", {})
    sample = memo.get(params.seed)
    if sample is None:
        rng = np.random.default_rng(np.random.SeedSequence([params.seed, 8]))
        sample = memo[params.seed] = interior_sample(query, COVERAGE_POINTS, COVERAGE_LINES, rng)
    coverage = float(np.percentile(distance_to_fibres(sample, pts, fid), 95)) \
        if len(sample) else float("nan")
    progress(0.95)

    # The fascicles: every point looked at that is not on a tendon run, the ends' shares included.
    fascicle_inside = float(near.mean()) if len(near) else float("nan")
    if marks is not None:
        on_fascicle = marks[coarse]
        outer = ~inner & on_fascicle
        o_near = ~query.outside_by(pts[outer], out_tol) if outer.any() else np.zeros(0, dtype=bool)
        inner_fascicle = near[on_fascicle[inner]]
        both = np.concatenate([inner_fascicle, o_near])
        fascicle_inside = float(both.mean()) if len(both) else float("nan")
    tendon_fibres = int(np.count_nonzero(np.asarray(result.tendon_length) > 0)) \
        if result.tendon_length is not None else 0

    angles = np.maximum(result.start_angle, result.end_angle)
    quality = Quality(
        inside_fraction=float(near.mean()) if len(near) else float("nan"),
        points_checked=int(len(check)),
        ends_in_ring=ends_in_ring,
        spacing_min=spacing_min, spacing_median=spacing_median,
        crossing_pairs=int(len(crossings)),
        coverage_p95=coverage,
        length_min=float(length.min()), length_median=float(np.median(length)), length_max=float(length.max()),
        bend_max=float(to_degrees(angles.max())),
        bends_over_threshold=int(np.count_nonzero(result.start_exceeds | result.end_exceeds)),
        inner_bend_max=float(to_degrees(_largest_turn(pts, fid))),
        fascicle_inside_fraction=fascicle_inside,
        turn_p95=turn_percentile(fibres, _flat=(pts, fid, frac)),
        tendon_fibres=tendon_fibres,
        area_fibres=area_fibres)
    return quality, notices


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


def _ends_on_areas(case: MuscleCase, result: Decomposition, starts: np.ndarray, ends: np.ndarray):
    """Per side, the share of fibre ends on their own area's cut patch; per area, its fibres and shares."""
    ends_in_ring, area_fibres = {}, {}
    asked = result.area_shares or {}
    for side, areas, tips in ((Side.START, result.start_area_global, starts),
                              (Side.END, result.end_area_global, ends)):
        hits, total = 0, 0
        areas = np.asarray(areas) if areas is not None else np.zeros(0, dtype=np.int64)
        for k in np.unique(areas):
            mine = areas == k
            mesh = result.area_meshes[k] if k < len(result.area_meshes) else None
            if mesh is None or mesh.n_cells == 0:
                continue
            dist = surface_distances(mesh, tips[mine])
            diagonal = float(np.linalg.norm(np.ptp(np.asarray(mesh.points), axis=0)))
            hits += int(np.count_nonzero(dist <= RING_TOLERANCE * max(diagonal, 1e-300)))
            total += int(mine.sum())
        ends_in_ring[side.name] = hits / total if total else None
        for k in case.areas_on(side):
            count = int(np.count_nonzero(areas == k))
            area_fibres[f"{side.name} {case.areas[k].index}"] = {
                "fibres": count, "share": count / len(areas) if len(areas) else float("nan"),
                "asked": None if k not in asked else float(asked[k])}
    return ends_in_ring, area_fibres
