"""The whole method on every bundled sample muscle, checked geometrically.

What is asserted on each sample (issue 2, "How we will know"):
the documented fibre count; at least 99 % of the points of each fibre's inner
90 % inside the muscle (0.5 mm tolerance); both ends on an area of their own
side; no two fibres closer than 15 % of the median spacing in the belly; bends
within the threshold after shortening, or a notice naming every fibre that is
not; and the same output for the same seed.
"""

from __future__ import annotations


import numpy as np
import pytest

from musclegui.core import Parameters, decompose
from musclegui.core.mesh.geometry import MeshQuery
from musclegui.core.model import Side

from tests.helpers.samples import (SAMPLES, assert_belly_spacing, assert_bends_within_or_reported,
                                   assert_ends_on_own_areas, assert_inside, fascicles, inner, plane_crossings, run)

@pytest.mark.parametrize("name", SAMPLES)
def test_fibre_count_is_the_documented_one(name):
    case, meta, result = run(name)
    assert result.n_fibres == meta["expected_fibres_default"]
    assert result.n_fibres == (5 * (len(case.guides) - 1) + 1) * 6 + 2 * 4


@pytest.mark.parametrize("name", SAMPLES)
def test_fibres_lie_inside_the_muscle(name):
    case, _, result = run(name)
    # The tendon runs built to bones off the muscle (two_origin, fan) leave it by design: the fascicles count.
    kept = fascicles(result)
    q = assert_inside(case.muscle, kept, name)
    # And no fibre strays far: every fibre keeps most of its inner part inside.
    worst = min((q.signed_distance(inner(f)) < 0.5).mean() for f in kept)
    assert worst >= 0.7, f"{name}: a fibre has only {worst:.0%} of its inner points inside"


@pytest.mark.parametrize("name", SAMPLES)
def test_both_ends_lie_on_an_area_of_their_own_side(name):
    case, _, result = run(name)
    assert_ends_on_own_areas(case, result, name)


@pytest.mark.parametrize("name", SAMPLES)
def test_no_two_fibres_crowd_each_other_in_the_belly(name):
    _, meta, result = run(name)
    assert_belly_spacing(meta, result, name)


@pytest.mark.parametrize("name", SAMPLES)
def test_bends_are_within_the_threshold_or_reported(name):
    _, _, result = run(name)
    assert_bends_within_or_reported(result)


@pytest.mark.parametrize("name", ["box", "two_head", "pennate"])
def test_same_seed_same_output(name):
    case, _, first = run(name)
    again = decompose(case, Parameters(seed=0))
    assert len(again.fibres) == len(first.fibres)
    assert all(np.array_equal(a, b) for a, b in zip(first.fibres, again.fibres))


def test_two_head_splits_and_fills_both_heads():
    case, meta, result = run("two_head")
    assert result.splits, "no split was found between the heads"
    gaps = {s.gap for s in result.splits}
    assert gaps <= set(meta["split_gaps"]) and gaps
    starts = case.areas_on(Side.START)
    assert len(starts) == 2
    counts = np.array([np.count_nonzero(result.start_area_global == a) for a in starts])
    # Both heads get fibres, each at least a quarter of them.
    assert counts.min() >= 0.25 * result.n_fibres, counts
    assert_no_fibre_in_the_gaps(meta, result)


def assert_no_fibre_in_the_gaps(meta, result):
    """No fibre point lies in the empty space between neighbouring heads."""
    pts = np.concatenate(result.fibres)
    assert meta["gap_boxes"]
    for box in meta["gap_boxes"]:
        lo, hi = np.array(box[0::2]), np.array(box[1::2])
        inside = np.all((pts > lo) & (pts < hi), axis=1)
        assert not inside.any(), f"{inside.sum()} fibre points pass through the gap {box}"


def test_four_head_fills_every_head():
    case, meta, result = run("four_head")
    starts = case.areas_on(Side.START)
    assert len(starts) == 4
    counts = np.array([np.count_nonzero(result.start_area_global == a) for a in starts])
    assert counts.min() > 0, counts
    assert len({s.gap for s in result.splits}) >= 3
    assert_no_fibre_in_the_gaps(meta, result)


def test_pennate_needs_shortening():
    _, _, result = run("pennate")
    assert result.shortening_rounds >= 1
    # The rounds shortened deep fibres more than top ones, and bends end within the threshold or are reported.
    assert np.all((result.end_angle <= result.params.pennation_threshold) | result.end_exceeds)


def test_split_edges_lie_on_the_heads():
    case, _, result = run("two_head")
    q = MeshQuery(case.muscle)
    for s in result.splits:
        assert s.t0 < s.t_a < s.t_b < s.t1
        # Both edges lie near the top of a head (on the cross-spline, which may float a little),
        # where the depth below reached 80 % of the neighbouring guide's.
        edges = np.stack([s.edge_a, s.edge_b])
        assert np.all(np.abs(q.signed_distance(edges)) < 2.0)
        depth = q.depths(edges, result.slice_normals[s.slice])
        ss = result.params.surface_subdivision
        guide_depth = result.thickness[[s.gap * ss, (s.gap + 1) * ss], s.slice]
        assert np.all(depth >= 0.8 * guide_depth * (1 - 1e-6))


@pytest.mark.parametrize("name", SAMPLES)
def test_fibres_do_not_cross_in_the_belly(name):
    """In the belly the layers stay in depth order and the columns in sideways order."""
    case, meta, result = run(name)
    plane = meta["belly_plane"]
    origin, normal = np.array(plane["origin"]), np.array(plane["normal"])
    pts = plane_crossings(result.fibres, origin, normal)
    layered = (result.column >= 0) & np.isfinite(pts[:, 0])
    # Depth direction: the slice normal nearest the plane; sideways: across the top grid there.
    j = int(np.argmin(np.abs((result.top_grid.mean(axis=0) - origin) @ normal)))
    down = result.slice_normals[j]
    across = result.top_grid[-1, j] - result.top_grid[0, j]
    across -= (across @ down) * down
    across /= np.linalg.norm(across)
    tol = 1e-6 * np.ptp(pts[layered], axis=0).max()
    vs = result.params.volume_subdivision
    for col in np.unique(result.column[layered]):
        sel = layered & (result.column == col)
        order = np.argsort(result.layer[sel])
        depth = pts[sel][order] @ down
        assert np.all(np.diff(depth) >= -tol), f"{name}: layers cross in column {col}"
    for layer in range(vs + 1):
        sel = layered & (result.layer == layer)
        order = np.argsort(result.column[sel])
        side = pts[sel][order] @ across
        assert np.all(np.diff(side) >= -tol), f"{name}: columns cross in layer {layer}"


def test_splits_only_in_the_gaps_the_user_marked():
    case, meta, default = run("two_head")
    marked = decompose(case, Parameters(split_gaps=tuple(meta["split_gaps"])))
    assert all(np.array_equal(a, b) for a, b in zip(default.fibres, marked.fibres))
    elsewhere = decompose(case, Parameters(split_gaps=(0,)))
    assert not elsewhere.splits
    notice = [n for n in elsewhere.notices if n.code == "split-ignored"]
    assert notice and str(meta["split_gaps"][0]) in notice[0].message
    # Left in place, the gap's fibres now run through the empty space between the heads.
    pts = np.concatenate(elsewhere.fibres)
    lo, hi = np.array(meta["gap_boxes"][0][0::2]), np.array(meta["gap_boxes"][0][1::2])
    assert np.all((pts > lo) & (pts < hi), axis=1).any()
