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
nearest-fibre searches use :class:`scipy.spatial.cKDTree`. The measures taken on
the fibres alone (crossings, coverage, turns) are in
:mod:`musclegui.core.checks.fibre_measures`.
"""

from __future__ import annotations

from dataclasses import MISSING, asdict, dataclass, field, fields

import numpy as np

from musclegui.core.angles import to_degrees
from musclegui.core.errors import Notice, listed
from musclegui.core.mesh.geometry import MeshQuery
from musclegui.core.model import Decomposition, MuscleCase, Side
from musclegui.core.progress import Progress, polling
from musclegui.core.checks.fibre_measures import (END_SHARE, MERGE_OVER, MERGE_SHARE, SAME_POINT, _fractions,
                                                  _largest_turn, _tree, crossing_pairs, merging_pairs, shared_ends,
                                                  distance_to_fibres, interior_sample, turn_percentile)
from musclegui.core.mesh.closest import surface_distances

#: Fibre points leaving the muscle by more than this (mm) make a ``fibres-outside`` notice.
OUTSIDE_TOLERANCE = 0.5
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
        90 % (:func:`~musclegui.core.checks.fibre_measures.crossing_pairs`).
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
        every fibre resampled to
        :data:`~musclegui.core.checks.fibre_measures.TURN_SEGMENTS` equal
        segments: how sharply the fibres bend at the scale of their own
        length, whatever the smoothing's subdivision.
    tendon_fibres : int
        Fibres with a tendon run at either end.
    area_fibres : dict of str to dict
        Per area (``"START 0"``, ...): ``fibres`` attached there, their
        ``share`` of the side, and the share ``asked`` for (None where the
        side was matched freely).
    merging_pairs : int
        Pairs of fibres that run as one over half their inner 90 % or more
        (:func:`~musclegui.core.checks.fibre_measures.merging_pairs`).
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
    merging_pairs: int = 0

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
        ``area-far``, ``fibres-outside``, ``fibres-merge`` and ``fibres-share-ends``, when they apply.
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
        shown = listed(leaving, SHOWN)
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
    merging = merging_pairs(fibres, _flat=(pts, fid, frac))
    if len(merging):
        shown = listed((f"{a} & {b}" for a, b in merging), SHOWN)
        notices.append(Notice(
            "fibres-merge",
            f"{len(merging)} pair(s) of fibres run as one (closer than {MERGE_SHARE:.0%} of the fibres' spacing "
            f"over {MERGE_OVER:.0%} of their length or more), so the result counts those paths twice: fibres {shown}",
            fibres=tuple(int(i) for i in np.unique(merging))))
    shared = shared_ends(every[firsts], every[ends - 1], SAME_POINT * query.diagonal)
    if len(shared):
        shown = listed((f"{a} & {b}" for a, b in shared), SHOWN)
        why = (": the held-potential boundary ends each fibre where its streamline lands, and these converge "
               "(the flux boundary gives each fibre a point of its own)"
               if params.fibre_method == "harmonic" and params.harmonic_boundary == "potential" else "")
        notices.append(Notice(
            "fibres-share-ends",
            f"{len(shared)} pair(s) of fibres start or end on one point{why}; a finite-element mesher merges "
            f"such ends: fibres {shown}",
            fibres=tuple(int(i) for i in np.unique(shared))))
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
        area_fibres=area_fibres,
        merging_pairs=int(len(merging)))
    return quality, notices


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
