"""The VTK classes the engine uses, each from its own module.

``import vtk`` loads every VTK library (a third of the command line's start,
issue 25; docs/performance.md, decision 181); the engine needs eight of them. Modules here write ``from . import
vtk_classes as vtk`` and keep calling ``vtk.vtkCellArray()``; a class the
engine starts to use is added below, under the module VTK puts it in.
"""

from vtkmodules.vtkCommonCore import (VTK_UNSIGNED_CHAR, reference, vtkDoubleArray, vtkIdList,  # noqa: F401
                                      vtkOutputWindow, vtkPoints, vtkStringArray, vtkStringOutputWindow)
from vtkmodules.vtkCommonDataModel import (vtkAbstractCellLocator, vtkCellArray, vtkDataObject,  # noqa: F401
                                           vtkGenericCell, vtkImageData, vtkPolyData, vtkStaticCellLocator)
from vtkmodules.vtkCommonExecutionModel import vtkAlgorithm  # noqa: F401
from vtkmodules.vtkFiltersCore import (vtkCleanPolyData, vtkClipPolyData, vtkContourFilter,  # noqa: F401
                                       vtkFlyingEdges3D, vtkImplicitPolyDataDistance, vtkQuadricDecimation,
                                       vtkStripper, vtkWindowedSincPolyDataFilter)
from vtkmodules.vtkFiltersGeneral import vtkDiscreteFlyingEdges3D  # noqa: F401
from vtkmodules.vtkImagingStencil import vtkImageStencil, vtkPolyDataToImageStencil  # noqa: F401
from vtkmodules.vtkIOImage import vtkNIFTIImageReader  # noqa: F401
from vtkmodules.vtkIOLegacy import vtkPolyDataWriter  # noqa: F401
from vtkmodules.vtkIOXML import (vtkXMLImageDataWriter, vtkXMLPolyDataWriter,  # noqa: F401
                                 vtkXMLUnstructuredGridWriter)
