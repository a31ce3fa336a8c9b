"""What the session reads and writes: open, import, save, export, autosave and recovery, without Qt.

:class:`SessionFiles` is the file half of :class:`~musclegui.logic.session.Session`, which is made
of it: the state and the signals it uses are the session's. The window (``widgets/files.py``)
asks the user for the paths; nothing is ever written into the bundled ``resources/`` folder.
"""

from __future__ import annotations

import functools
import os
import time
from pathlib import Path

from musclegui.core.errors import InputError, MuscleGuiError
from musclegui.core.model import Side
from musclegui.core.parameters import Parameters

from . import project as projects
from .autosave import Autosaver
from .commands import AddItem
from .jobs import Job, run_job_now
from .scene import MUSCLE, MeshItem, Scene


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


class SessionFiles:
    """Opening, importing, saving, exporting and autosaving; a part of :class:`~musclegui.logic.session.Session`."""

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
