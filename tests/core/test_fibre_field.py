"""Fibre direction fields for FE models and fibre tubes (issue 11.4, 11.5)."""

from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

import numpy as np
import pytest
import pyvista as pv

from musclegui.cli.run import main
from musclegui.core import Parameters, decompose, load_case
from musclegui.core.errors import InputError
from musclegui.core.analysis.fibre_field import direction_field, direction_grid, direction_mesh, fibre_tubes
from musclegui.core.io.mesh_files import read_space

BOX = Path(__file__).resolve().parents[2] / "resources" / "samples" / "box"
#: The box's fibres run along +x but bend towards the attachment rings (2 mm outside the contact faces)
#: over their last ~15 mm; the +x test holds in the belly between those ends.
BELLY = (20.0, 100.0)


@pytest.fixture(scope="module")
def box():
    case = load_case(BOX)
    return case, decompose(case, Parameters(seed=0))


def angle_to_x(d: np.ndarray) -> np.ndarray:
    return np.degrees(np.arccos(np.clip(d[:, 0], -1.0, 1.0)))


def belly(points: np.ndarray) -> np.ndarray:
    return (points[:, 0] > BELLY[0]) & (points[:, 0] < BELLY[1])


def test_box_field_is_plus_x_within_two_degrees(box):
    case, result = box
    rng = np.random.default_rng(4)
    points = rng.uniform([0, -20, 0], [120, 20, 20], size=(4000, 3))
    d = direction_field(result, points)
    assert d.shape == (4000, 3)
    assert np.allclose(np.linalg.norm(d, axis=1), 1.0)
    assert angle_to_x(d[belly(points)]).max() < 2.0
    # Near the ends the fibres fan out to the rings, but never point back towards START.
    assert (d[:, 0] > 0.3).all()


def test_field_ignores_fibre_orientation(box):
    _, result = box
    flipped = [f[::-1] if i % 2 else f for i, f in enumerate(result.fibres)]
    points = np.random.default_rng(1).uniform([0, -20, 0], [120, 20, 20], size=(500, 3))
    assert np.allclose(direction_field(flipped, points), direction_field(result, points))
    # the input is left as it was
    assert np.array_equal(flipped[1], result.fibres[1][::-1])


def test_curved_fibres_give_their_tangent():
    # Quarter circles about the z axis, radius 10..20: the field is the circle's tangent.
    t = np.linspace(0, np.pi / 2, 200)
    fibres = [np.column_stack([r * np.cos(t), r * np.sin(t), np.full_like(t, z)])
              for r in np.linspace(10, 20, 11) for z in np.linspace(0, 5, 6)]
    rng = np.random.default_rng(2)
    r, a, z = rng.uniform(11, 19, 300), rng.uniform(0.2, np.pi / 2 - 0.2, 300), rng.uniform(0.5, 4.5, 300)
    points = np.column_stack([r * np.cos(a), r * np.sin(a), z])
    expected = np.column_stack([-np.sin(a), np.cos(a), np.zeros_like(a)])
    got = direction_field(fibres, points)
    assert np.degrees(np.arccos(np.clip((got * expected).sum(axis=1), -1, 1))).max() < 2.0


def test_grid_is_clipped_to_the_muscle(box):
    case, result = box
    # 3.3 mm does not divide the box's sides, so no grid point lies on a face (where inside is a coin toss)
    grid = direction_grid(result, 3.3)
    assert grid.dimensions == (37, 13, 7)
    inside = grid.point_data["inside"].astype(bool)
    field = grid.point_data["fibre_direction"]
    pts = np.asarray(grid.points)
    # inside exactly the grid points within the 120 x 40 x 20 box
    expected = ((pts > [0, -20, 0]) & (pts < [120, 20, 20])).all(axis=1)
    assert np.array_equal(inside, expected)
    assert np.allclose(field[~inside], 0.0)
    assert np.allclose(np.linalg.norm(field[inside], axis=1), 1.0)
    assert angle_to_x(field[inside & belly(pts)]).max() < 2.0
    with pytest.raises(InputError, match="positive"):
        direction_grid(result, 0.0)
    with pytest.raises(InputError, match="larger step"):
        direction_grid(result, 0.01)


def tetra_box(case) -> pv.UnstructuredGrid:
    return pv.PolyData(np.asarray(case.muscle.points)[::5]).delaunay_3d()


def test_every_tetra_of_the_box_gets_a_unit_direction(box):
    case, result = box
    mesh = tetra_box(case)
    assert mesh.n_cells > 1000 and set(np.unique(mesh.celltypes)) == {pv.CellType.TETRA}
    before = mesh.copy()
    out = direction_mesh(result, mesh)
    d = out.cell_data["fibre_direction"]
    assert d.shape == (mesh.n_cells, 3)
    assert np.allclose(np.linalg.norm(d, axis=1), 1.0)
    assert angle_to_x(d[belly(np.asarray(out.cell_centers().points))]).max() < 2.0
    assert "fibre_direction" not in mesh.cell_data and mesh == before


def test_tubes_are_closed_and_sized():
    line = np.column_stack([np.linspace(0, 50, 26), np.zeros(26), np.zeros(26)])
    poly = pv.PolyData(line, lines=np.r_[26, np.arange(26)])
    tube = fibre_tubes(poly, radius=0.5, sides=8)
    assert tube.is_all_triangles and tube.n_open_edges == 0 and tube.is_manifold
    # an octagonal prism: cross-section 2*sqrt(2)*r^2
    assert tube.volume == pytest.approx(2 * np.sqrt(2) * 0.25 * 50, rel=1e-3)
    with pytest.raises(InputError, match="radius"):
        fibre_tubes(poly, radius=-1)


def snapshot(folder: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir()) if p.is_file()}


def test_cli_writes_grid_mesh_and_tubes(tmp_path, box, capsys):
    case, _ = box
    folder = tmp_path / "c"
    shutil.copytree(BOX, folder)
    tetra_box(case).save(tmp_path / "tet.vtu")
    out = tmp_path / "out"
    assert main([str(folder), "-q", "-o", str(out / "f.vtk"), "--directions", str(out / "d.vti"),
                 "--grid-step", "4", "--tubes", str(out / "t.stl"), "--tube-radius", "0.2"]) == 0
    grid = pv.read(out / "d.vti")
    assert grid.spacing == pytest.approx((4, 4, 4))
    assert list(grid.field_data["SPACE"]) == ["LPS"]
    inside = grid.point_data["inside"].astype(bool)
    assert inside.sum() > 100 and angle_to_x(grid.point_data["fibre_direction"][inside
                                                                               & belly(grid.points)]).max() < 2
    tubes = pv.read(out / "t.stl").clean()
    fibres = pv.read(out / "f.vtk")
    assert tubes.n_open_edges == 0 and fibres.n_cells == 134
    assert read_space(out / "f.vtk") == "LPS"
    assert main([str(folder), "-q", "-o", str(out / "f2.vtk"), "--directions", str(out / "d.vtu"),
                 "--mesh", str(tmp_path / "tet.vtu")]) == 0
    mesh = pv.read(out / "d.vtu")
    assert np.allclose(np.linalg.norm(mesh.cell_data["fibre_direction"], axis=1), 1.0)


@pytest.mark.parametrize("extra, message", [
    (["--directions", "{o}/d.vtk"], "must end in .vti"),
    (["--directions", "{o}/d.vtu"], "needs the volume mesh"),
    (["--mesh", "{o}/m.vtu"], "--mesh is used only with a .vtu"),
    (["--directions", "{o}/d.vti", "--grid-step", "-2"], "positive"),
    (["--grid-step", "2"], "only with a .vti"),
    (["--tubes", "{o}/t.vtk"], "must end in .stl"),
    (["--tube-radius", "1"], "only with --tubes"),
    (["--tubes", "{o}/t.stl", "--tube-radius", "nan"], "positive"),
    (["--tubes", "{c}/f0.vtk"], "must end in .stl"),
    (["--tubes", "{c}/m0.stl"], "input file"),
    (["--directions", "{o}/d.vti", "--tubes", "{o}/d.vti"], "must end in .stl"),
    (["--tubes", "{o}/x.stl", "--report", "{o}/x.stl"], "same file"),
    (["--directions", "{o}/d.vtu", "--mesh", "{o}/missing.vtu"], "volume mesh not found"),
    (["--directions", "{o}/d.vtu", "--mesh", "{c}/sample.json"], "cannot read this volume mesh"),
    (["--directions", "{o}/d.vti", "--grid-step", "0.001"], "larger --grid-step"),
])
def test_cli_option_errors_change_nothing(tmp_path, capsys, extra, message):
    folder = tmp_path / "c"
    shutil.copytree(BOX, folder)
    out = tmp_path / "o"
    out.mkdir()
    before = snapshot(folder)
    argv = [str(folder), "-q", "-o", str(out / "f.vtk")] + [a.format(o=out, c=folder) for a in extra]
    assert main(argv) in (1, 2)
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert snapshot(folder) == before and list(out.iterdir()) == []


def test_the_mesh_field_has_distances_flags_and_opens_without_a_string_array(tmp_path, box):
    case, result = box
    mesh = tetra_box(case)
    out = tmp_path / "d.vtu"
    from musclegui.core.analysis.fibre_field import direction_mesh, write_directions

    field = direction_mesh(result, mesh)
    write_directions(out, field, "LPS")
    back = pv.read(out)
    assert "SPACE" not in back.field_data      # meshio reads no string arrays; untagged is LPS
    text = out.read_bytes()
    assert b'type="String"' not in text
    d = back.cell_data["fibre_distance"]
    assert len(d) == mesh.n_cells and np.all(np.isfinite(d)) and np.median(d) < 3.0
    flags = back.cell_data["extrapolated"]
    assert set(np.unique(flags)) <= {0, 1}
    assert np.all(flags[d > 2.0] == 1)


@pytest.mark.parametrize("move, words", [
    (lambda p: p / 1000.0, "metres"),
    (lambda p: p * 1000.0, "times the muscle's size"),
    (lambda p: p * [-1.0, -1.0, 1.0], "mirrored"),
    (lambda p: p + [500.0, 0.0, 0.0], "offset"),
])
def test_a_mesh_off_the_muscle_is_refused_with_its_likely_cause(tmp_path, box, capsys, move, words):
    case, _ = box
    folder = tmp_path / "c"
    shutil.copytree(BOX, folder)
    mesh = tetra_box(case)
    # The box sample sits at x >= 0: mirrored, it lies beside itself.
    mesh.points = move(np.asarray(mesh.points))
    mesh.save(tmp_path / "tet.vtu")
    out = tmp_path / "out"
    out.mkdir()
    assert main([str(folder), "-q", "-o", str(out / "f.vtk"), "--directions", str(out / "d.vtu"),
                 "--mesh", str(tmp_path / "tet.vtu")]) == 1
    err = capsys.readouterr().err
    assert "tet.vtu" in err and words in err and len(err.strip().splitlines()) == 1
    assert list(out.iterdir()) == []


def test_a_surface_only_vtu_is_refused_in_one_line(tmp_path, box, capsys):
    folder = tmp_path / "c"
    shutil.copytree(BOX, folder)
    box[0].muscle.cast_to_unstructured_grid().save(tmp_path / "surface.vtu")
    assert main([str(folder), "-q", "-o", str(tmp_path / "f.vtk"), "--directions", str(tmp_path / "d.vtu"),
                 "--mesh", str(tmp_path / "surface.vtu")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no 3-D cells" in err[0]


def test_the_iliacus_mesh_field_follows_its_fibres_within_ten_degrees():
    # Issue 26: over the elements within 2 mm of a fibre, the 95th percentile of the angle between an
    # element's direction and the nearest fibre segment is at most 10 degrees (8 neighbours at 1/d: 12.8).
    from musclegui.core.analysis.fibre_field import fibre_segments, surface_tetrahedra

    case = load_case(Path(__file__).resolve().parents[2] / "resources" / "samples" / "iliacus")
    result = decompose(case, Parameters())
    field = direction_mesh(result, surface_tetrahedra(result.checked_case.muscle))
    seg = fibre_segments(result)
    dist, idx = seg.tree.query(np.asarray(field.cell_centers().points))
    near = dist <= 2.0
    cos = np.abs(np.einsum("ij,ij->i", field.cell_data["fibre_direction"][near], seg.tangents[idx[near]]))
    angles = np.degrees(np.arccos(np.clip(cos, 0, 1)))
    assert near.sum() > 5000 and np.percentile(angles, 95) <= 10.0
    assert np.all(np.isfinite(field.cell_data["fibre_distance"]))
