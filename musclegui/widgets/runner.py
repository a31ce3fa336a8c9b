"""Runs :func:`musclegui.core.decompose` in a worker thread.

The worker only computes: it reports progress and its result through
queued Qt signals, and the main thread renders. Requests are debounced, and
a newer request cancels an older run that is still going.

Live mode can also run ahead (:meth:`Runner.prepare`): while a guide point
is dragged and the mouse rests, the runner computes the result for the
point where it rests, and keeps it unseen. When the point is released
there, the released scene's input is the same as that run's, content for
content (:func:`musclegui.core.cache.case_key`), and that result is shown
at once, or as soon as the run ends. A result is only ever shown for the
input it was computed from: any difference starts a new run.
"""

from __future__ import annotations

import time
import traceback
from dataclasses import dataclass

from PySide6.QtCore import QCoreApplication, QEvent, QObject, Qt, QThread, QTimer, Signal

from musclegui.core.errors import CancelledError, MuscleGuiError


def _decompose(case, params, progress=None, cancel=None, cache=None, on_fibres=None):
    # Imported late so that the window opens even when the engine cannot be imported;
    # the error then shows on the first run instead.
    from musclegui.core.pipeline import decompose
    return decompose(case, params, progress=progress, cancel=cancel, cache=cache, on_fibres=on_fibres)


def _engine_cache():
    try:
        from musclegui.core.cache import EngineCache
    except Exception:  # noqa: BLE001 - as above: the first run reports it
        return None
    return EngineCache()


#: Fewest seconds between two progress signals of a run. The engine already spaces its reports
#: within a phase (core.progress.REPORT_INTERVAL), but it also reports every phase's end: a live
#: re-run of 35-50 ms sent about 13 signals, each a GIL hand-off and a repaint of the bar while
#: the engine ran (docs/decisions.md, 135).
PROGRESS_INTERVAL = 0.1


@dataclass(frozen=True)
class _Next:
    """A run to start when the worker now computing is done (it was asked to cancel)."""

    rid: int
    case: object
    params: object
    key: object = None
    #: A run ahead (Runner.prepare), silent until a request adopts it.
    ahead: bool = False


#: The event a request with no delay posts to the runner (see Runner.request).
_RUN_SOON = QEvent.Type(QEvent.registerEventType())


class _Worker(QThread):
    progressed = Signal(int, float, str)
    drafted = Signal(int, object)
    succeeded = Signal(int, object)
    failed = Signal(int, str, str)

    def __init__(self, rid: int, case, params, cache=None, parent=None, key=None, ahead: bool = False):
        super().__init__(parent)
        self.rid, self.case, self.params, self.cache = rid, case, params, cache
        self.cancel_requested = False
        #: Content key of (case, params), or None when it was not needed.
        self.key = key
        #: Run ahead of a request (Runner.prepare): reports nothing until a request adopts it.
        self.ahead = ahead
        #: The rid this run had before a request adopted it (its reports may still carry it).
        self.adopted_from = None

    def _report(self, fraction, phase):
        # The first report at once (the bar says the run started), then at most one per interval;
        # a long phase still moves the bar, since the engine reports within it.
        now = time.perf_counter()
        if now - self._reported < PROGRESS_INTERVAL:
            return
        self._reported = now
        self.progressed.emit(self.rid, float(fraction), str(phase))

    def _draft(self, draft):
        # A run ahead is unseen: its fibres need no frame (a request adopting it later gets its result).
        if not self.ahead and not self.cancel_requested:
            self.drafted.emit(self.rid, draft)

    def run(self):  # runs in the worker thread: no widget or plotter access here
        self._reported = -float("inf")
        try:
            result = _decompose(self.case, self.params, progress=self._report,
                                cancel=lambda: self.cancel_requested, cache=self.cache,
                                on_fibres=self._draft)
        except CancelledError:
            pass  # the runner announces a cancel when the thread has ended (Runner.cancel)
        except MuscleGuiError as exc:
            self.failed.emit(self.rid, str(exc), "")
        except Exception as exc:  # noqa: BLE001 - a bug in a run must not take the window down
            self.failed.emit(self.rid, f"{type(exc).__name__}: {exc}", traceback.format_exc())
        else:
            self.succeeded.emit(self.rid, result)


def _case_key(case, params):
    from musclegui.core.cache import case_key
    return case_key(case, params)


class Runner(QObject):
    """Schedules decomposition runs.

    Parameters
    ----------
    make_input : callable () -> (MuscleCase, Parameters)
        Called on the main thread when a run starts; must return copies.
    debounce_ms : int
        Delay before a :meth:`request` starts a run; requests in between merge.
    make_ahead_input : callable () -> (MuscleCase, Parameters) or None, optional
        The input of a run ahead (:meth:`prepare`): like ``make_input`` but
        quiet (it is called at every pause of a drag), and None when no run
        should start now. Without it, :meth:`prepare` does nothing.

    Signals
    -------
    started(), progress(float, str), finished(object), failed(str, str), cancelled(), busyChanged(bool)
        About requested runs only: a run ahead is silent until a request adopts it.
    drafted(object)
        A requested run's fibres before its trust checks (``decompose``'s
        ``on_fibres``): a frame can be drawn while the checks run. Its
        ``finished`` result follows with the same ``fibres`` list, unless the
        run is cancelled, fails or is replaced first.
    workingChanged(bool)
        Whether a worker thread (requested or ahead) is computing: what else
        uses VTK must wait meanwhile.
    """

    started = Signal()
    progress = Signal(float, str)
    drafted = Signal(object)
    finished = Signal(object)
    failed = Signal(str, str)
    cancelled = Signal()
    busyChanged = Signal(bool)
    workingChanged = Signal(bool)

    def __init__(self, make_input, debounce_ms: int = 400, parent=None, make_ahead_input=None):
        super().__init__(parent)
        self.make_input = make_input
        self.make_ahead_input = make_ahead_input
        self._timer = QTimer(self)
        self._timer.setSingleShot(True)
        self._timer.setInterval(debounce_ms)
        self._timer.timeout.connect(self.run_now)
        self._ahead_timer = QTimer(self)
        self._ahead_timer.setSingleShot(True)
        self._ahead_timer.timeout.connect(self._run_ahead)
        self._ahead_wanted = False
        self._soon = False               # a no-delay request's event is posted and not yet taken
        self._rid = 0
        self._worker: _Worker | None = None
        self._pending: _Next | None = None
        self._retired: list[_Worker] = []
        self._busy_shown = False         # the last busyChanged value sent
        self._cancel_owed = False        # cancel() stopped a visible run: 'cancelled' is still to be sent
        #: (key, Decomposition) of the last run ahead that finished and no request has taken yet.
        self.prepared: tuple | None = None
        #: Requests answered by a run ahead (finished or adopted while running), for tests and benchmarks.
        self.served_ahead = 0
        #: The engine's cache (locator, checks, cut areas), shared by this runner's runs; thread-safe.
        self.cache = _engine_cache()

    @property
    def busy(self) -> bool:
        """Whether a requested run is under way or waiting (a run ahead does not count)."""
        return (self._worker is not None and not self._worker.ahead) or \
            (self._pending is not None and not self._pending.ahead)

    @property
    def working(self) -> bool:
        """Whether a worker thread (requested or ahead) is computing (see ``workingChanged``)."""
        return self._worker is not None

    @property
    def _request_coming(self) -> bool:
        """A request waits for its delay or its posted event: it decides, not a run ahead."""
        return self._soon or self._timer.isActive()

    def request(self, delay_ms: int | None = None, ahead_now: bool = True) -> None:
        """Run soon; later requests within the delay merge into one.

        Parameters
        ----------
        delay_ms : int, optional
            Wait this long instead of the debounce interval. Edits that
            arrive one at a time (a released drag) use no delay: the run then
            starts as soon as the edit's own signals are done, before the
            repaints they posted (which take the GUI thread ~10 ms), and the
            edits of one call (a macro) still merge into one run. Typing in a
            parameter field uses the full interval.
        ahead_now : bool
            With a delay, and a run ahead done or going, take the request at
            once (its input is made now) rather than after the delay. The
            window says False while other work on the scene is queued.
        """
        self._ahead_timer.stop()
        self._ahead_wanted = False
        if ahead_now and delay_ms is not None and \
                (self.prepared is not None or (self._worker is not None and self._worker.ahead)):
            # A run ahead may hold exactly this input (a drag released where it rested): answer at
            # once, before the window repaints what the edit changed. Otherwise this runs now,
            # and the run ahead, stale, is dropped, so a burst of edits still merges after it.
            self.run_now()
            return
        if delay_ms is not None and delay_ms <= 0:
            self._timer.stop()
            if not self._soon:
                self._soon = True
                # High priority: taken before the normal-priority events already posted (the
                # widgets' repaints), but only once the current call has returned.
                QCoreApplication.postEvent(self, QEvent(_RUN_SOON), Qt.HighEventPriority.value)
            return
        self._timer.start(self._timer.interval() if delay_ms is None else int(delay_ms))

    def event(self, event) -> bool:
        if event.type() == _RUN_SOON:
            if self._soon:
                self.run_now()
            return True
        return super().event(event)

    def prepare(self, delay_ms: int) -> None:
        """Run ahead once nothing new has come for ``delay_ms``: the result waits for a request.

        Live mode calls this at every move of a dragged point; the run
        starts when the mouse rests. Its result is shown only if the next
        request's input is identical (the point was released where it
        rested); a newer pause with another input cancels it.
        """
        if self.make_ahead_input is not None and not self._request_coming:
            self._ahead_timer.start(int(delay_ms))

    def run_now(self) -> None:
        """Start a run now; a run in progress is cancelled and this one starts after it."""
        self._soon = False
        self._timer.stop()
        self._ahead_timer.stop()
        try:
            case, params = self.make_input()
        except MuscleGuiError as exc:
            self.failed.emit(str(exc), "")
            return
        self._rid += 1
        # The key only tells whether a run ahead answers this request: without one (a release
        # with no drag before it) hashing the meshes would only delay the engine (~1.6 ms).
        answerable = self.prepared is not None or (self._worker is not None and self._worker.ahead)
        key = _case_key(case, params) if self.make_ahead_input is not None and answerable else None
        if key is not None and self._serve_ahead(key):
            return
        self.prepared = None
        if self._worker is not None:
            self._worker.cancel_requested = True
            self._pending = _Next(self._rid, case, params, key, ahead=False)
            self._show_busy()  # the request is visible from now, though it may wait for a run ahead
            return
        self._start(self._rid, case, params, key)

    def _serve_ahead(self, key) -> bool:
        """Answer the request with a run ahead of the same input, if there is one."""
        if self.prepared is not None and self.prepared[0] == key:
            _, result = self.prepared
            self.prepared = None
            self.served_ahead += 1
            self.started.emit()
            self.finished.emit(result)
            return True
        worker = self._worker
        if worker is not None and worker.ahead and not worker.cancel_requested and worker.key == key \
                and self._pending is None:
            # Adopt the run: from now on it reports as if the request had started it.
            worker.ahead = False
            worker.adopted_from, worker.rid = worker.rid, self._rid
            self.served_ahead += 1
            self._show_busy()
            self.started.emit()
            return True
        return False

    def _run_ahead(self) -> None:
        if self.make_ahead_input is None or self._request_coming:
            return  # a request is coming: it decides
        if self.busy:
            self._ahead_wanted = True  # try again when the requested run is done
            return
        self._ahead_wanted = False
        try:
            got = self.make_ahead_input()
        except MuscleGuiError:
            return  # the request after the drop reports it
        if got is None:
            return
        case, params = got
        key = _case_key(case, params)
        if self.prepared is not None and self.prepared[0] == key:
            return
        worker = self._worker
        if worker is not None and not worker.cancel_requested and worker.key == key:
            return  # already computing exactly this
        self.prepared = None
        self._rid += 1
        if worker is not None:
            worker.cancel_requested = True
            self._pending = _Next(self._rid, case, params, key, ahead=True)
            return
        self._start(self._rid, case, params, key, ahead=True)

    def cancel(self) -> None:
        """Cancel what is requested or computing; a visible run ends with ``cancelled()``.

        ``cancelled()`` is sent once the run shown busy has stopped, whether
        the engine noticed the cancel or returned its result anyway (that
        result is dropped), and ``busyChanged(False)`` follows. A request
        still waiting for a run ahead to stop never started: it is
        announced cancelled at once.
        """
        self._soon = False
        self._timer.stop()
        self._ahead_timer.stop()
        self._ahead_wanted = False
        self._cancel_owed = self._cancel_owed or self.busy
        self._pending = None
        self.prepared = None
        if self._worker is not None:
            self._worker.cancel_requested = True
        if not self.busy:
            self._settle_cancel()

    def _show_busy(self) -> None:
        """Send ``busyChanged`` if :attr:`busy` differs from what was last sent."""
        busy = self.busy
        if busy != self._busy_shown:
            self._busy_shown = busy
            self.busyChanged.emit(busy)

    def _settle_cancel(self) -> None:
        if self._cancel_owed:
            self._cancel_owed = False
            self.cancelled.emit()
        self._show_busy()

    def _start(self, rid, case, params, key=None, ahead: bool = False) -> None:
        worker = _Worker(rid, case, params, self.cache, self, key=key, ahead=ahead)
        worker.progressed.connect(self._on_progress)
        worker.drafted.connect(self._on_draft)
        worker.succeeded.connect(self._on_success)
        worker.failed.connect(self._on_failed)
        worker.finished.connect(self._on_thread_done)
        self._worker = worker
        self.workingChanged.emit(True)
        if not ahead:
            self._show_busy()
            self.started.emit()
        worker.start()

    def _current(self, rid) -> bool:
        w = self._worker
        return w is not None and rid in (w.rid, w.adopted_from) and not w.cancel_requested

    def _on_progress(self, rid, fraction, phase):
        if self._current(rid) and not self._worker.ahead:
            self.progress.emit(fraction, phase)

    def _on_draft(self, rid, draft):
        if self._current(rid) and self._pending is None and not self._worker.ahead:
            self.drafted.emit(draft)

    def _on_success(self, rid, result):
        if not (self._current(rid) and self._pending is None):
            return
        if self._worker.ahead:
            self.prepared = (self._worker.key, result)
        else:
            self.finished.emit(result)

    def _on_failed(self, rid, message, details):
        if self._current(rid) and not self._worker.ahead:
            self.failed.emit(message, details)

    def _on_thread_done(self):
        done = self.sender()
        if done is not self._worker:
            return
        self._worker = None
        done.deleteLater()
        if self._pending is not None:
            # A newer request took over after the cancel: it reports, not the run it replaced.
            self._cancel_owed = False
            nxt, self._pending = self._pending, None
            self._start(nxt.rid, nxt.case, nxt.params, nxt.key, nxt.ahead)
            self._show_busy()
            return
        self.workingChanged.emit(False)
        self._settle_cancel()
        if self._ahead_wanted and not self._request_coming:
            self._ahead_timer.start(0)

    def run_sync(self):
        """Run on the calling thread (command-line screenshots); returns the Decomposition."""
        case, params = self.make_input()
        return _decompose(case, params, progress=lambda f, p: self.progress.emit(f, p), cache=self.cache)

    def shutdown(self, timeout_ms: int = 10000) -> None:
        """Cancel and wait for the worker (call before the window goes away)."""
        self.cancel()
        worker = self._worker
        if worker is not None:
            worker.cancel_requested = True
            worker.wait(timeout_ms)
