"""The window's file dialogs: open, import, drop, recent, save, export, pictures and recovery.

Each asks the user what the session needs (a folder, a file, import
options) and hands it to :class:`~musclegui.logic.session.Session`, which
does the work; errors come back as one dialog through the window's
:meth:`~musclegui.widgets.main_window.MainWindow.attempt`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PySide6.QtCore import QPoint, QRect, QStandardPaths
from PySide6.QtGui import QImage, QPainter
from PySide6.QtWidgets import (QApplication, QCheckBox, QDialog, QDialogButtonBox, QFileDialog, QFormLayout,
                               QLabel, QMessageBox, QSpinBox, QVBoxLayout)

from musclegui.logic.scene import BONE, MUSCLE
from musclegui.logic.files import is_protected

MESH_FILTER = "Meshes (*.vtk *.vtp *.stl *.obj *.ply);;All files (*)"
MAX_RECENT = 8


class ImportDialog(QDialog):
    """Mesh-cleaning options shown when a mesh is imported."""

    def __init__(self, path: Path, mesh, parent=None):
        super().__init__(parent)
        self.setWindowTitle(f"Import {path.name}")
        layout = QVBoxLayout(self)
        layout.addWidget(QLabel(f"{path.name}: {mesh.n_points} points, {mesh.n_cells} cells"))
        form = QFormLayout()
        self.keep_largest = QCheckBox("Keep only the largest shell")
        self.keep_largest.setChecked(True)
        self.merge = QCheckBox("Merge duplicate points")
        self.merge.setChecked(True)
        self.decimate = QCheckBox("Decimate to")
        self.target = QSpinBox()
        self.target.setRange(100, 5_000_000)
        self.target.setValue(min(mesh.n_cells, 20000))
        self.decimate.setChecked(mesh.n_cells > 40000)
        form.addRow(self.keep_largest)
        form.addRow(self.merge)
        form.addRow(self.decimate, self.target)
        layout.addLayout(form)
        buttons = QDialogButtonBox(QDialogButtonBox.Ok | QDialogButtonBox.Cancel)
        buttons.accepted.connect(self.accept)
        buttons.rejected.connect(self.reject)
        layout.addWidget(buttons)

    def options(self) -> dict:
        return {"keep_largest": self.keep_largest.isChecked(), "merge": self.merge.isChecked(),
                "target_triangles": int(self.target.value()) if self.decimate.isChecked() else None}


def view_image(viewer) -> QImage:
    """The 3D view alone, rendered now, as a QImage."""
    arr = np.ascontiguousarray(viewer.screenshot()[:, :, :3])
    h, w = arr.shape[:2]
    return QImage(arr.data, w, h, 3 * w, QImage.Format_RGB888).copy()


def save_image(image: QImage, path) -> Path:
    """Write ``image`` to ``path`` (PNG or JPEG by suffix), making its folder."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not image.save(str(path)):
        raise OSError(f"{path}: could not write the image")
    return path


class FileActions:
    """The file side of one window (``window.files``)."""

    def __init__(self, window):
        self.w = window
        self.session = window.session
        self.scene = window.scene
        self.settings = window.settings

    # ------------------------------------------------------------ where
    def start_dir(self) -> str:
        """Where file dialogs start: the project's folder, never the bundled samples; else the documents."""
        docs = QStandardPaths.writableLocation(QStandardPaths.DocumentsLocation)
        folder = self.session.default_folder(docs)
        return str(folder) if folder is not None else ""

    def remember(self, path: Path, recent: bool = True) -> None:
        if not is_protected(path):  # dialogs must never start in the bundled samples
            self.settings.setValue("last_dir", str(path if path.is_dir() else path.parent))
        if not recent:
            return
        files = [str(path)] + [f for f in self.recent_files() if f != str(path)]
        self.settings.setValue("recent", files[:MAX_RECENT])

    def recent_files(self) -> list[str]:
        value = self.settings.value("recent", [])
        if isinstance(value, str):
            value = [value]
        return list(value or [])

    def fill_recent(self) -> None:
        menu = self.w.recent_menu
        menu.clear()
        for f in self.recent_files():
            menu.addAction(f, lambda p=f: self.open_path(p))
        if not self.recent_files():
            menu.addAction("(none)").setEnabled(False)

    # ------------------------------------------------------------- open
    def open_dialog(self) -> None:
        last = str(self.settings.value("last_dir", "")) or self.start_dir()
        folder = QFileDialog.getExistingDirectory(self.w, "Open case folder or project", last)
        if folder:
            self.open_path(folder)

    def open_path(self, path) -> bool:
        """Open a case folder, a project (folder or its project.json) or a mesh as the muscle."""
        path = Path(path)
        if path.is_dir() or path.name == "project.json":
            return self.open_case_folder(path.parent if path.is_file() else path)
        if path.is_file():
            return self.import_mesh(path, MUSCLE, options={}) is not None
        self.w.error("Cannot open", f"{path}: no such file or folder")
        return False

    def open_case_folder(self, folder) -> bool:
        w = self.w
        if not w.may_discard("opening another case"):
            return False
        w.editing.stop_tool()
        w.runner.cancel()
        ok, _ = w.attempt("Cannot open case", self.session.open_case, folder)
        if ok:
            self.remember(Path(folder))
            w.editing.check_guides()
            res = self.scene.result  # a project saved with its result: its warnings as after the run
            w.log_panel.set_warnings("result", self.session.result_warnings(res.decomposition) if res else [])
        return ok

    def import_dialog(self, kind) -> None:
        path, _ = QFileDialog.getOpenFileName(self.w, "Import muscle" if kind == MUSCLE else "Import bone",
                                              str(self.settings.value("last_dir", "")) or self.start_dir(),
                                              MESH_FILTER)
        if path:
            self.import_mesh(path, kind)

    def import_mesh(self, path, kind, options: dict | None = None):
        """Import a mesh as the muscle or a bone.

        ``options`` are :func:`clean_mesh` keyword arguments; None asks the user.
        Returns the new item, or None when the file was bad or the user cancelled.
        """
        path = Path(path)
        ok, mesh = self.w.attempt("Cannot import mesh", self.session.read_mesh, path)
        if not ok:
            return None
        asked = options is None
        if asked:
            dialog = ImportDialog(path, mesh, self.w)
            if dialog.exec() != QDialog.Accepted:
                return None
            options = dialog.options()
        ok, out = self.w.attempt("Cannot import mesh", self.session.add_mesh, path, mesh, kind, options)
        if not ok:
            return None
        item, changes = out
        if changes and asked:
            QMessageBox.information(self.w, f"Imported {path.name}", "What the import changed:\n\n"
                                    + "\n".join(changes))
        self.remember(path.parent, recent=False)
        return item

    def files_dropped(self, paths) -> None:
        """A dropped folder opens as a case, markups are imported, meshes become the muscle (if none yet), then bones."""
        from musclegui.core.io.markups import is_markups_path

        from .interop import import_markups

        for p in map(Path, paths):
            if p.is_dir():
                self.open_case_folder(p)
            elif p.is_file() and is_markups_path(p):
                import_markups(self.w, p)   # Slicer's curves: guides, outlines and lines
            elif p.is_file():
                self.import_mesh(p, MUSCLE if self.scene.muscle is None else BONE)

    # ------------------------------------------------------ save, export
    def save_project(self, folder=None, ask: bool = False) -> bool:
        """Save the project; with no folder yet (or ``ask``) a dialog asks for one, which may be new."""
        if folder is None:
            folder = self.session.project_folder
            if folder is None or ask:
                folder = self.ask_project_folder()
                if folder is None:
                    return False
        ok, _ = self.w.attempt("Cannot save project", self.session.save_project, folder)
        if ok:
            self.remember(Path(folder))
        return ok

    def ask_project_folder(self) -> Path | None:
        """Ask for a project folder; a name typed that does not exist yet is created on save.

        A save dialog rather than getExistingDirectory: the latter cannot
        name a folder that does not exist. Never offers the bundled samples.
        """
        start = Path(self.start_dir() or ".") / self.session.default_project_name()
        while True:
            path, _ = QFileDialog.getSaveFileName(self.w, "Save project into folder", str(start),
                                                  "Project folder (*)", options=QFileDialog.DontConfirmOverwrite)
            if not path:
                return None
            if not is_protected(path):
                return Path(path)
            self.w.error("Cannot save project", f"{path}: inside musclegui's bundled samples, which are never "
                         "written to; choose a folder of your own.")
            if not self.w.interactive:
                return None
            start = Path(QStandardPaths.writableLocation(QStandardPaths.DocumentsLocation) or Path.home()) \
                / self.session.default_project_name()

    def export_fibres(self, path=None) -> bool:
        if self.scene.result is None:
            self.w.error("Nothing to export", "Run the decomposition first.")
            return False
        if path is None:
            start = Path(self.start_dir() or ".") / self.session.default_export_name("fibres", ".vtk")
            path, _ = QFileDialog.getSaveFileName(self.w, "Export fibres", str(start),
                                                  "Legacy VTK 4.2 (*.vtk);;VTK XML PolyData (*.vtp)")
            if not path:
                return False
        ok, _ = self.w.attempt("Cannot export fibres", self.session.export_fibres, path)
        return ok

    def export_areas(self, folder=None) -> list[Path]:
        if folder is None:
            folder = QFileDialog.getExistingDirectory(self.w, "Export attachment areas into folder",
                                                      self.start_dir())
            if not folder:
                return []
        ok, written = self.w.attempt("Cannot export areas", self.session.export_areas, folder)
        return written if ok else []

    def offer_recovery(self, ask=True) -> bool:
        """Offer the autosave of an instance that died; returns True when it was restored."""
        found = self.session.crashed_autosaves()
        if not found:
            return False
        info = found[0]
        if ask:
            answer = QMessageBox.question(
                self.w, "Recover unsaved work?",
                "A musclegui session did not close normally. Restore its automatically saved work"
                + (f" (from {info.get('source')})" if info.get("source") else "") + "?")
            if answer != QMessageBox.Yes:
                from musclegui.logic.autosave import Autosaver
                Autosaver.discard_other(info["folder"])
                return False
        self.w.editing.stop_tool()
        ok, _ = self.w.attempt("Cannot recover", self.session.recover, info)
        if ok:
            self.w.editing.check_guides()
        return ok

    # ---------------------------------------------------------- pictures
    def grab_window(self) -> QImage:
        """The whole window as an image, with the 3D view rendered in."""
        w = self.w
        w.viewer.render()
        image = w.grab().toImage().convertToFormat(QImage.Format_RGB888)
        view = view_image(w.viewer)
        widget = w.viewer.widget
        painter = QPainter(image)
        painter.drawImage(QRect(widget.mapTo(w, QPoint(0, 0)), widget.size()), view)
        painter.end()
        return image

    def save_screenshot(self, path) -> Path:
        return save_image(self.grab_window(), path)

    def screenshot_dialog(self) -> None:
        path, _ = QFileDialog.getSaveFileName(self.w, "Save screenshot", "musclegui.png", "PNG (*.png)")
        if path:
            self.w.log(f"Screenshot saved to {self.save_screenshot(path)}.")

    def save_view_dialog(self) -> Path | None:
        docs = QStandardPaths.writableLocation(QStandardPaths.DocumentsLocation) or str(Path.home())
        path, _ = QFileDialog.getSaveFileName(self.w, "Save 3D view", str(Path(docs) / "musclegui-view.png"),
                                              "PNG (*.png);;JPEG (*.jpg)")
        if not path:
            return None
        try:
            out = save_image(view_image(self.w.viewer), path)
        except OSError as exc:
            QMessageBox.warning(self.w, "Cannot save the view", str(exc))
            return None
        self.w.log(f"3D view saved to {out}.")
        return out

    def copy_view(self) -> QImage:
        image = view_image(self.w.viewer)
        QApplication.clipboard().setImage(image)
        self.w.statusBar().showMessage(f"3D view copied ({image.width()}×{image.height()}).", 5000)
        return image
