"""The main window: 3D view in the centre, docks around it, menus, undo stack, autosave."""

from __future__ import annotations

import sys

from pathlib import Path

import numpy as np
from PySide6.QtCore import QPoint, QRect, QSettings, QStandardPaths, Qt, QTimer
from PySide6.QtGui import QAction, QImage, QKeySequence, QPainter
from PySide6.QtWidgets import (QCheckBox, QDialog, QDialogButtonBox, QDockWidget, QFileDialog, QFormLayout,
                               QInputDialog, QLabel, QMainWindow, QMessageBox, QProgressBar, QPushButton,
                               QScrollArea, QSpinBox, QStyle, QTabWidget, QVBoxLayout)

from musclegui.core.coords import points_from_lps
from musclegui.core.errors import MuscleGuiError
from musclegui.core.model import Side
from musclegui.logic.session import EDIT_DELAY_MS, Session

from . import engine as engine_module
from .jobs import JobRunner
from .panels.data_tree import DataTree
from .panels.guides import GuideList, resample_on_surface
from .panels.inspect import InspectPanel
from .panels.log import LogPanel
from .panels.parameters import ParametersPanel
from .problems import guide_problems
from .runner import Runner
from .panels.point_table import PointTable
from .panels.quality import QualityPanel
from musclegui.logic.scene import BONE, MUSCLE, RESULT, Change, GuideItem, MeshItem, OutlineItem
from .tools.points import PointTool
from .view import Viewer
from .panels.elided_label import ElidedLabel
from .view_actions import install as install_view_actions

HELP_TEXT = """\
View: left-drag rotates, right-drag or wheel zooms, middle-drag pans, R resets the camera.

Guide fibre (G): left-click points on the muscle from START to END. Only the muscle
can be picked; a click that rotates the camera places nothing. Enter or a
double-click finishes.

Outline (A for START, Shift+A for END): pick a bone in the Data tree, then click a
ring of points on it. Enter, a double-click or a click on the first point closes
the ring and cuts the area out.

Line attachment (L for START, Shift+L for END): click points along a bony line (a
crest, the linea aspera); Enter or a double-click finishes. Its fibres end on a band
along the line, in order. Right-click an area in the Data tree to make it a line or a
ring, or to set its share of the side's fibres.

Suggest guides (Ctrl+Shift+G, Tools menu or toolbar): replaces the guide fibres with
as many as the spin box next to it says, following the muscle from its START to its
END areas; Ctrl+Z brings the previous guides back.

Editing (select a guide or outline in the Data tree or Guide fibres list): drag a
point to move it along the surface, Ctrl+click inserts a point on the nearest
segment, right-click or Delete removes one. Ctrl+Z / Ctrl+Shift+Z undo and redo.
The Control points dock edits labels and coordinates and locks or hides points.
A click that places nothing says why in the status bar; Escape before the first
point removes the new item, and Escape (wherever the focus is) leaves editing; a
click on a fibre while editing shows its values. Right-click a Data folder to
show, hide or delete all.

Run: F5 runs, Shift+F5 cancels, F6 toggles live re-running after each edit.
Click a fibre to see its values; click a warning to look at what it is about."""

MESH_FILTER = "Meshes (*.vtk *.vtp *.stl *.obj *.ply);;All files (*)"
MAX_RECENT = 8

#: How long live mode holds the frame after an edit for the new result (ms).
LIVE_HOLD_MS = 250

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


class MainWindow(QMainWindow):
    """The musclegui window: shows a :class:`~musclegui.logic.session.Session` and asks the user.

    What is opened, cut, saved, exported and autosaved, and what live mode
    does after an edit, is decided by the session (Qt-free); the window adds
    dialogs, the 3D view, the panels and the worker threads.

    Parameters
    ----------
    settings : QSettings, optional
        Where layout and recent files are remembered (tests pass their own).
    autosave_base : str or Path, optional
        Folder for the autosave; default the platform's app-data folder.
        ``False`` disables autosave.
    """

    def __init__(self, settings: QSettings | None = None, autosave_base=None, parent=None):
        super().__init__(parent)
        self.settings = settings if settings is not None else QSettings("musclegui", "musclegui")
        if autosave_base is None:
            autosave_base = QStandardPaths.writableLocation(QStandardPaths.AppDataLocation) or None
        self.autosave_base = Path(autosave_base) if autosave_base else None
        self.session = Session(self.autosave_base)
        #: The engine process: decompositions and jobs are computed there, so VTK stays on this thread.
        self.engine = engine_module.make_engine_bridge(self)
        self.engine.warm_up()
        self.jobs = JobRunner(self.engine, self)
        self.session.submit = self.jobs.submit
        self.scene = self.session.scene
        self.undo_stack = self.session.undo
        self.viewer = Viewer(self.scene, self)
        self.setCentralWidget(self.viewer.widget)
        # The docks must never squeeze the 3D view away.
        self.viewer.widget.setMinimumSize(240, 180)
        self._closing = False
        self._ending_on_signal = False
        #: The autosave folder kept for the next start when the window ended on a signal with unsaved work.
        self.kept_for_recovery: Path | None = None
        #: Ask to save unsaved edits on close (off for tests and screenshots).
        self.confirm_close = True
        self.interactive = True  # False: report errors on stderr, not in modal dialogs
        self.guide_problems = []

        self.guide_tool = PointTool(self.scene, self.undo_stack, self.viewer.pick_surface,
                                    self.viewer.world_to_display, ring=False, on_finished=self._tool_finished,
                                    on_miss=self._explain_miss)
        self.outline_tool = PointTool(self.scene, self.undo_stack, self.viewer.pick_surface,
                                      self.viewer.world_to_display, ring=True, on_finished=self._tool_finished,
                                      on_miss=self._explain_miss)

        self.runner = Runner(self._make_input, parent=self, make_ahead_input=self._make_ahead_input,
                             engine=self.engine)
        self.runner.started.connect(self._run_started)
        self.runner.progress.connect(self._run_progress)
        self.runner.drafted.connect(self._run_drafted)
        self.runner.finished.connect(self._run_finished)
        self.runner.failed.connect(self._run_failed)
        self.runner.cancelled.connect(self._run_cancelled)
        self.runner.busyChanged.connect(self._busy_changed)
        self.runner.workingChanged.connect(lambda busy: self.jobs.hold() if busy else self.jobs.release())
        self._cancelled = False  # the user cancelled: no progress is shown until the next run starts

        self._build_docks()
        self._build_actions()
        self._build_status()
        install_view_actions(self)

        self._problem_timer = QTimer(self)
        self._problem_timer.setSingleShot(True)
        self._problem_timer.setInterval(150)
        self._problem_timer.timeout.connect(self.check_guides)
        self._autosave_timer = QTimer(self)
        self._autosave_timer.setInterval(30_000)
        self._autosave_timer.timeout.connect(self.autosave)
        if self.autosave_base is not None:
            self._autosave_timer.start()

        s = self.session
        s.logged.connect(self.log)
        s.status.connect(lambda text, ms: self.statusBar().showMessage(text, ms))
        s.modifiedChanged.connect(lambda modified: self.setWindowModified(modified))
        s.titleChanged.connect(self._set_title)
        s.paramsLoaded.connect(lambda params: self.parameters.set_parameters(params))
        s.runRequested.connect(self._live_run)
        s.aheadRequested.connect(self.runner.prepare)
        s.cameraResetRequested.connect(lambda: self.viewer.reset_camera())
        s.cameraFitRequested.connect(lambda: self.viewer.fit_camera())
        self.scene.edited.connect(lambda: self._problem_timer.start())
        self.scene.itemRemoved.connect(self._on_item_removed)
        self.scene.itemAdded.connect(self._on_item_added)
        self.scene.itemChanged.connect(self._on_item_changed)
        self.viewer.hovered.connect(self._show_hover)
        self.viewer.fibrePicked.connect(self._fibre_picked)
        # One selected point in the view and in the control-point table, as in Slicer's Markups.
        self.viewer.pointSelected.connect(lambda item, i: self.point_table.select_point(item, i))
        self.point_table.rowSelected.connect(lambda item, i: self.viewer.select_point(item, i))
        self.viewer.filesDropped.connect(self._files_dropped)
        self._set_title("")
        self.resize(1400, 900)
        self.fit_docks()
        self._restore_layout()

    # the logic layer's state, for older callers
    @property
    def project_folder(self) -> Path | None:
        return self.session.project_folder

    def _set_title(self, name: str) -> None:
        # [*] is where Qt draws the modified marker (setWindowModified).
        self.setWindowTitle(f"{name}[*] — musclegui" if name else "musclegui[*]")

    def fit_docks(self) -> None:
        """Give the docks a share of the window that leaves most of it to the 3D view."""
        side = max(200, min(340, int(0.22 * self.width())))
        self.resizeDocks([self.data_dock, self.params_dock], [side, side], Qt.Horizontal)
        self.resizeDocks([self.log_dock], [max(90, min(170, int(0.16 * self.height())))], Qt.Vertical)

    # ================================================================= layout
    def _dock(self, title, widget, area, name, scroll=False):
        dock = QDockWidget(title, self)
        dock.setObjectName(name)
        if scroll:
            # A scroll area lets the dock shrink below the form's natural height.
            area_widget = QScrollArea()
            area_widget.setWidgetResizable(True)
            area_widget.setFrameShape(QScrollArea.NoFrame)
            area_widget.setWidget(widget)
            widget = area_widget
        dock.setWidget(widget)
        self.addDockWidget(area, dock)
        return dock

    def _build_docks(self):
        self.data_tree = DataTree(self.scene)
        self.guide_list = GuideList(self.scene)
        left = QTabWidget()
        left.addTab(self.data_tree, "Data")
        left.addTab(self.guide_list, "Guide fibres")
        self.left_tabs = left
        self.data_dock = self._dock("Data", left, Qt.LeftDockWidgetArea, "data_dock")
        self.point_table = PointTable(self.scene, self.undo_stack, settings=self.settings)
        self.points_dock = self._dock("Control points", self.point_table, Qt.LeftDockWidgetArea, "points_dock")
        self.parameters = ParametersPanel()
        self.params_dock = self._dock("Decomposition parameters", self.parameters, Qt.RightDockWidgetArea,
                                      "params_dock", scroll=True)
        self.inspect = InspectPanel()
        self.inspect_dock = self._dock("Inspect", self.inspect, Qt.RightDockWidgetArea, "inspect_dock",
                                       scroll=True)
        self.tabifyDockWidget(self.params_dock, self.inspect_dock)
        self.params_dock.raise_()
        self.log_panel = LogPanel()
        self.log_dock = self._dock("Log and warnings", self.log_panel, Qt.BottomDockWidgetArea, "log_dock")
        # The trust figures beside the warnings they back up (Decomposition.quality).
        self.quality_panel = QualityPanel()
        self.log_panel.addTab(self.quality_panel, "Quality")

        self.data_tree.renameRequested.connect(self.rename_item)
        self.data_tree.deleteRequested.connect(self.delete_item)
        self.data_tree.focusRequested.connect(self.viewer.focus_item)
        self.data_tree.editPointsRequested.connect(self.edit_points)
        self.data_tree.newOutlineRequested.connect(self.new_outline)
        self.data_tree.areaSettingsRequested.connect(
            lambda item, settings: self._attempt("Area settings", self.session.set_area_settings, item, **settings))
        self.data_tree.selectionChangedTo.connect(self._tree_selected)
        self.data_tree.folderActionRequested.connect(self.folder_action)
        self.guide_list.moveRequested.connect(self.move_guide)
        self.guide_list.reverseRequested.connect(self.reverse_guide)
        self.guide_list.renameRequested.connect(self.rename_item)
        self.guide_list.deleteRequested.connect(self.delete_item)
        self.guide_list.resampleRequested.connect(self.resample_guides)
        self.guide_list.newRequested.connect(self.new_guide)
        self.guide_list.selected.connect(self._tree_selected)
        self.parameters.changed.connect(self.session.set_params)
        self.inspect.optionsChanged.connect(lambda kw: self.viewer.set_result_options(**kw))
        self.log_panel.warningActivated.connect(self.focus_warning)

    def _action(self, text, slot, shortcut=None, tip=None, checkable=False):
        a = QAction(text, self)
        if shortcut:
            a.setShortcut(QKeySequence(shortcut))
        if tip:
            a.setStatusTip(tip)
            a.setToolTip(f"{tip} ({QKeySequence(shortcut).toString()})" if shortcut else tip)
        a.setCheckable(checkable)
        a.triggered.connect(slot)
        return a

    def _undo_actions(self):
        """Undo and Redo actions that follow the logic layer's undo stack (QUndoStack's createUndoAction)."""
        undo = self._action("&Undo", lambda: self.undo_stack.undo(), QKeySequence.Undo)
        redo = self._action("&Redo", lambda: self.undo_stack.redo(), QKeySequence.Redo)

        def update():
            stack = self.undo_stack
            undo.setEnabled(stack.canUndo())
            redo.setEnabled(stack.canRedo())
            undo.setText(f"&Undo {stack.undoText()}".rstrip())
            redo.setText(f"&Redo {stack.redoText()}".rstrip())

        self.undo_stack.changed.connect(update)
        update()
        return undo, redo

    def _build_actions(self):
        """Every action, menu and toolbar button, in this one place (helpers add theirs at the end)."""
        A = self._action
        self.act_open = A("&Open case folder…", lambda: self.open_dialog(), QKeySequence.Open,
                          "Open a case folder or a saved project")
        self.act_import_muscle = A("Import &muscle…", lambda: self.import_dialog(MUSCLE), "Ctrl+M",
                                   "Import a mesh as the muscle")
        self.act_import_bone = A("Import &bone…", lambda: self.import_dialog(BONE), "Ctrl+B",
                                 "Import a mesh as a bone")
        # issue 11: imports from 3D Slicer (widgets/interop.py)
        from . import interop

        self.act_import_markups = A("Import Slicer mar&kups…", lambda: interop.import_markups_dialog(self), None,
                                    "Import Curves as guides and ClosedCurves as outlines from a .mrk.json")
        self.act_import_segmentation = A("Import &segmentation…", lambda: interop.import_segmentation_dialog(self),
                                         None, "Build the muscle and bones from a label map (.seg.nrrd, .nrrd, "
                                         ".nii, .nii.gz)")
        self.act_save = A("&Save project", lambda: self.save_project(), QKeySequence.Save,
                          "Save the case folder, project.json and the fibres")
        self.act_save_as = A("Save project &as…", lambda: self.save_project(ask=True), QKeySequence.SaveAs,
                             "Save the project to a new folder")
        self.act_export = A("&Export fibres…", lambda: self.export_fibres(), "Ctrl+E",
                            "Write the fibres as .vtk (4.2) or .vtp with per-fibre cell data")
        self.act_export_areas = A("Export attachment &areas…", lambda: self.export_areas(), None,
                                  "Write each attachment area as aa#/ba#.vtk")
        self.act_screenshot = A("Save screens&hot…", lambda: self.screenshot_dialog(), "Ctrl+P",
                                "Save a picture of the window")
        self.act_quit = A("&Quit", self.close, QKeySequence.Quit)
        self.act_undo, self.act_redo = self._undo_actions()
        self.act_new_guide = A("New &guide fibre", lambda: self.new_guide(), "G",
                               "Click points on the muscle; Enter or double-click finishes")
        self.act_new_start = A("New &START outline", lambda: self.new_outline(None, Side.START), "A",
                               "Click a ring of points on a bone for a START (origin) area")
        self.act_new_end = A("New &END outline", lambda: self.new_outline(None, Side.END), "Shift+A",
                             "Click a ring of points on a bone for an END (insertion) area")
        self.act_new_start_line = A("New START &line attachment", lambda: self.new_outline(None, Side.START, True),
                                    "L", "Click points along a bony line (a crest) for a START area; Enter finishes")
        self.act_new_end_line = A("New END l&ine attachment", lambda: self.new_outline(None, Side.END, True),
                                  "Shift+L", "Click points along a bony line (linea aspera, a tuberosity) for an "
                                  "END area; Enter finishes")
        self.act_finish = A("&Finish", lambda: self.finish_tool(), None, "Finish the fibre or close the ring (Enter)")
        self.act_stop = A("Stop editing", lambda: self.stop_tool(), None, "Leave the point tool")
        # Escape from any widget (the Data tree's focus after G, say): an editor open in a table
        # keeps its own Escape, which its delegate takes before any shortcut.
        self.act_escape = A("Escape", lambda: self.escape(), "Escape",
                            "Stop placing points, clear a fibre highlight, or leave editing")
        self.act_escape.setShortcutContext(Qt.WindowShortcut)
        self.addAction(self.act_escape)
        self.act_run = A("&Run", lambda: self.run(), "F5", "Decompose the muscle into fibres")
        self.act_cancel = A("&Cancel run", lambda: self.cancel_run(), "Shift+F5", "Stop the running decomposition")
        self.act_cancel.setEnabled(False)
        self.act_live = A("&Live", lambda checked: None, "F6",
                          "Re-run after every edit or parameter change", checkable=True)
        # toggled, not triggered: setChecked (menus, tests, restored state) must reach the session too.
        self.act_live.toggled.connect(self.session.set_live)
        self.act_reset_camera = A("Reset &camera", lambda: self.viewer.reset_camera(), "Ctrl+R",
                                  "Show everything")
        self.act_defaults = A("Restore thesis &defaults", lambda: self.parameters.restore_defaults(), None,
                              "Set every parameter back to the thesis's value")

        mb = self.menuBar()
        m = mb.addMenu("&File")
        for a in (self.act_open, None, self.act_import_muscle, self.act_import_bone, self.act_import_markups,
                  self.act_import_segmentation, None, self.act_save,
                  self.act_save_as, self.act_export, self.act_export_areas, None, self.act_screenshot):
            m.addSeparator() if a is None else m.addAction(a)
        self.recent_menu = m.addMenu("Open &recent")
        self.recent_menu.aboutToShow.connect(self._fill_recent)
        m.addSeparator()
        m.addAction(self.act_quit)
        m = mb.addMenu("&Edit")
        m.addAction(self.act_undo)
        m.addAction(self.act_redo)
        m = mb.addMenu("&Tools")
        for a in (self.act_new_guide, self.act_new_start, self.act_new_end, self.act_new_start_line,
                  self.act_new_end_line, None, self.act_finish, self.act_stop):
            m.addSeparator() if a is None else m.addAction(a)
        m = mb.addMenu("&Run")
        for a in (self.act_run, self.act_cancel, self.act_live, None, self.act_defaults):
            m.addSeparator() if a is None else m.addAction(a)
        m = mb.addMenu("&View")
        self.view_menu = m
        m.addAction(self.act_reset_camera)
        for d in (self.data_dock, self.points_dock, self.params_dock, self.inspect_dock, self.log_dock):
            m.addAction(d.toggleViewAction())
        m = mb.addMenu("&Help")
        m.addAction(self._action("&Mouse and keys", self.show_help, "F1", "How to use the tools"))

        style = self.style()
        for action, icon in ((self.act_open, QStyle.SP_DialogOpenButton), (self.act_save, QStyle.SP_DialogSaveButton),
                             (self.act_undo, QStyle.SP_ArrowBack), (self.act_redo, QStyle.SP_ArrowForward),
                             (self.act_run, QStyle.SP_MediaPlay), (self.act_cancel, QStyle.SP_MediaStop),
                             (self.act_reset_camera, QStyle.SP_BrowserReload)):
            action.setIcon(style.standardIcon(icon))
        tb = self.addToolBar("Main")
        tb.setObjectName("main_toolbar")
        self.main_toolbar = tb
        for a in (self.act_open, self.act_save, None, self.act_undo, self.act_redo, None, self.act_new_guide,
                  self.act_new_start, self.act_new_end, self.act_finish, None, self.act_run, self.act_cancel,
                  self.act_live, None, self.act_export, self.act_reset_camera):
            tb.addSeparator() if a is None else tb.addAction(a)
        # Other helpers' actions (views, copy view…) are added below this line.
        self._build_suggest_action()

    def _build_suggest_action(self):
        """issue 10: Suggest guides (Tools menu and the toolbar, next to the guide tools), its count in a spin box.

        The count is a spin box on the toolbar rather than a dialog: one click
        suggests, and trying another count is a click on the arrows and one more.
        """
        from musclegui.logic.suggest import MAX_COUNT, MIN_COUNT

        spin = QSpinBox()
        spin.setObjectName("suggest_count")
        spin.setRange(MIN_COUNT, MAX_COUNT)
        spin.setSuffix(" guides")
        try:
            spin.setValue(int(self.settings.value("suggest/count", 5)))
        except (TypeError, ValueError):  # a hand-edited settings file must not stop the window
            spin.setValue(5)
        spin.setToolTip("How many guide fibres Suggest guides makes")
        spin.valueChanged.connect(lambda n: self.settings.setValue("suggest/count", int(n)))
        self.suggest_count = spin
        self.act_suggest = self._action(
            "S&uggest guides", lambda: self.suggest_guides(), "Ctrl+Shift+G",
            "Replace the guide fibres with suggested ones that follow a harmonic field from the START to the END "
            "areas (the count is in the spin box next to it); one undo step")
        self.act_suggest.setObjectName("suggest_guides")
        for a in self.menuBar().actions():
            if a.menu() is not None and a.text().replace("&", "") == "Tools":
                a.menu().insertAction(self.act_finish, self.act_suggest)
                a.menu().insertSeparator(self.act_finish)
        tb = self.main_toolbar
        after = tb.actions()[tb.actions().index(self.act_finish) + 1]
        tb.insertAction(after, self.act_suggest)
        tb.insertWidget(after, spin)

    def suggest_guides(self, count: int | None = None) -> bool:
        """Replace the guides with ``count`` (default: the toolbar's spin box) suggested ones, one undo step.

        Runs as one of the window's jobs (on the jobs' worker thread, see
        :class:`JobRunner`; it waits while a decomposition runs). Errors are
        one line in the status bar and the log, never a dialog.
        """
        self.stop_tool()
        # Cuts still queued deliver their areas first, so the suggestion sees them (as a run does).
        self.jobs.wait()
        return self.session.suggest_guides(self.suggest_count.value() if count is None else int(count))

    def _build_status(self):
        sb = self.statusBar()
        self.coords = QLabel("")
        self.coords.setMinimumWidth(260)
        self.tool_label = ElidedLabel("")
        self.stale_label = QLabel("")
        self.stale_label.setStyleSheet("color: #e0a040")
        self.progress = QProgressBar()
        self.progress.setRange(0, 1000)
        self.progress.setMinimumWidth(260)
        self.progress.setMaximumWidth(360)
        self.progress.setFormat("idle")
        self.progress.setTextVisible(True)
        self.cancel_button = QPushButton("Cancel")
        self.cancel_button.setEnabled(False)
        self.cancel_button.clicked.connect(self.cancel_run)
        sb.addWidget(self.tool_label, 1)
        sb.addPermanentWidget(self.stale_label)
        sb.addPermanentWidget(self.coords)
        sb.addPermanentWidget(self.progress)
        sb.addPermanentWidget(self.cancel_button)

    def _restore_layout(self):
        geometry = self.settings.value("window/geometry")
        state = self.settings.value("window/state")
        if geometry is not None:
            self.restoreGeometry(geometry)
        if state is not None:
            self.restoreState(state)

    # ============================================================ messages
    def log(self, message, level="info"):
        self.log_panel.log(message, level)

    def error(self, title: str, message: str) -> None:
        """Show an error dialog and log it; the window stays usable.

        Without a person at the window (``interactive`` False, as in the
        ``--screenshot`` mode) the message goes to stderr instead of a modal
        dialog that nobody would close.
        """
        self.log(message, "error")
        if not self.interactive:
            print(f"musclegui: {title}: {message}", file=sys.stderr)
            return
        QMessageBox.critical(self, title, message)

    def _attempt(self, title: str, fn, *args):
        """Call the session; an input or file error becomes a dialog. Returns (ok, value)."""
        try:
            return True, fn(*args)
        except (MuscleGuiError, OSError, ValueError) as exc:
            self.error(title, str(exc))
            return False, None

    # ============================================================== loading
    def _start_dir(self) -> str:
        """Where file dialogs start: the project's folder, never the bundled samples; else the documents."""
        docs = QStandardPaths.writableLocation(QStandardPaths.DocumentsLocation)
        folder = self.session.default_folder(docs)
        return str(folder) if folder is not None else ""

    def open_dialog(self):
        last = str(self.settings.value("last_dir", "")) or self._start_dir()
        folder = QFileDialog.getExistingDirectory(self, "Open case folder or project", last)
        if folder:
            self.open_path(folder)

    def open_path(self, path) -> bool:
        """Open a case folder, a project (folder or its project.json) or a mesh as the muscle."""
        path = Path(path)
        if path.is_dir() or path.name == "project.json":
            return self.open_case_folder(path.parent if path.is_file() else path)
        if path.is_file():
            return self.import_mesh(path, MUSCLE, options={}) is not None
        self.error("Cannot open", f"{path}: no such file or folder")
        return False

    def open_case_folder(self, folder) -> bool:
        if not self.may_discard("opening another case"):
            return False
        self.stop_tool()
        self.runner.cancel()
        ok, _ = self._attempt("Cannot open case", self.session.open_case, folder)
        if ok:
            self._remember(Path(folder))
            self.check_guides()
            res = self.scene.result  # a project saved with its result: its warnings as after the run
            self.log_panel.set_warnings("result", self.session.result_warnings(res.decomposition) if res else [])
            self._show_stale()
        return ok

    def import_dialog(self, kind):
        path, _ = QFileDialog.getOpenFileName(self, "Import muscle" if kind == MUSCLE else "Import bone",
                                              str(self.settings.value("last_dir", "")) or self._start_dir(),
                                              MESH_FILTER)
        if path:
            self.import_mesh(path, kind)

    def import_mesh(self, path, kind, options: dict | None = None):
        """Import a mesh as the muscle or a bone.

        ``options`` are :func:`clean_mesh` keyword arguments; None asks the user.
        Returns the new item, or None when the file was bad or the user cancelled.
        """
        path = Path(path)
        ok, mesh = self._attempt("Cannot import mesh", self.session.read_mesh, path)
        if not ok:
            return None
        asked = options is None
        if asked:
            dialog = ImportDialog(path, mesh, self)
            if dialog.exec() != QDialog.Accepted:
                return None
            options = dialog.options()
        ok, out = self._attempt("Cannot import mesh", self.session.add_mesh, path, mesh, kind, options)
        if not ok:
            return None
        item, changes = out
        if changes and asked:
            QMessageBox.information(self, f"Imported {path.name}", "What the import changed:\n\n"
                                    + "\n".join(changes))
        self._remember(path.parent, recent=False)
        return item

    def _files_dropped(self, paths):
        """A dropped folder opens as a case, markups are imported, meshes become the muscle (if none yet), then bones."""
        from musclegui.core.markups import is_markups_path

        from .interop import import_markups

        for p in map(Path, paths):
            if p.is_dir():
                self.open_case_folder(p)
            elif p.is_file() and is_markups_path(p):
                import_markups(self, p)   # Slicer's curves: guides, outlines and lines
            elif p.is_file():
                self.import_mesh(p, MUSCLE if self.scene.muscle is None else BONE)

    def _remember(self, path: Path, recent: bool = True):
        from musclegui.logic.session import is_protected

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

    def _fill_recent(self):
        self.recent_menu.clear()
        for f in self.recent_files():
            self.recent_menu.addAction(f, lambda p=f: self.open_path(p))
        if not self.recent_files():
            self.recent_menu.addAction("(none)").setEnabled(False)

    # ================================================================ tools
    def _current_tool(self):
        return self.viewer.tool if self.viewer.tool is not None and self.viewer.tool.active else None

    def new_guide(self) -> GuideItem | None:
        self.stop_tool()
        ok, item = self._attempt("No muscle", self.session.new_guide)
        if not ok:
            return None
        self.guide_tool.start(item, placing=True)
        self.viewer.set_tool(self.guide_tool, self.scene.muscle)
        self.point_table.show_item(item)
        self.tool_label.setText("Guide tool: click points on the muscle from START to END; "
                                "Enter or double-click finishes, Escape on no point removes the guide.")
        return item

    def new_outline(self, bone: MeshItem | None = None, side: Side = Side.START,
                    line: bool = False) -> OutlineItem | None:
        if bone is None:
            selected = self.data_tree.scene_item(self.data_tree.currentItem())
            if isinstance(selected, MeshItem) and selected.kind == BONE:
                bone = selected
            elif isinstance(selected, OutlineItem) and selected.bone is not None:
                bone = selected.bone
            elif len(self.scene.bones) == 1:
                bone = self.scene.bones[0]
            elif self.scene.bones:
                names = [f"{i}: {b.name}" for i, b in enumerate(self.scene.bones)]
                choice, ok = QInputDialog.getItem(self, f"New {side.name} outline", "Outline on which bone?",
                                                  names, 0, False)
                if not ok:
                    return None
                bone = self.scene.bones[names.index(choice)]
        self.stop_tool()
        ok, item = self._attempt("No bone", self.session.new_outline, bone, side, line)
        if not ok:
            return None
        self.outline_tool.start(item, placing=True)
        self.viewer.set_tool(self.outline_tool, bone)
        self.point_table.show_item(item)
        if line:
            self.tool_label.setText(f"Line attachment tool ({side.name}) on {bone.name}: click points along the "
                                    "bony line; Enter or double-click finishes.")
        else:
            self.tool_label.setText(f"Outline tool ({side.name}) on {bone.name}: click a ring of points; "
                                    "Enter, double-click or a click on the first point closes it.")
        return item

    def edit_points(self, item, placing: bool = False) -> None:
        """Make an existing guide or outline the target of the point tool (drag/insert/delete)."""
        if isinstance(item, GuideItem):
            if self.scene.muscle is None:
                return
            if self.guide_tool.item is not item:
                self.stop_tool()
            self.guide_tool.start(item, placing=placing)
            self.viewer.set_tool(self.guide_tool, self.scene.muscle)
        elif isinstance(item, OutlineItem) and item.bone is not None:
            if self.outline_tool.item is not item:
                self.stop_tool()
            self.outline_tool.start(item, placing=placing)
            self.viewer.set_tool(self.outline_tool, item.bone)
        else:
            return
        self.point_table.show_item(item)
        self.tool_label.setText(f"Editing {item.name}: drag points, Ctrl+click inserts, "
                                "right-click or Delete removes.")

    def finish_tool(self):
        tool = self._current_tool()
        if tool is not None:
            tool.finish()

    def escape(self) -> None:
        """Escape, wherever the focus is: stop placing points, else clear a fibre highlight, else leave editing."""
        tool = self._current_tool()
        if tool is not None and tool.placing:
            tool.key("escape")
            self.viewer.sync_selection()
        elif self.viewer.clear_highlight():
            return
        elif tool is not None:
            name = tool.item.name if tool.item is not None else "the item"
            self.stop_tool()
            self.statusBar().showMessage(f"Left editing {name}: a click on a fibre shows its values.", 5000)

    def stop_tool(self):
        for tool in (self.guide_tool, self.outline_tool):
            if tool.item is not None:
                tool.stop()
        self.viewer.set_tool(None, None)
        self.tool_label.setText("")

    def _tool_finished(self, item):
        if item in self.scene and len(item.points):
            self.tool_label.setText(f"{item.name} finished. Drag points to edit, Ctrl+click inserts, "
                                    "right-click or Delete removes.")
        self.session.finished_placing(item)

    def _explain_miss(self, tool, x, y):
        """A click placed nothing: find out what it hit instead and say so in the status bar."""
        target = self.viewer.tool_surface
        item = tool.item
        what = "guide points go on the muscle" if isinstance(item, GuideItem) else \
            f"{item.name}'s points go on {target.name if target is not None else 'its bone'}"
        if target is not None and not target.visible:
            self.session.report_miss(f"Nothing placed: {target.name} is hidden; show it to place points.")
            return
        hit = None
        for other in self.scene.items:
            if isinstance(other, MeshItem) and other is not target and other.visible and \
                    self.viewer.pick_surface(x, y, items=[other]) is not None:
                hit = other
                break
        if hit is None:
            self.session.report_miss(f"Nothing placed: the click hit the background; {what}.")
        else:
            kind = "the muscle" if hit.kind == MUSCLE else f"the bone {hit.name}"
            self.session.report_miss(f"Nothing placed: the click hit {kind}; {what}"
                                     + (" (hide the muscle to reach the bone)." if hit.kind == MUSCLE else "."))

    def _tree_selected(self, item):
        if isinstance(item, (GuideItem, OutlineItem)):
            self.point_table.show_item(item)
            tool = self._current_tool()
            if tool is not None and tool.placing:
                return
            self.edit_points(item)

    # =========================================================== edits
    def rename_item(self, item, name):
        self.session.rename(item, name)

    def delete_item(self, item):
        for tool in (self.guide_tool, self.outline_tool):
            if tool.item is item:
                tool.stop()
                self.viewer.set_tool(None, None)
        self.session.delete(item)

    def folder_action(self, kind: str, action: str) -> None:
        """A Data-tree folder's menu: ``show``, ``hide`` or ``delete`` every item in it (one undo step)."""
        if action == "delete":
            for tool in (self.guide_tool, self.outline_tool):
                if tool.item is not None and tool.item.kind == kind:
                    tool.stop()
                    self.viewer.set_tool(None, None)
            n = self.session.delete_all(kind)
        else:
            n = self.session.set_visible_all(kind, action == "show")
        self.statusBar().showMessage(f"{action.capitalize()}: {n} item{'s' if n != 1 else ''}.", 5000)

    def move_guide(self, guide, step):
        self.session.move_guide(guide, step)

    def reverse_guide(self, guide):
        self.session.reverse_guide(guide)

    def resample_guides(self, count: int):
        muscle = self.scene.muscle.mesh if self.scene.muscle is not None else None
        guides = [g for g in self.scene.guides if len(g.points) >= 2]
        if not guides:
            return
        self.session.set_many_points({g: resample_on_surface(g.points, count, muscle) for g in guides},
                                     f"Resample guide fibres to {count} points")
        self.log(f"Resampled {len(guides)} guide fibres to {count} points each.")

    # ===================================================== scene reactions
    def _live_run(self, delay):
        if delay == EDIT_DELAY_MS:
            # The new result follows shortly: draw the edit and the result in one frame. (Held
            # first: a result computed ahead of a released drag arrives within the request.)
            self.viewer.hold(LIVE_HOLD_MS)
        # Taken at once, the request would wait for the cuts in flight and deliver them inside
        # this edit's signals: with cuts pending it waits for its delay instead.
        self.runner.request(delay, ahead_now=not self.jobs.pending)

    def _show_quality(self, res) -> None:
        """The Quality tab follows the scene's result: its figures, whether they are out of date, or none."""
        panel = self.quality_panel
        if res is None:
            panel.set_result(None)
        else:
            panel.set_result(res.decomposition, res.stale)
        self.log_panel.set_count(panel, "Quality", panel.flagged)

    def _on_item_added(self, item):
        if item.kind == RESULT:
            self._show_quality(item)
            # The result reached the scene (and the viewer built it); the panels follow it from there.
            # Inspect's own option signal would make the viewer build the same result a second
            # time: it is held back, and the layer choice is passed on only if it changed.
            inspect = self.inspect
            inspect.blockSignals(True)
            try:
                inspect.set_result(item.decomposition)
            finally:
                inspect.blockSignals(False)
            rows = [inspect.inner.item(i) for i in range(inspect.inner.count())]
            ticked = {r.data(Qt.UserRole) for r in rows if r.checkState() == Qt.Checked}
            current = self.viewer.options.layers
            if not ((current is None and len(ticked) == len(rows)) or current == ticked):
                self.viewer.set_result_options(layers=ticked)
            self._show_stale()

    def _on_item_changed(self, item, what):
        if what == Change.STALE:
            self._show_stale()
            if item.kind == RESULT:
                self.quality_panel.set_stale(item.stale)

    def _show_stale(self):
        res = self.scene.result
        stale = res is not None and res.stale
        self.stale_label.setText("Fibres out of date: press F5" if stale else "")
        self.stale_label.setToolTip("The case or the parameters changed after this run; Live (F6) re-runs "
                                    "after every edit." if stale else "")

    def _on_item_removed(self, item):
        if self.viewer.tool is not None and self.viewer.tool.item is item:
            self.viewer.tool.stop()
            self.viewer.set_tool(None, None)
        if self.point_table.item is item:
            self.point_table.show_item(None)
        if item.kind == RESULT:
            self._show_stale()
            if self.scene.result is None:
                self._show_quality(None)
                # Nothing of the old result stays on screen: its fibre in Inspect, its "done" line.
                self.inspect.set_result(None)
                self.inspect.picked.setText("Click a fibre to see its values.")
                if not self.runner.busy:
                    self.progress.setValue(0)
                    self.progress.setFormat("idle")

    def recut(self, item: OutlineItem):
        """Cut the area of a closed outline again (off the GUI thread; the scene updates when it is done)."""
        self.session.recut(item)

    def check_guides(self):
        """Recompute the live guide problems and mark them on the fibres."""
        muscle = self.scene.muscle.mesh if self.scene.muscle is not None else None
        guides = self.scene.guides
        probs = guide_problems([g.points for g in guides], muscle)
        marks: dict[int, list] = {}
        entries = []
        seen = set()
        for p in probs:
            g = guides[p.guide]
            marks.setdefault(g.uid, []).extend([None] if p.points is None else list(p.points))
            if p.message not in seen:  # a crossing is marked on both guides but listed once
                seen.add(p.message)
                entries.append((p.message, ("guide", g.uid, p.points)))
        self.viewer.show_problems(marks)
        self.log_panel.set_warnings("guides", entries)
        self.guide_problems = probs
        return probs

    # ================================================================== run
    def _make_input(self):
        # Cuts still running finish first: the run then takes their areas instead of cutting
        # again, and never computes beside a job (see JobRunner).
        self.jobs.wait()
        return self.session.make_input()

    def _make_ahead_input(self):
        # A cut still to come changes the input: the release's run waits for it instead.
        return None if self.jobs.pending else self.session.ahead_input()

    def run(self):
        self.runner.run_now()

    def cancel_run(self):
        """Cancel at once as far as the window is concerned: nothing of that run is shown any more."""
        if not self.runner.busy:
            return
        self.runner.cancel()
        self._cancelled = True
        self.viewer.release()
        self.progress.setFormat("cancelled")
        self.act_cancel.setEnabled(False)
        self.cancel_button.setEnabled(False)

    def _busy_changed(self, busy):
        self.act_cancel.setEnabled(busy and not self._cancelled)
        self.cancel_button.setEnabled(busy and not self._cancelled)
        if not busy and not self.progress.format().startswith(("done", "failed", "cancelled")):
            self.progress.setFormat("idle")

    def _set_progress(self, value: int, text: str) -> None:
        # QProgressBar.setValue repaints at once, and with it every widget waiting for a repaint
        # (25 ms after a result rebuilt the panels): that made a live result's frame wait.
        # With updates off it only schedules a repaint, for when the frame is out.
        self.progress.setUpdatesEnabled(False)
        try:
            self.progress.setValue(value)
            self.progress.setFormat(text)
        finally:
            self.progress.setUpdatesEnabled(True)

    def _run_started(self):
        self.viewer.drop_ahead()   # what an earlier run drew ahead is not this run's
        self._cancelled = False
        # A request served by a run ahead that had finished starts and ends at once, with no
        # busy signal either way: Cancel is offered only while something runs.
        self._busy_changed(self.runner.busy)
        self._set_progress(0, "starting")

    def _run_progress(self, fraction, phase):
        if self._cancelled:
            return  # a cancelled run's last reports must not bring its bar back
        self._set_progress(int(round(1000 * fraction)), f"{phase} %p%")

    def _run_drafted(self, draft):
        # The run's fibres before its trust checks: the viewer may draw them meanwhile, unseen
        # until the result comes with the same fibres (Viewer.draw_ahead).
        if not self._cancelled:
            self.viewer.draw_ahead(draft)

    def _run_finished(self, dec):
        if not self._cancelled:
            self.show_result(dec)

    def show_result(self, dec):
        # The scene first: while live mode's hold is on, the viewer draws the new fibres as soon
        # as it has built them, before the panels observing the result rebuild.
        with self.viewer.taking(dec):
            entries = self.session.set_result(dec)
        self.viewer.release()
        self._set_progress(1000, f"done: {dec.n_fibres} fibres")
        self.log_panel.set_warnings("result", entries)
        self._busy_changed(self.runner.busy)

    def _run_failed(self, message, details):
        self.viewer.release()
        self.progress.setFormat("failed")
        self.log(f"Run failed: {message}", "error")
        if details:
            self.log(details, "error")
        if not self.act_live.isChecked():
            if self.interactive:
                QMessageBox.warning(self, "Decomposition failed", message)
            else:
                print(f"musclegui: decomposition failed: {message}", file=sys.stderr)

    def _run_cancelled(self):
        self.viewer.release()
        self.progress.setFormat("cancelled")
        self.log("Run cancelled.")

    # ============================================================== inspect
    def _fibre_picked(self, i):
        res = self.scene.result
        if res is None or not (0 <= i < res.decomposition.n_fibres):
            return
        text = self.inspect.show_fibre(res.decomposition, i)
        self.inspect_dock.raise_()
        # One short line: the whole text ran under the coordinates and progress bar (the values are in Inspect).
        head, first = (text.replace("<b>", "").replace("</b>", "").split("<br>") + [""])[:2]
        self.statusBar().showMessage(f"{head}: {first} (values in Inspect)", 15000)

    def focus_warning(self, payload):
        if payload is None:
            return
        kind = payload[0]
        res = self.scene.result.decomposition if self.scene.result is not None else None
        if kind == "guide":
            item = self.scene.by_uid(payload[1])
            if item is not None and len(item.points):
                idx = payload[2]
                self.viewer.focus_points(item.points if not idx else item.points[list(idx)])
        elif kind == "fibre" and res is not None:
            self.viewer.focus_points(res.fibres[payload[1]])
            self._fibre_picked(payload[1])
        elif kind == "notice" and res is not None:
            n = payload[1]
            if n.fibres:
                self.viewer.focus_points(np.concatenate([res.fibres[i] for i in n.fibres if i < res.n_fibres]))
            elif n.slice is not None and np.asarray(res.top_grid).ndim == 3 and n.slice < res.top_grid.shape[1]:
                self.viewer.focus_points(res.top_grid[:, n.slice])
            elif n.area is not None and n.area < len(res.area_meshes):
                self.viewer.focus_points(res.area_meshes[n.area].points)
            elif n.guide is not None and n.guide < len(self.scene.guides):
                self.viewer.focus_points(self.scene.guides[n.guide].points)

    def _show_hover(self, p):
        if p is None:
            self.coords.setText("")
            return
        space = self.point_table.space   # the readout speaks the table's system
        q = points_from_lps(np.asarray(p, float)[None], space)[0]
        self.coords.setText(f"{space} x {q[0]:.2f}  y {q[1]:.2f}  z {q[2]:.2f}")

    # ========================================================= save/export
    def save_project(self, folder=None, ask: bool = False) -> bool:
        """Save the project; with no folder yet (or ``ask``) a dialog asks for one, which may be new."""
        if folder is None:
            folder = self.session.project_folder
            if folder is None or ask:
                folder = self._ask_project_folder()
                if folder is None:
                    return False
        ok, _ = self._attempt("Cannot save project", self.session.save_project, folder)
        if ok:
            self._remember(Path(folder))
        return ok

    def _ask_project_folder(self) -> Path | None:
        """Ask for a project folder; a name typed that does not exist yet is created on save.

        A save dialog rather than getExistingDirectory: the latter cannot
        name a folder that does not exist. Never offers the bundled samples.
        """
        start = Path(self._start_dir() or ".") / self.session.default_project_name()
        while True:
            path, _ = QFileDialog.getSaveFileName(self, "Save project into folder", str(start), "Project folder (*)",
                                                  options=QFileDialog.DontConfirmOverwrite)
            if not path:
                return None
            from musclegui.logic.session import is_protected

            if not is_protected(path):
                return Path(path)
            self.error("Cannot save project", f"{path}: inside musclegui's bundled samples, which are never "
                       "written to; choose a folder of your own.")
            if not self.interactive:
                return None
            start = Path(QStandardPaths.writableLocation(QStandardPaths.DocumentsLocation) or Path.home()) \
                / self.session.default_project_name()

    def export_fibres(self, path=None) -> bool:
        if self.scene.result is None:
            self.error("Nothing to export", "Run the decomposition first.")
            return False
        if path is None:
            start = Path(self._start_dir() or ".") / self.session.default_export_name("fibres", ".vtk")
            path, _ = QFileDialog.getSaveFileName(self, "Export fibres", str(start),
                                                  "Legacy VTK 4.2 (*.vtk);;VTK XML PolyData (*.vtp)")
            if not path:
                return False
        ok, _ = self._attempt("Cannot export fibres", self.session.export_fibres, path)
        return ok

    def export_areas(self, folder=None) -> list[Path]:
        if folder is None:
            folder = QFileDialog.getExistingDirectory(self, "Export attachment areas into folder", self._start_dir())
            if not folder:
                return []
        ok, written = self._attempt("Cannot export areas", self.session.export_areas, folder)
        return written if ok else []

    # ============================================================ autosave
    def autosave(self) -> Path | None:
        """Start this instance's autosave on a worker thread; returns its folder when one was started."""
        return self.session.autosave()

    def offer_recovery(self, ask=True) -> bool:
        """Offer the autosave of an instance that died; returns True when it was restored."""
        found = self.session.crashed_autosaves()
        if not found:
            return False
        info = found[0]
        if ask:
            answer = QMessageBox.question(
                self, "Recover unsaved work?",
                "A musclegui session did not close normally. Restore its automatically saved work"
                + (f" (from {info.get('source')})" if info.get("source") else "") + "?")
            if answer != QMessageBox.Yes:
                from musclegui.logic.autosave import Autosaver
                Autosaver.discard_other(info["folder"])
                return False
        self.stop_tool()
        ok, _ = self._attempt("Cannot recover", self.session.recover, info)
        if ok:
            self.check_guides()
        return ok

    # ========================================================== screenshots
    def grab_window(self) -> QImage:
        """The whole window as an image, with the 3D view rendered in."""
        self.viewer.render()
        image = self.grab().toImage().convertToFormat(QImage.Format_RGB888)
        arr = np.ascontiguousarray(self.viewer.screenshot()[:, :, :3])
        h, w = arr.shape[:2]
        view = QImage(arr.data, w, h, 3 * w, QImage.Format_RGB888).copy()
        widget = self.viewer.widget
        top_left = widget.mapTo(self, QPoint(0, 0))
        painter = QPainter(image)
        painter.drawImage(QRect(top_left, widget.size()), view)
        painter.end()
        return image

    def save_screenshot(self, path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        if not self.grab_window().save(str(path)):
            raise OSError(f"{path}: could not write the image")
        return path

    def screenshot_dialog(self):
        path, _ = QFileDialog.getSaveFileName(self, "Save screenshot", "musclegui.png", "PNG (*.png)")
        if path:
            self.log(f"Screenshot saved to {self.save_screenshot(path)}.")

    def show_help(self):
        QMessageBox.information(self, "Mouse and keys", HELP_TEXT)

    # ================================================================ close
    def _unsaved(self) -> bool:
        return self.session.modified

    def may_discard(self, doing: str) -> bool:
        """Ask before unsaved work would be lost (closing, opening another case): save, discard or cancel.

        Returns False when the user cancels, or saving fails; True when there is nothing to lose
        (or ``confirm_close`` is off: the tests' and the signal handler's windows).
        """
        if not (self.confirm_close and self._unsaved()):
            return True
        answer = QMessageBox.question(
            self, "Unsaved changes", f"Save the project before {doing}?",
            QMessageBox.Save | QMessageBox.Discard | QMessageBox.Cancel, QMessageBox.Save)
        return answer == QMessageBox.Discard or (answer == QMessageBox.Save and self.save_project())

    def closeEvent(self, event):  # noqa: N802 (Qt API)
        if self._closing:
            event.accept()
            return
        if not self.may_discard("closing"):
            event.ignore()
            return
        self._closing = True
        self.settings.setValue("window/geometry", self.saveGeometry())
        self.settings.setValue("window/state", self.saveState())
        self.settings.sync()
        self._autosave_timer.stop()
        self._problem_timer.stop()
        self.runner.shutdown()
        self.jobs.shutdown()
        self.viewer.close()
        # Ending on a signal nobody could answer a question: unsaved work stays in the autosave.
        self.kept_for_recovery = self.session.keep_for_recovery() if self._ending_on_signal else None
        self.session.close(keep_autosave=self.kept_for_recovery is not None)
        self.engine.shutdown()
        super().closeEvent(event)

    def end_on_signal(self) -> Path | None:
        """Close now, without asking (Ctrl-C in the terminal, SIGTERM at logout).

        A run is cancelled and the jobs in flight are delivered as on any
        close; unsaved work is written into this instance's autosave, which is
        kept, so the next start offers it back. Returns that folder, or None
        when nothing was unsaved.
        """
        if not self._closing:
            self._ending_on_signal = True
            self.confirm_close = False
            self.close()
        return self.kept_for_recovery
