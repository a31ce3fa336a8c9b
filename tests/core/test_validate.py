"""Case checks: what is rejected, what is repaired, and guide resampling."""

from __future__ import annotations

import numpy as np
import pytest
import pyvista as pv

from musclegui.core.errors import InputError
from musclegui.core.model import Side
from musclegui.core.checks.validate import (check_case, common_guides, face_array, repair_surface, resample_polyline,
                                     surface_edges)

from .conftest import small_case


box_case = small_case


# --------------------------------------------------------------------------- good case

def test_good_case_passes_untouched():
    case = box_case()
    muscle, guides, outline = case.muscle, list(case.guides), case.areas[0].outline
    checked = check_case(case)
    assert checked.notices == [] and checked.case is not case
    got = checked.case
    assert got.muscle is muscle and all(a is b for a, b in zip(got.guides, guides))
    assert got.areas[0].outline is outline


# --------------------------------------------------------------------------- rejected

def test_fewer_than_two_guides():
    case = box_case()
    case.guides = case.guides[:1]
    with pytest.raises(InputError, match="at least 2 guide fibres.*found 1"):
        check_case(case)


def test_guide_with_one_point_names_file_and_guide(tmp_path):
    case = box_case()
    case.guide_paths = [tmp_path / f"f{i}.vtk" for i in range(3)]
    case.guides[1] = np.repeat(case.guides[1][:1], 3, axis=0)  # 3 copies of one point
    with pytest.raises(InputError, match="guide fibre 1 has fewer than 2 distinct points") as err:
        check_case(case)
    assert err.value.guide == 1 and err.value.path == tmp_path / "f1.vtk"


def test_nan_anywhere():
    case = box_case()
    case.guides[2] = case.guides[2].copy()
    case.guides[2][4, 1] = np.nan
    with pytest.raises(InputError, match="guide fibre 2 has 1 point.* NaN") as err:
        check_case(case)
    assert err.value.guide == 2
    case = box_case()
    case.areas[1].outline = case.areas[1].outline.copy()
    case.areas[1].outline[0] = np.inf
    with pytest.raises(InputError, match="outline of END area 0 .* NaN or infinite") as err:
        check_case(case)
    assert err.value.area == 1
    case = box_case()
    case.muscle.points[3] = np.nan
    with pytest.raises(InputError, match="muscle mesh has 1 point"):
        check_case(case)


def test_empty_and_open_muscle(tmp_path):
    case = box_case()
    case.muscle = pv.PolyData()
    with pytest.raises(InputError, match="empty"):
        check_case(case)
    case = box_case()
    case.muscle_path = tmp_path / "m0.vtk"
    keep = np.flatnonzero(~np.isclose(case.muscle.cell_centers().points[:, 0], 40))
    case.muscle = case.muscle.extract_cells(keep).extract_surface(algorithm=None)
    with pytest.raises(InputError, match="not closed: it has 12 open boundary edges") as err:
        check_case(case)
    assert err.value.path == tmp_path / "m0.vtk"


@pytest.mark.parametrize("side", [Side.START, Side.END])
def test_no_area_on_a_side(side, tmp_path):
    case = box_case()
    case.folder = tmp_path
    case.areas = [a for a in case.areas if a.side is not side]
    with pytest.raises(InputError, match=f"no attachment area on the {side.name} side") as err:
        check_case(case)
    assert err.value.path == tmp_path


def test_outline_with_too_few_points():
    case = box_case()
    case.areas[0].outline = case.areas[0].outline[[0, 3, 3, 0]]  # 2 distinct points
    with pytest.raises(InputError, match="2 distinct points; at least 3") as err:
        check_case(case)
    assert err.value.area == 0


def test_outline_without_bone_or_area():
    case = box_case()
    case.areas[1].bone = None
    with pytest.raises(InputError, match="no bone"):
        check_case(case)
    case.areas[1].outline = None
    with pytest.raises(InputError, match="neither an outline nor a cut area"):
        check_case(case)
    # A cut patch alone is enough.
    case.areas[1].area = pv.Plane(center=(40.5, 10, 5), direction=(1, 0, 0)).triangulate()
    assert check_case(case).notices == []


# --------------------------------------------------------------------------- outline on its bone

def test_outline_off_bone_is_rejected(tmp_path):
    case = box_case()
    area = case.areas[0]
    area.outline_path = tmp_path / "ao0.vtk"
    # The outline spans 12 x 6 (diagonal 13.4): the limit is max(2, 1.34) = 2.
    area.outline = area.outline + [2.1, 0, 0]
    with pytest.raises(InputError, match="not on its bone: 12 of 12 points are farther than 2 ") as err:
        check_case(case)
    assert err.value.path == tmp_path / "ao0.vtk" and err.value.area == 0


def test_outline_slightly_off_bone_is_snapped():
    case = box_case()
    area = case.areas[1]
    given = area.outline.copy()
    given[::3, 0] += 1.9  # 4 points 1.9 off the plate x = 40.5, just inside the 2 mm limit
    given[1, 0] -= 0.5
    area.outline = given
    checked = check_case(case)
    notices, snapped = checked.notices, checked.case.areas[1].outline
    assert [n.code for n in notices] == ["outline-snapped"]
    assert "snapped 5 of 12 points" in notices[0].message and notices[0].area == 1
    assert np.allclose(snapped[:, 0], 40.5)  # now exactly on the plate
    assert np.allclose(snapped[:, 1:], given[:, 1:])  # moved straight onto it
    assert area.outline is given and given[0, 0] == pytest.approx(42.4)  # the caller's case is untouched
    assert check_case(checked.case).notices == []  # nothing left to snap


def test_limit_grows_with_a_large_outline():
    case = box_case()
    area = case.areas[0]
    t = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    # A 24 x 24 ring (diagonal 33.9): 10 % is 3.39, so 3 off is snapped, 4 off is not.
    ring = np.column_stack([np.full(16, -0.5), 10 + 12 * np.cos(t), 5 + 12 * np.sin(t)])
    area.outline = ring + [3.0, 0, 0]
    assert [n.code for n in check_case(case).notices] == ["outline-snapped"]
    area.outline = ring + [4.0, 0, 0]
    with pytest.raises(InputError, match="farther than 3.39"):
        check_case(case)


def test_metres():
    case = box_case(scale=1e-3)
    codes = [n.code for n in check_case(case).notices]
    assert codes == ["units-metres"]
    # The 2 mm limit is 0.002 in metres: 1.5 mm off is snapped, 3 mm off is rejected.
    case.areas[0].outline = case.areas[0].outline + [0.0015, 0, 0]
    assert "outline-snapped" in [n.code for n in check_case(case).notices]
    case.areas[0].outline = case.areas[0].outline + [0.003, 0, 0]
    with pytest.raises(InputError, match="not on its bone"):
        check_case(case)


# --------------------------------------------------------------------------- repairs

def test_unmerged_muscle_is_repaired_in_a_copy():
    case = box_case()
    box = case.muscle
    faces = face_array(box)
    soup = pv.PolyData(box.points[faces.ravel()],
                       faces=np.column_stack([np.full(len(faces), 3), np.arange(faces.size).reshape(-1, 3)]).ravel())
    assert surface_edges(face_array(soup))[0] == 3 * len(faces)  # looks open until merged
    case.muscle = soup
    checked = check_case(case)
    assert [n.code for n in checked.notices] == ["surface-merged"]
    repaired = checked.case.muscle
    assert case.muscle is soup and repaired.n_points == box.n_points
    assert surface_edges(face_array(repaired)) == (0, 0)
    again = check_case(checked.case)
    assert again.notices == [] and again.case.muscle is repaired


def test_repair_surface_keeps_largest_shell_by_area():
    # Many tiny triangles must not outvote one big shell.
    big = pv.Cube(x_length=10, y_length=10, z_length=10).triangulate()
    fine = pv.Sphere(radius=0.5, center=(20, 0, 0), theta_resolution=40, phi_resolution=40)
    assert fine.n_cells > big.n_cells
    got, notices = repair_surface(big.merge(fine), "muscle")
    assert got.n_cells == big.n_cells
    assert np.allclose(got.bounds, big.bounds)
    assert f"dropped 1 smaller shell with {fine.n_cells} triangles" in notices[-1].message


def test_repeated_guide_points_are_dropped():
    case = box_case()
    case.guides[0] = np.repeat(case.guides[0], 2, axis=0)
    checked = check_case(case)
    notices = checked.notices
    assert [n.code for n in notices] == ["guide-repeats"] and notices[0].guide == 0
    assert "removed 9 repeated" in notices[0].message
    assert len(checked.case.guides[0]) == 9 and len(case.guides[0]) == 18


# --------------------------------------------------------------------------- common_guides

def test_common_guides_equal_counts_unchanged():
    guides = box_case().guides
    stacked, notices = common_guides(guides)
    assert notices == [] and stacked.shape == (3, 9, 3)
    assert np.array_equal(stacked, np.stack(guides))


def test_common_guides_resamples_by_arc_length():
    t7, t9 = np.linspace(0, 1, 7) ** 2, np.linspace(0, 1, 9)  # uneven and even spacing
    bent = np.column_stack([10 * t7, 5 * np.sin(3 * t7), np.zeros(7)])
    straight = np.column_stack([10 * t9, np.full(9, 8.0), np.zeros(9)])
    stacked, notices = common_guides([bent, straight, straight + [0, 4, 0]])
    assert stacked.shape == (3, 9, 3)
    assert len(notices) == 1 and notices[0].code == "guides-resampled"
    assert "guide 0: 7, guide 1: 9, guide 2: 9" in notices[0].message and "to 9 vertices" in notices[0].message
    got = stacked[0]
    assert np.array_equal(got[[0, -1]], bent[[0, -1]])
    # Each new point lies on the original polyline, at equal arc-length steps along it.
    a, b = bent[:-1], bent[1:]
    s0 = np.concatenate([[0], np.cumsum(np.linalg.norm(b - a, axis=1))])[:-1]
    arc = []
    for p in got:
        u = np.clip(np.einsum("ij,ij->i", p - a, b - a) / np.einsum("ij,ij->i", b - a, b - a), 0, 1)
        gap = np.linalg.norm(a + u[:, None] * (b - a) - p, axis=1)
        k = int(np.argmin(gap))
        assert gap[k] < 1e-9
        arc.append(s0[k] + u[k] * np.linalg.norm(b[k] - a[k]))
    assert np.allclose(np.diff(arc), arc[-1] / 8)


def test_common_guides_minimum_five():
    guides = [np.column_stack([np.arange(3.0), np.full(3, y), np.zeros(3)]) for y in (0, 1)]
    stacked, notices = common_guides(guides)
    assert stacked.shape == (2, 5, 3) and "fewer than 5 vertices" in notices[0].message
    assert np.allclose(stacked[0, :, 0], [0, 0.5, 1, 1.5, 2])


def test_common_guides_rejects_degenerate():
    with pytest.raises(InputError, match="guide fibre 1") as err:
        common_guides([np.eye(3), np.zeros((4, 3))])
    assert err.value.guide == 1


def test_resample_keeps_endpoints():
    line = np.array([[0, 0, 0], [1, 0, 0], [1, 3, 0]], float)
    got = resample_polyline(line, 5)
    assert np.allclose(got, [[0, 0, 0], [1, 0, 0], [1, 1, 0], [1, 2, 0], [1, 3, 0]])


def test_a_remembered_check_still_repairs_a_new_copy():
    """Checks are remembered per mesh and outline content, and a repair reaches every case that needs it."""
    from musclegui.core.cache import EngineCache
    from musclegui.core.checks.validate import check_case

    cache = EngineCache()
    first = small_case()
    first.areas[0].outline = first.areas[0].outline + [0.05, 0.0, 0.0]  # just off the bone: snapped
    original = first.areas[0].outline.copy()
    checked = check_case(first, cache)
    assert any(n.code == "outline-snapped" for n in checked.notices)
    snapped = checked.case.areas[0].outline
    assert not np.allclose(snapped, original) and np.array_equal(first.areas[0].outline, original)

    second = small_case()
    second.muscle = first.muscle       # the same, already checked muscle object
    second.areas[0].bone = first.areas[0].bone
    second.areas[0].outline = original.copy()
    misses = cache.stats()["check"].misses
    again = check_case(second, cache)
    assert cache.stats()["check"].misses == misses  # nothing checked afresh
    assert any(n.code == "outline-snapped" for n in again.notices)
    assert np.allclose(again.case.areas[0].outline, snapped)
    # Editing the outline handed out does not change what the cache hands out next.
    again.case.areas[0].outline[:] = 0.0
    assert np.allclose(check_case(second, cache).case.areas[0].outline, snapped)
    # Checking the repaired case once more changes nothing and reports no repair.
    assert not [n for n in check_case(checked.case, cache).notices if n.code == "outline-snapped"]


def test_triangles_wound_against_their_neighbours_are_turned():
    from musclegui.core.checks.validate import _consistent_winding, check_case, face_array

    case = small_case()
    faces = face_array(case.muscle)
    turned = np.random.default_rng(0).random(len(faces)) < 0.2
    bad = faces.copy()
    bad[turned] = bad[turned][:, ::-1]
    case.muscle = pv.PolyData(np.asarray(case.muscle.points), faces=np.column_stack([np.full(len(bad), 3), bad]).ravel())
    checked = check_case(case)
    assert any(n.code == "surface-winding" and str(int(turned.sum())) in n.message for n in checked.notices)
    assert np.array_equal(face_array(case.muscle), bad)  # the caller's mesh keeps its triangles
    fixed = face_array(checked.case.muscle)
    assert np.array_equal(_consistent_winding(fixed)[0], fixed)  # nothing left to turn
    # Every edge is now run in opposite directions by its two triangles.
    directed = {tuple(e) for f in fixed for e in ((f[0], f[1]), (f[1], f[2]), (f[2], f[0]))}
    assert all((b, a) in directed for a, b in directed)


def test_the_same_unrepaired_muscle_is_repaired_once():
    from musclegui.core.cache import EngineCache
    from musclegui.core.checks.validate import check_case

    case = small_case()
    # Every corner repeated per triangle, as STL exports do.
    tri = np.asarray(case.muscle.points)[np.asarray(case.muscle.faces).reshape(-1, 4)[:, 1:]].reshape(-1, 3)
    soup = pv.PolyData(tri, faces=np.column_stack([np.full(len(tri) // 3, 3), np.arange(len(tri)).reshape(-1, 3)]).ravel())
    first, second = small_case(), small_case()
    first.muscle, second.muscle = soup, soup.copy()  # equal content, different objects
    cache = EngineCache()
    n1 = check_case(first, cache)
    n2 = check_case(second, cache)
    assert cache.stats()["check"].hits >= 1  # the second muscle was not repaired again
    assert first.muscle is soup and n1.case.muscle is not soup
    assert np.array_equal(n1.case.muscle.points, n2.case.muscle.points)
    assert np.array_equal(face_array(n1.case.muscle), face_array(n2.case.muscle))
    assert n1.case.muscle is not n2.case.muscle  # each case gets its own copy to keep
    assert [n.code for n in n1.notices] == [n.code for n in n2.notices]
    assert any(n.code == "surface-merged" for n in n1.notices)
