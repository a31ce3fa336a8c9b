"""The 3D view: one pyvistaqt ``QtInteractor`` showing a :class:`Scene`.

The viewer ties four parts together and is what the window talks to:
:class:`~.actors.ActorBuilder` makes the actors, :class:`~.interaction.Interaction`
reads mouse and keys, :class:`~.screen.Screen` picks and places the labels,
and :mod:`.camera` knows the standard views. All rendering happens here and
only on the main thread.
"""

from __future__ import annotations

import time
from contextlib import contextmanager

import numpy as np
from PySide6.QtCore import QObject, QTimer, Signal
from pyvistaqt import QtInteractor
from shiboken6 import isValid

from musclegui.logic.scene import Change, MeshItem, ResultItem, Scene
from . import camera
from .actors import ActorBuilder
from .interaction import Interaction
from .repaint_hold import RepaintHold
from .result_actors import ResultOptions, split_segments, visible_fibres
from .screen import Screen

#: One wheel notch zooms by this factor. VTK's default (1.1 ** 5 = 1.61 per
#: notch) made two notches 2.6x, too coarse to aim.
WHEEL_ZOOM_PER_NOTCH = 1.2
#: Multisamples of the render window: none, since the view smooths its edges with FXAA.
ANTI_ALIASING_SAMPLES = 0
#: A live result's first frame and a dragged point's previews are drawn without FXAA and without
#: order-independent transparency (a third of a frame on llvmpipe, as VTK's interactive renders cut
#: corners); the smoothed frame follows this many ms after the last of them unless another
#: full-quality render came first.
STILL_DELAY_MS = 150
#: A run's fibres are drawn ahead of its trust checks (Viewer.draw_ahead) only when live mode's hold
#: has this many ms left beyond what the checks are expected to take (AHEAD_CHECK_SHARE of the time
#: the run took until its fibres): a frame drawn after the hold is over would be drawn in vain.
AHEAD_MARGIN_MS = 40.0
AHEAD_CHECK_SHARE = 0.6


def _smooth_edges(plotter) -> None:
    """FXAA on every renderer of ``plotter``, where VTK draws it right.

    pyvista's ``enable_anti_aliasing("fxaa")`` first asks whether VTK was built
    for OSMesa or EGL only, where FXAA draws wrong and it uses SSAA instead; on
    X it finds out by constructing a spare render window, a large part of the
    window's build (decision 215). A build with X's render window, in a Qt application on X,
    is not such a build: FXAA is switched on directly there. Elsewhere (Wayland,
    a headless build) pyvista decides, as before.
    """
    from PySide6.QtGui import QGuiApplication
    from vtkmodules import vtkRenderingOpenGL2

    on_x = QGuiApplication.platformName() == "xcb" and hasattr(vtkRenderingOpenGL2, "vtkXOpenGLRenderWindow")
    if not on_x:
        plotter.enable_anti_aliasing("fxaa")
        return
    for renderer in plotter.renderers:
        renderer.SetUseFXAA(True)


class Viewer(QObject):
    """Renders a :class:`Scene` in a pyvistaqt ``QtInteractor``.

    Signals
    -------
    hovered(object)
        World point under the cursor ((3,) ndarray) or None.
    fibrePicked(int)
        Index of the fibre the user clicked on (no tool active).
    filesDropped(list)
        Paths of files dropped on the view.
    """

    hovered = Signal(object)
    fibrePicked = Signal(int)
    #: (item, index) of the point the active tool selected in the view, for the point table.
    pointSelected = Signal(object, int)
    filesDropped = Signal(list)

    def __init__(self, scene: Scene, parent=None):
        super().__init__(parent)
        self.scene = scene
        # FXAA instead of pyvista's default 4x multisampling: on software OpenGL (llvmpipe under
        # Xvfb, remote desktops) a multisampled frame of the translucent muscle and its fibres
        # costs twice as much, and looks the same at the window's size (docs/decisions.md).
        self.plotter = QtInteractor(parent, auto_update=False, multi_samples=ANTI_ALIASING_SAMPLES)
        _smooth_edges(self.plotter)
        self.plotter.set_background("#26282c", top="#4a5060")
        self.plotter.iren.clear_key_event_callbacks()
        self.plotter.add_axes()
        self._set_wheel_zoom()
        self.options = ResultOptions()
        self.builder = ActorBuilder(self.plotter, scene, self.options)
        self.screen = Screen(self.plotter, self.builder)
        self.plotter.renderer.AddObserver("StartEvent", lambda *_: self.screen.place_labels())
        self.tool = None                 # active PointTool or None
        self.tool_surface: MeshItem | None = None
        self._hold_until = 0.0           # renders wait until this time (ms, monotonic); see hold()
        self._repaints: RepaintHold | None = None   # the window's repaints, held with the renders
        self.closed = False
        self._render_pending = False
        self._quick_next = False         # the pending frame is a quick one (see render)
        self._previewed = None           # (uid, points) the last drag preview drew, until another change
        self._taking = None              # the Decomposition the scene is taking as its result (taking())
        #: Frames drawn, and whether the last one was a quick one (no FXAA) waiting for its still frame.
        self.frames = 0
        self.quick_frame = False
        self._still_timer = QTimer(self)
        self._still_timer.setSingleShot(True)
        self._still_timer.timeout.connect(self.render)
        self.interaction = Interaction(self)
        self.plotter.installEventFilter(self.interaction)
        self.plotter.setMouseTracking(True)
        scene.itemAdded.connect(self._on_added)
        scene.itemRemoved.connect(self._on_removed)
        scene.itemChanged.connect(self._on_changed)
        scene.orderChanged.connect(self._refresh_guides)

    def _set_wheel_zoom(self) -> None:
        style = self.plotter.iren.interactor.GetInteractorStyle()
        if style is not None and hasattr(style, "SetMouseWheelMotionFactor"):
            # vtkInteractorStyleTrackballCamera dollies by 1.1 ** (0.5 * 10 * factor) per notch.
            style.SetMouseWheelMotionFactor(float(np.log(WHEEL_ZOOM_PER_NOTCH) / (5.0 * np.log(1.1))))

    # ------------------------------------------------------------ lifecycle
    @property
    def widget(self):
        return self.plotter

    @property
    def actors(self) -> dict:
        return self.builder.actors

    @property
    def shown_fibres(self):
        return self.builder.results.shown_fibres

    @property
    def _problems(self) -> dict:
        return self.builder.guides.problems

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        self.plotter.removeEventFilter(self.interaction)
        for sig, slot in ((self.scene.itemAdded, self._on_added), (self.scene.itemRemoved, self._on_removed),
                          (self.scene.itemChanged, self._on_changed),
                          (self.scene.orderChanged, self._refresh_guides)):
            try:
                sig.disconnect(slot)
            except (RuntimeError, TypeError):
                pass
        self.builder.close()
        self.plotter.close()

    def render(self) -> None:
        """Schedule one render for when control returns to the event loop.

        A software-GL render is slow; a burst of scene signals (loading a
        case, dragging) must not render once per signal. While a hold is on
        (:meth:`hold`), the render waits for the hold to end.

        A drag's previews (and a live result's first frame) are quick frames,
        without FXAA and order-independent transparency, with the smoothed
        frame :data:`STILL_DELAY_MS` after the last of them, as VTK's
        interactive and still renders do: the two were nearly half of a
        preview on llvmpipe, time live mode's run ahead competes for
        (``benchmarks/live_drag.py``).
        """
        if not self.closed and not self._render_pending:
            self._render_pending = True
            QTimer.singleShot(max(0, int(self._hold_until - time.monotonic() * 1e3)), self.render_now)

    def hold(self, ms: float) -> None:
        """Put off renders for up to ``ms`` milliseconds, until :meth:`release`.

        In live mode an edit is followed within tens of milliseconds by a new
        result; rendering the edit first would make the result wait a whole
        frame, so the two share one frame. The window's other widgets (the
        point table, the status and progress bars) hold their repaints as
        long (:class:`~.repaint_hold.RepaintHold`): they change with the
        edit too, and each repaint of a window with a 3D view costs both
        cores of a software renderer while the engine computes. A hold under
        way is not extended, so a burst of edits that each cancel the run
        before (a held Ctrl+Z) still draws every ``ms``.
        """
        now = time.monotonic() * 1e3
        if self._hold_until <= now:
            self._hold_until = now + ms
        window = self.plotter.window()
        if self._repaints is None or not isValid(self._repaints) or self._repaints.parent() is not window:
            self._repaints = RepaintHold(window)
        self._repaints.hold(ms)

    def _release_repaints(self) -> None:
        # The hold lives with its window: a result delivered after the window went has nothing to release.
        if self._repaints is not None and isValid(self._repaints):
            self._repaints.release()

    def release(self) -> None:
        """End a hold; a put-off render happens at once."""
        self.drop_ahead()   # a run that ended without its result: what was drawn ahead never shows
        self._release_repaints()
        if self._hold_until:
            self._hold_until = 0.0
            if self._render_pending:
                self._render_pending = False
                self.render()

    def render_now(self) -> None:
        if not self._render_pending:
            return  # already rendered (a release came first)
        left = self._hold_until - time.monotonic() * 1e3 if self._hold_until else 0.0
        if left > 0:
            # Held (a hold that began after this render was asked for): release() renders, or
            # the hold's end does, so a burst of edits that each hold again still draws.
            QTimer.singleShot(int(left) + 1, self.render_now)
            return
        self._render_pending = False
        self._hold_until = 0.0
        quick, self._quick_next = self._quick_next, False
        if self.closed:
            return
        self.drop_ahead()   # anything drawn now shows the scene, not a run's fibres still being checked
        self._draw(quick)

    def _draw(self, quick: bool, present: bool = True) -> None:
        """Draw a frame now; a quick one (see :meth:`render`) is followed by the smoothed one.

        Unless ``present``, the frame is drawn into the render window's back
        buffer only: the widget shows the frame before it until
        :meth:`_present_drawn` (see :meth:`draw_ahead`).
        """
        # A quick frame skips FXAA and blends the translucent muscle without order-independent
        # transparency (a fifth of a frame on llvmpipe; under 1 % of the pixels differ on two_head).
        smoothing = [r for r in self.plotter.ren_win.GetRenderers() if r.GetUseFXAA()] if quick else []
        blending = [r for r in self.plotter.ren_win.GetRenderers() if r.GetUseOIT()] if quick else []
        for r in smoothing:
            r.SetUseFXAA(False)
        for r in blending:
            r.SetUseOIT(False)
        rw = self.plotter.ren_win
        if not present:
            # A frame left in the back buffer: pyvistaqt schedules no blit for it (_cb_frame).
            rw.SwapBuffersOff()
        try:
            self._still_timer.stop()     # a full frame needs none; a quick one restarts it below
            self.builder.results.drop_spares()   # a result removed with no successor
            self.plotter.render()
            if present:
                self.frames += 1
                self.quick_frame = False
        finally:
            rw.SwapBuffersOn()
            for r in smoothing:
                r.SetUseFXAA(True)
            for r in blending:
                r.SetUseOIT(True)
        if present and (smoothing or blending):
            self.quick_frame = True
            self._still_timer.start(STILL_DELAY_MS)

    def _present_drawn(self) -> None:
        """Show the frame :meth:`_draw` left in the back buffer (a quick frame), as a frame drawn now."""
        rw = self.plotter.ren_win
        rw.MakeCurrent()
        rw.Frame()   # VTK copies its back buffer to the shown one, and the widget blits it
        self._render_pending = False
        self._quick_next = False
        self.frames += 1
        self.quick_frame = True
        self._still_timer.start(STILL_DELAY_MS)

    # ------------------------------------------------------- drawn ahead
    def draw_ahead(self, draft) -> bool:
        """Draw a live run's fibres while its trust checks run, and keep the frame off the screen.

        ``draft`` is the runner's ``drafted`` Decomposition: the run's fibres
        before the checks (decompose's ``on_fibres``). Its frame, drawn now
        on the GUI thread while the worker checks, goes into the render
        window's back buffer; when the run's result comes with the same
        fibres, the scene takes it and that frame is shown at once instead
        of being drawn then (:meth:`_on_added`). Anything else (a cancel, a
        failure, a newer edit, a render for another reason) drops it unseen
        (:meth:`drop_ahead`). On two_head this overlaps most of the frame
        with the checks at the end of each live run (docs/decisions.md 151).

        Only while live mode holds the frame for the result (:meth:`hold`),
        with time enough left, and with no fibre highlighted and no split
        marked (the result clears both). The checks' marks are drawn as the
        result before had them; when the result's differ, they are drawn
        anew and the frame is drawn again.

        Returns
        -------
        bool
            Whether the frame was drawn.
        """
        if self.closed or not self._hold_until or draft is None or not draft.fibres:
            return False
        left = self._hold_until - time.monotonic() * 1e3
        took = float(draft.timings.get("smoothing", max(draft.timings.values(), default=0.0)))
        if left < AHEAD_CHECK_SHARE * took + AHEAD_MARGIN_MS:
            return False
        old = self.scene.result
        if self.builder.marks_fibres():   # what they mark belongs to the result shown
            return False
        self.builder.results.build_ahead(draft, old)
        self._draw(quick=True, present=False)
        return True

    def drop_ahead(self) -> None:
        """Forget the fibres drawn ahead (:meth:`draw_ahead`): the view shows the scene's result again.

        Their frame was never shown; the scene's result gets its actors back,
        so that what is drawn or picked next is what the scene holds.
        """
        if not self.builder.results.drop_ahead():
            return
        result = self.scene.result
        if result is not None and result in self.scene:
            self.builder.build(result)

    @contextmanager
    def taking(self, decomposition):
        """The scene takes ``decomposition`` as its result inside this block (the window's show_result).

        A result drawn ahead for the same fibres then keeps its actors: the
        old result's removal does not take them, and the new result adopts them.
        """
        self._taking = decomposition
        try:
            yield
        finally:
            self._taking = None

    def _render_quick(self) -> None:
        """Draw a quick frame now (see :meth:`render_now`), and the smoothed one :data:`STILL_DELAY_MS` later."""
        self._render_pending = True
        self._quick_next = True
        self.render_now()

    # ------------------------------------------------------------- geometry
    def scene_size(self) -> float:
        return self.builder.scene_size()

    def world_to_display(self, points) -> np.ndarray:
        """VTK display coordinates (pixels, origin bottom-left) of world points."""
        return self.screen.world_to_display(points)

    def qt_to_display(self, x: float, y: float) -> tuple[float, float]:
        return self.screen.qt_to_display(x, y)

    def display_to_qt(self, x: float, y: float) -> tuple[float, float]:
        return self.screen.display_to_qt(x, y)

    def pick_surface(self, x: float, y: float, items=None) -> np.ndarray | None:
        """Exact point on the given mesh items (default: the tool's surface) under display (x, y)."""
        if items is None:
            items = [self.tool_surface] if self.tool_surface is not None else []
        return self.screen.pick_surface(x, y, items)

    # ----------------------------------------------------------- tool hookup
    def set_tool(self, tool, surface: MeshItem | None) -> None:
        old = self.builder.edited_item
        self.tool, self.tool_surface = tool, surface
        new = self.builder.edited_item = tool.item if tool is not None else None
        for item in {id(x): x for x in (old, new) if x is not None and x in self.scene}.values():
            self.builder.build(item)  # the edited item is drawn thicker
        self.show_hover(None, None)
        self.sync_selection()
        self.render()

    def _active_tool(self):
        return self.tool if (self.tool is not None and self.tool.active) else None

    def show_hover(self, handle: int | None, preview) -> None:
        """Mark the point handle under the cursor and where a click would place a point."""
        tool = self._active_tool()
        pts = tool.item.points if tool is not None else np.empty((0, 3))
        point = pts[handle] if handle is not None and tool is not None and handle < len(pts) else None
        changed = self.builder.set_overlay("hover", point)
        changed |= self.builder.set_overlay("preview", preview if tool is not None and tool.placing else None)
        if changed:
            self.render()

    def sync_selection(self) -> None:
        """Show the tool's selected point, the one Delete acts on (none when it no longer exists)."""
        tool = self._active_tool()
        point = None
        if tool is not None:
            if tool.selected is not None and not (0 <= tool.selected < len(tool.item.points)):
                tool.selected = None
            if tool.selected is not None:
                point = tool.item.points[tool.selected]
        if self.builder.set_overlay("selected", point):
            self.render()
            if point is not None:
                self.pointSelected.emit(tool.item, int(tool.selected))

    def select_point(self, item, index: int) -> bool:
        """Select point ``index`` of ``item`` in its active tool (a row clicked in the point table).

        Returns whether a tool edits ``item``: only then is there a selection for Delete to act on.
        """
        tool = self._active_tool()
        if tool is None or tool.item is not item or not (0 <= index < len(item.points)):
            return False
        tool.selected = index
        self.sync_selection()
        return True

    def overlay_point(self, name: str):
        """Where the ``"hover"``, ``"selected"`` or ``"preview"`` marker is, or None when hidden."""
        return self.builder.overlay_point(name)

    # ------------------------------------------------------------ highlight
    def click_fibre(self, x: float, y: float) -> None:
        """A plain click without a tool: pick a fibre, highlight it; a click beside every fibre clears."""
        self.drop_ahead()   # the fibres picked are the scene's result's
        fibre = self.screen.pick_fibre(x, y)
        if fibre is None:
            self.clear_highlight()
            return
        self.highlight_fibres([fibre])
        self.fibrePicked.emit(fibre)

    def highlight_fibres(self, fibres, isolate: bool = False) -> None:
        """Draw fibres highlighted; ``isolate`` fades every other fibre so that a hidden one shows."""
        self.drop_ahead()
        self.builder.results.set_highlight(fibres, isolate)
        self.render()

    def mark_split(self, a, b) -> None:
        """Mark one split segment (the Splits list's choice); None hides it."""
        self.drop_ahead()
        self.builder.set_split_mark(a, b)
        self.render()

    def clear_highlight(self) -> bool:
        """Drop the fibre highlight and split mark; returns whether there was one."""
        if not self.builder.marks_fibres():
            return False
        self.builder.set_split_mark(None, None)
        self.highlight_fibres([])
        return True

    @property
    def highlighted(self) -> np.ndarray:
        return self.builder.results.highlighted

    # -------------------------------------------------------------- camera
    def reset_camera(self) -> None:
        """Back to the standard orientation (looking from anterior, as Slicer starts) and fit everything."""
        self.standard_view("anterior")

    def fit_camera(self) -> None:
        """Fit everything, keeping the direction the camera looks in."""
        # The renderer's own reset: pyvista's Plotter.reset_camera renders at once even with
        # render=False, a whole frame for each bone a case opens with.
        self.plotter.renderer.reset_camera(render=False)
        self.render()

    def standard_view(self, name: str) -> None:
        """Look from one anatomical side (see :data:`.camera.VIEWS`), framing everything."""
        b = camera.visible_bounds(self.plotter.renderer)
        if b is None:
            return
        camera.look_from(self.plotter.renderer, name, self.scene.space, b)
        self.render()

    def focus_points(self, points) -> None:
        """Point the camera at some points (a fibre, a slice, an item)."""
        if camera.frame_points(self.plotter.renderer, points, self.scene_size() * 0.05):
            self.render()

    def focus_item(self, item) -> None:
        """Point the camera at a scene item (:func:`.camera.item_points`)."""
        self.focus_points(camera.item_points(item))

    # ------------------------------------------------------- scene signals
    def _on_added(self, item) -> None:
        if self.closed:
            return
        if isinstance(item, ResultItem):
            self.builder.results.highlighted = np.empty(0, int)   # indices of the old result mean nothing now
            self.builder.results.isolated = False
            self.builder.set_split_mark(None, None)
        if isinstance(item, ResultItem) and self.builder.ahead is not None:
            shown = self.builder.results.adopt_ahead(item)
            if shown is not None:
                self._hold_until = 0.0
                if shown:
                    self._present_drawn()       # the frame drawn ahead shows this result: no new frame
                else:
                    self._render_quick()        # the checks' marks were added: draw again
                self._release_repaints()
                return
        first_mesh = isinstance(item, MeshItem) and not any(
            isinstance(it, MeshItem) for it in self.scene.items if it is not item)
        self.builder.build(item)
        if isinstance(item, MeshItem):
            self.builder.resize_guides()
        if first_mesh:
            self.reset_camera()
        elif isinstance(item, MeshItem):
            self.fit_camera()   # an imported bone must come into view
        if isinstance(item, ResultItem) and self._hold_until:
            # Live mode held the frame for this result: show it now, before the panels that
            # observe the result rebuild (tens of milliseconds the frame need not wait for),
            # as a quick frame; the smoothed one follows.
            self._hold_until = 0.0
            self._render_quick()
            self._release_repaints()   # the window's pass follows the panels' updates: one pass for all
            return
        self.render()

    def _on_removed(self, item) -> None:
        self._previewed = None
        ahead = self.builder.ahead
        taken = isinstance(item, ResultItem) and ahead is not None and self._taking is not None \
            and ahead.decomposition.fibres is self._taking.fibres
        if taken:
            pass   # the fibres drawn ahead for its successor have its actors and legend already
        elif isinstance(item, ResultItem):
            self.builder.results.drop_ahead()
            self.builder.results.retire(item.uid)   # its successor, added next, reuses the actors
        else:
            self.builder.remove(item.uid)
        if isinstance(item, MeshItem):
            self.builder.resize_guides()
        self.screen.forget(item.uid)
        if isinstance(item, ResultItem) and not taken:
            self.builder.results.clear_legend()
        self.builder.guides.problems.pop(item.uid, None)
        self.render()

    def _on_changed(self, item, what: str) -> None:
        if self.closed or item not in self.scene:
            return
        previewed, self._previewed = self._previewed, None
        # What this preview changes (the item, the hover and selection marks) is drawn by its quick frame.
        quick = what == Change.PREVIEW and not self._render_pending
        if what == Change.PREVIEW:
            self._previewed = (item.uid, item.points.copy())
        if what in (Change.STYLE, Change.STALE):
            self.builder.restyle(item)
        elif what in (Change.POINTS, Change.PREVIEW, Change.AREA, Change.POINT_ATTRIBUTES,
                      Change.SETTINGS):
            if what != Change.AREA and isinstance(item, MeshItem):
                self.screen.forget(item.uid)
            # A released drag sets the points its last preview drew: the actors are already right,
            # and rebuilding them would delay live mode's frame.
            drawn = what == Change.POINTS and previewed is not None and previewed[0] == item.uid \
                and np.array_equal(previewed[1], item.points)
            if not drawn:
                self.builder.build(item)
            tool = self._active_tool()
            if tool is not None and tool.item is item:
                self.show_hover(None, None)
                self.sync_selection()
        self.render()
        if quick:
            self._quick_next = True

    def _refresh_guides(self) -> None:
        self._previewed = None
        for g in self.scene.guides:
            self.builder.build(g)
        self.render()

    # ------------------------------------------------------------ problems
    def show_problems(self, problems: dict[int, list[int | None]]) -> None:
        """Mark guides with problems: uid -> point indices (None marks the whole guide)."""
        self.builder.guides.set_problems(problems)
        self.render()

    # -------------------------------------------------------------- result
    def set_result_options(self, **kw) -> None:
        for k, v in kw.items():
            if not hasattr(self.options, k):
                raise AttributeError(k)
            setattr(self.options, k, v)
        if self.scene.result is not None:
            self.builder.build_result(self.scene.result)
            self.render()

    def visible_fibres(self, dec) -> np.ndarray:
        """Indices of the fibres the layer/group switches let through."""
        return visible_fibres(dec, self.options)

    def split_segments(self, dec):
        return split_segments(dec)

    def n_visible_fibres(self) -> int:
        return self.builder.n_visible_fibres()

    # ---------------------------------------------------------- screenshots
    def screenshot(self) -> np.ndarray:
        self.plotter.render()
        return self.plotter.screenshot(return_img=True)
