"""Issue 24's volume-mesh family: a damaged --mesh file is one line with exit 1, never a crash.

Each hostile file is one a user could bring: a cell index past the points, a hexahedron type over a
tetrahedron's four points (heap corruption in VTK before), a legacy cell size that walks off the
list, a piece declaring 10^11 points, a truncated file, a FIFO. The command line runs in a child
process with a 2 GB address-space limit, as in test_hostile.py.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import pytest
import pyvista as pv

from musclegui.core.errors import InputError
from musclegui.core.analysis.fibre_field import load_volume_mesh
from musclegui.core.io.case_folder import save_case

from .conftest import small_case
from tests.helpers.hostile import ERROR, digest, one_line, run_cli


@pytest.fixture
def case_dir(tmp_path) -> Path:
    folder = tmp_path / "case"
    save_case(small_case(), folder)
    return folder


def _tets(case_dir) -> pv.UnstructuredGrid:
    from musclegui.core.io.case_folder import load_case

    return pv.PolyData(np.asarray(load_case(case_dir).muscle.points)[::3]).delaunay_3d()


def _legacy(points, cells, types) -> str:
    """A legacy VTK 4.2 unstructured grid in ASCII, cells as (size, ids...) rows: what older tools write."""
    rows = "\n".join(" ".join(map(str, c)) for c in cells)
    return ("# vtk DataFile Version 4.2\nhostile\nASCII\nDATASET UNSTRUCTURED_GRID\n"
            f"POINTS {len(points)} double\n" + "\n".join(" ".join(f"{v:.6f}" for v in p) for p in points)
            + f"\nCELLS {len(cells)} {sum(len(c) for c in cells)}\n{rows}\n"
            + f"CELL_TYPES {len(types)}\n" + "\n".join(map(str, types)) + "\n")


def _hostile(case_dir, tmp_path) -> dict[str, Path]:
    good = _tets(case_dir)
    points = np.asarray(good.points)
    tets = np.asarray(good.cell_connectivity).reshape(-1, 4)
    cells = [[4, *map(int, t)] for t in tets]
    types = [10] * len(cells)
    files = {}

    def legacy(name, cells, types):
        files[name] = tmp_path / f"{len(files)}.vtk"
        files[name].write_text(_legacy(points, cells, types))

    legacy("index past the points", [[4, 999999, *cells[0][2:]], *cells[1:]], types)
    legacy("hexahedron over a tetrahedron", cells, [12, *types[1:]])
    legacy("cell size past the list", [[90000, *cells[0][1:]], *cells[1:]], types)
    legacy("a negative index", [[4, -5, *cells[0][2:]], *cells[1:]], types)
    legacy("an unknown cell type", cells, [200, *types[1:]])
    # An XML piece declaring 10^11 points.
    good.save(tmp_path / "good.vtu", binary=False)
    xml = (tmp_path / "good.vtu").read_text()
    files["10^11 points declared"] = tmp_path / "huge.vtu"
    files["10^11 points declared"].write_text(re.sub(r'NumberOfPoints="\d+"', 'NumberOfPoints="99999999999"', xml))
    # Cut short.
    raw = (tmp_path / "good.vtu").read_bytes()
    files["cut short"] = tmp_path / "short.vtu"
    files["cut short"].write_bytes(raw[: len(raw) // 2])
    if hasattr(os, "mkfifo"):
        files["a FIFO"] = tmp_path / "fifo.vtu"
        os.mkfifo(files["a FIFO"])
    return files


def test_a_good_volume_mesh_reads_with_its_cells(case_dir, tmp_path):
    good = _tets(case_dir)
    good.save(tmp_path / "good.vtu")
    mesh = load_volume_mesh(tmp_path / "good.vtu")
    assert mesh.n_cells == good.n_cells and set(np.unique(mesh.celltypes)) == {10}
    assert np.array_equal(mesh.cell_connectivity, good.cell_connectivity)


def test_every_hostile_volume_mesh_is_one_line_and_exit_1(case_dir, tmp_path):
    before = digest(case_dir)
    for name, path in _hostile(case_dir, tmp_path).items():
        out = tmp_path / f"d-{path.stem}.vtu"
        run = run_cli(case_dir, "2", "2", "1", "-q", "-o", tmp_path / "o.vtk", "--directions", out, "--mesh", path)
        assert run.returncode == 1, f"{name}: exit {run.returncode}: {run.stderr[-500:]}"
        line = one_line(run.stderr)
        assert line.startswith(f"{ERROR}{path}: "), f"{name}: {line}"
        assert "Traceback" not in run.stderr and not out.exists(), name
    assert digest(case_dir) == before


def test_the_bad_cell_is_named(case_dir, tmp_path):
    files = _hostile(case_dir, tmp_path)
    with pytest.raises(InputError, match=r"cell 0 refers to point 999999 but the file has \d+ points"):
        load_volume_mesh(files["index past the points"])
    with pytest.raises(InputError, match=r"cell 0 is of type 12, which has 8 points, but lists 4"):
        load_volume_mesh(files["hexahedron over a tetrahedron"])
