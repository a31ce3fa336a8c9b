"""Stage 6 matching: the sparse auction against the dense optimum, one-to-one, reproducible."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

import musclegui.core.method.attach as attach_mod
from musclegui.core import Parameters, decompose, load_case
from musclegui.core.method.attach import match
from musclegui.core.method.matching import DENSE_LIMIT, assign, cost_matrix, match_auction

SAMPLES = Path(__file__).resolve().parents[2] / "resources" / "samples"
# The samples the thesis's method runs on: those with guides (unipennate and bipennate_sheet are the
# harmonic method's, tests/core/test_harmonic.py).
SAMPLE_NAMES = sorted(p.name for p in SAMPLES.iterdir()
                      if (p / "m0.vtk").exists() and (p / "f0.vtk").exists()) if SAMPLES.exists() else []
#: The issue's bound on the sparse matching's total cost over the dense optimum.
TOLERANCE = 0.01


def optimum(p1, p2, points):
    cost = cost_matrix(p1, p2, points)
    r, c = linear_sum_assignment(cost)
    return cost, float(cost[r, c].sum())


def check_sparse(p1, p2, points, tolerance=TOLERANCE):
    """The auction's assignment is one-to-one and within ``tolerance`` of the optimum; returns the excess."""
    got = match_auction(p1, p2, points)
    assert got is not None
    assert got.shape == (len(p1),)
    assert got.min() >= 0 and got.max() < len(points)
    assert len(np.unique(got)) == len(got), "two fibre ends share an attachment point"
    cost, best = optimum(p1, p2, points)
    total = float(cost[np.arange(len(p1)), got].sum())
    assert total >= best - 1e-9 * abs(best)
    excess = total / best - 1.0
    assert excess <= tolerance, f"sparse matching {100 * excess:.2f}% above the optimum"
    return excess


def ends_towards_plane(n, rng, tilt=0.0, spread=1.0):
    """Fibre ends in a slab x in [5, 15] pointing towards the plane x=0, tilted by ``tilt`` rad about z."""
    p1 = np.column_stack([rng.uniform(5, 15, n), rng.uniform(-20, 20, n) * spread, rng.uniform(0, 20, n)])
    d = np.array([-np.cos(tilt), np.sin(tilt), 0.0])
    p2 = p1 - 2.0 * d + rng.normal(scale=0.1, size=(n, 3))
    return p1, p2


def disc(n, rng, centre, radius, axis=0):
    r = radius * np.sqrt(rng.uniform(0, 1, n))
    t = rng.uniform(0, 2 * np.pi, n)
    pts = np.tile(np.asarray(centre, dtype=float), (n, 1))
    a, b = [k for k in range(3) if k != axis]
    pts[:, a] += r * np.cos(t)
    pts[:, b] += r * np.sin(t)
    return pts


# ---------------------------------------------------------------- hand-made cases

def test_square_problem_facing_the_area():
    rng = np.random.default_rng(0)
    p1, p2 = ends_towards_plane(700, rng)
    pts = disc(700, rng, (0, 0, 10), 15)
    assert len(p1) * len(pts) > DENSE_LIMIT          # the sparse path is the default here
    check_sparse(p1, p2, pts)


def test_oblique_ends_and_an_offset_area():
    # Pennate-like: ends come in at 50 degrees and the area is off to one side
    # and narrower than the muscle's cross-section, so optimal pairs are far
    # from the ends' nearest points.
    rng = np.random.default_rng(1)
    p1, p2 = ends_towards_plane(600, rng, tilt=np.radians(50))
    pts = disc(600, rng, (0, 25, 10), 6)
    check_sparse(p1, p2, pts)


def test_more_points_than_ends_on_two_areas():
    # Two areas on one side (a two-headed muscle): every area has as many
    # points as there are ends, so half the points stay free.
    rng = np.random.default_rng(2)
    p1, p2 = ends_towards_plane(500, rng, tilt=np.radians(20))
    pts = np.concatenate([disc(500, rng, (0, -12, 10), 8), disc(500, rng, (0, 14, 8), 6)])
    got = match_auction(p1, p2, pts)
    assert len(np.unique(got)) == 500
    check_sparse(p1, p2, pts)


def test_y_shaped_split_onto_two_small_areas():
    # The ends of one wide muscle divide between two small areas far apart.
    rng = np.random.default_rng(3)
    p1, p2 = ends_towards_plane(560, rng, spread=1.5)
    a = disc(280, rng, (0, -35, 10), 4)
    b = disc(280, rng, (0, 35, 10), 4)
    check_sparse(p1, p2, np.concatenate([a, b]))


def test_every_end_gets_its_point_when_the_answer_is_obvious():
    # Points straight ahead of each end at unit distance: the identity
    # pairing costs 0 and is the only optimum.
    rng = np.random.default_rng(4)
    p1 = rng.uniform(0, 100, (900, 3))
    p2 = p1 + np.array([0.0, 0.0, 1.0])
    pts = p1 - np.array([0.0, 0.0, 1.0])
    order = rng.permutation(900)
    got = match_auction(p1, p2, pts[order])
    assert np.array_equal(order[got], np.arange(900))


def test_pricing_repairs_what_candidates_miss():
    rng = np.random.default_rng(1)
    p1, p2 = ends_towards_plane(600, rng, tilt=np.radians(50))
    pts = disc(600, rng, (0, 25, 10), 6)
    cost, best = optimum(p1, p2, pts)
    rows = np.arange(len(p1))
    plain = cost[rows, match_auction(p1, p2, pts, pricing_rounds=0)].sum() / best - 1
    priced = cost[rows, match_auction(p1, p2, pts)].sum() / best - 1
    assert priced <= plain + 1e-12
    assert priced <= TOLERANCE


def test_match_reports_the_assignment_it_made():
    rng = np.random.default_rng(5)
    p1, p2 = ends_towards_plane(600, rng)
    pts = disc(600, rng, (0, 0, 10), 15)
    area = (np.arange(600) >= 300).astype(int)
    res = match(p1, p2, pts, area)
    cost = cost_matrix(p1, p2, pts)
    assert res.cost == pytest.approx(cost[np.arange(600), res.point].sum())
    assert np.array_equal(res.target, pts[res.point])
    assert np.array_equal(res.area, area[res.point])


def test_dense_and_sparse_agree_below_the_limit():
    rng = np.random.default_rng(6)
    p1, p2 = ends_towards_plane(200, rng)
    pts = disc(260, rng, (0, 0, 10), 15)
    dense = assign(p1, p2, pts)                       # 52k pairs: the Hungarian method
    sparse = assign(p1, p2, pts, sparse=True)
    cost = cost_matrix(p1, p2, pts)
    rows = np.arange(200)
    assert cost[rows, sparse].sum() <= cost[rows, dense].sum() * (1 + TOLERANCE)


def test_auction_is_deterministic():
    rng = np.random.default_rng(7)
    p1, p2 = ends_towards_plane(800, rng, tilt=np.radians(30))
    pts = np.concatenate([disc(800, rng, (0, -10, 10), 9), disc(800, rng, (0, 12, 10), 7)])
    a = match_auction(p1, p2, pts)
    b = match_auction(p1.copy(), p2.copy(), pts.copy())
    assert np.array_equal(a, b)


# ---------------------------------------------------------------- the samples

def captured_matchings(case, params, monkeypatch):
    """Every (p1, p2, points) that stage 6 matched during one decomposition."""
    seen = []
    real = attach_mod.match

    def spy(p1, p2, points, point_area, *args, **kw):
        seen.append((p1.copy(), p2.copy(), points.copy()))
        return real(p1, p2, points, point_area, *args, **kw)

    monkeypatch.setattr(attach_mod, "match", spy)
    decompose(case, params)
    monkeypatch.setattr(attach_mod, "match", real)
    return seen


@pytest.mark.skipif(not SAMPLE_NAMES, reason="resources/samples has not been generated")
@pytest.mark.parametrize("name", SAMPLE_NAMES)
def test_sparse_matching_is_within_one_percent_on_the_samples(name, monkeypatch):
    case = load_case(SAMPLES / name)
    # SS = 12, VS = 10 gives 557-689 fibres: every side takes the sparse path.
    seen = captured_matchings(case, Parameters(surface_subdivision=12, volume_subdivision=10, seed=3),
                              monkeypatch)
    assert seen
    # The first and last matching of each side (the first and last shortening round).
    half = len(seen) // 2 if len(seen) > 2 else 1
    picks = {0, half - 1, half, len(seen) - 1} & set(range(len(seen)))
    for k in sorted(picks):
        p1, p2, pts = seen[k]
        assert len(p1) * len(pts) > DENSE_LIMIT
        check_sparse(p1, p2, pts)


@pytest.mark.skipif(not SAMPLE_NAMES, reason="resources/samples has not been generated")
@pytest.mark.parametrize("name", SAMPLE_NAMES)
def test_decomposition_is_identical_between_runs(name):
    case = load_case(SAMPLES / name)
    params = Parameters(surface_subdivision=10, volume_subdivision=10, seed=11)
    a = decompose(case, params)
    b = decompose(case, params)
    assert len(a.fibres) == len(b.fibres)
    assert all(np.array_equal(x, y) for x, y in zip(a.fibres, b.fibres))
    assert np.array_equal(a.start_area, b.start_area) and np.array_equal(a.end_area, b.end_area)
    assert a.shortening_rounds == b.shortening_rounds
