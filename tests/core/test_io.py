"""Reading and writing: meshes, polylines, case folders, fibres, Times.csv, report."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
import pyvista as pv
import vtk
from vtk.util.numpy_support import numpy_to_vtkIdTypeArray

from musclegui.core.errors import InputError
from musclegui.core.analysis.reports import append_times_csv, write_report_json
from musclegui.core.io.mesh_files import write_fibres
from musclegui.core.io.case_folder import load_case, save_case
from musclegui.core.io.mesh_files import load_mesh, load_polyline, polyline_polydata, read_space, write_polydata
from musclegui.core.model import GROUPS, Decomposition, Side
from musclegui.core.parameters import Parameters
from musclegui.core.checks.validate import face_array, surface_edges

from .conftest import small_case


# --------------------------------------------------------------------------- helpers

box_case = small_case


def decomposition(fibres, space=None) -> Decomposition:
    """A small, fully filled-in Decomposition (no engine needed)."""
    n = len(fibres)
    return Decomposition(
        fibres=fibres, layer=np.arange(n) % 3, depth=np.linspace(0, 1, n), group=np.arange(n) % 5,
        column=np.arange(n) - 1, start_area=np.zeros(n, int), end_area=np.ones(n, int),
        start_angle=np.full(n, 0.25), end_angle=np.full(n, 0.5), start_exceeds=np.arange(n) == 1,
        end_exceeds=np.zeros(n, bool), top_grid=np.zeros((2, 3, 3)), slice_normals=np.zeros((3, 3)),
        thickness=np.ones((2, 3)), splits=[], attachment_points=[np.zeros((4, 3))] * 2,
        area_meshes=[pv.Plane()] * 2, shortening_rounds=1, normals_flipped=False,
        timings={"areas": 1.0, "total": 2.5}, notices=[], params=Parameters(), space=space)


def legacy_header(path) -> list[str]:
    with open(path, "rb") as fh:
        return [fh.readline().decode().rstrip("\n") for _ in range(3)]


# --------------------------------------------------------------------------- load_mesh

@pytest.mark.parametrize("ext", [".vtk", ".vtp", ".stl", ".ply", ".obj"])
def test_load_mesh_reads_every_format(tmp_path, ext):
    sphere = pv.Sphere(theta_resolution=12, phi_resolution=8)
    path = tmp_path / f"s{ext}"
    if ext == ".vtk":
        write_polydata(path, sphere)
    else:
        sphere.save(path)
    mesh = load_mesh(path)
    assert mesh.n_cells == sphere.n_cells
    assert mesh.points.dtype == np.float64
    # STL/PLY/OBJ may store float32 and STL repeats corners: compare as sets of positions.
    assert np.allclose(np.sort(np.unique(np.round(mesh.points, 5), axis=0), axis=0),
                       np.sort(np.unique(np.round(sphere.points, 5), axis=0), axis=0), atol=1e-5)


def test_load_mesh_missing_file(tmp_path):
    with pytest.raises(InputError, match="not found") as err:
        load_mesh(tmp_path / "nothing.vtk")
    assert err.value.path == tmp_path / "nothing.vtk"


@pytest.mark.parametrize("ext", [".vtk", ".vtp", ".stl", ".ply", ".obj"])
def test_load_mesh_garbage_is_one_clean_error(tmp_path, ext, capfd):
    path = tmp_path / f"junk{ext}"
    path.write_bytes(np.random.default_rng(1).integers(0, 256, 3000, dtype=np.uint8).tobytes())
    with pytest.raises(InputError) as err:
        load_mesh(path)
    assert err.value.path == path
    assert "corrupt" in err.value.message
    # VTK's own error text must not reach the terminal (it writes to fd 2 from C++).
    assert capfd.readouterr().err == ""


def test_load_mesh_empty(tmp_path):
    path = tmp_path / "empty.vtk"
    path.write_text("# vtk DataFile Version 4.2\nempty\nASCII\nDATASET POLYDATA\nPOINTS 0 float\n")
    with pytest.raises(InputError, match="empty") as err:
        load_mesh(path)
    assert err.value.path == path


def test_load_mesh_not_polygonal(tmp_path):
    grid = pv.ImageData(dimensions=(3, 3, 3)).cast_to_unstructured_grid()
    path = tmp_path / "grid.vtk"
    grid.save(path)
    with pytest.raises(InputError, match="UnstructuredGrid, not polygonal"):
        load_mesh(path)
    lines = tmp_path / "lines.vtk"
    write_polydata(lines, polyline_polydata(np.eye(3)))
    with pytest.raises(InputError, match="no polygons"):
        load_mesh(lines)


def test_load_mesh_nan(tmp_path):
    sphere = pv.Sphere()
    sphere.points[5] = [np.nan, 0, 0]
    path = tmp_path / "nan.vtk"
    write_polydata(path, sphere)
    with pytest.raises(InputError, match=r"1 point\(s\) with NaN"):
        load_mesh(path)


# --------------------------------------------------------------------------- read_space

def test_read_space_legacy_header(tmp_path):
    for space in ("LPS", "RAS"):
        write_polydata(tmp_path / f"{space}.vtk", pv.Sphere(), space=space)
        assert read_space(tmp_path / f"{space}.vtk") == space
    write_polydata(tmp_path / "none.vtk", pv.Sphere(), space=None)
    assert read_space(tmp_path / "none.vtk") is None
    assert read_space(tmp_path / "missing.vtk") is None
    # Only the header line counts: a tag further down is data, not a declaration.
    text = "# vtk DataFile Version 4.2\nplain\nASCII\nDATASET POLYDATA\nFIELD SPACE=RAS 0\nPOINTS 0 float\n"
    (tmp_path / "other.vtk").write_text(text)
    assert read_space(tmp_path / "other.vtk") is None


def test_read_space_vtp_field_data(tmp_path):
    write_polydata(tmp_path / "t.vtp", pv.Sphere(), space="RAS")
    assert read_space(tmp_path / "t.vtp") == "RAS"
    write_polydata(tmp_path / "u.vtp", pv.Sphere(), space=None)
    assert read_space(tmp_path / "u.vtp") is None
    # The tag is metadata: it is not left in the mesh the reader returns.
    assert "SPACE" not in load_mesh(tmp_path / "t.vtp").field_data


# --------------------------------------------------------------------------- load_polyline

PATH = np.column_stack([np.linspace(0, 10, 8), np.sin(np.linspace(0, 3, 8)), np.zeros(8)])


def segments_file(path, points, order=None, flip=(), shared=False):
    """Write consecutive points as separate 2-point line cells."""
    segs = [(i, i + 1) for i in range(len(points) - 1)]
    if order is not None:
        segs = [segs[k] for k in order]
    segs = [(b, a) if k in flip else (a, b) for k, (a, b) in enumerate(segs)]
    if shared:
        pts, lines = points, np.array([[2, a, b] for a, b in segs]).ravel()
    else:  # each segment with its own copy of its two points, like a per-segment export
        pts = np.concatenate([points[[a, b]] for a, b in segs])
        lines = np.array([[2, 2 * k, 2 * k + 1] for k in range(len(segs))]).ravel()
    write_polydata(path, pv.PolyData(pts, lines=lines))


def test_polyline_single(tmp_path):
    write_polydata(tmp_path / "f.vtk", polyline_polydata(PATH))
    assert np.array_equal(load_polyline(tmp_path / "f.vtk"), PATH)


@pytest.mark.parametrize("shared", [False, True])
def test_polyline_chains_shuffled_segments(tmp_path, shared):
    order = [3, 0, 6, 1, 5, 2, 4]
    segments_file(tmp_path / "f.vtk", PATH, order=order, flip={2, 4}, shared=shared)
    got = load_polyline(tmp_path / "f.vtk")
    # The file's first segment is 3->4, so the chain runs in the original direction.
    assert np.allclose(got, PATH)
    segments_file(tmp_path / "g.vtk", PATH, order=order, flip={0}, shared=shared)
    assert np.allclose(load_polyline(tmp_path / "g.vtk"), PATH[::-1])


def test_polyline_segments_that_do_not_chain(tmp_path):
    pts = np.concatenate([PATH, PATH + [0, 5, 0]])
    lines = np.array([[2, i, i + 1] for i in range(7)] + [[2, i, i + 1] for i in range(8, 15)]).ravel()
    write_polydata(tmp_path / "two.vtk", pv.PolyData(pts, lines=lines))
    with pytest.raises(InputError, match="2 separate pieces") as err:
        load_polyline(tmp_path / "two.vtk")
    assert err.value.path == tmp_path / "two.vtk"
    fork = np.array([[2, 0, 1], [2, 1, 2], [2, 1, 3]]).ravel()
    write_polydata(tmp_path / "fork.vtk", pv.PolyData(PATH[:4], lines=fork))
    with pytest.raises(InputError, match="branch"):
        load_polyline(tmp_path / "fork.vtk")


def test_polyline_loop_is_a_ring_not_a_guide(tmp_path):
    t = np.linspace(0, 2 * np.pi, 10, endpoint=False)
    ring = np.column_stack([np.cos(t), np.sin(t), np.zeros(10)])
    lines = np.array([[2, i, (i + 1) % 10] for i in range(10)]).ravel()
    write_polydata(tmp_path / "ring.vtk", pv.PolyData(ring, lines=lines))
    with pytest.raises(InputError, match="closed loop"):
        load_polyline(tmp_path / "ring.vtk")
    assert np.allclose(load_polyline(tmp_path / "ring.vtk", ring=True), ring)
    # One polygon face is accepted as an outline ring (never as a guide).
    write_polydata(tmp_path / "poly.vtk", pv.PolyData(ring, faces=np.concatenate([[10], np.arange(10)])))
    assert np.array_equal(load_polyline(tmp_path / "poly.vtk", ring=True), ring)
    with pytest.raises(InputError, match="surface"):
        load_polyline(tmp_path / "poly.vtk")
    # A single closed polyline repeating its first point: the repeat is dropped.
    closed = pv.PolyData(ring, lines=np.concatenate([[11], np.arange(10), [0]]))
    write_polydata(tmp_path / "closed.vtk", closed)
    assert np.allclose(load_polyline(tmp_path / "closed.vtk", ring=True), ring)


def test_polyline_bare_points_and_duplicates(tmp_path):
    doubled = np.repeat(PATH, 2, axis=0)
    pv.PolyData(doubled).save(tmp_path / "verts.vtp")  # one vertex cell per point
    assert np.array_equal(load_polyline(tmp_path / "verts.vtp"), PATH)
    bare = pv.PolyData()
    bare.points = PATH[::-1]
    write_polydata(tmp_path / "bare.vtk", bare)
    assert np.array_equal(load_polyline(tmp_path / "bare.vtk"), PATH[::-1])
    with pytest.raises(InputError, match="surface"):
        write_polydata(tmp_path / "surf.vtk", pv.Sphere())
        load_polyline(tmp_path / "surf.vtk")


# --------------------------------------------------------------------------- case folders

def test_save_and_load_case_round_trip(tmp_path):
    case = box_case()
    case.space = "RAS"
    written = save_case(case, tmp_path / "c")
    assert sorted(p.name for p in written) == sorted(
        ["m0.vtk", "f0.vtk", "f1.vtk", "f2.vtk", "ab0.vtk", "ao0.vtk", "bb0.vtk", "bo0.vtk"])
    back = load_case(tmp_path / "c")
    assert back.notices == []  # all RAS: converted by the rule, nothing mixed to report
    assert back.space == "LPS"
    ras = np.diag([-1.0, -1.0, 1.0])
    assert back.muscle.n_cells == case.muscle.n_cells
    assert np.allclose(back.muscle.points, case.muscle.points @ ras)
    assert len(back.guides) == 3 and all(np.allclose(a, b @ ras) for a, b in zip(back.guides, case.guides))
    assert [a.name for a in back.areas] == ["START 0", "END 0"]
    assert [a.side for a in back.areas] == [Side.START, Side.END]
    for a, b in zip(back.areas, case.areas):
        assert np.allclose(a.outline, b.outline @ ras)  # ring, first point not repeated
        assert a.bone.n_cells == b.bone.n_cells
        assert a.bone_path.name == f"{a.side.prefix}b0.vtk" and a.area_path is None
    assert back.muscle_path == tmp_path / "c" / "m0.vtk"
    assert [p.name for p in back.guide_paths] == ["f0.vtk", "f1.vtk", "f2.vtk"]
    ring = pv.read(tmp_path / "c" / "ao0.vtk")
    assert ring.n_lines == 1 and ring.n_points == 12


def test_untagged_muscle_is_lps(tmp_path):
    case = box_case()
    save_case(case, tmp_path)
    write_polydata(tmp_path / "m0.vtk", case.muscle, space=None)
    back = load_case(tmp_path)
    assert back.space == "LPS"  # untagged means LPS
    assert np.allclose(back.muscle.points, case.muscle.points)
    assert back.notices == []


def test_save_case_refuses_to_overwrite(tmp_path):
    save_case(box_case(), tmp_path)
    before = (tmp_path / "f0.vtk").read_bytes()
    with pytest.raises(InputError, match="already exists"):
        save_case(box_case(n_guides=2), tmp_path)
    assert (tmp_path / "f0.vtk").read_bytes() == before and (tmp_path / "f2.vtk").exists()
    save_case(box_case(n_guides=2), tmp_path, overwrite=True)
    # The third guide of the old case would otherwise come back on load.
    assert not (tmp_path / "f2.vtk").exists()
    assert len(load_case(tmp_path).guides) == 2


def test_guides_stop_at_first_gap(tmp_path):
    save_case(box_case(n_guides=4), tmp_path)
    (tmp_path / "f2.vtk").unlink()
    case = load_case(tmp_path)
    assert len(case.guides) == 2
    gap = [n for n in case.notices if n.code == "guides-gap"]
    assert len(gap) == 1 and "f3.vtk" in gap[0].message and "f2.vtk is missing" in gap[0].message


def test_outline_needs_a_bone_or_an_area(tmp_path):
    save_case(box_case(), tmp_path)
    (tmp_path / "bb0.vtk").unlink()
    with pytest.raises(InputError, match="no bone") as err:
        load_case(tmp_path)
    assert err.value.path == tmp_path / "bo0.vtk"
    # A cut area makes the bone unnecessary; an area file on its own is an area too.
    patch = pv.Plane(center=(40.5, 10, 5), direction=(1, 0, 0), i_resolution=2, j_resolution=3).triangulate()
    write_polydata(tmp_path / "ba0.vtk", patch)
    (tmp_path / "bo0.vtk").unlink()
    case = load_case(tmp_path)
    end = case.areas[case.areas_on(Side.END)[0]]
    assert end.bone is None and end.outline is None and end.area.n_cells == 12
    assert end.area_path == tmp_path / "ba0.vtk" and end.name == "END 0"


def test_vtk_preferred_over_other_formats(tmp_path):
    case = box_case()
    save_case(case, tmp_path)
    pv.Sphere().save(tmp_path / "m0.stl")
    assert load_case(tmp_path).muscle_path.name == "m0.vtk"
    (tmp_path / "m0.vtk").unlink()
    got = load_case(tmp_path)
    assert got.muscle_path.name == "m0.stl"
    # STL repeats each corner per triangle; the muscle comes out merged and closed.
    assert surface_edges(face_array(got.muscle)) == (0, 0)


def test_missing_folder_and_muscle(tmp_path):
    with pytest.raises(InputError, match="case folder not found"):
        load_case(tmp_path / "nope")
    with pytest.raises(InputError, match="muscle file not found") as err:
        load_case(tmp_path)
    assert err.value.path == tmp_path / "m0.vtk"


def _unmerged(mesh: pv.PolyData) -> pv.PolyData:
    """Every triangle with its own three points, as an STL stores it."""
    faces = face_array(mesh)
    pts = mesh.points[faces.ravel()]
    cells = np.column_stack([np.full(len(faces), 3), np.arange(3 * len(faces)).reshape(-1, 3)]).ravel()
    return pv.PolyData(pts, faces=cells)


def test_muscle_repair_on_load(tmp_path):
    case = box_case()
    save_case(case, tmp_path)
    box = case.muscle
    crumb = pv.Cube(center=(100, 0, 0), x_length=0.1, y_length=0.1, z_length=0.1).triangulate()
    quads = pv.Cube(center=(-100, 0, 0), x_length=0.2, y_length=0.2, z_length=0.2)  # 6 quads
    messy = _unmerged(box).merge(_unmerged(crumb), merge_points=False).merge(quads, merge_points=False)
    write_polydata(tmp_path / "m0.vtk", messy)
    got = load_case(tmp_path)
    codes = {n.code: n.message for n in got.notices}
    assert "surface-triangulated" in codes
    assert f"merged {3 * (box.n_cells + crumb.n_cells) - box.n_points - crumb.n_points} duplicate" \
        in codes["surface-merged"]
    assert "largest of 3 separate shells" in codes["surface-shells"]
    assert f"with {crumb.n_cells + 12} triangles" in codes["surface-shells"]
    assert got.muscle.n_cells == box.n_cells and got.muscle.n_points == box.n_points
    assert surface_edges(face_array(got.muscle)) == (0, 0)


def test_open_muscle_rejected(tmp_path):
    save_case(box_case(), tmp_path)
    box = pv.Box(bounds=(0, 40, 0, 20, 0, 10), level=2).triangulate().clean()
    centres = box.cell_centers().points
    holed = box.extract_cells(np.flatnonzero(~np.isclose(centres[:, 2], 10))).extract_surface(algorithm=None)
    boundary, _ = surface_edges(face_array(holed))
    assert boundary == 12  # the rim of the removed top face: 3 edges on each of its 4 sides
    write_polydata(tmp_path / "m0.vtk", holed)
    with pytest.raises(InputError, match="12 open boundary edges") as err:
        load_case(tmp_path)
    assert err.value.path == tmp_path / "m0.vtk"
    lenient = load_case(tmp_path, strict=False)
    assert any(n.code == "muscle-open" for n in lenient.notices)
    # The lenient load's open muscle is not taken as repaired: the check still refuses it.
    assert lenient.repaired == frozenset()
    from musclegui.core.checks.validate import check_case

    with pytest.raises(InputError, match="open boundary edges"):
        check_case(lenient)


def test_non_manifold_muscle_is_a_notice(tmp_path):
    save_case(box_case(), tmp_path)
    # Two closed tetrahedra sharing one edge: closed, but 4 triangles meet at that edge.
    pts = np.array([[0, 0, 0], [0, 0, 10], [10, 0, 5], [5, 10, 5], [-10, 0, 5], [-5, -10, 5]], float)
    tets = [[0, 1, 2, 3], [0, 1, 4, 5]]
    faces = [[t[a], t[b], t[c]] for t in tets for a, b, c in ((0, 1, 2), (0, 3, 1), (1, 3, 2), (0, 2, 3))]
    mesh = pv.PolyData(pts, faces=np.column_stack([np.full(8, 3), faces]).ravel())
    write_polydata(tmp_path / "m0.vtk", mesh)
    got = load_case(tmp_path)
    # One line that says what and where: the shared edge runs from (0, 0, 0) to (0, 0, 10).
    assert [n.message for n in got.notices if n.code == "muscle-non-manifold"] == \
        ["muscle (m0.vtk): 1 edge is shared by more than two triangles (non-manifold), first at (0, 0, 5) mm; "
         "thickness near them may be wrong"]


# --------------------------------------------------------------------------- fibres

def fibres3():
    rng = np.random.default_rng(0)
    return [rng.normal(size=(k, 3)) * 10 for k in (5, 7, 6)]


def test_write_fibres_legacy(tmp_path):
    fib = fibres3()
    path = write_fibres(decomposition(fib), tmp_path / "out.vtk")
    lines = legacy_header(path)
    assert lines[0] == "# vtk DataFile Version 4.2"
    assert "SPACE=LPS" in lines[1]
    back = pv.read(path)
    assert back.n_lines == 3 and back.n_cells == 3
    # Coordinates identical: not mirrored, not rounded.
    assert np.array_equal(back.points, np.concatenate(fib))
    assert np.array_equal(back.cell_data["fibre"], [0, 1, 2])
    assert np.array_equal(back.cell_data["group"], [0, 1, 2])
    assert np.array_equal(back.cell_data["exceeds"], [0, 1, 0])
    assert np.allclose(back.cell_data["end_angle"], np.degrees(0.5))
    offsets = back.GetLines().GetOffsetsArray()
    assert [offsets.GetValue(i + 1) - offsets.GetValue(i) for i in range(3)] == [5, 7, 6]


def test_write_fibres_vtp_and_space(tmp_path):
    fib = fibres3()
    vtp = write_fibres(decomposition(fib), tmp_path / "out.vtp")
    assert read_space(vtp) == "LPS"
    back = pv.read(vtp)
    assert back.n_lines == 3 and np.array_equal(back.points, np.concatenate(fib))
    assert set(back.cell_data.keys()) >= {"fibre", "layer", "depth", "group", "start_area", "exceeds"}
    # The input's own tag wins; untagged input is never written as RAS.
    assert "SPACE=RAS" in legacy_header(write_fibres(decomposition(fib, "RAS"), tmp_path / "r.vtk"))[1]
    assert "SPACE=LPS" in legacy_header(write_fibres(decomposition(fib, None), tmp_path / "n.vtk"))[1]
    assert "SPACE=RAS" in legacy_header(write_fibres(decomposition(fib), tmp_path / "e.vtk", "RAS"))[1]
    poly = decomposition(fib).to_polydata()
    assert "SPACE=LPS" in legacy_header(write_fibres(poly, tmp_path / "p.vtk"))[1]
    with pytest.raises(ValueError, match=".vtk or .vtp"):
        write_fibres(poly, tmp_path / "x.stl")
    with pytest.raises(ValueError, match="space"):
        write_fibres(poly, tmp_path / "x.vtk", space="XYZ")


def test_legacy_file_opens_in_old_style_reader(tmp_path):
    path = write_fibres(decomposition(fibres3()), tmp_path / "out.vtk")
    reader = vtk.vtkPolyDataReader()
    reader.SetFileName(str(path))
    reader.Update()
    assert reader.GetFileMajorVersion() == 4 and reader.GetFileMinorVersion() == 2
    assert reader.GetOutput().GetNumberOfLines() == 3


# --------------------------------------------------------------------------- Times.csv, report

def test_times_csv_appends(tmp_path):
    path = tmp_path / "Times.csv"
    append_times_csv(path, {"areas": 1.5, "surface": 2.25, "total": 3.0})
    append_times_csv(path, {"areas": 2.0, "surface": 4.0, "total": 5.125})
    rows = list(csv.reader(open(path)))
    assert rows == [["areas", "surface", "total"], ["1.500", "2.250", "3.000"], ["2.000", "4.000", "5.125"]]
    append_times_csv(path, {"areas": 1.0, "total": 2.0})
    append_times_csv(path, {"areas": 1.0, "total": 3.0})
    rows = list(csv.reader(open(path)))
    assert rows[3:] == [["areas", "total"], ["1.000", "2.000"], ["1.000", "3.000"]]


def test_report_json(tmp_path):
    case = box_case()
    d = decomposition(fibres3())
    path = write_report_json(tmp_path / "r.json", d, case)
    report = json.loads(path.read_text())
    counts = report["counts"]
    assert counts["fibres"] == 3
    assert counts["per_group"] == {name: int(k < 3) for k, name in enumerate(GROUPS)}
    assert counts["per_area"] == {"START 0": 3, "END 0": 3}
    assert counts["exceeding_fibres"] == 1 and report["exceeding_fibres"] == [1]
    assert counts["splits"] == 0 and counts["shortening_rounds"] == 1
    assert report["parameters"] == Parameters().to_dict()
    assert report["timings_ms"] == {"areas": 1.0, "total": 2.5}
    assert report["space"] == "LPS"


def test_written_files_get_the_usual_permissions(tmp_path):
    import os

    import pyvista as pv

    from musclegui.core.io.mesh_files import write_polydata

    umask = os.umask(0o022)
    try:
        path = write_polydata(tmp_path / "sphere.vtk", pv.Sphere())
    finally:
        os.umask(umask)
    assert (os.stat(path).st_mode & 0o777) == 0o644


def test_cells_pointing_past_the_points_are_corrupt_not_a_crash(tmp_path):
    """A damaged file that VTK reads 'fine' must not reach a VTK filter (that segfaults)."""
    import pyvista as pv

    from musclegui.core.errors import InputError
    from musclegui.core.io.mesh_files import load_mesh, load_polyline, write_polydata

    box = pv.Box(level=1).triangulate()
    faces = box.faces.copy()
    faces[5] = 10_000  # a corner of the second triangle
    bad = pv.PolyData()
    bad.points = box.points
    cells = vtk.vtkCellArray()
    cells.SetData(3, numpy_to_vtkIdTypeArray(faces.reshape(-1, 4)[:, 1:].ravel().astype(np.int64), deep=True))
    bad.SetPolys(cells)
    write_polydata(tmp_path / "m0.vtk", bad)
    with pytest.raises(InputError, match="a polygon refers to point 10000 but the file has 26 points"):
        load_mesh(tmp_path / "m0.vtk")
    line = pv.PolyData(np.random.default_rng(0).random((5, 3)))
    line.lines = np.array([5, 0, 1, 2, 3, 77])
    write_polydata(tmp_path / "ao0.vtk", line)
    with pytest.raises(InputError, match="a line refers to point 77 but the file has 5 points"):
        load_polyline(tmp_path / "ao0.vtk", ring=True)


def test_the_check_does_not_repair_again_the_muscle_the_load_repaired_but_does_an_edited_one(tmp_path, monkeypatch):
    from musclegui.core.cache import mesh_key
    from musclegui.core.checks import validate

    save_case(box_case(), tmp_path)
    case = load_case(tmp_path)
    assert case.repaired == frozenset({mesh_key(case.muscle)})
    calls = []
    real = validate.repair_mesh

    def counted(mesh, *args, **kwargs):
        calls.append(mesh)
        return real(mesh, *args, **kwargs)

    monkeypatch.setattr(validate, "repair_mesh", counted)
    checked = validate.check_case(case)
    assert calls == []
    assert checked.case.muscle is case.muscle   # nothing to change, nothing copied
    np.asarray(case.muscle.points)[:] += 1.0     # an edit in place: another content key
    validate.check_case(case)
    assert len(calls) == 1 and calls[0] is case.muscle

