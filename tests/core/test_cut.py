"""The area cut follows the clicked ring on any bone mesh (issue 7, items 2-3; issue 8, item 4).

Reference areas come from the shapes' own geometry (a polygon's area in its
plane, a cylinder unrolled, a spherical cap), never from the cut.
"""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest
import pyvista as pv

from musclegui.core.method.areas import cut_out_area
from musclegui.core.errors import InputError
from musclegui.core.mesh.rings import first_crossing, surface_tour, untangle_outline, view_coords
from musclegui.samples import hostile_bones

from .conftest import ring
from tests.helpers.geometry import inside_ring


def plate(level=40):
    return pv.Box(bounds=(-50, 50, -50, 50, -10, 0), level=level).triangulate().clean()


def polygon_area(uv: np.ndarray) -> float:
    x, y = uv[:, 0], uv[:, 1]
    return 0.5 * abs(x @ np.roll(y, -1) - y @ np.roll(x, -1))


def winding_inside(points: np.ndarray, ring_uv: np.ndarray) -> np.ndarray:
    """Point-in-polygon by winding number, 2D, vectorised."""
    a = ring_uv[None, :, :] - points[:, None, :]
    b = np.roll(ring_uv, -1, axis=0)[None, :, :] - points[:, None, :]
    ang = np.arctan2(a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0], (a * b).sum(-1))
    return np.abs(ang.sum(axis=1)) > np.pi


def boundary_error(cut, outline_uv, to_uv, probe: float) -> tuple[float, float]:
    """Fractions of probes just inside the ring that miss the patch, and just outside that hit it.

    Probes sit ``probe`` inside and outside every point of the densely
    resampled ring (along its in-plane normal). Both fractions are 0 when the
    patch boundary stays within ``probe`` of the ring everywhere (the
    Hausdorff distance between them is below ``probe``).
    """
    closed = np.vstack([outline_uv, outline_uv[:1]])
    seg = np.diff(closed, axis=0)
    t = np.linspace(0, 1, 20, endpoint=False)
    pts = (closed[:-1, None, :] + t[None, :, None] * seg[:, None, :]).reshape(-1, 2)
    d = np.repeat(seg, len(t), axis=0)
    nrm = np.column_stack([d[:, 1], -d[:, 0]]) / np.linalg.norm(d, axis=1, keepdims=True)
    if winding_inside(pts[:1] + probe * nrm[:1], outline_uv)[0]:
        nrm = -nrm  # make nrm point outwards
    tri = cut.mesh.triangulate()
    faces = tri.faces.reshape(-1, 4)[:, 1:]
    uv = to_uv(np.asarray(tri.points))
    a, b, c = uv[faces[:, 0]], uv[faces[:, 1]], uv[faces[:, 2]]

    def on_patch(p):
        def cross(o, e, q):
            return (e[None, :, 0] - o[None, :, 0]) * (q[:, None, 1] - o[None, :, 1]) - \
                (e[None, :, 1] - o[None, :, 1]) * (q[:, None, 0] - o[None, :, 0])
        s1, s2, s3 = cross(a, b, p), cross(b, c, p), cross(c, a, p)
        eps = 1e-9
        inside = ((s1 >= -eps) & (s2 >= -eps) & (s3 >= -eps)) | ((s1 <= eps) & (s2 <= eps) & (s3 <= eps))
        return inside.any(axis=1)

    miss = ~on_patch(pts - probe * nrm)
    leak = on_patch(pts + probe * nrm)
    return float(miss.mean()), float(leak.mean())


def flat_uv(points):
    return np.asarray(points)[:, :2]


# ----------------------------------------------------------------- area within 3 %

@pytest.mark.parametrize("level", [40, 3, 0], ids=["fine", "coarse", "two-triangle-faces"])
@pytest.mark.parametrize("outline", [ring((5.0, -3.0, 0.0), 15.0, 15.0, 2, count=40),
                                     ring((0.0, 0.0, 0.0), 20.0, 10.0, 2, count=12)], ids=["circle", "ellipse12"])
def test_patch_area_on_a_plate_is_the_polygon_area_whatever_the_mesh(level, outline):
    cut = cut_out_area(plate(level), outline, label="ao0.vtk")
    assert not cut.fallback and not cut.notices
    assert cut.area == pytest.approx(polygon_area(outline[:, :2]), rel=0.03)
    assert np.allclose(np.asarray(cut.mesh.points)[:, 2], 0.0)


def test_boundary_follows_the_ring_independently_of_the_triangle_size():
    # A 12-point ellipse: the edge-path cut put 3 % of START and 10 % of END ends outside it.
    outline = ring((0.0, 0.0, 0.0), 20.0, 10.0, 2, count=12)
    for level in (40, 3, 0):  # 2.4 mm triangles down to two 100 mm triangles on the face
        cut = cut_out_area(plate(level), outline)
        miss, leak = boundary_error(cut, outline[:, :2], flat_uv, probe=0.05)
        assert miss == 0.0 and leak == 0.0, f"level {level}: {miss:.1%} inside probes off the patch, {leak:.1%} outside on it"


def test_boundary_follows_the_ring_on_the_coarse_cad_plate():
    area = hostile_bones.coarse_plate()
    cut = cut_out_area(area.bone, area.outline)
    assert not cut.fallback
    miss, leak = boundary_error(cut, area.outline[:, 1:], lambda p: np.asarray(p)[:, 1:], probe=0.05)
    assert miss == 0.0 and leak == 0.0


def test_patch_area_on_a_sliver_cylinder_is_the_unrolled_ring_area():
    area = hostile_bones.sliver_cylinder()
    bone, outline = area.bone, area.outline
    cut = cut_out_area(bone, outline, label="ab0.vtk")
    assert not cut.fallback, cut.reason
    # Unroll the cylinder (axis along y through x=-R, z=H/2): arc length and height.
    c = np.array([-hostile_bones.CYLINDER_RADIUS, hostile_bones.HEIGHT / 2])

    def unroll(p):
        p = np.asarray(p)
        ang = np.arctan2(p[:, 2] - c[1], p[:, 0] - c[0])
        return np.column_stack([hostile_bones.CYLINDER_RADIUS * ang, p[:, 1]])

    assert cut.area == pytest.approx(polygon_area(unroll(outline)), rel=0.03)
    inside = inside_ring(np.asarray(cut.mesh.cell_centers().points), outline, bone)
    assert inside.all()


def test_sliver_cylinder_with_a_small_ring_inside_one_sliver_still_cuts():
    bone = hostile_bones.sliver_cylinder().bone
    th = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    # 1.5 mm radius on the side facing +x: smaller than one sliver (3.9 mm wide, 64 mm long).
    pts = np.column_stack([np.zeros_like(th), 1.5 * np.cos(th), 10.0 + 1.5 * np.sin(th)])
    _, pts = bone.find_closest_cell(pts, return_closest_point=True)
    cut = cut_out_area(bone, pts)
    assert not cut.fallback
    assert cut.area == pytest.approx(polygon_area(pts[:, 1:]), rel=0.03)


@pytest.mark.parametrize("resolution", [80, 10], ids=["fine", "coarse"])
def test_patch_area_on_a_sphere_cap(resolution):
    radius, polar = 20.0, 0.5
    sphere = pv.Sphere(radius=radius, theta_resolution=resolution, phi_resolution=resolution)
    th = np.linspace(0, 2 * np.pi, 120, endpoint=False)
    ring3 = radius * np.column_stack([np.sin(polar) * np.cos(th), np.sin(polar) * np.sin(th),
                                      np.full_like(th, np.cos(polar))])
    _, on_bone = sphere.find_closest_cell(ring3, return_closest_point=True)
    cut = cut_out_area(sphere, on_bone)
    assert not cut.fallback
    if resolution == 80:
        assert cut.area == pytest.approx(2 * np.pi * radius ** 2 * (1 - np.cos(polar)), rel=0.03)
    # On the faceted sphere: the same surface subdivided (not moved) and the
    # triangles whose centres lie within the cone of the ring, summed.
    fine = sphere.subdivide(4, "linear")
    centres = np.asarray(fine.cell_centers().points)
    cone = np.arccos(np.clip(centres[:, 2] / np.linalg.norm(centres, axis=1), -1, 1)) < polar
    reference = float(fine.compute_cell_sizes(length=False, volume=False)["Area"][cone].sum())
    assert cut.area == pytest.approx(reference, rel=0.03)


# ----------------------------------------------------------------- no fallback for closed rings

@pytest.mark.parametrize("builder", [hostile_bones.sliver_cylinder, hostile_bones.coarse_plate])
def test_closed_ring_on_a_sliver_mesh_never_falls_back(builder):
    area = builder()
    cut = cut_out_area(area.bone, area.outline, label="ao0.vtk")
    assert not cut.fallback and cut.reason is None
    assert not [n for n in cut.notices if n.code == "area-fallback"]


def test_ring_over_a_bone_edge_is_cut_on_both_faces():
    # The ring runs over the plate's x=50 edge: half on the top face, half on the side.
    th = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    u, v = 8 * np.cos(th), 8 * np.sin(th)
    pts = np.column_stack([np.where(v < 0, 50 + v, 50), u, np.where(v < 0, 0, -v)])
    cut = cut_out_area(plate(20), pts)
    assert not cut.fallback
    assert cut.area == pytest.approx(polygon_area(np.column_stack([u, v])), rel=0.03)


def test_ring_a_little_off_the_bone_is_cut_on_the_bone():
    outline = ring((0.0, 0.0, 1.5), 15.0, 15.0, 2, count=32)  # 1.5 mm above the plate
    cut = cut_out_area(plate(20), outline)
    assert not cut.fallback
    assert np.allclose(np.asarray(cut.mesh.points)[:, 2], 0.0)
    assert cut.area == pytest.approx(polygon_area(outline[:, :2]), rel=0.03)


def test_ring_on_a_thin_plate_takes_no_part_of_the_far_face():
    bone = pv.Box(bounds=(-50, 50, -50, 50, -0.4, 0), level=(20, 20, 0)).triangulate().clean()
    outline = ring((0.0, 0.0, 0.0), 15.0, 15.0, 2, count=32)
    cut = cut_out_area(bone, outline)
    assert np.allclose(np.asarray(cut.mesh.points)[:, 2], 0.0)
    assert cut.area == pytest.approx(polygon_area(outline[:, :2]), rel=0.03)


def test_open_outline_still_falls_back_and_says_so():
    th = np.linspace(0, 1.5 * np.pi, 30)
    outline = np.column_stack([15 * np.cos(th), 15 * np.sin(th), np.zeros_like(th)])
    cut = cut_out_area(plate(20), outline, label="bo1.vtk")
    assert cut.fallback and "not closed" in cut.reason and "bo1.vtk" in cut.notices[0].message


def test_the_cut_changes_neither_bone_nor_outline_and_repeats_exactly():
    bone = plate(10)
    outline = ring((0.0, 0.0, 0.0), 20.0, 10.0, 2, count=12)
    pts, faces, ring_copy = bone.points.copy(), bone.faces.copy(), outline.copy()
    first = cut_out_area(bone, outline)
    second = cut_out_area(bone, outline)
    assert np.array_equal(bone.points, pts) and np.array_equal(bone.faces, faces)
    assert np.array_equal(outline, ring_copy)
    assert np.array_equal(first.mesh.points, second.mesh.points)
    assert np.array_equal(first.mesh.faces, second.mesh.faces)


def test_too_few_points_is_an_input_error_naming_the_outline():
    with pytest.raises(InputError) as err:
        cut_out_area(plate(5), np.zeros((2, 3)), label="ao3.vtk")
    assert "ao3.vtk" in str(err.value)


# ----------------------------------------------------------------- holes

def test_hole_inside_the_area_is_filled_with_a_notice():
    area = hostile_bones.holed_bone()
    assert area.bone.n_open_edges > 0
    cut = cut_out_area(area.bone, area.outline, label="ao0.vtk")
    assert not cut.fallback
    filled = [n for n in cut.notices if n.code == "area-hole-filled"]
    assert len(filled) == 1 and "ao0.vtk" in filled[0].message and "hole" in filled[0].message
    # The patch covers the hole: its area is the ring's, not the ring's less the hole.
    assert cut.area == pytest.approx(polygon_area(area.outline[:, 1:]), rel=0.03)


@pytest.mark.parametrize("shift", [0.0, 5.0, 10.0])
def test_hole_the_ring_passes_over_is_filled_and_clipped_to_the_ring(shift):
    # A smaller ring on the holed face, moved so that it runs across the hole (radius 5 mm at
    # y = 0, z = 10): the patch must be the ring's area, neither missing the part of the hole
    # inside the ring (it was 12 % short) nor reaching beyond the ring over the rest (5-16 % over).
    area = hostile_bones.holed_bone()
    centre = area.outline.mean(axis=0)
    outline = np.array([0.0, shift, 10.0]) + 0.35 * (area.outline - centre)
    outline[:, 0] = 0.0
    cut = cut_out_area(area.bone, outline, label="ao0.vtk")
    assert not cut.fallback
    assert [n for n in cut.notices if n.code == "area-hole-filled"]
    assert cut.area == pytest.approx(polygon_area(outline[:, 1:]), rel=0.03)
    # Nothing of the patch lies beyond the ring (its box, with a hair of tolerance).
    pts = np.asarray(cut.mesh.points)
    lo, hi = outline.min(axis=0) - 1e-6, outline.max(axis=0) + 1e-6
    assert np.all((pts >= lo) & (pts <= hi))


def test_hole_outside_the_area_is_left_alone():
    bone = pv.Box(bounds=(-50, 50, -50, 50, -10, 0), level=20).triangulate().clean()
    centres = np.asarray(bone.cell_centers().points)
    hole = (np.linalg.norm(centres[:, :2] - [30.0, 30.0], axis=1) < 5) & (centres[:, 2] > -1e-6)
    bone = bone.extract_cells(np.flatnonzero(~hole)).extract_surface(algorithm=None).triangulate()
    outline = ring((-10.0, -10.0, 0.0), 12.0, 12.0, 2, count=32)
    cut = cut_out_area(bone, outline)
    assert not cut.fallback and not [n for n in cut.notices if n.code == "area-hole-filled"]
    assert cut.area == pytest.approx(polygon_area(outline[:, :2]), rel=0.03)


# ----------------------------------------------------------------- point order

def test_points_out_of_order_are_reordered_with_a_notice():
    area = hostile_bones.coarse_plate()
    order = np.random.default_rng(5).permutation(len(area.outline))
    cut = cut_out_area(area.bone, area.outline[order], label="ao0.vtk")
    notes = [n for n in cut.notices if n.code == "outline-reordered"]
    assert len(notes) == 1 and "ao0.vtk" in notes[0].message and "reordered" in notes[0].message
    assert cut.area == pytest.approx(polygon_area(area.outline[:, 1:]), rel=0.03)


def test_points_in_order_are_left_alone():
    outline = ring((0.0, 0.0, 0.0), 20.0, 10.0, 2, count=30)
    same, notices = untangle_outline(outline, "ao0.vtk")
    assert same is outline and notices == []


def _cyclic_equal(a: np.ndarray, b: np.ndarray) -> bool:
    start = int(np.flatnonzero(b == a[0])[0])
    b = np.roll(b, -start)
    return bool(np.array_equal(a, b) or np.array_equal(a, np.concatenate([b[:1], b[1:][::-1]])))


def test_reordering_follows_the_surface_of_a_strongly_curved_bone():
    # A ring wrapped 275 degrees round a cylinder: seen along any plane its two
    # halves overlap, so sorting by angle in a best-fit plane cannot recover it.
    radius = 10.0
    th = np.linspace(0, 2 * np.pi, 36, endpoint=False)
    ang, z = 2.4 * np.cos(th), 8.0 * np.sin(th)
    outline = np.column_stack([radius * np.cos(ang), radius * np.sin(ang), z])
    uv = view_coords(outline)
    by_angle = np.argsort(np.arctan2(uv[:, 1] - uv[:, 1].mean(), uv[:, 0] - uv[:, 0].mean()))
    assert not _cyclic_equal(np.arange(36), by_angle)  # the old way gets it wrong
    shuffled = np.random.default_rng(1).permutation(36)
    tour = surface_tour(outline[shuffled])
    assert _cyclic_equal(np.arange(36), shuffled[tour])
    # The ring in its own order is not reordered, although its view crosses itself.
    kept, notices = untangle_outline(outline, "ao0.vtk")
    assert kept is outline and notices == []
    cyl = pv.Cylinder(radius=radius, height=40, resolution=120, direction=(0, 0, 1)).triangulate().clean()
    cut = cut_out_area(cyl, outline[shuffled], label="ao0.vtk")
    assert [n.code for n in cut.notices] == ["outline-reordered"] and not cut.fallback
    assert cut.area == pytest.approx(polygon_area(np.column_stack([radius * ang, z])), rel=0.03)


# ----------------------------------------------------------------- dense outlines (issue 8.4)

def _brute_crossings(uv):
    k = len(uv)
    a, b = uv, np.roll(uv, -1, axis=0)
    found = []
    for i in range(k):
        for j in range(i + 2, k):
            if i == 0 and j == k - 1:
                continue

            def o(p, q, r):
                return np.sign((q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0]))
            if o(a[i], b[i], a[j]) * o(a[i], b[i], b[j]) < 0 and o(a[j], b[j], a[i]) * o(a[j], b[j], b[i]) < 0:
                found.append((i, j))
    return found


def test_crossing_check_finds_the_same_first_crossing_as_testing_every_pair():
    rng = np.random.default_rng(0)
    for trial in range(40):
        k = int(rng.integers(4, 60))
        th = np.sort(rng.random(k)) * 2 * np.pi
        uv = np.column_stack([np.cos(th), np.sin(th)]) * (1 + 0.3 * rng.random((k, 1)))
        if trial % 2:
            sw = rng.choice(k, 2, replace=False)
            uv[sw] = uv[sw[::-1]]
        if trial % 5 == 0:
            uv[rng.integers(k)] *= 4.0  # one long spike
        brute = _brute_crossings(uv)
        assert first_crossing(uv) == (brute[0] if brute else None)


def traced_peak(fn):
    """What ``fn()`` returns, and the peak of Python's traced allocations while it ran (bytes)."""
    tracemalloc.start()
    try:
        out = fn()
        return out, tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_dense_outline_of_11200_points_is_cut_in_small_memory():
    th = np.linspace(0, 2 * np.pi, 11200, endpoint=False)
    outline = np.column_stack([20 * np.cos(th) + np.sin(9 * th), 12 * np.sin(th), np.zeros_like(th)])
    cut, peak = traced_peak(lambda: cut_out_area(plate(40), outline, label="ao0.vtk"))
    assert not cut.fallback and not cut.notices
    assert cut.area == pytest.approx(polygon_area(outline[:, :2]), rel=0.03)
    assert peak < 300e6  # testing every pair of edges took 7.2 GB


def test_dense_outline_with_two_points_swapped_is_reordered():
    th = np.linspace(0, 2 * np.pi, 11200, endpoint=False)
    outline = np.column_stack([20 * np.cos(th), 12 * np.sin(th), np.zeros_like(th)])
    swapped = outline.copy()
    swapped[[100, 5000]] = swapped[[5000, 100]]
    assert first_crossing(view_coords(swapped)) is not None
    fixed, notices = untangle_outline(swapped, "ao0.vtk")
    assert [n.code for n in notices] == ["outline-reordered"]
    assert first_crossing(view_coords(fixed)) is None
    assert polygon_area(fixed[:, :2]) == pytest.approx(polygon_area(outline[:, :2]), rel=1e-6)


def test_dense_open_outline_falls_back_thinned_with_a_notice():
    th = np.linspace(0, 1.5 * np.pi, 11200)
    outline = np.column_stack([15 * np.cos(th), 15 * np.sin(th), np.zeros_like(th)])
    cut, peak = traced_peak(lambda: cut_out_area(plate(20), outline, label="bo0.vtk"))
    assert cut.fallback and "not closed" in cut.reason
    assert "thinned from 11200" in cut.notices[0].message and "bo0.vtk" in cut.notices[0].message
    # The three-quarter disc closed by its chord.
    assert cut.area == pytest.approx(polygon_area(outline[:, :2]), rel=0.03)
    assert peak < 500e6


@pytest.mark.parametrize("subdivide", [0, 2], ids=["slivers", "subdivided"])
def test_ring_round_a_bone_end_keeps_the_end(subdivide):
    # A ring round a cylinder 5 mm below its top cap: the inside is the cap and
    # the 5 mm band, which leave the ring's own box (normals cancel round it).
    n, radius = 64, 10.0
    cyl = pv.Cylinder(radius=radius, height=60, resolution=n, direction=(0, 0, 1), capping=True).triangulate().clean()
    if subdivide:
        cyl = cyl.subdivide(subdivide, "linear")
    th = np.linspace(0, 2 * np.pi, 48, endpoint=False)
    _, outline = cyl.find_closest_cell(np.column_stack([radius * np.cos(th), radius * np.sin(th),
                                                        np.full_like(th, 25.0)]), return_closest_point=True)
    cut = cut_out_area(cyl, outline)
    assert not cut.fallback
    cap = 0.5 * n * radius ** 2 * np.sin(2 * np.pi / n)
    band = n * 2 * radius * np.sin(np.pi / n) * 5.0
    assert cut.area == pytest.approx(cap + band, rel=0.03)
    assert np.asarray(cut.mesh.points)[:, 2].min() > 25.0 - 0.05


def test_ring_enclosing_most_of_a_sphere_keeps_the_smaller_side():
    radius, polar = 20.0, 2.0  # the ring lies below the equator
    sphere = pv.Sphere(radius=radius, theta_resolution=60, phi_resolution=60)
    th = np.linspace(0, 2 * np.pi, 120, endpoint=False)
    _, outline = sphere.find_closest_cell(radius * np.column_stack([
        np.sin(polar) * np.cos(th), np.sin(polar) * np.sin(th), np.full_like(th, np.cos(polar))]),
        return_closest_point=True)
    cut = cut_out_area(sphere, outline)
    assert cut.area == pytest.approx(2 * np.pi * radius ** 2 * (1 + np.cos(polar)), rel=0.03)
    assert np.asarray(cut.mesh.points)[:, 2].max() < radius * np.cos(polar) + 0.05


def test_points_clicked_twice_in_a_row_count_once():
    square = np.array([[0, 0, 0], [10, 0, 0], [10, 10, 0], [0, 10, 0.0]])
    cut = cut_out_area(plate(10), np.repeat(square, 3, axis=0), label="ao0.vtk")
    assert not cut.fallback and not cut.notices  # was: "not closed ... inf times its spacing"
    assert cut.area == pytest.approx(100.0, rel=0.03)


@pytest.mark.parametrize("points", [np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0.0]]), np.zeros((5, 3))],
                         ids=["on-a-line", "one-point"])
def test_outline_without_area_is_an_input_error_naming_it(points):
    with pytest.raises(InputError) as err:
        cut_out_area(plate(10), points, label="bo2.vtk")
    assert "bo2.vtk" in str(err.value)
