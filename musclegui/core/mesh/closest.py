"""Closest points on a triangle surface: VTK's cell locator, queried point by point."""

from __future__ import annotations

import numpy as np
import pyvista as pv
from musclegui.core import vtk_classes as vtk
from vtkmodules.util.numpy_support import numpy_to_vtk, vtk_to_numpy

__all__ = ["FEW_DISTANCES", "cell_locator", "closest_points", "implicit_distance", "surface_distances"]

#: Up to this many points a distance comes from a cell locator, one query a point: quicker than
#: setting up vtkImplicitPolyDataDistance (its own locator, cell links and normals, milliseconds),
#: which answers any number of points in one call, and the same distances to the bit.
FEW_DISTANCES = 500


def cell_locator(mesh: pv.PolyData, cells_per_bucket: int | None = None) -> vtk.vtkStaticCellLocator:
    """A built ``vtkStaticCellLocator`` over the cells of ``mesh`` (the mesh is not modified).

    Parameters
    ----------
    mesh : pyvista.PolyData
    cells_per_bucket : int, optional
        The locator's average number of cells per bucket (VTK's default, 10,
        when None). Fewer cells per bucket make more, smaller buckets: a line
        query then tests fewer cells in each bucket it passes.
    """
    locator = vtk.vtkStaticCellLocator()
    locator.SetDataSet(mesh)
    if cells_per_bucket is not None:
        locator.SetNumberOfCellsPerNode(int(cells_per_bucket))
    locator.BuildLocator()
    return locator


def closest_points(locator: vtk.vtkAbstractCellLocator, points) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The closest point on the located surface, its cell and its distance, for every point.

    A Python loop over VTK's locator: VTK has no vectorised closest-point
    query on cells (``vtkImplicitPolyDataDistance`` gives the distance only).
    Callers keep the point count small (outlines, anchors, a few flagged
    points). The generic cell makes the query safe on a locator shared
    between threads.

    Parameters
    ----------
    locator : vtk.vtkAbstractCellLocator
        Built, e.g. by :func:`cell_locator`.
    points : (N, 3) array_like

    Returns
    -------
    closest : (N, 3) float64 ndarray
    cells : (N,) int64 ndarray
        Id of the cell each closest point lies on.
    distances : (N,) float64 ndarray
    """
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    closest = np.empty_like(points)
    cells = np.empty(len(points), dtype=np.int64)
    dist2 = np.empty(len(points))
    c = [0.0, 0.0, 0.0]
    cell = vtk.vtkGenericCell()
    cell_id, sub_id, d2 = vtk.reference(0), vtk.reference(0), vtk.reference(0.0)
    for k, p in enumerate(points):
        locator.FindClosestPoint(p, c, cell, cell_id, sub_id, d2)
        closest[k] = c
        cells[k] = int(cell_id)
        dist2[k] = float(d2)
    return closest, cells, np.sqrt(dist2)


def implicit_distance(surface: pv.PolyData) -> vtk.vtkImplicitPolyDataDistance:
    """A ``vtkImplicitPolyDataDistance`` set up over ``surface``, for :func:`surface_distances` of many points.

    It keeps per-call state: one evaluation at a time (a caller that shares one
    between threads holds a lock around it).
    """
    implicit = vtk.vtkImplicitPolyDataDistance()
    implicit.SetInput(surface)
    return implicit


def surface_distances(surface: pv.PolyData, points, locator: vtk.vtkAbstractCellLocator | None = None,
                      implicit: vtk.vtkImplicitPolyDataDistance | None = None) -> np.ndarray:
    """Unsigned distance from each point to a surface (open or closed).

    Up to :data:`FEW_DISTANCES` points, from ``locator`` (built over
    ``surface`` when not given) one query a point; more in one call of
    ``implicit`` (set up over ``surface`` when not given).

    Parameters
    ----------
    surface : pyvista.PolyData
    points : (N, 3) array_like
    locator : vtk.vtkAbstractCellLocator, optional
        Built over ``surface``, for a caller that has one.
    implicit : vtk.vtkImplicitPolyDataDistance, optional
        :func:`implicit_distance` of ``surface``, for a caller that keeps one.

    Returns
    -------
    (N,) ndarray
    """
    points = np.ascontiguousarray(np.asarray(points, dtype=float).reshape(-1, 3))
    if not len(points):
        return np.zeros(0)
    if len(points) <= FEW_DISTANCES:
        return closest_points(locator if locator is not None else cell_locator(surface), points)[2]
    implicit = implicit if implicit is not None else implicit_distance(surface)
    values = vtk.vtkDoubleArray()
    implicit.FunctionValue(numpy_to_vtk(points, deep=True), values)
    return np.abs(vtk_to_numpy(values))
