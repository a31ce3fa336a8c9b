"""Surfaces of voxel images with VTK: flying-edges contouring and windowed-sinc smoothing.

One configuration of both filters serves the label maps
(:mod:`musclegui.core.io.segmentation`) and the implicit sample shapes
(:mod:`musclegui.samples.geometry`).
"""

from __future__ import annotations

from musclegui.core import vtk_classes as vtk

__all__ = ["contour", "sinc_smooth"]


def contour(image: vtk.vtkImageData, value: float, discrete: bool = False) -> vtk.vtkPolyData:
    """The isosurface ``value`` of an image, without normals, gradients or scalars.

    Parameters
    ----------
    image : vtk.vtkImageData
    value : float
    discrete : bool
        A label image: ``vtkDiscreteFlyingEdges3D`` (the surface of the
        voxels equal to ``value``) instead of ``vtkFlyingEdges3D``
        (interpolated level set).

    Returns
    -------
    vtk.vtkPolyData
    """
    surf = vtk.vtkDiscreteFlyingEdges3D() if discrete else vtk.vtkFlyingEdges3D()
    surf.SetInputData(image)
    surf.SetValue(0, value)
    surf.ComputeNormalsOff()
    surf.ComputeGradientsOff()
    surf.ComputeScalarsOff()
    surf.Update()
    return surf.GetOutput()


def sinc_smooth(poly: vtk.vtkPolyData, iterations: int, pass_band: float) -> vtk.vtkPolyData:
    """Windowed-sinc smoothing that keeps boundaries and sharp edges free and works on non-manifold meshes.

    Parameters
    ----------
    poly : vtk.vtkPolyData
        Not modified.
    iterations : int
    pass_band : float
        Lower is smoother (Slicer's factor ``f`` is ``10 ** (-4 f)``).

    Returns
    -------
    vtk.vtkPolyData
    """
    sinc = vtk.vtkWindowedSincPolyDataFilter()
    sinc.SetInputData(poly)
    sinc.SetNumberOfIterations(iterations)
    sinc.SetPassBand(pass_band)
    sinc.BoundarySmoothingOff()
    sinc.FeatureEdgeSmoothingOff()
    sinc.NonManifoldSmoothingOn()
    sinc.NormalizeCoordinatesOn()
    sinc.Update()
    return sinc.GetOutput()
