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
    """``submit(job)``: compute on a worker, then ``apply``/``failed`` on the GUI thread (queued signal)."""

    def __init__(self, parent=None, threads: int = 2):
        super().__init__(parent)
        self.pool = QThreadPool(self)
        self.pool.setMaxThreadCount(threads)
        self._relay = _Relay(self)
        self._relay.done.connect(self._done)
        self.pending = 0

    def submit(self, job: Job) -> None:
        self.pending += 1
        self.pool.start(_Task(job, self._relay))

    def _done(self, job, out, ok):
        self.pending -= 1
        (job.apply if ok else job.failed)(out)

    def wait(self, timeout_ms: int = 30000) -> bool:
        """Wait for the workers (on close), then deliver what they finished."""
        ok = self.pool.waitForDone(timeout_ms)
        from PySide6.QtCore import QCoreApplication
        QCoreApplication.processEvents()
        return ok
