"""Reading and writing meshes, polylines and case folders.

Readers turn every problem with a file into an
:class:`~musclegui.core.errors.InputError` that names the file: VTK's own
complaints are caught (they never reach stderr) and an empty result is
detected, since VTK often "reads" a corrupt file as an empty mesh.

The case folder layout is the thesis's (section 6.4)::

    m0.vtk            the muscle
    f0.vtk, f1.vtk..  guide fibres, in order across the surface
    ab#.vtk, ao#.vtk  bone and outline of START (origin) area #
    bb#.vtk, bo#.vtk  bone and outline of END (insertion) area #
    aa#.vtk, ba#.vtk  cut-out areas, used instead of cutting again

Any of these may also be ``.vtp``, ``.stl``, ``.ply`` or ``.obj``; ``.vtk``
wins when both exist. Guides and outlines may also be 3D Slicer markups,
``f#.mrk.json`` (a Curve) and ``ao#``/``bo#.mrk.json`` (a ClosedCurve), used
when no mesh-format file of that name exists.

Coordinates are LPS inside musclegui (:mod:`musclegui.core.coords`): an
untagged file is LPS, a ``SPACE=RAS`` file or a RAS markup is converted.
"""

from __future__ import annotations

import contextlib
import csv
import errno
import json
import logging
import math
import os
import re
import stat
import tempfile
import threading
import time
from contextlib import contextmanager
from io import StringIO
from pathlib import Path

import numpy as np
import pyvista as pv
from . import vtk_classes as vtk
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree
from vtkmodules.util.numpy_support import numpy_to_vtk, numpy_to_vtkIdTypeArray, vtk_to_numpy

from . import coords, markups
from .case_settings import AREA_KEYS, CASE_FILE, read_case_file
from .declared import check_declared
from .errors import InputError, Notice
from .guarded import read_head
from .model import GROUPS, AttachmentArea, Decomposition, MuscleCase, Side
from musclegui.core.mesh.repair import repair_mesh
from musclegui.core.checks.validate import drop_repeats
from .safe_read import READER as SHARED_READER
from .safe_read import RawMesh, ReadFailed

#: File extensions the readers accept, in order of preference within a case folder.
MESH_EXTENSIONS = (".vtk", ".vtp", ".stl", ".ply", ".obj")
#: Coordinate-system tags that 3D Slicer understands.
SPACES = ("LPS", "RAS")

_SPACE_RE = re.compile(rb"SPACE=([A-Za-z]+)")
_SOURCE_RE = re.compile(rb"SOURCE=([0-9a-f]{16,64})")
#: Part of every cut area's content key: raise it when the cut's result changes for the same input,
#: so that caches written by an older cut are cut again.
CUT_VERSION = 2
_NUMBER = r"(0|[1-9][0-9]*)"
_LAYOUT_RE = re.compile(rf"^(?:m0|f{_NUMBER}|[ab][abo]{_NUMBER})$")
#: Layout names that may be a Slicer markups file instead (guides and outlines).
_MARKUPS_LAYOUT_RE = re.compile(rf"^(?:f{_NUMBER}|[ab]o{_NUMBER})$")
#: Extension of Slicer markups files; ranked after every mesh format.
MARKUPS_EXTENSION = ".mrk.json"


# --------------------------------------------------------------------------- writing

#: Our temporary files: ``.<name>.partial-<pid>-<random><suffix>`` beside the
#: target. The pid lets a later run tell a dead writer's leftovers from a live
#: one's; the suffix keeps the extension, which VTK and pyvista choose the
#: format by.
_TEMP_RE = re.compile(r"^\.(?P<stem>.+)\.partial-(?P<pid>[0-9]+)-[a-z0-9_]{8}(?P<suffix>\.[^.]*)?$")
#: Temporaries of musclegui before 0.2 (``.output-7z71iqk9.vtk``): recognised
#: only for the stems it wrote, since the pattern alone is too loose.
_LEGACY_TEMP_RE = re.compile(r"^\.(?P<stem>.+)-[a-z0-9_]{8}(?P<suffix>\.[^.]*)$")
#: A temporary untouched for this long is no longer being written.
STALE_TEMP_SECONDS = 300.0


def _temp_prefix(path: Path) -> str:
    return f".{path.stem}.partial-{os.getpid()}-"


#: A commit's journal: ``.musclegui-commit-<pid>-<random>.json`` in its first target's folder.
_JOURNAL_RE = re.compile(r"^\.musclegui-commit-(?P<pid>[0-9]+)-[a-z0-9_]{8}\.json$")


class WriteBatch:
    """Files written to temporaries and renamed over their targets together.

    :func:`atomic_write` with a batch leaves its temporary in place;
    :meth:`commit` renames them all, :meth:`discard` deletes them. As a
    context manager it commits on success and discards on an exception, so
    that a failure while writing the last file (a full disk, say) leaves
    every target as it was.

    A commit of several files is all or nothing across a kill: before the
    first rename, :meth:`prepare` writes a journal naming the temporaries
    (durable, in the first target's folder), and the journal goes after the
    last. A process killed in between leaves the journal, and the next
    :func:`finish_interrupted_commits` on that folder renames what is left,
    so the outputs are all the new ones; a kill before the journal leaves
    all the old ones.
    """

    def __init__(self):
        self._staged: list[tuple[Path, Path]] = []
        self._journal: Path | None = None

    def add(self, tmp: Path, path: Path) -> None:
        """Take over a written temporary ``tmp`` that is to become ``path``."""
        self._staged.append((tmp, path))

    def prepare(self) -> None:
        """Write the journal that makes the commit complete after a kill (from here on, the new files win)."""
        if self._journal is not None or len(self._staged) < 2:
            return
        folder = self._staged[0][1].parent
        fd, name = tempfile.mkstemp(prefix=f".musclegui-commit-{os.getpid()}-", suffix=".json", dir=folder)
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            json.dump({"renames": [str(tmp) for tmp, _ in self._staged]}, fh)
            fh.flush()
            os.fsync(fh.fileno())
        self._journal = Path(name)

    def commit(self) -> None:
        """Rename every temporary over its target, in the order they were written."""
        self.prepare()
        while self._staged:
            tmp, path = self._staged[0]
            try:
                os.replace(tmp, path)
            except OSError as exc:
                raise OSError(exc.errno, exc.strerror, str(path)) from None
            self._staged.pop(0)
        self._drop_journal()

    def discard(self) -> None:
        """Delete every temporary not yet committed (and the journal: the old files stay)."""
        for tmp, _ in self._staged:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        self._staged.clear()
        self._drop_journal()

    def _drop_journal(self) -> None:
        if self._journal is not None:
            with contextlib.suppress(OSError):
                os.unlink(self._journal)
            self._journal = None

    def __enter__(self) -> "WriteBatch":
        return self

    def __exit__(self, kind, value, tb) -> None:
        if kind is None:
            self.commit()
        self.discard()


def finish_interrupted_commits(folder: str | Path) -> list[Path]:
    """Complete the commits that a killed process left half done in ``folder``; returns the files put in place.

    Only a journal of a process that is no longer running is taken, and only
    its own temporaries (named ``.<stem>.partial-<its pid>-...``) are renamed,
    each to the target its name encodes, in the same folder: a damaged or
    planted journal can move nothing else.
    """
    from .guarded import read_json

    done: list[Path] = []
    try:
        entries = [e for e in os.scandir(folder) if _JOURNAL_RE.match(e.name)]
    except OSError:
        return done
    for entry in entries:
        pid = int(_JOURNAL_RE.match(entry.name)["pid"])
        if pid == os.getpid() or _alive(pid):
            continue
        try:
            doc = read_json(entry.path, "an interrupted commit's journal", max_bytes=1 << 20)
        except (OSError, InputError):
            doc = None
        names = doc.get("renames", []) if isinstance(doc, dict) else []
        for name in names if isinstance(names, list) else []:
            tmp = Path(str(name))
            found = _TEMP_RE.match(tmp.name)
            if not found or int(found["pid"]) != pid:
                continue
            try:
                if not stat.S_ISREG(tmp.lstat().st_mode):
                    continue
                target = tmp.parent / f"{found['stem']}{found['suffix'] or ''}"
                os.replace(tmp, target)
            except OSError:
                continue
            done.append(target)
        with contextlib.suppress(OSError):
            os.unlink(entry.path)
    return done


def _umask() -> int:
    """The process's umask, read without changing it where the system allows.

    ``os.umask`` can only be read by setting it, which is process-wide: an
    autosave thread must not open a window in which other threads create
    world-writable files, so Linux's /proc is asked first.
    """
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


@contextmanager
def atomic_write(path: str | Path, batch: WriteBatch | None = None):
    """Write a file through a temporary beside it, renamed over it when done.

    A crash, a kill or a full disk therefore never leaves half a file under
    the target's name, and a symbolic link at the target is replaced, never
    written through. This is the one atomic writer of the package (the GUI's
    project file uses it too).

    Parameters
    ----------
    path : str or Path
        The target. Missing parent folders are created.
    batch : WriteBatch, optional
        Leave the temporary to ``batch`` (renamed by its ``commit()``)
        instead of renaming it at once.

    Yields
    ------
    Path
        The temporary to write into (same folder and extension as ``path``).

    Raises
    ------
    OSError
        Any failure, with ``filename`` set to ``path``, never to the
        temporary's name, which means nothing to a user.
    """
    path = Path(path)
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(prefix=_temp_prefix(path), suffix=path.suffix, dir=path.parent)
        os.close(fd)
        tmp = Path(name)
        # mkstemp makes the file owner-only; give it the mode any new file would get.
        os.chmod(tmp, 0o666 & ~_umask())
        yield tmp
        with open(tmp, "rb+") as fh:  # durable before it replaces the old file
            os.fsync(fh.fileno())
        if batch is not None:
            batch.add(tmp, path)
            tmp = None
        else:
            os.replace(tmp, path)
    except OSError as exc:
        raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from None
    finally:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)


def remove_own_temps(folder: str | Path, pid: int | None = None) -> None:
    """Delete the temporaries process ``pid`` (default: this one) left in ``folder``.

    Safe to call from a signal handler that is about to end the process.
    """
    pid = os.getpid() if pid is None else pid
    with contextlib.suppress(OSError):
        for entry in os.scandir(folder):
            match = _TEMP_RE.match(entry.name)
            if match and int(match["pid"]) == pid:
                with contextlib.suppress(OSError):
                    os.unlink(entry.path)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, ValueError):
        return True  # someone else's live process, or not a pid at all: keep
    return True


def remove_stale_temps(folder: str | Path, stems: tuple[str, ...] = (),
                       older_than: float = STALE_TEMP_SECONDS) -> list[Path]:
    """Delete temporaries a killed run left in ``folder``.

    A file is removed only when it matches our pattern, has not been
    modified for ``older_than`` seconds and the process named in it is not
    alive (a writer on another machine sharing the folder is protected by
    the age alone). Temporaries of older versions (``.output-7z71iqk9.vtk``)
    carry no pid and are removed by age, only for the given target ``stems``.

    Parameters
    ----------
    folder : str or Path
    stems : tuple of str
        Target names without extension (``"output"``, ``"aa0"``) whose
        old-style temporaries may be removed.
    older_than : float
        Seconds.

    Returns
    -------
    list of Path
        The files removed.
    """
    removed = []
    now = time.time()
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    for entry in entries:
        if not entry.name.startswith("."):
            continue
        ours = _TEMP_RE.match(entry.name)
        legacy = None if ours else _LEGACY_TEMP_RE.match(entry.name)
        if not ours and not (legacy and legacy["stem"] in stems):
            continue
        try:
            if not entry.is_file(follow_symlinks=False) or now - entry.stat(follow_symlinks=False).st_mtime < older_than:
                continue
            if ours and _alive(int(ours["pid"])):
                continue
            os.unlink(entry.path)
            removed.append(Path(entry.path))
        except OSError:
            continue
    return removed


#: VTK's XML writer of each XML extension this module writes (a polydata, a direction grid, a volume mesh).
XML_WRITERS = {".vtp": "vtkXMLPolyDataWriter", ".vti": "vtkXMLImageDataWriter",
               ".vtu": "vtkXMLUnstructuredGridWriter"}


def _write_vtk_file(tmp: Path, poly: pv.DataSet, path: Path, space: str | None, header: str) -> None:
    """Write ``poly`` into ``tmp`` in the format of ``path``'s extension, VTK's log kept quiet."""
    suffix = path.suffix.lower()
    with _quiet_vtk() as window:
        if suffix in (".vtk", *XML_WRITERS):
            if suffix == ".vtk":
                writer = vtk.vtkPolyDataWriter()
                writer.SetFileVersion(42)
                writer.SetFileTypeToBinary()
                writer.SetHeader(f"{header} SPACE={space}" if space else header)
            else:
                tagged = poly.copy(deep=False)
                tagged.GetFieldData().RemoveArray("SPACE")
                if space:
                    tag = vtk.vtkStringArray()
                    tag.SetName("SPACE")
                    tag.InsertNextValue(space)
                    tagged.GetFieldData().AddArray(tag)
                poly = tagged
                writer = getattr(vtk, XML_WRITERS[suffix])()
                writer.SetDataModeToAppended()
            writer.SetFileName(str(tmp))
            writer.SetInputData(poly)
            ok = writer.Write() == 1
        else:
            try:
                poly.save(tmp)
                ok = True
            except (OSError, RuntimeError, ValueError):
                ok = False
    text = window.GetOutput()
    text = text.decode("utf-8", "replace") if isinstance(text, bytes) else text
    if text.strip():
        # Kept out of the terminal, but not lost: a debug log shows it.
        logging.getLogger(__name__).debug("VTK while writing %s: %s", path, text.strip())
    if "ERROR" in text:
        ok = False
    if not ok:
        # VTK says "Ran out of disk space" (legacy) or "Error writing" (XML) and sets no errno.
        if "disk space" in text.lower() or _disk_full(tmp):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        reason = _vtk_reason(window)
        raise OSError(errno.EIO, "VTK could not write the file" + (f" ({reason})" if reason else ""), str(path))


def _disk_full(path: Path) -> bool:
    try:
        st = os.statvfs(path.parent)
    except OSError:
        return False
    return st.f_bavail * st.f_frsize < 64 * 1024


def write_polydata(path: str | Path, poly: pv.PolyData, space: str | None = "LPS",
                   header: str = "musclegui", batch: WriteBatch | None = None) -> Path:
    """Write a PolyData atomically, choosing the format by extension.

    Parameters
    ----------
    path : str or Path
        Target file. ``.vtk`` is written as legacy VTK file version 4.2
        (binary), so that older readers and 3D Slicer open it; ``.vtp`` as
        VTK XML; any other extension goes through pyvista (``.stl``,
        ``.ply``, ``.obj``). ``.vti`` and ``.vtu`` (VTK XML) take an image
        and an unstructured grid: the fibre direction fields.
    poly : pyvista.PolyData, or pyvista.ImageData / UnstructuredGrid for ``.vti`` / ``.vtu``
        The data to write.
    space : str or None
        Coordinate-system tag (``"LPS"`` or ``"RAS"``) put in the legacy
        header as ``SPACE=...``, which 3D Slicer reads. In a ``.vtp`` it goes
        into a one-value string field array ``SPACE``, where Slicer looks for
        it. ``None`` writes no tag.
    header : str
        Start of the legacy header line.
    batch : WriteBatch, optional
        Rename into place with the batch's other files (see :func:`atomic_write`).

    Returns
    -------
    Path
        The path written.

    Raises
    ------
    OSError
        Naming ``path``; a full disk has ``errno.ENOSPC``. VTK's own
        messages never reach the terminal.
    """
    path = Path(path)
    with atomic_write(path, batch) as tmp:
        _write_vtk_file(tmp, poly, path, space, header)
    return path


# --------------------------------------------------------------------------- reading

# VTK's output window and logger verbosity are process-wide (one instance for
# all threads), so the lock that guards swapping them is process-wide too: it
# protects a global resource of VTK's, not state of ours.
_VTK_OUTPUT_LOCK = threading.RLock()

#: The reader every loader of this module uses (:data:`musclegui.core.safe_read.READER`).
READER = SHARED_READER


@contextmanager
def _quiet_vtk():
    """Collect VTK's error and warning text instead of letting it reach stderr.

    Yields the :class:`vtkStringOutputWindow` that receives the text (read it
    with :func:`_vtk_reason`, or ``GetOutput()`` for all of it). Threads
    that enter at once take turns (one lock around the process-global
    output window); a VTK call made at that time by a thread outside the
    block also lands in this window, never on the terminal. Re-entrant.
    """
    with _VTK_OUTPUT_LOCK:
        window = vtk.vtkStringOutputWindow()
        previous = vtk.vtkOutputWindow.GetInstance()
        vtk.vtkOutputWindow.SetInstance(window)
        try:
            with pv.vtk_verbosity("off"):
                yield window
        finally:
            vtk.vtkOutputWindow.SetInstance(previous)


_VTK_MESSAGE = re.compile(r"(ERROR|[Ww]arning): In [^\n]*\n([^\n]*)")


def _vtk_reason(text) -> str:
    """The first VTK error (else warning) message, cleaned up to show a user.

    Parameters
    ----------
    text : str, bytes or vtkStringOutputWindow
        VTK's collected output.
    """
    if hasattr(text, "GetOutput"):
        text = text.GetOutput()
    if isinstance(text, bytes):
        text = text.decode("utf-8", "replace")
    found = sorted(_VTK_MESSAGE.findall(text or ""), key=lambda m: m[0] != "ERROR")
    for _, line in found:
        message = line.split("): ", 1)[-1].strip()
        # Messages that quote the file's bytes are noise for a user.
        printable = re.match(r"[ -~]*", message).group(0)
        message = printable.split(" for file:")[0].rstrip(" :.!")
        if message:
            return message[:120]
    return ""


def _read_raw(path: Path, what: str, kind: str, kind_words: str) -> tuple[RawMesh, np.ndarray]:
    """Read a file in :data:`READER`'s child, every problem an InputError; returns its raw data and points.

    The one guarded path of the mesh readers: only a regular file is opened
    (a FIFO would hang), the sizes its header declares are checked first
    (:func:`~musclegui.core.declared.check_declared`), VTK reads it in the
    child process (a crash or an abort there is an error here), any error or
    warning VTK reports means the file is corrupt, and the output must be a
    ``kind`` (``"vtkPolyData"``) with finite points.
    """
    if not path.exists():
        raise InputError(f"{what} not found", path)
    if not path.is_file():
        raise InputError(f"{what} is not a file", path)
    try:
        with open(path, "rb"):
            pass
    except OSError as exc:
        raise InputError(f"cannot open this {what}: {exc.strerror}", path) from None
    suffix = path.suffix.lower()
    problem = check_declared(path)
    if problem:
        raise InputError(f"the {what} is corrupt: {problem}", path)
    try:
        raw = READER.read(path)
    except ReadFailed as exc:
        raise InputError(f"cannot read this {what}: {exc.reason}", path) from None
    if raw.error:
        raise InputError(f"cannot read this {what}: {raw.error}", path)
    reason = _vtk_reason(raw.messages)
    if raw.messages:
        raise InputError(f"the {what} is corrupt or not a {suffix or 'mesh'} file"
                         + (f": VTK reported \"{reason}\"" if reason else " (VTK reported a problem reading it)"),
                         path)
    if not raw.kind:
        raise InputError(f"cannot read this {what}: it is corrupt or not a {suffix or 'mesh'} file", path)
    if raw.kind != kind:
        raise InputError(f"the {what} holds a {raw.kind.removeprefix('vtk')}, not {kind_words}", path)
    if raw.points is None or len(raw.points) == 0:
        raise InputError(f"the {what} is empty (no points); it may also be corrupt or not a {suffix} file",
                         path)
    points = raw.points.reshape(-1, 3)
    bad = ~np.isfinite(points).all(axis=1)
    if bad.any():
        raise InputError(f"the {what} has {int(bad.sum())} point(s) with NaN or infinite coordinates "
                         f"(first: point {int(np.flatnonzero(bad)[0])})", path)
    return raw, points


def read_polydata(path: str | Path, what: str = "file") -> pv.PolyData:
    """Read any PolyData file, with every problem turned into an InputError (see :func:`_read_raw`).

    Points come back as float64. A ``SPACE`` field array (a Slicer tag in a
    ``.vtp``) is removed, as Slicer itself does, so it is not written twice.
    """
    path = Path(path)
    raw, points = _read_raw(path, what, "vtkPolyData", "polygonal data (PolyData)")
    return _polydata(raw, points, what, path)


#: Points of each fixed-size VTK cell type a volume mesh may hold (VTK's numbers): vertex, line,
#: triangle, pixel, quad, tetra, voxel, hexahedron, wedge, pyramid and their quadratic kinds.
CELL_POINTS = {1: 1, 3: 2, 5: 3, 8: 4, 9: 4, 10: 4, 11: 8, 12: 8, 13: 6, 14: 5,
               21: 3, 22: 6, 23: 8, 24: 10, 25: 20, 26: 15, 27: 13}
#: The 3-D ones among them.
VOLUME_CELLS = frozenset({10, 11, 12, 13, 14, 24, 25, 26, 27})


def read_unstructured_grid(path: str | Path, what: str = "volume mesh") -> pv.UnstructuredGrid:
    """Read an unstructured grid (``.vtu``, or a legacy ``.vtk`` one) through the guarded path.

    Its cells are checked before VTK uses them: offsets that fit the
    connectivity, every point index inside the point list, and each cell's
    point count the one its type has (a hexahedron type over a tetrahedron's
    four points corrupted the heap). Only the fixed-size types of
    :data:`CELL_POINTS` are accepted.

    Raises
    ------
    InputError
        One line naming the file and, for a bad cell, which one.
    """
    path = Path(path)
    raw, points = _read_raw(path, what, "vtkUnstructuredGrid", "a volume mesh (UnstructuredGrid)")
    if "grid" not in raw.cells:
        raise InputError(f"the {what} has no cells", path)
    offsets, conn = raw.cells["grid"]
    types = np.asarray(raw.cell_types)
    n = len(types)
    cells = _cell_array(offsets, conn, len(points), what, path, n_cells=n)
    expected = np.full(256, -1, dtype=np.int64)
    expected[list(CELL_POINTS)] = list(CELL_POINTS.values())
    want = expected[types]
    unknown = np.flatnonzero(want < 0)
    if len(unknown):
        raise InputError(f"the {what} has cells of VTK type {int(types[unknown[0]])} (cell {int(unknown[0])}), "
                         "which a volume mesh here may not hold", path)
    wrong = np.flatnonzero(np.diff(offsets) != want)
    if len(wrong):
        c = int(wrong[0])
        raise InputError(f"the {what} is corrupt: cell {c} is of type {int(types[c])}, which has {int(want[c])} "
                         f"points, but lists {int(offsets[c + 1] - offsets[c])}", path)
    grid = pv.UnstructuredGrid()
    grid.points = points.astype(np.float64, copy=False)
    grid.SetCells(numpy_to_vtk(np.ascontiguousarray(types, dtype=np.uint8), deep=True,
                               array_type=vtk.VTK_UNSIGNED_CHAR), cells)
    for where, arrays in (("point", raw.point_data), ("cell", raw.cell_data)):
        size = len(points) if where == "point" else n
        for name, values in arrays.items():
            if len(values) == size:
                (grid.point_data if where == "point" else grid.cell_data)[name] = values
    return grid


def _cell_array(offsets: np.ndarray, conn: np.ndarray, n_points: int, what: str, path: Path, word: str = "",
                n_cells: int | None = None) -> vtk.vtkCellArray:
    """The cells a reading child sent, checked, as a vtkCellArray that owns its memory.

    A damaged file can read "fine" with cells that point at points that do
    not exist; any VTK filter on it then crashes the whole process. The
    offsets must fit the connectivity (``n_cells + 1`` of them when the count
    is known) and every index must name a point. ``word`` names the cells in
    messages ("polygon"); without it a bad cell is named by its number.
    """
    fits = len(offsets) > 0 and (n_cells is None or len(offsets) == n_cells + 1)
    if not fits or offsets[0] != 0 or offsets[-1] != len(conn) or np.any(np.diff(offsets) < 0):
        raise InputError(f"the {what} is corrupt: its {word + ' ' if word else ''}cells do not fit their point "
                         "list", path)
    if len(conn) and (conn.min() < 0 or conn.max() >= n_points):
        out = int(np.flatnonzero((conn < 0) | (conn >= n_points))[0])
        who = f"a {word}" if word else f"cell {int(np.searchsorted(offsets, out, side='right') - 1)}"
        raise InputError(f"the {what} is corrupt: {who} refers to point {int(conn[out])} but the file has "
                         f"{n_points} points", path)
    # Deep copies (~10 ms per million cells): VTK then owns its memory outright.
    cells = vtk.vtkCellArray()
    cells.SetData(numpy_to_vtkIdTypeArray(np.ascontiguousarray(offsets, dtype=np.int64), deep=True),
                  numpy_to_vtkIdTypeArray(np.ascontiguousarray(conn, dtype=np.int64), deep=True))
    return cells


def _polydata(raw: RawMesh, points: np.ndarray, what: str, path: Path) -> pv.PolyData:
    """Build the PolyData from what the child read, checking the cells first (:func:`_cell_array`)."""
    n_points = len(points)
    poly = pv.PolyData()
    poly.points = points.astype(np.float64, copy=False)
    for kind, word, setter in (("polys", "polygon", poly.SetPolys), ("lines", "line", poly.SetLines),
                               ("verts", "vertex", poly.SetVerts), ("strips", "strip", poly.SetStrips)):
        if kind not in raw.cells:
            continue
        offsets, conn = raw.cells[kind]
        setter(_cell_array(offsets, conn, n_points, what, path, word=word))
    for where, arrays, attrs in (("point", raw.point_data, poly.GetPointData()),
                                 ("cell", raw.cell_data, poly.GetCellData())):
        size = n_points if where == "point" else poly.n_cells
        for name, values in arrays.items():
            if len(values) == size:  # VTK's readers keep what the header says; never attach a short array
                arr = numpy_to_vtk(np.ascontiguousarray(values), deep=True)
                arr.SetName(name)
                attrs.AddArray(arr)
        active = raw.active.get(where, {})
        for kind, setter in (("scalars", attrs.SetActiveScalars), ("vectors", attrs.SetActiveVectors),
                             ("normals", attrs.SetActiveNormals), ("tcoords", attrs.SetActiveTCoords)):
            if active.get(kind) in arrays:
                setter(active[kind])
    for name, values in raw.field_data.items():
        arr = numpy_to_vtk(np.ascontiguousarray(values), deep=True)
        arr.SetName(name)
        poly.GetFieldData().AddArray(arr)
    for name, values in raw.strings.items():
        if name == "SPACE":
            continue
        arr = vtk.vtkStringArray()
        arr.SetName(name)
        for value in values:
            arr.InsertNextValue(value)
        poly.GetFieldData().AddArray(arr)
    return poly


def load_mesh(path: str | Path) -> pv.PolyData:
    """Read a surface mesh from any file pyvista/VTK reads.

    Parameters
    ----------
    path : str or Path
        ``.vtk`` (legacy), ``.vtp``, ``.stl``, ``.obj``, ``.ply``, or another
        format pyvista reads that holds PolyData.

    Returns
    -------
    pyvista.PolyData
        The mesh as stored (not repaired), with float64 points.

    Raises
    ------
    InputError
        Naming the file: it is missing, unreadable or corrupt, not polygonal
        data, empty, has no polygons, or has NaN/infinite coordinates.
    """
    poly = read_polydata(path, "mesh file")
    if poly.GetNumberOfPolys() + poly.GetNumberOfStrips() == 0:
        raise InputError(f"the mesh file has no polygons, so it is not a surface "
                         f"({poly.GetNumberOfLines()} lines, {poly.GetNumberOfVerts()} vertices)", path)
    return poly


def read_space(path: str | Path) -> str | None:
    """The coordinate-system tag a file declares, as 3D Slicer reads it.

    Parameters
    ----------
    path : str or Path
        A legacy ``.vtk`` (``SPACE=XXX`` in its header, line 2), a ``.vtp``
        (a ``SPACE`` string field array), or an ``.stl``/``.ply``/``.obj``
        (``SPACE=XXX`` in its header or comments).

    Returns
    -------
    str or None
        ``"LPS"`` or ``"RAS"``, or None when the file declares neither (or
        cannot be read).
    """
    path = Path(path)
    suffix = path.suffix.lower()
    head = read_head(path, 4096)
    if head is None:
        return None
    if suffix == ".vtk":
        lines = head.split(b"\n")
        found = _SPACE_RE.search(lines[1]) if len(lines) > 1 else None
    elif suffix == ".vtp":
        # Read in the child like any other file: a corrupt .vtp must not crash us here either.
        try:
            tag = [] if check_declared(path) else READER.read(path).strings.get("SPACE", [])
        except ReadFailed:
            tag = []
        found = _SPACE_RE.search(f"SPACE={tag[0] if tag else ''}".encode())
    elif suffix == ".stl":
        found = _SPACE_RE.search(head[:80] if not head.startswith(b"solid") else head.split(b"\n")[0])
    elif suffix == ".ply":
        header = head.split(b"end_header")[0]
        found = next((m for line in header.split(b"\n") if line.startswith(b"comment")
                      for m in [_SPACE_RE.search(line)] if m), None)
    elif suffix == ".obj":
        found = next((m for line in head.split(b"\n") if line.startswith(b"#")
                      for m in [_SPACE_RE.search(line)] if m), None)
    else:
        found = None
    if found is None:
        return None
    value = found.group(1).decode().upper()
    return value if value in SPACES else None


def _cells(cell_array: vtk.vtkCellArray) -> tuple[np.ndarray, np.ndarray]:
    """Offsets and connectivity of a vtkCellArray as numpy arrays."""
    offsets = vtk_to_numpy(cell_array.GetOffsetsArray()).astype(np.int64)
    conn = vtk_to_numpy(cell_array.GetConnectivityArray()).astype(np.int64)
    return offsets, conn


def _chain(points: np.ndarray, offsets: np.ndarray, conn: np.ndarray, ring: bool, path) -> np.ndarray:
    """Order the edges of several line cells into one path (or ring)."""
    # Segments exported one by one often repeat their shared end points.
    scale = float(np.linalg.norm(np.ptp(points, axis=0)))
    tol = 1e-7 * max(scale, 1e-300)
    pairs = cKDTree(points).query_pairs(tol, output_type="ndarray")
    n = len(points)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n)) if len(pairs) \
        else coo_matrix((n, n))
    _, label = connected_components(graph, directed=False)

    # Edges: consecutive ids inside each cell.
    idx = np.arange(len(conn) - 1)
    inside = np.ones(len(conn) - 1, dtype=bool)
    inside[offsets[1:-1] - 1] = False  # pair straddling two cells
    a, b = label[conn[idx[inside]]], label[conn[idx[inside] + 1]]
    keep = a != b
    a, b = a[keep], b[keep]
    if len(a) == 0:
        raise InputError("the line cells have no length (all their points coincide)", path)
    first_edge = (a[0], b[0])
    und = np.unique(np.sort(np.stack([a, b], axis=1), axis=1), axis=0)
    nodes, und = np.unique(und, return_inverse=True)
    und = und.reshape(-1, 2)
    m = len(nodes)
    degree = np.bincount(und.ravel(), minlength=m)
    if degree.max() > 2:
        raise InputError(f"the line segments branch at {int((degree > 2).sum())} points; they do not form "
                         f"one chain", path)
    adj = coo_matrix((np.ones(len(und)), (und[:, 0], und[:, 1])), shape=(m, m))
    n_parts, _ = connected_components(adj, directed=False)
    if n_parts > 1:
        raise InputError(f"the line segments form {n_parts} separate pieces, not one chain", path)
    closed = bool((degree == 2).all())
    if closed and not ring:
        raise InputError("the line segments form a closed loop, not a path from start to end", path)
    neighbours = np.full((m, 2), -1, dtype=np.int64)
    fill = np.zeros(m, dtype=np.int64)
    for u, v in und:  # at most a few thousand edges
        neighbours[u, fill[u]] = v
        fill[u] += 1
        neighbours[v, fill[v]] = u
        fill[v] += 1
    if closed:  # walk the ring the way the file's first segment points
        order = [int(np.searchsorted(nodes, first_edge[0])), int(np.searchsorted(nodes, first_edge[1]))]
    else:
        start = int(np.flatnonzero(degree == 1)[0])
        order = [start, int(neighbours[start, 0])]
    while len(order) < m:
        here, prev = order[-1], order[-2]
        order.append(int(neighbours[here, 0] if neighbours[here, 0] != prev else neighbours[here, 1]))
    order = np.asarray(order)
    if not closed:
        where = {int(node): k for k, node in enumerate(order)}
        u, v = (int(np.searchsorted(nodes, e)) for e in first_edge)
        if where[u] > where[v]:  # keep the direction the file's first segment gives
            order = order[::-1]
    # One representative point per merged node: the first point with that label.
    rep = np.full(label.max() + 1, -1, dtype=np.int64)
    rep[label[::-1]] = np.arange(n)[::-1]
    return points[rep[nodes[order]]]


def load_polyline(path: str | Path, ring: bool = False) -> np.ndarray:
    """Read one ordered polyline: a guide fibre or an outline.

    The file may hold one polyline; or many line cells (typically 2-point
    segments, possibly each with its own copy of the shared points) that
    chain into one path; or bare points in order (vertex cells, or points
    with no cells); or, for a ring, one polygon. Consecutive duplicate
    points are dropped.

    Parameters
    ----------
    path : str or Path
    ring : bool
        The polyline is a closed ring (an outline): segments may close into a
        loop, and a last point repeating the first is dropped.

    Returns
    -------
    (k, 3) ndarray
        The points in order. For chained segments the direction is the one
        the file's first segment points in.

    Raises
    ------
    InputError
        Naming the file: unreadable, empty, NaN coordinates, a surface
        instead of a line, or segments that do not form one chain (they
        branch, fall into pieces, or close into a loop for a guide).
    """
    poly = read_polydata(path, "polyline file")
    # Finite but huge coordinates (a damaged file) overflow the length measures; their
    # warnings say nothing a user can act on, and would reach the terminal.
    with np.errstate(over="ignore", invalid="ignore"):
        return _polyline(poly, ring, Path(path))


def _polyline(poly: pv.PolyData, ring: bool, path: Path) -> np.ndarray:
    points = np.asarray(poly.points, dtype=float)
    if poly.GetNumberOfLines():
        offsets, conn = _cells(poly.GetLines())
        if poly.GetNumberOfLines() == 1:
            out = points[conn]
        else:
            out = _chain(points, offsets, conn, ring, path)
    elif ring and poly.GetNumberOfPolys() == 1 and not poly.GetNumberOfStrips():
        # An outline stored as one polygon face: its corners are the ring.
        _, conn = _cells(poly.GetPolys())
        out = points[conn]
    elif poly.GetNumberOfPolys() or poly.GetNumberOfStrips():
        raise InputError(f"the file holds a surface ({poly.GetNumberOfPolys()} polygons), not a polyline "
                         f"or points", path)
    elif poly.GetNumberOfVerts():
        _, conn = _cells(poly.GetVerts())
        out = points[conn]
    else:
        out = points
    return drop_repeats(out, ring=ring)


# --------------------------------------------------------------------------- case folders

def _layout_files(folder: Path) -> dict[str, Path]:
    """Stem -> path of the case-layout files in a folder, preferring ``.vtk``."""
    found: dict[str, Path] = {}
    rank = {ext: k for k, ext in enumerate(MESH_EXTENSIONS + (MARKUPS_EXTENSION,))}
    for entry in sorted(folder.iterdir()):
        ext, stem = _layout_key(entry)
        if ext in rank and entry.is_file():
            old = found.get(stem)
            if old is None or rank[ext] < rank[_layout_key(old)[0]]:
                found[stem] = entry
    return found


def _layout_key(path: Path) -> tuple[str | None, str]:
    """(extension, layout stem) of a case-layout file name, or (None, stem)."""
    if markups.is_markups_path(path):
        stem = markups.markups_stem(path)
        return (MARKUPS_EXTENSION if _MARKUPS_LAYOUT_RE.match(stem) else None), stem
    ext = path.suffix.lower()
    return (ext if ext in MESH_EXTENSIONS and _LAYOUT_RE.match(path.stem) else None), path.stem


def is_layout_name(path: str | Path) -> bool:
    """Whether a file name is one of the case layout's.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    bool
        True for ``m0``, ``f#``, ``ab#``, ``ao#``, ``aa#``, ``bb#``, ``bo#``,
        ``ba#`` with a mesh extension (``#`` without leading zeros), and for
        ``f#``, ``ao#``, ``bo#`` with ``.mrk.json``.
    """
    return _layout_key(Path(path))[0] is not None


def cut_source_key(area: AttachmentArea) -> str | None:
    """The content key of what an area's cut patch is made from: its bone, its outline and line settings.

    Written into a cached ``aa#``/``ba#.vtk``'s header (``SOURCE=``) and
    compared on loading, so that a cache cut from another outline or bone is
    never used, whatever the files' dates say (``cp -p``, ``rsync -t``). None
    for an area without both a bone and an outline (its patch is its own).
    """
    if area.bone is None or area.outline is None:
        return None
    import hashlib

    h = hashlib.sha256()
    h.update(f"cut {CUT_VERSION} line {area.line} width {area.band_width}".encode())
    h.update(np.ascontiguousarray(np.asarray(area.bone.points, dtype=np.float64)).tobytes())
    h.update(np.ascontiguousarray(faces_of_any(area.bone), dtype=np.int64).tobytes())
    h.update(np.ascontiguousarray(np.asarray(area.outline, dtype=np.float64)).tobytes())
    return h.hexdigest()[:32]


def faces_of_any(mesh: pv.PolyData) -> np.ndarray:
    """The mesh's polygon connectivity and offsets, as VTK stores them (a key's input, not a triangulation)."""
    polys = mesh.GetPolys()
    if polys is None:
        return np.empty(0, np.int64)
    return np.concatenate([vtk_to_numpy(polys.GetOffsetsArray()), vtk_to_numpy(polys.GetConnectivityArray())])


def read_source_key(path: str | Path) -> str | None:
    """The ``SOURCE=`` key in a legacy ``.vtk`` header (line 2), or None."""
    if Path(path).suffix.lower() != ".vtk":
        return None
    head = read_head(path, 512)
    if head is None:
        return None
    lines = head.split(b"\n")
    found = _SOURCE_RE.search(lines[1]) if len(lines) > 1 else None
    return found.group(1).decode() if found else None


def cut_area_header(area: AttachmentArea) -> str:
    """The legacy header of a cached cut area: what it was cut from, by content (:func:`cut_source_key`)."""
    key = cut_source_key(area)
    return "musclegui cut area" + (f" SOURCE={key}" if key else "")


def _clean_bone(mesh: pv.PolyData, what: str, path: Path, outline=None) -> tuple[pv.PolyData, list[Notice]]:
    # The cut runs along mesh edges, so unmerged STL copies must be merged; every shell but tiny
    # crumbs is kept, and so is any shell the outline lies on. Holes are the cut's business.
    return repair_mesh(mesh, what, path=path, kind="bone", anchor_points=outline)


class _Spaces:
    """Reads case files into LPS and remembers which were converted (the coordinate rule)."""

    def __init__(self):
        self.found: dict[Path, str] = {}
        self.units: list[str] = []   # what markups said of their units, when not mm

    def mesh(self, path: Path, mesh: pv.PolyData) -> pv.PolyData:
        space = read_space(path) or coords.LPS  # untagged is LPS, as Slicer assumes
        self.found[path] = space
        return coords.mesh_to_lps(mesh, space)

    def _markup(self, path: Path, outline: bool):
        found, line = markups.read_markup_curve(path, outline)
        self.found[path] = found.space
        note = markups.units_notice_text(found, path)
        if note is not None:
            self.units.append(note)
        return found.points, line

    def polyline(self, path: Path, ring: bool = False) -> np.ndarray:
        if markups.is_markups_path(path):
            return drop_repeats(self._markup(path, ring)[0], ring=ring)
        space = read_space(path) or coords.LPS
        self.found[path] = space
        return coords.points_to_lps(load_polyline(path, ring=ring), space)

    def outline(self, path: Path) -> tuple[np.ndarray, bool]:
        """An outline file's points, and whether it is a line (an open curve in a markups file)."""
        if markups.is_markups_path(path):
            points, line = self._markup(path, outline=True)
            return drop_repeats(points, ring=not line), line
        return self.polyline(path, ring=True), False

    def notices(self) -> list[Notice]:
        """One notice when the case mixes systems, naming what was converted."""
        units = [Notice("markup-units", text) for text in self.units]
        converted = sorted(p.name for p, s in self.found.items() if s == coords.RAS)
        if not converted or len(converted) == len(self.found):
            return units
        return units + [Notice("space-converted", f"the case mixes coordinate systems: converted RAS to LPS "
                                          f"(x and y negated): {', '.join(converted)}; the other files are LPS "
                                          f"(tagged, or untagged, which means LPS)")]


def load_case(folder: str | Path, strict: bool = True, muscle: tuple[Path, pv.PolyData] | None = None) -> MuscleCase:
    """Read a case folder (the thesis's layout, see the module docstring).

    The muscle, its bones and cut areas are repaired on the way in by
    :func:`musclegui.core.mesh.repair.repair_mesh` (the muscle keeps the shell its
    guides lie on and has its small holes filled; a bone keeps every shell
    but tiny crumbs); each repair is a notice in ``case.notices``.

    Parameters
    ----------
    folder : str or Path
    strict : bool
        Reject a muscle with a hole too large to fill. ``False`` loads it
        with a notice instead, e.g. for a GUI that offers to fill the holes;
        :func:`musclegui.core.checks.validate.check_case` still rejects it.
    muscle : (Path, pyvista.PolyData), optional
        The muscle from elsewhere (a segment of a label map, in LPS), with
        the file it came from: it is used instead of ``m0.vtk``, which need
        not exist, and repaired like it.

    Returns
    -------
    MuscleCase
        In LPS (``space`` is ``"LPS"``): files tagged ``SPACE=RAS`` and RAS
        markups are converted, untagged files are LPS; a case that mixes
        systems gets a ``space-converted`` notice naming the converted files.
        With file paths and ``notices``. Guides are read from ``f0``, ``f1``, ... up to the first
        missing number. Areas are named like ``"START 0"``.

    Raises
    ------
    InputError
        Naming the file at fault: a missing folder or muscle, a file that
        cannot be read, an open or empty muscle, an outline with neither a
        bone nor a cut area.
    """
    folder = Path(folder)
    if not folder.exists():
        raise InputError("case folder not found", folder)
    if not folder.is_dir():
        raise InputError("not a folder (a case is a folder holding m0.vtk, f0.vtk, ...)", folder)
    files = _layout_files(folder)
    notices: list[Notice] = []
    settings, line_of_action = read_case_file(folder)  # checked before anything is read: a bad one fails fast

    spaces = _Spaces()
    if muscle is not None:
        muscle_path, raw = Path(muscle[0]), muscle[1]
    else:
        muscle_path = files.get("m0")
        if muscle_path is None:
            raise InputError("muscle file not found (the case folder must hold m0.vtk)", folder / "m0.vtk")
        raw = spaces.mesh(muscle_path, load_mesh(muscle_path))

    guides, guide_paths = [], []
    n = 0
    while f"f{n}" in files:
        guide_paths.append(files[f"f{n}"])
        guides.append(spaces.polyline(files[f"f{n}"]))
        n += 1
    later = sorted(int(s[1:]) for s in files if s.startswith("f") and int(s[1:]) > n)
    if later:
        names = ", ".join(files[f"f{k}"].name for k in later)
        notices.append(Notice("guides-gap", f"f{n}.vtk is missing, so the guides after it were ignored: {names}"))
    # Repaired once the guides are read: they say which shell is the muscle (issue 8.11).
    muscle, found = repair_mesh(raw, "muscle", path=muscle_path, kind="muscle", anchor_points=guides, strict=strict)
    notices[:0] = found

    areas: list[AttachmentArea] = []
    for side in (Side.START, Side.END):
        p = side.prefix
        numbers = sorted({int(s[2:]) for s in files if s[:1] == p and s[1:2] in "abo" and len(s) > 2})
        for k in numbers:
            bone_path, outline_path, area_path = (files.get(f"{p}{kind}{k}") for kind in "boa")
            area = AttachmentArea(side=side, index=k, name=f"{side.name} {k}", bone_path=bone_path,
                                  outline_path=outline_path, area_path=area_path)
            if outline_path is not None and bone_path is None and area_path is None:
                raise InputError(f"this outline of {side.name} area {k} has no bone file "
                                 f"{p}b{k}.vtk (and no cut area {p}a{k}.vtk)", outline_path)
            if outline_path is not None:
                area.outline, line = spaces.outline(outline_path)
                if line:
                    area.line = True  # an open Slicer Curve as an outline: a bony line, a crest
            for key, value in settings.pop((p, k), {}).items():
                setattr(area, key, value)
            if bone_path is not None:
                area.bone, found = _clean_bone(spaces.mesh(bone_path, load_mesh(bone_path)),
                                               f"bone of {side.name} area {k}", bone_path, area.outline)
                notices += found
            if area_path is not None:
                kept = read_source_key(area_path)
                now = cut_source_key(area)
                if kept is not None and now is not None and kept != now:
                    # Cut from another outline or bone (or by an older cut): its dates may say anything.
                    area.area_path = None
                    notices.append(Notice("area-cache-stale",
                                          f"{area_path.name} was cut from another outline or bone than "
                                          f"{', '.join(q.name for q in (outline_path, bone_path) if q)} hold now "
                                          "(its content key differs): the area is cut again"))
                else:
                    area.area, found = _clean_bone(spaces.mesh(area_path, load_mesh(area_path)),
                                                   f"cut area of {side.name} area {k}", area_path)
                    notices += found
                    newer = [q for q in (bone_path, outline_path)
                             if q is not None and q.stat().st_mtime > area_path.stat().st_mtime]
                    if newer and kept is None:
                        notices.append(Notice("area-cache-stale",
                                              f"{area_path.name} is older than {', '.join(q.name for q in newer)} "
                                              f"but is used instead of cutting again; delete it to cut anew"))
            areas.append(area)
    for (p, k) in sorted(settings):
        notices.append(Notice("case-settings-unused", f"{CASE_FILE}: {p}o{k} names no area of this case "
                                                      "(no such outline, bone or cut area): its settings are unused"))
    notices += spaces.notices()
    if line_of_action is not None:   # in m0.vtk's frame
        line_of_action = coords.points_to_lps(line_of_action, spaces.found.get(muscle_path))
    return MuscleCase(muscle=muscle, guides=guides, areas=areas, folder=folder, space=coords.LPS,
                      muscle_path=muscle_path, guide_paths=guide_paths, notices=notices,
                      line_of_action=line_of_action)


def polyline_polydata(points: np.ndarray) -> pv.PolyData:
    """One polyline cell through the points, in order.

    Parameters
    ----------
    points : (k, 3) array_like

    Returns
    -------
    pyvista.PolyData
        A ring is written open: its first point is not repeated at the end.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    lines = np.concatenate([[len(points)], np.arange(len(points))])
    return pv.PolyData(points, lines=lines)


def save_case(case: MuscleCase, folder: str | Path, overwrite: bool = False,
              markups_too: bool = False) -> list[Path]:
    """Write a case in the folder layout, so that :func:`load_case` reads it back.

    Guides are written as one polyline each and outlines as one polyline
    through the ring's points (the first point is not repeated). Cut areas
    (``aa#``/``ba#``) are written for areas that have a patch.

    Parameters
    ----------
    case : MuscleCase
    folder : str or Path
        Created if missing.
    overwrite : bool
        Replace existing files. Other case-layout files already in the folder
        (say ``f7.vtk`` when the case now has 5 guides) are then deleted, so
        the folder holds exactly this case. Without it, nothing is written
        when any case-layout file is already there.
    markups_too : bool
        Also write each guide as ``f#.mrk.json`` (a Slicer Curve) and each
        outline as ``ao#``/``bo#.mrk.json`` (a ClosedCurve) beside the
        ``.vtk`` files, in the case's coordinate system, so that a 3D Slicer
        user can open and edit them (the ``.vtk`` files win on loading).

    Returns
    -------
    list of Path
        The files written.

    Raises
    ------
    InputError
        A layout file exists and ``overwrite`` is False (naming it), or two
        areas of one side share a number.
    """
    folder = Path(folder)
    space = case.space or "LPS"
    plan: list[tuple] = [(folder / "m0.vtk", case.muscle)]
    plan += [(folder / f"f{i}.vtk", polyline_polydata(g)) for i, g in enumerate(case.guides)]
    seen = set()
    for area in case.areas:
        key = (area.side, area.index)
        if key in seen:
            raise InputError(f"two {area.side.name} areas share the number {area.index}", folder)
        seen.add(key)
        p, k = area.side.prefix, area.index
        if area.bone is not None:
            plan.append((folder / f"{p}b{k}.vtk", area.bone))
        if area.outline is not None:
            plan.append((folder / f"{p}o{k}.vtk", polyline_polydata(area.outline)))
        if area.area is not None:
            plan.append((folder / f"{p}a{k}.vtk", area.area, cut_area_header(area)))
    existing = _layout_files(folder) if folder.is_dir() else {}
    if existing and not overwrite:
        first = sorted(existing.values())[0]
        raise InputError("a case file already exists here; pass overwrite=True to replace the case", first)
    marks: list[tuple[Path, dict]] = []
    if markups_too:
        marks += [(folder / f"f{i}{MARKUPS_EXTENSION}", markups.markup_dict(g, "Curve", f"f{i}", space))
                  for i, g in enumerate(case.guides)]
        marks += [(folder / f"{a.side.prefix}o{a.index}{MARKUPS_EXTENSION}",
                   markups.markup_dict(a.outline, "Curve" if a.line else "ClosedCurve",
                                       f"{a.side.prefix}o{a.index}", space))
                  for a in case.areas if a.outline is not None]
    written = [write_polydata(target, poly, space=space, header=rest[0] if rest else "musclegui")
               for target, poly, *rest in plan]
    written += [markups.write_markups(target, [mark]) for target, mark in marks]
    settings = case_settings_dict(case, space)
    settings_path = folder / CASE_FILE
    if settings:
        with atomic_write(settings_path) as tmp:
            tmp.write_text(json.dumps(settings, indent=2) + "\n", encoding="utf-8")
        written.append(settings_path)
    elif existing and settings_path.is_file():
        settings_path.unlink()  # the case no longer sets anything: a stale file would be read
    targets = {t.resolve() for t in written}
    # Every layout file, not only those that win on loading: a stale f7.mrk.json behind no f7.vtk would be read.
    for stale in (sorted(folder.iterdir()) if existing else []):
        if _layout_key(stale)[0] is not None and stale.is_file() and stale.resolve() not in targets:
            stale.unlink()
    return written


def case_settings_dict(case: MuscleCase, space: str = coords.LPS) -> dict:
    """The ``case.json`` content that keeps the areas' shares and line settings and the line of action.

    ``space`` is the frame the muscle is written in (the line of action is
    given in it); {} when the case sets nothing.
    """
    areas = {}
    for a in case.areas:
        entry = {key: getattr(a, key) for key in AREA_KEYS if getattr(a, key) is not None}
        if entry:
            areas[f"{a.side.prefix}o{a.index}"] = entry
    out = {"areas": areas} if areas else {}
    if case.line_of_action is not None:
        line = coords.points_from_lps(np.asarray(case.line_of_action, dtype=float), space)
        out["line_of_action"] = [[float(v) for v in p] for p in line]
    return out


# --------------------------------------------------------------------------- results

def write_fibres(decomposition_or_polydata, path: str | Path, space: str | None = None,
                 batch: WriteBatch | None = None) -> Path:
    """Write the fibres as polylines with per-fibre cell data.

    Parameters
    ----------
    decomposition_or_polydata : Decomposition or pyvista.PolyData
        A decomposition (written through :meth:`Decomposition.to_polydata`)
        or polylines already built.
    path : str or Path
        ``.vtp``, or ``.vtk`` (legacy file version 4.2, binary).
    space : str, optional
        ``"LPS"`` or ``"RAS"``. Defaults to the decomposition's own ``space``
        (the inputs' tag), else ``"LPS"``: 3D Slicer reads untagged files as
        LPS, so untagged input must never come out tagged RAS.
    batch : WriteBatch, optional
        Rename into place with the batch's other files.

    Returns
    -------
    Path

    Raises
    ------
    ValueError
        For another extension or an unknown space.
    OSError
        Naming ``path`` (see :func:`write_polydata`).
    """
    path = Path(path)
    if path.suffix.lower() not in (".vtk", ".vtp"):
        raise ValueError(f"{path}: fibres are written as .vtk or .vtp, not {path.suffix or 'no extension'}")
    if isinstance(decomposition_or_polydata, Decomposition):
        poly = decomposition_or_polydata.to_polydata()
        space = space or decomposition_or_polydata.space
    else:
        poly = decomposition_or_polydata
    space = (space or "LPS").upper()
    if space not in SPACES:
        raise ValueError(f"space must be one of {', '.join(SPACES)}, got {space!r}")
    return write_polydata(path, poly, space=space, header="musclegui fibres", batch=batch)


def append_times_csv(path: str | Path, timings: dict[str, float]) -> Path:
    """Append one run's phase times to a Times.csv, as the thesis's program does.

    The file has a header line of phase names and one row per run of
    cumulative milliseconds. The header is written when the file is new, and
    again before the row when the last header in the file names other phases.

    The row goes in with one ``write`` to a file opened with ``O_APPEND``, so
    concurrent runs each add a whole row; ``O_NOFOLLOW`` refuses a symbolic
    link, which could point at an input. When the write fails (a full disk)
    the file is put back as it was: a file this call created is removed, so
    no 0-byte Times.csv is left behind.

    Parameters
    ----------
    path : str or Path
    timings : dict of str to float
        Phase name to cumulative milliseconds, in phase order.

    Returns
    -------
    Path

    Raises
    ------
    OSError
        Naming ``path``; ``errno.ELOOP`` for a symbolic link.
    """
    path = Path(path)
    header = [str(k) for k in timings]
    flags = os.O_WRONLY | os.O_APPEND | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0)
    try:
        if path.is_symlink():
            raise OSError(errno.ELOOP, "is a symbolic link; it is never written through", str(path))
        last_header = None
        if path.exists():
            if not path.is_file():  # a FIFO would block the read for ever
                raise OSError(errno.EINVAL, "is not a regular file; rows are appended only to one", str(path))
            with open(path, newline="") as fh:
                for row in csv.reader(fh):
                    if row and not _numeric(row):
                        last_header = row
        text = StringIO()
        writer = csv.writer(text, lineterminator="\n")
        if last_header != header:
            writer.writerow(header)
        writer.writerow([f"{float(v):.3f}" for v in timings.values()])
        data = text.getvalue().encode()
        created = not os.path.lexists(path)
        fd = os.open(path, flags, 0o666)
        try:
            st = os.fstat(fd)
            if st.st_nlink > 1:
                # A hard link (cp -al, ln): the row would go into every linked file, a guide's included.
                raise OSError(errno.EMLINK, f"has {st.st_nlink} hard links; appending would write into the "
                              "other linked files too, so it is not appended to")
            start = st.st_size
            try:
                if os.write(fd, data) != len(data):
                    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
                os.fsync(fd)
            except OSError:
                if created:
                    os.unlink(path)
                else:
                    os.ftruncate(fd, start)
                raise
        finally:
            os.close(fd)
    except OSError as exc:
        raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from None
    return path


def _numeric(row: list[str]) -> bool:
    try:
        [float(x) for x in row]
    except ValueError:
        return False
    return True


def _jsonable(value):
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, np.generic):
        return _jsonable(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, Path):
        return str(value)
    return value


def _architecture_summary(d: Decomposition, case: MuscleCase) -> dict | None:
    """The architecture figures of the report (:mod:`musclegui.core.analysis.architecture`), None when they cannot be had."""
    from musclegui.core.analysis.architecture import architecture

    try:
        return architecture(d, case).summary()
    except (ValueError, IndexError):  # no attachment points on a side: no line of action
        return None


def report_dict(decomposition: Decomposition, case: MuscleCase) -> dict:
    """The content of :func:`write_report_json` as a plain, JSON-ready dict.

    Parameters
    ----------
    decomposition : Decomposition
    case : MuscleCase
        The case it was made from (for paths and area names).

    Returns
    -------
    dict
        Keys ``case``, ``counts``, ``areas``, ``splits``, ``exceeding_fibres``,
        ``normals_flipped``, ``parameters``, ``notices``, ``timings_ms``,
        ``space``, ``quality`` (:class:`~musclegui.core.checks.quality.Quality`
        as a dict, or None) and ``architecture``
        (:meth:`~musclegui.core.analysis.architecture.Architecture.summary`, or None). An area's ``number`` is its number within its
        side (0 for ab0/bb0), as in the fibres' ``start_area``/``end_area``;
        its ``index`` is its place in ``case.areas``.
    """
    d = decomposition
    areas = []
    for i, area in enumerate(case.areas):
        start = d.start_area_global if d.start_area_global is not None else d.start_area
        end = d.end_area_global if d.end_area_global is not None else d.end_area
        ends = start if area.side is Side.START else end
        areas.append({"index": i, "name": area.name or area.label, "side": area.side.name,
                      "number": area.index, "fibres": int(np.count_nonzero(np.asarray(ends) == i)),
                      "bone": area.bone_path, "outline": area.outline_path, "area": area.area_path})
    groups = np.asarray(d.group, dtype=int)
    notices, seen = [], set()
    for n in list(case.notices) + list(d.notices):
        if n not in seen:
            seen.add(n)
            notices.append(n.to_dict())
    exceeding = d.exceeding
    return _jsonable({
        "case": {"folder": case.folder, "muscle": case.muscle_path, "guides": case.guide_paths,
                 "space": case.space, "muscle_triangles": int(case.muscle.n_cells)},
        "counts": {
            "fibres": d.n_fibres,
            "per_group": {name: int(np.count_nonzero(groups == k)) for k, name in enumerate(GROUPS)},
            "per_area": {a["name"]: a["fibres"] for a in areas},
            "splits": len(d.splits),
            "exceeding_fibres": int(len(exceeding)),
            "shortening_rounds": int(d.shortening_rounds),
        },
        "areas": areas,
        "splits": [{"slice": s.slice, "gap": s.gap, "t0": s.t0, "t1": s.t1, "t_a": s.t_a, "t_b": s.t_b}
                   for s in d.splits],
        "exceeding_fibres": exceeding,
        "normals_flipped": bool(d.normals_flipped),
        "parameters": d.params.to_dict(),
        "notices": notices,
        "timings_ms": d.timings,
        "quality": d.quality.to_dict() if d.quality is not None else None,
        "architecture": _architecture_summary(d, case),
        "space": d.space or case.space or "LPS",
    })


def write_report_json(path: str | Path, decomposition: Decomposition, case: MuscleCase,
                      batch: WriteBatch | None = None) -> Path:
    """Write a JSON summary of a run.

    It holds the counts (fibres; per group, per area; splits; fibres whose
    bend exceeds the threshold), the splits, the parameters, every notice
    (the case's and the run's, without repeats, ``area-far`` and
    ``fibres-outside`` among them), the phase timings and the ``quality``
    figures.

    Parameters
    ----------
    path : str or Path
    decomposition : Decomposition
    case : MuscleCase
    batch : WriteBatch, optional
        Rename into place with the batch's other files (see :func:`atomic_write`).

    Returns
    -------
    Path
    """
    path = Path(path)
    text = json.dumps(report_dict(decomposition, case), indent=2)
    with atomic_write(path, batch) as tmp:
        tmp.write_text(text + "\n")
    return path
