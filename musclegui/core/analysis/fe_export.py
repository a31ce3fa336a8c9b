"""Solver-ready fibre fields: FEBio 4 (``.feb``) and Abaqus (``.inp``) input files of a volume mesh (issue 26).

Written by hand: no permissively licensed library writes a FEBio model or
Abaqus distributions with per-element fibre directions (meshio writes an
Abaqus mesh but not its ``*DISTRIBUTION``; it does not write FEBio). The
layouts follow FEBio Studio's exporter for FEBio 4 (``ElementData`` of type
``fiber`` and ``mat_axis``, read by a material whose ``fiber`` is ``user``)
and Abaqus' keywords manual (``*DISTRIBUTION TABLE`` of two ``COORD3D``,
``*DISTRIBUTION, LOCATION=ELEMENT``, ``*ORIENTATION, DEFINITION=COORDINATES``
naming the distribution, and a ``*SOLID SECTION`` that uses it).

Only linear tetrahedra and hexahedra are written: VTK and both solvers order
their nodes the same way; for wedges and quadratic elements they do not, and
a wrong order would turn elements inside out without a word.

The material in each file is a placeholder, marked as such in the file: the
fibre field is what these files carry; the constitutive model is the user's.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pyvista as pv

from musclegui.core.errors import InputError

__all__ = ["ELEMENT_TYPES", "check_elements", "cross_fibre", "write_febio", "write_abaqus"]

#: VTK cell type -> (FEBio name, Abaqus name, nodes).
ELEMENT_TYPES = {10: ("tet4", "C3D4", 4), 12: ("hex8", "C3D8", 8)}


def cross_fibre(fibres: np.ndarray) -> np.ndarray:
    """A unit vector across each fibre direction (for a material axis or an orientation's second point)."""
    a = np.asarray(fibres, dtype=float)
    # The world axis least along the fibre, crossed with it: never parallel, whatever the fibre.
    helper = np.eye(3)[np.argmin(np.abs(a), axis=1)]
    d = np.cross(a, helper)
    return d / np.maximum(np.linalg.norm(d, axis=1), 1e-300)[:, None]


def _elements(mesh: pv.UnstructuredGrid, path) -> tuple[str, str, np.ndarray]:
    types = np.unique(np.asarray(mesh.celltypes))
    if len(types) != 1 or int(types[0]) not in ELEMENT_TYPES:
        names = ", ".join(pv.CellType(int(t)).name for t in types)
        raise InputError(f"the volume mesh holds {names} cells; FEBio and Abaqus files are written for a mesh of "
                         "linear tetrahedra or of linear hexahedra only", path)
    febio, abaqus, k = ELEMENT_TYPES[int(types[0])]
    cells = np.asarray(mesh.cells_dict[int(types[0])], dtype=np.int64).reshape(-1, k)
    return febio, abaqus, cells


def check_elements(mesh: pv.UnstructuredGrid, path=None) -> None:
    """Refuse, naming ``path``, a mesh these writers cannot write (before a run that would end there)."""
    _elements(mesh, path)


def _lines(fmt: str, *columns) -> str:
    """One line per row of the columns, each formatted whole by ``fmt`` (numpy's, no loop in Python per row)."""
    table = np.column_stack([np.asarray(c, dtype=float).reshape(len(columns[0]), -1) for c in columns])
    out = io.StringIO()
    np.savetxt(out, table, fmt=fmt)
    return out.getvalue()


def _field(field: pv.UnstructuredGrid, name: str) -> np.ndarray:
    if name not in field.cell_data:
        raise InputError(f"the volume mesh has no {name} cell array (make it with direction_mesh)")
    return np.asarray(field.cell_data[name])


def write_febio(path, field: pv.UnstructuredGrid, mat_axis: bool = False, batch=None) -> Path:
    """Write a FEBio 4 model of the mesh with each element's fibre direction.

    Parameters
    ----------
    path : str or Path
        ``.feb``.
    field : pyvista.UnstructuredGrid
        From :func:`musclegui.core.analysis.fibre_field.direction_mesh`: ``fibre_direction``,
        ``fibre_distance`` and ``extrapolated`` per cell.
    mat_axis : bool
        Also write each element's material axes (``a`` the fibre, ``d`` across it).
    batch : WriteBatch, optional
        Rename into place with the run's other files.

    Returns
    -------
    Path
    """
    from musclegui.core.io.atomic import atomic_write

    path = Path(path)
    febio, _, cells = _elements(field, path)
    fibre = _field(field, "fibre_direction")
    distance, extrapolated = _field(field, "fibre_distance"), _field(field, "extrapolated")
    nodes = np.asarray(field.points, dtype=float)
    ids = np.arange(1, len(cells) + 1)
    parts = ['<?xml version="1.0" encoding="ISO-8859-1"?>\n<febio_spec version="4.0">\n',
             "\t<!-- Written by musclegui: the fibre direction of every element (ElementData type fiber). -->\n",
             '\t<Module type="solid"/>\n\t<Material>\n',
             "\t\t<!-- A placeholder material: replace it with your own; its fiber is read from the data below. -->\n",
             '\t\t<material id="1" name="muscle" type="trans iso Mooney-Rivlin">\n'
             "\t\t\t<density>1</density>\n\t\t\t<c1>1</c1>\n\t\t\t<c2>0</c2>\n\t\t\t<c3>0</c3>\n\t\t\t<c4>0</c4>\n"
             "\t\t\t<c5>0</c5>\n\t\t\t<lam_max>1</lam_max>\n\t\t\t<k>100</k>\n"
             '\t\t\t<fiber type="user"/>\n\t\t</material>\n\t</Material>\n',
             '\t<Mesh>\n\t\t<Nodes name="muscle">\n',
             _lines('\t\t\t<node id="%d">%.9g,%.9g,%.9g</node>', np.arange(1, len(nodes) + 1), nodes),
             f'\t\t</Nodes>\n\t\t<Elements type="{febio}" name="muscle">\n',
             _lines('\t\t\t<elem id="%d">' + ",".join(["%d"] * cells.shape[1]) + "</elem>", ids, cells + 1),
             '\t\t</Elements>\n\t</Mesh>\n\t<MeshDomains>\n\t\t<SolidDomain name="muscle" mat="muscle"/>\n'
             '\t</MeshDomains>\n\t<MeshData>\n\t\t<ElementData type="fiber" elem_set="muscle">\n',
             _lines('\t\t\t<e lid="%d">%.9g,%.9g,%.9g</e>', ids, fibre), "\t\t</ElementData>\n"]
    if mat_axis:
        parts += ['\t\t<ElementData type="mat_axis" elem_set="muscle">\n',
                  _lines('\t\t\t<e lid="%d"><a>%.9g,%.9g,%.9g</a><d>%.9g,%.9g,%.9g</d></e>', ids, fibre,
                         cross_fibre(fibre)),
                  "\t\t</ElementData>\n"]
    for name, values, fmt in (("fibre_distance", distance, "%.6g"), ("extrapolated", extrapolated, "%d")):
        parts += [f'\t\t<ElementData name="{name}" elem_set="muscle">\n',
                  _lines(f'\t\t\t<e lid="%d">{fmt}</e>', ids, values), "\t\t</ElementData>\n"]
    parts.append("\t</MeshData>\n</febio_spec>\n")
    with atomic_write(path, batch) as tmp:
        tmp.write_text("".join(parts), encoding="iso-8859-1")
    return path


def write_abaqus(path, field: pv.UnstructuredGrid, batch=None) -> Path:
    """Write an Abaqus input file of the mesh whose orientation, per element, has the fibre as its first axis.

    ``*DISTRIBUTION, LOCATION=ELEMENT`` gives each element two points of a
    ``COORD3D`` pair: the fibre direction (the local 1 axis) and a direction
    across it (in the local 1-2 plane); ``*ORIENTATION,
    DEFINITION=COORDINATES`` takes them, and the ``*SOLID SECTION`` uses that
    orientation. Elements whose direction is extrapolated are in the element
    set ``EXTRAPOLATED``; each element's distance to the nearest fibre is in
    the comment table at the end.
    """
    from musclegui.core.io.atomic import atomic_write

    path = Path(path)
    _, abaqus, cells = _elements(field, path)
    fibre = _field(field, "fibre_direction")
    distance, extrapolated = _field(field, "fibre_distance"), _field(field, "extrapolated")
    across = cross_fibre(fibre)
    nodes = np.asarray(field.points, dtype=float)
    ids = np.arange(1, len(cells) + 1)
    parts = ["*HEADING\nmusclegui: fibre directions per element (local 1 axis = fibre)\n",
             "*NODE\n", _lines("%d, %.9g, %.9g, %.9g", np.arange(1, len(nodes) + 1), nodes),
             f"*ELEMENT, TYPE={abaqus}, ELSET=MUSCLE\n",
             _lines(", ".join(["%d"] * (cells.shape[1] + 1)), ids, cells + 1),
             "*DISTRIBUTION TABLE, NAME=FIBRE_TABLE\nCOORD3D, COORD3D\n",
             "*DISTRIBUTION, NAME=FIBRE_AXES, LOCATION=ELEMENT, TABLE=FIBRE_TABLE\n",
             # The default line (no element label) is required; every element has its own line after it.
             ", 1., 0., 0., 0., 1., 0.\n",
             _lines("%d, " + ", ".join(["%.9g"] * 6), ids, fibre, across),
             "*ORIENTATION, NAME=FIBRE_ORIENTATION, DEFINITION=COORDINATES, SYSTEM=RECTANGULAR\nFIBRE_AXES\n",
             "*SOLID SECTION, ELSET=MUSCLE, MATERIAL=MUSCLE, ORIENTATION=FIBRE_ORIENTATION\n,\n",
             "** A placeholder material: replace it with your own.\n*MATERIAL, NAME=MUSCLE\n*ELASTIC\n1., 0.45\n"]
    flagged = ids[np.asarray(extrapolated).astype(bool)]
    if len(flagged):
        parts.append("*ELSET, ELSET=EXTRAPOLATED\n")
        rows = [", ".join(map(str, flagged[k:k + 16])) for k in range(0, len(flagged), 16)]
        parts.append("\n".join(rows) + "\n")
    parts.append("** element, distance to the nearest fibre (mm)\n")
    parts.append(_lines("** %d, %.6g", ids, distance))
    with atomic_write(path, batch) as tmp:
        tmp.write_text("".join(parts), encoding="ascii")
    return path
