"""Every check on the guide fibres, as pure functions that return what they found.

The input rules of docs/method.md ("Inputs"): at least two guides, each with
at least two distinct points, ordered across the surface, lying on the
muscle, not crossing, sharing a vertex count, and all running from the START
areas to the END areas. Three places apply them: the engine's gate
(:func:`musclegui.core.checks.validate.check_case` refuses or repairs), the pipeline
(turns guides drawn backwards round) and the GUI's live markers
(:mod:`musclegui.logic.problems`). Each takes from here what it needs and
decides what a finding means for it (an error, a notice, a red mark).

Guides are given as a sequence of (k_i, 3) arrays of finite coordinates,
in their order across the surface. Nothing given is modified.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
import pyvista as pv

from musclegui.core.errors import Notice
from musclegui.core.mesh.planefit import principal_axes
from musclegui.core.mesh.polyline import arc_length, point_at, resample


@dataclass(frozen=True)
class GuideProblem:
    """One finding on the guide fibres.

    Attributes
    ----------
    code : str
        ``too-few-guides``, ``too-few``, ``repeats``, ``on-top``, ``outside-box``,
        ``off-surface``, ``vertex-count``, ``crossing``, ``direction``, ``order`` or
        ``reversed``.
    message : str
        What is wrong, lower case, without a final stop, naming the guide(s)
        ("guide fibre 2 ...").
    guide : int or None
        The guide concerned; None when the finding is about all of them.
    points : tuple of int or None
        Its point (or segment start) indices concerned; None means the whole guide.
    other : int or None
        The second guide of a pair (``on-top``, ``crossing``).
    fatal : bool
        True when no decomposition can be made with the guides as they are.
    """

    code: str
    message: str
    guide: int | None = None
    points: tuple | None = None
    other: int | None = None
    fatal: bool = False


def _as_points(guide) -> np.ndarray:
    return np.asarray(guide, dtype=float).reshape(-1, 3)


def _scale(points: np.ndarray) -> float:
    return float(np.linalg.norm(np.ptp(points, axis=0))) if len(points) and np.isfinite(points).all() else 0.0


def repeated_points(points, ring: bool = False) -> np.ndarray:
    """Indices of points that repeat their predecessor (closer than 1e-9 of the polyline's size).

    Parameters
    ----------
    points : (k, 3) array_like
    ring : bool
        Also count a last point that repeats the first.

    Returns
    -------
    (r,) int ndarray
    """
    points = _as_points(points)
    if len(points) < 2:
        return np.empty(0, dtype=np.int64)
    tol = 1e-9 * max(_scale(points), 1e-300)
    step = np.linalg.norm(np.diff(points, axis=0), axis=1)
    repeats = np.flatnonzero(~(step > tol)) + 1
    if ring:
        keep = np.setdiff1d(np.arange(len(points)), repeats)
        if len(keep) > 1 and np.linalg.norm(points[keep[-1]] - points[keep[0]]) <= tol:
            repeats = np.append(repeats, keep[-1])
    return repeats.astype(np.int64)


def drop_repeats(points, ring: bool = False) -> np.ndarray:
    """The polyline without the points of :func:`repeated_points` (a new array).

    Parameters
    ----------
    points : (k, 3) array_like
    ring : bool
        Also drop a last point that repeats the first.

    Returns
    -------
    (m, 3) ndarray
    """
    points = _as_points(points)
    return np.delete(points, repeated_points(points, ring), axis=0)


def count_problems(guides: Sequence) -> list[GuideProblem]:
    """Fewer than 2 guides, guides with fewer than 2 distinct points, and repeated points.

    ``too-few-guides`` and ``too-few`` are fatal; ``repeats`` (consecutive
    points on top of each other, which the engine drops) is not.
    """
    problems = []
    if len(guides) < 2:
        problems.append(GuideProblem("too-few-guides", f"at least 2 guide fibres are needed; found {len(guides)}",
                                     fatal=True))
    for i, guide in enumerate(guides):
        g = _as_points(guide)
        repeats = repeated_points(g)
        distinct = len(g) - len(repeats)
        if distinct < 2:
            problems.append(GuideProblem("too-few", f"guide fibre {i} has fewer than 2 distinct points "
                                         f"({len(g)} given)", i, fatal=True))
        elif len(repeats):
            problems.append(GuideProblem("repeats", f"guide fibre {i}: {len(repeats)} repeated consecutive "
                                         f"point{'s' if len(repeats) > 1 else ''}", i,
                                         tuple(int(k) for k in repeats)))
    return problems


def _usable(guides: Sequence) -> list[int]:
    return [i for i, g in enumerate(guides) if len(drop_repeats(g)) >= 2]


def on_top_problems(guides: Sequence) -> list[GuideProblem]:
    """Neighbouring guides that lie on top of each other along their whole length (fatal).

    Their gap has no cross-spline segment and their slices no normal. Both
    are resampled to 32 points by arc length and compared point by point
    (tolerance 1e-6 of the guides' size).
    """
    usable = _usable(guides)
    if len(usable) < 2:
        return []
    pts = [_as_points(guides[i]) for i in usable]
    scale = max(_scale(np.concatenate(pts)), 1e-300)
    even = [resample(p, 32) for p in pts]   # once per guide, not once per pair it is in
    problems = []
    for (i, a), (j, b) in zip(zip(usable, even), zip(usable[1:], even[1:])):
        if j != i + 1:
            continue
        if np.linalg.norm(a - b, axis=1).max() <= 1e-6 * scale:
            problems.append(GuideProblem("on-top", f"guide fibres {i} and {j} lie on top of each other; every "
                                         "guide must run on its own path across the surface", j, other=i,
                                         fatal=True))
    return problems


def outside_box_problems(guides: Sequence, bounds) -> list[GuideProblem]:
    """Guide points outside the muscle's bounding box grown by 10 % of its diagonal.

    Usually a guide in another coordinate frame (RAS against LPS, metres
    against millimetres).

    Parameters
    ----------
    guides : sequence of (k, 3) array_like
    bounds : (6,) array_like
        The muscle's ``(xmin, xmax, ymin, ymax, zmin, zmax)``.
    """
    lo, hi = np.asarray(bounds, dtype=float).reshape(3, 2).T
    margin = 0.1 * float(np.linalg.norm(hi - lo))
    problems = []
    for i, guide in enumerate(guides):
        g = _as_points(guide)
        outside = np.flatnonzero(((g < lo - margin) | (g > hi + margin)).any(axis=1))
        if len(outside):
            problems.append(GuideProblem("outside-box", f"guide fibre {i} has {len(outside)} of {len(g)} points "
                                         "outside the muscle's bounding box; is it in the same coordinate frame?",
                                         i, tuple(int(k) for k in outside)))
    return problems


def off_surface_problems(guides: Sequence, muscle: pv.PolyData, tolerance: float | None = None) -> list[GuideProblem]:
    """Guide points farther than ``tolerance`` from the muscle's surface.

    Parameters
    ----------
    tolerance : float, optional
        Default: 1e-3 of the muscle's bounding-box diagonal.
    """
    if muscle is None or muscle.n_points == 0 or muscle.n_cells == 0:
        return []
    tol = tolerance if tolerance is not None else 1e-3 * _scale(np.asarray(muscle.points, dtype=float))
    problems = []
    for i in _usable(guides):
        g = _as_points(guides[i])
        _, closest = muscle.find_closest_cell(g, return_closest_point=True)
        d = np.linalg.norm(np.asarray(closest).reshape(-1, 3) - g, axis=1)
        off = np.flatnonzero(d > tol)
        if len(off):
            problems.append(GuideProblem("off-surface", f"guide fibre {i}: {len(off)} point(s) off the muscle "
                                         f"surface (up to {d.max():.3g})", i, tuple(int(k) for k in off)))
    return problems


#: Guide points farther than this (mm) from the muscle's surface make a ``guides-off-surface`` notice.
GUIDE_OFF_SURFACE = 0.5


def off_surface_notice(query, guides: np.ndarray, scale: float = 1.0) -> list[Notice]:
    """The engine's ``guides-off-surface`` notice: guides under the surface (or above it), named with how far.

    The method lays the top layer along the guides: a guide 3 mm under the
    surface gives fibres that cross and leave the top 3 mm empty, which only
    the quality figures showed. (:func:`off_surface_problems` is the
    drawing's check, at a finer tolerance, for the live markers.)

    Parameters
    ----------
    query : MeshQuery
        Of the muscle.
    guides : (n, m, 3) ndarray
        The guides as the run uses them.
    scale : float
        1 for a muscle in mm, 1e-3 in metres.
    """
    pts = guides.reshape(-1, 3)
    dist = query.distance(pts).reshape(guides.shape[:2])
    worst = dist.max(axis=1)
    off = np.flatnonzero(worst > GUIDE_OFF_SURFACE * scale)
    if not len(off):
        return []
    inside = query.contains(pts).reshape(guides.shape[:2])
    unit = "m" if scale != 1.0 else "mm"
    parts = []
    for i in off:
        k = int(np.argmax(dist[i]))
        where = "under the surface, inside the muscle" if inside[i, k] else "above the surface"
        parts.append(f"guide {int(i)} up to {worst[i]:.2g} {unit} {where} "
                     f"({int((dist[i] > GUIDE_OFF_SURFACE * scale).sum())} of {dist.shape[1]} points)")
    return [Notice("guides-off-surface", "guide fibres lie off the muscle's surface: " + "; ".join(parts)
                   + ". The top layer follows them, so fibres may cross and the surface's first millimetres stay "
                   "empty: lay the guides onto the surface (the application snaps clicked points onto it)",
                   guide=int(off[0]))]


def vertex_count_problems(guides: Sequence) -> list[GuideProblem]:
    """Guides whose vertex count differs from the most common one.

    Not fatal: the engine resamples every guide by arc length to a common
    count (:func:`musclegui.core.checks.validate.common_guides`).
    """
    usable = _usable(guides)
    counts = np.array([len(_as_points(guides[i])) for i in usable])
    if len(np.unique(counts)) < 2:
        return []
    values, freq = np.unique(counts, return_counts=True)
    common = int(values[np.argmax(freq)])
    return [GuideProblem("vertex-count", f"guide fibre {i} has {c} points, most have {common}; the guides will "
                         "be resampled to a common count", i)
            for i, c in zip(usable, counts) if c != common]


def segment_distances(p: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closest distance between every segment of polyline p and every segment of q.

    Returns
    -------
    dist : (n-1, m-1) ndarray
    s, t : (n-1, m-1) ndarray
        Parameters of the closest points along the segments of p and q.
    """
    p1, d1 = p[:-1, None, :], (p[1:] - p[:-1])[:, None, :]
    p2, d2 = q[None, :-1, :], (q[1:] - q[:-1])[None, :, :]
    r = p1 - p2
    a = np.sum(d1 * d1, -1)
    e = np.sum(d2 * d2, -1)
    f = np.sum(d2 * r, -1)
    c = np.sum(d1 * r, -1)
    b = np.sum(d1 * d2, -1)
    tiny = 1e-30
    a_, e_ = np.maximum(a, tiny), np.maximum(e, tiny)
    denom = a * e - b * b
    s = np.where(denom > 1e-12 * np.maximum(a * e, tiny),
                 np.clip((b * f - c * e) / np.where(denom == 0, 1, denom), 0, 1), 0.0)
    t = (b * s + f) / e_
    s = np.where(t < 0, np.clip(-c / a_, 0, 1), np.where(t > 1, np.clip((b - c) / a_, 0, 1), s))
    t = np.clip(t, 0, 1)
    closest = (p1 + s[..., None] * d1) - (p2 + t[..., None] * d2)
    return np.linalg.norm(closest, axis=-1), s, t


def crossing_problems(guides: Sequence) -> list[GuideProblem]:
    """Pairs of guides that touch or cross: one finding on each guide of the pair.

    Two segments closer than 1e-3 of the median guide span count as
    crossing. ``points`` holds the two vertices of the segment concerned.
    """
    usable = _usable(guides)
    if len(usable) < 2:
        return []
    gs = {i: _as_points(guides[i]) for i in usable}
    scale = float(np.median([np.linalg.norm(gs[i][-1] - gs[i][0]) for i in usable])) or 1.0
    tol = 1e-3 * scale
    problems = []
    for pos, i in enumerate(usable):
        for j in usable[pos + 1:]:
            dist, _, _ = segment_distances(gs[i], gs[j])
            hit = np.argwhere(dist < tol)
            if len(hit):
                si, sj = (int(k) for k in hit[0])
                message = f"guide fibres {i} and {j} cross"
                problems.append(GuideProblem("crossing", message, i, (si, si + 1), other=j))
                problems.append(GuideProblem("crossing", message, j, (sj, sj + 1), other=i))
    return problems


def direction_problems(guides: Sequence) -> list[GuideProblem]:
    """Guides that run against the others (their start-to-end vector opposes the sum of the rest)."""
    usable = _usable(guides)
    if len(usable) < 2:
        return []
    dirs = np.array([_as_points(guides[i])[-1] - _as_points(guides[i])[0] for i in usable])
    total = dirs.sum(axis=0)
    if not np.linalg.norm(total) > 0:
        return []
    against = np.einsum("ij,ij->i", dirs, total[None] - dirs) < 0
    return [GuideProblem("direction", f"guide fibre {i} runs the other way from the others (END to START)", i)
            for i, bad in zip(usable, against) if bad]


def _midpoint(g: np.ndarray) -> np.ndarray:
    arc = arc_length(g)
    return point_at(g, arc[-1] / 2, arc)[0]


def order_problems(guides: Sequence) -> list[GuideProblem]:
    """Guides out of order across the surface.

    The guides' midpoints are projected on their main axis; a step against
    the majority direction marks the guide after it as out of place.
    """
    usable = _usable(guides)
    if len(usable) < 3:
        return []
    mids = np.array([_midpoint(_as_points(guides[i])) for i in usable])
    centre, axes = principal_axes(mids)
    centred = mids - centre
    axis = axes[0]
    steps = np.sign(np.diff(centred @ axis))
    major = np.sign(steps.sum()) or 1.0
    # A zero step is two guides in one place: on_top_problems says that.
    return [GuideProblem("order", f"guide fibre {usable[k + 1]} is out of order across the surface", usable[k + 1])
            for k in np.flatnonzero((steps != major) & (steps != 0))]


def reversed_problem(guides: Sequence, start_centres, end_centres) -> GuideProblem | None:
    """Whether the guides clearly run from the END areas to the START areas.

    Every fibre would then be joined to the wrong side and bend back on
    itself at both ends; shortening cannot mend that. "Clearly": the
    guides' first and last points lie, on average, less than half as far
    from the areas with the sides swapped as with the sides as given.

    Parameters
    ----------
    guides : sequence of (k, 3) array_like
    start_centres, end_centres : (a, 3) array_like
        Centres of the areas on each side.

    Returns
    -------
    GuideProblem or None
        A ``reversed`` finding about all guides (``guide`` None), not fatal:
        the engine turns the guides round for the run.
    """
    starts = np.asarray(start_centres, dtype=float).reshape(-1, 3)
    ends = np.asarray(end_centres, dtype=float).reshape(-1, 3)
    usable = _usable(guides)
    if not len(starts) or not len(ends) or not usable:
        return None
    first = np.array([_as_points(guides[i])[0] for i in usable])
    last = np.array([_as_points(guides[i])[-1] for i in usable])

    def nearest(points, centres):
        return np.linalg.norm(points[:, None] - centres[None], axis=-1).min(axis=1).mean()

    keep = nearest(first, starts) + nearest(last, ends)
    swap = nearest(first, ends) + nearest(last, starts)
    if not swap < 0.5 * keep:
        return None
    return GuideProblem("reversed", "the guide fibres start at the END areas and end at the START areas")


def guide_problems(guides: Sequence, muscle: pv.PolyData | None = None, surface_tolerance: float | None = None,
                   start_centres=None, end_centres=None) -> list[GuideProblem]:
    """Every check that applies to guides being drawn, in one list.

    Counts, vertex counts, distance to the muscle (when given), crossings,
    guides on top of each other, direction, order, and the direction
    relative to the areas (when their centres are given). Fewer than two
    guides is not listed: while drawing, that is not a mistake yet.
    """
    problems = count_problems(guides)
    problems += vertex_count_problems(guides)
    if muscle is not None:
        problems += off_surface_problems(guides, muscle, surface_tolerance)
    problems += crossing_problems(guides)
    problems += on_top_problems(guides)
    problems += direction_problems(guides)
    problems += order_problems(guides)
    if start_centres is not None and end_centres is not None:
        turned = reversed_problem(guides, start_centres, end_centres)
        if turned is not None:
            problems.append(turned)
    return [p for p in problems if p.code != "too-few-guides"]
