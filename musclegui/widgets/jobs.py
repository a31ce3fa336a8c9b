"""Runs the logic layer's jobs (cuts, autosaves) from the GUI thread's event loop."""

from __future__ import annotations

from PySide6.QtCore import QObject, QTimer

from musclegui.logic.session import Job


class JobRunner(QObject):
    """``submit(job)``: compute, then ``apply``/``failed``, on the GUI thread, one job per event-loop turn.

    The jobs (cuts, autosaves) used to compute on a worker thread. Under load a
    cut on the worker and a render on the GUI thread were seen to deadlock
    inside VTK (both threads creating VTK objects; VTK's Python wrapping is not
    made for two threads at once), and a hung window loses the user's work, so
    they now run on the GUI thread, each from a zero-delay timer so the window
    repaints between them. A cut takes tens of milliseconds (docs/performance.md)
    and an autosave writes a handful of files. Jobs still wait while a
    decomposition runs (:meth:`hold`), whose worker uses VTK too.
    """

    def __init__(self, parent=None):
        super().__init__(parent)
        self.pending = 0
        self._queue: list[Job] = []
        self._held: list[Job] | None = None

    def submit(self, job: Job) -> None:
        self.pending += 1
        if self._held is not None:
            self._held.append(job)
        else:
            self._start(job)

    def _start(self, job: Job) -> None:
        self._queue.append(job)
        QTimer.singleShot(0, self._next)

    def _next(self) -> None:
        if not self._queue:
            return
        job = self._queue.pop(0)
        try:
            out, ok = job.compute(), True
        except Exception as exc:  # noqa: BLE001 - handed to the job's failed()
            out, ok = exc, False
        self._done(job, out, ok)

    def hold(self) -> None:
        """Queue new jobs instead of starting them (a decomposition is running)."""
        if self._held is None:
            self._held = []

    def release(self) -> None:
        held, self._held = self._held or [], None
        for job in held:
            self._start(job)

    def _done(self, job, out, ok):
        self.pending -= 1
        (job.apply if ok else job.failed)(out)

    def wait(self, timeout_ms: int = 30000) -> bool:
        """Run the queued jobs now (before a run, on close) and deliver what they give."""
        while self._queue:
            self._next()
        return self.pending == 0 or self._held is not None
