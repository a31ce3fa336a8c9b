"""Runs the logic layer's jobs (cuts, suggestions, autosaves) on a worker thread of their own."""

from __future__ import annotations

import time
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

from PySide6.QtCore import QObject, Qt, Signal

from musclegui.logic.session import Job, run_job_now


@dataclass(eq=False)
class _Ticket:
    """A started job: its future, and what ``compute`` gave (``ok``: returned rather than raised).

    ``computed`` is set by the worker before it signals; the future itself is
    marked done only after ``_compute`` returns, which can be after the GUI
    thread has already taken the signal.
    """

    job: Job
    future: object = None
    out: object = None
    ok: bool = False
    computed: bool = False


class JobRunner(QObject):
    """``submit(job)``: compute on the jobs' worker thread, then ``apply``/``failed`` on the GUI thread.

    One worker thread computes the jobs one at a time, in the order they came,
    and their results are delivered in that order, so a cut never lands after a
    newer one of the same outline (the session also drops a cut that an edit
    made obsolete). The window stays responsive meanwhile: a cut of a large
    bone or a suggestion (0.25-0.55 s) no longer blocks its event loop.

    VTK on two threads: a job computes only on copies it was given (a bone
    shared with the renderer once hung it), VTK's SMP loops are sequential in
    the application (:mod:`musclegui.app`), and jobs never compute beside a
    decomposition: while one runs the window calls :meth:`hold`, and a run's
    input is made only after :meth:`wait` delivered every job in flight. So at
    most two threads use VTK at a time, the GUI thread rendering and one
    worker, the same pairing as a decomposition's worker and the renders
    (docs/decisions.md, 78).
    """

    _computed = Signal()

    def __init__(self, parent=None):
        super().__init__(parent)
        #: Jobs submitted and not yet delivered (held, computing or computed).
        self.pending = 0
        self._held: list[Job] | None = None
        self._started: deque[_Ticket] = deque()
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="musclegui-jobs")
        self._closed = False
        self._computed.connect(self._deliver_computed, Qt.QueuedConnection)

    @property
    def computing(self) -> bool:
        """Whether a job has been started and not delivered yet (the worker may be using VTK)."""
        return bool(self._started)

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
            self._start(job)

    def _drop_superseded(self, key) -> None:
        """Drop the held and the queued (not yet computing) jobs that ``key``'s new job replaces."""
        if self._held:
            kept = [j for j in self._held if j.supersedes != key]
            self.pending -= len(self._held) - len(kept)
            self._held[:] = kept
        for ticket in [t for t in self._started if t.job.supersedes == key]:
            if ticket.future.cancel():  # False once the worker has begun it: that one is delivered
                self._started.remove(ticket)
                self.pending -= 1

    def _start(self, job: Job) -> None:
        ticket = _Ticket(job)
        self._started.append(ticket)
        ticket.future = self._pool.submit(self._compute, ticket)

    def _compute(self, ticket: _Ticket) -> None:  # runs on the jobs' worker thread
        try:
            ticket.out, ticket.ok = ticket.job.compute(), True
        except Exception as exc:  # noqa: BLE001 - handed to the job's failed()
            ticket.out, ticket.ok = exc, False
        ticket.computed = True
        self._computed.emit()

    def _deliver_computed(self) -> None:
        while self._started and self._started[0].computed:
            self._deliver(self._started.popleft())

    def _deliver(self, ticket: _Ticket) -> None:
        # Only a ticket just taken off _started comes here, so none is delivered twice.
        self.pending -= 1
        (ticket.job.apply if ticket.ok else ticket.job.failed)(ticket.out)

    def hold(self) -> None:
        """Keep new jobs back instead of starting them (a decomposition is running)."""
        if self._held is None:
            self._held = []

    def release(self) -> None:
        held, self._held = self._held or [], None
        for job in held:
            self._start(job)

    def wait(self, timeout_ms: int = 30000) -> bool:
        """Block until the started jobs are computed, and deliver them now, in order.

        Called before a run makes its input (the run takes the areas of the
        cuts in flight instead of cutting again, and never computes beside a
        job) and on close. Held jobs stay held. Returns False when a job did
        not finish within ``timeout_ms`` (it is delivered later, as usual).
        """
        deadline = time.monotonic() + timeout_ms / 1000.0
        while self._started:
            ticket = self._started[0]
            try:
                ticket.future.result(timeout=max(0.0, deadline - time.monotonic()))
            except TimeoutError:
                return False
            self._started.popleft()
            self._deliver(ticket)
        return True

    def shutdown(self, timeout_ms: int = 30000) -> bool:
        """Deliver what is in flight, drop what is held, and end the worker thread (the window closes)."""
        done = self.wait(timeout_ms)
        self._closed = True
        self.pending -= len(self._held or [])
        self._held = None
        self._pool.shutdown(wait=done, cancel_futures=True)
        return done
