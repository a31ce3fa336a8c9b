"""Undoable edits of the scene (one command per user action), Qt-free."""

from __future__ import annotations

import numpy as np

from .scene import Scene
from .undo import Command


class SetPoints(Command):
    """Replace the points of a guide or outline (add/move/insert/delete all map to it)."""

    def __init__(self, scene: Scene, item, new_points, text: str, old_points=None, closed=None):
        super().__init__(text)
        self.scene, self.item = scene, item
        self.old = np.array(item.points if old_points is None else old_points, float).reshape(-1, 3)
        self.new = np.array(new_points, float).reshape(-1, 3)
        self.old_closed = getattr(item, "closed", None)
        self.new_closed = self.old_closed if closed is None else closed
        self.old_attrs = _attrs(item)
        self.new_attrs = None  # known after the first redo

    def _apply(self, pts, closed, attrs):
        if closed is not None and closed != getattr(self.item, "closed", None):
            self.item.closed = closed
        self.scene.set_points(self.item, pts)
        if attrs is not None and len(attrs[0]) == len(pts):
            self.scene.set_point_attributes(self.item, *attrs)

    def redo(self):
        self._apply(self.new, self.new_closed, self.new_attrs)
        self.new_attrs = _attrs(self.item)

    def undo(self):
        self._apply(self.old, self.old_closed, self.old_attrs)


def _attrs(item):
    if not hasattr(item, "point_labels"):
        return None
    return list(item.point_labels), item.point_locked.copy(), item.point_visible.copy()


class SetPointAttributes(Command):
    """Change the labels, locks or per-point visibility of a guide or outline."""

    def __init__(self, scene: Scene, item, text: str, labels=None, locked=None, visible=None):
        super().__init__(text)
        self.scene, self.item = scene, item
        self.old = _attrs(item)
        self.new = (labels, locked, visible)

    def redo(self):
        self.scene.set_point_attributes(self.item, *self.new)

    def undo(self):
        self.scene.set_point_attributes(self.item, *self.old)


class AddItem(Command):
    def __init__(self, scene: Scene, item, text: str, index: int | None = None):
        super().__init__(text)
        self.scene, self.item, self.index = scene, item, index

    def redo(self):
        self.scene.add(self.item, self.index)

    def undo(self):
        self.scene.remove(self.item)


class RemoveItem(Command):
    def __init__(self, scene: Scene, item, text: str | None = None):
        super().__init__(text or f"Delete {item.name}")
        self.scene, self.item = scene, item
        self.index = None

    def redo(self):
        self.index = self.scene.remove(self.item)

    def undo(self):
        self.scene.add(self.item, self.index)


class Rename(Command):
    def __init__(self, scene: Scene, item, name: str):
        super().__init__(f"Rename {item.name} to {name}")
        self.scene, self.item, self.old, self.new = scene, item, item.name, name

    def redo(self):
        self.scene.rename(self.item, self.new)

    def undo(self):
        self.scene.rename(self.item, self.old)


class SetAreaSettings(Command):
    """Change an area's share, line flag or band width (``case.json``'s settings)."""

    def __init__(self, scene: Scene, item, text: str, **settings):
        super().__init__(text)
        self.scene, self.item, self.new = scene, item, dict(settings)
        self.old = {key: getattr(item, key) for key in settings}

    def redo(self):
        self.scene.set_area_settings(self.item, **self.new)

    def undo(self):
        self.scene.set_area_settings(self.item, **self.old)


class SetVisible(Command):
    """Show or hide several items at once (a folder's "Show all" / "Hide all")."""

    def __init__(self, scene: Scene, items, visible: bool, text: str):
        super().__init__(text)
        self.scene, self.items, self.visible = scene, list(items), bool(visible)
        self.before = [it.visible for it in self.items]

    def redo(self):
        for it in self.items:
            self.scene.set_style(it, visible=self.visible)

    def undo(self):
        for it, v in zip(self.items, self.before):
            self.scene.set_style(it, visible=v)


class ReorderGuides(Command):
    def __init__(self, scene: Scene, order, text: str = "Reorder guide fibres"):
        super().__init__(text)
        self.scene, self.old, self.new = scene, list(scene.guides), list(order)

    def redo(self):
        self.scene.reorder_guides(self.new)

    def undo(self):
        self.scene.reorder_guides(self.old)
