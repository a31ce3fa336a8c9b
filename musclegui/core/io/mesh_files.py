"""Reading and writing mesh and polyline files (VTK's formats, STL, PLY, OBJ), through the guarded reader.

Readers turn every problem with a file into an
:class:`~musclegui.core.errors.InputError` that names the file: VTK's own
complaints are caught (they never reach stderr) and an empty result is
detected, since VTK often "reads" a corrupt file as an empty mesh. Native
parsing happens in the reading child (:mod:`musclegui.core.io.safe_read`).
"""

from __future__ import annotations

import errno
import logging
import os
import re
import threading
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pyvista as pv
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree
from vtkmodules.util.numpy_support import numpy_to_vtk, numpy_to_vtkIdTypeArray, vtk_to_numpy

from .. import vtk_classes as vtk
from ..checks.guides import drop_repeats
from ..errors import InputError
from ..model import Decomposition
from .atomic import WriteBatch, atomic_write
from .declared import check_declared
from .guarded import read_head
from .safe_read import READER as SHARED_READER
from .safe_read import RawMesh, ReadFailed


#: File extensions the readers accept, in order of preference within a case folder.
MESH_EXTENSIONS = (".vtk", ".vtp", ".stl", ".ply", ".obj")
#: Coordinate-system tags that 3D Slicer understands.
SPACES = ("LPS", "RAS")

_SPACE_RE = re.compile(rb"SPACE=([A-Za-z]+)")



#: VTK's XML writer of each XML extension this module writes (a polydata, a direction grid, a volume mesh).
XML_WRITERS = {".vtp": "vtkXMLPolyDataWriter", ".vti": "vtkXMLImageDataWriter",
               ".vtu": "vtkXMLUnstructuredGridWriter"}


def _write_vtk_file(tmp: Path, poly: pv.DataSet, path: Path, space: str | None, header: str) -> None:
    """Write ``poly`` into ``tmp`` in the format of ``path``'s extension, VTK's log kept quiet."""
    suffix = path.suffix.lower()
    with _quiet_vtk() as window:
        if suffix in (".vtk", *XML_WRITERS):
            if suffix == ".vtk":
                writer = vtk.vtkPolyDataWriter()
                writer.SetFileVersion(42)
                writer.SetFileTypeToBinary()
                writer.SetHeader(f"{header} SPACE={space}" if space else header)
            else:
                tagged = poly.copy(deep=False)
                tagged.GetFieldData().RemoveArray("SPACE")
                if space:
                    tag = vtk.vtkStringArray()
                    tag.SetName("SPACE")
                    tag.InsertNextValue(space)
                    tagged.GetFieldData().AddArray(tag)
                poly = tagged
                writer = getattr(vtk, XML_WRITERS[suffix])()
                writer.SetDataModeToAppended()
            writer.SetFileName(str(tmp))
            writer.SetInputData(poly)
            ok = writer.Write() == 1
        else:
            try:
                poly.save(tmp)
                ok = True
            except (OSError, RuntimeError, ValueError):
                ok = False
    text = window.GetOutput()
    text = text.decode("utf-8", "replace") if isinstance(text, bytes) else text
    if text.strip():
        # Kept out of the terminal, but not lost: a debug log shows it.
        logging.getLogger(__name__).debug("VTK while writing %s: %s", path, text.strip())
    if "ERROR" in text:
        ok = False
    if not ok:
        # VTK says "Ran out of disk space" (legacy) or "Error writing" (XML) and sets no errno.
        if "disk space" in text.lower() or _disk_full(tmp):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        reason = _vtk_reason(window)
        raise OSError(errno.EIO, "VTK could not write the file" + (f" ({reason})" if reason else ""), str(path))


def _disk_full(path: Path) -> bool:
    try:
        st = os.statvfs(path.parent)
    except OSError:
        return False
    return st.f_bavail * st.f_frsize < 64 * 1024


def write_polydata(path: str | Path, poly: pv.PolyData, space: str | None = "LPS",
                   header: str = "musclegui", batch: WriteBatch | None = None) -> Path:
    """Write a PolyData atomically, choosing the format by extension.

    Parameters
    ----------
    path : str or Path
        Target file. ``.vtk`` is written as legacy VTK file version 4.2
        (binary), so that older readers and 3D Slicer open it; ``.vtp`` as
        VTK XML; any other extension goes through pyvista (``.stl``,
        ``.ply``, ``.obj``). ``.vti`` and ``.vtu`` (VTK XML) take an image
        and an unstructured grid: the fibre direction fields.
    poly : pyvista.PolyData, or pyvista.ImageData / UnstructuredGrid for ``.vti`` / ``.vtu``
        The data to write.
    space : str or None
        Coordinate-system tag (``"LPS"`` or ``"RAS"``) put in the legacy
        header as ``SPACE=...``, which 3D Slicer reads. In a ``.vtp`` it goes
        into a one-value string field array ``SPACE``, where Slicer looks for
        it. ``None`` writes no tag.
    header : str
        Start of the legacy header line.
    batch : WriteBatch, optional
        Rename into place with the batch's other files (see :func:`atomic_write`).

    Returns
    -------
    Path
        The path written.

    Raises
    ------
    OSError
        Naming ``path``; a full disk has ``errno.ENOSPC``. VTK's own
        messages never reach the terminal.
    """
    path = Path(path)
    with atomic_write(path, batch) as tmp:
        _write_vtk_file(tmp, poly, path, space, header)
    return path


# --------------------------------------------------------------------------- reading

# VTK's output window and logger verbosity are process-wide (one instance for
# all threads), so the lock that guards swapping them is process-wide too: it
# protects a global resource of VTK's, not state of ours.
_VTK_OUTPUT_LOCK = threading.RLock()

#: The reader every loader of this module uses (:data:`musclegui.core.safe_read.READER`).
READER = SHARED_READER


@contextmanager
def _quiet_vtk():
    """Collect VTK's error and warning text instead of letting it reach stderr.

    Yields the :class:`vtkStringOutputWindow` that receives the text (read it
    with :func:`_vtk_reason`, or ``GetOutput()`` for all of it). Threads
    that enter at once take turns (one lock around the process-global
    output window); a VTK call made at that time by a thread outside the
    block also lands in this window, never on the terminal. Re-entrant.
    """
    with _VTK_OUTPUT_LOCK:
        window = vtk.vtkStringOutputWindow()
        previous = vtk.vtkOutputWindow.GetInstance()
        vtk.vtkOutputWindow.SetInstance(window)
        try:
            with pv.vtk_verbosity("off"):
                yield window
        finally:
            vtk.vtkOutputWindow.SetInstance(previous)


_VTK_MESSAGE = re.compile(r"(ERROR|[Ww]arning): In [^\n]*\n([^\n]*)")


def _vtk_reason(text) -> str:
    """The first VTK error (else warning) message, cleaned up to show a user.

    Parameters
    ----------
    text : str, bytes or vtkStringOutputWindow
        VTK's collected output.
    """
    if hasattr(text, "GetOutput"):
        text = text.GetOutput()
    if isinstance(text, bytes):
        text = text.decode("utf-8", "replace")
    found = sorted(_VTK_MESSAGE.findall(text or ""), key=lambda m: m[0] != "ERROR")
    for _, line in found:
        message = line.split("): ", 1)[-1].strip()
        # Messages that quote the file's bytes are noise for a user.
        printable = re.match(r"[ -~]*", message).group(0)
        message = printable.split(" for file:")[0].rstrip(" :.!")
        if message:
            return message[:120]
    return ""


def _read_raw(path: Path, what: str, kind: str, kind_words: str) -> tuple[RawMesh, np.ndarray]:
    """Read a file in :data:`READER`'s child, every problem an InputError; returns its raw data and points.

    The one guarded path of the mesh readers: only a regular file is opened
    (a FIFO would hang), the sizes its header declares are checked first
    (:func:`~musclegui.core.declared.check_declared`), VTK reads it in the
    child process (a crash or an abort there is an error here), any error or
    warning VTK reports means the file is corrupt, and the output must be a
    ``kind`` (``"vtkPolyData"``) with finite points.
    """
    if not path.exists():
        raise InputError(f"{what} not found", path)
    if not path.is_file():
        raise InputError(f"{what} is not a file", path)
    try:
        with open(path, "rb"):
            pass
    except OSError as exc:
        raise InputError(f"cannot open this {what}: {exc.strerror}", path) from None
    suffix = path.suffix.lower()
    problem = check_declared(path)
    if problem:
        raise InputError(f"the {what} is corrupt: {problem}", path)
    try:
        raw = READER.read(path)
    except ReadFailed as exc:
        raise InputError(f"cannot read this {what}: {exc.reason}", path) from None
    if raw.error:
        raise InputError(f"cannot read this {what}: {raw.error}", path)
    reason = _vtk_reason(raw.messages)
    if raw.messages:
        raise InputError(f"the {what} is corrupt or not a {suffix or 'mesh'} file"
                         + (f": VTK reported \"{reason}\"" if reason else " (VTK reported a problem reading it)"),
                         path)
    if not raw.kind:
        raise InputError(f"cannot read this {what}: it is corrupt or not a {suffix or 'mesh'} file", path)
    if raw.kind != kind:
        raise InputError(f"the {what} holds a {raw.kind.removeprefix('vtk')}, not {kind_words}", path)
    if raw.points is None or len(raw.points) == 0:
        raise InputError(f"the {what} is empty (no points); it may also be corrupt or not a {suffix} file",
                         path)
    points = raw.points.reshape(-1, 3)
    bad = ~np.isfinite(points).all(axis=1)
    if bad.any():
        raise InputError(f"the {what} has {int(bad.sum())} point(s) with NaN or infinite coordinates "
                         f"(first: point {int(np.flatnonzero(bad)[0])})", path)
    return raw, points


def read_polydata(path: str | Path, what: str = "file") -> pv.PolyData:
    """Read any PolyData file, with every problem turned into an InputError (see :func:`_read_raw`).

    Points come back as float64. A ``SPACE`` field array (a Slicer tag in a
    ``.vtp``) is removed, as Slicer itself does, so it is not written twice.
    """
    path = Path(path)
    raw, points = _read_raw(path, what, "vtkPolyData", "polygonal data (PolyData)")
    return _polydata(raw, points, what, path)


#: Points of each fixed-size VTK cell type a volume mesh may hold (VTK's numbers): vertex, line,
#: triangle, pixel, quad, tetra, voxel, hexahedron, wedge, pyramid and their quadratic kinds.
CELL_POINTS = {1: 1, 3: 2, 5: 3, 8: 4, 9: 4, 10: 4, 11: 8, 12: 8, 13: 6, 14: 5,
               21: 3, 22: 6, 23: 8, 24: 10, 25: 20, 26: 15, 27: 13}
#: The 3-D ones among them.
VOLUME_CELLS = frozenset({10, 11, 12, 13, 14, 24, 25, 26, 27})


def read_unstructured_grid(path: str | Path, what: str = "volume mesh") -> pv.UnstructuredGrid:
    """Read an unstructured grid (``.vtu``, or a legacy ``.vtk`` one) through the guarded path.

    Its cells are checked before VTK uses them: offsets that fit the
    connectivity, every point index inside the point list, and each cell's
    point count the one its type has (a hexahedron type over a tetrahedron's
    four points corrupted the heap). Only the fixed-size types of
    :data:`CELL_POINTS` are accepted.

    Raises
    ------
    InputError
        One line naming the file and, for a bad cell, which one.
    """
    path = Path(path)
    raw, points = _read_raw(path, what, "vtkUnstructuredGrid", "a volume mesh (UnstructuredGrid)")
    if "grid" not in raw.cells:
        raise InputError(f"the {what} has no cells", path)
    offsets, conn = raw.cells["grid"]
    types = np.asarray(raw.cell_types)
    n = len(types)
    cells = _cell_array(offsets, conn, len(points), what, path, n_cells=n)
    expected = np.full(256, -1, dtype=np.int64)
    expected[list(CELL_POINTS)] = list(CELL_POINTS.values())
    want = expected[types]
    unknown = np.flatnonzero(want < 0)
    if len(unknown):
        raise InputError(f"the {what} has cells of VTK type {int(types[unknown[0]])} (cell {int(unknown[0])}), "
                         "which a volume mesh here may not hold", path)
    wrong = np.flatnonzero(np.diff(offsets) != want)
    if len(wrong):
        c = int(wrong[0])
        raise InputError(f"the {what} is corrupt: cell {c} is of type {int(types[c])}, which has {int(want[c])} "
                         f"points, but lists {int(offsets[c + 1] - offsets[c])}", path)
    grid = pv.UnstructuredGrid()
    grid.points = points.astype(np.float64, copy=False)
    grid.SetCells(numpy_to_vtk(np.ascontiguousarray(types, dtype=np.uint8), deep=True,
                               array_type=vtk.VTK_UNSIGNED_CHAR), cells)
    for where, arrays in (("point", raw.point_data), ("cell", raw.cell_data)):
        size = len(points) if where == "point" else n
        for name, values in arrays.items():
            if len(values) == size:
                (grid.point_data if where == "point" else grid.cell_data)[name] = values
    return grid


def _cell_array(offsets: np.ndarray, conn: np.ndarray, n_points: int, what: str, path: Path, word: str = "",
                n_cells: int | None = None) -> vtk.vtkCellArray:
    """The cells a reading child sent, checked, as a vtkCellArray that owns its memory.

    A damaged file can read "fine" with cells that point at points that do
    not exist; any VTK filter on it then crashes the whole process. The
    offsets must fit the connectivity (``n_cells + 1`` of them when the count
    is known) and every index must name a point. ``word`` names the cells in
    messages ("polygon"); without it a bad cell is named by its number.
    """
    fits = len(offsets) > 0 and (n_cells is None or len(offsets) == n_cells + 1)
    if not fits or offsets[0] != 0 or offsets[-1] != len(conn) or np.any(np.diff(offsets) < 0):
        raise InputError(f"the {what} is corrupt: its {word + ' ' if word else ''}cells do not fit their point "
                         "list", path)
    if len(conn) and (conn.min() < 0 or conn.max() >= n_points):
        out = int(np.flatnonzero((conn < 0) | (conn >= n_points))[0])
        who = f"a {word}" if word else f"cell {int(np.searchsorted(offsets, out, side='right') - 1)}"
        raise InputError(f"the {what} is corrupt: {who} refers to point {int(conn[out])} but the file has "
                         f"{n_points} points", path)
    # Deep copies (cheap beside the read): VTK then owns its memory outright.
    cells = vtk.vtkCellArray()
    cells.SetData(numpy_to_vtkIdTypeArray(np.ascontiguousarray(offsets, dtype=np.int64), deep=True),
                  numpy_to_vtkIdTypeArray(np.ascontiguousarray(conn, dtype=np.int64), deep=True))
    return cells


def _polydata(raw: RawMesh, points: np.ndarray, what: str, path: Path) -> pv.PolyData:
    """Build the PolyData from what the child read, checking the cells first (:func:`_cell_array`)."""
    n_points = len(points)
    poly = pv.PolyData()
    poly.points = points.astype(np.float64, copy=False)
    for kind, word, setter in (("polys", "polygon", poly.SetPolys), ("lines", "line", poly.SetLines),
                               ("verts", "vertex", poly.SetVerts), ("strips", "strip", poly.SetStrips)):
        if kind not in raw.cells:
            continue
        offsets, conn = raw.cells[kind]
        setter(_cell_array(offsets, conn, n_points, what, path, word=word))
    for where, arrays, attrs in (("point", raw.point_data, poly.GetPointData()),
                                 ("cell", raw.cell_data, poly.GetCellData())):
        size = n_points if where == "point" else poly.n_cells
        for name, values in arrays.items():
            if len(values) == size:  # VTK's readers keep what the header says; never attach a short array
                arr = numpy_to_vtk(np.ascontiguousarray(values), deep=True)
                arr.SetName(name)
                attrs.AddArray(arr)
        active = raw.active.get(where, {})
        for kind, setter in (("scalars", attrs.SetActiveScalars), ("vectors", attrs.SetActiveVectors),
                             ("normals", attrs.SetActiveNormals), ("tcoords", attrs.SetActiveTCoords)):
            if active.get(kind) in arrays:
                setter(active[kind])
    for name, values in raw.field_data.items():
        arr = numpy_to_vtk(np.ascontiguousarray(values), deep=True)
        arr.SetName(name)
        poly.GetFieldData().AddArray(arr)
    for name, values in raw.strings.items():
        if name == "SPACE":
            continue
        arr = vtk.vtkStringArray()
        arr.SetName(name)
        for value in values:
            arr.InsertNextValue(value)
        poly.GetFieldData().AddArray(arr)
    return poly


def load_mesh(path: str | Path) -> pv.PolyData:
    """Read a surface mesh from any file pyvista/VTK reads.

    Parameters
    ----------
    path : str or Path
        ``.vtk`` (legacy), ``.vtp``, ``.stl``, ``.obj``, ``.ply``, or another
        format pyvista reads that holds PolyData.

    Returns
    -------
    pyvista.PolyData
        The mesh as stored (not repaired), with float64 points.

    Raises
    ------
    InputError
        Naming the file: it is missing, unreadable or corrupt, not polygonal
        data, empty, has no polygons, or has NaN/infinite coordinates.
    """
    poly = read_polydata(path, "mesh file")
    if poly.GetNumberOfPolys() + poly.GetNumberOfStrips() == 0:
        raise InputError(f"the mesh file has no polygons, so it is not a surface "
                         f"({poly.GetNumberOfLines()} lines, {poly.GetNumberOfVerts()} vertices)", path)
    return poly


def read_space(path: str | Path) -> str | None:
    """The coordinate-system tag a file declares, as 3D Slicer reads it.

    Parameters
    ----------
    path : str or Path
        A legacy ``.vtk`` (``SPACE=XXX`` in its header, line 2), a ``.vtp``
        (a ``SPACE`` string field array), or an ``.stl``/``.ply``/``.obj``
        (``SPACE=XXX`` in its header or comments).

    Returns
    -------
    str or None
        ``"LPS"`` or ``"RAS"``, or None when the file declares neither (or
        cannot be read).
    """
    path = Path(path)
    suffix = path.suffix.lower()
    head = read_head(path, 4096)
    if head is None:
        return None
    if suffix == ".vtk":
        lines = head.split(b"\n")
        found = _SPACE_RE.search(lines[1]) if len(lines) > 1 else None
    elif suffix == ".vtp":
        # Read in the child like any other file: a corrupt .vtp must not crash us here either.
        try:
            tag = [] if check_declared(path) else READER.read(path).strings.get("SPACE", [])
        except ReadFailed:
            tag = []
        found = _SPACE_RE.search(f"SPACE={tag[0] if tag else ''}".encode())
    elif suffix == ".stl":
        found = _SPACE_RE.search(head[:80] if not head.startswith(b"solid") else head.split(b"\n")[0])
    elif suffix == ".ply":
        header = head.split(b"end_header")[0]
        found = next((m for line in header.split(b"\n") if line.startswith(b"comment")
                      for m in [_SPACE_RE.search(line)] if m), None)
    elif suffix == ".obj":
        found = next((m for line in head.split(b"\n") if line.startswith(b"#")
                      for m in [_SPACE_RE.search(line)] if m), None)
    else:
        found = None
    if found is None:
        return None
    value = found.group(1).decode().upper()
    return value if value in SPACES else None


def _cells(cell_array: vtk.vtkCellArray) -> tuple[np.ndarray, np.ndarray]:
    """Offsets and connectivity of a vtkCellArray as numpy arrays."""
    offsets = vtk_to_numpy(cell_array.GetOffsetsArray()).astype(np.int64)
    conn = vtk_to_numpy(cell_array.GetConnectivityArray()).astype(np.int64)
    return offsets, conn


def _chain(points: np.ndarray, offsets: np.ndarray, conn: np.ndarray, ring: bool, path) -> np.ndarray:
    """Order the edges of several line cells into one path (or ring)."""
    # Segments exported one by one often repeat their shared end points.
    scale = float(np.linalg.norm(np.ptp(points, axis=0)))
    tol = 1e-7 * max(scale, 1e-300)
    pairs = cKDTree(points).query_pairs(tol, output_type="ndarray")
    n = len(points)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n)) if len(pairs) \
        else coo_matrix((n, n))
    _, label = connected_components(graph, directed=False)

    # Edges: consecutive ids inside each cell.
    idx = np.arange(len(conn) - 1)
    inside = np.ones(len(conn) - 1, dtype=bool)
    inside[offsets[1:-1] - 1] = False  # pair straddling two cells
    a, b = label[conn[idx[inside]]], label[conn[idx[inside] + 1]]
    keep = a != b
    a, b = a[keep], b[keep]
    if len(a) == 0:
        raise InputError("the line cells have no length (all their points coincide)", path)
    first_edge = (a[0], b[0])
    und = np.unique(np.sort(np.stack([a, b], axis=1), axis=1), axis=0)
    nodes, und = np.unique(und, return_inverse=True)
    und = und.reshape(-1, 2)
    m = len(nodes)
    degree = np.bincount(und.ravel(), minlength=m)
    if degree.max() > 2:
        raise InputError(f"the line segments branch at {int((degree > 2).sum())} points; they do not form "
                         f"one chain", path)
    adj = coo_matrix((np.ones(len(und)), (und[:, 0], und[:, 1])), shape=(m, m))
    n_parts, _ = connected_components(adj, directed=False)
    if n_parts > 1:
        raise InputError(f"the line segments form {n_parts} separate pieces, not one chain", path)
    closed = bool((degree == 2).all())
    if closed and not ring:
        raise InputError("the line segments form a closed loop, not a path from start to end", path)
    neighbours = np.full((m, 2), -1, dtype=np.int64)
    fill = np.zeros(m, dtype=np.int64)
    for u, v in und:  # at most a few thousand edges
        neighbours[u, fill[u]] = v
        fill[u] += 1
        neighbours[v, fill[v]] = u
        fill[v] += 1
    if closed:  # walk the ring the way the file's first segment points
        order = [int(np.searchsorted(nodes, first_edge[0])), int(np.searchsorted(nodes, first_edge[1]))]
    else:
        start = int(np.flatnonzero(degree == 1)[0])
        order = [start, int(neighbours[start, 0])]
    while len(order) < m:
        here, prev = order[-1], order[-2]
        order.append(int(neighbours[here, 0] if neighbours[here, 0] != prev else neighbours[here, 1]))
    order = np.asarray(order)
    if not closed:
        where = {int(node): k for k, node in enumerate(order)}
        u, v = (int(np.searchsorted(nodes, e)) for e in first_edge)
        if where[u] > where[v]:  # keep the direction the file's first segment gives
            order = order[::-1]
    # One representative point per merged node: the first point with that label.
    rep = np.full(label.max() + 1, -1, dtype=np.int64)
    rep[label[::-1]] = np.arange(n)[::-1]
    return points[rep[nodes[order]]]


def load_polyline(path: str | Path, ring: bool = False) -> np.ndarray:
    """Read one ordered polyline: a guide fibre or an outline.

    The file may hold one polyline; or many line cells (typically 2-point
    segments, possibly each with its own copy of the shared points) that
    chain into one path; or bare points in order (vertex cells, or points
    with no cells); or, for a ring, one polygon. Consecutive duplicate
    points are dropped.

    Parameters
    ----------
    path : str or Path
    ring : bool
        The polyline is a closed ring (an outline): segments may close into a
        loop, and a last point repeating the first is dropped.

    Returns
    -------
    (k, 3) ndarray
        The points in order. For chained segments the direction is the one
        the file's first segment points in.

    Raises
    ------
    InputError
        Naming the file: unreadable, empty, NaN coordinates, a surface
        instead of a line, or segments that do not form one chain (they
        branch, fall into pieces, or close into a loop for a guide).
    """
    poly = read_polydata(path, "polyline file")
    # Finite but huge coordinates (a damaged file) overflow the length measures; their
    # warnings say nothing a user can act on, and would reach the terminal.
    with np.errstate(over="ignore", invalid="ignore"):
        return _polyline(poly, ring, Path(path))


def _polyline(poly: pv.PolyData, ring: bool, path: Path) -> np.ndarray:
    points = np.asarray(poly.points, dtype=float)
    if poly.GetNumberOfLines():
        offsets, conn = _cells(poly.GetLines())
        if poly.GetNumberOfLines() == 1:
            out = points[conn]
        else:
            out = _chain(points, offsets, conn, ring, path)
    elif ring and poly.GetNumberOfPolys() == 1 and not poly.GetNumberOfStrips():
        # An outline stored as one polygon face: its corners are the ring.
        _, conn = _cells(poly.GetPolys())
        out = points[conn]
    elif poly.GetNumberOfPolys() or poly.GetNumberOfStrips():
        raise InputError(f"the file holds a surface ({poly.GetNumberOfPolys()} polygons), not a polyline "
                         f"or points", path)
    elif poly.GetNumberOfVerts():
        _, conn = _cells(poly.GetVerts())
        out = points[conn]
    else:
        out = points
    return drop_repeats(out, ring=ring)



def polyline_polydata(points: np.ndarray) -> pv.PolyData:
    """One polyline cell through the points, in order.

    Parameters
    ----------
    points : (k, 3) array_like

    Returns
    -------
    pyvista.PolyData
        A ring is written open: its first point is not repeated at the end.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    lines = np.concatenate([[len(points)], np.arange(len(points))])
    return pv.PolyData(points, lines=lines)


def write_fibres(decomposition_or_polydata, path: str | Path, space: str | None = None,
                 batch: WriteBatch | None = None) -> Path:
    """Write the fibres as polylines with per-fibre cell data.

    Parameters
    ----------
    decomposition_or_polydata : Decomposition or pyvista.PolyData
        A decomposition (written through :meth:`Decomposition.to_polydata`)
        or polylines already built.
    path : str or Path
        ``.vtp``, or ``.vtk`` (legacy file version 4.2, binary).
    space : str, optional
        ``"LPS"`` or ``"RAS"``. Defaults to the decomposition's own ``space``
        (the inputs' tag), else ``"LPS"``: 3D Slicer reads untagged files as
        LPS, so untagged input must never come out tagged RAS.
    batch : WriteBatch, optional
        Rename into place with the batch's other files.

    Returns
    -------
    Path

    Raises
    ------
    ValueError
        For another extension or an unknown space.
    OSError
        Naming ``path`` (see :func:`write_polydata`).
    """
    path = Path(path)
    if path.suffix.lower() not in (".vtk", ".vtp"):
        raise ValueError(f"{path}: fibres are written as .vtk or .vtp, not {path.suffix or 'no extension'}")
    if isinstance(decomposition_or_polydata, Decomposition):
        poly = decomposition_or_polydata.to_polydata()
        space = space or decomposition_or_polydata.space
    else:
        poly = decomposition_or_polydata
    space = (space or "LPS").upper()
    if space not in SPACES:
        raise ValueError(f"space must be one of {', '.join(SPACES)}, got {space!r}")
    return write_polydata(path, poly, space=space, header="musclegui fibres", batch=batch)
