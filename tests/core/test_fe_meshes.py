"""Gmsh (.msh) and Abaqus (.inp) volume meshes for --mesh, read with meshio in the reading child (issue 26)."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import pyvista as pv

from musclegui.cli.run import main
from musclegui.core import InputError, load_case
from musclegui.core.analysis.fibre_field import load_volume_mesh

meshio = pytest.importorskip("meshio")
BOX = Path(__file__).resolve().parents[2] / "resources" / "samples" / "box"


@pytest.fixture(scope="module")
def tets():
    case = load_case(BOX)
    return pv.PolyData(np.asarray(case.muscle.points)[::5]).delaunay_3d()


def _write(tets, path, **kw):
    meshio.write(path, meshio.Mesh(np.asarray(tets.points), [("tetra", tets.cells_dict[10])]), **kw)
    return path


@pytest.mark.parametrize("name, kw", [("m.msh", {"file_format": "gmsh22", "binary": False}),
                                      ("m4.msh", {"file_format": "gmsh", "binary": True}),
                                      ("m.inp", {})])
def test_gmsh_and_abaqus_meshes_are_read_as_the_vtu_is(tets, tmp_path, name, kw):
    mesh = load_volume_mesh(_write(tets, tmp_path / name, **kw))
    assert mesh.n_cells == tets.n_cells and set(np.unique(mesh.celltypes)) == {pv.CellType.TETRA}
    assert np.allclose(np.sort(mesh.points, axis=0), np.sort(tets.points, axis=0))


def test_the_command_line_takes_a_gmsh_mesh_for_every_output(tets, tmp_path, capsys):
    folder = tmp_path / "c"
    shutil.copytree(BOX, folder)
    msh = _write(tets, tmp_path / "m.msh", file_format="gmsh22", binary=False)
    out = tmp_path / "out"
    out.mkdir()
    assert main([str(folder), "-q", "-o", str(out / "f.vtk"), "--mesh", str(msh), "--directions", str(out / "d.vtu"),
                 "--abaqus", str(out / "m.inp")]) == 0, capsys.readouterr().err
    assert pv.read(out / "d.vtu").n_cells == tets.n_cells


@pytest.mark.parametrize("content", [
    b"$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n1000000000000\n1 0 0 0\n",   # declares 10^12 nodes
    b"$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n3\n1 0 0 0\n2 1 0",            # cut short
    b"\x00\x01garbage\xff" * 50,
    b"*NODE\n1, 0, 0, 0\n*ELEMENT, TYPE=C3D4\n1, 1, 2, 3, 99\n",                  # an element past the nodes
])
@pytest.mark.parametrize("suffix", [".msh", ".inp"])
def test_a_damaged_fe_mesh_is_an_input_error_naming_it(tmp_path, content, suffix):
    path = tmp_path / f"bad{suffix}"
    path.write_bytes(content)
    with pytest.raises(InputError) as info:
        load_volume_mesh(path)
    assert info.value.path == path
