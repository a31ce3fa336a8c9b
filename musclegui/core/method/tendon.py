"""Tendon runs (ours, not the thesis's; docs/method.md "Where we depart from the thesis").

The thesis joins every fibre to its attachment point with one straight
segment and then smooths the whole polyline. On real data that segment
often leaves the muscle: it cuts across a concavity (the iliac fossa), or
the bone lies a few millimetres outside the muscle mesh, as it does in
public exports. Here a fibre's run to the bone is split in two:

* the **fascicle** part stays inside the muscle up to where the muscle
  ends: where the straight run would leave the muscle and come back, it is
  routed inside instead (:func:`route_inside`);
* the **tendon** part runs straight from the point where the fibre leaves
  the muscle for good to its point on the bone.

Only the fascicle is smoothed with the chosen spline; a tendon run stays a
straight line, so it stays outside the muscle. Every output point is marked
(:func:`mark_tendons`): ``in_muscle`` is False on the tendon runs, measured
on the final polylines, so the marks hold whatever the geometry did.

``Parameters.tendon_runs = False`` keeps the thesis's straight, smoothed
runs for comparison (the marks are still made).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from musclegui.core.errors import Notice
from musclegui.core.mesh.geometry import MeshQuery
from musclegui.core.method.smooth import smooth

__all__ = ["TendonRuns", "route_inside", "mark_tendons", "tendon_fibres", "ROUTE_POINTS"]

#: Points of a routed run between the fibre's last vertex and where it leaves the muscle.
ROUTE_POINTS = 12
#: Rounds of pushing a routed run's outside points in and smoothing it.
ROUTE_ROUNDS = 12
#: How far inside the surface (mm, scaled with the muscle's units) a routed point is put.
ROUTE_MARGIN = 1.0
#: A straight run that dips outside the muscle by more than this (mm) before the muscle ends is routed.
DIP_TOLERANCE = 0.5


@dataclass
class TendonRuns:
    """The fibres with their tendon runs, as :func:`tendon_fibres` returns them.

    Attributes
    ----------
    fibres : list of (k, 3) ndarray
        Smoothed polylines, START attachment to END attachment.
    in_muscle : list of (k,) bool ndarray
        Per point: False on a tendon run.
    fascicle_length, tendon_length : (F,) ndarray
    routed : (F, 2) bool ndarray
        Ends (START, END) whose run was routed inside the muscle.
    tendon : (F, 2) bool ndarray
        Ends given a straight tendon run from where the muscle ends.
    notices : list of Notice
    """

    fibres: list[np.ndarray]
    in_muscle: list[np.ndarray]
    fascicle_length: np.ndarray
    tendon_length: np.ndarray
    routed: np.ndarray
    tendon: np.ndarray
    notices: list[Notice] = field(default_factory=list)


def _surface_frame(query: MeshQuery):
    """The muscle's vertices in a k-d tree and their outward normals, kept in the query's memo."""
    memo = query.memo.get("tendon frame")
    if memo is None:
        faces = query.faces
        # query._normals are outward and as long as twice their triangle's area: summed per
        # vertex they give area-weighted vertex normals.
        acc = np.zeros((len(query.points), 3))
        for k in range(3):
            np.add.at(acc, faces[:, k], query._normals)
        acc /= np.maximum(np.linalg.norm(acc, axis=1, keepdims=True), 1e-300)
        memo = query.memo["tendon frame"] = (cKDTree(query.points), acc)
    return memo


def _push_inside(query: MeshQuery, points: np.ndarray, margin: float) -> None:
    """Move the points outside the muscle, or nearer its surface than ``margin``, ``margin`` under it (in place).

    The surface is taken as the tangent plane of the nearest muscle vertex.
    """
    tree, normals = _surface_frame(query)
    _, idx = tree.query(points)
    n = normals[idx]
    s = np.einsum("ij,ij->i", points - query.points[idx], n)   # signed distance to that plane, + outside
    out = s > -margin
    points[out] -= (s[out] + margin)[:, None] * n[out]


def route_inside(query: MeshQuery, starts: np.ndarray, ends: np.ndarray, margin: float,
                 count: int = ROUTE_POINTS, rounds: int = ROUTE_ROUNDS) -> np.ndarray:
    """Runs from ``starts`` (inside the muscle) to ``ends`` (on its surface) that stay inside it.

    Each run starts as the straight segment; then, ``rounds`` times, its
    points outside the muscle (or nearer its surface than ``margin``) are
    moved onto the tangent plane of the nearest muscle vertex, ``margin``
    inside, and the run is smoothed by one Laplacian step with its ends
    held. A run along a concave face thus bends to follow it, smoothly.
    Hand-written: no library routes a curve inside a surface mesh; the
    nearest-vertex plane is an approximation of the surface that needs no
    closest-point query per point (VTK has no vectorised one).

    Parameters
    ----------
    query : MeshQuery
        Of the muscle.
    starts, ends : (R, 3) arrays
    margin : float
        Depth inside the surface at which moved points are put.
    count : int
        Points of each run, both ends included.
    rounds : int

    Returns
    -------
    (R, count, 3) ndarray
        The runs; ``[:, 0]`` is ``starts`` and ``[:, -1]`` is ``ends``.
    """
    t = np.linspace(0.0, 1.0, count)
    runs = starts[:, None] + t[None, :, None] * (ends - starts)[:, None]
    inner = runs[:, 1:-1].reshape(-1, 3)
    shape = runs[:, 1:-1].shape
    for _ in range(rounds):
        _push_inside(query, inner, margin)
        body = np.concatenate([runs[:, :1], inner.reshape(shape), runs[:, -1:]], axis=1)
        inner = (0.5 * body[:, 1:-1] + 0.25 * (body[:, :-2] + body[:, 2:])).reshape(-1, 3)
    _push_inside(query, inner, margin)
    runs[:, 1:-1] = inner.reshape(shape)
    return runs


def _last_exit(query: MeshQuery, p: np.ndarray, b: np.ndarray, tol: float):
    """Where the straight run from ``p`` to ``b`` leaves the muscle for good, and whether it dips out before.

    Returns
    -------
    exit : (R,) ndarray
        Distance from ``p`` along the run to its last crossing out of the
        muscle, NaN where the run never leaves (``b`` inside).
    dips : (R,) bool ndarray
        The run leaves the muscle before that point and comes back (by
        more than ``tol``): it crosses a concavity.
    """
    d = b - p
    length = np.linalg.norm(d, axis=1)
    u = d / np.maximum(length, 1e-300)[:, None]
    ray, t, sign = query.cast(p, u)
    exit_ = np.full(len(p), np.nan)
    dips = np.zeros(len(p), dtype=bool)
    if not len(ray):
        return exit_, dips
    # Crossings strictly ahead of p and before b.
    ahead = (t > query._same_crossing) & (t < length[ray] + query._same_crossing)
    ray, t, sign = ray[ahead], t[ahead], sign[ahead]
    if not len(ray):
        return exit_, dips
    # The last crossing of each run (hits come sorted by ray, then distance).
    last = np.flatnonzero(np.concatenate([ray[1:] != ray[:-1], [True]]))
    leaves = sign[last] > 0
    exit_[ray[last[leaves]]] = t[last[leaves]]
    # An entry before the last exit: the run was outside in between. It counts when the
    # gap between that exit and entry is more than a sliver (a grazing touch).
    prev_exit = (sign[:-1] > 0) & (sign[1:] < 0) & (ray[1:] == ray[:-1])
    if prev_exit.any():
        k = np.flatnonzero(prev_exit)
        mid = p[ray[k]] + u[ray[k]] * (0.5 * (t[k] + t[k + 1]))[:, None]
        depth_out = 0.5 * (t[k + 1] - t[k])  # an upper bound of how far the chord is outside
        deep = depth_out > tol
        if deep.any():
            far = query.distance(mid[deep]) > tol
            dips[ray[k][deep][far]] = True
    return exit_, dips


def _bone_points(query: MeshQuery, polylines: list[np.ndarray], tol: float):
    """Whether each fibre's attachment points (START, END) lie inside the muscle, and how far outside they lie.

    One inside test for all of them; exact distances only for those outside.

    Returns
    -------
    inside : (F, 2) bool ndarray
    away : (F, 2) ndarray
        0 inside the muscle.
    """
    b = np.array([[pl[0], pl[-1]] for pl in polylines]).reshape(-1, 3)
    inside, reach = query.contains(b, reach=True)
    away = np.zeros(len(b))
    out = np.flatnonzero(~inside)
    if len(out):
        away[out] = np.where(reach[out] > tol, query.distance(b[out]), reach[out])
    return inside.reshape(-1, 2), away.reshape(-1, 2)


def _tendon_ends(query: MeshQuery, polylines: list[np.ndarray], gap: float, tol: float, margin: float,
                 bone_inside: np.ndarray, bone_away: np.ndarray):
    """Per fibre and end, the fascicle's run to where the muscle ends, or None to keep the straight run.

    Returns
    -------
    runs : dict of (fibre, end) -> (k, 3) ndarray
        For the ends that change: the points from the fibre's window end
        (excluded) to where the run leaves the muscle for good (included;
        the attachment point itself when it lies inside), replacing the
        straight run.
    routed, tendon : (F, 2) bool ndarray
    reached : (F, 2) bool ndarray
        Ends whose run in ``runs`` ends on the attachment point itself.
    """
    f = len(polylines)
    routed = np.zeros((f, 2), dtype=bool)
    tendon = np.zeros((f, 2), dtype=bool)
    reached = np.zeros((f, 2), dtype=bool)
    runs: dict[tuple[int, int], np.ndarray] = {}
    for e, (pi, bi) in enumerate(((1, 0), (-2, -1))):
        p = np.array([pl[pi] for pl in polylines])
        b = np.array([pl[bi] for pl in polylines])
        exit_, dips = _last_exit(query, p, b, tol)
        length = np.linalg.norm(b - p, axis=1)
        # A run with no crossing ahead may start on the surface (a side fibre's end lies on it) and go
        # straight out: it leaves where it starts.
        unsure = np.flatnonzero(~np.isfinite(exit_) & ~bone_inside[:, e])
        if len(unsure):
            exit_[unsure[~query.contains(p[unsure])]] = 0.0
        # The bone lies off the muscle: a run that leaves it for good ends farther than ``gap`` from it.
        beyond = np.isfinite(exit_) & (bone_away[:, e] > gap)
        # The tendon starts where the run leaves the muscle for good, so that it goes on straight in the
        # fibre's own direction; the attachment point's distance from the muscle decides whether there
        # is one. (Starting it at the muscle's point nearest the bone instead turned the fibres by up to
        # 90 degrees there, onto the surface's normal, and crossed their routed runs: measured on the
        # iliacus with its insertion 5 mm off, turn p95 46 against 38 degrees, 75 crossing pairs against 43.)
        stop = np.where(np.isfinite(exit_), exit_, length)[:, None] * (b - p) / np.maximum(length, 1e-300)[:, None] + p
        change = beyond | dips
        if not change.any():
            continue
        idx = np.flatnonzero(change)
        for j in idx:
            runs[(int(j), e)] = stop[j][None]
        wind = idx[dips[idx]]
        if len(wind):
            for j, r in zip(wind, route_inside(query, p[wind], stop[wind], margin)):
                runs[(int(j), e)] = r[1:]
        routed[wind, e] = True
        tendon[idx, e] = beyond[idx]
        reached[idx, e] = ~np.isfinite(exit_[idx]) & ~beyond[idx]
    return runs, routed, tendon, reached


def mark_tendons(query: MeshQuery, fibres: list[np.ndarray], tol: float, ends_out: np.ndarray | None = None):
    """Which points of each fibre lie on a tendon run, measured on the fibres themselves.

    A fibre's tendon run at an end is the stretch from that end back to
    where the fibre last enters the muscle: the points there that lie
    outside the muscle by more than ``tol``, up to the first one inside.
    Only the ends are looked at, a few points at a time, so a run whose ends
    lie on the muscle (every bundled sample's, nearly) costs one inside test
    per end.

    Parameters
    ----------
    ends_out : (F, 2) bool ndarray, optional
        Whether each fibre's first and last points lie outside by more than
        ``tol``, when the caller knows already (the walk then starts past them).

    Returns
    -------
    in_muscle : list of (k,) bool ndarray
    fascicle_length, tendon_length : (F,) ndarray
        The tendon length counts each end's outside stretch up to the
        middle of the segment where the fibre enters the muscle.
    """
    f = len(fibres)
    sizes = np.fromiter((len(x) for x in fibres), dtype=np.int64, count=f)
    flat = np.concatenate(fibres).astype(float)
    first = np.cumsum(sizes) - sizes
    outside = np.zeros(len(flat), dtype=bool)
    seg = np.zeros(len(flat))
    seg[1:] = np.linalg.norm(np.diff(flat, axis=0), axis=1)
    seg[first] = 0.0
    tendon = np.zeros(f)

    # Both ends of every fibre walk in together, a few points a round, until they meet a point inside
    # (or the fibre's middle): one inside test a round for all of them.
    walk_f = np.concatenate([np.arange(f), np.arange(f)])
    walk_e = np.concatenate([np.zeros(f, dtype=np.int64), np.ones(f, dtype=np.int64)])
    # The end points alone first: most lie on the muscle, and their walk ends there.
    step, chunk = 0, 1
    if ends_out is not None:
        known = np.concatenate([ends_out[:, 0], ends_out[:, 1]])
        outside[first[walk_f[known & (walk_e == 0)]]] = True
        outside[(first + sizes - 1)[walk_f[known & (walk_e == 1)]]] = True
        walk_f, walk_e = walk_f[known], walk_e[known]
        step, chunk = 1, 8
    while len(walk_f):
        offs = step + np.arange(chunk)
        ok = offs[None, :] < (sizes[walk_f, None] + 1) // 2
        at = np.where(walk_e[:, None] == 0, first[walk_f, None] + offs[None, :],
                      first[walk_f, None] + sizes[walk_f, None] - 1 - offs[None, :])
        out = np.zeros(at.shape, dtype=bool)
        out[ok] = query.outside_by(flat[at[ok]], tol)
        stop = ~out | ~ok
        has_stop = stop.any(axis=1)
        first_in = np.where(has_stop, np.argmax(stop, axis=1), chunk)
        keep = (np.arange(chunk)[None, :] < first_in[:, None]) & ok
        outside[at[keep]] = True
        walk_f, walk_e = walk_f[~has_stop], walk_e[~has_stop]
        step += chunk
        chunk = 8 if chunk == 1 else 2 * chunk
    # Tendon length: the segments between outside points, and half the segment into the muscle.
    both = np.zeros(len(flat), dtype=bool)
    both[1:] = outside[1:] & outside[:-1]
    half = np.zeros(len(flat), dtype=bool)
    half[1:] = outside[1:] ^ outside[:-1]
    fid = np.repeat(np.arange(f), sizes)
    contrib = np.where(both, seg, 0.0) + np.where(half, 0.5 * seg, 0.0)
    contrib[first] = 0.0
    np.add.at(tendon, fid, contrib)
    total = np.bincount(fid, weights=seg, minlength=f)
    in_muscle = np.split(~outside, np.cumsum(sizes)[:-1])
    return in_muscle, total - tendon, tendon


def tendon_fibres(query: MeshQuery, polylines: list[np.ndarray], subdivision: int, method: str,
                  scale: float = 1.0, gap: float = 3.0, enabled: bool = True) -> TendonRuns:
    """Smooth the assembled fibres, with tendon runs where the muscle ends before the bone.

    Parameters
    ----------
    query : MeshQuery
        Of the muscle.
    polylines : list of (k, 3) ndarray
        :func:`musclegui.core.method.smooth.assemble`'s polylines: START
        attachment, the fibre's window, END attachment.
    subdivision, method
        IS and the spline, as for :func:`musclegui.core.method.smooth.smooth`.
    scale : float
        1 for a muscle in mm, 1e-3 in metres (the tolerances are in mm).
    gap : float
        An attachment point farther than this (mm) off the muscle gets a
        straight tendon run, from where its run leaves the muscle for good.
    enabled : bool
        False: the thesis's straight runs, smoothed with the fibre (only the
        marks are made).

    Returns
    -------
    TendonRuns
    """
    f = len(polylines)
    tol = DIP_TOLERANCE * scale
    bone_inside, bone_away = _bone_points(query, polylines, tol) if f else (np.zeros((0, 2), bool), np.zeros((0, 2)))
    if enabled and f:
        runs, routed, tendon, reached = _tendon_ends(query, polylines, gap * scale, tol, ROUTE_MARGIN * scale,
                                                     bone_inside, bone_away)
    else:
        runs, routed, tendon, reached = {}, *(np.zeros((f, 2), dtype=bool) for _ in range(3))
    changed = sorted({j for j, _ in runs})
    out = smooth([polylines[j] for j in range(f)], subdivision, method) if not changed else None
    if changed:
        same = np.setdiff1d(np.arange(f), changed)
        out = [None] * f
        for j, s in zip(same, smooth([polylines[j] for j in same], subdivision, method)):
            out[j] = s
        fascicles, tails = [], []
        for j in changed:
            pl = polylines[j]
            start, end = runs.get((j, 0)), runs.get((j, 1))
            body = pl[1:-1]
            head = [] if start is None else [start[::-1]]
            tail = [] if end is None else [end]
            # A straight tendon run goes to the bone from where the muscle ends; without one the
            # bone point stays part of the smoothed curve, as in the thesis. (Only ends with a run
            # of their own are tendons or reach the bone point.)
            lead = [] if tendon[j, 0] or reached[j, 0] else [pl[:1]]
            trail = [] if tendon[j, 1] or reached[j, 1] else [pl[-1:]]
            fascicles.append(np.concatenate(lead + head + [body] + tail + trail))
            tails.append((pl[0] if tendon[j, 0] else None, pl[-1] if tendon[j, 1] else None))
        smoothed = smooth(fascicles, subdivision, method)
        k = max(1, subdivision)
        line = np.linspace(0.0, 1.0, k + 1)[:, None]
        for j, s, (b0, b1) in zip(changed, smoothed, tails):
            parts = [s]
            if b0 is not None:
                parts.insert(0, (b0 + line * (s[0] - b0))[:-1])
            if b1 is not None:
                parts.append((s[-1] + line * (b1 - s[-1]))[1:])
            out[j] = np.concatenate(parts)
    # Every output fibre starts and ends on its attachment points, whose side of the surface is known.
    in_muscle, fascicle, tendon_len = mark_tendons(query, out, tol, bone_away > tol) if f \
        else ([], np.zeros(0), np.zeros(0))
    notices = []
    if tendon.any():
        which = np.flatnonzero(tendon.any(axis=1))
        unit = "m" if scale != 1.0 else "mm"
        notices.append(Notice(
            "tendon-runs", f"{len(which)} fibre(s) reach their bone by a straight tendon run from where the muscle "
            f"ends, {np.median(tendon_len[which]):.3g} {unit} long at the median and up to "
            f"{tendon_len[which].max():.3g} {unit}: their attachment points lie more than {gap * scale:.3g} {unit} "
            "beyond the muscle (the point array in_muscle marks the tendon runs)",
            fibres=tuple(int(i) for i in which)))
    if routed.any():
        notices.append(Notice(
            "runs-routed", f"{int(routed.any(axis=1).sum())} fibre(s) would have left the muscle and come back on "
            "their straight run to the bone (across a concave face); they were routed inside the muscle instead",
            fibres=tuple(int(i) for i in np.flatnonzero(routed.any(axis=1)))))
    return TendonRuns(out, in_muscle, fascicle, tendon_len, routed, tendon, notices)
