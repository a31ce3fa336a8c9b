"""The Data tree: every scene item with an eye toggle, colour, opacity and a context menu."""

from __future__ import annotations

from PySide6.QtCore import Qt, Signal
from PySide6.QtGui import QBrush, QColor, QIcon, QPixmap
from PySide6.QtWidgets import (QColorDialog, QDoubleSpinBox, QHeaderView, QInputDialog, QMenu, QMessageBox,
                               QTreeWidget,
                               QTreeWidgetItem)

from musclegui.core.model import Side

from musclegui.logic.scene import BONE, GUIDE, MUSCLE, OUTLINE, RESULT, Change, Scene

GROUP_TITLES = [(MUSCLE, "Muscle"), (BONE, "Bones"), (GUIDE, "Guide fibres"), (OUTLINE, "Attachment areas"),
                (RESULT, "Results")]
UID_ROLE = Qt.UserRole + 1
KIND_ROLE = Qt.UserRole + 2


def _swatch(colour) -> QIcon:
    pm = QPixmap(14, 14)
    pm.fill(QColor.fromRgbF(*colour[:3]))
    return QIcon(pm)


class DataTree(QTreeWidget):
    """Lists the scene; edits go back through the owner's callbacks (undoable where it matters).

    Signals
    -------
    renameRequested(object, str), deleteRequested(object), focusRequested(object),
    editPointsRequested(object), newOutlineRequested(object, object)  (bone item, Side),
    selectionChangedTo(object),
    folderActionRequested(str, str)
        A folder's menu: (kind, ``"show"`` / ``"hide"`` / ``"delete"``) for every item in it.
    """

    renameRequested = Signal(object, str)
    deleteRequested = Signal(object)
    focusRequested = Signal(object)
    editPointsRequested = Signal(object)
    newOutlineRequested = Signal(object, object)
    areaSettingsRequested = Signal(object, dict)
    selectionChangedTo = Signal(object)
    folderActionRequested = Signal(str, str)

    def __init__(self, scene: Scene, parent=None):
        super().__init__(parent)
        self.scene = scene
        self.setColumnCount(3)
        self.setHeaderLabels(["Name", "Colour", "Opacity"])
        self.header().setSectionResizeMode(0, QHeaderView.Stretch)
        self.header().setSectionResizeMode(1, QHeaderView.ResizeToContents)
        self.header().setSectionResizeMode(2, QHeaderView.ResizeToContents)
        self.header().setStretchLastSection(False)
        self._updating = True
        self.setContextMenuPolicy(Qt.CustomContextMenu)
        self.customContextMenuRequested.connect(self._menu)
        self.itemChanged.connect(self._on_item_changed)
        self.itemDoubleClicked.connect(self._on_double_click)
        self.currentItemChanged.connect(lambda cur, _prev: self.selectionChangedTo.emit(self.scene_item(cur)))
        self.groups: dict[str, QTreeWidgetItem] = {}
        for kind, title in GROUP_TITLES:
            g = QTreeWidgetItem(self, [title])
            g.setFlags(Qt.ItemIsEnabled)
            font = g.font(0)
            font.setBold(True)
            g.setFont(0, font)
            g.setExpanded(True)
            g.setData(0, KIND_ROLE, kind)
            g.setToolTip(0, "Right-click to show, hide or delete everything in this folder.")
            self.groups[kind] = g
        self.rows: dict[int, QTreeWidgetItem] = {}
        self._updating = False
        scene.itemAdded.connect(self._on_added)
        scene.itemRemoved.connect(self._on_removed)
        scene.orderChanged.connect(self.rebuild)
        scene.itemChanged.connect(self._on_scene_changed)

    def scene_item(self, row):
        if row is None:
            return None
        uid = row.data(0, UID_ROLE)
        return self.scene.by_uid(uid) if uid is not None else None

    def row_for(self, item) -> QTreeWidgetItem | None:
        return self.rows.get(item.uid)

    def _label(self, item) -> str:
        if item.kind == GUIDE:
            i = self.scene.index_in_kind(item)
            return f"{i}: {item.name}  ({len(item.points)} pts)"
        if item.kind == OUTLINE:
            bone = item.bone.name if item.bone is not None else "no bone"
            if item.along_line:
                state = "line" if item.area is not None else ("being drawn" if not item.closed else "no band")
                state += ", auto" if item.line is None else ""  # its shape made it a line
            else:
                state = "area" if item.area is not None else ("open" if not item.closed else "no area")
            flag = " ⚠ fallback" if item.fallback else ""
            share = f", share {100 * item.share:.0f} %" if item.share is not None else ""
            # Names given by the loader already say the side ("START 0"); only others get a tag.
            side = "" if item.side.name in item.name.upper() else f" [{item.side.name}]"
            return f"{item.name}{side} on {bone}: {state}{share}{flag}"
        if item.kind == RESULT:
            d = item.decomposition
            return f"{item.name}  ({d.n_fibres} fibres)" if d is not None else item.name
        return item.name

    def rebuild(self, *_):
        self._updating = True
        current = self.scene_item(self.currentItem())
        for g in self.groups.values():
            for row in g.takeChildren():
                w = self.itemWidget(row, 2)
                if w is not None:
                    w.deleteLater()
        self.rows.clear()
        for item in self.scene.items:
            self._add_row(item, self.groups[item.kind].childCount())
        if current is not None and current.uid in self.rows:
            self.setCurrentItem(self.rows[current.uid])
        self._updating = False

    def _add_row(self, item, index: int) -> None:
        """Put ``item``'s row at ``index`` in its folder, with its eye, swatch and opacity box."""
        row = QTreeWidgetItem([self._label(item)])
        self.groups[item.kind].insertChild(index, row)
        row.setData(0, UID_ROLE, item.uid)
        row.setFlags(Qt.ItemIsEnabled | Qt.ItemIsSelectable | Qt.ItemIsUserCheckable)
        row.setCheckState(0, Qt.Checked if item.visible else Qt.Unchecked)
        row.setToolTip(0, "Tick to show, untick to hide. Right-click for more.")
        if item.kind != RESULT:
            row.setIcon(1, _swatch(item.colour))
            row.setToolTip(1, "Double-click to change the colour")
        if item.kind == OUTLINE and item.reason:
            row.setToolTip(0, item.reason)
            row.setForeground(0, QBrush(QColor("#e0a040")))
        spin = QDoubleSpinBox()
        spin.setRange(0.0, 1.0)
        spin.setSingleStep(0.1)
        spin.setDecimals(2)
        spin.setValue(item.opacity)
        spin.setToolTip("Opacity")
        spin.valueChanged.connect(lambda v, it=item: self.scene.set_style(it, opacity=v))
        self.setItemWidget(row, 2, spin)
        self.rows[item.uid] = row

    def _on_added(self, item, *_):
        # An item added last of its kind (every live re-run adds a result) gets one new row:
        # rebuilding all rows and their opacity boxes cost time and a repaint of the whole tree
        # before the new fibres reached the screen (docs/performance.md, live drag). One put
        # in between renumbers the guides after it: all rows are rebuilt.
        group = self.groups[item.kind]
        same_kind = self.scene.of_kind(item.kind)
        if item.uid in self.rows or not same_kind or same_kind[-1] is not item \
                or group.childCount() != len(same_kind) - 1:
            self.rebuild()
            return
        self._updating = True
        self._add_row(item, group.childCount())
        self._updating = False

    def _on_removed(self, item, *_):
        # A result is removed just before its successor is added (every live re-run): take out
        # its row only; a whole rebuild here made the new fibres' frame wait
        # (docs/performance.md, live drag).
        row = self.rows.pop(item.uid, None) if item.kind == RESULT else None
        if row is None or row.parent() is None:
            self.rebuild()
            return
        self._updating = True
        w = self.itemWidget(row, 2)
        if w is not None:
            w.deleteLater()
        row.parent().removeChild(row)
        self._updating = False

    def _on_scene_changed(self, item, what):
        row = self.rows.get(item.uid)
        if row is None or what == Change.PREVIEW:
            return
        self._updating = True
        label = self._label(item)
        if row.text(0) != label:
            row.setText(0, label)
        # A moved point (every live release) changes neither the eye nor the colour: a new swatch
        # icon was half of this handler's time, which the release's run waited for.
        if what not in (Change.POINTS, Change.NAME):
            row.setCheckState(0, Qt.Checked if item.visible else Qt.Unchecked)
            if item.kind != RESULT:
                row.setIcon(1, _swatch(item.colour))
        if item.kind == OUTLINE:
            row.setToolTip(0, item.reason or "")
        self._updating = False

    def _on_item_changed(self, row, column):
        if self._updating or column != 0:
            return
        item = self.scene_item(row)
        if item is not None:
            visible = row.checkState(0) == Qt.Checked
            if visible != item.visible:
                self.scene.set_style(item, visible=visible)

    def _on_double_click(self, row, column):
        item = self.scene_item(row)
        if item is None:
            return
        if column == 1 and item.kind != RESULT:
            self.choose_colour(item)
        elif column == 0:
            self.focusRequested.emit(item)

    def choose_colour(self, item):
        c = QColorDialog.getColor(QColor.fromRgbF(*item.colour[:3]), self, f"Colour of {item.name}")
        if c.isValid():
            self.scene.set_style(item, colour=(c.redF(), c.greenF(), c.blueF()))

    def folder_menu(self, kind: str) -> QMenu:
        """The menu of a folder row: show all, hide all, delete all (each one undoable step)."""
        menu = QMenu(self)
        items = self.scene.of_kind(kind)
        title = dict(GROUP_TITLES)[kind].lower()
        for text, action in ((f"Show all {title}", "show"), (f"Hide all {title}", "hide"),
                             (f"Delete all {title}…" if kind != RESULT else f"Delete all {title}", "delete")):
            a = menu.addAction(text, lambda act=action: self._folder_action(kind, act))
            a.setEnabled(bool(items))
            a.setData(action)
        return menu

    def _folder_action(self, kind: str, action: str) -> None:
        if action == "delete" and kind != RESULT:
            n = len(self.scene.of_kind(kind))
            title = dict(GROUP_TITLES)[kind].lower()
            if QMessageBox.question(self, "Delete all", f"Delete all {n} {title}? (Ctrl+Z brings them back.)") \
                    != QMessageBox.Yes:
                return
        self.folderActionRequested.emit(kind, action)

    def _menu(self, pos):
        row = self.itemAt(pos)
        if row is not None and row.data(0, KIND_ROLE) is not None:
            self.folder_menu(row.data(0, KIND_ROLE)).exec(self.viewport().mapToGlobal(pos))
            return
        item = self.scene_item(row)
        if item is None:
            return
        menu = QMenu(self)
        menu.addAction("Focus camera", lambda: self.focusRequested.emit(item))
        if item.kind in (GUIDE, OUTLINE):
            menu.addAction("Edit points", lambda: self.editPointsRequested.emit(item))
        if item.kind == BONE:
            menu.addAction("New START outline on this bone", lambda: self.newOutlineRequested.emit(item, Side.START))
            menu.addAction("New END outline on this bone", lambda: self.newOutlineRequested.emit(item, Side.END))
        if item.kind == OUTLINE:
            self._area_menu(menu, item)
        menu.addSeparator()
        menu.addAction("Rename…", lambda: self._rename(item))
        if item.kind != RESULT:
            menu.addAction("Colour…", lambda: self.choose_colour(item))
        menu.addAction("Delete", lambda: self.deleteRequested.emit(item))
        menu.exec(self.viewport().mapToGlobal(pos))

    def _area_menu(self, menu: QMenu, item) -> None:
        """An area's settings (saved in case.json): line or ring, and its share of the side's fibres."""
        from musclegui.core.method.lines import is_line

        menu.addSeparator()
        line = menu.addAction("Line attachment")
        line.setCheckable(True)
        by_shape = item.line is None
        line.setChecked(is_line(item.points, getattr(item.bone, "mesh", None), item.line))
        line.setToolTip("Fibres end along a band on the bone, in order (unchecked: a ring cut out of the bone)"
                        + (" — now decided by the outline's shape" if by_shape else ""))
        line.toggled.connect(lambda on: self.areaSettingsRequested.emit(item, {"line": bool(on)}))
        if not by_shape:
            menu.addAction("Line or ring: by its shape",
                           lambda: self.areaSettingsRequested.emit(item, {"line": None}))
        shown = "by its surface" if item.share is None else f"{100 * item.share:.0f} %"
        menu.addAction(f"Share of its side's fibres ({shown})…", lambda: self._ask_share(item))

    def _ask_share(self, item) -> None:
        current = 100.0 * item.share if item.share is not None else 0.0
        value, ok = QInputDialog.getDouble(self, "Share of the side's fibres",
                                           f"{item.name}: share of its side's fibres, in % (0 = by its surface):",
                                           current, 0.0, 100.0, 1)
        if ok:
            self.areaSettingsRequested.emit(item, {"share": None if value == 0 else value / 100.0})

    def _rename(self, item):
        name, ok = QInputDialog.getText(self, "Rename", "New name:", text=item.name)
        if ok and name.strip():
            self.renameRequested.emit(item, name.strip())
