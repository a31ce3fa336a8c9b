"""The shared mesh, polyline and plane helpers (core.meshdata, core.polyline, core.planefit)."""

import numpy as np
import pyvista as pv
import pytest

from musclegui.core.mesh.meshdata import (edge_keys, face_normals, faces_of, group_keys, surface_arrays, surface_edges,
                                     triangle_areas)
from musclegui.core.mesh.planefit import principal_axes
from musclegui.core.mesh.polyline import arc_length, point_at, resample


def test_faces_of_ignores_lines_and_vertices_and_splits_quads_and_strips():
    quad = pv.Plane(i_resolution=2, j_resolution=1)  # two quads
    mixed = quad.copy()
    mixed.lines = np.array([2, 0, 5])
    mixed.verts = np.array([1, 3])
    got = faces_of(mixed)
    assert got.shape == (4, 3) and got.dtype == np.int64
    assert np.isclose(triangle_areas(*surface_arrays(mixed)).sum(), quad.area)
    corners = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [0, 2, 0]], float)
    strip = pv.PolyData(corners, strips=[5, 0, 1, 2, 3, 4])
    assert faces_of(strip).shape == (3, 3)
    assert faces_of(pv.PolyData(np.zeros((2, 3)), lines=[2, 0, 1])).shape == (0, 3)
    assert mixed.n_lines == 1 and mixed.n_verts == 1  # the caller's mesh is untouched


def test_surface_edges_counts_holes_and_fins():
    box = pv.Cube().triangulate()
    faces = faces_of(box)
    assert surface_edges(faces) == (0, 0)
    assert surface_edges(faces[1:]) == (3, 0)  # one triangle out: its three edges are open
    fin = np.vstack([faces, faces[:1, ::-1]])
    assert surface_edges(fin) == (0, 3)


def test_group_keys_is_unique_with_inverse_and_counts():
    keys = np.random.default_rng(1).integers(0, 50, 400).astype(np.int64)
    want = np.unique(keys, return_inverse=True, return_counts=True)
    for got, expected in zip(group_keys(keys), want):
        assert np.array_equal(got, expected.ravel())


def test_edge_keys_match_for_both_sides_of_an_edge():
    edges, keys = edge_keys(np.array([[0, 1, 2], [2, 1, 3]]), 4)
    assert edges[:, 0].tolist() == [0, 2, 1, 1, 2, 3]
    assert keys[1] == keys[2] and len(np.unique(keys)) == 5  # 1-2 is shared


def test_face_normals_are_unit_and_zero_for_a_degenerate_triangle():
    pts = np.array([[0, 0, 0], [2, 0, 0], [0, 3, 0], [4, 0, 0]], float)
    n = face_normals(pts, np.array([[0, 1, 2], [0, 1, 3]]))
    assert np.allclose(n, [[0, 0, 1], [0, 0, 0]])
    assert np.allclose(triangle_areas(pts, np.array([[0, 1, 2]])), 3.0)


def test_resample_open_keeps_ends_and_spaces_evenly():
    line = np.array([[0, 0, 0], [1, 0, 0], [1, 3, 0]], float)
    got = resample(line, 9)
    assert np.array_equal(got[[0, -1]], line[[0, -1]])
    assert np.allclose(np.linalg.norm(np.diff(got, axis=0), axis=1), 0.5)
    assert np.array_equal(line, [[0, 0, 0], [1, 0, 0], [1, 3, 0]])  # not changed


def test_resample_closed_goes_round_the_ring_without_repeating_its_start():
    square = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    got = resample(square, 8, closed=True)
    assert len(got) == 8 and np.array_equal(got[0], square[0])
    steps = np.linalg.norm(np.diff(np.vstack([got, got[:1]]), axis=0), axis=1)
    assert np.allclose(steps, 0.5)


def test_resample_of_a_zero_length_polyline_repeats_its_point():
    assert np.array_equal(resample(np.ones((3, 3)), 4), np.ones((4, 3)))


def test_arc_length_of_a_stack_matches_each_fibre_and_extra_columns_ride_along():
    rng = np.random.default_rng(2)
    fibres = rng.normal(size=(4, 6, 3))
    stacked = arc_length(fibres)
    assert stacked.shape == (4, 6)
    for f, s in zip(fibres, stacked):
        assert np.allclose(s, arc_length(f))
    with_t = np.column_stack([[[0, 0, 0], [3, 4, 0]], [0.0, 10.0]])
    assert arc_length(with_t).tolist() == [0.0, 5.0]
    assert np.allclose(point_at(with_t, [2.5, 99.0]), [[1.5, 2.0, 0.0, 5.0], [3.0, 4.0, 0.0, 10.0]])


def test_principal_axes_find_the_plane_of_a_tilted_disc():
    rng = np.random.default_rng(3)
    uv = rng.normal(size=(200, 2)) * [5.0, 2.0]
    normal = np.array([1.0, 2.0, 2.0]) / 3.0
    u = np.cross(normal, [0, 0, 1.0])
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    pts = 7.0 + uv[:, :1] * u + uv[:, 1:] * v
    centre, axes = principal_axes(pts)
    assert np.allclose(centre, pts.mean(axis=0))
    assert abs(axes[2] @ normal) == pytest.approx(1.0)
    assert abs(axes[0] @ u) > 0.99  # the long direction first
