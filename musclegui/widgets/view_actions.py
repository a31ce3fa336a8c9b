"""What the window offers about the 3D view: standard views, saving and copying the view, the Splits
list, highlighting what a warning is about, the help text and the status-bar layout.

The window calls :func:`install` once after building its own actions and
docks; everything here talks to the window only through the attributes it
documents (``viewer``, ``scene``, ``log_panel``, ``data_tree`` ...), so the
window can change underneath.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PySide6.QtCore import QStandardPaths, Qt
from PySide6.QtGui import QAction, QImage, QKeySequence
from PySide6.QtWidgets import QApplication, QDockWidget, QFileDialog, QMessageBox, QSizePolicy

from .panels.splits import SplitsPanel
from musclegui.logic.scene import RESULT
from .view.camera import VIEW_KEYS, VIEWS

#: Toolbar letters of the standard views (Slicer's 3D-view controller uses the same).
VIEW_LETTERS = {"anterior": "A", "posterior": "P", "left": "L", "right": "R", "superior": "S", "inferior": "I"}

VIEW_HELP = (
    "Standard views (toolbar A P L R S I): 1 looks from anterior, Ctrl+1 from posterior, 3 from the left, "
    "Ctrl+3 from the right, 7 from superior, Ctrl+7 from inferior. Ctrl+R (or R in the view) resets the "
    "orientation to the anterior view and fits everything. Ctrl+P saves the 3D view as a picture, "
    "Ctrl+Shift+C copies it. Escape clears a fibre highlight.")


def view_image(viewer) -> QImage:
    """The 3D view alone, rendered now, as a QImage."""
    arr = np.ascontiguousarray(viewer.screenshot()[:, :, :3])
    h, w = arr.shape[:2]
    return QImage(arr.data, w, h, 3 * w, QImage.Format_RGB888).copy()


def save_view(viewer, path) -> Path:
    """Write the 3D view (without the window around it) to ``path`` (PNG or JPEG by suffix)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not view_image(viewer).save(str(path)):
        raise OSError(f"{path}: could not write the image")
    return path


def copy_view(viewer) -> QImage:
    """Put the 3D view on the clipboard; returns the image."""
    image = view_image(viewer)
    QApplication.clipboard().setImage(image)
    return image


def unwrap(text: str) -> str:
    """Join hard-wrapped lines into paragraphs, so that a dialog wraps at its own width, not mid-sentence."""
    paragraphs = [" ".join(line.strip() for line in p.splitlines()) for p in text.strip().split("\n\n")]
    return "\n\n".join(p for p in paragraphs if p)


class ViewActions:
    """The view actions, dock and reactions installed into one window (see :func:`install`)."""

    def __init__(self, window):
        self.window = window
        self.viewer = window.viewer
        self.view_actions: dict[str, QAction] = {}
        self._build_views()
        self._build_picture_actions()
        self._build_splits()
        self._wire_warnings()
        self._fix_status_bar()
        self._replace_help()

    # ---------------------------------------------------------------- views
    def _build_views(self) -> None:
        w = self.window
        tb = w.addToolBar("Views")
        tb.setObjectName("views_toolbar")
        menu = self._view_menu()
        for name in VIEWS:
            a = QAction(VIEW_LETTERS[name], w)
            a.setShortcut(QKeySequence(VIEW_KEYS[name]))
            tip = f"Look from {name}"
            a.setToolTip(f"{tip} ({VIEW_KEYS[name]})")
            a.setStatusTip(tip)
            a.setText(VIEW_LETTERS[name])
            a.setIconText(VIEW_LETTERS[name])
            a.triggered.connect(lambda _checked=False, n=name: self.viewer.standard_view(n))
            a.setObjectName(f"view_{name}")
            tb.addAction(a)
            w.addAction(a)  # shortcuts work wherever the focus is
            if menu is not None:
                menu.addAction(a)
            self.view_actions[name] = a
        reset = getattr(w, "act_reset_camera", None)
        if reset is not None:
            reset.setToolTip("Reset the orientation (anterior view) and fit everything (Ctrl+R)")
            reset.setStatusTip("Reset the orientation (anterior view) and fit everything")

    def _view_menu(self):
        for a in self.window.menuBar().actions():
            if a.menu() is not None and a.text().replace("&", "") == "View":
                return a.menu()
        return None

    # ------------------------------------------------------- picture, copy
    def _build_picture_actions(self) -> None:
        w = self.window
        old = getattr(w, "act_screenshot", None)
        if old is not None:
            # Ctrl+P is the 3D view's (as in Slicer); the whole window keeps its menu entry.
            old.setShortcut(QKeySequence("Ctrl+Shift+P"))
            old.setText("Save window screens&hot…")
        self.act_save_view = QAction("Save 3D &view…", w)
        self.act_save_view.setShortcut(QKeySequence("Ctrl+P"))
        self.act_save_view.setStatusTip("Save a picture of the 3D view only")
        self.act_save_view.triggered.connect(lambda: self.save_view_dialog())
        self.act_copy_view = QAction("&Copy view", w)
        self.act_copy_view.setShortcut(QKeySequence("Ctrl+Shift+C"))
        self.act_copy_view.setStatusTip("Copy a picture of the 3D view to the clipboard")
        self.act_copy_view.triggered.connect(lambda: self.copy_view())
        for a in (self.act_save_view, self.act_copy_view):
            w.addAction(a)
        menu = self._menu("File")
        if menu is not None:
            before = old if old is not None and old in menu.actions() else None
            menu.insertActions(before, [self.act_save_view, self.act_copy_view]) if before else \
                menu.addActions([self.act_save_view, self.act_copy_view])
        edit = self._menu("Edit")
        if edit is not None:
            edit.addAction(self.act_copy_view)

    def _menu(self, title):
        for a in self.window.menuBar().actions():
            if a.menu() is not None and a.text().replace("&", "") == title:
                return a.menu()
        return None

    def default_picture_path(self) -> Path:
        docs = QStandardPaths.writableLocation(QStandardPaths.DocumentsLocation) or str(Path.home())
        return Path(docs) / "musclegui-view.png"

    def save_view_dialog(self) -> Path | None:
        path, _ = QFileDialog.getSaveFileName(self.window, "Save 3D view", str(self.default_picture_path()),
                                              "PNG (*.png);;JPEG (*.jpg)")
        if not path:
            return None
        try:
            out = save_view(self.viewer, path)
        except OSError as exc:
            QMessageBox.warning(self.window, "Cannot save the view", str(exc))
            return None
        self._log(f"3D view saved to {out}.")
        return out

    def copy_view(self) -> QImage:
        image = copy_view(self.viewer)
        self.window.statusBar().showMessage(f"3D view copied ({image.width()}×{image.height()}).", 5000)
        return image

    # ---------------------------------------------------------------- splits
    def _build_splits(self) -> None:
        w = self.window
        self.splits = SplitsPanel()
        log_panel = getattr(w, "log_panel", None)
        if log_panel is not None:
            # A tab beside Log and Warnings: the splits are read with the log that counts them.
            log_panel.addTab(self.splits, "Splits")
        else:
            dock = QDockWidget("Splits", w)
            dock.setObjectName("splits_dock")
            dock.setWidget(self.splits)
            w.addDockWidget(Qt.BottomDockWidgetArea, dock)
        w.scene.itemAdded.connect(self._result_changed)
        w.scene.itemRemoved.connect(self._result_removed)
        self.splits.splitActivated.connect(self.focus_split)

    def _result_changed(self, item) -> None:
        if item.kind == RESULT:
            self.splits.set_result(item.decomposition)
            log_panel = getattr(self.window, "log_panel", None)
            if log_panel is not None:
                log_panel.set_count(self.splits, "Splits",
                                    len(item.decomposition.splits) if item.decomposition is not None else 0)

    def _result_removed(self, item) -> None:
        if item.kind == RESULT and self.window.scene.result is None:
            self.splits.set_result(None)
            log_panel = getattr(self.window, "log_panel", None)
            if log_panel is not None:
                log_panel.set_count(self.splits, "Splits", 0)

    def focus_split(self, i: int) -> None:
        """Look at split ``i`` of the current result and mark it."""
        res = self.window.scene.result
        dec = res.decomposition if res is not None else None
        if dec is None or not (0 <= i < len(dec.splits)):
            return
        s = dec.splits[i]
        a, b = np.asarray(s.edge_a, float), np.asarray(s.edge_b, float)
        pts = [p for p in (a, b) if np.isfinite(p).all()]
        grid = np.asarray(dec.top_grid)
        if grid.ndim == 3 and 0 <= s.slice < grid.shape[1]:
            pts.extend(grid[:, s.slice])
        self.viewer.mark_split(a, b)
        if pts:
            self.viewer.focus_points(np.asarray(pts))
        self.window.statusBar().showMessage(
            f"Split {i}: slice {s.slice}, between guides {s.gap} and {s.gap + 1}, "
            f"t_a {s.t_a:.3f}, t_b {s.t_b:.3f}", 10000)

    # -------------------------------------------------------------- warnings
    def _wire_warnings(self) -> None:
        log_panel = getattr(self.window, "log_panel", None)
        if log_panel is not None:
            log_panel.warningActivated.connect(self.highlight_warning)

    def highlight_warning(self, payload) -> None:
        """Show what a clicked warning is about: its fibres highlighted and the others faded, or its guide selected."""
        if not payload:
            return
        kind = payload[0]
        if kind == "fibre":
            self.viewer.highlight_fibres([int(payload[1])], isolate=True)
        elif kind == "notice":
            n = payload[1]
            fibres = [int(i) for i in getattr(n, "fibres", ()) or ()]
            if fibres:
                self.viewer.highlight_fibres(fibres, isolate=True)
        elif kind == "guide":
            item = self.window.scene.by_uid(payload[1])
            if item is not None:
                self.select_item(item)

    def select_item(self, item) -> None:
        """Select an item in the Data tree and the guide list (which starts editing it, as a click there does)."""
        tree = getattr(self.window, "data_tree", None)
        if tree is not None and hasattr(tree, "row_for"):
            row = tree.row_for(item)
            if row is not None:
                tree.setCurrentItem(row)
        guides = getattr(self.window, "guide_list", None)
        if guides is not None and hasattr(guides, "select"):
            guides.select(item)

    # ------------------------------------------------------------ status, help
    def _fix_status_bar(self) -> None:
        label = getattr(self.window, "tool_label", None)
        if label is not None:
            # Long tool hints are cut at the status bar's room instead of pushing into the readout.
            label.setSizePolicy(QSizePolicy.Ignored, QSizePolicy.Preferred)
            label.setMinimumWidth(0)
        coords = getattr(self.window, "coords", None)
        if coords is not None:
            coords.setAlignment(Qt.AlignRight | Qt.AlignVCenter)
            coords.setContentsMargins(12, 0, 6, 0)

    def _replace_help(self) -> None:
        for a in self.window.findChildren(QAction):
            if a.shortcut() == QKeySequence("F1"):
                try:
                    a.triggered.disconnect()
                except (RuntimeError, TypeError):
                    pass
                a.triggered.connect(lambda _checked=False: self.show_help())
                break

    def help_text(self) -> str:
        from . import main_window

        text = unwrap(getattr(main_window, "HELP_TEXT", ""))
        text = text.replace("R resets the camera", "Ctrl+R resets the orientation and fits everything")
        return f"{text}\n\n{VIEW_HELP}"

    def show_help(self) -> QMessageBox:
        """The mouse-and-key help, in paragraphs the dialog wraps itself (not modal: the view stays usable)."""
        box = QMessageBox(QMessageBox.Information, "Mouse and keys", self.help_text(), QMessageBox.Close,
                          self.window)
        box.setAttribute(Qt.WA_DeleteOnClose)
        # QMessageBox sizes itself from its text; a fixed width keeps paragraphs readable. Only the
        # text's label: given to every QLabel, the icon's was 560 px wide too and pushed the text
        # out of the box on the right.
        box.setStyleSheet("QLabel#qt_msgbox_label { min-width: 560px; }")
        box.open()
        self.help_box = box
        return box

    def _log(self, message: str) -> None:
        log = getattr(self.window, "log", None)
        if callable(log):
            log(message)


def install(window) -> ViewActions:
    """Add the view actions, the Splits dock and the warning highlights to ``window``; keep the result."""
    window.view_actions = ViewActions(window)
    return window.view_actions


__all__ = ["ViewActions", "copy_view", "install", "save_view", "unwrap", "view_image"]
