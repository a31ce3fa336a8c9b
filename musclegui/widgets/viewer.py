"""The 3D view: renders the scene, owns every actor, turns Qt mouse events into tool events.

All rendering happens here and only on the main thread. Mouse events are
taken from the QtInteractor widget by a Qt event filter *before* VTK sees
them: the active tool decides whether the camera may see an event (a click)
or not (dragging a point).
"""

from __future__ import annotations

import time

import numpy as np
import pyvista as pv
import vtk
from PySide6.QtCore import QElapsedTimer, QEvent, QObject, Qt, QTimer, Signal
from pyvistaqt import QtInteractor

from musclegui.core.angles import to_degrees
from musclegui.core.model import GROUPS

from .scene import GuideItem, MeshItem, OutlineItem, ResultItem, Scene
from .tools.points import LEFT, MIDDLE, RIGHT

#: What the fibres can be coloured by: label -> (cell array, scalar-bar title, categorical).
COLOUR_BY = {
    "Layer": ("layer", "Layer", True),
    "Group": ("group", "Group", True),
    "Bend angle": ("bend", "Bend (°)", False),
    "Start area": ("start_area", "Start area", True),
    "End area": ("end_area", "End area", True),
}


def _polyline(points: np.ndarray, closed: bool = False) -> pv.PolyData:
    pts = np.asarray(points, float)
    n = len(pts)
    if n == 0:
        return pv.PolyData()
    if n == 1:
        return pv.PolyData(pts)
    ids = list(range(n)) + ([0] if closed and n > 2 else [])
    return pv.PolyData(pts, lines=np.array([len(ids)] + ids))


def _segments(a: np.ndarray, b: np.ndarray) -> pv.PolyData:
    """Line segments a[i] -> b[i]."""
    n = len(a)
    if n == 0:
        return pv.PolyData()
    pts = np.empty((2 * n, 3))
    pts[0::2], pts[1::2] = a, b
    lines = np.column_stack([np.full(n, 2), np.arange(0, 2 * n, 2), np.arange(1, 2 * n, 2)]).ravel()
    return pv.PolyData(pts, lines=lines)


def _many_polylines(lines: list[np.ndarray]) -> pv.PolyData:
    lines = [np.asarray(l, float) for l in lines if len(l) >= 2]
    if not lines:
        return pv.PolyData()
    pts = np.concatenate(lines)
    cells, start = [], 0
    for l in lines:
        cells.append(np.concatenate([[len(l)], np.arange(start, start + len(l))]))
        start += len(l)
    return pv.PolyData(pts, lines=np.concatenate(cells))


class ResultOptions:
    """How the decomposition is shown (set by the inspection panel)."""

    def __init__(self):
        self.colour_by = "Layer"
        self.layers: set | None = None      # visible layer indices of inner fibres; None = all
        self.show_top = self.show_bottom = self.show_sides = True
        self.show_top_grid = False
        self.show_normals = False
        self.show_attachment_points = False
        self.show_splits = True
        self.highlight_exceeding = True
        self.line_width = 2.0


class Viewer(QObject):
    """Renders a :class:`Scene` in a pyvistaqt ``QtInteractor``.

    Signals
    -------
    hovered(object)
        World point under the cursor ((3,) ndarray) or None.
    fibrePicked(int)
        Index of the fibre the user clicked on (no tool active).
    """

    hovered = Signal(object)
    fibrePicked = Signal(int)
    filesDropped = Signal(list)

    def __init__(self, scene: Scene, parent=None):
        super().__init__(parent)
        self.scene = scene
        self.plotter = QtInteractor(parent, auto_update=False)
        self.plotter.set_background("#26282c", top="#4a5060")
        self.plotter.iren.clear_key_event_callbacks()
        self.plotter.add_axes()
        self.actors: dict[int, dict[str, vtk.vtkProp]] = {}
        self.locators: dict[int, vtk.vtkAbstractCellLocator] = {}
        self.options = ResultOptions()
        self.tool = None                 # active PointTool or None
        self.tool_surface: MeshItem | None = None
        self._problems: dict[int, list[int | None]] = {}
        self._press_pos = None
        self._hover_clock = QElapsedTimer()
        self._hover_clock.start()
        self.shown_fibres = None         # the fibre cells currently drawn
        self._fibre_actor = None         # (style, actor) of the last fibres drawn, for reuse
        self._hold_until = 0.0           # renders wait until this time (ms, monotonic); see hold()
        self._closed = False
        self._render_pending = False
        self._edited_item = None
        self.plotter.installEventFilter(self)
        self.plotter.setMouseTracking(True)
        scene.itemAdded.connect(self._on_added)
        scene.itemRemoved.connect(self._on_removed)
        scene.itemChanged.connect(self._on_changed)
        scene.orderChanged.connect(self._refresh_guides)

    # ------------------------------------------------------------ lifecycle
    @property
    def widget(self):
        return self.plotter

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self.plotter.removeEventFilter(self)
        for sig, slot in ((self.scene.itemAdded, self._on_added), (self.scene.itemRemoved, self._on_removed),
                          (self.scene.itemChanged, self._on_changed),
                          (self.scene.orderChanged, self._refresh_guides)):
            try:
                sig.disconnect(slot)
            except (RuntimeError, TypeError):
                pass
        self.plotter.close()

    def render(self) -> None:
        """Schedule one render for when control returns to the event loop.

        A software-GL render costs ~0.1 s; a burst of scene signals (loading a
        case, dragging) must not render once per signal. While a hold is on
        (:meth:`hold`), the render waits for the hold to end.
        """
        if not self._closed and not self._render_pending:
            self._render_pending = True
            QTimer.singleShot(max(0, int(self._hold_until - time.monotonic() * 1e3)), self.render_now)

    def hold(self, ms: float) -> None:
        """Put off renders for up to ``ms`` milliseconds, until :meth:`release`.

        In live mode an edit is followed within tens of milliseconds by a new
        result; rendering the edit first would make the result wait a whole
        frame, so the two share one frame.
        """
        self._hold_until = time.monotonic() * 1e3 + ms

    def release(self) -> None:
        """End a hold; a put-off render happens at once."""
        if self._hold_until:
            self._hold_until = 0.0
            if self._render_pending:
                self._render_pending = False
                self.render()

    def render_now(self) -> None:
        if not self._render_pending:
            return  # already rendered (a release came first)
        if self._hold_until and time.monotonic() * 1e3 < self._hold_until:
            return  # release() renders
        self._render_pending = False
        self._hold_until = 0.0
        if not self._closed:
            self.plotter.render()

    # ------------------------------------------------------------- geometry
    def scene_size(self) -> float:
        b = None
        for it in self.scene.items:
            if isinstance(it, MeshItem) and it.mesh is not None and it.mesh.n_points:
                bb = np.array(it.mesh.bounds).reshape(3, 2)
                b = bb if b is None else np.column_stack([np.minimum(b[:, 0], bb[:, 0]), np.maximum(b[:, 1], bb[:, 1])])
        if b is None:
            return 1.0
        return float(np.linalg.norm(b[:, 1] - b[:, 0])) or 1.0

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
        dpr = self._dpr()
        height = self.plotter.GetRenderWindow().GetSize()[1]
        return x * dpr, height - y * dpr - 1

    def display_to_qt(self, x: float, y: float) -> tuple[float, float]:
        dpr = self._dpr()
        height = self.plotter.GetRenderWindow().GetSize()[1]
        return x / dpr, (height - 1 - y) / dpr

    def _locator(self, item: MeshItem):
        loc = self.locators.get(item.uid)
        if loc is None:
            actor = self.actors.get(item.uid, {}).get("mesh")
            if actor is None:
                return None
            data = actor.GetMapper().GetInput()
            if data is None or data.GetNumberOfCells() == 0:
                return None  # the mapper's pipeline has not run yet; the picker then tests every cell
            loc = vtk.vtkStaticCellLocator()
            loc.SetDataSet(data)
            loc.BuildLocator()
            self.locators[item.uid] = loc
        return loc

    def pick_surface(self, x: float, y: float, items=None) -> np.ndarray | None:
        """Exact point on the given mesh items (default: the tool's surface) under display (x, y).

        Only those items' actors can be hit, so guides, bones or fibres in
        front never catch a click meant for the muscle.
        """
        if items is None:
            items = [self.tool_surface] if self.tool_surface is not None else []
        picker = vtk.vtkCellPicker()
        picker.SetTolerance(1e-6)
        picker.PickFromListOn()
        any_actor = False
        for it in items:
            actor = self.actors.get(it.uid, {}).get("mesh")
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
        actor = self.actors.get(self.scene.result.uid if self.scene.result else -1, {}).get("fibres")
        if actor is None:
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

    # ----------------------------------------------------------- tool hookup
    def set_tool(self, tool, surface: MeshItem | None) -> None:
        old = self._edited_item
        self.tool, self.tool_surface = tool, surface
        new = self._edited_item = tool.item if tool is not None else None
        for item in {id(x): x for x in (old, new) if x is not None and x in self.scene}.values():
            self._build(item)  # the edited item is drawn thicker
        self.render()

    def _editing(self, item) -> bool:
        return self._edited_item is item

    def eventFilter(self, obj, event) -> bool:  # noqa: N802 (Qt API)
        if self._closed or obj is not self.plotter:
            return False
        et = event.type()
        if et in (QEvent.DragEnter, QEvent.DragMove, QEvent.Drop):
            # pyvistaqt would add dropped files straight to the plotter, behind the scene's back.
            if event.mimeData().hasUrls():
                event.acceptProposedAction()
                if et == QEvent.Drop:
                    self.filesDropped.emit([u.toLocalFile() for u in event.mimeData().urls() if u.isLocalFile()])
            return True
        if et in (QEvent.MouseButtonPress, QEvent.MouseButtonRelease, QEvent.MouseButtonDblClick,
                  QEvent.MouseMove):
            pos = event.position()
            x, y = self.qt_to_display(pos.x(), pos.y())
            button = {Qt.LeftButton: LEFT, Qt.RightButton: RIGHT, Qt.MiddleButton: MIDDLE}.get(event.button())
            ctrl = bool(event.modifiers() & Qt.ControlModifier)
            tool = self.tool if (self.tool is not None and self.tool.active) else None
            if et == QEvent.MouseButtonPress:
                self.plotter.setFocus()
                self._press_pos = (x, y)
                return bool(tool.press(x, y, button, ctrl)) if tool else False
            if et == QEvent.MouseButtonDblClick:
                if tool and tool.double_click(x, y, button):
                    return True
                return False
            if et == QEvent.MouseButtonRelease:
                press, self._press_pos = self._press_pos, None
                if tool:
                    return bool(tool.release(x, y, button, ctrl))
                if button == LEFT and press is not None and np.hypot(x - press[0], y - press[1]) <= 4:
                    fibre = self.pick_fibre(x, y)
                    if fibre is not None:
                        self.fibrePicked.emit(fibre)
                return False
            # move
            if tool and tool.move(x, y):
                return True
            if event.buttons() == Qt.NoButton and self._hover_clock.elapsed() > 40:
                self._hover_clock.restart()
                meshes = [it for it in self.scene.items if isinstance(it, MeshItem) and it.visible]
                self.hovered.emit(self.pick_surface(x, y, meshes))
            return False
        if et == QEvent.KeyPress:
            key = event.key()
            tool = self.tool if (self.tool is not None and self.tool.active) else None
            name = {Qt.Key_Return: "enter", Qt.Key_Enter: "enter", Qt.Key_Delete: "delete",
                    Qt.Key_Backspace: "delete", Qt.Key_Escape: "escape"}.get(key)
            if tool and name and tool.key(name):
                return True
            if key == Qt.Key_R:
                self.reset_camera()
                return True
            # VTK's default keys (w/s wireframe, e/q exit, 3 stereo, p pick ...) would
            # surprise a user; keep only navigation with the arrows.
            return key not in (Qt.Key_Up, Qt.Key_Down, Qt.Key_Left, Qt.Key_Right)
        return False

    # -------------------------------------------------------------- camera
    def reset_camera(self) -> None:
        self.plotter.reset_camera(render=False)
        self.render()

    def focus_points(self, points) -> None:
        """Point the camera at some points (a fibre, a slice, an item)."""
        pts = np.asarray(points, float).reshape(-1, 3)
        if not len(pts):
            return
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        pad = max(float(np.linalg.norm(hi - lo)) * 0.25, self.scene_size() * 0.05)
        bounds = np.column_stack([lo - pad, hi + pad]).ravel()
        # pyvista's Renderer.ResetCamera ignores bounds; call VTK's own.
        vtk.vtkRenderer.ResetCamera(self.plotter.renderer, *bounds)
        self.render()

    def focus_item(self, item) -> None:
        if isinstance(item, MeshItem) and item.mesh is not None:
            self.focus_points(np.array(item.mesh.bounds).reshape(3, 2).T)
        elif isinstance(item, (GuideItem, OutlineItem)) and len(item.points):
            pts = item.points
            if isinstance(item, OutlineItem) and item.area is not None and item.area.n_points:
                pts = np.vstack([pts, item.area.points])
            self.focus_points(pts)
        elif isinstance(item, OutlineItem) and item.area is not None:
            self.focus_points(item.area.points)
        elif isinstance(item, ResultItem):
            self.focus_points(np.concatenate(item.decomposition.fibres) if item.decomposition.fibres else [])

    # -------------------------------------------------------------- actors
    def _remove_actors(self, uid: int, only: tuple | None = None) -> None:
        actors = self.actors.get(uid, {})
        for name in list(actors):
            if only is None or name in only:
                self.plotter.remove_actor(actors.pop(name), render=False)
        if only is None:
            self.actors.pop(uid, None)
            self.locators.pop(uid, None)

    def _add(self, item, name: str, mesh, **kw) -> None:
        if mesh is None or mesh.n_points == 0:
            return
        kw.setdefault("reset_camera", False)
        actor = self.plotter.add_mesh(mesh, name=f"{item.uid}:{name}", render=False, **kw)
        actor.SetVisibility(bool(item.visible))
        self.actors.setdefault(item.uid, {})[name] = actor

    def _on_added(self, item) -> None:
        first_mesh = isinstance(item, MeshItem) and not any(
            isinstance(it, MeshItem) for it in self.scene.items if it is not item)
        self._build(item)
        if first_mesh:
            self.plotter.reset_camera(render=False)
        self.render()

    def _on_removed(self, item) -> None:
        self._remove_actors(item.uid)
        if isinstance(item, ResultItem):
            self._clear_scalar_bars()
        self._problems.pop(item.uid, None)
        self.render()

    def _on_changed(self, item, what: str) -> None:
        if item not in self.scene:
            return
        if what in ("style", "stale"):
            self._restyle(item)
        elif what in ("points", "preview", "area", "point_attributes"):
            self._build(item)
        self.render()

    def _refresh_guides(self) -> None:
        for g in self.scene.guides:
            self._build(g)
        self.render()

    def _restyle(self, item) -> None:
        if isinstance(item, ResultItem):
            for actor in self.actors.get(item.uid, {}).values():
                actor.SetVisibility(bool(item.visible))
                if hasattr(actor, "GetProperty"):  # out-of-date fibres are drawn faded (gui-logic)
                    actor.GetProperty().SetOpacity(0.25 if item.stale else 1.0)
            return
        for name, actor in self.actors.get(item.uid, {}).items():
            actor.SetVisibility(bool(item.visible))
            prop = actor.GetProperty() if hasattr(actor, "GetProperty") else None
            if prop is None or name in ("problems", "labels", "arrows", "start"):
                continue
            if name in ("mesh", "area", "line", "points"):
                prop.SetColor(*item.colour)
                prop.SetOpacity(item.opacity)

    def _build(self, item) -> None:
        if self._closed:
            return
        if isinstance(item, MeshItem):
            self._remove_actors(item.uid)
            self._add(item, "mesh", item.mesh, color=item.colour, opacity=item.opacity, smooth_shading=True,
                      pickable=True, specular=0.2)
        elif isinstance(item, GuideItem):
            self._build_guide(item)
        elif isinstance(item, OutlineItem):
            self._build_outline(item)
        elif isinstance(item, ResultItem):
            self._build_result(item)

    def _point_size(self) -> float:
        return 11.0

    def _build_guide(self, item: GuideItem) -> None:
        self._remove_actors(item.uid)
        pts = item.points
        if not len(pts):
            return
        size = self.scene_size()
        self._add(item, "line", _polyline(pts), color=item.colour, line_width=8 if self._editing(item) else 4,
                  render_lines_as_tubes=True, pickable=False, opacity=item.opacity)
        if item.point_visible.any():  # points hidden in the point table get no handle
            self._add(item, "points", pv.PolyData(pts[item.point_visible]), color=item.colour,
                      point_size=self._point_size(), render_points_as_spheres=True, pickable=False,
                      opacity=item.opacity)
        # The start is marked white so that the direction reads at a glance,
        # and cones on each segment point from START to END.
        self._add(item, "start", pv.PolyData(pts[:1]), color="white", point_size=self._point_size() + 5,
                  render_points_as_spheres=True, pickable=False)
        if len(pts) >= 2:
            mids = 0.5 * (pts[1:] + pts[:-1])
            dirs = pts[1:] - pts[:-1]
            cloud = pv.PolyData(mids)
            cloud["dir"] = dirs
            cone = pv.Cone(radius=size * 0.01, height=size * 0.03, resolution=12)
            arrows = cloud.glyph(orient="dir", scale=False, geom=cone)
            self._add(item, "arrows", arrows, color=item.colour, pickable=False)
        index = self.scene.index_in_kind(item) if item in self.scene else 0
        labels = self.plotter.add_point_labels(
            pts[:1], [f"{index}"], name=f"{item.uid}:labels", font_size=16, text_color="white",
            shape_color=tuple(item.colour), shape_opacity=0.8, show_points=False, always_visible=True,
            render=False, reset_camera=False)
        labels.SetVisibility(bool(item.visible))
        self.actors.setdefault(item.uid, {})["labels"] = labels
        self._build_problem_markers(item)

    def _build_outline(self, item: OutlineItem) -> None:
        self._remove_actors(item.uid)
        pts = item.points
        if len(pts):
            self._add(item, "line", _polyline(pts, closed=item.closed), color=item.colour,
                      line_width=8 if self._editing(item) else 4, render_lines_as_tubes=True, pickable=False)
            # Rings read from files can have dozens of points; smaller handles keep the area visible.
            size = self._point_size() if len(pts) <= 16 else self._point_size() - 4
            if item.point_visible.any():  # points hidden in the point table get no handle
                self._add(item, "points", pv.PolyData(pts[item.point_visible]), color=item.colour,
                          point_size=size, render_points_as_spheres=True, pickable=False)
        if item.area is not None and item.area.n_points:
            # Lifted a hair towards the viewer in depth so it does not z-fight with the bone.
            self._add(item, "area", item.area, color=item.colour, opacity=0.85 * item.opacity, pickable=False,
                      show_edges=item.fallback, edge_color="red" if item.fallback else None)
            actor = self.actors[item.uid]["area"]
            mapper = actor.GetMapper()
            mapper.SetResolveCoincidentTopologyToPolygonOffset()
            mapper.SetRelativeCoincidentTopologyPolygonOffsetParameters(-2, -2)

    # ------------------------------------------------------------ problems
    def show_problems(self, problems: dict[int, list[int | None]]) -> None:
        """Mark guides with problems: uid -> point indices (None marks the whole guide)."""
        old = set(self._problems) | set(problems)
        self._problems = problems
        for uid in old:
            item = self.scene.by_uid(uid)
            if isinstance(item, GuideItem):
                self._build_problem_markers(item)
        self.render()

    def _build_problem_markers(self, item: GuideItem) -> None:
        self._remove_actors(item.uid, only=("problems", "problem_line"))
        marks = self._problems.get(item.uid)
        if not marks or not len(item.points):
            return
        idx = sorted({i for i in marks if i is not None and i < len(item.points)})
        if idx:
            self._add(item, "problems", pv.PolyData(item.points[idx]), color="red",
                      point_size=self._point_size() + 9, render_points_as_spheres=True, pickable=False,
                      opacity=0.6)
        if None in marks and len(item.points) >= 2:
            self._add(item, "problem_line", _polyline(item.points), color="red", line_width=9,
                      render_lines_as_tubes=True, pickable=False, opacity=0.45)

    # -------------------------------------------------------------- result
    def set_result_options(self, **kw) -> None:
        for k, v in kw.items():
            if not hasattr(self.options, k):
                raise AttributeError(k)
            setattr(self.options, k, v)
        if self.scene.result is not None:
            self._build_result(self.scene.result)
            self.render()

    def visible_fibres(self, dec) -> np.ndarray:
        """Indices of the fibres the layer/group switches let through."""
        o = self.options
        group = np.asarray(dec.group)
        layer = np.asarray(dec.layer)
        keep = np.zeros(len(group), bool)
        keep |= (group == GROUPS.index("top")) & o.show_top
        keep |= (group == GROUPS.index("bottom")) & o.show_bottom
        keep |= np.isin(group, [GROUPS.index("left"), GROUPS.index("right")]) & o.show_sides
        inner = group == GROUPS.index("inner")
        if o.layers is None:
            keep |= inner
        else:
            keep |= inner & np.isin(layer, sorted(o.layers))
        return np.flatnonzero(keep)

    def _clear_scalar_bars(self) -> None:
        for title in list(self.plotter.scalar_bars.keys()):
            self.plotter.remove_scalar_bar(title, render=False)

    def _add_fibres(self, item: ResultItem, shown: pv.PolyData, kw: dict) -> None:
        """Show the fibres, reusing the previous result's actor when only the data changed.

        In live mode every run brings a new result; a new actor costs a new
        mapper, lookup table and (on software OpenGL) about 50 ms more per
        frame than handing the old actor the new lines.
        """
        bar = dict(kw["scalar_bar_args"])
        style = repr(sorted((k, v) for k, v in kw.items() if k != "scalar_bar_args")) + repr(sorted(bar.items()))
        cached = self._fibre_actor
        if cached is not None and cached[0] == style:
            actor = cached[1]
            actor.mapper.SetInputData(shown)
            self.plotter.add_actor(actor, name=f"{item.uid}:fibres", reset_camera=False, pickable=True,
                                   render=False)
            actor.SetVisibility(bool(item.visible))
            self.actors.setdefault(item.uid, {})["fibres"] = actor
            self.plotter.add_scalar_bar(mapper=actor.mapper, **bar)
            return
        self._add(item, "fibres", shown, **kw)
        actor = self.actors.get(item.uid, {}).get("fibres")
        self._fibre_actor = (style, actor) if actor is not None else None

    def _build_result(self, item: ResultItem) -> None:
        self._remove_actors(item.uid)
        self._clear_scalar_bars()
        self.shown_fibres = None
        dec = item.decomposition
        if dec is None or not dec.fibres:
            return
        o = self.options
        full = dec.to_polydata()
        full.cell_data["bend"] = np.maximum(full.cell_data["start_angle"], full.cell_data["end_angle"])
        ids = self.visible_fibres(dec)
        array, title, categorical = COLOUR_BY[o.colour_by]
        if len(ids):
            # Lines as PolyData (not the UnstructuredGrid extract_cells gives) so the
            # mapper's input is the data itself, countable before any render.
            shown = full.extract_cells(ids).extract_surface(algorithm=None)
            self.shown_fibres = shown
            values = full.cell_data[array]
            bar = {"title": title, "n_labels": 5, "fmt": "%.0f", "vertical": True,
                   "position_x": 0.88, "position_y": 0.25, "height": 0.5, "width": 0.06,
                   # pyvista renders on adding a scalar bar to a shown plotter unless told
                   # not to; that was a whole extra software-GL frame per result.
                   "render": False}
            kw = dict(scalars=array, preference="cell", line_width=o.line_width, pickable=True,
                      scalar_bar_args=bar)
            if categorical:
                lo, hi = int(values.min()), int(values.max())
                kw.update(cmap="tab10" if hi - lo < 10 else "turbo", clim=(lo - 0.5, hi + 0.5),
                          n_colors=max(hi - lo + 1, 1))
                # One annotated swatch per category instead of a numeric axis.
                names = GROUPS if array == "group" else None
                kw["annotations"] = {float(v): (names[v] if names and 0 <= v < len(names) else str(v))
                                     for v in range(lo, hi + 1)}
                bar["n_labels"] = 0
            else:
                kw.update(cmap="viridis", clim=(0.0, max(to_degrees(dec.params.pennation_threshold),
                                                         float(values.max()))))
            self._add_fibres(item, shown, kw)
        if o.highlight_exceeding and len(dec.exceeding):
            bad = [dec.fibres[i] for i in dec.exceeding]
            self._add(item, "exceeding", _many_polylines(bad), color="#ff2060", line_width=o.line_width + 3,
                      render_lines_as_tubes=True, pickable=False)
        grid = np.asarray(dec.top_grid)
        if o.show_top_grid and grid.ndim == 3 and grid.size:
            lines = [grid[i] for i in range(grid.shape[0])] + [grid[:, j] for j in range(grid.shape[1])]
            self._add(item, "top_grid", _many_polylines(lines), color="#ffe070", line_width=1.5, pickable=False)
        if o.show_normals and grid.ndim == 3 and grid.size:
            normals = np.asarray(dec.slice_normals)
            thick = np.asarray(dec.thickness)
            a = grid.reshape(-1, 3)
            b = (grid + normals[None, :, :] * thick[:, :, None]).reshape(-1, 3)
            self._add(item, "normals", _segments(a, b), color="#60d0ff", line_width=1.5, pickable=False)
        if o.show_attachment_points and dec.attachment_points:
            pts = [np.asarray(p) for p in dec.attachment_points if len(p)]
            if pts:
                self._add(item, "attachment_points", pv.PolyData(np.concatenate(pts)), color="#ffffff",
                          point_size=5, render_points_as_spheres=True, pickable=False)
        if o.show_splits and dec.splits and grid.ndim == 3:
            a, b = self.split_segments(dec)
            if len(a):
                self._add(item, "splits", _segments(a, b), color="#ff3030", line_width=6,
                          render_lines_as_tubes=True, pickable=False)
        self._restyle(item)

    def split_segments(self, dec) -> tuple[np.ndarray, np.ndarray]:
        """End points of each detected split on its fibre slice (the engine's split edges)."""
        a = np.array([s.edge_a for s in dec.splits], dtype=float).reshape(-1, 3)
        b = np.array([s.edge_b for s in dec.splits], dtype=float).reshape(-1, 3)
        ok = np.isfinite(a).all(axis=1) & np.isfinite(b).all(axis=1)
        return a[ok], b[ok]

    def n_visible_fibres(self) -> int:
        """Number of fibre cells currently drawn (0 when hidden)."""
        item = self.scene.result
        if item is None:
            return 0
        actor = self.actors.get(item.uid, {}).get("fibres")
        if actor is None or not actor.GetVisibility() or self.shown_fibres is None:
            return 0
        return int(self.shown_fibres.n_cells)

    # ---------------------------------------------------------- screenshots
    def screenshot(self) -> np.ndarray:
        self.plotter.render()
        return self.plotter.screenshot(return_img=True)
