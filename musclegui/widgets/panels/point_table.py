"""The control-point table: one row per point of the selected guide or outline, as in Slicer's Markups.

Label, x, y and z are editable; Lock (locked) stops the point from being dragged or
deleted in the view; Show (visible) hides its handle when unticked. Every change is one undoable
command on the logic layer's undo stack.

Above the table, as in Slicer's Markups module: the coordinate system the table shows (RAS, as
Slicer shows it, or LPS, the files' own; remembered), the item's length or perimeter and area,
copy and paste of its points as CSV, and lock or show for the whole item.
"""

from __future__ import annotations

import numpy as np
from PySide6.QtCore import Qt, QTimer, Signal
from PySide6.QtWidgets import (QApplication, QComboBox, QHBoxLayout, QHeaderView, QLabel, QPushButton, QTableWidget,
                               QTableWidgetItem, QVBoxLayout, QWidget)

from musclegui.core.io.coords import LPS, RAS, points_from_lps, points_to_lps
from musclegui.core.errors import InputError
from musclegui.logic.commands import SetPointAttributes, SetPoints
from musclegui.logic.point_text import measures, parse_points, points_csv
from musclegui.logic.scene import Change

#: Where the table's coordinate system is remembered.
SPACE_SETTING = "points/space"

# Short headers for the two tick columns (their tooltips say more): with "Locked" and "Visible" the
# label column of the default-width dock cut a label as short as "insertion".
COLUMNS = ["Label", "X", "Y", "Z", "Lock", "Show"]
HEADER_TIPS = {"Lock": "Locked: the point can no longer be dragged, edited or deleted",
               "Show": "Visible: the point's handle is drawn in the view"}
LABEL, X, Y, Z, LOCKED, VISIBLE = range(6)
NUMBER_ALIGNMENT = Qt.AlignRight | Qt.AlignVCenter


def coordinate_text(value: float) -> str:
    """A coordinate as the table shows it: three decimals, as Slicer's Markups table.

    Four significant digits (the old format) rounded 144.37 mm to 144.4 and
    wrote a micrometre-scale case in exponents (1.234e+04).
    """
    # Rounded first and +0.0: a point at 0 seen in RAS (negated) read "-0.000".
    return f"{round(float(value), 3) + 0.0:.3f}"


class PointTable(QWidget):
    """Shows and edits the points of one item (:meth:`show_item`).

    The row of the point selected in the view is selected here (:meth:`select_point`), and a
    row the user selects is sent as :attr:`rowSelected`, so the view selects that point.
    """

    #: (item, index) of the row the user selected.
    rowSelected = Signal(object, int)

    def __init__(self, scene, undo_stack, parent=None, settings=None):
        super().__init__(parent)
        self.scene, self.undo_stack = scene, undo_stack
        self.settings = settings
        self.item = None
        saved = str(settings.value(SPACE_SETTING, LPS)) if settings is not None else LPS
        #: The coordinate system the table shows and reads ("RAS" or "LPS"); points stay LPS inside.
        self.space = saved if saved in (LPS, RAS) else LPS
        layout = QVBoxLayout(self)
        layout.setContentsMargins(2, 2, 2, 2)
        self.title = QLabel("Select a guide fibre or an outline to list its points.")
        self.title.setWordWrap(True)
        layout.addWidget(self.title)
        tools = QHBoxLayout()
        self.space_box = QComboBox()
        self.space_box.addItems([RAS, LPS])
        self.space_box.setCurrentText(self.space)
        self.space_box.setToolTip("The coordinate system of the table's x, y, z: RAS as 3D Slicer shows "
                                  "it, or LPS as the case files store it (x and y change sign)")
        self.space_box.currentTextChanged.connect(self.set_space)
        tools.addWidget(self.space_box)
        self.copy_button = QPushButton("Copy")
        self.copy_button.setToolTip("Copy the points as CSV (label, x, y, z in the shown system)")
        self.copy_button.clicked.connect(self.copy_csv)
        self.paste_button = QPushButton("Paste")
        self.paste_button.setToolTip("Replace the points with CSV or x y z lines from the clipboard (one undo step)")
        self.paste_button.clicked.connect(lambda: self.paste_text(QApplication.clipboard().text()))
        self.lock_button = QPushButton("Lock all")
        self.lock_button.setToolTip("Lock or unlock every point of this item")
        self.lock_button.clicked.connect(self.toggle_lock_all)
        self.show_button = QPushButton("Hide all")
        self.show_button.setToolTip("Hide or show every point of this item")
        self.show_button.clicked.connect(self.toggle_show_all)
        for b in (self.copy_button, self.paste_button, self.lock_button, self.show_button):
            tools.addWidget(b)
        tools.addStretch(1)
        layout.addLayout(tools)
        self.table = QTableWidget(0, len(COLUMNS))
        self.table.setHorizontalHeaderLabels(COLUMNS)
        for col, name in enumerate(COLUMNS):
            if name in HEADER_TIPS:
                self.table.horizontalHeaderItem(col).setToolTip(HEADER_TIPS[name])
        self.table.horizontalHeader().setSectionResizeMode(QHeaderView.ResizeToContents)
        self.table.horizontalHeader().setSectionResizeMode(LABEL, QHeaderView.Stretch)
        self.table.verticalHeader().setDefaultSectionSize(20)
        layout.addWidget(self.table)
        self._filling = False
        self._editing = False
        self.table.itemChanged.connect(self._edited)
        self.table.currentCellChanged.connect(self._row_chosen)
        scene.itemChanged.connect(self._scene_changed)

    def select_point(self, item, index: int) -> None:
        """Select the row of ``item``'s point ``index`` (when the table shows ``item``)."""
        if item is not self.item or not (0 <= index < self.table.rowCount()):
            return
        if self.table.currentRow() != index:
            self._filling = True   # the view selected it: do not send it back
            try:
                self.table.setCurrentCell(index, max(self.table.currentColumn(), 0))
            finally:
                self._filling = False

    def _row_chosen(self, row: int, _col: int, old_row: int, _old_col: int) -> None:
        if not self._filling and self.item is not None and row >= 0 and row != old_row:
            self.rowSelected.emit(self.item, row)

    def show_item(self, item) -> None:
        """List ``item``'s points (None empties the table)."""
        self.item = item if item is not None and hasattr(item, "point_labels") else None
        self.refresh()

    def _scene_changed(self, item, what):
        if item is self.item and what in (Change.POINTS, Change.PREVIEW, Change.POINT_ATTRIBUTES, Change.NAME, Change.AREA,
                                           Change.SETTINGS):
            if self._editing:
                # The edited cell is still in use by its itemChanged signal: rebuild the rows after it.
                QTimer.singleShot(0, self.refresh)
            else:
                self.refresh()

    def refresh(self) -> None:
        item = self.item
        self._filling = True
        try:
            if item is None or item not in self.scene:
                self.item = None
                self.title.setText("Select a guide fibre or an outline to list its points.")
                self.table.setRowCount(0)
                self._update_buttons()
                return
            n = len(item.points)
            measured = self._measures(item)
            self.title.setText(f"{item.name}: {n} point{'s' if n != 1 else ''}" + (f", {measured}" if measured else ""))
            self._update_buttons()
            if self.table.rowCount() != n:
                self.table.setRowCount(n)
                self.table.setVerticalHeaderLabels([str(i) for i in range(n)])
            shown = points_from_lps(item.points, self.space) if n else item.points
            for i in range(n):
                texts = [item.point_labels[i]] + [coordinate_text(v) for v in shown[i]]
                for col, text in enumerate(texts):
                    # Cells are updated in place: replacing one would close an editor open on it.
                    cell = self._cell(i, col)
                    if cell.text() != text:
                        cell.setText(text)
                    if col != LABEL and cell.textAlignment() != NUMBER_ALIGNMENT.value:
                        cell.setTextAlignment(NUMBER_ALIGNMENT)
                    editable = col == LABEL or not item.point_locked[i]
                    flags = Qt.ItemIsEnabled | Qt.ItemIsSelectable
                    self._set_flags(cell, flags | Qt.ItemIsEditable if editable else flags)
                    tip = "" if editable else "Locked: untick Locked to edit"
                    if cell.toolTip() != tip:
                        cell.setToolTip(tip)
                for col, on in ((LOCKED, item.point_locked[i]), (VISIBLE, item.point_visible[i])):
                    cell = self._cell(i, col)
                    self._set_flags(cell, Qt.ItemIsEnabled | Qt.ItemIsUserCheckable | Qt.ItemIsSelectable)
                    state = Qt.Checked if on else Qt.Unchecked
                    # A new cell reads as unchecked but shows no box until a state is set: set it
                    # for an unlocked point too, or its Lock box never appears and cannot be ticked.
                    if cell.data(Qt.CheckStateRole) is None or cell.checkState() != state:
                        cell.setCheckState(state)
        finally:
            self._filling = False

    @staticmethod
    def _measures(item) -> str:
        """A guide's length; an outline's perimeter and area; a line attachment's length and band area."""
        if item.kind != "outline":
            return measures(item.points, ring=False)
        if item.closed and item.along_line:
            text = measures(item.points, ring=False)
            band = item.area
            return text + (f", band area {band.area:.1f} mm²" if band is not None and band.n_cells else "")
        return measures(item.points, ring=True, area=item.area)

    # ------------------------------------------------------------ the tools above the table
    def set_space(self, space: str) -> None:
        """Show (and read edits in) ``space``, "RAS" or "LPS"; remembered for the next start."""
        if space not in (LPS, RAS):
            raise ValueError(f"unknown coordinate system {space!r}")
        self.space = space
        if self.space_box.currentText() != space:
            self.space_box.setCurrentText(space)
        if self.settings is not None:
            self.settings.setValue(SPACE_SETTING, space)
        self.refresh()

    def csv_text(self) -> str:
        """The shown item's points as CSV ("" without an item)."""
        if self.item is None:
            return ""
        return points_csv(self.item.points, self.item.point_labels, self.space)

    def copy_csv(self) -> None:
        QApplication.clipboard().setText(self.csv_text())

    def paste_text(self, text: str) -> bool:
        """Replace the item's points (and labels) with pasted ones, in one undo step; False when refused."""
        item = self.item
        if item is None:
            return False
        try:
            points, labels = parse_points(text, self.space)
        except InputError as exc:
            self.title.setText(f"{item.name}: nothing pasted: {exc.message}")
            return False
        if any(item.is_locked(i) for i in range(len(item.points))):
            self.title.setText(f"{item.name}: nothing pasted: unlock its points first")
            return False
        self.undo_stack.beginMacro(f"Paste {len(points)} points into {item.name}")
        try:
            self.undo_stack.push(SetPoints(self.scene, item, points, f"Paste points into {item.name}"))
            self.undo_stack.push(SetPointAttributes(self.scene, item, f"Label pasted points of {item.name}",
                                                    labels=labels))
        finally:
            self.undo_stack.endMacro()
        return True

    def toggle_lock_all(self) -> None:
        self._set_all("locked", not bool(np.all(self.item.point_locked)) if self.item is not None else True)

    def toggle_show_all(self) -> None:
        self._set_all("visible", not bool(np.all(self.item.point_visible)) if self.item is not None else True)

    def _set_all(self, what: str, on: bool) -> None:
        item = self.item
        if item is None or not len(item.points):
            return
        word = ("Lock" if on else "Unlock") if what == "locked" else ("Show" if on else "Hide")
        flags = np.full(len(item.points), on, dtype=bool)
        self.undo_stack.push(SetPointAttributes(self.scene, item, f"{word} all points of {item.name}",
                                                **{what: flags}))

    def _update_buttons(self) -> None:
        item = self.item
        has = item is not None and len(item.points) > 0
        for b in (self.copy_button, self.lock_button, self.show_button):
            b.setEnabled(has)
        self.paste_button.setEnabled(item is not None)
        if has:
            self.lock_button.setText("Unlock all" if bool(np.all(item.point_locked)) else "Lock all")
            self.show_button.setText("Show all" if not bool(np.any(item.point_visible)) else "Hide all"
                                     if bool(np.all(item.point_visible)) else "Show all")

    @staticmethod
    def _set_flags(cell: QTableWidgetItem, flags) -> None:
        # Only when they change: any change of a cell closes an editor open on it.
        if cell.flags() != flags:
            cell.setFlags(flags)

    def _cell(self, row: int, col: int) -> QTableWidgetItem:
        cell = self.table.item(row, col)
        if cell is None:
            cell = QTableWidgetItem()
            self.table.setItem(row, col, cell)
        return cell

    def _edited(self, cell: QTableWidgetItem) -> None:
        if self._filling or self.item is None:
            return
        self._editing = True
        try:
            self._apply_edit(cell)
        finally:
            self._editing = False

    def _apply_edit(self, cell: QTableWidgetItem) -> None:
        item, i, col = self.item, cell.row(), cell.column()
        if not (0 <= i < len(item.points)):
            return
        if col in (X, Y, Z):
            try:
                value = float(cell.text().replace(",", "."))
                if not np.isfinite(value):
                    raise ValueError
            except ValueError:
                self.title.setText(f"{item.name}, point {i}: {cell.text()!r} is not a number; "
                                   "the point is unchanged.")
                QTimer.singleShot(0, self.refresh)
                return
            shown = points_from_lps(item.points, self.space)
            shown[i, col - X] = value
            pts = points_to_lps(shown, self.space)
            self.undo_stack.push(SetPoints(self.scene, item, pts, f"Set {'xyz'[col - X]} of point {i} of {item.name}"))
        elif col == LABEL:
            labels = list(item.point_labels)
            labels[i] = cell.text()
            self.undo_stack.push(SetPointAttributes(self.scene, item, f"Label point {i} of {item.name}",
                                                    labels=labels))
        elif col in (LOCKED, VISIBLE):
            on = cell.checkState() == Qt.Checked
            flags = (item.point_locked if col == LOCKED else item.point_visible).copy()
            if flags[i] == on:
                return
            flags[i] = on
            word = ("Lock" if on else "Unlock") if col == LOCKED else ("Show" if on else "Hide")
            kw = {"locked": flags} if col == LOCKED else {"visible": flags}
            self.undo_stack.push(SetPointAttributes(self.scene, item, f"{word} point {i} of {item.name}", **kw))
