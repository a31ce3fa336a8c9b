"""Mouse and keys in the 3D view: routes Qt events to the point tool, picking, hover and the camera.

Events are taken from the QtInteractor widget by a Qt event filter *before*
VTK sees them: the active tool decides whether the camera may see an event
(a click) or not (dragging a point). Nothing here builds actors; it asks the
viewer to show the hover, selection and placement markers.
"""

from __future__ import annotations

import numpy as np
from PySide6.QtCore import QElapsedTimer, QEvent, QObject, Qt, QTimer

from musclegui.logic.scene import MeshItem
from ..tools.points import LEFT, MIDDLE, RIGHT

_BUTTONS = {Qt.LeftButton: LEFT, Qt.RightButton: RIGHT, Qt.MiddleButton: MIDDLE}
_TOOL_KEYS = {Qt.Key_Return: "enter", Qt.Key_Enter: "enter", Qt.Key_Delete: "delete",
              Qt.Key_Backspace: "delete", Qt.Key_Escape: "escape"}
_MOUSE = (QEvent.MouseButtonPress, QEvent.MouseButtonRelease, QEvent.MouseButtonDblClick, QEvent.MouseMove)
_DROP = (QEvent.DragEnter, QEvent.DragMove, QEvent.Drop)
#: Hover picks at most this often (ms): a pick costs a few ms, moves come every few ms.
HOVER_INTERVAL_MS = 30
#: A press and release closer than this (pixels) is a click, not a camera drag.
CLICK_TOLERANCE = 4


class Interaction(QObject):
    """The event filter of one :class:`~musclegui.widgets.view.viewer.Viewer`."""

    def __init__(self, viewer):
        super().__init__(viewer)
        self.viewer = viewer
        self._press_pos = None
        self._hover_clock = QElapsedTimer()
        self._hover_clock.start()
        # The last move of a burst is always handled (a moment later), so the
        # markers show where the cursor came to rest, not where it was one interval before.
        self._hover_pending = None
        self._hover_timer = QTimer(self)
        self._hover_timer.setSingleShot(True)
        self._hover_timer.timeout.connect(self._hover_late)

    def _tool(self):
        tool = self.viewer.tool
        return tool if (tool is not None and tool.active) else None

    def eventFilter(self, obj, event) -> bool:  # noqa: N802 (Qt API)
        if self.viewer.closed or obj is not self.viewer.plotter:
            return False
        et = event.type()
        if et in _DROP:
            return self._drop(event)
        if et in _MOUSE:
            return self._mouse(event)
        if et == QEvent.KeyPress:
            return self._key(event)
        if et == QEvent.Leave:
            self.viewer.show_hover(None, None)
        return False

    # ---------------------------------------------------------------- drops
    def _drop(self, event) -> bool:
        # pyvistaqt would add dropped files straight to the plotter, behind the scene's back.
        if event.mimeData().hasUrls():
            event.acceptProposedAction()
            if event.type() == QEvent.Drop:
                self.viewer.filesDropped.emit([u.toLocalFile() for u in event.mimeData().urls() if u.isLocalFile()])
        return True

    # ---------------------------------------------------------------- mouse
    def _mouse(self, event) -> bool:
        pos = event.position()
        x, y = self.viewer.qt_to_display(pos.x(), pos.y())
        button = _BUTTONS.get(event.button())
        ctrl = bool(event.modifiers() & Qt.ControlModifier)
        et = event.type()
        if et == QEvent.MouseButtonPress:
            return self._press(x, y, button, ctrl)
        if et == QEvent.MouseButtonDblClick:
            tool = self._tool()
            consumed = bool(tool and tool.double_click(x, y, button))
            self.viewer.sync_selection()
            return consumed
        if et == QEvent.MouseButtonRelease:
            return self._release(x, y, button, ctrl)
        return self._move(x, y, event.buttons() == Qt.NoButton)

    def _press(self, x, y, button, ctrl) -> bool:
        self.viewer.plotter.setFocus()
        self._press_pos = (x, y)
        tool = self._tool()
        if tool is None:
            return False
        consumed = bool(tool.press(x, y, button, ctrl))
        self.viewer.sync_selection()
        return consumed

    def _release(self, x, y, button, ctrl) -> bool:
        press, self._press_pos = self._press_pos, None
        tool = self._tool()
        if tool is not None:
            consumed = bool(tool.release(x, y, button, ctrl))
            self.viewer.sync_selection()
            if consumed or tool.placing or ctrl:
                return consumed
        # A click no tool took (none active, or one editing that did not place a point): a fibre pick.
        if button == LEFT and press is not None and np.hypot(x - press[0], y - press[1]) <= CLICK_TOLERANCE:
            self.viewer.click_fibre(x, y)
        return False

    def _move(self, x, y, no_buttons: bool) -> bool:
        tool = self._tool()
        if tool is not None and tool.move(x, y):
            return True  # dragging a point: the selection marker follows the scene's preview signal
        if no_buttons:
            wait = HOVER_INTERVAL_MS - self._hover_clock.elapsed()
            if wait <= 0:
                self._hover_timer.stop()
                self._hover_clock.restart()
                self._hover(x, y, tool)
            else:
                self._hover_pending = (x, y)
                self._hover_timer.start(int(wait))
        return False

    def _hover_late(self) -> None:
        if self._hover_pending is None or self.viewer.closed:
            return
        (x, y), self._hover_pending = self._hover_pending, None
        self._hover_clock.restart()
        self._hover(x, y, self._tool())

    def _hover(self, x, y, tool) -> None:
        """Report the surface point under the cursor and mark what a click would act on."""
        handle = tool.handle_at(x, y) if tool is not None else None
        preview = None
        if tool is not None and tool.placing and handle is None:
            # Where a click would place the next point: on the tool's surface only.
            preview = self.viewer.pick_surface(x, y)
        meshes = [it for it in self.viewer.scene.items if isinstance(it, MeshItem) and it.visible]
        point = preview if preview is not None else self.viewer.pick_surface(x, y, meshes)
        self.viewer.hovered.emit(point)
        self.viewer.show_hover(handle, preview)

    # ----------------------------------------------------------------- keys
    def _key(self, event) -> bool:
        key = event.key()
        tool = self._tool()
        name = _TOOL_KEYS.get(key)
        if tool and name and tool.key(name):
            self.viewer.sync_selection()
            return True
        if name == "escape" and self.viewer.clear_highlight():
            return True
        if key == Qt.Key_R and not event.modifiers():
            self.viewer.reset_camera()   # the same as Ctrl+R, which older help texts called R
            return True
        # VTK's default keys (w/s wireframe, e/q exit, 3 stereo, p pick ...) would
        # surprise a user; keep only navigation with the arrows. The window's
        # actions (views, reset) get their shortcuts since the event is not eaten
        # before Qt's shortcut map sees it.
        return key not in (Qt.Key_Up, Qt.Key_Down, Qt.Key_Left, Qt.Key_Right)
