"""Runs the logic layer's jobs (cuts, suggestions, autosaves) in the engine process."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from PySide6.QtCore import QObject

from musclegui.logic.jobs import Job, run_job_now


@dataclass(eq=False)
class _Ticket:
    """A job sent to the engine process, and its call's id."""

    job: Job
    cid: int = 0


class JobRunner(QObject):
    """``submit(job)``: compute in the engine process, then ``apply``/``failed`` on the GUI thread.

    The child computes the jobs one at a time, in the order they came, and
    their results are delivered in that order, so a cut never lands after a
    newer one of the same outline (the session also drops a cut that an edit
    made obsolete). The window stays responsive meanwhile: a cut of a large
    bone or a suggestion (0.25-0.55 s) does not block its event loop, and no
    VTK object is made off the GUI thread (docs/decisions.md, 168). A job's
    ``compute`` must pickle (a ``functools.partial`` of a module-level function).

    While a decomposition runs the window calls :meth:`hold`: jobs wait, and a
    run's input is made only after :meth:`wait` delivered every job in flight,
    so a run takes the areas of the cuts just made instead of cutting again.

    Parameters
    ----------
    engine : EngineBridge
    """

    def __init__(self, engine, parent=None):
        super().__init__(parent)
        self.engine = engine
        #: Jobs submitted and not yet delivered (held, queued or computing).
        self.pending = 0
        self._held: list[Job] | None = None
        self._queue: deque[Job] = deque()   # to compute, not sent yet: a newer job can still drop them
        self._inflight: _Ticket | None = None
        self._closed = False

    @property
    def computing(self) -> bool:
        """Whether a job has been started (sent or queued to be) and not delivered yet."""
        return self._inflight is not None or bool(self._queue)

    def submit(self, job: Job) -> None:
        if self._closed:
            run_job_now(job)  # the window is closing: nothing is left to stay responsive for
            return
        if job.supersedes is not None:
            self._drop_superseded(job.supersedes)
        self.pending += 1
        if self._held is not None:
            self._held.append(job)
        else:
            self._queue.append(job)
            self._send_next()

    def _drop_superseded(self, key) -> None:
        """Drop the held and queued jobs that ``key``'s new job replaces (the one computing is delivered)."""
        for jobs in (self._held, self._queue):
            if jobs:
                kept = [j for j in jobs if j.supersedes != key]
                self.pending -= len(jobs) - len(kept)
                jobs.clear()
                jobs.extend(kept)

    def _send_next(self) -> None:
        # One job at a time in the child: the others wait here, where a newer one can still drop them.
        if self._inflight is not None or not self._queue:
            return
        ticket = _Ticket(self._queue.popleft())
        self._inflight = ticket

        def done(ok, out, ticket=ticket):
            if ticket is self._inflight:
                self._inflight = None
                self._deliver(ticket.job, ok, out)
                self._send_next()

        ticket.cid = self.engine.call(ticket.job.compute, done)

    def _deliver(self, job: Job, ok: bool, out) -> None:
        """``ok``: ``compute`` returned ``out`` rather than raised it."""
        self.pending -= 1
        (job.apply if ok else job.failed)(out)

    def hold(self) -> None:
        """Keep new jobs back instead of starting them (a decomposition is running)."""
        if self._held is None:
            self._held = []

    def release(self) -> None:
        held, self._held = self._held or [], None
        self._queue.extend(held)
        self._send_next()

    def wait(self, timeout_ms: int = 30000) -> bool:
        """Block until the started jobs are computed, and deliver them now, in order.

        Called before a run makes its input and on close. Held jobs stay held.
        Returns False when a job did not finish within ``timeout_ms`` (it is
        delivered later, as usual).
        """
        import time

        deadline = time.monotonic() + timeout_ms / 1000.0
        while self._inflight is not None:
            left = deadline - time.monotonic()
            if left <= 0 or not self.engine.wait_calls([self._inflight.cid], left):
                return False
        return True

    def shutdown(self, timeout_ms: int = 30000) -> bool:
        """Deliver what is in flight and drop what is held (the window closes)."""
        done = self.wait(timeout_ms)
        self._closed = True
        self.pending -= len(self._held or [])
        self._held = None
        return done
