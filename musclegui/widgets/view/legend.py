"""The fibres' category legend, painted once by Qt and drawn by VTK as one textured quad.

VTK's ``vtkLegendBoxActor`` draws every entry's text and swatch as actors of
their own at every frame: 3.5-5 ms of a ~23 ms frame on llvmpipe for the
seven rows of two_head's layers, frames that a live edit waits for. The
same legend as one texture costs ~0.1 ms (decision 145).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import vtk
from PySide6.QtCore import QRect, Qt
from PySide6.QtGui import QColor, QFont, QFontMetrics, QImage, QPainter
from vtkmodules.util.numpy_support import numpy_to_vtk

#: Box and text, as the colour bar has them: white on a dark, part-transparent box.
BACKGROUND = (26, 26, 31, 153)
TEXT = (255, 255, 255, 255)
#: Pixels: the font, a swatch's side, the padding inside the box, the gaps, the margin to the view's edges.
FONT_PX = 14
SWATCH = 14
PAD = 6
GAP = 6
MARGIN = 10


@dataclass(frozen=True)
class LegendContent:
    """What a category legend shows: a title, and one name and colour per category.

    ``colours`` are RGB in [0, 1], as the fibres' lookup table gives them.
    """

    title: str
    names: tuple[str, ...]
    colours: tuple[tuple[float, float, float], ...]


def legend_image(content: LegendContent) -> np.ndarray:
    """The legend as an RGBA image, rows from the top, ``(height, width, 4)`` uint8.

    The title on the first row, then a swatch and its name on each row; text
    is white whatever the colour, so a dark category stays readable.
    """
    font = QFont()
    font.setPixelSize(FONT_PX)
    bold = QFont(font)
    bold.setBold(True)
    metrics, bold_metrics = QFontMetrics(font), QFontMetrics(bold)
    row = max(metrics.height(), SWATCH) + 2
    names_w = max([metrics.horizontalAdvance(n) for n in content.names], default=0)
    width = PAD + max(bold_metrics.horizontalAdvance(content.title), SWATCH + GAP + names_w) + PAD
    height = PAD + row * (1 + len(content.names)) + PAD - 2
    image = QImage(width, height, QImage.Format_RGBA8888)
    image.fill(QColor(*BACKGROUND))
    painter = QPainter(image)
    try:
        painter.setRenderHint(QPainter.TextAntialiasing, True)
        painter.setPen(QColor(*TEXT))
        painter.setFont(bold)
        painter.drawText(QRect(PAD, PAD, width - 2 * PAD, row), Qt.AlignLeft | Qt.AlignVCenter, content.title)
        painter.setFont(font)
        for k, (name, rgb) in enumerate(zip(content.names, content.colours), start=1):
            top = PAD + k * row
            colour = QColor(*(int(round(255 * c)) for c in rgb))
            painter.fillRect(QRect(PAD, top + (row - SWATCH) // 2, SWATCH, SWATCH), colour)
            painter.drawText(QRect(PAD + SWATCH + GAP, top, width - 2 * PAD - SWATCH - GAP, row),
                             Qt.AlignLeft | Qt.AlignVCenter, name)
    finally:
        painter.end()
    ptr = image.constBits()
    rows = np.frombuffer(ptr, np.uint8, count=image.sizeInBytes()).reshape(height, image.bytesPerLine())
    return rows[:, :width * 4].reshape(height, width, 4).copy()


class SwatchLegend:
    """A category legend in the view's top right corner, a fixed number of pixels in size.

    Parameters
    ----------
    content : LegendContent
        What it shows; a legend is never changed, a new content gets a new legend.

    Attributes
    ----------
    actor : vtk.vtkTexturedActor2D
        Add it to the renderer to show the legend.
    image : numpy.ndarray
        The pixels drawn, rows from the top (:func:`legend_image`).
    """

    def __init__(self, content: LegendContent):
        self.content = content
        self.image = legend_image(content)
        h, w = self.image.shape[:2]
        data = vtk.vtkImageData()
        data.SetDimensions(w, h, 1)
        pixels = numpy_to_vtk(self.image[::-1].reshape(-1, 4), deep=1)   # VTK's rows start at the bottom
        pixels.SetName("rgba")
        data.GetPointData().SetScalars(pixels)
        texture = vtk.vtkTexture()
        texture.SetInputData(data)
        texture.SetColorModeToDirectScalars()
        texture.InterpolateOff()     # one texel per pixel: sharp text
        # The quad hangs from the viewport's top right corner, MARGIN pixels in, so that it
        # keeps its place and size when the view is resized.
        points = vtk.vtkPoints()
        x0, y0 = -w - MARGIN, -h - MARGIN
        for x, y in ((x0, y0), (x0 + w, y0), (x0 + w, y0 + h), (x0, y0 + h)):
            points.InsertNextPoint(x, y, 0.0)
        quad = vtk.vtkPolyData()
        quad.SetPoints(points)
        cells = vtk.vtkCellArray()
        cells.InsertNextCell(4, [0, 1, 2, 3])
        quad.SetPolys(cells)
        coords = numpy_to_vtk(np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32), deep=1)
        coords.SetName("tcoords")
        quad.GetPointData().SetTCoords(coords)
        mapper = vtk.vtkPolyDataMapper2D()
        mapper.SetInputData(quad)
        self.actor = vtk.vtkTexturedActor2D()
        self.actor.SetMapper(mapper)
        self.actor.SetTexture(texture)
        self.actor.GetPositionCoordinate().SetCoordinateSystemToNormalizedViewport()
        self.actor.GetPositionCoordinate().SetValue(1.0, 1.0)
        self.actor.SetPickable(False)

    def rect(self, viewport_size: tuple[int, int]) -> tuple[int, int, int, int]:
        """``(x, y, width, height)`` in display pixels, y from the bottom, in a viewport of that size."""
        h, w = self.image.shape[:2]
        return viewport_size[0] - MARGIN - w, viewport_size[1] - MARGIN - h, w, h
