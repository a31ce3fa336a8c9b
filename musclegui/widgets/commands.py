"""Undoable edits of the scene (one QUndoCommand per user action)."""

from __future__ import annotations

import numpy as np
from PySide6.QtGui import QUndoCommand

from .scene import Scene


class SetPoints(QUndoCommand):
    """Replace the points of a guide or outline (add/move/insert/delete all map to it)."""

    def __init__(self, scene: Scene, item, new_points, text: str, old_points=None, closed=None):
        super().__init__(text)
        self.scene, self.item = scene, item
        self.old = np.array(item.points if old_points is None else old_points, float).reshape(-1, 3)
        self.new = np.array(new_points, float).reshape(-1, 3)
        self.old_closed = getattr(item, "closed", None)
        self.new_closed = self.old_closed if closed is None else closed

    def _apply(self, pts, closed):
        if closed is not None and closed != getattr(self.item, "closed", None):
            self.item.closed = closed
        self.scene.set_points(self.item, pts)

    def redo(self):
        self._apply(self.new, self.new_closed)

    def undo(self):
        self._apply(self.old, self.old_closed)


class AddItem(QUndoCommand):
    def __init__(self, scene: Scene, item, text: str, index: int | None = None):
        super().__init__(text)
        self.scene, self.item, self.index = scene, item, index

    def redo(self):
        self.scene.add(self.item, self.index)

    def undo(self):
        self.scene.remove(self.item)


class RemoveItem(QUndoCommand):
    def __init__(self, scene: Scene, item, text: str | None = None):
        super().__init__(text or f"Delete {item.name}")
        self.scene, self.item = scene, item
        self.index = None

    def redo(self):
        self.index = self.scene.remove(self.item)

    def undo(self):
        self.scene.add(self.item, self.index)


class Rename(QUndoCommand):
    def __init__(self, scene: Scene, item, name: str):
        super().__init__(f"Rename {item.name} to {name}")
        self.scene, self.item, self.old, self.new = scene, item, item.name, name

    def redo(self):
        self.scene.rename(self.item, self.new)

    def undo(self):
        self.scene.rename(self.item, self.old)


class ReorderGuides(QUndoCommand):
    def __init__(self, scene: Scene, order, text: str = "Reorder guide fibres"):
        super().__init__(text)
        self.scene, self.old, self.new = scene, list(scene.guides), list(order)

    def redo(self):
        self.scene.reorder_guides(self.new)

    def undo(self):
        self.scene.reorder_guides(self.old)
