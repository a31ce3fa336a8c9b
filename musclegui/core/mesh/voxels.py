"""Which points of a regular grid lie inside a closed surface (VTK's scan-line voxeliser)."""

from __future__ import annotations

import numpy as np
import pyvista as pv

__all__ = ["inside_voxels"]


def inside_voxels(surface: pv.PolyData, origin, dims, step: float) -> np.ndarray:
    """Mask of the grid points ``origin + step * (i, j, k)`` that lie inside a closed surface.

    VTK's ``vtkPolyDataToImageStencil`` is made for a regular grid: the whole
    2 mm box grid took 0.24 s with it against 1.3 s with
    ``vtkSelectEnclosedPoints``' ray casting per point (benchmarks/interop.py).

    Parameters
    ----------
    surface : pyvista.PolyData
        Closed surface; polygons are triangulated first (on a copy).
    origin : (3,) array_like
        Position of grid point (0, 0, 0).
    dims : (3,) array_like of int
        Number of grid points along x, y and z.
    step : float
        Grid spacing, the same along every axis.

    Returns
    -------
    (nx, ny, nz) bool ndarray
        ``mask[i, j, k]`` is True for a point inside. ``mask.ravel(order="F")``
        is in pyvista's point order (x fastest).
    """
    from musclegui.core import vtk_classes as vtk
    from vtkmodules.util.numpy_support import vtk_to_numpy

    dims = tuple(int(d) for d in dims)
    image = vtk.vtkImageData()
    image.SetDimensions(*dims)
    image.SetSpacing(step, step, step)
    image.SetOrigin(*origin)
    image.AllocateScalars(vtk.VTK_UNSIGNED_CHAR, 1)
    image.GetPointData().GetScalars().Fill(1)
    stencil = vtk.vtkPolyDataToImageStencil()
    stencil.SetInputData(surface.triangulate())
    stencil.SetOutputOrigin(*origin)
    stencil.SetOutputSpacing(step, step, step)
    stencil.SetOutputWholeExtent(image.GetExtent())
    cut = vtk.vtkImageStencil()
    cut.SetInputData(image)
    cut.SetStencilConnection(stencil.GetOutputPort())
    cut.SetBackgroundValue(0)
    cut.Update()
    flat = vtk_to_numpy(cut.GetOutput().GetPointData().GetScalars()).astype(bool)
    # VTK stores x fastest: the flat array is the (nz, ny, nx) C-order block.
    return flat.reshape(dims[::-1]).transpose(2, 1, 0)
