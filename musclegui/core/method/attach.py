"""Stage 6 (thesis 5.7): join fibre ends to attachment points, check bends, shorten.

Fibres are never cut here. Each keeps its full polyline and an arc-length
window [a, b] on it; shortening moves the window's ends and the new end
vertex is interpolated on the segment where the window ends, exactly as the
thesis describes. The polylines are assembled only at output time. Which
point each end takes is an assignment problem, solved in
:mod:`musclegui.core.method.matching`; a side's shares and line attachments
are applied here (:func:`match_side`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from scipy.spatial import cKDTree

from musclegui.core.angles import to_degrees
from musclegui.core.errors import Notice, listed
from musclegui.core.mesh.polyline import arc_length as arc_lengths
from musclegui.core.method.lines import line_targets
from musclegui.core.method.matching import _edge_costs, assign
from musclegui.core.model import Side
from musclegui.core.progress import Progress, polling


@dataclass
class SideMatch:
    """Matching of one side's fibre ends.

    Attributes
    ----------
    point : (F,) int ndarray
        Index into the side's pooled attachment points.
    target : (F, 3) ndarray
        Attachment point of each fibre.
    area : (F,) int ndarray
        Index into ``case.areas`` of each fibre's area (the pipeline turns it
        into the number within the side for :class:`Decomposition`).
    angle : (F,) ndarray
        Bend angle (radians) between the last segment and the segment to the point.
    cost : float
        Total matching cost.
    """

    point: np.ndarray
    target: np.ndarray
    area: np.ndarray
    angle: np.ndarray
    cost: float


@dataclass
class Attachment:
    """Outcome of stage 6.

    Attributes
    ----------
    window : (F, 2) ndarray
        Arc-length window [a, b] kept of every fibre.
    start, end : SideMatch
    rounds : int
        Shortening rounds kept (the larger count of the two sides).
    tried : int
        Shortening rounds tried (both sides together), kept or not.
    exceeds_start, exceeds_end : (F,) bool ndarray
    notices : list of Notice
    """

    window: np.ndarray
    start: SideMatch
    end: SideMatch
    rounds: int
    exceeds_start: np.ndarray
    exceeds_end: np.ndarray
    notices: list[Notice] = field(default_factory=list)
    tried: int = 0


def point_at(fibres: np.ndarray, lengths: np.ndarray, s: np.ndarray, from_end: bool):
    """Point at arc length ``s`` and the vertex just inside it.

    Parameters
    ----------
    fibres : (F, M, 3) array
    lengths : (F, M) array
        Cumulative arc lengths.
    s : (F,) array
        Arc length of the window's end.
    from_end : bool
        True for the END side (the inner neighbour is the vertex before),
        False for the START side (the vertex after).

    Returns
    -------
    p1 : (F, 3) ndarray
        The (interpolated) end vertex.
    p2 : (F, 3) ndarray
        The vertex just inside it.
    i : (F,) int ndarray
        Index of that inner vertex.
    """
    f, m = lengths.shape
    rows = np.arange(f)
    if from_end:
        # Segment [i-1, i] with L[i-1] < s <= L[i].
        i = np.clip((lengths < s[:, None]).sum(axis=1), 1, m - 1)
        lo, hi = i - 1, i
        inner = lo
    else:
        # Segment [i, i+1] with L[i] <= s < L[i+1].
        i = np.clip((lengths <= s[:, None]).sum(axis=1) - 1, 0, m - 2)
        lo, hi = i, i + 1
        inner = hi
    span = lengths[rows, hi] - lengths[rows, lo]
    k = np.divide(s - lengths[rows, lo], span, out=np.zeros(f), where=span > 0)
    p1 = fibres[rows, lo] + k[:, None] * (fibres[rows, hi] - fibres[rows, lo])
    return p1, fibres[rows, inner], inner


def bend_angles(p1: np.ndarray, p2: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Angle between p2->p1 and p1->target, row by row (0 = straight on)."""
    u = p1 - p2
    w = targets - p1
    nu = np.linalg.norm(u, axis=-1)
    nw = np.linalg.norm(w, axis=-1)
    cos = np.einsum("ij,ij->i", u, w) / np.maximum(nu * nw, 1e-300)
    ang = np.arccos(np.clip(cos, -1.0, 1.0))
    return np.where((nu > 0) & (nw > 0), ang, 0.0)


def match(p1: np.ndarray, p2: np.ndarray, points: np.ndarray, point_area: np.ndarray,
          tree: cKDTree | None = None, sparse: bool | None = None,
          progress: Progress | None = None) -> SideMatch:
    """Assign fibre ends to attachment points at the least total cost.

    Parameters
    ----------
    p1, p2 : (F, 3) arrays
        Fibre ends and the vertices just inside them.
    points : (P, 3) array
        The side's attachment points, P >= F.
    point_area : (P,) int array
        Area of each point.
    tree : cKDTree, optional
        KD-tree of ``points``, reused across bend-check rounds.
    sparse : bool, optional
        Force the sparse auction (True) or the full Hungarian method
        (False); by default the auction is used above
        :data:`~musclegui.core.method.matching.DENSE_LIMIT` pairs.
    progress : Progress, optional
        Polled for cancel inside the matching's loops and told how far it is.
    """
    point = assign(p1, p2, points, tree, sparse, progress)
    target = points[point]
    cost = _edge_costs(p1, p2, points, np.arange(len(p1)), point)
    return SideMatch(point, target, point_area[point], bend_angles(p1, p2, target), float(cost.sum()))


@dataclass
class SideAreas:
    """What one side's fibre ends may attach to.

    Attributes
    ----------
    points : (P, 3) ndarray
        The attachment points of all the side's areas, pooled.
    area : (P,) int ndarray
        The area (``case.areas`` index) of each point.
    counts : dict of int to int or None
        Fibres each area is to take (:mod:`musclegui.core.method.shares`); None
        lets the matching choose freely among the pooled points (the thesis).
    lines : dict of int to LineBand
        The side's line attachments: their fibres are spread along the line
        in order (:func:`musclegui.core.method.lines.line_targets`) instead of matched.
    """

    points: np.ndarray
    area: np.ndarray
    counts: dict | None = None
    lines: dict = field(default_factory=dict)


def _slots(spec: SideAreas, counts: dict) -> tuple[np.ndarray, np.ndarray]:
    """``counts[k]`` of area k's points, spread evenly over its stratified (Z-ordered) points, pooled."""
    pts, owner = [], []
    for k, c in counts.items():
        if c <= 0:
            continue
        mine = spec.points[spec.area == k]
        pick = np.linspace(0, len(mine) - 1, c).round().astype(np.int64)
        pts.append(mine[pick])
        owner.append(np.full(c, k))
    return np.concatenate(pts), np.concatenate(owner)


def match_side(p1: np.ndarray, p2: np.ndarray, spec: SideAreas, tree: cKDTree | None = None,
               sparse: bool | None = None, progress: Progress | None = None) -> SideMatch:
    """Attach one side's fibre ends: freely (the thesis), by shares, and along lines.

    1. Which area each end goes to: with ``spec.counts``, one assignment of
       the ends to as many *slots* as there are ends, area k holding
       ``counts[k]`` of them (spread over its points), at the thesis's cost:
       every area gets exactly its count, and the ends nearest it in the
       cost's sense take it. Without counts, the pooled matching decides.
    2. Within each area: the thesis's matching against that area's points,
       or, on a line, the ends spread along it in order.

    A side with no counts and no lines is exactly :func:`match`.
    """
    if spec.counts is None and not spec.lines:
        return match(p1, p2, spec.points, spec.area, tree, sparse, progress)
    progress = polling(progress)
    f = len(p1)
    pooled = None
    if spec.counts is None:
        pooled = match(p1, p2, spec.points, spec.area, tree, sparse, progress.sub(0.0, 0.5))
        member = pooled.area
    elif len(taking := [k for k, c in spec.counts.items() if c > 0]) == 1:
        member = np.full(f, taking[0])
    else:
        slots, owner = _slots(spec, spec.counts)
        member = owner[assign(p1, p2, slots, sparse=sparse, progress=progress.sub(0.0, 0.5))]
    progress(0.5)
    target = np.empty((f, 3))
    point = np.full(f, -1, dtype=np.int64)
    for k in np.unique(member):
        rows = np.flatnonzero(member == k)
        if int(k) in spec.lines:
            target[rows] = line_targets(p1[rows], spec.lines[int(k)])
        elif pooled is not None:
            target[rows], point[rows] = pooled.target[rows], pooled.point[rows]
        else:
            sel = np.flatnonzero(spec.area == k)
            sub = assign(p1[rows], p2[rows], spec.points[sel], sparse=sparse, progress=progress.sub(0.5, 1.0))
            target[rows], point[rows] = spec.points[sel][sub], sel[sub]
        progress()
    angle = bend_angles(p1, p2, target)
    cost = float((np.linalg.norm(target - p1, axis=1) * angle).sum())
    return SideMatch(point, target, member.astype(np.int64), angle, cost)


#: Shortening stops after this many rounds in a row that do not reduce the excess bend (see :func:`attach`).
PATIENCE = 2


def excess_bend(angle: np.ndarray, threshold: float) -> float:
    """How far a side's bends are over the threshold, summed over its fibres (radians)."""
    return float(np.clip(np.asarray(angle) - threshold, 0.0, None).sum())


def attach(fibres: np.ndarray, depth: np.ndarray, side_points: dict[Side, "SideAreas | tuple[np.ndarray, np.ndarray]"],
           threshold: float, max_shortening: float, max_rounds: int,
           cancel: Progress | Callable[[], bool] | None = None) -> Attachment:
    """Match both ends, then shorten and re-match while that brings the bends under the threshold.

    Each round shortens every fibre of the side by its depth (the thesis's
    rule) and matches again. The thesis runs rounds until no bend is over the
    threshold or ``max_rounds`` are spent; on real muscles the last rounds
    often fix nothing (the iliacus's pelvic side: 3, 3, 1, then 7 fibres over
    after rounds 7 to 10), and every round costs every deep fibre another
    tenth of its length. So rounds stop once :data:`PATIENCE` rounds in a row
    have not reduced the excess bend (:func:`excess_bend`), and the side keeps
    the round with the least excess, not the last one. The excess is the
    measure, not the number of fibres over the threshold: the first rounds
    often raise that number while they bring every bend closer (the iliacus:
    134, then 140, then 135 fibres over, with the excess falling from 170 to
    131 radians), and one round of patience lets a re-matching that only
    reshuffles which fibre bends (the bipennate: 1, 1, then 0) go on.

    Parameters
    ----------
    fibres : (F, M, 3) array
        Fibres from START to END.
    depth : (F,) array
        Depth fraction l of every fibre (0 top, 1 bottom).
    side_points : dict
        For each side, a :class:`SideAreas`, or (points (P, 3), area index
        of each point (P,)) for the thesis's free matching.
    threshold : float
        PennationThreshold, radians.
    max_shortening : float
        Shortening of the bottom layer per round (0.1).
    max_rounds : int
        Most rounds per side.
    cancel : Progress or callable, optional
        A :class:`~musclegui.core.progress.Progress` (polled inside every
        matching loop and told how far the stage is) or a bare cancel callable.

    Returns
    -------
    Attachment
    """
    progress = polling(cancel)
    lengths = arc_lengths(fibres)
    window = np.column_stack([np.zeros(len(fibres)), lengths[:, -1]])
    keep = 1.0 - max_shortening * np.clip(depth, 0.0, 1.0)
    results, rounds, tried, stalled = {}, {}, 0, False
    for k, side in enumerate((Side.START, Side.END)):
        share = progress.sub(k / 2, (k + 1) / 2)
        steps = share.steps(max_rounds + 1)
        spec = side_points[side]
        if not isinstance(spec, SideAreas):
            spec = SideAreas(*spec)
        tree = cKDTree(spec.points)
        from_end = side is Side.END
        col = 1 if from_end else 0
        best, misses, r = None, 0, 0
        while True:
            steps[r](0.0)
            p1, p2, _ = point_at(fibres, lengths, window[:, col], from_end)
            res = match_side(p1, p2, spec, tree, progress=steps[r])
            excess = excess_bend(res.angle, threshold)
            if best is None or excess < best[0]:
                best, misses = (excess, r, res, window[:, col].copy()), 0
            else:
                misses += 1
            if excess == 0.0 or r >= max_rounds or misses >= PATIENCE:
                break
            # Shorten every fibre of this side by its depth, then match again.
            span = window[:, 1] - window[:, 0]
            if from_end:
                window[:, 1] = window[:, 0] + span * keep
            else:
                window[:, 0] = window[:, 1] - span * keep
            r += 1
        tried += r
        stalled |= misses >= PATIENCE and excess > 0.0
        _, rounds[side], results[side], window[:, col] = best
        share(1.0)
    ex_s = results[Side.START].angle > threshold
    ex_e = results[Side.END].angle > threshold
    notices = []
    bad = np.flatnonzero(ex_s | ex_e)
    if len(bad):
        shown = listed(bad, 20)
        notices.append(Notice(
            "bend-exceeds",
            f"{len(bad)} fibre(s) still bend more than {to_degrees(threshold):.0f} degrees at an attachment "
            f"after {max(rounds.values())} shortening round(s)"
            f"{' (further rounds did not bring the bends down)' if stalled else ''}: fibres {shown}",
            fibres=tuple(int(b) for b in bad)))
    return Attachment(window, results[Side.START], results[Side.END], max(rounds.values()), ex_s, ex_e, notices,
                      tried)
