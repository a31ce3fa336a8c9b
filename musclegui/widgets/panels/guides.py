"""The guide-fibre list: reorder, reverse, rename, delete, resample to a common vertex count."""

from __future__ import annotations

import re

import numpy as np
from PySide6.QtCore import Qt, Signal
from PySide6.QtWidgets import (QHBoxLayout, QInputDialog, QLabel, QListWidget, QListWidgetItem, QPushButton,
                               QSpinBox, QVBoxLayout, QWidget)

from musclegui.logic.scene import GUIDE, Change, Scene


def resample_on_surface(points: np.ndarray, count: int, surface=None) -> np.ndarray:
    """Resample a polyline to ``count`` points evenly spaced by arc length.

    The new points lie on the old chords; with ``surface`` given they are
    moved to the closest surface point, so a guide stays on the muscle.
    """
    pts = np.asarray(points, float)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    if cum[-1] == 0:
        return np.repeat(pts[:1], count, axis=0)
    s = np.linspace(0.0, cum[-1], count)
    out = np.column_stack([np.interp(s, cum, pts[:, k]) for k in range(3)])
    if surface is not None and surface.n_points:
        _, closest = surface.find_closest_cell(out, return_closest_point=True)
        out = np.asarray(closest, float)
        out[0], out[-1] = pts[0], pts[-1]  # the user's end points are kept exactly
    return out


_AUTO_NAME = re.compile(r"^Guide \d+$")


def display_name(guide, index: int) -> str:
    """How the list names guide ``index``: its position, and its own name only when the user gave one.

    Names the loader gives ("Guide 5") are positions at load time; after a
    reorder they would contradict the position shown next to them.
    """
    return f"Guide {index}" if _AUTO_NAME.match(guide.name or "") else f"{index}: {guide.name}"


class GuideList(QWidget):
    """Buttons act on the selected guide; the owner turns them into undoable commands.

    Signals
    -------
    moveRequested(object, int)      guide, +1 / -1
    reverseRequested(object)
    renameRequested(object, str)
    deleteRequested(object)
    resampleRequested(int)          common vertex count for all guides
    newRequested()
    selected(object)
    """

    moveRequested = Signal(object, int)
    reverseRequested = Signal(object)
    renameRequested = Signal(object, str)
    deleteRequested = Signal(object)
    resampleRequested = Signal(int)
    newRequested = Signal()
    selected = Signal(object)

    def __init__(self, scene: Scene, parent=None):
        super().__init__(parent)
        self.scene = scene
        layout = QVBoxLayout(self)
        self.list = QListWidget()
        self.list.currentRowChanged.connect(lambda r: self.selected.emit(self.current()))
        layout.addWidget(self.list)
        row1 = QHBoxLayout()
        row2 = QHBoxLayout()
        self.buttons = {}
        for text, tip, slot, row in (
                ("New", "Start a new guide fibre (click points on the muscle, Enter to finish)",
                 lambda: self.newRequested.emit(), row1),
                ("Up", "Move the selected guide earlier in the order", lambda: self._move(-1), row1),
                ("Down", "Move the selected guide later in the order", lambda: self._move(+1), row1),
                ("Reverse", "Reverse the direction of the selected guide (START <-> END)", self._reverse, row1),
                ("Rename", "Rename the selected guide", self._rename, row2),
                ("Delete", "Delete the selected guide", self._delete, row2)):
            b = QPushButton(text)
            b.setToolTip(tip)
            b.clicked.connect(slot)
            row.addWidget(b)
            self.buttons[text] = b
        layout.addLayout(row1)
        layout.addLayout(row2)
        row3 = QHBoxLayout()
        row3.addWidget(QLabel("Resample all to"))
        self.count = QSpinBox()
        self.count.setRange(2, 500)
        self.count.setValue(10)
        self.count.setToolTip("Common vertex count; points are spaced evenly by arc length and kept on the muscle")
        row3.addWidget(self.count)
        b = QPushButton("Resample")
        b.setToolTip(self.count.toolTip())
        b.clicked.connect(lambda: self.resampleRequested.emit(int(self.count.value())))
        self.buttons["Resample"] = b
        row3.addWidget(b)
        layout.addLayout(row3)
        # Only guides are listed: a live run's new result (every edit) rebuilt the list twice.
        scene.itemAdded.connect(lambda item: self.rebuild() if item.kind == GUIDE else None)
        scene.itemRemoved.connect(lambda item, *_: self.rebuild() if item.kind == GUIDE else None)
        scene.orderChanged.connect(self.rebuild)
        scene.itemChanged.connect(lambda item, what: self._relabel(item)
                                  if item.kind == GUIDE and what in (Change.POINTS, Change.NAME) else None)

    def current(self):
        row = self.list.currentItem()
        return self.scene.by_uid(row.data(Qt.UserRole)) if row is not None else None

    def select(self, guide) -> None:
        for i in range(self.list.count()):
            if self.list.item(i).data(Qt.UserRole) == guide.uid:
                self.list.setCurrentRow(i)
                return

    def _update_count(self, guides) -> None:
        if guides and not self.count.hasFocus():
            counts = [len(g.points) for g in guides if len(g.points)]
            if counts:
                self.count.setValue(max(counts))

    @staticmethod
    def _text(guide, index: int) -> str:
        return f"{display_name(guide, index)}  ({len(guide.points)} pts)"

    def _relabel(self, guide) -> None:
        """A guide's points or name changed: its row's text and the point count, not the whole list.

        Rebuilding the whole list delayed every live release's run.
        """
        if guide not in self.scene:
            self.rebuild()
            return
        index = self.scene.index_in_kind(guide)
        row = self.list.item(index)
        if row is None or row.data(Qt.UserRole) != guide.uid:
            self.rebuild()
            return
        text = self._text(guide, index)
        if row.text() != text:
            row.setText(text)
        self._update_count(self.scene.guides)

    def rebuild(self, *_):
        cur = self.current()
        self.list.blockSignals(True)
        self.list.clear()
        guides = self.scene.guides
        self._update_count(guides)
        for i, g in enumerate(guides):
            row = QListWidgetItem(self._text(g, i))
            row.setData(Qt.UserRole, g.uid)
            self.list.addItem(row)
            if cur is not None and g is cur:
                self.list.setCurrentItem(row)
        self.list.blockSignals(False)

    def _move(self, step):
        g = self.current()
        if g is not None:
            self.moveRequested.emit(g, step)

    def _reverse(self):
        g = self.current()
        if g is not None:
            self.reverseRequested.emit(g)

    def _rename(self):
        g = self.current()
        if g is None:
            return
        name, ok = QInputDialog.getText(self, "Rename guide", "New name:", text=g.name)
        if ok and name.strip():
            self.renameRequested.emit(g, name.strip())

    def _delete(self):
        g = self.current()
        if g is not None:
            self.deleteRequested.emit(g)
