"""Each stage of the method on hand-made input, checked against known geometry."""

from __future__ import annotations

import numpy as np
import pytest
import pyvista as pv
from scipy.optimize import linear_sum_assignment
from scipy.spatial import cKDTree

from musclegui.core.method.areas import cut_out_area, sample_attachment_points
from musclegui.core.method.attach import arc_lengths, attach, bend_angles, point_at
from musclegui.core.method.matching import cost_matrix
from musclegui.core.errors import InputError
from musclegui.core.mesh.geometry import MeshQuery
from musclegui.core.model import BOTTOM, INNER, LEFT, RIGHT, TOP, Side
from musclegui.core.parameters import Parameters
from musclegui.core.method.smooth import assemble, smooth
from musclegui.core.method.surface import slice_normals, top_grid, vertex_normals
from musclegui.core.method.thickness import direction_test, sample_thickness
from musclegui.core.method.volume import build_volume, fibre_count

from .conftest import box_muscle_case, ring
from tests.helpers.geometry import sharp_case


# ----------------------------------------------------------------- stage 1: areas

def plate(level=40, hole=None):
    bone = pv.Box(bounds=(-50, 50, -50, 50, -10, 0), level=level).triangulate().clean()
    if hole is not None:
        centres = bone.cell_centers().points
        keep = np.linalg.norm(centres[:, :2] - hole[0], axis=1) > hole[1]
        keep |= centres[:, 2] < -1e-6  # only the top face gets the hole
        bone = bone.extract_cells(np.flatnonzero(keep)).extract_surface(algorithm=None).triangulate()
    return bone


def test_cut_out_area_of_a_circle_has_the_circle_area():
    outline = ring((5.0, -3.0, 0.0), 15.0, 15.0, 2, count=40)
    cut = cut_out_area(plate(), outline)
    assert not cut.fallback
    # The patch follows the 40-gon itself, not the mesh's edges (2.4 mm here).
    assert cut.area == pytest.approx(np.pi * 15 ** 2, rel=0.03)
    pts = np.asarray(cut.mesh.points)
    assert np.allclose(pts[:, 2], 0.0)
    assert np.linalg.norm(pts[:, :2] - [5, -3], axis=1).max() < 15 + 0.05


def test_cut_out_takes_the_smaller_part():
    # An outline around most of the top face: the smaller part is still the inside.
    outline = ring((0.0, 0.0, 0.0), 40.0, 40.0, 2, count=48)
    cut = cut_out_area(plate(level=30), outline)
    assert not cut.fallback
    assert cut.area == pytest.approx(np.pi * 40 ** 2, rel=0.03)


def test_cut_out_fills_a_hole_of_the_bone_inside_the_area():
    outline = ring((0.0, 0.0, 0.0), 15.0, 15.0, 2, count=32)
    bone = plate(hole=((0.0, 0.0), 5.0))
    assert bone.n_open_edges > 0
    cut = cut_out_area(bone, outline, label="ao0.vtk")
    assert not cut.fallback  # the edge-path cut fell back here
    assert [n.code for n in cut.notices] == ["area-hole-filled"] and "ao0.vtk" in cut.notices[0].message
    # The patch covers the whole disc, hole included.
    assert cut.area == pytest.approx(np.pi * 15 ** 2, rel=0.03)


def test_cut_out_rejects_too_few_points():
    with pytest.raises(InputError):
        cut_out_area(plate(level=5), np.zeros((2, 3)))


def test_attachment_points_are_spread_evenly():
    cut = cut_out_area(plate(), ring((0.0, 0.0, 0.0), 20.0, 20.0, 2, count=40))
    count = 200
    pts = sample_attachment_points(cut.mesh, count, np.random.default_rng(1))
    assert pts.shape == (count, 3)
    assert np.allclose(pts[:, 2], 0.0)
    nn = cKDTree(pts[:, :2]).query(pts[:, :2], k=2)[0][:, 1]
    # Uniform random points on the same disc, for comparison (averaged over 20 draws).
    rng = np.random.default_rng(1)
    cv_rand, p5_rand = [], []
    for _ in range(20):
        r = 20 * np.sqrt(rng.random(count))
        th = rng.random(count) * 2 * np.pi
        rand = np.column_stack([r * np.cos(th), r * np.sin(th)])
        nn_rand = cKDTree(rand).query(rand, k=2)[0][:, 1]
        cv_rand.append(nn_rand.std() / nn_rand.mean())
        p5_rand.append(np.percentile(nn_rand, 5))
    # Even spreading: a smaller spread of nearest-neighbour distances and far fewer near-clumps.
    assert nn.std() / nn.mean() < 0.8 * np.mean(cv_rand)
    assert np.percentile(nn, 5) > 1.4 * np.mean(p5_rand)
    # Every part of the disc gets its share: quarters hold 25 % +- 5 %.
    quarters = np.bincount((pts[:, 0] > 0) * 2 + (pts[:, 1] > 0), minlength=4) / count
    assert np.all(np.abs(quarters - 0.25) < 0.05)


def test_attachment_points_are_reproducible():
    cut = cut_out_area(plate(level=10), ring((0.0, 0.0, 0.0), 20.0, 20.0, 2))
    a = sample_attachment_points(cut.mesh, 50, np.random.default_rng(7))
    b = sample_attachment_points(cut.mesh, 50, np.random.default_rng(7))
    assert np.array_equal(a, b)


# ----------------------------------------------------------------- geometry

def test_thickness_is_exact_on_a_box_for_points_on_the_surface():
    case = box_muscle_case(level=25)
    q = MeshQuery(case.muscle)
    # Points exactly on the top face, many on mesh vertices and edges.
    xs, ys = np.meshgrid(np.linspace(0, 100, 27)[1:-1], np.linspace(0, 30, 27)[1:-1])
    top = np.column_stack([xs.ravel(), ys.ravel(), np.full(xs.size, 20.0)])
    assert np.allclose(q.depths(top, [0, 0, -1]), 20.0)
    # Slightly above or below the surface still measures the muscle below the point.
    assert np.allclose(q.depths(top + [0, 0, 1e-7], [0, 0, -1]), 20.0)
    assert np.allclose(q.depths(top - [0, 0, 0.5], [0, 0, -1]), 19.5)
    # Outwards there is no muscle.
    assert np.allclose(q.depths(top, [0, 0, 1]), 0.0)


def test_thickness_sums_inside_segments_of_a_non_convex_mesh():
    a = pv.Box(bounds=(0, 10, 0, 10, 0, 10), level=2).triangulate()
    b = pv.Box(bounds=(0, 10, 0, 10, 20, 35), level=2).triangulate()
    two = (a + b).clean()
    q = MeshQuery(two)
    assert q.depths([[5.0, 5.0, 40.0]], [0, 0, -1])[0] == pytest.approx(25.0)
    assert q.depths([[5.0, 5.0, 30.0]], [0, 0, -1])[0] == pytest.approx(20.0)
    assert list(q.contains([[5, 5, 5], [5, 5, 15], [5, 5, 25]])) == [True, False, True]


# ----------------------------------------------------------------- stages 2-3

def guides_array(case):
    return np.stack(case.guides)


def test_top_grid_has_the_thesis_count_and_keeps_the_guides():
    case = box_muscle_case(n_guides=4, vertices=9)
    grid = top_grid(guides_array(case), 5, "catmull-rom")
    assert grid.points.shape == ((4 - 1) * 5 + 1, 9, 3)
    assert np.array_equal(grid.points[grid.guide_column], guides_array(case))
    # On a flat top the new fibres lie on the top face, evenly between the guides.
    assert np.allclose(grid.points[..., 2], 20.0)
    y = grid.points[:, 0, 1]
    assert np.all(np.diff(y) > 0)
    assert np.allclose(np.diff(y), np.diff(y).mean(), rtol=1e-6)


@pytest.mark.parametrize("method", ["catmull-rom", "natural", "parabolic-runout", "cubic-runout", "constrained"])
def test_every_method_builds_a_grid(method):
    grid = top_grid(guides_array(box_muscle_case()), 4, method)
    assert np.isfinite(grid.points).all()
    assert np.allclose(grid.points[..., 2], 20.0)


def test_slice_normals_are_unit_and_flip_when_the_guide_order_is_reversed():
    forward = slice_normals(top_grid(guides_array(box_muscle_case()), 5, "catmull-rom").points)
    backward = slice_normals(top_grid(guides_array(box_muscle_case(reverse=True)), 5, "catmull-rom").points)
    assert np.allclose(np.linalg.norm(forward, axis=1), 1.0)
    assert np.allclose(np.abs(forward[:, 2]), 1.0)
    assert np.allclose(forward, -backward)


def test_direction_test_flips_outward_normals_only():
    for reverse in (False, True):
        case = box_muscle_case(reverse=reverse)
        grid = top_grid(guides_array(case), 5, "catmull-rom")
        normals = slice_normals(grid.points)
        q = MeshQuery(case.muscle)
        test = direction_test(q, grid.points, normals, Parameters(), np.random.default_rng(0), 1.0)
        final = -normals if test.flip else normals
        assert np.allclose(final, [0, 0, -1])  # into the box, whichever way the guides were ordered


def test_vertex_normals_of_a_curved_grid_point_to_the_centre():
    # A cylinder patch: grid vertex normals must be radial.
    th = np.linspace(0.3, 1.2, 7)
    x = np.linspace(0, 50, 9)
    pts = np.stack([np.column_stack([x, 10 * np.cos(t) * np.ones_like(x), 10 * np.sin(t) * np.ones_like(x)]) for t in th])
    n = vertex_normals(pts)
    radial = pts.copy()
    radial[..., 0] = 0
    radial /= np.linalg.norm(radial, axis=-1, keepdims=True)
    cos = np.abs((n * radial).sum(-1))
    assert cos.min() > 0.99


# ----------------------------------------------------------------- stage 5

def test_volume_layers_count_order_and_offsets():
    case = box_muscle_case()
    grid = top_grid(guides_array(case), 5, "catmull-rom")
    normals = np.tile([0.0, 0.0, -1.0], (grid.points.shape[1], 1))
    thick = np.full(grid.points.shape[:2], 20.0)
    vs = 5
    vol = build_volume(grid.points, normals, thick, vs, "catmull-rom", True, np.random.default_rng(3))
    n = grid.points.shape[0]
    assert len(vol.fibres) == fibre_count(5, 5, vs) == 134
    assert np.count_nonzero(vol.group == TOP) == n and np.count_nonzero(vol.group == BOTTOM) == n
    assert np.count_nonzero(vol.group == LEFT) == vs - 1 == np.count_nonzero(vol.group == RIGHT)
    assert np.count_nonzero(vol.group == INNER) == (vs - 1) * n
    z = vol.fibres[..., 2]
    layer_fibres = vol.group <= BOTTOM
    # Top and bottom layers are not offset; inner ones stay within half a step of their layer.
    assert np.allclose(z[vol.group == TOP], 20.0) and np.allclose(z[vol.group == BOTTOM], 0.0)
    expected = 20.0 * (1 - vol.layer / vs)
    dev = np.abs(z[layer_fibres] - expected[layer_fibres][:, None])
    assert dev.max() <= 0.5 * 20.0 / vs + 1e-9
    assert np.allclose(vol.depth[layer_fibres], 1 - z[layer_fibres, 0] / 20.0)
    # Each fibre is shifted as a whole: no waviness added along it.
    assert np.allclose(z[layer_fibres].std(axis=1), 0.0, atol=1e-9)
    # Horizontal offsets keep every fibre between its own column and the next one.
    y = vol.fibres[:, 0, 1]
    top_y = grid.points[:, 0, 1]
    inner = vol.group == INNER
    col = vol.column[inner]
    nxt = np.minimum(col + 1, n - 1)
    assert np.all(y[inner] >= top_y[col] - 1e-9) and np.all(y[inner] <= top_y[nxt] + 1e-9)
    # Side fibres bulge outwards of the outermost columns.
    assert np.all(vol.fibres[vol.group == LEFT][..., 1] < top_y[0])
    assert np.all(vol.fibres[vol.group == RIGHT][..., 1] > top_y[-1])


def test_volume_without_offsets_is_the_regular_grid():
    grid = top_grid(guides_array(box_muscle_case()), 3, "catmull-rom")
    normals = np.tile([0.0, 0.0, -1.0], (grid.points.shape[1], 1))
    vol = build_volume(grid.points, normals, np.full(grid.points.shape[:2], 20.0), 4, "catmull-rom", False,
                       np.random.default_rng(0))
    layers = vol.fibres[vol.group <= BOTTOM]
    assert np.allclose(layers[..., 2], (20.0 * (1 - vol.layer[vol.group <= BOTTOM] / 4))[:, None])


# ----------------------------------------------------------------- stage 6

def test_cost_matrix_is_distance_times_angle():
    p1 = np.array([[10.0, 0, 0]])
    p2 = np.array([[9.0, 0, 0]])
    pts = np.array([[12.0, 0, 0], [10.0, 3, 0], [10.0, 0, -4]])
    c = cost_matrix(p1, p2, pts)
    assert np.allclose(c, [[0.0, 3 * np.pi / 2, 4 * np.pi / 2]])
    assert np.allclose(bend_angles(p1.repeat(3, 0), p2.repeat(3, 0), pts), [0, np.pi / 2, np.pi / 2])


def test_matching_is_optimal_on_small_problems():
    rng = np.random.default_rng(5)
    fib = np.cumsum(rng.normal(size=(6, 4, 3)), axis=1)
    pts = rng.normal(size=(9, 3)) * 3
    from musclegui.core.method.attach import match
    lengths = arc_lengths(fib)
    p1, p2, _ = point_at(fib, lengths, lengths[:, -1], True)
    res = match(p1, p2, pts, np.zeros(9, dtype=int))
    cost = cost_matrix(p1, p2, pts)
    # Brute force over all injective assignments is too many; compare with LSA on the transposed problem.
    r, c = linear_sum_assignment(cost.T)
    assert res.cost == pytest.approx(cost.T[r, c].sum())
    assert len(set(res.point)) == 6


def test_point_at_interpolates_on_the_last_segment():
    fib = np.array([[[0.0, 0, 0], [1, 0, 0], [2, 0, 0], [4, 0, 0]]])
    L = arc_lengths(fib)
    p1, p2, i = point_at(fib, L, np.array([3.0]), True)
    assert np.allclose(p1, [[3, 0, 0]]) and np.allclose(p2, [[2, 0, 0]])
    p1, p2, i = point_at(fib, L, np.array([0.5]), False)
    assert np.allclose(p1, [[0.5, 0, 0]]) and np.allclose(p2, [[1, 0, 0]])


def test_bend_check_shortens_deep_fibres_until_bends_are_allowed():
    fib, depth, start, end_pts = sharp_case()
    sides = {Side.START: (start, np.zeros(5, dtype=int)), Side.END: (end_pts, np.ones(5, dtype=int))}
    threshold = np.radians(80)
    res = attach(fib, depth, sides, threshold, 0.1, 10)
    assert res.rounds >= 1
    length = res.window[:, 1] - res.window[:, 0]
    # Length after r rounds is the original times (1 - 0.1 l)^r: top fibres keep theirs.
    assert length[0] == pytest.approx(100.0)
    assert np.allclose(length, 100.0 * (1 - 0.1 * depth) ** res.rounds)
    assert np.all(np.diff(length) < 0)
    # The top fibre cannot be shortened, so it is reported; the others are fixed or reported too.
    assert res.exceeds_end[0]
    assert res.notices and res.notices[0].code == "bend-exceeds" and 0 in res.notices[0].fibres
    assert np.all(res.end.angle[~res.exceeds_end] <= threshold)


def test_shortening_fixes_a_case_that_depth_shortening_can_fix():
    fib, depth, start, _ = sharp_case()
    # END points below the ends, a little behind the deep ones: shortening the deep fibres helps.
    end_pts = np.column_stack([103 - 30 * depth, np.zeros(5), -20 * depth - 1.0])
    sides = {Side.START: (start, np.zeros(5, dtype=int)), Side.END: (end_pts, np.ones(5, dtype=int))}
    res = attach(fib, depth, sides, np.radians(80), 0.1, 10)
    assert res.rounds >= 1
    assert not res.exceeds_end.any() and not res.exceeds_start.any()
    assert not res.notices


# ----------------------------------------------------------------- stage 7

def test_assemble_and_smooth():
    fib, depth, start, end_pts = sharp_case()
    window = np.column_stack([np.zeros(5), np.full(5, 75.0)])
    polys = assemble(fib, window, start, end_pts)
    assert all(np.allclose(p[0], s) and np.allclose(p[-1], e) for p, s, e in zip(polys, start, end_pts))
    assert all(np.allclose(p[-2], [75.0, 0, f[0, 2]]) for p, f in zip(polys, fib))
    dense = smooth(polys, 10, "catmull-rom")
    for p, d in zip(polys, dense):
        assert len(d) == (len(p) - 1) * 10 + 1
        assert np.allclose(d[::10], p)  # the spline passes through every vertex


def test_interpolated_top_vertices_are_laid_onto_a_curved_surface():
    from musclegui.core.method.thickness import lay_on_surface
    # A half-cylinder muscle (axis along x, radius 15): guides on its curved top.
    cyl = pv.Cylinder(center=(50, 0, 0), direction=(1, 0, 0), radius=15, height=100, resolution=120,
                      capping=True).triangulate().subdivide(2).clean()
    th = np.radians([60, 75, 90, 105, 120])
    x = np.linspace(5, 95, 11)
    guides = np.stack([np.column_stack([x, 15 * np.cos(t) * np.ones_like(x), 15 * np.sin(t) * np.ones_like(x)])
                       for t in th])
    q = MeshQuery(cyl)
    guides = guides + 0.0
    grid = top_grid(guides, 5, "catmull-rom")
    normals = -slice_normals(grid.points) if slice_normals(grid.points)[0, 2] > 0 else slice_normals(grid.points)
    thick = sample_thickness(q, grid.points, normals)
    before = np.abs(q.signed_distance(grid.points.reshape(-1, 3)))
    moved = lay_on_surface(q, grid, normals, thick, 1.0)
    after = np.abs(q.signed_distance(grid.points.reshape(-1, 3)))
    assert moved > 0
    assert after.max() < 1e-6 < before.max()
    assert np.array_equal(grid.points[grid.guide_column], guides)  # guides untouched
    assert np.allclose(thick, sample_thickness(q, grid.points, normals))


def test_an_open_outline_falls_back_with_a_reason():
    th = np.linspace(0, 1.5 * np.pi, 30)  # three quarters of a circle: not closed
    outline = np.column_stack([15 * np.cos(th), 15 * np.sin(th), np.zeros_like(th)])
    cut = cut_out_area(plate(level=20), outline, label="bo1.vtk")
    assert cut.fallback and "not closed" in cut.reason
    assert "bo1.vtk" in cut.notices[0].message
    pts = np.asarray(cut.mesh.points)
    assert np.allclose(pts[:, 2], 0.0, atol=1e-9)  # laid onto the bone's top face
    assert cut.area > 0.5 * np.pi * 15 ** 2


def test_an_outline_clicked_out_of_order_is_untangled():
    outline = ring((0.0, 0.0, 0.0), 15.0, 15.0, 2, count=24)
    shuffled = outline[np.random.default_rng(3).permutation(24)]
    for bone in (plate(level=20), None):
        cut = cut_out_area(bone, shuffled, label="ao0.vtk")  # used to abort the process in VTK's Delaunay
        assert any(n.code == "outline-reordered" and "ao0.vtk" in n.message for n in cut.notices)
        assert cut.area == pytest.approx(np.pi * 15 ** 2, rel=0.15)


class _ProfileQuery:
    """A stand-in ray caster whose depth depends only on y: crest, low head, gap, other head."""

    @staticmethod
    def depths(points, normals):
        y = np.asarray(points).reshape(-1, 3)[:, 1]
        return np.where(y <= 0.01, 10.0, np.where(y < 4, 7.0, np.where(y < 6, 0.0, 10.0)))

    def depths_and_entries(self, points, normals):
        d = self.depths(points, normals)
        return d, np.zeros_like(d)


def test_splits_are_found_by_bisection_and_a_squeezed_head_is_reported():
    from musclegui.core.method.thickness import resolve_splits

    x = np.linspace(0, 40, 5)
    guides = np.stack([np.column_stack([x, np.full(5, y), np.zeros(5)]) for y in (0.0, 10.0)])
    grid = top_grid(guides, 5, "catmull-rom")
    q = _ProfileQuery()
    th = q.depths(grid.points.reshape(-1, 3), None).reshape(grid.points.shape[:2])
    res = resolve_splits(q, grid, np.tile([0, 0, -1.0], (5, 1)), th, 5, Parameters(), 1.0)
    assert len(res.splits) == 5 and {s.gap for s in res.splits} == {0}
    s = res.splits[0]
    # t_b is where the far head reaches 80 % of guide 1's depth (y = 6), to bisection precision.
    assert s.edge_b[1] == pytest.approx(6.0, abs=1e-4)
    # The near side never reaches 80 % of the crest's depth: its fibres end up on the guide, and we say so.
    assert s.edge_a[1] < 0.02
    assert any(n.code == "split-at-guide" for n in res.notices)
    assert np.all(th[1:5] >= 7.0)  # no fibre left over the gap
