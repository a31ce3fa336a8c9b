"""The split search (stage 4): where its edges land, and the rays it casts along one slice normal."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from musclegui.core import Parameters, decompose, load_case
from musclegui.core.mesh.geometry import PARALLEL_BUILD_MIN, MeshQuery

SAMPLES = Path(__file__).resolve().parents[2] / "resources" / "samples"


def test_split_edges_sit_where_the_depth_crosses_the_fraction_on_two_head():
    case = load_case(SAMPLES / "two_head")
    params = Parameters()
    res = decompose(case, params)
    assert res.splits, "two_head has splits between its heads"
    query = MeshQuery(res.checked_case.muscle)
    frac = params.split_depth_fraction
    for s in res.splits:
        n = res.slice_normals[s.slice]
        guide_a = res.top_grid[s.gap * params.surface_subdivision, s.slice]
        guide_b = res.top_grid[(s.gap + 1) * params.surface_subdivision, s.slice]
        d_a, d_b = query.depths(np.array([s.edge_a, s.edge_b]), n)
        # Each edge is on the deep side of the crossing, as the bisection keeps it.
        assert d_a >= frac * query.depths(guide_a[None], n)[0]
        assert d_b >= frac * query.depths(guide_b[None], n)[0]
        assert s.t0 <= s.t_a < s.t_b <= s.t1


def test_many_rays_along_a_new_direction_add_no_kept_bins_and_agree_with_them():
    case = load_case(SAMPLES / "two_head")
    query = MeshQuery(case.muscle)
    before = len(query._bins)
    lo, hi = np.asarray(case.muscle.bounds).reshape(3, 2).T
    rng = np.random.default_rng(0)
    direction = np.array([0.1, -0.2, -0.97])
    direction /= np.linalg.norm(direction)
    pts = rng.uniform(lo, hi, (300, 3))
    few = query.depths(pts, direction)            # a split search's batch along one slice normal
    assert len(query._bins) == before              # nothing kept for a direction that may never come again
    many = np.concatenate([pts, rng.uniform(lo, hi, (PARALLEL_BUILD_MIN, 3))])
    binned = query.depths(many, direction)         # a batch large enough to bin the triangles along it
    assert len(query._bins) == before + 1
    # The locator and the bins find the same crossings; the binned test runs in the plane across
    # the lines (same barycentric rule), so the distances agree to rounding, not bit for bit.
    np.testing.assert_allclose(binned[:300], few, rtol=0, atol=1e-9 * query.diagonal)
    assert np.array_equal(binned[:300] > 0, few > 0)
    assert (few > 0).sum() > 50                    # the test rays do cross the muscle


def _plain_bisection(good, lo, hi, up_if_good, steps):
    """One evaluation per step: what the split search did before it looked several steps ahead."""
    lo, hi = lo.copy(), hi.copy()
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        up = good(np.arange(len(lo)), mid) == up_if_good
        lo, hi = np.where(up, mid, lo), np.where(up, hi, mid)
    return lo, hi


def test_the_bisection_lands_where_a_plain_one_does_in_fewer_evaluations():
    from musclegui.core.method.thickness import _bisect
    rng = np.random.default_rng(5)
    k = 9
    edge = rng.uniform(0.05, 0.95, k)          # where good turns bad (side a) or bad turns good (side b)
    up_if_good = np.arange(k) % 2 == 0
    lo, hi = np.zeros(k), np.ones(k)
    calls = []

    def good(at, u):
        calls.append(len(u))
        return np.where(up_if_good[at], u <= edge[at], u >= edge[at])

    for steps in (1, 2, 5, 20, 23):
        calls.clear()
        got = _bisect(good, lo, hi, up_if_good, steps, lambda _f: None)
        n_calls = len(calls)
        want = _plain_bisection(good, lo, hi, up_if_good, steps)
        assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])
        # The bracket holds the edge and is as narrow as ``steps`` halvings make it.
        assert np.all((got[0] <= edge) & (edge <= got[1]))
        assert np.allclose(got[1] - got[0], 0.5 ** steps)
        if steps >= 5:
            assert n_calls < steps, "each evaluation looks more than one step ahead"
    assert np.array_equal(lo, np.zeros(k)) and np.array_equal(hi, np.ones(k)), "the brackets given are not changed"


def test_the_bisection_can_be_cancelled_between_evaluations():
    from musclegui.core.errors import CancelledError
    from musclegui.core.method.thickness import _bisect
    seen = []

    def progress(fraction):
        seen.append(fraction)
        if len(seen) == 2:
            raise CancelledError("stop")

    try:
        _bisect(lambda at, u: u < 0.3, np.zeros(3), np.ones(3), np.ones(3, bool), 20, progress)
    except CancelledError:
        pass
    else:
        raise AssertionError("the cancel was not taken")
    assert seen[0] == 0.0 and 0.0 < seen[1] < 0.8
