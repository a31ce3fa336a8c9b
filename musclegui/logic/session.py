"""The application logic behind the window, without Qt.

:class:`Session` opens, imports, re-cuts, saves, exports and autosaves, and
decides what live mode does after an edit. The window (``widgets``) only
asks the user (file dialogs, message boxes) and shows what the session
reports through its signals; tests drive a session without any window.
What it reads and writes is in :mod:`.files` (:class:`~.files.SessionFiles`, a part of it).

Long work is handed out as :class:`~.jobs.Job` objects (:mod:`.jobs`). :attr:`Session.submit`
decides where jobs run; by default they run at once on the calling thread.
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Callable

from psygnal import Signal

from musclegui.core.angles import to_degrees
from musclegui.core.errors import InputError, MuscleGuiError
from musclegui.core.model import Side
from musclegui.core.parameters import Parameters

from .autosave import Autosaver
from .commands import AddItem, RemoveItem, Rename, ReorderGuides, SetAreaSettings, SetPoints, SetVisible
from .files import SessionFiles
from .jobs import Job, run_job_now
from .scene import GUIDE, MUSCLE, OUTLINE, RESULT, Change, GuideItem, MeshItem, OutlineItem, Scene

#: Live mode's delay after a guide or outline edit (ms): none, the run starts as soon as the
#: edit's signals are done (the window's runner merges the edits of one call); parameter edits
#: use the runner's debounce.
EDIT_DELAY_MS = 0
#: Live mode runs ahead when a dragged guide point has rested this long (ms): the release then
#: usually finds its result computed (docs/performance.md, "Live drag on two_head").
DRAG_PAUSE_MS = 40

START_COLOUR, END_COLOUR = (0.20, 0.85, 0.30), (0.95, 0.55, 0.15)


class Session(SessionFiles):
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
