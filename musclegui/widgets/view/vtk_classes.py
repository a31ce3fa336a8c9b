"""The VTK classes the window uses, each imported from its own module.

``import vtk`` loads every VTK library (about 0.4 s of the window's start, issue 25). The 3D view
needs these few; the rendering back end and its object factories (OpenGL, FreeType for text) are
loaded by pyvista's plotting module, which pyvistaqt imports before any of them is made.
"""

from vtkmodules.vtkCommonCore import VTK_COLOR_MODE_MAP_SCALARS, vtkPoints
from vtkmodules.vtkCommonDataModel import vtkAbstractCellLocator, vtkCellArray, vtkImageData, vtkPolyData
from vtkmodules.vtkRenderingCore import (vtkActor, vtkBillboardTextActor3D, vtkCellPicker, vtkPolyDataMapper,
                                         vtkPolyDataMapper2D, vtkProp, vtkRenderer, vtkTexture, vtkTexturedActor2D)

__all__ = ["VTK_COLOR_MODE_MAP_SCALARS", "vtkAbstractCellLocator", "vtkActor", "vtkBillboardTextActor3D",
           "vtkCellArray", "vtkCellPicker", "vtkImageData", "vtkPoints", "vtkPolyData", "vtkPolyDataMapper",
           "vtkPolyDataMapper2D", "vtkProp", "vtkRenderer", "vtkTexture", "vtkTexturedActor2D"]
