"""Repair on load (issue 7.1) and two equal shells (issue 8.11).

First each repair of :func:`musclegui.core.mesh.repair.repair_mesh` on hand-made
geometry (counts in the notices; the result closed, manifold and wound
outward; a filled hole's area), then the whole run on every hostile muscle of
:mod:`musclegui.samples.hostile_muscles`, read from a case folder and built
in memory, checked geometrically as the bundled samples are.
"""

from __future__ import annotations

import re
from functools import lru_cache

import numpy as np
import pytest
import pyvista as pv

from musclegui.core import Parameters, decompose, load_case
from musclegui.core.errors import InputError
from musclegui.core.mesh.geometry import MeshQuery
from musclegui.core.mesh.meshprep import clean_mesh
from musclegui.core.model import AttachmentArea, MuscleCase, Side
from musclegui.core.mesh.repair import face_array, repair_mesh, surface_edges, triangle_areas
from musclegui.samples import hostile_muscles as hostile
from musclegui.samples.box import make_box_case
from musclegui.samples.case import expected_fibres, write_case
from musclegui.samples.geometry import edge_report, make_polydata
from tests.helpers.samples import assert_ends_on_own_areas, assert_inside

# --------------------------------------------------------------------------- hand-made geometry


def box(level: int = 4, bounds=(0, 40, 0, 20, 0, 10)) -> pv.PolyData:
    return pv.Box(bounds=bounds, level=level).triangulate().clean()


def arrays(mesh):
    return np.array(mesh.points, dtype=float), face_array(mesh).copy()


def assert_closed_outward(mesh):
    rep = edge_report(mesh)
    assert rep["boundary_edges"] == 0 and rep["nonmanifold_edges"] == 0, rep
    assert rep["misoriented_edges"] == 0, rep  # every edge run once each way
    assert rep["volume"] > 0, rep
    return rep


def codes(notices):
    return {n.code: n.message for n in notices}


def test_clean_mesh_is_handed_back_untouched_and_cheap():
    mesh = box()
    got, notices = repair_mesh(mesh)
    assert got is mesh and notices == []
    got, notices = repair_mesh(mesh, kind="bone")
    assert got is mesh and notices == []


def test_the_input_is_never_modified():
    points, faces = arrays(box())
    damaged = make_polydata(points, np.concatenate([faces[5:], faces[:3], faces[:2, ::-1]])[:, ::-1])
    before_points, before_faces = np.array(damaged.points), np.array(damaged.faces)
    got, notices = repair_mesh(damaged)
    assert notices and got is not damaged
    assert np.array_equal(damaged.points, before_points) and np.array_equal(damaged.faces, before_faces)


def test_coincident_points_are_merged():
    mesh = box()
    points, faces = arrays(mesh)
    soup = make_polydata(points[faces.ravel()], np.arange(faces.size).reshape(-1, 3))
    assert surface_edges(face_array(soup))[0] == faces.size  # looks open until merged
    got, notices = repair_mesh(soup)
    assert [n.code for n in notices] == ["surface-merged"]
    assert f"merged {faces.size - mesh.n_points} duplicate points" in notices[0].message
    assert got.n_points == mesh.n_points and got.n_cells == mesh.n_cells
    assert_closed_outward(got)


def test_degenerate_triangles_are_dropped():
    points, faces = arrays(box())
    bad = np.array([[0, 0, 1], [2, 3, 3]])
    got, notices = repair_mesh(make_polydata(points, np.concatenate([faces, bad])))
    assert "removed 2 triangles that collapsed" in codes(notices)["surface-degenerate"]
    assert got.n_cells == len(faces)
    assert_closed_outward(got)


def test_repeated_triangles_are_dropped_whatever_their_first_vertex():
    points, faces = arrays(box())
    copies = np.concatenate([faces[:3], np.roll(faces[10:12], 1, axis=1), faces[:1]])
    got, notices = repair_mesh(make_polydata(points, np.concatenate([faces, copies])))
    assert [n.code for n in notices] == ["surface-repeated"]
    assert "removed 6 repeated triangles" in notices[0].message
    assert np.array_equal(face_array(got), faces)  # the originals, in their order


def test_a_fin_is_removed_and_the_surface_is_the_original():
    mesh = box()
    points, faces = arrays(mesh)
    a, b = faces[0, 0], faces[0, 1]
    up = np.array([0.0, 0.0, -3.0])
    d, e = len(points), len(points) + 1
    flap = np.array([[a, b, e], [a, e, d]])
    finned = make_polydata(np.concatenate([points, [points[a] + up, points[b] + up]]),
                           np.concatenate([faces, flap, flap[:, ::-1]]))
    # No open edge at all (the old message spoke of holes); the edge it stands on and its diagonal
    # are each shared by four triangles.
    assert surface_edges(face_array(finned)) == (0, 2)
    got, notices = repair_mesh(finned)
    assert [n.code for n in notices] == ["surface-fins"]
    assert "removed 2 pairs of coincident triangles wound opposite ways (4 triangles" in notices[0].message
    assert np.array_equal(np.asarray(got.points), points) and np.array_equal(face_array(got), faces)


def test_a_triangle_doubled_by_a_reversed_copy_keeps_one_copy_wound_as_its_neighbours():
    points, faces = arrays(box())
    for extra in (faces[7:8, ::-1], np.concatenate([faces[7:8, ::-1], faces[7:8, ::-1], faces[7:8]])):
        got, notices = repair_mesh(make_polydata(points, np.concatenate([faces, extra])))
        found = codes(notices)
        assert f"removed {len(extra)} cop" in found["surface-doubled"] and "of 1 triangle" in found["surface-doubled"]
        assert "surface-fins" not in found and "surface-holes" not in found
        assert got.n_cells == len(faces)
        assert_closed_outward(got)


def _fan_of(points, faces, valence=6):
    """A vertex with ``valence`` triangles around it, all in one plane, and those triangles."""
    counts = np.bincount(faces.ravel(), minlength=len(points))
    n = np.cross(points[faces[:, 1]] - points[faces[:, 0]], points[faces[:, 2]] - points[faces[:, 0]])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    for v in np.flatnonzero(counts == valence):
        fan = np.flatnonzero(np.any(faces == v, axis=1))
        if np.all(n[fan] @ n[fan[0]] > 1 - 1e-9):
            return v, fan
    raise AssertionError("no flat fan")


def test_small_holes_are_filled_with_their_area():
    mesh = box(level=6)
    points, faces = arrays(mesh)
    v, fan = _fan_of(points, faces)
    lone = int(np.argmax(np.linalg.norm(points[faces].mean(axis=1) - points[v], axis=1)))
    removed = np.concatenate([fan, [lone]])
    keep = np.setdiff1d(np.arange(len(faces)), removed)
    holed = make_polydata(points, faces[keep])
    assert surface_edges(face_array(holed))[0] == len(fan) + 3
    got, notices = repair_mesh(holed)
    message = codes(notices)["surface-holes"]
    assert f"filled 2 holes ({len(fan)}, 3 edges" in message
    area = triangle_areas(points, faces[removed]).sum()
    assert f"{area:.3g} mm² in all" in message
    # The box's faces are flat: the fill covers exactly what was cut out, and the volume is whole again.
    assert np.isclose(got.area, mesh.area) and np.isclose(got.volume, mesh.volume)
    assert got.n_cells == len(faces)  # a 6-edge fan and a single triangle
    assert_closed_outward(got)


def test_a_hole_with_too_many_edges_or_too_much_area_is_refused_in_one_line(tmp_path):
    mesh = box(level=6)
    points, faces = arrays(mesh)
    centres = points[faces].mean(axis=1)
    # The whole top face (z = 10) goes: far more than 1 % of the surface.
    top = np.isclose(centres[:, 2], 10)
    holed = make_polydata(points, faces[~top])
    rim = surface_edges(face_array(holed))[0]
    with pytest.raises(InputError) as err:
        repair_mesh(holed, path=tmp_path / "m0.vtk")
    text = str(err.value)
    assert "\n" not in text and text.startswith(f"{tmp_path / 'm0.vtk'}: the muscle is not closed")
    assert f"a hole of {rim} edges around (20, 10, 10) mm" in text
    # Lenient: handed back open, with the same line as a notice.
    got, notices = repair_mesh(holed, strict=False)
    assert surface_edges(face_array(got))[0] == rim
    assert "a hole of" in codes(notices)["muscle-open"]


def test_holes_in_a_surface_with_turned_triangles_are_filled_the_right_way():
    # The winding pass reorders the sides of the triangles it turns; the hole rims must follow.
    mesh = box(level=6)
    points, faces = arrays(mesh)
    rng = np.random.default_rng(5)
    gone = rng.choice(len(faces), 12, replace=False)
    kept = np.delete(faces, gone, axis=0)
    turned = rng.random(len(kept)) < 0.1
    kept[turned] = kept[turned][:, ::-1]
    got, notices = repair_mesh(make_polydata(points, kept))
    found = codes(notices)
    assert "surface-winding" in found and "surface-holes" in found
    assert_closed_outward(got)
    assert np.isclose(got.volume, mesh.volume) and np.isclose(got.area, mesh.area)


def test_negative_zero_is_merged_with_zero():
    mesh = box()
    points, faces = arrays(mesh)
    soup_points = points[faces.ravel()]
    soup_points[::2] = np.where(soup_points[::2] == 0, -0.0, soup_points[::2])  # equal as numbers, not as bits
    assert np.signbit(soup_points[soup_points == 0]).any()
    got, _ = repair_mesh(make_polydata(soup_points, np.arange(faces.size).reshape(-1, 3)))
    assert got.n_points == mesh.n_points
    assert_closed_outward(got)


def test_the_edge_limit_and_the_area_limit_both_count():
    mesh = pv.Sphere(radius=10, theta_resolution=64, phi_resolution=32)
    points, faces = arrays(mesh)
    # Triangles with one corner at the north pole: a small hole of 64 edges (well below 1 % of the area).
    pole = int(np.argmax(points[:, 2]))
    cap = np.any(faces == pole, axis=1)
    holed = make_polydata(points, faces[~cap])
    assert 100 * triangle_areas(points, faces[cap]).sum() / mesh.area < 1
    with pytest.raises(InputError, match="a hole of 64 edges"):
        repair_mesh(holed)
    got, notices = repair_mesh(holed, hole_edges=64)
    assert "filled 1 hole (64 edges" in codes(notices)["surface-holes"]
    assert_closed_outward(got)
    with pytest.raises(InputError, match="a hole of 64 edges"):
        repair_mesh(holed, hole_edges=64, hole_area_fraction=1e-4)


def test_stray_shells_are_dropped_and_named():
    mesh = box()
    crumb = pv.Icosphere(radius=0.5, center=(20, 10, -5), nsub=1)
    got, notices = repair_mesh(mesh.merge(crumb, merge_points=False))
    message = codes(notices)["surface-shells"]
    assert "kept the largest of 2 separate shells" in message
    assert f"dropped 1 smaller shell with {crumb.n_cells} triangles" in message
    assert "around (20, 10, -5) mm" in message
    assert got.n_cells == mesh.n_cells
    assert_closed_outward(got)


def test_a_surface_wound_inward_is_turned():
    points, faces = arrays(box())
    got, notices = repair_mesh(make_polydata(points, faces[:, ::-1]))
    assert [n.code for n in notices] == ["surface-outward"]
    assert f"turned 1 closed shell ({len(faces)} triangles)" in notices[0].message
    assert np.array_equal(face_array(got), faces)


def test_a_few_triangles_wound_against_their_neighbours_are_turned():
    points, faces = arrays(box())
    turned = np.random.default_rng(3).random(len(faces)) < 0.1
    bad = faces.copy()
    bad[turned] = bad[turned][:, ::-1]
    got, notices = repair_mesh(make_polydata(points, bad))
    assert f"turned {int(turned.sum())} triangles" in codes(notices)["surface-winding"]
    assert np.array_equal(face_array(got), faces)


def test_two_equal_shells_keep_the_one_under_the_guides():
    lower = box()
    upper = lower.translate((0, 0, 60), inplace=False)
    both = lower.merge(upper, merge_points=False)
    on_lower = [np.array([[5, 10, 10], [35, 10, 10.0]])]
    got, notices = repair_mesh(both, anchor_points=on_lower)
    assert np.allclose(got.bounds, lower.bounds)
    message = codes(notices)["surface-shells"]
    assert "kept the shell the guides lie on" in message and "around (20, 10, 5) mm" in message
    assert f"dropped 1 shell with {upper.n_cells} triangles (50% of the area): " \
           f"{upper.n_cells} triangles around (20, 10, 65) mm" in message
    # Without guides (the GUI's import) one is kept, and the notice says it was a tie.
    got, notices = repair_mesh(both)
    assert "kept one of the equally large shells (no guides to choose by)" in codes(notices)["surface-shells"]
    # Guides on the upper copy keep that one.
    got, _ = repair_mesh(both, anchor_points=[g + [0, 0, 60] for g in on_lower])
    assert np.allclose(got.bounds, upper.bounds)


def test_non_manifold_edges_that_no_repair_removes_are_a_notice_with_a_place():
    pts = np.array([[0, 0, 0], [0, 0, 10], [10, 0, 5], [5, 10, 5], [-10, 0, 5], [-5, -10, 5]], float)
    tets = [[0, 1, 2, 3], [0, 1, 4, 5]]
    faces = [[t[a], t[b], t[c]] for t in tets for a, b, c in ((0, 1, 2), (0, 3, 1), (1, 3, 2), (0, 2, 3))]
    _, notices = repair_mesh(make_polydata(pts, np.array(faces)))
    assert "1 edge is shared by more than two triangles (non-manifold), first at (0, 0, 5) mm" \
        in codes(notices)["muscle-non-manifold"]


def test_bones_keep_their_holes_and_shells_but_lose_crumbs_and_fins():
    plate = pv.Plane(i_resolution=10, j_resolution=10, i_size=40, j_size=40).triangulate()
    block = box(bounds=(-60, -50, -10, 10, -10, 10))
    crumb = pv.Icosphere(radius=0.2, center=(0, 0, -20), nsub=1)
    points, faces = arrays(plate.merge(block, merge_points=False).merge(crumb, merge_points=False))
    a, b = faces[0, :2]
    d, e = len(points), len(points) + 1
    flap = np.array([[a, b, e], [a, e, d]])
    points = np.concatenate([points, points[[a, b]] + [0, 0, 4]])
    bone = make_polydata(points, np.concatenate([faces, flap, flap[:, ::-1]]))  # a fin on the plate
    got, notices = repair_mesh(bone, "bone", kind="bone")
    found = codes(notices)
    assert "removed 2 pairs" in found["surface-fins"]
    assert f"kept 2 of 3 separate shells; dropped 1 tiny shell with {crumb.n_cells} triangles" \
        in found["surface-shells"]
    assert "surface-holes" not in found  # the open plate stays open: the cut deals with bone holes
    assert got.n_cells == plate.n_cells + block.n_cells
    assert surface_edges(face_array(got))[0] == surface_edges(face_array(plate))[0]
    # An outline lying on the crumb keeps it.
    got, notices = repair_mesh(bone, "bone", kind="bone", anchor_points=np.array([[0, 0, -20.2]]))
    assert got.n_cells == plate.n_cells + block.n_cells + crumb.n_cells


def test_the_gui_import_repairs_the_same_way_and_does_not_refuse_a_big_hole():
    case = hostile.with_everything(make_box_case(triangles=4000))
    cleaned, changes = clean_mesh(case.muscle)
    assert_closed_outward(cleaned)
    text = " ".join(changes)
    assert "coincident triangles wound opposite ways" in text and "filled 2 holes" in text
    missing = hostile.missing_surface(make_box_case(triangles=4000))
    cleaned, changes = clean_mesh(missing.muscle)
    assert any("is not closed" in line for line in changes)


# --------------------------------------------------------------------------- the whole run on hostile muscles

REPAIRED = ["fin", "repeated", "holes", "stray", "inward", "everything", "two_shells"]
EXPECTED_NOTICES = {
    "fin": {"surface-fins"}, "repeated": {"surface-repeated"}, "holes": {"surface-holes"},
    "stray": {"surface-shells"}, "inward": {"surface-outward"}, "two_shells": {"surface-shells"},
    "everything": {"surface-fins", "surface-repeated", "surface-holes", "surface-shells", "surface-outward"},
}


@lru_cache(maxsize=None)
def base_case():
    return make_box_case()


@lru_cache(maxsize=None)
def hostile_case(name):
    return hostile.HOSTILE[name](base_case())


def in_memory(sample) -> MuscleCase:
    areas = [AttachmentArea(side, i, a.bone, np.array(a.outline), name=f"{side.name} {i}")
             for side, items in ((Side.START, sample.start), (Side.END, sample.end)) for i, a in enumerate(items)]
    return MuscleCase(sample.muscle, [np.array(g) for g in sample.guides], areas)


_RUNS: dict = {}


def run(name, tmp_path_factory, how="folder", seed=0):
    key = (name, how, seed)
    if key not in _RUNS:
        sample = hostile_case(name)
        if how == "folder":
            case = load_case(write_case(tmp_path_factory.mktemp(name), sample))
        else:
            case = in_memory(sample)
        before = np.array(sample.muscle.points), np.array(sample.muscle.faces)
        _RUNS[key] = (case, decompose(case, Parameters(seed=seed)))
        # The damaged mesh handed in is never written into.
        assert np.array_equal(sample.muscle.points, before[0]) and np.array_equal(sample.muscle.faces, before[1])
    return _RUNS[key]


def test_every_hostile_muscle_is_damaged_as_it_says():
    base = base_case()
    for name, sample in hostile.hostile_cases(base).items():
        rep = edge_report(sample.muscle)
        assert rep != edge_report(base.muscle), name
    assert edge_report(hostile_case("fin").muscle)["boundary_edges"] == 0
    assert edge_report(hostile_case("two_shells").muscle)["shells"] == 2
    assert edge_report(hostile_case("inward").muscle)["volume"] < 0


@pytest.mark.parametrize("how", ["folder", "memory"])
@pytest.mark.parametrize("name", REPAIRED)
def test_hostile_muscle_is_repaired_and_decomposed(name, how, tmp_path_factory):
    case, result = run(name, tmp_path_factory, how)
    base = base_case()
    found = {n.code for n in (case.notices if how == "folder" else result.notices)}
    assert EXPECTED_NOTICES[name] <= found, found
    assert result.n_fibres == expected_fibres(len(base.guides))
    # Inside the clean muscle: the repair gave back the muscle the damage was done to.
    assert_inside(base.muscle, result.fibres, name)
    assert_ends_on_own_areas(case, result, name)


@pytest.mark.parametrize("name", REPAIRED)
def test_a_repaired_hostile_muscle_needs_no_second_repair(name):
    sample = hostile_case(name)
    once, notices = repair_mesh(sample.muscle, anchor_points=sample.guides)
    assert EXPECTED_NOTICES[name] <= {n.code for n in notices}
    again, more = repair_mesh(once, anchor_points=sample.guides)
    assert again is once and more == []
    assert_closed_outward(once)


@pytest.mark.parametrize("name", REPAIRED)
def test_hostile_muscle_same_seed_same_result(name, tmp_path_factory):
    case, first = run(name, tmp_path_factory)
    again = decompose(load_case(case.folder), Parameters(seed=0))
    assert len(again.fibres) == len(first.fibres)
    assert all(np.array_equal(a, b) for a, b in zip(first.fibres, again.fibres))


def test_the_clean_box_gives_the_same_fibres_as_every_repaired_copy(tmp_path_factory):
    # Fins, repeats, crumbs, winding and the extra shell leave exactly the clean muscle behind.
    clean = decompose(in_memory(base_case()), Parameters(seed=0))
    for name in ("fin", "repeated", "stray", "inward", "two_shells"):
        _, result = run(name, tmp_path_factory, "memory")
        assert all(np.allclose(a, b) for a, b in zip(clean.fibres, result.fibres)), name


def test_bones_are_repaired_on_load_too(tmp_path):
    sample = base_case()
    folder = write_case(tmp_path, sample)
    bone = sample.start[0].bone
    points, faces = arrays(bone)
    crumb = pv.Icosphere(radius=0.2, center=points.min(axis=0) - 20.0, nsub=1)
    soup = np.concatenate([points[faces.ravel()], np.asarray(crumb.points)])
    tri = np.concatenate([np.arange(faces.size).reshape(-1, 3), face_array(crumb) + faces.size])
    from musclegui.core.io.mesh_files import write_polydata
    write_polydata(folder / "ab0.vtk", make_polydata(soup, tri))
    case = load_case(folder)
    found = {n.code: n.message for n in case.notices if "bone of START area 0" in n.message}
    assert f"merged {faces.size - bone.n_points} duplicate points" in found["surface-merged"]
    assert "dropped 1 tiny shell" in found["surface-shells"]
    got = case.areas[case.areas_on(Side.START)[0]].bone
    assert got.n_cells == bone.n_cells and got.n_points == bone.n_points
    result = decompose(case, Parameters(seed=0))
    assert result.n_fibres == expected_fibres(len(sample.guides))


def test_two_shells_keep_the_lower_one_and_say_which_was_dropped(tmp_path_factory):
    case, result = run("two_shells", tmp_path_factory)
    base = base_case()
    assert np.allclose(case.muscle.bounds, base.muscle.bounds)
    message = [n.message for n in case.notices if n.code == "surface-shells"][0]
    copy = hostile_case("two_shells").extra["damage"]["copy_centre"]
    assert "kept the shell the guides lie on" in message
    centres = [tuple(float(v) for v in m.split(", ")) for m in re.findall(r"around \(([^)]*)\) mm", message)]
    assert np.allclose(centres[-1], copy, atol=0.5)  # the dropped shell, named by its centre
    # No fibre point in the upper copy (the parametrised test has them inside the lower one).
    upper = MeshQuery(base.muscle.translate(hostile_case("two_shells").extra["damage"]["copy_offset"],
                                            inplace=False))
    assert (upper.signed_distance(np.concatenate(result.fibres)) > 1.0).all()


@pytest.mark.parametrize("how", ["folder", "memory"])
def test_a_muscle_missing_15_percent_is_refused_in_one_line(how, tmp_path):
    sample = hostile_case("missing")
    assert sample.extra["damage"]["missing_fraction"] >= 0.15 - 1e-9
    with pytest.raises(InputError) as err:
        if how == "folder":
            load_case(write_case(tmp_path, sample))
        else:
            decompose(in_memory(sample))
    text = str(err.value)
    assert "\n" not in text
    match = re.search(r"the muscle is not closed: it has \d+ open boundary edges; a hole of (\d+) edges "
                      r"around \(([^)]*)\) mm", text)
    assert match, text
    assert int(match.group(1)) > 50
    where = np.array([float(v) for v in match.group(2).split(", ")])
    # The rim's centre lies in the missing patch, near where it was cut out.
    assert np.linalg.norm(where - sample.extra["damage"]["missing_at"]) < 10.0
    if how == "folder":
        assert err.value.path == tmp_path / "m0.vtk"


def test_a_shared_cache_follows_the_guides_from_one_shell_to_the_other():
    """The shell choice depends on the guides: a cached check must not hand back the other shell."""
    from dataclasses import replace

    from musclegui.core import EngineCache

    case = in_memory(hostile_case("two_shells"))
    cache = EngineCache()
    lower = decompose(case, Parameters(seed=0), cache=cache)
    up = np.array([0.0, 0.0, 60.0])
    moved = replace(case, guides=[np.asarray(g) + up for g in case.guides],
                    areas=[replace(a, outline=np.asarray(a.outline) + up,
                                   bone=a.bone.translate(up, inplace=False)) for a in case.areas])
    upper = decompose(moved, Parameters(seed=0), cache=cache)
    zs = [np.concatenate(r.fibres)[:, 2] for r in (lower, upper)]
    assert zs[1].min() > zs[0].max(), "the second run kept the first run's shell"
    fresh = decompose(moved, Parameters(seed=0))
    assert all(np.allclose(a, b) for a, b in zip(upper.fibres, fresh.fibres))
