"""Run musclegui's loaders on request, in a process of its own (for the fuzz tests).

Reads one JSON request per line on stdin (``{"path": ..., "loader": "mesh"|"line"|"ring"|"volume"|
"segmentation"}``) and answers one JSON line on stdout: ``{"outcome": "loaded"|"error"|"bug", ...}``. A
loaded result is checked here (finite float64 points, every cell inside the points; for a volume mesh
each cell's point count that of its type; for a segmentation closed triangle surfaces that wind
outward); a crash of this process is the fuzz test's failure.
"""

from __future__ import annotations

import hashlib
import json
import sys

import numpy as np


def check_points(points) -> str:
    """What is wrong with a reader's points (float64, (n, 3), n > 0, finite), or ``""``."""
    if points.dtype != np.float64 or points.ndim != 2 or points.shape[1] != 3 or len(points) == 0:
        return f"points are {points.dtype} {points.shape}"
    if not np.isfinite(points).all():
        return "non-finite points"
    return ""


def check_mesh(mesh) -> str:
    points = np.asarray(mesh.points)
    if check_points(points):
        return check_points(points)
    if mesh.GetNumberOfPolys() + mesh.GetNumberOfStrips() == 0:
        return "a mesh without polygons"
    from vtk.util.numpy_support import vtk_to_numpy
    for cells in (mesh.GetPolys(), mesh.GetStrips(), mesh.GetLines(), mesh.GetVerts()):
        conn = vtk_to_numpy(cells.GetConnectivityArray())
        offsets = vtk_to_numpy(cells.GetOffsetsArray())
        if len(conn) and (conn.min() < 0 or conn.max() >= len(points)):
            return "a cell refers to a point the mesh does not have"
        if len(offsets) and (offsets[0] != 0 or offsets[-1] != len(conn) or np.any(np.diff(offsets) < 0)):
            return "offsets do not fit the connectivity"
    return ""


def check_line(line) -> str:
    if not isinstance(line, np.ndarray) or line.ndim != 2 or line.shape[1] != 3 or len(line) == 0:
        return f"a polyline of shape {getattr(line, 'shape', None)}"
    if not np.isfinite(line).all():
        return "non-finite points"
    return ""


def check_grid(grid) -> str:
    """What is wrong with a volume mesh :func:`~musclegui.core.io.mesh_files.read_unstructured_grid` gave, or ``""``."""
    from vtk.util.numpy_support import vtk_to_numpy

    from musclegui.core.io.mesh_files import CELL_POINTS
    points = np.asarray(grid.points)
    if check_points(points):
        return check_points(points)
    types = np.asarray(grid.celltypes)
    offsets = vtk_to_numpy(grid.GetCells().GetOffsetsArray())
    conn = vtk_to_numpy(grid.GetCells().GetConnectivityArray())
    if grid.n_cells == 0 or len(types) != grid.n_cells or len(offsets) != grid.n_cells + 1:
        return f"{grid.n_cells} cells, {len(types)} types and {len(offsets)} offsets"
    if offsets[0] != 0 or offsets[-1] != len(conn) or np.any(np.diff(offsets) < 0):
        return "offsets do not fit the connectivity"
    if conn.min() < 0 or conn.max() >= len(points):
        return "a cell refers to a point the mesh does not have"
    if any(int(t) not in CELL_POINTS for t in np.unique(types)):
        return f"cell types {sorted(set(types.tolist()) - set(CELL_POINTS))} that a volume mesh may not hold"
    if np.any(np.diff(offsets) != np.array([CELL_POINTS[int(t)] for t in types])):
        return "a cell lists another number of points than its type has"
    for where, size in ((grid.point_data, len(points)), (grid.cell_data, grid.n_cells)):
        if any(len(where[name]) != size for name in where.keys()):
            return "a data array of another length than its points or cells"
    return ""


def check_surfaces(surfaces) -> str:
    """What is wrong with the surfaces :func:`~musclegui.core.io.segmentation.load_segmentation` gave, or ``""``."""
    import pyvista as pv

    from musclegui.core.mesh.meshdata import signed_volume
    if not isinstance(surfaces, dict) or not surfaces:
        return f"{type(surfaces).__name__} of {len(surfaces) if hasattr(surfaces, '__len__') else '?'} surfaces"
    for key, surface in surfaces.items():
        if not isinstance(key, (int, str, tuple)):
            return f"label {key!r}"
        if not isinstance(surface, pv.PolyData) or surface.n_points == 0:
            return f"label {key!r}: {type(surface).__name__} of {getattr(surface, 'n_points', 0)} points"
        points = np.asarray(surface.points, dtype=float)
        if not np.isfinite(points).all():
            return f"label {key!r}: non-finite points"
        if surface.n_lines or surface.n_verts or surface.GetNumberOfStrips():
            return f"label {key!r}: lines, vertices or strips besides triangles"
        faces = np.asarray(surface.faces)
        if len(faces) == 0 or len(faces) % 4 or np.any(faces.reshape(-1, 4)[:, 0] != 3):
            return f"label {key!r}: faces that are not triangles"
        tri = faces.reshape(-1, 4)[:, 1:]
        if tri.min() < 0 or tri.max() >= len(points):
            return f"label {key!r}: a triangle refers to a point the surface does not have"
        if surface.n_open_edges:
            return f"label {key!r}: {surface.n_open_edges} open edges, not a closed surface"
        if [len(surface.field_data.get(k, ())) for k in ("label_value", "layer")] != [1, 1]:
            return f"label {key!r}: no label_value and layer field arrays"
        if int(surface.field_data["label_value"][0]) == 0:
            return f"label {key!r}: a surface of the background (label 0)"
        if signed_volume(points, tri) < 0:
            return f"label {key!r}: triangles wind inward"
    return ""


def main() -> None:
    from musclegui.core.errors import InputError
    from musclegui.core.io.mesh_files import load_mesh, load_polyline
    for request in sys.stdin:
        req = json.loads(request)
        path, loader = req["path"], req["loader"]
        try:
            if loader == "mesh":
                result = load_mesh(path)
                problem, size = check_mesh(result), [int(result.n_points), int(result.n_cells)]
                content = [np.asarray(result.points), np.asarray(result.faces)]
            elif loader == "volume":
                from musclegui.core.io.mesh_files import read_unstructured_grid
                result = read_unstructured_grid(path)
                problem, size = check_grid(result), [int(result.n_points), int(result.n_cells)]
                content = [np.asarray(result.points), np.asarray(result.cell_connectivity),
                           np.asarray(result.celltypes)]
            elif loader == "segmentation":
                from musclegui.core.io.segmentation import load_segmentation
                result = load_segmentation(path)
                problem = check_surfaces(result)
                size = [] if problem else [int(s.n_points) for s in result.values()]
                content = [] if problem else [np.frombuffer(repr(sorted(map(repr, result))).encode(), np.uint8),
                                              *(np.asarray(a) for s in result.values() for a in (s.points, s.faces))]
            else:
                result = load_polyline(path, ring=loader == "ring")
                problem, size = check_line(result), [int(len(result))]
                content = [result]
            digest = hashlib.sha256(b"".join(np.ascontiguousarray(a).tobytes() for a in content)).hexdigest()
            answer = {"outcome": "bug" if problem else "loaded", "problem": problem, "size": size, "digest": digest}
        except InputError as exc:
            text = str(exc)
            answer = {"outcome": "error", "message": text, "path": str(exc.path)}
        except Exception as exc:  # noqa: BLE001 - any other exception is what the test looks for
            answer = {"outcome": "bug", "problem": f"{type(exc).__name__}: {exc}"}
        print(json.dumps(answer), flush=True)


if __name__ == "__main__":
    main()
