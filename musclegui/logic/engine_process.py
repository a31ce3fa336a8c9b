"""The engine, and the jobs that use VTK, in a child process: the application's VTK stays on its GUI thread.

Why a process (docs/decisions.md, 168): VTK objects made on a worker thread
while the GUI thread renders hung the window twice (decisions 138, 150, 152),
and every cure inside one process was bookkeeping that the next feature broke.
A persistent child started once (a fresh interpreter: no copy of Qt's or VTK's threads)
computes the decompositions, the cuts, the suggestions and the autosaves; the
GUI process only sends inputs and opens results.

Transfer (measured in ``benchmarks/engine_transfer.py``): a mesh is sent once,
under a content key; later messages carry only the key, and a result that
holds one of the run's own input meshes (``checked_case.muscle`` when nothing
was repaired) refers to the caller's object instead of a copy. A result's
fibres are sent once: with the draft when there is one (the result then
refers to the draft's list, so the window can adopt the frame it drew ahead).

Threads: each side has one reader thread that only moves bytes off the pipe.
Messages are unpickled where they are used: in the child on its main thread,
in the GUI process by :meth:`EngineProcess.open`, which the caller runs on its
GUI thread, since unpickling a mesh makes VTK objects.

A cancel is a frame of its own that the child's pipe thread takes at once: it
sets the highest cancelled run id, which the engine's ``cancel`` callback reads
at every check, so a cancel is heard while the engine computes.
"""

from __future__ import annotations

import importlib
import io
import os
import pickle
import queue
import struct
import subprocess
import sys
import tempfile
import threading
import time
import traceback
from collections import OrderedDict, deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

#: The engine function the child calls for a run, as ``module:function``.
DEFAULT_ENGINE = "musclegui.core.method.pipeline:decompose"

#: Fewest seconds between two progress messages of a run (the first goes at once). The engine
#: also reports every phase's end, a dozen reports for a short live run (decision 135).
PROGRESS_INTERVAL = 0.1

#: Meshes the child keeps by key (a case's muscle and bones, a few generations of edits).
KEPT_MESHES = 32

_PROTOCOL = 5

#: A cancel's frame: read by the child's pipe thread itself, so it is heard while the engine computes.
_CANCEL = b"\x00cancel:"


def _write_frame(pipe, data: bytes) -> None:
    pipe.write(struct.pack("<Q", len(data)))
    view = memoryview(data)
    while view:
        n = pipe.write(view)
        view = view[n:]


def _read_exactly(pipe, n: int) -> bytes | None:
    parts, left = [], n
    while left:
        chunk = pipe.read(left)
        if not chunk:
            return None
        parts.append(chunk)
        left -= len(chunk)
    return b"".join(parts)


def _read_frame(pipe) -> bytes | None:
    """One frame, or None at the end of the pipe."""
    head = _read_exactly(pipe, 8)
    if head is None:
        return None
    return _read_exactly(pipe, struct.unpack("<Q", head)[0]) if head else None


def _tail(file, limit: int = 600) -> str:
    """The last lines the child wrote to its stderr file (to explain a crash)."""
    if file is None:
        return ""
    try:
        file.seek(0, os.SEEK_END)
        size = file.tell()
        file.seek(max(0, size - limit))
        text = file.read().decode("utf-8", "replace")
    except (OSError, ValueError):
        return ""
    lines = [ln for ln in text.strip().splitlines() if ln.strip()]
    return lines[-1].strip() if lines else ""


def throttled(report: Callable[[float, str], None], cancelled: Callable[[], bool] = lambda: False,
              interval: float = PROGRESS_INTERVAL, clock: Callable[[], float] = time.perf_counter):
    """A progress callback that passes on the first report at once, then at most one per ``interval``.

    Parameters
    ----------
    report : callable (fraction, phase)
    cancelled : callable () -> bool
        Reports of a cancelled run are dropped.
    interval : float
        Seconds.
    clock : callable () -> float
        Seconds (a fake one in tests).
    """
    last = [-float("inf")]

    def progress(fraction, phase):
        now = clock()
        if now - last[0] >= interval and not cancelled():
            last[0] = now
            report(float(fraction), str(phase))

    return progress


# --------------------------------------------------------------------------- messages
@dataclass(frozen=True)
class Message:
    """One message from the child.

    Attributes
    ----------
    kind : str
        ``progress`` (payload: (fraction, phase)), ``draft`` (a Decomposition
        before its trust checks), ``done`` (the result), ``failed`` (payload:
        (message, details)), ``cancelled``, ``ended`` (a run's last message,
        after one of the four before), ``call-done``, ``call-failed`` (payload:
        the exception), ``stats``, or ``died`` (the child stopped; ident 0,
        payload: a sentence saying how).
    ident : int
        The run id or the call id.
    payload : bytes
        Pickled by the child; open it with :meth:`EngineProcess.open` on the GUI thread.
    """

    kind: str
    ident: int
    payload: bytes = field(default=b"", repr=False)


def _transfer_key(mesh, keys) -> tuple:
    """A key equal for two meshes exactly when the child may use one for the other.

    :func:`musclegui.core.cache.mesh_key` covers points and cells; a mesh sent
    by key must also carry the same point, cell and field data.
    """
    from musclegui.core.cache import array_key

    data = []
    for kind, arrays in (("p", mesh.point_data), ("c", mesh.cell_data), ("f", mesh.field_data)):
        for name in arrays.keys():
            data.append((kind, name, array_key(arrays[name])))
    return keys.mesh_key(mesh), tuple(data)


def _is_mesh(obj) -> bool:
    import pyvista as pv

    return isinstance(obj, pv.PolyData)


class _ToChild(pickle.Pickler):
    """Pickles a request; a mesh goes by key when the child has it."""

    def __init__(self, file, owner: EngineProcess, sent: dict):
        super().__init__(file, protocol=_PROTOCOL)
        self.owner, self.sent = owner, sent

    def persistent_id(self, obj):
        if not _is_mesh(obj):
            return None
        key = _transfer_key(obj, self.owner._keys)
        self.sent[key] = obj
        if key in self.owner._child_has:
            self.owner._child_has.move_to_end(key)
            return ("mesh", key)
        self.owner._child_has[key] = True
        return ("mesh+", key, pickle.dumps(obj, protocol=_PROTOCOL))


class _FromChild(pickle.Unpickler):
    """Unpickles a child's payload; a reference to an input mesh is the caller's own object."""

    def __init__(self, file, sent: dict, draft_fibres):
        super().__init__(file)
        self.sent, self.draft_fibres = sent, draft_fibres

    def persistent_load(self, pid):
        if pid[0] == "mesh":
            return self.sent[pid[1]]
        if pid[0] == "draft-fibres":
            return self.draft_fibres
        raise pickle.UnpicklingError(f"unknown reference {pid[0]!r} from the engine process")


@dataclass(eq=False)
class _Exchange:
    """What one run or call sent, for opening its answers."""

    sent: dict = field(default_factory=dict)
    draft_fibres: Any = None


# --------------------------------------------------------------------------- the parent side
class EngineProcess:
    """A persistent child process that runs the engine and VTK jobs.

    Parameters
    ----------
    on_message : callable () -> None, optional
        Called on the reader thread after each message arrives. It must only
        wake the GUI thread (post an event); that thread then calls :meth:`take`.
    engine : str
        The engine function for runs, ``module:function``, with
        :func:`~musclegui.core.method.pipeline.decompose`'s signature.

    Notes
    -----
    The child starts on the first request or on :meth:`start` (about a second
    of imports, in the background), and again after it died: the message
    ``died`` says so, and the runs and calls in flight are answered by it.
    Call :meth:`close` before the program ends.
    """

    def __init__(self, on_message: Callable[[], None] | None = None, engine: str = DEFAULT_ENGINE):
        from musclegui.core.cache import EngineCache

        self.on_message = on_message
        self.engine = engine
        self._proc: subprocess.Popen | None = None
        self._stderr = None
        self._reader = None
        self._inbox: deque[Message] = deque()
        self._arrived = threading.Condition()
        self._send_lock = threading.Lock()
        self._cancelled = 0
        self._child_has: OrderedDict = OrderedDict()
        #: Remembers mesh keys by object (a comparison instead of a hash for an unchanged mesh).
        self._keys = EngineCache(sizes={})
        self._exchanges: dict[tuple[str, int], _Exchange] = {}
        self._next_call = 0
        #: How many children were started (a restart after a crash makes it 2).
        self.starts = 0
        #: Bytes sent to the child, for benchmarks.
        self.bytes_sent = 0

    # ------------------------------------------------------------ life
    @property
    def alive(self) -> bool:
        return self._proc is not None and self._proc.poll() is None

    def start(self) -> None:
        """Start the child if it is not running (returns at once; its imports go on in the background)."""
        if self.alive:
            return
        self._drop_child()
        # The child imports the same musclegui as this process, wherever that came from.
        root = os.fspath(Path(__file__).resolve().parents[2])
        code = (f"import sys; sys.path.insert(0, {root!r}); "
                "from musclegui.logic.engine_process import _child_entry; _child_entry(sys.argv[1])")
        self._stderr = tempfile.TemporaryFile()
        self._proc = subprocess.Popen([sys.executable, "-c", code, self.engine], stdin=subprocess.PIPE,
                                      stdout=subprocess.PIPE, stderr=self._stderr, bufsize=0)
        self._child_has.clear()
        self._cancelled = 0
        self.starts += 1
        self._reader = threading.Thread(target=self._read, args=(self._proc,),
                                        name="musclegui-engine-reader", daemon=True)
        self._reader.start()

    def _drop_child(self) -> None:
        proc, self._proc = self._proc, None
        if proc is not None:
            for pipe in (proc.stdin, proc.stdout):
                try:
                    pipe.close()
                except OSError:
                    pass

    def close(self, timeout: float = 5.0) -> None:
        """Ask the child to stop, and end it if it does not within ``timeout`` seconds."""
        proc = self._proc
        if proc is None:
            return
        try:
            with self._send_lock:
                _write_frame(proc.stdin, pickle.dumps(("stop",), protocol=_PROTOCOL))
        except (OSError, ValueError):
            pass
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(1.0)
        self._drop_child()

    def _read(self, proc) -> None:  # the reader thread: bytes only, no VTK
        try:
            while True:
                frame = _read_frame(proc.stdout)
                if frame is None:
                    break
                kind, ident, payload = pickle.loads(frame)
                self._arrive(Message(kind, ident, payload))
        except (OSError, ValueError, pickle.UnpicklingError):
            pass
        try:
            code = proc.wait(2.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            code = proc.wait(1.0)
        if code == 0:
            return  # it was asked to stop
        how = f"was killed by signal {-code}" if code < 0 else f"exited with code {code}"
        said = _tail(self._stderr)
        self._arrive(Message("died", 0, pickle.dumps(f"the engine process {how}" + (f": {said}" if said else ""),
                                                     protocol=_PROTOCOL)))

    def _arrive(self, message: Message) -> None:
        with self._arrived:
            self._inbox.append(message)
            self._arrived.notify_all()
        wake = self.on_message
        if wake is not None:
            try:
                wake()
            except RuntimeError:
                # Its receiver is gone (a window closed while an answer was on its way): nobody waits.
                self.on_message = None

    # -------------------------------------------------------- requests
    def _send(self, request: tuple, exchange: _Exchange) -> None:
        self.start()
        buf = io.BytesIO()
        _ToChild(buf, self, exchange.sent).dump(request)
        data = buf.getvalue()
        forget = []
        while len(self._child_has) > KEPT_MESHES:
            forget.append(self._child_has.popitem(last=False)[0])
        with self._send_lock:
            _write_frame(self._proc.stdin, data)
            if forget:
                _write_frame(self._proc.stdin, pickle.dumps(("forget", forget), protocol=_PROTOCOL))
        self.bytes_sent += len(data)

    def run(self, rid: int, case, params) -> None:
        """Start a run; its messages carry ``rid``, which must grow from run to run."""
        exchange = _Exchange()
        self._exchanges[("run", rid)] = exchange
        try:
            self._send(("run", rid, case, params), exchange)
        except (OSError, ValueError, pickle.PicklingError) as exc:
            self._exchanges.pop(("run", rid), None)
            self._child_has.clear()  # what reached the child is unknown: send meshes again
            raise OSError(f"the engine process could not be given the run: {exc}") from exc

    def cancel(self, rid: int) -> None:
        """Cancel run ``rid`` and every earlier one (the engine notices at its next check)."""
        if rid <= self._cancelled or not self.alive:
            return
        self._cancelled = rid
        try:
            with self._send_lock:
                _write_frame(self._proc.stdin, _CANCEL + struct.pack("<q", rid))
        except (OSError, ValueError):
            pass  # the child is gone: its death answers the run

    def call(self, fn: Callable, *args) -> int:
        """Run ``fn(*args)`` in the child after what was sent before; returns the call's id.

        ``fn`` and ``args`` must pickle (a module-level function, a
        ``functools.partial`` of one); meshes among them go by key.
        """
        self._next_call += 1
        cid = self._next_call
        exchange = _Exchange()
        self._exchanges[("call", cid)] = exchange
        self._send(("call", cid, fn, args), exchange)
        return cid

    def request_stats(self) -> int:
        """Ask for the child's engine-cache statistics; answered by a ``stats`` message with this id."""
        self._next_call += 1
        self._send(("stats", self._next_call), _Exchange())
        return self._next_call

    # -------------------------------------------------------- answers
    def take(self, kinds: tuple[str, ...] | None = None, block: bool = False,
             timeout: float | None = None) -> list[Message]:
        """The messages that arrived, in order; with ``kinds``, only those (the others stay).

        With ``block``, wait up to ``timeout`` seconds for at least one.
        """
        def wanted(m: Message) -> bool:
            return kinds is None or m.kind in kinds or m.kind == "died"

        deadline = None if timeout is None else time.monotonic() + timeout
        with self._arrived:
            while True:
                taken = [m for m in self._inbox if wanted(m)]
                if taken or not block:
                    break
                left = None if deadline is None else deadline - time.monotonic()
                if left is not None and left <= 0:
                    break
                self._arrived.wait(left)
            if taken:
                # By the same test, not by equality: two messages can be equal (a phase reported twice).
                kept = [m for m in self._inbox if not wanted(m)]
                self._inbox.clear()
                self._inbox.extend(kept)
        for m in taken:
            if m.kind == "died":
                self._exchanges.clear()
                self._child_has.clear()
        return taken

    def open(self, message: Message):
        """Unpickle a message's payload (on the GUI thread: meshes become VTK objects here)."""
        if not message.payload:
            return None
        kind = "call" if message.kind.startswith("call") else "run"
        exchange = self._exchanges.get((kind, message.ident), _Exchange())
        value = _FromChild(io.BytesIO(message.payload), exchange.sent, exchange.draft_fibres).load()
        if message.kind == "draft":
            exchange.draft_fibres = value.fibres
        return value

    def forget(self, message: Message) -> None:
        """Drop what was kept to open a run's or call's answers (after its last message)."""
        kind = "call" if message.kind.startswith("call") else "run"
        self._exchanges.pop((kind, message.ident), None)


# --------------------------------------------------------------------------- the child side
class _FromParent(pickle.Unpickler):
    def __init__(self, file, meshes: dict, received: dict):
        super().__init__(file)
        self.meshes, self.received = meshes, received

    def persistent_load(self, pid):
        if pid[0] == "mesh+":
            self.meshes[pid[1]] = pickle.loads(pid[2])
        elif pid[0] != "mesh":
            raise pickle.UnpicklingError(f"unknown reference {pid[0]!r}")
        mesh = self.meshes[pid[1]]
        self.received[id(mesh)] = pid[1]
        return mesh


class _ToParent(pickle.Pickler):
    def __init__(self, file, received: dict, draft_fibres=None):
        super().__init__(file, protocol=_PROTOCOL)
        self.received, self.draft_fibres = received, draft_fibres

    def persistent_id(self, obj):
        if self.draft_fibres is not None and obj is self.draft_fibres:
            return ("draft-fibres",)
        key = self.received.get(id(obj))
        if key is not None and _is_mesh(obj):
            return ("mesh", key)
        return None


def _resolve(spec: str) -> Callable:
    module, _, name = spec.partition(":")
    return getattr(importlib.import_module(module), name)


class _Child:
    """The child's state: its meshes by key, the engine's cache and the pipe back."""

    def __init__(self, out, engine: str):
        from musclegui.core.cache import EngineCache

        self.out = out
        self.cancel_upto = 0  # set by the pipe thread (a plain int: one writer, read under the GIL)
        self.engine = _resolve(engine)
        self.cache = EngineCache()
        self.meshes: dict = {}

    def send(self, kind: str, ident: int, value=None, received=None, draft_fibres=None) -> None:
        buf = io.BytesIO()
        if value is not None:
            _ToParent(buf, received or {}, draft_fibres).dump(value)
        _write_frame(self.out, pickle.dumps((kind, ident, buf.getvalue()), protocol=_PROTOCOL))

    def run(self, rid: int, case, params, received: dict) -> None:
        from musclegui.core.errors import CancelledError, MuscleGuiError

        def cancelled() -> bool:
            return self.cancel_upto >= rid

        progress = throttled(lambda fraction, phase: self.send("progress", rid, (fraction, phase)), cancelled)

        draft_fibres = []

        def on_fibres(draft):
            if not cancelled():
                self.send("draft", rid, draft, received)
                draft_fibres.append(draft.fibres)

        try:
            result = self.engine(case, params, progress=progress, cancel=cancelled, cache=self.cache,
                                 on_fibres=on_fibres)
        except CancelledError:
            self.send("cancelled", rid)
        except MuscleGuiError as exc:
            self.send("failed", rid, (str(exc), ""))
        except Exception as exc:  # noqa: BLE001 - a bug in a run must not end the child
            self.send("failed", rid, (f"{type(exc).__name__}: {exc}", traceback.format_exc()))
        else:
            fibres = draft_fibres[-1] if draft_fibres and draft_fibres[-1] is result.fibres else None
            self.send("done", rid, result, received, fibres)
        self.send("ended", rid)

    def call(self, cid: int, fn, args, received: dict) -> None:
        try:
            out = fn(*args)
        except Exception as exc:  # noqa: BLE001 - handed to the job's failed()
            try:
                pickle.dumps(exc, protocol=_PROTOCOL)
            except Exception:  # noqa: BLE001 - an exception that does not pickle still says what it was
                exc = RuntimeError(f"{type(exc).__name__}: {exc}")
            self.send("call-failed", cid, exc)
        else:
            self.send("call-done", cid, _Wrapped(out), received)


@dataclass
class _Wrapped:
    """A call's return value, so that None still has a payload."""

    value: Any


def _child_entry(engine: str) -> None:
    """The child's main: requests from stdin, answers to the stdout it was started with."""
    # The protocol owns the real stdout; anything printed (a library's warning) goes to stderr.
    out = os.fdopen(os.dup(1), "wb", buffering=0)
    os.dup2(2, 1)
    stdin = os.fdopen(os.dup(0), "rb", buffering=0)
    inbox: queue.Queue = queue.Queue()
    child = _Child(out, engine)

    def read():  # bytes only: the main thread unpickles (and so makes the VTK objects)
        try:
            while True:
                frame = _read_frame(stdin)
                if frame is None:
                    break
                if frame.startswith(_CANCEL):
                    child.cancel_upto = max(child.cancel_upto, struct.unpack("<q", frame[len(_CANCEL):])[0])
                else:
                    inbox.put(frame)
        except (OSError, ValueError):
            pass
        inbox.put(None)

    threading.Thread(target=read, name="musclegui-engine-pipe", daemon=True).start()
    while True:
        raw = inbox.get()
        if raw is None:
            return  # the parent went away
        received: dict = {}
        request = _FromParent(io.BytesIO(raw), child.meshes, received).load()
        kind = request[0]
        if kind == "stop":
            return
        if kind == "forget":
            for key in request[1]:
                child.meshes.pop(key, None)
        elif kind == "run":
            child.run(request[1], request[2], request[3], received)
        elif kind == "call":
            child.call(request[1], request[2], request[3], received)
        elif kind == "stats":
            child.send("stats", request[1], child.cache.stats())
