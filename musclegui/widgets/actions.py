"""Every action of the window, declared once: its text, shortcut, tip, what it calls and where it shows.

:data:`ACTIONS` is the one table; :data:`MENUS` and :data:`TOOLBARS` list
where each goes by name. :func:`build_actions` makes a ``QAction`` per row,
sets it on the window as ``act_<name>``, and fills the menus and toolbars.
A slot is a function of the window, so the table names what an action does
without holding on to any one window.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from PySide6.QtCore import Qt
from PySide6.QtGui import QAction, QKeySequence
from PySide6.QtWidgets import QSpinBox, QStyle

from musclegui.core.model import Side
from musclegui.logic.scene import BONE, MUSCLE

from .view.camera import VIEW_KEYS, VIEWS

#: Toolbar letters of the standard views (Slicer's 3D-view controller uses the same).
VIEW_LETTERS = {"anterior": "A", "posterior": "P", "left": "L", "right": "R", "superior": "S", "inferior": "I"}


@dataclass(frozen=True)
class ActionSpec:
    """One action.

    Attributes
    ----------
    name : str
        The window's attribute is ``act_<name>``; menus and toolbars name it.
    text : str
    slot : callable (window) -> None, or (window, checked) -> None when ``checkable``
    shortcut : str or QKeySequence.StandardKey or None
    tip : str or None
        Status-bar tip; the tooltip adds the shortcut.
    checkable : bool
    everywhere : bool
        Its shortcut works wherever the focus is (added to the window itself).
    icon : QStyle.StandardPixmap or None
    """

    name: str
    text: str
    slot: Callable
    shortcut: object = None
    tip: str | None = None
    checkable: bool = False
    everywhere: bool = False
    icon: object = None


def _interop(name):
    def slot(w):
        from . import interop
        getattr(interop, name)(w)
    return slot


ACTIONS: tuple[ActionSpec, ...] = (
    # File
    ActionSpec("open", "&Open case folder…", lambda w: w.files.open_dialog(), QKeySequence.Open,
               "Open a case folder or a saved project", icon=QStyle.SP_DialogOpenButton),
    ActionSpec("import_muscle", "Import &muscle…", lambda w: w.files.import_dialog(MUSCLE), "Ctrl+M",
               "Import a mesh as the muscle"),
    ActionSpec("import_bone", "Import &bone…", lambda w: w.files.import_dialog(BONE), "Ctrl+B",
               "Import a mesh as a bone"),
    ActionSpec("import_markups", "Import Slicer mar&kups…", _interop("import_markups_dialog"), None,
               "Import Curves as guides and ClosedCurves as outlines from a .mrk.json"),
    ActionSpec("import_segmentation", "Import &segmentation…", _interop("import_segmentation_dialog"), None,
               "Build the muscle and bones from a label map (.seg.nrrd, .nrrd, .nii, .nii.gz)"),
    ActionSpec("save", "&Save project", lambda w: w.files.save_project(), QKeySequence.Save,
               "Save the case folder, project.json and the fibres", icon=QStyle.SP_DialogSaveButton),
    ActionSpec("save_as", "Save project &as…", lambda w: w.files.save_project(ask=True), QKeySequence.SaveAs,
               "Save the project to a new folder"),
    ActionSpec("export", "&Export fibres…", lambda w: w.files.export_fibres(), "Ctrl+E",
               "Write the fibres as .vtk (4.2) or .vtp with per-fibre cell data"),
    ActionSpec("export_areas", "Export attachment &areas…", lambda w: w.files.export_areas(), None,
               "Write each attachment area as aa#/ba#.vtk"),
    # Ctrl+P is the 3D view's, as in Slicer; the whole window has Ctrl+Shift+P.
    ActionSpec("save_view", "Save 3D &view…", lambda w: w.files.save_view_dialog(), "Ctrl+P",
               "Save a picture of the 3D view only", everywhere=True),
    ActionSpec("copy_view", "&Copy view", lambda w: w.files.copy_view(), "Ctrl+Shift+C",
               "Copy a picture of the 3D view to the clipboard", everywhere=True),
    ActionSpec("screenshot", "Save window screens&hot…", lambda w: w.files.screenshot_dialog(), "Ctrl+Shift+P",
               "Save a picture of the window"),
    ActionSpec("quit", "&Quit", lambda w: w.close(), QKeySequence.Quit),
    # Edit
    ActionSpec("undo", "&Undo", lambda w: w.undo_stack.undo(), QKeySequence.Undo, icon=QStyle.SP_ArrowBack),
    ActionSpec("redo", "&Redo", lambda w: w.undo_stack.redo(), QKeySequence.Redo, icon=QStyle.SP_ArrowForward),
    # Tools
    ActionSpec("new_guide", "New &guide fibre", lambda w: w.editing.new_guide(), "G",
               "Click points on the muscle; Enter or double-click finishes"),
    ActionSpec("new_start", "New &START outline", lambda w: w.editing.new_outline(None, Side.START), "A",
               "Click a ring of points on a bone for a START (origin) area"),
    ActionSpec("new_end", "New &END outline", lambda w: w.editing.new_outline(None, Side.END), "Shift+A",
               "Click a ring of points on a bone for an END (insertion) area"),
    ActionSpec("new_start_line", "New START &line attachment",
               lambda w: w.editing.new_outline(None, Side.START, True), "L",
               "Click points along a bony line (a crest) for a START area; Enter finishes"),
    ActionSpec("new_end_line", "New END l&ine attachment", lambda w: w.editing.new_outline(None, Side.END, True),
               "Shift+L", "Click points along a bony line (linea aspera, a tuberosity) for an END area; "
               "Enter finishes"),
    ActionSpec("suggest", "S&uggest guides", lambda w: w.editing.suggest_guides(), "Ctrl+Shift+G",
               "Replace the guide fibres with suggested ones that follow a harmonic field from the START to the "
               "END areas (the count is in the spin box next to it); one undo step"),
    ActionSpec("finish", "&Finish", lambda w: w.editing.finish_tool(), None,
               "Finish the fibre or close the ring (Enter)"),
    ActionSpec("stop", "Stop editing", lambda w: w.editing.stop_tool(), None, "Leave the point tool"),
    # Escape from any widget (the Data tree's focus after G, say): an editor open in a table keeps
    # its own Escape, which its delegate takes before any shortcut.
    ActionSpec("escape", "Escape", lambda w: w.editing.escape(), "Escape",
               "Stop placing points, clear a fibre highlight, or leave editing", everywhere=True),
    # Run
    ActionSpec("run", "&Run", lambda w: w.runs.run(), "F5", "Decompose the muscle into fibres",
               icon=QStyle.SP_MediaPlay),
    ActionSpec("cancel", "&Cancel run", lambda w: w.runs.cancel_run(), "Shift+F5",
               "Stop the running decomposition", icon=QStyle.SP_MediaStop),
    # toggled, not triggered: setChecked (menus, tests, restored state) must reach the session too.
    ActionSpec("live", "&Live", None, "F6", "Re-run after every edit or parameter change", checkable=True),
    ActionSpec("defaults", "Restore thesis &defaults", lambda w: w.parameters.restore_defaults(), None,
               "Set every parameter back to the thesis's value"),
    # View
    ActionSpec("reset_camera", "Reset &camera", lambda w: w.viewer.reset_camera(), "Ctrl+R",
               "Reset the orientation (anterior view) and fit everything", icon=QStyle.SP_BrowserReload),
    *(ActionSpec(f"view_{name}", VIEW_LETTERS[name], lambda w, name=name: w.viewer.standard_view(name),
                 VIEW_KEYS[name], f"Look from {name}", everywhere=True) for name in VIEWS),
    # Help
    ActionSpec("help", "&Mouse and keys", lambda w: w.show_help(), "F1", "How to use the tools"),
)

#: Menus in order; ``None`` is a separator, ``@name`` a place filled in code.
MENUS: tuple[tuple[str, tuple], ...] = (
    ("&File", ("open", None, "import_muscle", "import_bone", "import_markups", "import_segmentation", None,
               "save", "save_as", "export", "export_areas", None, "save_view", "copy_view", "screenshot",
               "@recent", None, "quit")),
    ("&Edit", ("undo", "redo", "copy_view")),
    ("&Tools", ("new_guide", "new_start", "new_end", "new_start_line", "new_end_line", None, "suggest", None,
                "finish", "stop")),
    ("&Run", ("run", "cancel", "live", None, "defaults")),
    ("&View", ("reset_camera", *(f"view_{name}" for name in VIEWS), "@docks")),
    ("&Help", ("help",)),
)

#: Toolbars: (title, object name, entries); ``@suggest_count`` is the suggestion's count box.
TOOLBARS: tuple[tuple[str, str, tuple], ...] = (
    ("Main", "main_toolbar", ("open", "save", None, "undo", "redo", None, "new_guide", "new_start", "new_end",
                              "finish", "suggest", "@suggest_count", None, "run", "cancel", "live", None,
                              "export", "reset_camera")),
    ("Views", "views_toolbar", tuple(f"view_{name}" for name in VIEWS)),
)


def _make(window, spec: ActionSpec) -> QAction:
    a = QAction(spec.text, window)
    a.setObjectName(f"act_{spec.name}")
    if spec.shortcut:
        a.setShortcut(QKeySequence(spec.shortcut))
    if spec.tip:
        a.setStatusTip(spec.tip)
        shortcut = QKeySequence(spec.shortcut).toString() if spec.shortcut else ""
        a.setToolTip(f"{spec.tip} ({shortcut})" if shortcut else spec.tip)
    a.setCheckable(spec.checkable)
    if spec.slot is not None:
        a.triggered.connect(lambda _checked=False, slot=spec.slot: slot(window))
    if spec.icon is not None:
        a.setIcon(window.style().standardIcon(spec.icon))
    if spec.everywhere:
        a.setShortcutContext(Qt.WindowShortcut)
        window.addAction(a)
    return a


def _suggest_count(window) -> QSpinBox:
    """The suggestion's count, on the toolbar: one click suggests, another count is a click on the arrows."""
    from musclegui.logic.suggest import MAX_COUNT, MIN_COUNT

    spin = QSpinBox()
    spin.setObjectName("suggest_count")
    spin.setRange(MIN_COUNT, MAX_COUNT)
    spin.setSuffix(" guides")
    try:
        spin.setValue(int(window.settings.value("suggest/count", 5)))
    except (TypeError, ValueError):  # a hand-edited settings file must not stop the window
        spin.setValue(5)
    spin.setToolTip("How many guide fibres Suggest guides makes")
    spin.valueChanged.connect(lambda n: window.settings.setValue("suggest/count", int(n)))
    return spin


def _follow_undo_stack(window) -> None:
    """Undo and Redo follow the logic layer's undo stack (QUndoStack's createUndoAction does this in Qt)."""
    undo, redo, stack = window.act_undo, window.act_redo, window.undo_stack

    def update():
        undo.setEnabled(stack.canUndo())
        redo.setEnabled(stack.canRedo())
        undo.setText(f"&Undo {stack.undoText()}".rstrip())
        redo.setText(f"&Redo {stack.redoText()}".rstrip())

    stack.changed.connect(update)
    update()


def build_actions(window) -> dict[str, QAction]:
    """Make every action of :data:`ACTIONS` on ``window`` (as ``act_<name>``), its menus and toolbars.

    The window must already have its docks (the View menu lists them) and
    ``settings``, ``undo_stack`` and ``session``.
    """
    actions = {}
    for spec in ACTIONS:
        actions[spec.name] = _make(window, spec)
        setattr(window, f"act_{spec.name}", actions[spec.name])
    window.act_suggest.setObjectName("suggest_guides")
    window.act_cancel.setEnabled(False)
    window.act_live.toggled.connect(window.session.set_live)
    _follow_undo_stack(window)
    window.suggest_count = _suggest_count(window)
    docks = [window.data_dock, window.points_dock, window.params_dock, window.inspect_dock, window.log_dock]
    for title, entries in MENUS:
        menu = window.menuBar().addMenu(title)
        for entry in entries:
            if entry is None:
                menu.addSeparator()
            elif entry == "@recent":
                window.recent_menu = menu.addMenu("Open &recent")
                window.recent_menu.aboutToShow.connect(window.files.fill_recent)
            elif entry == "@docks":
                for dock in docks:
                    menu.addAction(dock.toggleViewAction())
            else:
                menu.addAction(actions[entry])
        if title == "&View":
            window.view_menu = menu
    for title, name, entries in TOOLBARS:
        bar = window.addToolBar(title)
        bar.setObjectName(name)
        setattr(window, name, bar)
        for entry in entries:
            if entry is None:
                bar.addSeparator()
            elif entry == "@suggest_count":
                bar.addWidget(window.suggest_count)
            else:
                bar.addAction(actions[entry])
    return actions
