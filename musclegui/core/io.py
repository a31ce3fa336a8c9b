"""Reading and writing meshes, polylines and case folders."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pyvista as pv
import vtk


def write_polydata(path: str | Path, poly: pv.PolyData, space: str | None = "LPS",
                   header: str = "musclegui") -> Path:
    """Write a PolyData atomically, choosing the format by extension.

    Parameters
    ----------
    path : str or Path
        Target file. ``.vtk`` is written as legacy VTK file version 4.2
        (binary), so that older readers and 3D Slicer open it; any other
        extension goes through pyvista (``.vtp``, ``.stl``, ``.ply``, ``.obj``).
    poly : pyvista.PolyData
        The data to write.
    space : str or None
        Coordinate-system tag (``"LPS"`` or ``"RAS"``) put in the legacy
        header as ``SPACE=...``, which 3D Slicer reads. ``None`` writes no tag.
    header : str
        Start of the legacy header line.

    Returns
    -------
    Path
        The path written.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    # Write next to the target, then rename: a crash never leaves half a file.
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}-", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    try:
        if path.suffix.lower() == ".vtk":
            writer = vtk.vtkPolyDataWriter()
            writer.SetFileName(tmp)
            writer.SetInputData(poly)
            writer.SetFileVersion(42)
            writer.SetFileTypeToBinary()
            writer.SetHeader(f"{header} SPACE={space}" if space else header)
            if not writer.Write():
                raise OSError(f"{path}: VTK could not write the file")
        else:
            poly.save(tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path
