"""The fibres' legend and colour bar, painted once by Qt and drawn by VTK as one textured quad.

VTK's ``vtkLegendBoxActor`` and ``vtkScalarBarActor`` draw every text and
swatch as actors of their own at every frame, a sixth or more of a frame on
llvmpipe for two_head's layers, frames that a live edit waits for. The same
picture as one texture costs next to nothing (decision 145; measured in
docs/performance.md).
Both hang from the view's top right corner at a fixed size in pixels, so
they neither shrink nor move when the window is resized.
"""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
from . import vtk_classes as vtk
from PySide6.QtCore import QRect, Qt
from PySide6.QtGui import QColor, QFont, QFontMetrics, QImage, QPainter
from vtkmodules.util.numpy_support import numpy_to_vtk, vtk_to_numpy

#: Box and text: white on a dark, part-transparent box, readable over the dark view and a bone alike.
BACKGROUND = (26, 26, 31, 153)
TEXT = (255, 255, 255, 255)
#: Pixels: the fonts, a swatch's side, the padding inside the box, the gaps, the margin to the view's edges.
FONT_PX = 14
LABEL_PX = 12
SWATCH = 14
PAD = 6
GAP = 6
MARGIN = 10
#: Pixels: the colour bar's colours, and how many values are written beside them.
BAR_WIDTH = 18
BAR_HEIGHT = 200
BAR_LABELS = 5


@dataclass(frozen=True)
class LegendContent:
    """What a category legend shows: a title, and one name and colour per category.

    ``colours`` are RGB in [0, 1], as the fibres' lookup table gives them.
    """

    title: str
    names: tuple[str, ...]
    colours: tuple[tuple[float, float, float], ...]


@dataclass(frozen=True)
class ColourBarContent:
    """What a colour bar shows: a title, the value range, and the colours from ``lo`` up to ``hi``.

    ``colours`` are RGB in [0, 1], one per pixel row of the bar from the bottom
    (:data:`BAR_HEIGHT` of them), as the fibres' lookup table gives them.
    """

    title: str
    lo: float
    hi: float
    colours: tuple[tuple[float, float, float], ...]

    def labels(self) -> list[tuple[float, str]]:
        """The values written beside the bar, with their text, from ``lo`` to ``hi``."""
        return [(v, f"{v:.0f}") for v in np.linspace(self.lo, self.hi, BAR_LABELS)]


def _fonts():
    font = QFont()
    font.setPixelSize(FONT_PX)
    bold = QFont(font)
    bold.setBold(True)
    small = QFont(font)
    small.setPixelSize(LABEL_PX)
    return font, bold, small


def _pixels(image: QImage) -> np.ndarray:
    """An RGBA8888 QImage as a ``(height, width, 4)`` uint8 array, rows from the top."""
    w, h = image.width(), image.height()
    rows = np.frombuffer(image.constBits(), np.uint8, count=image.sizeInBytes()).reshape(h, image.bytesPerLine())
    return rows[:, :w * 4].reshape(h, w, 4).copy()


def _qcolour(rgb) -> QColor:
    return QColor(*(int(round(255 * c)) for c in rgb))


@contextmanager
def _boxed(width: int, height: int, title: str, title_height: int):
    """A painter on a new picture of that size: the dark box, the title in bold at its top left, white pen."""
    image = QImage(width, height, QImage.Format_RGBA8888)
    image.fill(QColor(*BACKGROUND))
    painter = QPainter(image)
    try:
        painter.setPen(QColor(*TEXT))
        painter.setFont(_fonts()[1])
        painter.drawText(QRect(PAD, PAD, width - 2 * PAD, title_height), Qt.AlignLeft | Qt.AlignVCenter, title)
        yield painter, image
    finally:
        painter.end()


def legend_image(content: LegendContent) -> np.ndarray:
    """The legend as an RGBA image, rows from the top, ``(height, width, 4)`` uint8.

    The title on the first row, then a swatch and its name on each row; text
    is white whatever the colour, so a dark category stays readable.
    """
    font, bold, _ = _fonts()
    metrics, bold_metrics = QFontMetrics(font), QFontMetrics(bold)
    row = max(metrics.height(), SWATCH) + 2
    names_w = max([metrics.horizontalAdvance(n) for n in content.names], default=0)
    width = PAD + max(bold_metrics.horizontalAdvance(content.title), SWATCH + GAP + names_w) + PAD
    height = PAD + row * (1 + len(content.names)) + PAD - 2
    with _boxed(width, height, content.title, row) as (painter, image):
        painter.setFont(font)
        for k, (name, rgb) in enumerate(zip(content.names, content.colours), start=1):
            top = PAD + k * row
            painter.fillRect(QRect(PAD, top + (row - SWATCH) // 2, SWATCH, SWATCH), _qcolour(rgb))
            painter.drawText(QRect(PAD + SWATCH + GAP, top, width - 2 * PAD - SWATCH - GAP, row),
                             Qt.AlignLeft | Qt.AlignVCenter, name)
    return _pixels(image)


def colour_bar_layout(content: ColourBarContent) -> tuple[int, int, QRect]:
    """Width, height and the rectangle of the colours (Qt's y down) of :func:`colour_bar_image`."""
    _, bold, small = _fonts()
    bold_metrics, small_metrics = QFontMetrics(bold), QFontMetrics(small)
    labels_w = max(small_metrics.horizontalAdvance(t) for _, t in content.labels())
    title_h = bold_metrics.height() + GAP
    half_label = small_metrics.height() // 2 + 1    # the end labels, centred on the bar's ends, stay inside
    bar = QRect(PAD, PAD + title_h + half_label, BAR_WIDTH, BAR_HEIGHT)
    width = PAD + max(bold_metrics.horizontalAdvance(content.title), BAR_WIDTH + GAP + labels_w) + PAD
    height = bar.bottom() + 1 + half_label + PAD
    return width, height, bar


def colour_bar_image(content: ColourBarContent) -> np.ndarray:
    """The colour bar as an RGBA image, rows from the top: title, then the colours with their values beside."""
    _, bold, small = _fonts()
    width, height, bar = colour_bar_layout(content)
    with _boxed(width, height, content.title, QFontMetrics(bold).height()) as (painter, image):
        n = len(content.colours)
        for k, rgb in enumerate(content.colours):       # k = 0 is the bottom row, the lowest value
            painter.fillRect(QRect(bar.left(), bar.bottom() - k * bar.height() // n, bar.width(),
                                   max(bar.height() // n, 1)), _qcolour(rgb))
        painter.setFont(small)
        h = QFontMetrics(small).height()
        span = content.hi - content.lo
        for value, text in content.labels():
            share = (value - content.lo) / span if span > 0 else 0.0
            y = int(round(bar.bottom() - share * (bar.height() - 1)))
            painter.drawText(QRect(bar.right() + 1 + GAP, y - h // 2, width, h), Qt.AlignLeft | Qt.AlignVCenter, text)
    return _pixels(image)


class _CornerPicture:
    """A picture of ``content`` drawn 1:1 in the view's top right corner, :data:`MARGIN` pixels in.

    A subclass names the function that paints its content (``paint``); a
    picture is never changed, a new content gets a new picture.

    Attributes
    ----------
    content
        What it shows.
    actor : vtk.vtkTexturedActor2D
        Add it to the renderer to show the picture.
    image : numpy.ndarray
        The pixels drawn, RGBA rows from the top.
    """

    paint = None

    def __init__(self, content):
        self.content = content
        self.image = image = type(self).paint(content)
        h, w = image.shape[:2]
        data = vtk.vtkImageData()
        data.SetDimensions(w, h, 1)
        pixels = numpy_to_vtk(image[::-1].reshape(-1, 4), deep=1)   # VTK's rows start at the bottom
        pixels.SetName("rgba")
        data.GetPointData().SetScalars(pixels)
        texture = vtk.vtkTexture()
        texture.SetInputData(data)
        texture.SetColorModeToDirectScalars()
        texture.InterpolateOff()     # one texel per pixel: sharp text
        # The quad hangs from the viewport's top right corner, so that it keeps its place and
        # size when the view is resized.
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


class SwatchLegend(_CornerPicture):
    """A category legend (:func:`legend_image`) of a :class:`LegendContent`."""

    paint = staticmethod(legend_image)


class ColourBar(_CornerPicture):
    """A colour bar with its values (:func:`colour_bar_image`) of a :class:`ColourBarContent`."""

    paint = staticmethod(colour_bar_image)

    def bar_rect(self, viewport_size: tuple[int, int]) -> tuple[int, int, int, int]:
        """``(x, y, width, height)`` of the colours alone, in display pixels, y from the bottom."""
        x, y, _, h = self.rect(viewport_size)
        _, _, bar = colour_bar_layout(self.content)
        return x + bar.left(), y + h - 1 - bar.bottom(), bar.width(), bar.height()


def colour_bar_content(title: str, lut, lo: float, hi: float) -> ColourBarContent:
    """The colours of ``lut`` (a VTK lookup table) at every pixel row of a bar from ``lo`` to ``hi``."""
    values = numpy_to_vtk(np.linspace(lo, hi, BAR_HEIGHT), deep=1)
    rgba = vtk_to_numpy(lut.MapScalars(values, vtk.VTK_COLOR_MODE_MAP_SCALARS, -1))
    colours = tuple(tuple(float(c) / 255.0 for c in row[:3]) for row in rgba)
    return ColourBarContent(title, float(lo), float(hi), colours)
