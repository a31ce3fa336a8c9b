"""The main window: the composition root that puts the view, the docks, the actions and the controllers together.

Each part lives in a module of its own and subscribes to the scene or the
session itself; the window makes them, in order, and owns what they share:

- :mod:`.engine`: the engine process (runs and jobs), :mod:`.jobs`: the job runner;
- :mod:`.runs` (``runs``): the runner, the progress bar, the result panels;
- :mod:`.editing` (``editing``): the point tools, Escape, deletes, the guides' checks;
- :mod:`.files` (``files``): open, import, drop, save, export, pictures, recovery;
- :mod:`.warnings` (``warnings``): what a warning, split or picked fibre is about;
- :mod:`.actions`: every action, menu and toolbar, from one table; :mod:`.status`: the status bar.
"""

from __future__ import annotations

import sys
from pathlib import Path

from PySide6.QtCore import QSettings, QStandardPaths, Qt, QTimer
from PySide6.QtWidgets import QDockWidget, QMainWindow, QMessageBox, QScrollArea, QTabWidget

from musclegui.core.errors import MuscleGuiError
from musclegui.logic.session import Session

from . import engine as engine_module
from .actions import build_actions
from .editing import Editing
from .files import FileActions
from .help import show_help
from .jobs import JobRunner
from .panels.data_tree import DataTree
from .panels.guides import GuideList
from .panels.inspect import InspectPanel
from .panels.log import LogPanel
from .panels.parameters import ParametersPanel
from .panels.point_table import PointTable
from .panels.architecture import ArchitecturePanel
from .panels.quality import QualityPanel
from .runs import Runs
from .status import build_status
from .view import Viewer
from .warnings import Warnings


class MainWindow(QMainWindow):
    """musclegui's main window.

    Parameters
    ----------
    settings : QSettings, optional
        Where recent files and the layout are kept (tests pass a temporary file).
    autosave_base : str or Path, optional
        Application-data folder for this instance's autosave; the platform's by default,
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
        self.help_box = None

        self._build_docks()
        build_status(self)
        self.editing = Editing(self)
        self.files = FileActions(self)
        self.runs = Runs(self)
        self.runner = self.runs.runner
        self.warnings = Warnings(self)
        build_actions(self)

        self._problem_timer = QTimer(self)
        self._problem_timer.setSingleShot(True)
        self._problem_timer.setInterval(150)
        self._problem_timer.timeout.connect(self.editing.check_guides)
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
        s.cameraResetRequested.connect(lambda: self.viewer.reset_camera())
        s.cameraFitRequested.connect(lambda: self.viewer.fit_camera())
        self.scene.edited.connect(lambda: self._problem_timer.start())
        # One selected point in the view and in the control-point table, as in Slicer's Markups.
        self.viewer.pointSelected.connect(lambda item, i: self.point_table.select_point(item, i))
        self.point_table.rowSelected.connect(lambda item, i: self.viewer.select_point(item, i))
        self.viewer.filesDropped.connect(lambda paths: self.files.files_dropped(paths))
        self._set_title("")
        self.resize(1400, 900)
        self.fit_docks()
        self._restore_layout()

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
        self.architecture_panel = ArchitecturePanel()
        self.log_panel.addTab(self.architecture_panel, "Architecture")
        self.architecture_panel.colourRequested.connect(self.inspect.colour_by.setCurrentText)

        self.data_tree.renameRequested.connect(self.session.rename)
        self.data_tree.deleteRequested.connect(lambda item: self.editing.delete_item(item))
        self.data_tree.focusRequested.connect(self.viewer.focus_item)
        self.data_tree.editPointsRequested.connect(lambda item: self.editing.edit_points(item))
        self.data_tree.newOutlineRequested.connect(lambda *a: self.editing.new_outline(*a))
        self.data_tree.areaSettingsRequested.connect(
            lambda item, settings: self.attempt("Area settings", self.session.set_area_settings, item, **settings))
        self.data_tree.selectionChangedTo.connect(lambda item: self.editing.tree_selected(item))
        self.data_tree.folderActionRequested.connect(lambda kind, action: self.editing.folder_action(kind, action))
        self.guide_list.moveRequested.connect(self.session.move_guide)
        self.guide_list.reverseRequested.connect(self.session.reverse_guide)
        self.guide_list.renameRequested.connect(self.session.rename)
        self.guide_list.deleteRequested.connect(lambda item: self.editing.delete_item(item))
        self.guide_list.resampleRequested.connect(lambda n: self.editing.resample_guides(n))
        self.guide_list.newRequested.connect(lambda: self.editing.new_guide())
        self.guide_list.selected.connect(lambda item: self.editing.tree_selected(item))
        self.parameters.changed.connect(self.session.set_params)
        self.inspect.optionsChanged.connect(lambda kw: self.viewer.set_result_options(**kw))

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

    def attempt(self, title: str, fn, *args, **kwargs):
        """Call the session; an input or file error becomes a dialog. Returns (ok, value)."""
        try:
            return True, fn(*args, **kwargs)
        except (MuscleGuiError, OSError, ValueError) as exc:
            self.error(title, str(exc))
            return False, None

    def show_help(self):
        """The mouse-and-key help (F1), not modal."""
        self.help_box = show_help(self)
        return self.help_box

    def autosave(self) -> Path | None:
        """Start this instance's autosave (a job in the engine process); returns its folder when one was started."""
        return self.session.autosave()

    # ================================================================ close
    def may_discard(self, doing: str) -> bool:
        """Ask before unsaved work would be lost (closing, opening another case): save, discard or cancel.

        Returns False when the user cancels, or saving fails; True when there is nothing to lose
        (or ``confirm_close`` is off: the tests' and the signal handler's windows).
        """
        if not (self.confirm_close and self.session.modified):
            return True
        answer = QMessageBox.question(
            self, "Unsaved changes", f"Save the project before {doing}?",
            QMessageBox.Save | QMessageBox.Discard | QMessageBox.Cancel, QMessageBox.Save)
        return answer == QMessageBox.Discard or (answer == QMessageBox.Save and self.files.save_project())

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
        self.runs.runner.shutdown()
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
