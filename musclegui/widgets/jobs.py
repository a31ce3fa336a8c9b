"""Runs the logic layer's jobs (cuts, autosaves) on a worker thread and applies them on the GUI thread."""

from __future__ import annotations

from PySide6.QtCore import QObject, QRunnable, QThreadPool, Signal

from musclegui.logic.session import Job


class _Relay(QObject):
    done = Signal(object, object, bool)  # job, value or exception, ok


class _Task(QRunnable):
    def __init__(self, job: Job, relay: _Relay):
        super().__init__()
        self.job, self.relay = job, relay

    def run(self):  # worker thread: only the job's compute, which touches nothing shared
        try:
            out, ok = self.job.compute(), True
        except Exception as exc:  # noqa: BLE001 - handed to the job's failed() on the GUI thread
            out, ok = exc, False
        self.relay.done.emit(self.job, out, ok)


class JobRunner(QObject):
    """``submit(job)``: compute on a worker, then ``apply``/``failed`` on the GUI thread (queued signal).

    Jobs run one at a time, and not while a decomposition runs (:meth:`hold`):
    VTK objects and VTK's Python wrapping are not made for several threads at
    once, and a cut running beside a run and a render was seen to hang the
    window. Held jobs start when the run ends.
    """

    def __init__(self, parent=None):
        super().__init__(parent)
        self.pool = QThreadPool(self)
        self.pool.setMaxThreadCount(1)
        self._relay = _Relay(self)
        self._relay.done.connect(self._done)
        self.pending = 0
        self._held: list[Job] | None = None

    def submit(self, job: Job) -> None:
        self.pending += 1
        if self._held is not None:
            self._held.append(job)
        else:
            self.pool.start(_Task(job, self._relay))

    def hold(self) -> None:
        """Queue new jobs instead of starting them (a decomposition is running)."""
        if self._held is None:
            self._held = []

    def release(self) -> None:
        held, self._held = self._held or [], None
        for job in held:
            self.pool.start(_Task(job, self._relay))

    def _done(self, job, out, ok):
        self.pending -= 1
        (job.apply if ok else job.failed)(out)

    def wait(self, timeout_ms: int = 30000) -> bool:
        """Wait for the running jobs (before a run, on close), then deliver what they finished."""
        if self.pending == 0:
            return True
        ok = self.pool.waitForDone(timeout_ms)
        from PySide6.QtCore import QCoreApplication
        QCoreApplication.processEvents()
        return ok
