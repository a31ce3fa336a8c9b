"""The view's screen space: where world points show, what lies under a screen point, the labels' places.

Qt's widget coordinates (logical pixels, origin top-left) are not VTK's
display coordinates (device pixels, origin bottom-left). Picking tests only
the actors asked about (the tool's surface, the fibres), with a cell
locator kept per mesh. The guides' index labels are moved apart as each
frame starts (:func:`.declutter.place_labels`).
"""

from __future__ import annotations

import numpy as np

from musclegui.core.mesh.closest import cell_locator
from musclegui.logic.scene import MeshItem
from . import vtk_classes as vtk
from . import declutter


class Screen:
    """Display coordinates, picking and label placement for one plotter and its :class:`~.actors.ActorBuilder`."""

    def __init__(self, plotter, builder):
        self.plotter, self.builder = plotter, builder
        self.locators: dict[int, vtk.vtkAbstractCellLocator] = {}
        self._labels_placed = None       # (camera, size, labels) the guide labels were last placed for

    def world_to_display(self, points) -> np.ndarray:
        """VTK display coordinates (pixels, origin bottom-left) of world points."""
        pts = np.asarray(points, float).reshape(-1, 3)
        ren = self.plotter.renderer
        w, h = ren.GetSize()
        cam = ren.GetActiveCamera()
        m = cam.GetCompositeProjectionTransformMatrix(ren.GetTiledAspectRatio(), -1, 1)
        mat = np.array([[m.GetElement(i, j) for j in range(4)] for i in range(4)])
        hom = np.c_[pts, np.ones(len(pts))] @ mat.T
        ndc = hom[:, :3] / hom[:, 3:4]
        ox, oy = ren.GetOrigin()
        return np.column_stack([(ndc[:, 0] + 1) * w / 2 + ox, (ndc[:, 1] + 1) * h / 2 + oy])

    def _dpr(self) -> float:
        return float(self.plotter.devicePixelRatioF())

    def qt_to_display(self, x: float, y: float) -> tuple[float, float]:
        """Display coordinates of a point in the widget's Qt coordinates."""
        dpr = self._dpr()
        height = self.plotter.GetRenderWindow().GetSize()[1]
        return x * dpr, height - y * dpr - 1

    def display_to_qt(self, x: float, y: float) -> tuple[float, float]:
        """The widget's Qt coordinates of a point in display coordinates."""
        dpr = self._dpr()
        height = self.plotter.GetRenderWindow().GetSize()[1]
        return x / dpr, (height - 1 - y) / dpr

    def forget(self, uid: int) -> None:
        """Drop the cell locator of a mesh that went or changed shape."""
        self.locators.pop(uid, None)

    def _locator(self, item: MeshItem):
        loc = self.locators.get(item.uid)
        if loc is None:
            actor = self.builder.actors.get(item.uid, {}).get("mesh")
            if actor is None:
                return None
            data = actor.GetMapper().GetInput()
            if data is None or data.GetNumberOfCells() == 0:
                return None  # the mapper's pipeline has not run yet; the picker then tests every cell
            loc = cell_locator(data)
            self.locators[item.uid] = loc
        return loc

    def pick_surface(self, x: float, y: float, items) -> np.ndarray | None:
        """Exact point on the given mesh items under display (x, y).

        Only those items' actors can be hit, so guides, bones or fibres in
        front never catch a click meant for the muscle.
        """
        picker = vtk.vtkCellPicker()
        picker.SetTolerance(1e-6)
        picker.PickFromListOn()
        any_actor = False
        for it in items:
            actor = self.builder.actors.get(it.uid, {}).get("mesh")
            if actor is None or not actor.GetVisibility():
                continue
            picker.AddPickList(actor)
            loc = self._locator(it)
            if loc is not None:
                picker.AddLocator(loc)
            any_actor = True
        if not any_actor:
            return None
        if not picker.Pick(x, y, 0, self.plotter.renderer) or picker.GetCellId() < 0:
            return None
        return np.array(picker.GetPickPosition(), float)

    def pick_fibre(self, x: float, y: float) -> int | None:
        """Index of the result's fibre under display (x, y), or None."""
        actor = self.builder.fibre_actor()
        if actor is None or not actor.GetVisibility():
            return None
        picker = vtk.vtkCellPicker()
        picker.SetTolerance(0.004)
        picker.PickFromListOn()
        picker.AddPickList(actor)
        if not picker.Pick(x, y, 0, self.plotter.renderer) or picker.GetCellId() < 0:
            return None
        data = actor.GetMapper().GetInput()
        arr = data.GetCellData().GetArray("fibre")
        return int(arr.GetValue(picker.GetCellId())) if arr is not None else int(picker.GetCellId())

    def place_labels(self) -> None:
        """Offset the guides' index labels so that none covers another (called as each frame starts)."""
        labels = self.builder.guides.labels()
        cam = self.plotter.renderer.GetActiveCamera()
        key = (cam.GetMTime(), tuple(self.plotter.renderer.GetSize()),
               tuple((id(t), t.GetPosition(), tuple(n)) for t, n in labels))
        if key == self._labels_placed or not labels:
            self._labels_placed = key
            return
        anchors = self.world_to_display(np.array([t.GetPosition() for t, _ in labels]))
        ahead = self.world_to_display(np.array([n for _, n in labels]))[:, 0] - anchors[:, 0]
        for (text, _), offset in zip(labels, declutter.place_labels(anchors, ahead)):
            text.SetDisplayOffset(int(offset[0]), int(offset[1]))
        self._labels_placed = key
