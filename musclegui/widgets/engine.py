"""The window's side of the engine process: its messages, opened and handed out on the GUI thread.

:class:`EngineBridge` owns one :class:`~musclegui.logic.engine_process.EngineProcess`.
The runner's scheduler gives it runs (it is the scheduler's
:class:`~musclegui.logic.live.Engine`) and the job runner gives it calls; the
child computes both, one at a time, in the order they came. The reader thread
only wakes the GUI thread, which opens each message (unpickling a mesh makes
VTK objects, so it happens here, on the thread that renders).
"""

from __future__ import annotations

import time
from typing import Callable

from PySide6.QtCore import QObject, Signal

from musclegui.logic.engine_process import EngineProcess

_RUN_KINDS = ("progress", "draft", "done", "failed", "cancelled", "ended")
_CALL_KINDS = ("call-done", "call-failed", "stats")


class EngineBridge(QObject):
    """Runs and calls in the engine process, reported on the GUI thread.

    Parameters
    ----------
    parent : QObject, optional
    engine : str, optional
        The engine function, ``module:function`` (see :class:`EngineProcess`).
    """

    _woken = Signal()

    def __init__(self, parent=None, engine: str | None = None):
        super().__init__(parent)
        self.process = EngineProcess(on_message=self._woken.emit,
                                     **({} if engine is None else {"engine": engine}))
        self._woken.connect(self.pump)
        self.scheduler = None
        self._runs: dict = {}       # rid the run was started under -> Run
        self._calls: dict[int, Callable] = {}
        self._stats: dict[int, object] = {}

    def warm_up(self) -> None:
        """Start the child now, so that its imports are done before the first run."""
        self.process.start()

    def attach(self, scheduler) -> None:
        """The scheduler whose runs this computes (its ``run_*`` methods get the reports)."""
        self.scheduler = scheduler

    # ------------------------------------------------------------- runs
    def start(self, run) -> None:
        run.engine_state = run.rid  # the rid its messages carry, though an adoption changes run.rid
        self._runs[run.rid] = run
        try:
            self.process.run(run.rid, run.case, run.params)
        except OSError as exc:
            del self._runs[run.engine_state]
            self.scheduler.run_failed(run, str(exc), "")
            self.scheduler.run_ended(run)

    def cancel(self, run) -> None:
        self.process.cancel(run.engine_state)

    # ------------------------------------------------------------ calls
    def call(self, fn: Callable, done: Callable[[bool, object], None]) -> int:
        """Compute ``fn()`` in the child; ``done(ok, value or exception)`` follows on the GUI thread."""
        try:
            cid = self.process.call(fn)
        except (OSError, ValueError) as exc:
            done(False, OSError(f"the engine process could not take the job: {exc}"))
            return 0
        self._calls[cid] = done
        return cid

    def _wait_for(self, answered, timeout: float) -> bool:
        """Deliver call answers as they come until ``answered()`` holds; False when ``timeout`` seconds pass first."""
        deadline = time.monotonic() + timeout
        while not answered():
            left = deadline - time.monotonic()
            if left <= 0:
                return False
            self._dispatch(self.process.take(kinds=_CALL_KINDS, block=True, timeout=left))
        return True

    def wait_calls(self, cids, timeout: float) -> bool:
        """Block until the calls ``cids`` are answered (delivering their answers); False on a timeout."""
        return self._wait_for(lambda: not any(c in self._calls for c in cids), timeout)

    def stats(self, timeout: float = 30.0) -> dict:
        """The child's engine-cache statistics (:meth:`musclegui.core.cache.EngineCache.stats`)."""
        sid = self.process.request_stats()
        if not self._wait_for(lambda: sid in self._stats, timeout):
            raise TimeoutError(f"the engine process did not send its cache statistics within {timeout:g} s")
        return self._stats.pop(sid)

    # ---------------------------------------------------------- answers
    def pump(self) -> None:
        """Hand out every message that has arrived (the reader thread's wake-up calls this)."""
        self._dispatch(self.process.take())

    def _dispatch(self, messages) -> None:
        for message in messages:
            kind = message.kind
            if kind == "died":
                self._died(self.process.open(message))
            elif kind in _CALL_KINDS:
                value = self.process.open(message)
                self.process.forget(message)
                if kind == "stats":
                    self._stats[message.ident] = value
                    continue
                done = self._calls.pop(message.ident, None)
                if done is not None:
                    done(kind == "call-done", value.value if kind == "call-done" else value)
            else:
                self._run_message(message)

    def _run_message(self, message) -> None:
        run = self._runs.get(message.ident)
        if run is None:
            return
        s, kind = self.scheduler, message.kind
        if kind == "ended":
            self.process.forget(message)
            del self._runs[message.ident]
            s.run_ended(run)
            return
        if kind == "cancelled":
            return
        # A draft is opened even when unseen: the result refers to its fibres.
        s.report(run, kind, self.process.open(message))

    def _died(self, why: str) -> None:
        runs, self._runs = list(self._runs.values()), {}
        calls, self._calls = list(self._calls.values()), {}
        for run in runs:
            self.scheduler.run_failed(run, f"{why}; the next run starts a new one", "")
            self.scheduler.run_ended(run)
        for done in calls:
            done(False, RuntimeError(why))

    def shutdown(self, timeout: float = 5.0) -> None:
        """End the child (the window closes)."""
        self.process.on_message = None  # this object may be deleted before the reader thread ends
        self.process.close(timeout)


def make_engine_bridge(parent=None) -> EngineBridge:
    """The engine a window's runner and jobs use (tests that hold the engine on a thread replace this)."""
    return EngineBridge(parent)
