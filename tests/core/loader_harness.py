"""Run musclegui's loaders on request, in a process of its own (for the fuzz test).

Reads one JSON request per line on stdin (``{"path": ..., "loader": "mesh"|"line"|"ring"}``) and answers
one JSON line on stdout: ``{"outcome": "loaded"|"error"|"bug", ...}``. A loaded result is checked here
(finite float64 points, every cell inside the points); a crash of this process is the fuzz test's failure.
"""

from __future__ import annotations

import hashlib
import json
import sys

import numpy as np


def check_mesh(mesh) -> str:
    points = np.asarray(mesh.points)
    if points.dtype != np.float64 or points.ndim != 2 or points.shape[1] != 3 or len(points) == 0:
        return f"points are {points.dtype} {points.shape}"
    if not np.isfinite(points).all():
        return "non-finite points"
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
