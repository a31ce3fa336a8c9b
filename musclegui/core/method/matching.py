"""Stage 6's assignment problem (thesis 5.7): each fibre end to one attachment point at the least total cost.

The cost of a pair is the thesis's distance times bend (:func:`cost_matrix`).
:func:`assign` solves the assignment exactly with the Hungarian method
(:func:`match_dense`) while the cost matrix is small, and above
:data:`DENSE_LIMIT` pairs with a hand-written auction on a sparse candidate
graph (:func:`match_auction`), within a known fraction of the optimum.
:mod:`musclegui.core.method.attach` calls it for every side and every
shortening round.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from musclegui.core.mesh.geometry import zorder
from musclegui.core.progress import Progress, polling


def cost_matrix(p1: np.ndarray, p2: np.ndarray, points: np.ndarray) -> np.ndarray:
    """The thesis's cost dist(p1, b) * angle(p2->p1, p1->b), (F, P)."""
    u = p1 - p2
    u = u / np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-300)
    # One coordinate at a time on (F, P) arrays: no (F, P, 3) temporary and no reduction over
    # its short last axis, 2.5x quicker. The lengths are summed in the order np.linalg.norm
    # sums them (the same bits); the dot products may differ from einsum's in the last bit.
    w = [points[None, :, k] - p1[:, k, None] for k in range(3)]
    dist = np.sqrt((w[0] * w[0] + w[1] * w[1]) + w[2] * w[2])
    dot = (u[:, 0, None] * w[0] + u[:, 1, None] * w[1]) + u[:, 2, None] * w[2]
    return dist * np.arccos(np.clip(dot / np.maximum(dist, 1e-300), -1.0, 1.0))


#: Above this many fibre-point pairs the matching runs on a sparse candidate graph.
DENSE_LIMIT = 120_000
#: Candidate points per fibre end (and fibre ends per point) in the sparse matching.
NEIGHBOURS = 24
#: Largest relative excess over the optimal cost the auction may stop at.
AUCTION_TOLERANCE = 4e-3
#: Every how many-th end and point the coarse matching that predicts targets uses.
COARSE_STRIDE = 8
#: The auction hands over to shortest augmenting paths once this few ends are free.
AUCTION_SWITCH = 8
#: Epsilon-scaling divides epsilon by this much per phase.
AUCTION_SCALING = 16.0
#: Rounds of adding improving pairs from outside the candidate graph (see :func:`match_auction`).
PRICING_ROUNDS = 8
#: Improving pairs added per fibre end and pricing round.
PRICING_EDGES = 8
#: Pricing stops once the duality gap bound is below this fraction of the total cost.
PRICING_GAP = 1e-2
#: The first pricing look takes every this-many-th end only.
PRICING_STRIDE = 8


def _edge_costs(p1, p2, points, rows, cols):
    u = p1 - p2
    u = u / np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-300)
    w = points[cols] - p1[rows]
    dist = np.linalg.norm(w, axis=1)
    cos = np.einsum("ij,ij->i", u[rows], w) / np.maximum(dist, 1e-300)
    return dist * np.arccos(np.clip(cos, -1.0, 1.0))


def match_dense(p1: np.ndarray, p2: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Optimal assignment over the full cost matrix (Hungarian method).

    The matrix is rectangular (at least as many points as fibres);
    :func:`scipy.optimize.linear_sum_assignment` solves it directly.

    Returns
    -------
    (F,) int ndarray
        Point assigned to every fibre end.
    """
    cost = cost_matrix(p1, p2, points)
    rows, cols = linear_sum_assignment(cost)
    point = np.empty(len(p1), dtype=np.int64)
    point[rows] = cols
    return point


def _unit(x: np.ndarray, box: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    lo, span = box
    return (x - lo) / span


def predicted_targets(p1: np.ndarray, p2: np.ndarray, points: np.ndarray, stride: int = COARSE_STRIDE,
                      progress: Progress | None = None) -> np.ndarray:
    """Where each fibre end will roughly attach, from a coarse version of the same matching.

    Every ``stride``-th end and point along a Z-order curve are matched
    (recursively, by :func:`assign`), and each end takes the mean
    displacement of its three nearest coarse ends. The optimal matching
    moves ends a long way when the area's shape differs from the muscle's
    cross-section, so candidates picked near the ends themselves miss a
    third of the optimal pairs; candidates near these predictions miss few.
    """
    both = np.concatenate([p1, points])
    box = (both.min(0), np.maximum(np.ptp(both, axis=0), 1e-30))
    of = zorder(_unit(p1, box))[::stride]
    op = zorder(_unit(points, box))[::stride]
    coarse = assign(p1[of], p2[of], points[op], progress=progress)
    disp = points[op][coarse] - p1[of]
    _, nb = cKDTree(p1[of]).query(p1, k=min(3, len(of)))
    nb = nb.reshape(len(p1), -1)
    return p1 + disp[nb].mean(axis=1)


def _candidates(p1: np.ndarray, p2: np.ndarray, points: np.ndarray, tree: cKDTree, neighbours: int,
                progress: Progress | None = None):
    """Candidate points of every fibre end, padded with -1 into an (F, W) array.

    Each end gets the points nearest its predicted target, and each point
    the ends whose predictions are nearest to it, which gives every point a
    way in (a side with as many points as ends uses them all). Pairing
    ends and points in Z-order adds one full assignment, so the candidate
    graph always has one.
    """
    f, p = len(p1), len(points)
    poll = polling(progress)
    pred = predicted_targets(p1, p2, points, progress=progress)
    poll()
    _, fwd = tree.query(pred, k=min(neighbours, p))
    fwd = fwd.reshape(f, -1)
    poll()
    _, back = cKDTree(pred).query(points, k=min(neighbours, f))
    back = back.reshape(p, -1)
    poll()
    both = np.concatenate([p1, points])
    box = (both.min(0), np.maximum(np.ptp(both, axis=0), 1e-30))
    chain_f = zorder(_unit(p1, box))
    chain_p = zorder(_unit(points, box))[np.linspace(0, p - 1, f).round().astype(np.int64)]
    rows = np.concatenate([np.repeat(np.arange(f), fwd.shape[1]), back.ravel(), chain_f])
    cols = np.concatenate([fwd.ravel(), np.repeat(np.arange(p), back.shape[1]), chain_p])
    poll()
    return _pad(rows, cols, f, p)


def _pad(rows: np.ndarray, cols: np.ndarray, f: int, p: int) -> np.ndarray:
    """Edges (rows, cols), duplicates dropped, as an (F, W) array of columns padded with -1."""
    # scipy's COO-to-CSR conversion drops duplicates and sorts each row's columns
    # in linear time, where sorting the keys with np.unique was a large part of a big side's match.
    graph = csr_matrix((np.ones(len(rows), dtype=np.int32), (rows, cols)), shape=(f, p))
    graph.sum_duplicates()
    counts = np.diff(graph.indptr)
    rows, cols = np.repeat(np.arange(f), counts), graph.indices.astype(np.int64)
    slot = np.arange(len(rows)) - np.repeat(np.cumsum(counts) - counts, counts)
    cand = np.full((f, counts.max()), -1, dtype=np.int64)
    cand[rows, slot] = cols
    return cand


class _Residual:
    """The auction's residual graph, for shortest augmenting paths by :func:`scipy.sparse.csgraph.dijkstra`.

    Nodes are the F ends, then the P points, then one sink. Every end has an
    edge to each of its candidates (its own point included: the only way
    into an assigned end is from its point, so that edge never shortens a
    path); every point has one edge, to its owner or, while it is free, to
    the sink. The structure is fixed for the whole matching and only the
    weights and the points' targets are rewritten, so each search costs one
    pass over the edges and one Dijkstra run in C.
    """

    def __init__(self, cand: np.ndarray, valid: np.ndarray, p: int, floor: float, cap: float):
        f = len(cand)
        self.f, self.p, self.valid = f, p, valid
        counts = valid.sum(axis=1)
        self.ne = ne = int(counts.sum())
        indptr = np.concatenate([[0], np.cumsum(counts), ne + 1 + np.arange(p), [ne + p]])
        indices = np.concatenate([cand[valid] + f, np.full(p, f + p)])
        self.graph = csr_matrix((np.zeros(ne + p), indices, indptr), shape=(f + p + 1, f + p + 1))
        # Searches stop at ``limit`` (twice the last path's length): most
        # augmenting paths are short, and a bounded search scans far fewer nodes.
        self.limit, self.floor, self.cap = np.inf, floor, cap

    def shortest(self, reduced: np.ndarray, owner: np.ndarray, source: int):
        """Distances and predecessors from end ``source``, or None when no free point is reachable."""
        f, p, g = self.f, self.p, self.graph
        # Reduced costs are >= -epsilon under epsilon-complementary slackness;
        # clamping them at 0 keeps Dijkstra exact on a graph epsilon away.
        g.data[:self.ne] = np.maximum(reduced[self.valid], 0.0)
        g.indices[self.ne:] = np.where(owner >= 0, owner, f + p)
        limit = self.limit
        while True:
            dist, pred = dijkstra(g, indices=source, return_predecessors=True, limit=limit)
            if np.isfinite(dist[f + p]):
                break
            if not np.isfinite(limit):
                return None
            limit = limit * 4.0 if limit < self.cap else np.inf
        self.limit = max(2.0 * dist[f + p], self.floor)
        return dist, pred


def _augment(res: _Residual, cost, cand_safe, price, owner, assigned, slot, source: int) -> bool:
    """Give free end ``source`` a point along a shortest augmenting path (one Hungarian step).

    Prices of the points scanned before the path's end rise by how much
    nearer they were, as in the Hungarian method; that keeps every end
    within epsilon of its best candidate, so the auction's guarantee holds.
    """
    f, p = res.f, res.p
    val = cost + price[cand_safe]
    rows = np.arange(f)
    mine = np.where(assigned >= 0, val[rows, np.maximum(slot, 0)], val.min(axis=1))
    out = res.shortest(val - mine[:, None], owner, source)
    if out is None:
        return False
    dist, pred = out
    dstar = dist[f + p]
    dp = dist[f:f + p]
    scanned = dp < dstar
    price[scanned] += dstar - dp[scanned]
    # Walk back from the free point: point <- end <- that end's old point <- ...
    back, was = pred.tolist(), assigned.tolist()
    ends, pts = [], []
    node = back[f + p]
    while True:
        e = back[node]
        ends.append(e)
        pts.append(node - f)
        if e == source:
            break
        node = was[e] + f
    ends, pts = np.array(ends), np.array(pts)
    owner[pts] = ends
    assigned[ends] = pts
    slot[ends] = np.argmax(cand_safe[ends] == pts[:, None], axis=1)
    return True


def _cost_rows(p1: np.ndarray, p2: np.ndarray, points: np.ndarray) -> np.ndarray:
    """:func:`cost_matrix` by matrix products, about four times faster, for pricing.

    Distances come from ``|a|^2 - 2 a.b + |b|^2``, which loses digits for a
    point very near an end (an absolute error near 1e-8 of the coordinates),
    harmless for choosing which pairs to add; the matching itself uses
    exact costs.
    """
    u = p1 - p2
    u = u / np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-300)
    d = p1 @ points.T
    d *= -2.0
    d += np.einsum("ij,ij->i", points, points)[None, :]
    d += np.einsum("ij,ij->i", p1, p1)[:, None]
    np.maximum(d, 0.0, out=d)
    np.sqrt(d, out=d)
    c = u @ points.T
    c -= np.einsum("ij,ij->i", p1, u)[:, None]
    np.divide(c, np.maximum(d, 1e-300), out=c)
    np.clip(c, -1.0, 1.0, out=c)
    np.arccos(c, out=c)
    c *= d
    return c


def _pricing(p1, p2, points, price, mine, eps, stride: int = 1, per_row: int = PRICING_EDGES,
             poll: Progress | None = None):
    """Duality gap bound and improving pairs of the full problem, from the auction's prices.

    End i, attached at reduced value ``mine[i]`` (its cost plus its point's
    price), would rather take point j when ``c(i, j) + price[j] < mine[i] - eps``.
    By linear-programming duality, with every free point at price 0,
    ``sum_i (mine[i] - min_j (c(i, j) + price[j]))`` bounds how far the total
    cost is above the optimum of the full problem, not just of the
    candidate graph. The cost rows are computed in blocks of ends, so
    memory stays small; ``stride`` > 1 looks at every stride-th end only and
    scales the bound up (an estimate, not a bound).

    Returns
    -------
    gap : float
        The bound (or its estimate).
    rows, cols : int ndarrays
        At most ``per_row`` of the most improving pairs of every end looked at.
    """
    f, p = len(p1), len(points)
    ends = np.arange(0, f, stride)
    # Blocks of about 250,000 pairs: small in memory, and a cancel poll every few tens of milliseconds.
    block = max(1, 250_000 // max(p, 1))
    gap = 0.0
    out_r, out_c = [], []
    for lo in range(0, len(ends), block):
        if poll is not None:
            poll()
        e = ends[lo:lo + block]
        gain = _cost_rows(p1[e], p2[e], points)
        gain += price[None, :]
        np.subtract(mine[e, None], gain, out=gain)          # mine - (c + price)
        gap += float(gain.max(axis=1).sum())
        gain -= eps
        r = np.flatnonzero((gain > 0).any(axis=1))
        if not len(r):
            continue
        g = gain[r]
        k = min(per_row, p)
        top = np.argpartition(-g, k - 1, axis=1)[:, :k] if k < p else np.tile(np.arange(p), (len(r), 1))
        ok = np.take_along_axis(g, top, axis=1) > 0
        out_r.append(np.repeat(e[r], k).reshape(len(r), k)[ok])
        out_c.append(top[ok])
    gap *= f / len(ends)
    if not out_r:
        return gap, np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64)
    return gap, np.concatenate(out_r), np.concatenate(out_c)


def _solve(cost, cand_safe, valid, price, owner, assigned, slot, eps, eps_final, finite_max, price_cap,
           progress: Progress | None = None) -> bool:
    """Run the auction from the current state down to ``eps_final``; False when no full assignment exists.

    ``progress`` is polled every bidding round and every augmenting path,
    and told the share of ends assigned (it only ever moves forward).
    """
    f, p = len(cost), len(price)
    progress = polling(progress)
    progress()
    residual = _Residual(cand_safe, valid, p, eps_final, price_cap)
    progress()
    free = np.flatnonzero(assigned < 0)
    while True:
        while len(free) > AUCTION_SWITCH:
            progress(1.0 - len(free) / f)
            val = cost[free] + price[cand_safe[free]]
            best = np.argmin(val, axis=1)
            v1 = val[np.arange(len(free)), best]
            val[np.arange(len(free)), best] = np.inf
            v2 = val.min(axis=1)
            v2 = np.where(np.isfinite(v2), v2, v1 + finite_max + eps)
            obj = cand_safe[free, best]
            bid = price[obj] + (v2 - v1) + eps
            # The highest bid on each object wins it.
            order = np.lexsort((-bid, obj))
            first = np.concatenate([[True], obj[order][1:] != obj[order][:-1]])
            win = order[first]
            wobj, wper, wbid = obj[win], free[win], bid[win]
            if wbid.max() > price_cap:
                return False
            losers = owner[wobj]
            losers = losers[losers >= 0]
            assigned[losers] = -1
            owner[wobj] = wper
            assigned[wper] = wobj
            slot[wper] = best[win]
            price[wobj] = wbid
            keep = np.ones(len(free), dtype=bool)
            keep[win] = False
            free = np.concatenate([free[keep], losers])
        for source in free:
            progress()
            if not _augment(residual, cost, cand_safe, price, owner, assigned, slot, int(source)):
                return False
        if eps <= eps_final:
            return True
        eps = max(eps / AUCTION_SCALING, eps_final)
        # Warm start: only the ends whose assignment is no longer eps-optimal bid again.
        val = cost + price[cand_safe]
        mine = val[np.arange(f), slot]
        free = np.flatnonzero(mine > val.min(axis=1) + eps)
        owner[assigned[free]] = -1
        assigned[free] = -1


def match_auction(p1: np.ndarray, p2: np.ndarray, points: np.ndarray, tree: cKDTree | None = None,
                  neighbours: int = NEIGHBOURS, tolerance: float = AUCTION_TOLERANCE,
                  pricing_rounds: int = PRICING_ROUNDS,
                  progress: Progress | None = None) -> np.ndarray | None:
    """Near-optimal assignment on a sparse candidate graph: Bertsekas's auction with a Hungarian tail.

    Written by hand because neither of scipy's solvers scales here: the
    dense Hungarian method (``linear_sum_assignment``) grows with the cube
    of the fibre count (1.5 s for 1,700 fibres on this machine, and a
    10,000 x 10,000 matrix does not fit in memory), and its sparse LAPJV
    (``min_weight_full_bipartite_matching``) took 8 s at 2,000 ends with 24
    candidates each on these geometric costs.

    1. Each end may first take one of its candidate points (see
       :func:`_candidates`).
    2. The auction bids for all unassigned ends at once (Jacobi bidding,
       vectorised), with epsilon-scaling when there are as many points as
       ends. That settles most ends in a few hundred cheap rounds, but the
       last few move along long chains of displacements, one link per
       round (thousands of rounds). So once at most :data:`AUCTION_SWITCH`
       ends are free, each is placed by one shortest augmenting path on the
       reduced costs, found by :func:`scipy.sparse.csgraph.dijkstra`. Both
       keep epsilon-complementary slackness, so the total cost is within
       F * epsilon of the best assignment on the candidate graph; epsilon
       is ``tolerance`` times a lower bound of that cost over F.
    3. Pricing: the final prices show which pairs outside the candidate
       graph would improve the matching (:func:`_pricing`). They are
       added, their ends bid again, and this repeats until there are none
       (or ``pricing_rounds`` times). Candidates picked by geometry alone
       miss up to a few percent of cost on pennate muscles; with pricing
       the result is within F * epsilon of the full problem's optimum.

    ``progress`` (a :class:`~musclegui.core.progress.Progress`) is polled
    for cancel inside every loop and told how far the matching is.

    Returns
    -------
    (F,) int ndarray or None
        Point of every fibre end, or None when the candidate graph has no
        full assignment (the caller then solves the dense problem).
    """
    f, p = len(p1), len(points)
    progress = polling(progress)
    tree = tree if tree is not None else cKDTree(points)
    cand = _candidates(p1, p2, points, tree, neighbours, progress.sub(0.0, 0.2))
    progress()
    valid = cand >= 0
    rows = np.repeat(np.arange(f), cand.shape[1]).reshape(cand.shape)
    cost = np.full(cand.shape, np.inf)
    cost[valid] = _edge_costs(p1, p2, points, rows[valid], cand[valid])
    progress(0.2)
    finite_max = float(cost[valid].max())
    lower = float(np.min(cost, axis=1).sum())
    eps_final = max(tolerance * lower / f, 1e-12 * (finite_max + 1.0))
    # No full assignment exists once some price climbs past what any cost could justify.
    price_cap = 4.0 * (finite_max + eps_final) * f + 1.0
    price = np.zeros(p)
    # With more points than ends the free points must keep the lowest price
    # (zero), so the prices start there and epsilon at its final value.
    eps = max(lower / f, eps_final) if p == f else eps_final
    owner = np.full(p, -1, dtype=np.int64)
    assigned = np.full(f, -1, dtype=np.int64)
    slot = np.full(f, -1, dtype=np.int64)
    if not _solve(cost, np.where(valid, cand, 0), valid, price, owner, assigned, slot,
                  eps, eps_final, finite_max, price_cap, progress.sub(0.2, 0.6)):
        return None
    pricing = progress.sub(0.6, 1.0).steps(pricing_rounds + 1)
    for k in range(pricing_rounds + 1):
        pricing[k](0.0)
        own = _edge_costs(p1, p2, points, np.arange(f), assigned)
        total = float(own.sum())
        mine = own + price[assigned]
        # A cheap look at every 8th end first: most sides need no pricing.
        stride = PRICING_STRIDE if k == 0 else 1
        gap, new_r, new_c = _pricing(p1, p2, points, price, mine, eps_final, stride, poll=pricing[k])
        pricing[k](0.1)
        if gap <= PRICING_GAP * total or k == pricing_rounds:
            break
        if stride > 1:
            gap, new_r, new_c = _pricing(p1, p2, points, price, mine, eps_final, poll=pricing[k])
            if gap <= PRICING_GAP * total:
                break
        if not len(new_r):
            break
        r_old, s_old = np.nonzero(valid)
        cand = _pad(np.concatenate([r_old, new_r]), np.concatenate([cand[r_old, s_old], new_c]), f, p)
        pricing[k](0.15)
        valid = cand >= 0
        rows = np.repeat(np.arange(f), cand.shape[1]).reshape(cand.shape)
        cost = np.full(cand.shape, np.inf)
        cost[valid] = _edge_costs(p1, p2, points, rows[valid], cand[valid])
        pricing[k](0.2)
        cand_safe = np.where(valid, cand, 0)
        slot = np.argmax(cand_safe == assigned[:, None], axis=1)
        pricing[k](0.25)
        if p == f:
            # The ends that would gain bid again, from the prices reached so far.
            loose = np.unique(new_r)
            owner[assigned[loose]] = -1
            assigned[loose] = -1
        else:
            # With more points than ends, freeing a point that had been bid up
            # would leave it dearer than the taken ones, and neither the
            # auction's guarantee nor the gap bound holds then: start over
            # from zero prices on the larger graph.
            price[:] = 0.0
            owner[:] = -1
            assigned[:] = -1
        finite_max = max(finite_max, float(cost[valid].max()))
        price_cap = 4.0 * (finite_max + eps_final) * f + 1.0
        if not _solve(cost, cand_safe, valid, price, owner, assigned, slot,
                      eps_final, eps_final, finite_max, price_cap, pricing[k].sub(0.3, 1.0)):
            return None
    progress(1.0)
    return assigned


def assign(p1: np.ndarray, p2: np.ndarray, points: np.ndarray, tree: cKDTree | None = None,
           sparse: bool | None = None, progress: Progress | None = None) -> np.ndarray:
    """Point index of every fibre end: the full Hungarian method, or the sparse auction when large."""
    progress = polling(progress)
    use_sparse = len(p1) * len(points) > DENSE_LIMIT if sparse is None else sparse
    point = match_auction(p1, p2, points, tree, progress=progress) if use_sparse else None
    if point is None:
        # One call into scipy: it cannot be interrupted, but below DENSE_LIMIT pairs it takes milliseconds.
        progress()
        point = match_dense(p1, p2, points)
    return point
