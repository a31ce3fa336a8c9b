"""The application logic behind the window, without Qt.

:class:`Session` opens, imports, re-cuts, saves, exports and autosaves, and
decides what live mode does after an edit. The window (``widgets``) only
asks the user (file dialogs, message boxes) and shows what the session
reports through its signals; tests drive a session without any window.

Long work is handed out as :class:`Job` objects: ``compute`` runs anywhere
(the window runs it on a worker thread) and touches nothing shared,
``apply`` runs on the thread that owns the scene. :attr:`Session.submit`
decides where jobs run; by default they run at once on the calling thread.
"""

from __future__ import annotations

import functools
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from psygnal import Signal

from musclegui.core.angles import to_degrees
from musclegui.core.errors import InputError, MuscleGuiError
from musclegui.core.model import Side
from musclegui.core.parameters import Parameters

from . import project as projects
from .autosave import Autosaver
from .commands import AddItem, RemoveItem, Rename, ReorderGuides, SetAreaSettings, SetPoints, SetVisible
from .scene import GUIDE, MUSCLE, OUTLINE, RESULT, Change, GuideItem, MeshItem, OutlineItem, Scene

#: Live mode's delay after a guide or outline edit (ms): none, the run starts as soon as the
#: edit's signals are done (the window's runner merges the edits of one call); parameter edits
#: use the runner's debounce.
EDIT_DELAY_MS = 0
#: Live mode runs ahead when a dragged guide point has rested this long (ms): the release then
#: usually finds its result computed (docs/performance.md, "Live drag on two_head").
DRAG_PAUSE_MS = 40

START_COLOUR, END_COLOUR = (0.20, 0.85, 0.30), (0.95, 0.55, 0.15)


def bundled_resources() -> Path:
    """The ``resources/`` folder shipped with musclegui (samples); nothing is ever written there."""
    return Path(__file__).resolve().parents[2] / "resources"


def is_protected(path: str | Path) -> bool:
    """Whether ``path`` lies inside the bundled ``resources/`` folder."""
    try:
        Path(path).resolve().relative_to(bundled_resources().resolve())
    except ValueError:
        return False
    return True


@dataclass
class Job:
    """Work to run off the GUI thread.

    Attributes
    ----------
    title : str
        What it does, for messages.
    compute : callable () -> object
        Runs on any thread; uses only what it was given.
    apply : callable (object) -> None
        Runs on the scene's thread with compute's return value.
    failed : callable (Exception) -> None
        Runs on the scene's thread when compute raised.
    supersedes : hashable or None
        Jobs with the same value replace each other: a newer one drops an
        older one that has not started (a cut of an outline edited again, an
        older autosave snapshot). The dropped job is neither computed nor
        delivered.
    """

    title: str
    compute: Callable[[], object]
    apply: Callable[[object], None]
    failed: Callable[[Exception], None]
    supersedes: object = None


def run_job_now(job: Job) -> None:
    """Run a job on the calling thread (the default :attr:`Session.submit`)."""
    try:
        out = job.compute()
    except Exception as exc:  # noqa: BLE001 - handed to the job's own handler
        job.failed(exc)
    else:
        job.apply(out)


class Session:
    """What is open and everything done to it.

    Parameters
    ----------
    autosave_base : str or Path or None
        Application-data folder for this instance's autosave; None disables it.

    Signals
    -------
    logged(str, str)
        A log line and its level (``info``, ``warning``, ``error``).
    status(str, int)
        A short message for the status bar and how long to show it (ms).
    modifiedChanged(bool)
        The project got unsaved changes, or lost them by a save.
    titleChanged(str)
        The project's name changed (open, save).
    paramsLoaded(object)
        Parameters came from a file: the parameter panel should show them.
    runRequested(object)
        Live mode wants a run after this delay in ms (None: the usual debounce).
    aheadRequested(int)
        Live mode would like a run ahead, unseen, once a dragged guide point has rested
        this many ms (see :meth:`ahead_input`); the release's own run request follows.
    cameraResetRequested()
        A new case: the view should return to its standard orientation and frame everything.
    cameraFitRequested()
        A mesh was imported: the view should frame everything, keeping its orientation.
    """

    logged = Signal(str, str)
    status = Signal(str, int)
    modifiedChanged = Signal(bool)
    titleChanged = Signal(str)
    paramsLoaded = Signal(object)
    runRequested = Signal(object)
    aheadRequested = Signal(int)
    cameraResetRequested = Signal()
    cameraFitRequested = Signal()

    def __init__(self, autosave_base: str | Path | None = None):
        from .undo import UndoStack

        self.scene = Scene()
        self.undo = UndoStack()
        self.params = Parameters()
        #: :meth:`input_state` when the last run began, and the one the scene's result was made from.
        self._run_state = self._result_state = None
        self._saved_params = Parameters()
        self.project_folder: Path | None = None
        self.live = False
        #: Where jobs run; the window replaces it with a worker pool.
        self.submit: Callable[[Job], None] = run_job_now
        self.autosaver = Autosaver(autosave_base) if autosave_base is not None else None
        self._autosave_pending = False   # edits since the last autosave
        self._recovered = False          # restored from an autosave: unsaved until saved
        self._recovered_from: Path | None = None
        self._modified = False
        self._cut_version: dict[int, int] = {}
        self.scene.edited.connect(self._on_edited)
        self.scene.itemChanged.connect(self._on_item_changed)
        self.undo.cleanChanged.connect(lambda _clean: self._update_modified())

    # =============================================================== state
    @property
    def modified(self) -> bool:
        """Unsaved changes: an edit since the last save, or parameters that differ from the saved ones."""
        if self.scene.muscle is None:
            return False
        return self._recovered or not self.undo.isClean() or self.params != self._saved_params

    def _update_modified(self) -> None:
        now = self.modified
        if now != self._modified:
            self._modified = now
            self.modifiedChanged.emit(now)

    @property
    def title(self) -> str:
        if self.project_folder is not None:
            return self.project_folder.name
        if self.scene.folder is not None:
            return Path(self.scene.folder).name
        return ""

    def log(self, message: str, level: str = "info") -> None:
        self.logged.emit(message, level)

    def report_miss(self, reason: str) -> None:
        """A click placed nothing: say why in the status bar (and nowhere else, it is not an event)."""
        self.status.emit(reason, 6000)

    # ============================================================= loading
    def open_path(self, path) -> str:
        """Open a case folder, a project (folder or its project.json) or a mesh as the muscle.

        Returns ``"case"`` or ``"mesh"``. Raises InputError or OSError with a
        message naming the file.
        """
        path = Path(path)
        if path.is_file() and path.name == projects.PROJECT_FILE:
            path = path.parent
        if path.is_dir():
            self.open_case(path)
            return "case"
        if path.is_file():
            self.import_mesh(path, MUSCLE, options={})
            return "mesh"
        raise InputError("no such file or folder", path)

    def open_case(self, folder) -> None:
        """Replace what is open with a case folder or project (with its saved result, if any)."""
        from musclegui.core.io.case_folder import load_case

        folder = Path(folder)
        case = load_case(folder)
        data, dropped = projects.read_project(folder)
        result_note, dec, stale = None, None, False
        if data:
            # The whole project is tried on a scene of its own first: a damaged project.json fails
            # here, before the open case and the folder a save would write into are touched.
            try:
                trial = Scene()
                trial.load_case(case)
                params = projects.apply_project(trial, data)
            except Exception as exc:  # noqa: BLE001 - a damaged file can break any step of the apply
                raise InputError(f"the project file is damaged ({type(exc).__name__}: {exc}); nothing was "
                                 "opened, and what was open stays as it was", folder / "project.json") from None
            try:
                dec, stale = projects.load_result(folder, data, params, space=case.space)
            except MuscleGuiError as exc:
                dec, stale, result_note = None, False, f"The saved result was not loaded: {exc}"
        self.scene.load_case(case)
        params = projects.apply_project(self.scene, data) if data else Parameters()
        if data:
            if dec is not None:
                self.scene.set_result(dec, from_file=True)
                self.scene.set_stale(stale)
        self.params = params
        self._saved_params = params
        res = self.scene.result
        self._run_state = None
        self._result_state = self.input_state() if res is not None and not res.stale else None
        self.paramsLoaded.emit(params)
        self.undo.clear()
        self.project_folder = folder if data is not None else None
        self._recovered = False
        self._autosave_pending = False
        self.log(f"Opened {folder}: {len(case.guides)} guide fibres, {len(case.areas)} attachment areas"
                 + (f", saved result of {self.scene.result.decomposition.n_fibres} fibres"
                    if self.scene.result is not None else "") + ".")
        for line in dropped:
            self.log(f"{line} (left out; the rest of the project is used)", "warning")
        if result_note:
            self.log(result_note, "warning")
        for n in case.notices:
            self.log(str(n), "warning")
        for o in self.scene.outlines:
            if o.area is None and o.closed:
                self.recut(o)
        self.titleChanged.emit(self.title)
        self._update_modified()
        self.cameraResetRequested.emit()

    def read_mesh(self, path):
        """Read a mesh file (the window shows import options for it before :meth:`add_mesh`)."""
        from musclegui.core.io.mesh_files import load_mesh

        return load_mesh(Path(path))

    def add_mesh(self, path, mesh, kind: str, options: dict | None) -> tuple[MeshItem, list[str]]:
        """Clean a read mesh and add it as the muscle or a bone (undoable); returns the item and the changes."""
        from musclegui.core.mesh.meshprep import clean_mesh

        path = Path(path)
        try:
            cleaned, changes = clean_mesh(mesh, **options) if options else clean_mesh(mesh, keep_largest=False,
                                                                                      merge=False)
        except ValueError as exc:
            raise InputError(str(exc), path) from None
        item = MeshItem(kind=kind, name=path.stem, mesh=cleaned, path=path)
        self.undo.push(AddItem(self.scene, item, f"Import {path.name} as {kind}"))
        self.log(f"Imported {path.name} as {kind}: {cleaned.n_points} points, {cleaned.n_cells} triangles.")
        for line in changes:
            self.log(f"  {line}")
        if changes:
            self.status.emit(f"{path.name}: " + " ".join(changes), 10000)
        if kind == MUSCLE:
            self.titleChanged.emit(self.title)
        self.cameraFitRequested.emit()
        return item, changes

    def import_mesh(self, path, kind: str, options: dict | None = None) -> MeshItem:
        """Read, clean and add a mesh in one go."""
        item, _ = self.add_mesh(path, self.read_mesh(path), kind, options)
        return item

    # =========================================================== parameters
    def set_params(self, params: Parameters) -> None:
        """The user changed a parameter: remember it; live mode re-runs, otherwise the result goes stale."""
        if params == self.params:
            return
        self.params = params
        self._autosave_pending = True
        self._after_change(delay=None)
        self._update_modified()

    def set_live(self, live: bool) -> None:
        self.live = bool(live)
        if self.live:
            self.runRequested.emit(None)

    # ================================================================ edits
    def _on_edited(self) -> None:
        self._autosave_pending = True
        # A guide or outline edit is one discrete step (a released drag, a
        # click): re-run almost at once, merging only a burst of edits.
        self._after_change(delay=EDIT_DELAY_MS)
        self._update_modified()

    def _after_change(self, delay) -> None:
        if self.scene.muscle is None:
            return
        if self.live:
            self.runRequested.emit(delay)
        else:
            # Out of date unless the edits led back to exactly what the result was made from
            # (undo/redo to it, a guide begun and given up with Escape).
            self.scene.set_stale(self._result_state is None or self.input_state() != self._result_state)

    def input_state(self) -> tuple:
        """What a run's result depends on, as a comparable value: parameters, guides, outlines, meshes.

        Meshes count by identity (the scene replaces a mesh, it never edits one in place); a cut area
        follows from its outline and bone, so only an area read from a file counts.
        """
        scene = self.scene
        muscle = scene.muscle
        guides = tuple(g.points.tobytes() for g in scene.guides if len(g.points))
        outlines = tuple((o.side, o.points.tobytes(), o.closed, o.share, o.line, o.band_width,
                          id(o.bone.mesh) if o.bone is not None else None,
                          id(o.area) if o.area_from_file else None) for o in scene.outlines)
        return (self.params, id(muscle.mesh) if muscle is not None else None, guides, outlines)

    def _on_item_changed(self, item, what) -> None:
        if isinstance(item, OutlineItem) and what in (Change.POINTS, Change.SETTINGS):
            self.recut(item)
        elif what == Change.PREVIEW and item.kind == GUIDE and self.live and self.scene.muscle is not None:
            # A guide point is being dragged: compute where it rests, so that the release need not
            # wait for the engine. Outlines are not run ahead: their drop cuts the bone first.
            self.aheadRequested.emit(DRAG_PAUSE_MS)

    def new_guide(self) -> GuideItem:
        """Add an empty guide for the point tool (undoable)."""
        if self.scene.muscle is None:
            raise InputError("load or import a muscle before drawing guide fibres")
        item = GuideItem(kind=GUIDE, name=f"Guide {len(self.scene.guides)}", colour=self.scene.next_guide_colour())
        self.undo.push(AddItem(self.scene, item, "New guide fibre"))
        item.created_by = self.undo.command(self.undo.index() - 1)
        return item

    def new_outline(self, bone: MeshItem, side: Side, line: bool = False) -> OutlineItem:
        """Add an empty outline on a bone for the point tool (undoable); ``line``: a line attachment."""
        if bone is None:
            raise InputError("open a case, or import a muscle or a bone, before outlining an area")
        k = sum(1 for o in self.scene.outlines if o.side is side)
        item = OutlineItem(kind=OUTLINE, name=f"{side.name} {'line' if line else 'area'} {k}", side=side, bone=bone,
                           colour=START_COLOUR if side is Side.START else END_COLOUR, line=True if line else None)
        self.undo.push(AddItem(self.scene, item, f"New {side.name} {'line attachment' if line else 'outline'}"))
        item.created_by = self.undo.command(self.undo.index() - 1)
        return item

    def finished_placing(self, item) -> None:
        """Placing points on ``item`` ended (Enter, Escape, double-click, closed ring).

        An item left without points is removed: its creation is taken back
        from the undo history as if it never happened. Items the run will
        ignore say so.
        """
        if item not in self.scene:
            return
        n = len(item.points)
        if n == 0:
            created = getattr(item, "created_by", None)
            if created is None or not self.undo.drop_last(created):
                self.undo.push(RemoveItem(self.scene, item, f"Remove empty {item.name}"))
            self.status.emit(f"{item.name} removed: no point was placed.", 6000)
            return
        if isinstance(item, GuideItem) and n < 2:
            self.log(f"{item.name} has fewer than 2 points; it is ignored by the run.", "warning")
        if isinstance(item, OutlineItem) and not item.closed:
            self.log(f"{item.name} has {n} point{'s' if n != 1 else ''}: a ring needs 3 to close, "
                     "so the run ignores it until it is closed.", "warning")

    def rename(self, item, name: str) -> None:
        self.undo.push(Rename(self.scene, item, name))

    def delete(self, item) -> None:
        if item.kind in (MUSCLE, RESULT):
            self.scene.remove(item)  # not a guide/outline edit; reloading restores it
            return
        self.undo.push(RemoveItem(self.scene, item))

    def items_of(self, kind: str) -> list:
        return list(self.scene.of_kind(kind))

    def set_visible_all(self, kind: str, visible: bool) -> int:
        """Show or hide every item of a kind in one undoable step; returns how many changed."""
        items = [it for it in self.scene.of_kind(kind) if it.visible != bool(visible)]
        if items:
            word = "Show" if visible else "Hide"
            self.undo.push(SetVisible(self.scene, items, visible, f"{word} all {kind}s"))
        return len(items)

    def delete_all(self, kind: str) -> int:
        """Delete every item of a kind in one undoable step; returns how many."""
        items = list(self.scene.of_kind(kind))
        if not items:
            return 0
        if kind in (MUSCLE, RESULT):
            for it in items:
                self.scene.remove(it)
            return len(items)
        self.undo.beginMacro(f"Delete all {kind}s")
        for it in items:
            self.undo.push(RemoveItem(self.scene, it))
        self.undo.endMacro()
        return len(items)

    def move_guide(self, guide, step: int) -> None:
        order = list(self.scene.guides)
        i = order.index(guide)
        j = i + step
        if 0 <= j < len(order):
            order[i], order[j] = order[j], order[i]
            self.undo.push(ReorderGuides(self.scene, order, f"Move {guide.name} {'up' if step < 0 else 'down'}"))

    def reverse_guide(self, guide) -> None:
        self.undo.push(SetPoints(self.scene, guide, guide.points[::-1], f"Reverse {guide.name}"))

    def set_many_points(self, new_points: dict, text: str) -> None:
        """Replace the points of several items as one undoable step (``{item: points}``)."""
        self.undo.beginMacro(text)
        for item, pts in new_points.items():
            self.undo.push(SetPoints(self.scene, item, pts, f"{text}: {item.name}"))
        self.undo.endMacro()

    def suggest_guides(self, count: int = 5, done=None) -> bool:
        """Replace the guides with ``count`` suggested ones, in one undoable step (see :mod:`.suggest`).

        The suggestion is a :class:`Job` (through :attr:`submit`). Anything
        that stops it (no muscle, no START or END area, the engine refusing)
        is one warning line in the log and the status bar, never an exception.
        Returns True when the job was submitted. ``done(outcome)`` is called
        once the guides are in place.
        """
        from .suggest import suggest_job

        def report(message, level):
            self.log(message, level)
            self.status.emit(message, 10000)

        try:
            job = suggest_job(self.scene, self.undo, count, report, done=done)
        except MuscleGuiError as exc:
            report(f"No guides suggested: {exc}", "warning")
            return False
        self.status.emit(f"Suggesting {int(count)} guide fibres…", 0)
        self.submit(job)
        return True

    def set_area_settings(self, item: OutlineItem, **settings) -> None:
        """Change an area's share, line flag or band width as one undoable step (saved in ``case.json``).

        Raises
        ------
        InputError
            For a share outside [0, 1] or a band width that is not positive.
        """
        share = settings.get("share")
        if share is not None and not 0.0 <= float(share) <= 1.0:
            raise InputError(f"a share is a fraction from 0 to 1 of the side's fibres, got {share!r}")
        width = settings.get("band_width")
        if width is not None and not float(width) > 0:
            raise InputError(f"a band width must be positive, got {width!r}")
        changed = {k: v for k, v in settings.items() if getattr(item, k) != v}
        if changed:
            what = ", ".join(f"{k.replace('_', ' ')} {'default' if v is None else v}" for k, v in changed.items())
            self.undo.push(SetAreaSettings(self.scene, item, f"{item.name}: {what}", **changed))

    # ================================================================ cuts
    def recut(self, item: OutlineItem) -> None:
        """Cut the area of a closed outline again; the cut itself is a :class:`Job` (off the GUI thread)."""
        version = self._cut_version.get(item.uid, 0) + 1
        self._cut_version[item.uid] = version
        if not item.closed or len(item.points) < (2 if item.line else 3):
            if item.area is not None and not item.area_from_file:
                self.scene.set_area(item, None, reason="the outline is not closed" if len(item.points) else None)
            return
        # A copy of its own: the viewer renders the bone meanwhile and a run may read its
        # snapshot; VTK objects are not safe to share between threads (a shared bone hung the
        # renderer while a cut and a run went on).
        bone = item.bone.mesh.copy() if item.bone is not None else None
        points, label = item.points.copy(), item.name
        line, width = item.line, item.band_width if item.band_width is not None else self.params.line_band_width

        from musclegui.core.method.lines import cut_attachment

        # A partial of a module-level function: the job runner may compute it in another process.
        compute = functools.partial(cut_attachment, bone, points, label, line, width)

        def current() -> bool:
            # A newer edit (or a removal) made this cut obsolete: drop it.
            return self._cut_version.get(item.uid) == version and item in self.scene

        def apply(cut):
            if not current():
                return
            self.scene.set_area(item, cut.mesh, fallback=cut.fallback, reason=cut.reason)
            if cut.fallback:
                self.log(f"{item.name}: the ring could not be cut out of the bone ({cut.reason}); "
                         "its triangulated outline is used as the area.", "warning")
                self.status.emit(f"{item.name}: fallback area: {cut.reason}", 10000)
            else:
                self.log(f"{item.name}: area cut out ({cut.mesh.n_cells} triangles, area {cut.area:.4g}).")
                for notice in cut.notices:  # a hole filled, points reordered: the user should know
                    self.log(notice.message, "warning")

        def failed(exc):
            if not current():
                return
            if not isinstance(exc, (MuscleGuiError, ValueError)):
                exc = f"{type(exc).__name__}: {exc}"
            self.scene.set_area(item, None, reason=str(exc))
            self.log(f"{item.name}: no area: {exc}", "warning")

        # A newer cut of this outline makes an older one that has not started obsolete (its
        # apply would drop it anyway): while a run holds the jobs, edits must not pile up cuts.
        self.submit(Job(f"Cut {item.name}", compute, apply, failed, supersedes=("cut", item.uid)))

    # ========================================================= guide checks
    def check_guides(self):
        """The guides' live problems: (problems, marked points by guide uid, Warnings entries).

        A marked point list holds None for a problem of the whole guide. A
        crossing is marked on both guides but listed once.
        """
        from .problems import guide_problems

        muscle = self.scene.muscle.mesh if self.scene.muscle is not None else None
        guides = self.scene.guides
        probs = guide_problems([g.points for g in guides], muscle)
        marks: dict[int, list] = {}
        entries = []
        for p in probs:
            g = guides[p.guide]
            marks.setdefault(g.uid, []).extend([None] if p.points is None else list(p.points))
            if all(p.message != message for message, _ in entries):
                entries.append((p.message, ("guide", g.uid, p.points)))
        return probs, marks, entries

    # ================================================================= run
    def make_input(self):
        """The engine's input, (case, params), as copies; says what the run will leave out."""
        if self.scene.muscle is None:
            raise InputError("there is no muscle to decompose")
        for g in self.scene.guides:
            if 0 < len(g.points) < 2:
                self.log(f"{g.name} has {len(g.points)} point; the run ignores it.", "warning")
        for o in self.scene.outlines:
            if o.area is None and not (o.closed and len(o.points) >= 3):
                state = "open" if not o.closed else "not cut"
                self.log(f"{o.name} is {state} ({len(o.points)} points); the run ignores it.", "warning")
        self._run_state = self.input_state()
        return self.scene.to_case(), self.params

    def ahead_input(self):
        """The engine's input as :meth:`make_input` gives it, for a run ahead; None when none should run.

        Quiet (it is asked at every pause of a drag, and the release's run
        says what it leaves out), and None outside live mode or without a muscle.
        """
        if not self.live or self.scene.muscle is None:
            return None
        return self.scene.to_case(), self.params

    def set_result(self, dec):
        """A run finished: the result goes into the scene (panels observe it there); returns warning entries."""
        # The state the result was made from, when nothing changed since its run began.
        state = self.input_state()
        self._result_state = state if state == self._run_state else None
        self.scene.set_result(dec)
        total = dec.timings.get("total", max(dec.timings.values()) if dec.timings else 0.0)
        self.log(f"Decomposition: {dec.n_fibres} fibres in {total:.0f} ms "
                 f"({len(dec.splits)} splits, {len(dec.exceeding)} over the bend threshold).")
        for n in dec.notices:
            self.log(str(n), "warning")
        self._autosave_pending = True
        return self.result_warnings(dec)

    @staticmethod
    def result_warnings(dec) -> list:
        """The Warnings list's entries for a result (its notices, then fibres over the bend threshold)."""
        entries = [(n.message, ("notice", n)) for n in dec.notices]
        thr = to_degrees(dec.params.pennation_threshold)
        for i in dec.exceeding[:200]:
            a = to_degrees(max(dec.start_angle[i], dec.end_angle[i]))
            entries.append((f"Fibre {int(i)} bends {a:.0f}° (threshold {thr:.0f}°)", ("fibre", int(i))))
        return entries

    # ========================================================== save/export
    def default_folder(self, documents: str | Path | None) -> Path | None:
        """Where save and export dialogs start: the project's folder unless it is bundled, else documents."""
        for candidate in (self.project_folder, self.scene.folder):
            if candidate is not None and not is_protected(candidate):
                return Path(candidate).parent if candidate == self.scene.folder else Path(candidate)
        return Path(documents) if documents else None

    def default_project_name(self) -> str:
        muscle = self.scene.muscle
        stem = self.title or (muscle.name if muscle is not None else "musclegui")
        return f"{stem}_project" if self.project_folder is None else stem

    def default_export_name(self, what: str = "fibres", suffix: str = ".vtk") -> str:
        stem = self.title or (self.scene.muscle.name if self.scene.muscle is not None else "musclegui")
        return f"{stem}_{what}{suffix}"

    def _refuse_protected(self, path: Path) -> None:
        if is_protected(path):
            raise InputError(f"this is inside musclegui's bundled resources ({bundled_resources()}), "
                             "which are never written to; choose a folder of your own", path)

    def save_project(self, folder) -> list[Path]:
        """Save into ``folder`` (created when missing); returns the files written."""
        folder = Path(folder)
        self._refuse_protected(folder)
        if folder.exists() and not folder.is_dir():
            raise InputError("is a file, not a folder", folder)
        folder.mkdir(parents=True, exist_ok=True)
        written = projects.save_project(self.scene, self.params, folder)
        self.project_folder = folder
        self.undo.setClean()
        self._saved_params = self.params
        self._recovered = False
        self.log(f"Saved project to {folder} ({len(written)} files).")
        self.titleChanged.emit(self.title)
        self._update_modified()
        return written

    def export_fibres(self, path) -> Path:
        from musclegui.core.io.mesh_files import write_fibres

        res = self.scene.result
        if res is None:
            raise InputError("there are no fibres to export: run the decomposition first")
        path = Path(path)
        if path.suffix.lower() not in (".vtk", ".vtp"):
            path = path.with_suffix(".vtk")
        self._refuse_protected(path)
        write_fibres(res.decomposition, path)
        self.log(f"Exported {res.decomposition.n_fibres} fibres to {path}"
                 + (" (out of date: the case changed after this run)." if res.stale else "."),
                 "warning" if res.stale else "info")
        return path

    def export_areas(self, folder) -> list[Path]:
        from musclegui.core.io.mesh_files import write_polydata

        folder = Path(folder)
        self._refuse_protected(folder)
        written, counters = [], {Side.START: 0, Side.END: 0}
        for o in self.scene.outlines:
            if o.area is None:
                continue
            k = counters[o.side]
            counters[o.side] += 1
            try:
                written.append(write_polydata(folder / f"{o.side.prefix}a{k}.vtk", o.area,
                                              space=self.scene.space or "LPS"))
            except OSError as exc:
                raise OSError(f"{folder}: {exc} ({len(written)} areas were written)") from None
        self.log(f"Exported {len(written)} attachment areas to {folder}.")
        return written

    # ============================================================= autosave
    def autosave_job(self) -> Job | None:
        """A job that writes this instance's autosave, or None when nothing changed since the last one."""
        if self.autosaver is None or not self._autosave_pending or self.scene.muscle is None:
            return None
        snap = projects.snapshot(self.scene, self.params, extra={"autosave": {
            "pid": os.getpid(), "source": str(self.project_folder) if self.project_folder else None,
            "time": time.time()}})
        self._autosave_pending = False
        saver = self.autosaver

        def failed(exc):
            self._autosave_pending = True
            self.log(f"Autosave failed: {exc}", "warning")

        def written(_folder):
            # The recovered work is now in this instance's own autosave.
            if self._recovered_from is not None:
                Autosaver.discard_other(self._recovered_from)
                self._recovered_from = None

        try:
            folder = saver.ready()
        except OSError as exc:
            failed(exc)
            return None
        return Job("Autosave", functools.partial(projects.write_snapshot, snap, folder), written, failed,
                   supersedes="autosave")

    def autosave(self) -> Path | None:
        """Autosave now, through :attr:`submit`; returns this instance's autosave folder when one was started."""
        job = self.autosave_job()
        if job is None:
            return None
        self.submit(job)
        return self.autosaver.folder

    def crashed_autosaves(self) -> list[dict]:
        return self.autosaver.crashed() if self.autosaver is not None else []

    def recover(self, info: dict) -> None:
        """Open a dead instance's autosave; it stays unsaved until the user saves it."""
        self.open_case(info["folder"])
        # Kept until this instance's first autosave holds the work (or a clean exit).
        self._recovered_from = Path(info["folder"])
        self.project_folder = Path(info["source"]) if info.get("source") else None
        self._recovered = True
        self._autosave_pending = True
        self.log("Restored the autosaved work. Save it to keep it.")
        self.titleChanged.emit(self.title)
        self._update_modified()

    def keep_for_recovery(self) -> Path | None:
        """Before an exit that cannot ask (Ctrl-C, SIGTERM): put unsaved work into the autosave now.

        Writes the autosave on the calling thread. Returns the autosave
        folder when it holds unsaved work, which :meth:`close` must then keep
        for the next start to offer; None when nothing is unsaved.
        """
        if self.autosaver is None or self.scene.muscle is None or not self.modified:
            return None
        # Always a fresh snapshot: an autosave job held back by a run (and dropped on close)
        # already counted as written.
        self._autosave_pending = True
        job = self.autosave_job()
        if job is not None:
            run_job_now(job)
        folder = self.autosaver.folder
        return folder if (folder / projects.PROJECT_FILE).exists() else None

    def close(self, keep_autosave: bool = False) -> None:
        """A clean exit: this instance's autosave goes; other instances' stay.

        With ``keep_autosave`` (an exit on a signal with unsaved work, see
        :meth:`keep_for_recovery`) this instance's autosave stays, and so
        does a recovered one it has not yet replaced: the next start offers it.
        """
        if keep_autosave:
            return
        if self.autosaver is not None:
            self.autosaver.discard()
        if self._recovered_from is not None:
            Autosaver.discard_other(self._recovered_from)
            self._recovered_from = None
