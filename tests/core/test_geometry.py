"""The muscle's ray casts and inside test (musclegui.core.mesh.geometry) on their own."""

from __future__ import annotations

import numpy as np
import pyvista as pv

from musclegui.core.mesh.geometry import INSIDE_DIRECTION, PARALLEL_BUILD_MIN, MeshQuery


def test_inside_test_is_right_for_lines_through_edges_and_corners():
    # A line through an edge that two triangles share meets both, and one through a corner meets
    # every triangle there; how many count, entering or leaving, is a matter of rounding, and where
    # the surface turns (a box's corner) even merging the repeats gave wrong answers, on the locator
    # path too. Such points are asked again along another direction: lines through every edge
    # midpoint and every corner of a triangulated box, from points in front of and behind them.
    box = pv.Box(bounds=(0, 30, 0, 20, 0, 10), level=3).triangulate().clean()
    query = MeshQuery(box)
    edges = box.extract_all_edges()
    lines = edges.lines.reshape(-1, 3)[:, 1:]
    through = np.tile(np.concatenate([edges.points[lines].mean(axis=1), box.points]), (4, 1))
    rng = np.random.default_rng(3)
    along = rng.uniform(-12.0, 12.0, len(through))
    origins = through - np.outer(along, INSIDE_DIRECTION)
    lo, hi = np.asarray(box.bounds).reshape(3, 2).T
    clear = 1e-3
    truth = np.all((origins > lo + clear) & (origins < hi - clear), axis=1)
    off_surface = np.all((origins > lo + clear) & (origins < hi - clear), axis=1) | np.any(
        (origins < lo - clear) | (origins > hi + clear), axis=1)
    assert len(origins) >= PARALLEL_BUILD_MIN and off_surface.sum() > 1000
    inside = query.contains(origins)
    assert tuple(np.round(INSIDE_DIRECTION, 12)) in query._bins   # the binned path answered
    assert truth[off_surface].any() and (~truth[off_surface]).any()
    assert np.array_equal(inside[off_surface], truth[off_surface])


def test_the_fine_cell_locator_finds_every_crossing_and_distance_the_default_one_does(monkeypatch):
    # The query's locator has one cell per bucket instead of VTK's ten, for quicker line queries.
    # Its buckets must still hold every triangle a line meets: casts along many directions through
    # the muscle's vertices and edge midpoints (where a line meets several triangles at once) and
    # through random points find the same crossings, and distances are the same.
    from musclegui.core import load_case
    from musclegui.core.mesh import geometry

    muscle = load_case("resources/samples/two_head").muscle
    fine = MeshQuery(muscle)
    monkeypatch.setattr(geometry, "LOCATOR_CELLS_PER_BUCKET", None)
    default = MeshQuery(muscle)
    assert fine._locator.GetNumberOfCellsPerNode() == 1 and default._locator.GetNumberOfCellsPerNode() == 10
    assert np.prod(fine._locator.GetDivisions()) > 5 * np.prod(default._locator.GetDivisions())
    rng = np.random.default_rng(7)
    edges = muscle.extract_all_edges()
    ends = edges.lines.reshape(-1, 3)[:, 1:]
    through = np.concatenate([muscle.points[rng.choice(muscle.n_points, 300, replace=False)],
                              edges.points[ends[rng.choice(len(ends), 300, replace=False)]].mean(axis=1),
                              rng.uniform(*np.asarray(muscle.bounds).reshape(3, 2).T, size=(300, 3))])
    directions = rng.normal(size=through.shape)
    directions /= np.linalg.norm(directions, axis=1)[:, None]
    assert len(through) < PARALLEL_BUILD_MIN   # the locator answers, not the triangle bins
    got, want = fine.cast(through, directions), default.cast(through, directions)
    assert len(want[0]) > len(through)         # most lines cross the muscle, some several times
    for a, b in zip(got, want):
        assert np.array_equal(a, b)
    assert np.array_equal(fine.depths(through, directions), default.depths(through, directions))
    assert np.array_equal(fine.distance(through), default.distance(through))
