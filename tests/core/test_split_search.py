"""The split search (stage 4): batched bisection, and the rays it casts along one slice normal."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from musclegui.core import Parameters, decompose, load_case
from musclegui.core.geometry import MeshQuery, PARALLEL_BUILD_MIN
from musclegui.core.progress import Progress
from musclegui.core.surface import evaluate_cross, top_grid
from musclegui.core.thickness import SEARCH_RAYS, _bisect

SAMPLES = Path(__file__).resolve().parents[2] / "resources" / "samples"


class _WavyQuery:
    """Depth along y only, with several crossings of any target (so the bisection's path matters)."""

    calls = 0

    def depths(self, points, normals):
        type(self).calls += 1
        y = np.asarray(points).reshape(-1, 3)[:, 1]
        return 5.0 + 4.0 * np.sin(1.7 * y) + 0.3 * y


def _plain_bisection(query, grid, jj, gg, lo, hi, target, falling, steps):
    # The thesis's bisection, one step and one cast at a time: what _bisect must reproduce bit for bit.
    lo, hi = lo.copy(), hi.copy()
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        pts = np.array([evaluate_cross(grid, j, [g], [u])[0] for j, g, u in zip(jj, gg, mid)])
        good = query.depths(pts, None) >= target
        up = good != falling
        lo = np.where(up, mid, lo)
        hi = np.where(up, hi, mid)
    return lo, hi


@pytest.mark.parametrize("steps", [1, 3, 7, 20, 33])
@pytest.mark.parametrize("rows", [1, 6, 150])
def test_batched_bisection_gives_the_plain_bisection_bit_for_bit(steps, rows):
    x = np.linspace(0, 40, 7)
    guides = np.stack([np.column_stack([x, np.full(7, y), 0.3 * np.sin(x + y)]) for y in (0.0, 4.0, 9.0, 15.0)])
    grid = top_grid(guides, 5, "catmull-rom")
    rng = np.random.default_rng(steps * 100 + rows)
    jj = rng.integers(0, 7, rows)
    gg = rng.integers(0, 3, rows)
    lo = rng.uniform(0, 0.4, rows)
    hi = rng.uniform(0.6, 1.0, rows)
    target = rng.uniform(2, 8, rows)
    falling = rng.random(rows) < 0.5
    normals = np.tile([0.0, 0.0, -1.0], (7, 1))
    want = _plain_bisection(_WavyQuery(), grid, jj, gg, lo, hi, target, falling, steps)
    _WavyQuery.calls = 0
    got = _bisect(_WavyQuery(), grid, normals, jj, gg, lo, hi, target, falling, steps, Progress())
    assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])
    assert np.all(got[1] - got[0] == pytest.approx((hi - lo) / 2 ** steps))
    # Fewer casts than steps whenever a batch of rays has room for more than one step.
    if 2 * rows < SEARCH_RAYS and steps > 1:
        assert _WavyQuery.calls < steps


def test_batched_bisection_stops_when_cancelled():
    grid = top_grid(np.stack([np.column_stack([np.arange(5.0), np.full(5, y), np.zeros(5)]) for y in (0, 5)]),
                    3, "catmull-rom")
    from musclegui.core.errors import CancelledError
    with pytest.raises(CancelledError):
        _bisect(_WavyQuery(), grid, np.tile([0, 0, -1.0], (5, 1)), np.zeros(1, int), np.zeros(1, int),
                np.zeros(1), np.ones(1), np.ones(1), np.zeros(1, bool), 20, Progress(cancel=lambda: True))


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
    assert np.array_equal(binned[:300], few)       # the locator and the bins find the same crossings
    assert (few > 0).sum() > 50                    # the test rays do cross the muscle

