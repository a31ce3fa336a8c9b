"""Reading untrusted mesh files in a child process, so that VTK cannot take ours down.

VTK's readers trust the sizes a file declares: a damaged cell-size field in a
legacy ``.vtk`` walks off the end of a buffer (a segfault), a truncated PLY
segfaults inside ``ply.c``, and an XML piece that declares 99,999,999,999
points aborts the process with ``std::bad_alloc``. The header checks in
:mod:`musclegui.core.io.declared` catch the cases we can name, but nothing short
of re-implementing every reader vouches for the rest, so every read runs in a
child process: a crash, an abort, running out of memory or a hang there is a
clean :class:`ReadFailed` here, and the user's session lives on.
``benchmarks/read_guard.py`` measures what this costs (docs/decisions.md,
"Reading untrusted files").

The child is started on the first read and kept for the next ones (starting a
Python with VTK costs more than reading most files). It imports only
numpy and VTK's reader modules, never musclegui, so that it starts fast and
runs the same code whatever the parent imported. It reports VTK's error and
warning text with the data instead of printing it.

This module must stay importable as a plain script (the child runs it by path
through :func:`runpy.run_path`): standard library and numpy only at the top,
no relative imports.
"""

from __future__ import annotations

import atexit
import json
import os
import select
import signal
import struct
import subprocess
import sys
import tempfile
import threading
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: The cell kinds of a vtkPolyData, in VTK's order, and their getters.
CELL_KINDS = ("verts", "lines", "polys", "strips")
_GETTERS = {"verts": "GetVerts", "lines": "GetLines", "polys": "GetPolys", "strips": "GetStrips"}
_RUN_NAME = "__musclegui_read_worker__"
#: Volume-mesh files read with meshio (Gmsh, Abaqus input), in the child as every other reader.
MESHIO_SUFFIXES = (".msh", ".inp")
_FRAME = struct.Struct("<Q")


class ReadFailed(Exception):
    """The child could not give an answer: VTK crashed, aborted, ran out of memory or hung.

    Parameters
    ----------
    reason : str
        In words a user understands, without the file name (the caller adds it).
    """

    def __init__(self, reason: str):
        self.reason = reason
        super().__init__(reason)


@dataclass
class RawMesh:
    """What VTK read from a file, as plain arrays (built into a PolyData by the caller).

    Attributes
    ----------
    kind : str
        VTK class name of the reader's output (``"vtkPolyData"``), or ``""``
        when the reader gave nothing.
    messages : str
        VTK's error and warning text (empty when it had nothing to say).
    error : str
        A Python exception raised while reading (``pyvista.read`` of another
        format), or ``""``.
    n_points : int
        Number of points VTK produced, even when the arrays were not sent.
    points : ndarray or None
        (n, 3) points as stored (float32 or float64).
    cells : dict
        Cell kind (:data:`CELL_KINDS`) to ``(offsets, connectivity)`` int64 arrays; for an
        unstructured grid, ``"grid"`` to its cells' arrays, with their types in ``cell_types``.
    cell_types : ndarray or None
        (n,) uint8 VTK cell types of an unstructured grid, as stored (unchecked).
    point_data, cell_data, field_data : dict
        Numeric arrays by name.
    strings : dict
        String field arrays by name (lists of str), e.g. Slicer's ``SPACE`` tag.
    active : dict
        ``{"point": {"scalars": name, ...}, "cell": {...}}``: the active attributes.
    image : dict
        For an image (a NIfTI label map): ``dims``, ``spacing``, ``origin`` and ``components``.
    image_data : dict
        For an image: ``scalars`` (flat, x fastest, as VTK stores them), and the NIfTI reader's
        ``sform`` and ``qform`` (4, 4) matrices when the file has them.
    """

    kind: str = ""
    messages: str = ""
    error: str = ""
    n_points: int = 0
    points: np.ndarray | None = None
    cells: dict = field(default_factory=dict)
    cell_types: np.ndarray | None = None
    point_data: dict = field(default_factory=dict)
    cell_data: dict = field(default_factory=dict)
    field_data: dict = field(default_factory=dict)
    strings: dict = field(default_factory=dict)
    active: dict = field(default_factory=dict)
    image: dict = field(default_factory=dict)
    image_data: dict = field(default_factory=dict)


def default_timeout(path: str | Path) -> float:
    """Seconds a read may take before the file is called corrupt: 30 s plus 1 s per 10 MB.

    The measured speed of the slowest reader (OBJ) is ~125 MB/s on a loaded
    machine, so a correct file is never near this; a hang is caught within it.
    """
    try:
        size = os.path.getsize(path)
    except OSError:
        size = 0
    return 30.0 + size / 10e6


class IsolatedReader:
    """Reads mesh files with VTK in a child process that it starts, reuses and restarts.

    One lock serialises the requests: the child reads one file at a time, and
    threads that read at once (the GUI's worker and its main thread) queue
    instead of interleaving on the pipe.

    Parameters
    ----------
    memory_limit : int, optional
        Address-space limit of the child in bytes (POSIX only), so that a
        file declaring an absurd size fails there with ``bad_alloc`` instead
        of pushing the machine into swap. Defaults to the physical memory.

    Notes
    -----
    Call :meth:`close` (or use it as a context manager) to end the child;
    it also ends by itself when this process exits, since its stdin closes.
    """

    def __init__(self, memory_limit: int | None = None):
        self.memory_limit = memory_limit
        self._lock = threading.Lock()
        self._proc: subprocess.Popen | None = None
        self._stderr = None
        self._pid = os.getpid()
        self.starts = 0  # how many children were started: tells tests a crash restarted one

    def __enter__(self) -> IsolatedReader:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def start(self) -> None:
        """Start the child now, if none runs, without waiting for it (its imports overlap the caller's)."""
        with self._lock:
            self._start()

    def close(self) -> None:
        """End the child process, if one runs. The next read starts a new one."""
        with self._lock:
            self._stop()

    def read(self, path: str | Path, timeout: float | None = None) -> RawMesh:
        """Read one file in the child.

        Parameters
        ----------
        path : str or Path
        timeout : float, optional
            Seconds before the read counts as hung; :func:`default_timeout` by default.

        Returns
        -------
        RawMesh
            Arrays are sent only when VTK reported no error or warning and
            produced a vtkPolyData; otherwise only ``kind``, ``messages``
            and ``n_points``.

        Raises
        ------
        ReadFailed
            The child could not be started, died (signal, abort, out of memory) or did not
            answer in time.
        """
        path = os.fspath(Path(path).absolute())
        timeout = default_timeout(path) if timeout is None else timeout
        with self._lock:
            try:
                self._start()
            except OSError as exc:  # no process to spare, no executable: the caller names the file
                self._stop()
                raise ReadFailed(f"the process that reads files could not be started "
                                 f"({exc.strerror or exc})") from None
            request = (json.dumps({"path": path}) + "\n").encode()
            try:
                self._proc.stdin.write(request)
                self._proc.stdin.flush()
                return self._answer(timeout)
            except (BrokenPipeError, EOFError, ConnectionError):
                raise ReadFailed(self._death()) from None
            except TimeoutError:
                self._stop()
                raise ReadFailed(f"VTK did not finish reading it within {timeout:.0f} s; "
                                 f"the file is probably corrupt") from None
            except (ValueError, KeyError, TypeError):
                self._stop()
                raise ReadFailed("the reader process sent a garbled answer") from None
            except BaseException:
                # Ctrl-C (or anything else) mid-answer: the rest of that answer would be read as the
                # next one, so this child is done.
                self._stop()
                raise

    # ------------------------------------------------------------------ internals (lock held)

    def _start(self) -> None:
        if self._pid != os.getpid():
            # A forked copy of this process: the child and its pipes are the parent's, leave them alone.
            self._proc, self._stderr, self._pid = None, None, os.getpid()
        if self._proc is not None and self._proc.poll() is None:
            return
        self._stop()
        # The child's stderr goes to a file, read only to explain a crash.
        self._stderr = tempfile.TemporaryFile()
        limit = self.memory_limit if self.memory_limit is not None else _physical_memory()
        code = ("import runpy, sys; sys.path.pop(0); "
                f"runpy.run_path(sys.argv[1], run_name={_RUN_NAME!r})")
        env = dict(os.environ, MUSCLEGUI_READ_MEMORY=str(limit or 0))
        self._proc = subprocess.Popen([sys.executable, "-c", code, os.path.abspath(__file__)],
                                      stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self._stderr,
                                      env=env, bufsize=0)
        self.starts += 1
        try:  # Linux: a 1 MB pipe sends a big mesh in 16 times fewer system calls than the default 64 kB
            import fcntl
            fcntl.fcntl(self._proc.stdout.fileno(), getattr(fcntl, "F_SETPIPE_SZ", 1031), 1 << 20)
        except (ImportError, OSError):
            pass

    def _stop(self) -> None:
        if self._pid != os.getpid():
            return
        proc, self._proc = self._proc, None
        if proc is not None:
            try:
                proc.stdin.close()
            except OSError:
                pass
            if proc.poll() is None:
                proc.kill()
            proc.wait()
            proc.stdout.close()
        if self._stderr is not None:
            self._stderr.close()
            self._stderr = None

    def _death(self) -> str:
        """Why the child died, for the message; the child is gone afterwards."""
        proc = self._proc
        try:
            code = proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            code = proc.wait()
        tail, text = "", ""
        if self._stderr is not None:
            self._stderr.seek(0)
            text = self._stderr.read()[-4000:].decode("utf-8", "replace")
            if "bad_alloc" in text or "MemoryError" in text:
                tail = "it declares more data than fits in memory"
        self._stop()
        if code > 0 and not tail:
            # A Python error in the child (it could not start, say): not the file's fault.
            last = next((line.strip() for line in reversed(text.splitlines()) if line.strip()), "")
            return f"the reader process failed (exit status {code}{': ' + last[:200] if last else ''})"
        if code < 0:
            try:
                name = signal.Signals(-code).name
            except ValueError:
                name = f"signal {-code}"
            if name == "SIGABRT" and not tail:
                tail = "VTK aborted"
            what = f"VTK crashed while reading it ({name}{': ' + tail if tail else ''})"
        else:
            what = f"VTK's reader process ended while reading it (exit status {code}{': ' + tail if tail else ''})"
        return f"{what}; the file is corrupt"

    def _recv(self, n: int, deadline: float, into: memoryview | None = None) -> bytes | None:
        """Exactly ``n`` bytes from the child, or EOFError / TimeoutError."""
        import time
        buf = into if into is not None else memoryview(bytearray(n))
        got = 0
        fd = self._proc.stdout.fileno()
        while got < n:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError
            if os.name == "posix":
                ready, _, _ = select.select([fd], [], [], left)
                if not ready:
                    raise TimeoutError
            k = self._proc.stdout.readinto(buf[got:])
            if not k:
                raise EOFError
            got += k
        return None if into is not None else bytes(buf)

    def _answer(self, timeout: float) -> RawMesh:
        import time
        deadline = time.monotonic() + timeout
        (size,) = _FRAME.unpack(self._recv(_FRAME.size, deadline))
        head = json.loads(self._recv(size, deadline))
        # Sending the data can take a while for a big file; that is not a hang.
        deadline = max(deadline, time.monotonic() + timeout)
        arrays = {}
        for key, dtype, shape in head.pop("arrays"):
            out = np.empty(shape, dtype=np.dtype(dtype))
            if out.nbytes:
                self._recv(out.nbytes, deadline, memoryview(out.reshape(-1).view(np.uint8)))
            arrays[key] = out
        raw = RawMesh(kind=head["kind"], messages=head["messages"], error=head["error"],
                      n_points=head["n_points"], strings=head["strings"], active=head["active"],
                      image=head.get("image", {}))
        raw.points = arrays.pop("points", None)
        for kind in CELL_KINDS:
            if f"{kind}.offsets" in arrays:
                raw.cells[kind] = (arrays.pop(f"{kind}.offsets"), arrays.pop(f"{kind}.conn"))
        if "grid.offsets" in arrays:
            raw.cells["grid"] = (arrays.pop("grid.offsets"), arrays.pop("grid.conn"))
            raw.cell_types = arrays.pop("grid.types")
        for key, value in arrays.items():
            where, name = key.split(".", 1)
            getattr(raw, f"{where}_data")[name] = value
        return raw


#: The reader every loader uses (:mod:`musclegui.core.io.mesh_files` reads through it). It owns the child
#: process that runs VTK's readers (started on the first read or :meth:`~IsolatedReader.start`,
#: restarted after a crash) and the lock that serialises reads from several threads;
#: ``READER.close()`` ends the child (it also ends on its own when this process exits).
READER = IsolatedReader()
atexit.register(READER.close)


def _physical_memory() -> int:
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return 0


# --------------------------------------------------------------------------- the child

def _child_main() -> None:  # pragma: no cover - runs in the child process
    # The protocol gets its own copy of stdout; fd 1 then points at stderr, so
    # anything C++ code prints can never corrupt a frame.
    proto = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    # Ctrl-C in a terminal reaches the whole process group: the parent decides what it means
    # (and ends this child); a traceback here would say nothing.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    limit = int(os.environ.get("MUSCLEGUI_READ_MEMORY", "0") or 0)
    if limit > 0:
        try:
            import resource
            resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
        except (ImportError, ValueError, OSError):
            pass
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkCommonCore import (vtkDataArray, vtkLogger, vtkOutputWindow, vtkStringArray,
                                          vtkStringOutputWindow)
    from vtkmodules.vtkIOGeometry import vtkOBJReader, vtkSTLReader
    from vtkmodules.vtkIOLegacy import vtkDataSetReader
    from vtkmodules.vtkIOPLY import vtkPLYReader
    from vtkmodules.vtkIOXML import vtkXMLPolyDataReader, vtkXMLUnstructuredGridReader

    readers = {".vtk": vtkDataSetReader, ".vtp": vtkXMLPolyDataReader, ".stl": vtkSTLReader,
               ".ply": vtkPLYReader, ".obj": vtkOBJReader, ".vtu": vtkXMLUnstructuredGridReader}
    # One process, one thread: the process-global output window is ours alone here.
    vtkLogger.SetStderrVerbosity(vtkLogger.VERBOSITY_OFF)

    def numeric(data, where, head, arrays):
        for i in range(data.GetNumberOfArrays()):
            arr = data.GetAbstractArray(i)
            name = arr.GetName() if arr is not None else None
            if not name:
                continue
            if isinstance(arr, vtkStringArray):
                if where == "field":
                    head["strings"][name] = [arr.GetValue(k) for k in range(min(arr.GetNumberOfValues(), 64))]
            elif isinstance(arr, vtkDataArray) and arr.GetDataType() != 1:  # 1: bit arrays have no numpy view
                try:
                    arrays[f"{where}.{name}"] = vtk_to_numpy(arr)
                except (ValueError, TypeError):
                    continue

    for line in sys.stdin:
        path = json.loads(line)["path"]
        window = vtkStringOutputWindow()  # a fresh one per file: it has no way to clear its text
        vtkOutputWindow.SetInstance(window)
        head = {"kind": "", "messages": "", "error": "", "n_points": 0, "strings": {}, "active": {}}
        arrays: dict = {}
        data = None
        suffix = os.path.splitext(path)[1].lower()
        reader_class = readers.get(suffix)
        nifti = None
        try:
            if path.lower().endswith((".nii", ".nii.gz")):
                # A label map: VTK's NIfTI reader is native code, so it runs here too.
                from vtkmodules.vtkIOImage import vtkNIFTIImageReader
                nifti = vtkNIFTIImageReader()
                nifti.SetFileName(path)
                nifti.Update()
                data = nifti.GetOutputDataObject(0)
            elif suffix in MESHIO_SUFFIXES:
                # FE meshes (Gmsh, Abaqus): meshio here, in the child, like every other reader. Its warnings
                # go to the log, not the terminal; pyvista turns its mesh into VTK's.
                import logging

                try:
                    import meshio
                except ImportError:
                    raise ImportError("reading Gmsh (.msh) and Abaqus (.inp) meshes needs the meshio package "
                                      "(pip install 'musclegui[fe]')") from None
                import pyvista
                logging.getLogger("meshio").setLevel(logging.ERROR)
                logging.disable(logging.WARNING)
                data = pyvista.from_meshio(meshio.read(path))
            elif reader_class is None:
                import pyvista
                data = pyvista.read(path)
            else:
                reader = reader_class()
                reader.SetFileName(path)
                reader.Update()
                data = reader.GetOutputDataObject(0)
        except Exception as exc:  # anything a reader raises is the parent's InputError
            # One line: meshio's messages may end in newlines, and readers quote the file's bytes.
            said = "".join(c if c.isprintable() else " " for c in f"{type(exc).__name__}: {exc}")
            head["error"] = " ".join(said.split())[:300]
        text = window.GetOutput()
        head["messages"] = text.decode("utf-8", "replace") if isinstance(text, bytes) else (text or "")
        if data is not None:
            head["kind"] = data.GetClassName()
            if hasattr(data, "GetNumberOfPoints"):
                head["n_points"] = int(data.GetNumberOfPoints())
        if head["kind"] in ("vtkPolyData", "vtkUnstructuredGrid") and not head["messages"] and not head["error"]:
            if data.GetPoints() is not None:
                arrays["points"] = vtk_to_numpy(data.GetPoints().GetData())
            if head["kind"] == "vtkUnstructuredGrid":
                # The cells as stored, unchecked: the parent checks them before VTK uses them.
                cells = data.GetCells()
                if cells is not None and cells.GetNumberOfCells():
                    arrays["grid.offsets"] = vtk_to_numpy(cells.GetOffsetsArray()).astype(np.int64, copy=False)
                    arrays["grid.conn"] = vtk_to_numpy(cells.GetConnectivityArray()).astype(np.int64, copy=False)
                    arrays["grid.types"] = vtk_to_numpy(data.GetCellTypesArray()).astype(np.uint8, copy=False)
            for kind in CELL_KINDS if head["kind"] == "vtkPolyData" else ():
                cells = getattr(data, _GETTERS[kind])()
                if cells is not None and cells.GetNumberOfCells():
                    arrays[f"{kind}.offsets"] = vtk_to_numpy(cells.GetOffsetsArray()).astype(np.int64, copy=False)
                    arrays[f"{kind}.conn"] = vtk_to_numpy(cells.GetConnectivityArray()).astype(np.int64, copy=False)
            for where, attrs in (("point", data.GetPointData()), ("cell", data.GetCellData())):
                numeric(attrs, where, head, arrays)
                head["active"][where] = {
                    kind: getter().GetName() for kind, getter in
                    (("scalars", attrs.GetScalars), ("vectors", attrs.GetVectors), ("normals", attrs.GetNormals),
                     ("tcoords", attrs.GetTCoords)) if getter() is not None and getter().GetName()}
            numeric(data.GetFieldData(), "field", head, arrays)
        if head["kind"] == "vtkImageData" and nifti is not None and not head["messages"] and not head["error"]:
            scalars = data.GetPointData().GetScalars()
            head["image"] = {"dims": list(data.GetDimensions()), "spacing": list(data.GetSpacing()),
                             "origin": list(data.GetOrigin()),
                             "components": scalars.GetNumberOfComponents() if scalars is not None else 0}
            if scalars is not None:
                arrays["image.scalars"] = vtk_to_numpy(scalars)
            for name, matrix in (("sform", nifti.GetSFormMatrix()), ("qform", nifti.GetQFormMatrix())):
                if matrix is not None:
                    arrays[f"image.{name}"] = np.array([[matrix.GetElement(r, c) for c in range(4)]
                                                        for r in range(4)])
        order = [(k, np.ascontiguousarray(v)) for k, v in arrays.items()]
        head["arrays"] = [(k, v.dtype.str, list(v.shape)) for k, v in order]
        blob = json.dumps(head).encode()
        proto.write(_FRAME.pack(len(blob)) + blob)
        for _, v in order:
            proto.write(memoryview(v.reshape(-1).view(np.uint8)))
        proto.flush()


if __name__ == _RUN_NAME:
    _child_main()
