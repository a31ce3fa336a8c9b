"""Patient coordinate systems: musclegui works in LPS, as 3D Slicer's files do.

The rule (README, "Coordinate systems"): a mesh without a ``SPACE`` tag is
LPS, a file tagged ``SPACE=RAS`` and a markup whose ``coordinateSystem`` is
RAS are converted to LPS on loading, and output is LPS with the tag.

LPS and RAS differ by a half turn about the superior axis, ``diag(-1, -1, 1)``:
a rotation (determinant +1), so a converted surface keeps its winding and its
outward normals.
"""

from __future__ import annotations

import numpy as np
import pyvista as pv

#: The one internal coordinate system.
LPS = "LPS"
RAS = "RAS"
#: Coordinate-system names 3D Slicer writes.
SPACES = (LPS, RAS)

#: RAS -> LPS (its own inverse).
RAS_TO_LPS = np.diag([-1.0, -1.0, 1.0])


def normalise_space(space: str | None, default: str = LPS) -> str:
    """``"LPS"`` or ``"RAS"`` for a tag as found in a file (None -> ``default``).

    Raises
    ------
    ValueError
        For any other name.
    """
    if space is None or space == "":
        return default
    name = str(space).strip().upper()
    if name not in SPACES:
        raise ValueError(f"unknown coordinate system {space!r} (expected LPS or RAS)")
    return name


def points_to_lps(points, space: str | None) -> np.ndarray:
    """Points given in ``space`` (None means LPS), as a new (k, 3) float array in LPS."""
    out = np.array(points, dtype=float, copy=True).reshape(-1, 3)
    if normalise_space(space) == RAS:
        out[:, :2] *= -1.0
    return out


def points_from_lps(points, space: str) -> np.ndarray:
    """LPS points expressed in ``space``, as a new (k, 3) float array."""
    # The conversion is its own inverse.
    return points_to_lps(points, space)


def mesh_to_lps(mesh: pv.DataSet, space: str | None) -> pv.DataSet:
    """A mesh given in ``space`` (None means LPS), in LPS.

    Returns ``mesh`` itself when nothing changes, else a copy with converted
    points and ``Normals`` arrays (other vector arrays are left as they are:
    the readers give none that the engine uses).
    """
    if normalise_space(space) == LPS:
        return mesh
    out = mesh.copy(deep=True)
    out.points = points_to_lps(mesh.points, RAS)
    for data in (out.point_data, out.cell_data):
        if "Normals" in data.keys() and np.asarray(data["Normals"]).shape[-1:] == (3,):
            data["Normals"] = points_to_lps(data["Normals"], RAS)
    return out
