"""Stage 6 (thesis 5.7): join fibre ends to attachment points, check bends, shorten.

Fibres are never cut here. Each keeps its full polyline and an arc-length
window [a, b] on it; shortening moves the window's ends and the new end
vertex is interpolated on the segment where the window ends, exactly as the
thesis describes. The polylines are assembled only at output time.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from scipy.optimize import linear_sum_assignment

from .errors import CancelledError, Notice
from .model import Side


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
        Index into ``case.areas`` of each fibre's area.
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
        Rounds that shortened fibres (both sides together, the larger count).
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


def arc_lengths(fibres: np.ndarray) -> np.ndarray:
    """Cumulative arc length at every vertex, (F, M)."""
    seg = np.linalg.norm(np.diff(fibres, axis=1), axis=-1)
    return np.concatenate([np.zeros((len(fibres), 1)), np.cumsum(seg, axis=1)], axis=1)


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


def cost_matrix(p1: np.ndarray, p2: np.ndarray, points: np.ndarray) -> np.ndarray:
    """The thesis's cost dist(p1, b) * angle(p2->p1, p1->b), (F, P)."""
    u = p1 - p2
    u = u / np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-300)
    w = points[None, :, :] - p1[:, None, :]
    dist = np.linalg.norm(w, axis=-1)
    cos = np.einsum("fj,fpj->fp", u, w) / np.maximum(dist, 1e-300)
    return dist * np.arccos(np.clip(cos, -1.0, 1.0))


def match(p1: np.ndarray, p2: np.ndarray, points: np.ndarray, point_area: np.ndarray) -> SideMatch:
    """Optimal assignment of fibre ends to attachment points (Hungarian method).

    The matrix is rectangular (more points than fibres);
    :func:`scipy.optimize.linear_sum_assignment` solves it directly.
    """
    cost = cost_matrix(p1, p2, points)
    rows, cols = linear_sum_assignment(cost)
    point = np.empty(len(p1), dtype=np.int64)
    point[rows] = cols
    target = points[point]
    return SideMatch(point, target, point_area[point], bend_angles(p1, p2, target), float(cost[rows, cols].sum()))


def attach(fibres: np.ndarray, depth: np.ndarray, side_points: dict[Side, tuple[np.ndarray, np.ndarray]],
           threshold: float, max_shortening: float, max_rounds: int,
           cancel: Callable[[], bool] | None = None) -> Attachment:
    """Match both ends, then shorten and re-match until no bend is over the threshold.

    Parameters
    ----------
    fibres : (F, M, 3) array
        Fibres from START to END.
    depth : (F,) array
        Depth fraction l of every fibre (0 top, 1 bottom).
    side_points : dict
        For each side, (points (P, 3), area index of each point (P,)).
    threshold : float
        PennationThreshold, radians.
    max_shortening : float
        Shortening of the bottom layer per round (0.1).
    max_rounds : int
        Rounds before giving up.
    cancel : callable, optional

    Returns
    -------
    Attachment
    """
    lengths = arc_lengths(fibres)
    window = np.column_stack([np.zeros(len(fibres)), lengths[:, -1]])
    keep = 1.0 - max_shortening * np.clip(depth, 0.0, 1.0)
    results = {}
    rounds = {}
    for side in (Side.START, Side.END):
        points, area = side_points[side]
        from_end = side is Side.END
        col = 1 if from_end else 0
        r = 0
        while True:
            if cancel is not None and cancel():
                raise CancelledError("cancelled while attaching fibres")
            p1, p2, _ = point_at(fibres, lengths, window[:, col], from_end)
            res = match(p1, p2, points, area)
            if r >= max_rounds or not (res.angle > threshold).any():
                break
            # Shorten every fibre of this side by its depth, then match again.
            span = window[:, 1] - window[:, 0]
            if from_end:
                window[:, 1] = window[:, 0] + span * keep
            else:
                window[:, 0] = window[:, 1] - span * keep
            r += 1
        results[side], rounds[side] = res, r
    ex_s = results[Side.START].angle > threshold
    ex_e = results[Side.END].angle > threshold
    notices = []
    bad = np.flatnonzero(ex_s | ex_e)
    if len(bad):
        shown = ", ".join(map(str, bad[:20])) + (" ..." if len(bad) > 20 else "")
        notices.append(Notice(
            "bend-exceeds",
            f"{len(bad)} fibre(s) still bend more than {np.degrees(threshold):.0f} degrees at an attachment "
            f"after {max(rounds.values())} shortening round(s): fibres {shown}",
            fibres=tuple(int(b) for b in bad)))
    return Attachment(window, results[Side.START], results[Side.END], max(rounds.values()), ex_s, ex_e, notices)
