"""FEBio and Abaqus files of a volume mesh with its fibre field (issue 26), parsed back."""

from __future__ import annotations

import re
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import pyvista as pv

from musclegui.cli.run import main
from musclegui.core import InputError, Parameters, decompose, load_case
from musclegui.core.analysis.fe_export import cross_fibre, write_abaqus, write_febio
from musclegui.core.analysis.fibre_field import direction_mesh

BOX = Path(__file__).resolve().parents[2] / "resources" / "samples" / "box"


@pytest.fixture(scope="module")
def field():
    case = load_case(BOX)
    result = decompose(case, Parameters())
    tets = pv.PolyData(np.asarray(case.muscle.points)[::5]).delaunay_3d()
    return tets, direction_mesh(result, tets)


def _vec(text: str) -> np.ndarray:
    return np.array([float(v) for v in text.split(",")])


def test_the_febio_file_has_one_unit_fibre_per_element_and_its_mesh(field, tmp_path):
    tets, data = field
    path = write_febio(tmp_path / "m.feb", data, mat_axis=True)
    root = ET.parse(path).getroot()
    assert root.tag == "febio_spec" and root.get("version") == "4.0"
    nodes = root.findall("./Mesh/Nodes/node")
    elems = root.findall("./Mesh/Elements/elem")
    assert len(nodes) == tets.n_points and len(elems) == tets.n_cells
    assert root.find("./Mesh/Elements").get("type") == "tet4"
    # Element connectivity is 1-based and the nodes' coordinates are the mesh's.
    first = [int(v) for v in elems[0].text.split(",")]
    assert np.allclose([_vec(nodes[i - 1].text) for i in first], tets.points[tets.cells_dict[10][0]])
    fibres = root.findall("./MeshData/ElementData[@type='fiber']/e")
    assert [int(e.get("lid")) for e in fibres] == list(range(1, tets.n_cells + 1))
    vectors = np.array([_vec(e.text) for e in fibres])
    assert np.allclose(np.linalg.norm(vectors, axis=1), 1.0, atol=1e-6)
    assert np.allclose(vectors, data.cell_data["fibre_direction"], atol=1e-6)
    axes = root.findall("./MeshData/ElementData[@type='mat_axis']/e")
    assert len(axes) == tets.n_cells
    a, d = _vec(axes[0].find("a").text), _vec(axes[0].find("d").text)
    assert abs(a @ d) < 1e-6 and abs(np.linalg.norm(d) - 1) < 1e-6
    distances = root.findall("./MeshData/ElementData[@name='fibre_distance']/e")
    assert len(distances) == tets.n_cells
    domain = root.find("./MeshDomains/SolidDomain")
    assert domain.get("name") == root.find("./Mesh/Elements").get("name")
    assert root.find("./Material/material/fiber").get("type") == "user"


def test_the_abaqus_file_orients_every_element_along_its_fibre(field, tmp_path):
    tets, data = field
    text = write_abaqus(tmp_path / "m.inp", data).read_text()
    blocks = {m.group(1): m.start() for m in re.finditer(r"^\*([A-Z ]+)", text, re.M)}
    assert {"NODE", "ELEMENT", "DISTRIBUTION TABLE", "DISTRIBUTION", "ORIENTATION", "SOLID SECTION"} <= set(blocks)
    lines = text.splitlines()
    dist = lines.index("*DISTRIBUTION, NAME=FIBRE_AXES, LOCATION=ELEMENT, TABLE=FIBRE_TABLE")
    rows = []
    for line in lines[dist + 2:]:
        if line.startswith("*"):
            break
        rows.append([float(v) for v in line.split(",")])
    rows = np.array(rows)
    assert len(rows) == tets.n_cells and list(rows[:, 0].astype(int)) == list(range(1, tets.n_cells + 1))
    a, b = rows[:, 1:4], rows[:, 4:7]
    assert np.allclose(np.linalg.norm(a, axis=1), 1.0, atol=1e-6)
    assert np.allclose(np.einsum("ij,ij->i", a, b), 0.0, atol=1e-6)
    assert np.allclose(a, data.cell_data["fibre_direction"], atol=1e-6)
    element = lines.index("*ELEMENT, TYPE=C3D4, ELSET=MUSCLE")
    assert sum(1 for line in lines[element + 1:] if line and not line.startswith("*")
               and line.count(",") == 4 and lines.index("*DISTRIBUTION TABLE, NAME=FIBRE_TABLE") > element) >= 1
    assert "*SOLID SECTION, ELSET=MUSCLE, MATERIAL=MUSCLE, ORIENTATION=FIBRE_ORIENTATION" in lines
    assert lines[lines.index("*ORIENTATION, NAME=FIBRE_ORIENTATION, DEFINITION=COORDINATES, SYSTEM=RECTANGULAR")
                 + 1] == "FIBRE_AXES"


def test_cross_fibre_is_unit_and_across_for_any_direction():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(500, 3))
    a = np.vstack([a, np.eye(3), -np.eye(3)])
    a /= np.linalg.norm(a, axis=1)[:, None]
    d = cross_fibre(a)
    assert np.allclose(np.linalg.norm(d, axis=1), 1.0) and np.allclose(np.einsum("ij,ij->i", a, d), 0.0)


def test_a_mesh_of_wedges_is_refused_before_the_run(field, tmp_path, capsys):
    tets, _ = field
    folder = tmp_path / "c"
    shutil.copytree(BOX, folder)
    # Wedges filling the box muscle: its y-z cross-section, triangulated, swept along x in one layer.
    lo, hi = np.array(tets.bounds[::2]), np.array(tets.bounds[1::2])
    section = pv.Plane(center=(lo[0], (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2), direction=(1, 0, 0),
                       i_size=0.9 * (hi[2] - lo[2]), j_size=0.9 * (hi[1] - lo[1]), i_resolution=4,
                       j_resolution=4).triangulate()
    tri = section.faces.reshape(-1, 4)[:, 1:]
    n = section.n_points
    points = np.vstack([section.points + [0.05 * (hi[0] - lo[0]), 0, 0],
                        section.points + [0.95 * (hi[0] - lo[0]), 0, 0]])
    grid = pv.UnstructuredGrid({pv.CellType.WEDGE: np.hstack([tri, tri + n])}, points)
    grid.save(tmp_path / "wedge.vtu")
    code = main([str(folder), "-q", "-o", str(tmp_path / "f.vtk"), "--mesh", str(tmp_path / "wedge.vtu"),
                 "--febio", str(tmp_path / "m.feb")])
    assert code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "wedge.vtu" in err[0] and "WEDGE" in err[0] and "tetrahedra" in err[0]
    assert not (tmp_path / "f.vtk").exists() and not (tmp_path / "m.feb").exists()


def test_the_command_line_writes_both_solver_files_with_the_fibres(field, tmp_path, capsys):
    tets, _ = field
    folder = tmp_path / "c"
    shutil.copytree(BOX, folder)
    tets.save(tmp_path / "tet.vtu")
    out = tmp_path / "out"
    out.mkdir()
    assert main([str(folder), "-q", "-o", str(out / "f.vtk"), "--mesh", str(tmp_path / "tet.vtu"),
                 "--febio", str(out / "m.feb"), "--febio-mat-axis", "--abaqus", str(out / "m.inp")]) == 0, \
        capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["f.vtk", "m.feb", "m.inp"]
    assert len(ET.parse(out / "m.feb").getroot().findall("./MeshData/ElementData[@type='fiber']/e")) == tets.n_cells


@pytest.mark.parametrize("args, words", [
    (["--febio", "m.feb"], "--mesh IN.vtu"),
    (["--abaqus", "m.txt", "--mesh", "x.vtu"], "must end in .inp"),
    (["--febio-mat-axis"], "--febio-mat-axis is used only with --febio"),
])
def test_solver_options_are_checked_before_anything(tmp_path, capsys, args, words):
    folder = tmp_path / "c"
    shutil.copytree(BOX, folder)
    assert main([str(folder), *args]) == 2
    assert words in capsys.readouterr().err


def test_a_field_without_its_arrays_is_refused(field, tmp_path):
    tets, _ = field
    with pytest.raises(InputError, match="fibre_direction"):
        write_febio(tmp_path / "m.feb", tets)


def test_meshio_reads_the_vtu_field(field, tmp_path):
    # The third route into FE (FEniCS and others): meshio reads the .vtu field, and writes any format it knows.
    meshio = pytest.importorskip("meshio")
    from musclegui.core.analysis.fibre_field import write_directions

    tets, data = field
    write_directions(tmp_path / "d.vtu", data, "LPS")
    mesh = meshio.read(tmp_path / "d.vtu")
    (directions,) = mesh.cell_data["fibre_direction"]
    assert directions.shape == (tets.n_cells, 3)
    assert np.allclose(np.linalg.norm(directions, axis=1), 1.0)
    assert len(mesh.cell_data["fibre_distance"][0]) == tets.n_cells
