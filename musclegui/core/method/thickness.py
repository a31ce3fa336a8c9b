"""Stage 4 (thesis 5.5; docs/method.md): the normal direction test, thickness samples and splits."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from musclegui.core.errors import InputError, Notice
from musclegui.core.mesh.geometry import MeshQuery
from musclegui.core.model import Split
from musclegui.core.parameters import Parameters
from musclegui.core.progress import Progress, polling
from musclegui.core.method.surface import TopGrid, evaluate_cross


@dataclass
class DirectionTest:
    """Outcome of the normal direction test (thesis 5.5.2).

    Attributes
    ----------
    flip : bool
        Whether the normals must be multiplied by -1.
    passed_forward, passed_backward : int
        Test points found inside the muscle along +n and along -n.
    tested : int
    """

    flip: bool
    passed_forward: int
    passed_backward: int
    tested: int


#: :func:`lay_on_surface` moves a top vertex onto the muscle by at most this share of the depth found from there.
SNAP_REACH = 0.25
#: A top vertex whose normal line first meets the muscle farther ahead than this share of the
#: depth it then finds floats over a cleft between heads, and counts as over a gap (see
#: :func:`resolve_splits`; ours, not the thesis's). It is the vertex :func:`lay_on_surface`
#: could not reach: an entry e with thickness t is within reach when e <= SNAP_REACH (t + e).
FLOATING_SHARE = SNAP_REACH / (1.0 - SNAP_REACH)


def direction_test(query: MeshQuery, points: np.ndarray, normals: np.ndarray, params: Parameters,
                   rng: np.random.Generator, min_depth: float) -> DirectionTest:
    """Decide whether the slice normals point out of the muscle.

    A few random top vertices each get a test point half their thickness
    along the normal, and we check that it lies inside the muscle. The
    thesis runs this after sampling; we run it before, along both +n and
    -n, because with outward normals every thickness sample is zero and the
    split detection would fire everywhere first. The normals are flipped
    when more test points pass along -n than along +n.

    Parameters
    ----------
    query : MeshQuery
    points : (N, M, 3) array
        Top grid.
    normals : (M, 3) array
        Slice normals.
    params : Parameters
    rng : numpy.random.Generator
    min_depth : float
        Thickness a test point needs to count (units already scaled).

    Returns
    -------
    DirectionTest
    """
    n, m, _ = points.shape
    k = min(params.direction_tests, n * m)
    flat = rng.choice(n * m, size=k, replace=False)
    i, j = np.unravel_index(flat, (n, m))
    origins = points[i, j]
    dirs = normals[j]
    # Both directions in one cast and one inside test: a call costs as much as ~20 rays.
    both_origins = np.concatenate([origins, origins])
    both_dirs = np.concatenate([dirs, -dirs])
    d = query.depths(both_origins, both_dirs)
    test = both_origins + both_dirs * (0.5 * d)[:, None]
    ok = (d >= min_depth) & query.contains(test)
    forward, backward = int(ok[:k].sum()), int(ok[k:].sum())
    return DirectionTest(backward > forward, forward, backward, k)


def sample_thickness(query: MeshQuery, points: np.ndarray, normals: np.ndarray,
                     entries: bool = False):
    """Thickness below every top vertex: summed inside length of its ray along the slice normal.

    Parameters
    ----------
    query : MeshQuery
    points : (N, M, 3) array
    normals : (M, 3) array
    entries : bool
        Also return where each normal line enters the muscle
        (:meth:`MeshQuery.depths_and_entries`), for :func:`lay_on_surface`.

    Returns
    -------
    (N, M) ndarray, or a pair of them with ``entries``
    """
    n, m, _ = points.shape
    dirs = np.broadcast_to(normals[None, :, :], (n, m, 3)).reshape(-1, 3)
    depth, entry = query.depths_and_entries(points.reshape(-1, 3), dirs)
    return (depth.reshape(n, m), entry.reshape(n, m)) if entries else depth.reshape(n, m)


@dataclass
class SplitResult:
    splits: list[Split] = field(default_factory=list)
    notices: list[Notice] = field(default_factory=list)


#: What one cast costs before its first ray, in rays (measured by ``benchmarks/cast_cost.py``, about
#: 30 with the finer cell locator); :func:`_bisect` weighs it against the rays it casts in vain.
CAST_OVERHEAD_RAYS = 30


def _bisect(good: Callable[[np.ndarray, np.ndarray], np.ndarray], lo: np.ndarray, hi: np.ndarray,
            up_if_good: np.ndarray, steps: int, progress: Callable[[float], None]):
    """``steps`` bisection steps on many intervals, a few steps per evaluation.

    Each step halves every interval ``[lo, hi]``: it keeps the upper half
    where ``good`` at the midpoint equals ``up_if_good``, else the lower.
    A step's evaluation is one cast, whose fixed cost dwarfs a handful of
    rays, so ``levels`` steps are taken at once: every midpoint that the
    next ``levels`` steps could visit (``2**levels - 1`` per interval) is
    evaluated in one call, and the path is then walked through them. Each
    midpoint is computed exactly as the plain bisection computes it, so the
    result is the same to the last bit; only the number of calls changes.

    Parameters
    ----------
    good : callable
        ``good(interval, u)`` -> bool array: whether the point at parameter
        ``u`` of each listed interval is good.
    lo, hi : (K,) float arrays
    up_if_good : (K,) bool array
    steps : int
    progress : callable
        Told the fraction done (0 to 0.8 of the caller's bar) before each
        evaluation; may raise to cancel.

    Returns
    -------
    lo, hi : (K,) ndarrays
        The final brackets (new arrays).
    """
    k = len(lo)
    lo, hi = lo.astype(float), hi.astype(float)
    done = 0
    while done < steps:
        left = steps - done
        levels = min(range(1, min(left, 4) + 1), key=lambda L: -(-left // L) * (CAST_OVERHEAD_RAYS + k * (2 ** L - 1)))
        progress(0.8 * done / steps)
        nodes = 2 ** levels  # heap order: node i's halves are nodes 2i and 2i+1; node 0 unused
        node_lo, node_hi = np.empty((k, nodes)), np.empty((k, nodes))
        node_lo[:, 1], node_hi[:, 1] = lo, hi
        mid = np.empty((k, nodes))
        for i in range(1, nodes):
            mid[:, i] = 0.5 * (node_lo[:, i] + node_hi[:, i])
            if 2 * i < nodes:
                node_lo[:, 2 * i], node_hi[:, 2 * i] = node_lo[:, i], mid[:, i]
                node_lo[:, 2 * i + 1], node_hi[:, 2 * i + 1] = mid[:, i], node_hi[:, i]
        interval = np.repeat(np.arange(k), nodes - 1)
        ok = np.ones((k, nodes), bool)
        ok[:, 1:] = np.asarray(good(interval, mid[:, 1:].ravel())).reshape(k, nodes - 1)
        node = np.ones(k, dtype=np.int64)
        rows = np.arange(k)
        for _ in range(levels):
            m = mid[rows, node]
            up = ok[rows, node] == up_if_good
            lo, hi = np.where(up, m, lo), np.where(up, hi, m)
            node = 2 * node + up
        done += levels
    return lo, hi


def resolve_splits(query: MeshQuery, grid: TopGrid, normals: np.ndarray, thickness: np.ndarray,
                   ss: int, params: Parameters, min_depth: float,
                   cancel: Progress | Callable[[], bool] | None = None,
                   entry: np.ndarray | None = None) -> SplitResult:
    """Find splits between heads and move the fibres of each split gap apart (thesis 5.5.1).

    A top vertex thinner than ``min_depth`` lies over a gap between heads;
    so does one that floats over a cleft: its normal line meets the muscle
    only farther ahead than :data:`FLOATING_SHARE` of the depth it then
    finds (and than ``min_depth``). The thesis counts only the first kind;
    without the second, where two heads merge the cross-spline spans the
    cleft in the air and the fibres there kink down into the muscle and
    out again (58.8 degrees inside the two_head sample, and 2.6 mm outside).
    With the second, the vertices :func:`lay_on_surface` cannot reach are
    the ones the split moves.
    On its slice, bisection along the cross-spline segment from the first
    and the last such vertex towards the neighbouring guides finds the
    parameters t_a and t_b where the depth reaches ``split_depth_fraction``
    of the guide's depth. The fibres of the gap are split into two halves,
    resampled evenly over [t0, t_a] and [t_b, t1], so each fibre stays on
    the same side at every slice. ``grid`` and ``thickness`` (and
    ``entry``, the normal lines' entry distances, when given) are updated in
    place. ``cancel`` (a :class:`~musclegui.core.progress.Progress` or a bare
    cancel callable) is polled before every evaluation of the bisection
    (:func:`_bisect`) and before the moved fibres are measured, and told
    how far the bisection is.

    Raises
    ------
    InputError
        A guide vertex has no valid depth: the guide does not lie on the muscle.
    """
    progress = polling(cancel)
    result = SplitResult()
    n_top, m = thickness.shape
    n_guides = len(grid.guide_column)
    bad_guides = thickness[grid.guide_column] < min_depth
    if bad_guides.any():
        g, j = map(int, np.argwhere(bad_guides)[0])
        raise InputError(
            f"guide fibre {g} does not lie on the muscle at slice {j}: the muscle below it is "
            f"{thickness[grid.guide_column[g], j]:.3g} thick, less than the minimum depth {min_depth:.3g} "
            "(check that the guides lie on the top surface and that the normals point into the muscle)",
            guide=g, slice=j)
    if ss < 2:
        return result
    # The ss-1 interior fibres of a split gap go half to each side; the guide-g
    # side takes the extra one of an odd count.
    h1 = ss // 2
    h2 = ss - 1 - h1
    tasks = []  # (j, g, u_first_bad, u_last_bad)
    allowed = None if params.split_gaps is None else set(params.split_gaps)
    ignored = []
    over_gap = thickness < min_depth
    if entry is not None:
        over_gap |= np.nan_to_num(entry, nan=0.0) > np.maximum(FLOATING_SHARE * thickness, min_depth)
    for g in range(n_guides - 1):
        cols = np.arange(g * ss + 1, (g + 1) * ss)
        bad = over_gap[cols]  # (ss-1, m)
        if allowed is not None and g not in allowed:
            if bad.any():
                ignored.append(g)
            continue
        for j in np.flatnonzero(bad.any(axis=0)):
            idx = np.flatnonzero(bad[:, j])
            tasks.append((int(j), g, grid.u[j, cols[idx[0]]], grid.u[j, cols[idx[-1]]]))
    if ignored:
        result.notices.append(Notice(
            "split-ignored",
            f"fibres lie over thin or empty muscle, or float over a cleft, in guide gap(s) "
            f"{', '.join(map(str, ignored))}, which are not marked as split gaps "
            f"(split_gaps={tuple(sorted(allowed))}); they were left in place",
            guide=ignored[0]))
    if not tasks:
        return result
    jj = np.array([t[0] for t in tasks])
    gg = np.array([t[1] for t in tasks])
    frac = params.split_depth_fraction
    target_p = frac * thickness[grid.guide_column[gg], jj]
    target_n = frac * thickness[grid.guide_column[gg + 1], jj]
    # Bisection on both sides at once: [lo_a, hi_a] always brackets good -> bad, [lo_b, hi_b] bad -> good.
    lo_a, hi_a = np.zeros(len(tasks)), np.array([t[2] for t in tasks])
    lo_b, hi_b = np.array([t[3] for t in tasks]), np.ones(len(tasks))
    lo, hi = np.concatenate([lo_a, lo_b]), np.concatenate([hi_a, hi_b])
    slices, gaps = np.concatenate([jj, jj]), np.concatenate([gg, gg])
    target = np.concatenate([target_p, target_n])
    # Side a moves up where the depth is good, side b down.
    up_if_good = np.concatenate([np.ones(len(tasks), bool), np.zeros(len(tasks), bool)])
    lo, hi = _bisect(lambda at, u: query.depths(evaluate_cross(grid, slices[at], gaps[at], u), normals[slices[at]])
                     >= target[at], lo, hi, up_if_good, params.bisection_steps, progress)
    t_a, t_b = lo[:len(tasks)], hi[len(tasks):]
    # A split edge right at a guide squeezes that half's fibres onto the guide.
    squeezed = [(int(j), int(g)) for j, g, a, b in zip(jj, gg, t_a, t_b) if a < 0.5 / ss or 1 - b < 0.5 / ss]
    if squeezed:
        j0, g0 = squeezed[0]
        result.notices.append(Notice(
            "split-at-guide",
            f"on {len(squeezed)} slice(s) a split's edge lies next to a guide (first: slice {j0}, between "
            f"guides {g0} and {g0 + 1}): the muscle beside that guide is already thinner than "
            f"{params.split_depth_fraction:.0%} of its depth, so that head's fibres crowd onto the guide; "
            "move the guide onto the head's crest, or mark the split gaps by hand",
            slice=j0, guide=g0))
    # Every split slice's gap fibres are moved and measured in one cast.
    progress(0.8)
    cols = gg[:, None] * ss + np.arange(1, ss)[None, :]  # (tasks, ss - 1)
    u_new = np.concatenate([t_a[:, None] * np.arange(1, h1 + 1)[None, :] / h1,
                            t_b[:, None] + (1.0 - t_b[:, None]) * np.arange(h2)[None, :] / max(h2, 1)], axis=1)
    rows, cols = np.repeat(jj, ss - 1), cols.ravel()
    grid.relocate(rows, cols, u_new.ravel())
    thickness[cols, rows], moved_entry = query.depths_and_entries(grid.points[cols, rows], normals[rows])
    if entry is not None:
        entry[cols, rows] = moved_entry
    knots = grid.cross.knots
    edges = evaluate_cross(grid, np.repeat(jj, 2), np.repeat(gg, 2), np.column_stack([t_a, t_b]).ravel())
    for k, (j, g) in enumerate(zip(jj, gg)):
        t0, t1 = float(knots[j, g]), float(knots[j, g + 1])
        result.splits.append(Split(int(j), int(g), t0, t1, t0 + t_a[k] * (t1 - t0), t0 + t_b[k] * (t1 - t0),
                                   edges[2 * k], edges[2 * k + 1]))
    still = [(int(j), int(g)) for j, g in zip(jj, gg)
             if (thickness[g * ss + 1:(g + 1) * ss, j] < min_depth).any()]
    if still:
        result.notices.append(Notice(
            "split-unresolved",
            f"{len(still)} slice(s) still have fibres over a gap after splitting "
            f"(first: slice {still[0][0]}, between guides {still[0][1]} and {still[0][1] + 1})",
            slice=still[0][0], guide=still[0][1]))
    return result


def lay_on_surface(query: MeshQuery, grid: TopGrid, normals: np.ndarray, thickness: np.ndarray,
                   min_depth: float, reach: float = SNAP_REACH, entry: np.ndarray | None = None) -> int:
    """Move the interpolated top vertices onto the muscle's surface along their slice normal.

    The cross-splines run between guide vertices on the surface, so the
    fibres between guides float a little above a convex surface and sink a
    little below a concave one (a millimetre on the bipennate sample). Each
    such vertex moves to where its normal line enters the muscle, if that is
    within ``reach`` of its thickness; the thickness is then measured from
    there. Guide vertices and vertices over a split are left alone. This is
    not in the thesis (``snap_top_fibres=False`` turns it off); it keeps the
    top layer on the top surface, as the thesis intends.

    ``entry`` may pass the entry distances already found by
    :func:`sample_thickness` (kept up to date by :func:`resolve_splits`), so
    the rays are not cast twice.

    Returns
    -------
    int
        Number of vertices moved. ``grid.points`` and ``thickness`` are updated in place.
    """
    n, m = thickness.shape
    cols = np.setdiff1d(np.arange(n), grid.guide_column)
    if not len(cols):
        return 0
    pts = grid.points[cols].reshape(-1, 3)
    dirs = np.broadcast_to(normals[None], (len(cols), m, 3)).reshape(-1, 3)
    if entry is None:
        depth, entry = query.depths_and_entries(pts, dirs)
    else:
        depth, entry = thickness[cols].ravel(), entry[cols].ravel()
    new_depth = depth + np.clip(-np.nan_to_num(entry), 0.0, None)
    move = np.isfinite(entry) & (depth >= min_depth) & (np.abs(entry) <= reach * new_depth)
    pts = pts + dirs * np.where(move, entry, 0.0)[:, None]
    grid.points[cols] = pts.reshape(len(cols), m, 3)
    thickness[cols] = np.where(move, new_depth, thickness[cols].ravel()).reshape(len(cols), m)
    return int(move.sum())
