"""The point tool: place and edit the points of a guide fibre or an outline ring.

The tool is a state machine fed with mouse events in VTK display coordinates
(pixels, origin bottom-left). It knows nothing about rendering: it asks a
``pick(x, y)`` function for the surface point under the cursor (``None`` when
the cursor is off the target surface) and a ``project(points)`` function for
where points appear on screen. Every edit goes through the undo stack.

Event handlers return True when they *consume* the event, i.e. the camera
must not see it (dragging a point); a plain click is not consumed so that the
camera interaction it started ends normally.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from musclegui.logic.commands import SetPoints

LEFT, RIGHT, MIDDLE = "left", "right", "middle"


def nearest_segment(points: np.ndarray, p: np.ndarray, closed: bool = False) -> int:
    """Index i of the segment (i, i+1) nearest to p; for a ring, the last one wraps."""
    a = points
    b = np.roll(points, -1, axis=0)
    if not closed:
        a, b = a[:-1], b[:-1]
    ab = b - a
    denom = np.einsum("ij,ij->i", ab, ab)
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.where(denom > 0, denom, 1.0), 0.0, 1.0)
    closest = a + t[:, None] * ab
    return int(np.argmin(np.linalg.norm(closest - p, axis=1)))


class PointTool:
    """Click, drag, insert and delete points of one item on one surface.

    Parameters
    ----------
    scene : Scene
    undo_stack : QUndoStack
    pick : callable (x, y) -> (3,) ndarray or None
        Surface point under a display position, or None off the surface.
    project : callable (n, 3) ndarray -> (n, 2) ndarray
        Display positions of world points.
    ring : bool
        The points form a closed ring (an outline); finishing closes it.
    on_finished : callable(item), optional
        Called when placing ends (Enter, double-click, closing the ring).
    click_tolerance : float
        A press and release further apart than this (pixels) is a camera drag,
        not a click.
    handle_radius : float
        How near (pixels) the cursor must be to grab or delete a point.
    """

    def __init__(self, scene, undo_stack, pick: Callable, project: Callable, ring: bool = False,
                 on_finished: Callable | None = None, click_tolerance: float = 4.0,
                 handle_radius: float = 10.0, on_miss: Callable | None = None):
        self.scene, self.undo_stack = scene, undo_stack
        self.pick, self.project = pick, project
        self.ring = ring
        self.on_finished = on_finished
        self.on_miss = on_miss  # on_miss(tool, x, y): a click placed nothing; the owner says why
        self.click_tolerance, self.handle_radius = click_tolerance, handle_radius
        self.item = None
        self.placing = False
        self.selected: int | None = None
        self._press = None          # (x, y) of a left press the camera also saw
        self._drag = None           # (index, original points) while dragging
        self._dragged = False

    # ----------------------------------------------------------------- target
    def start(self, item, placing: bool = True) -> None:
        """Edit ``item``; with ``placing`` plain clicks append points."""
        self.item, self.placing = item, placing
        self.selected = None
        self._press = self._drag = None

    def stop(self) -> None:
        if self.placing:
            self.finish()
        self.item = None
        self.placing = False
        self._press = self._drag = None

    @property
    def active(self) -> bool:
        return self.item is not None and self.item in self.scene

    # ---------------------------------------------------------------- helpers
    def handle_at(self, x: float, y: float) -> int | None:
        """Index of the point drawn within :attr:`handle_radius` of (x, y)."""
        pts = self.item.points
        if not len(pts):
            return None
        screen = np.asarray(self.project(pts), float)
        d = np.hypot(screen[:, 0] - x, screen[:, 1] - y)
        i = int(np.argmin(d))
        return i if d[i] <= self.handle_radius else None

    def _push(self, new, text, closed=None, old=None):
        self.undo_stack.push(SetPoints(self.scene, self.item, new, text, old_points=old, closed=closed))

    # ----------------------------------------------------------------- events
    def press(self, x: float, y: float, button: str = LEFT, ctrl: bool = False) -> bool:
        if not self.active:
            return False
        if button == LEFT:
            i = self.handle_at(x, y)
            if i is not None and self.item.is_locked(i):
                return True  # a locked point neither moves nor takes a new point on top of it
            if i is not None and not ctrl:
                self._drag = (i, self.item.points.copy())
                self._dragged = False
                self.selected = i
                return True
            self._press = (x, y)
            return False
        if button == RIGHT:
            i = self.handle_at(x, y)
            if i is not None and not self.item.is_locked(i):
                self.delete(i)
                return True
        return False

    def move(self, x: float, y: float) -> bool:
        if not self.active or self._drag is None:
            return False
        i, _ = self._drag
        p = self.pick(x, y)
        if p is not None:
            pts = self.item.points.copy()
            pts[i] = p
            self._dragged = True
            self.scene.preview_points(self.item, pts)
        return True

    def release(self, x: float, y: float, button: str = LEFT, ctrl: bool = False) -> bool:
        if not self.active:
            return False
        if button == LEFT and self._drag is not None:
            i, original = self._drag
            self._drag = None
            if self._dragged:
                self._push(self.item.points, f"Move point {i} of {self.item.name}", old=original)
            elif self.ring and self.placing and i == 0 and len(self.item.points) >= 3 \
                    and not getattr(self.item, "line", None):
                self.finish()  # a click on the first point closes the ring (a line has no ring)
            return True
        if button == LEFT and self._press is not None:
            px, py = self._press
            self._press = None
            if np.hypot(x - px, y - py) > self.click_tolerance:
                return False  # the camera was rotated: not a click
            # True when the click placed or inserted a point; a plain click while editing (not
            # placing) is left to the view, which picks a fibre with it.
            return self.click(x, y, ctrl)
        return False

    def double_click(self, x: float, y: float, button: str = LEFT) -> bool:
        if not self.active or button != LEFT or not self.placing:
            return False
        self._press = None
        self.finish()
        return True

    def key(self, name: str) -> bool:
        """Keys: ``"enter"`` finishes, ``"delete"`` removes the selected point, ``"escape"`` stops placing."""
        if not self.active:
            return False
        if name == "enter" and self.placing:
            self.finish()
            return True
        if name == "escape" and self.placing:
            self.finish()
            return True
        if name == "delete" and self.selected is not None and self.selected < len(self.item.points) \
                and not self.item.is_locked(self.selected):
            self.delete(self.selected)
            return True
        return False

    # ---------------------------------------------------------------- actions
    def click(self, x: float, y: float, ctrl: bool = False) -> bool:
        """A left click without camera motion: insert (Ctrl) or append a point."""
        p = self.pick(x, y)
        if p is None:
            if self.on_miss is not None and (self.placing or ctrl):
                self.on_miss(self, x, y)
            return False
        pts = self.item.points
        if ctrl and len(pts) >= 2:
            closed = self.ring and getattr(self.item, "closed", False)
            seg = nearest_segment(pts, p, closed=closed)
            new = np.insert(pts, seg + 1, p, axis=0)
            self._push(new, f"Insert point in {self.item.name}")
            self.selected = seg + 1
            return True
        if not self.placing:
            return False
        if self.ring and len(pts) >= 3 and not getattr(self.item, "line", None):
            first = np.asarray(self.project(pts[:1]), float)[0]
            if np.hypot(first[0] - x, first[1] - y) <= self.handle_radius:
                self.finish()  # clicking the first point closes the ring
                return True
        self._push(np.vstack([pts, p]) if len(pts) else p[None, :], f"Add point to {self.item.name}")
        self.selected = len(self.item.points) - 1
        return True

    def delete(self, i: int) -> None:
        new = np.delete(self.item.points, i, axis=0)
        closed = None
        if self.ring and getattr(self.item, "closed", False) and len(new) < 3:
            closed = False
        self._push(new, f"Delete point {i} of {self.item.name}", closed=closed)
        self.selected = None

    def finish(self) -> None:
        """End placing; a ring with 3 or more points is closed."""
        if not self.placing:
            return
        self.placing = False
        item = self.item
        if self.ring and len(item.points) >= (2 if getattr(item, "line", None) else 3) and not item.closed:
            what = "line attachment" if getattr(item, "line", None) else "outline"
            self._push(item.points, f"Close {what} {item.name}" if what == "outline" else
                       f"Finish line attachment {item.name}", closed=True)
        if self.on_finished is not None:
            self.on_finished(item)
