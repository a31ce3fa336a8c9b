"""Runs :func:`musclegui.core.decompose` in a worker thread.

The worker only computes: it reports progress and its result through
queued Qt signals, and the main thread renders. Requests are debounced, and
a newer request cancels an older run that is still going.
"""

from __future__ import annotations

import traceback

from PySide6.QtCore import QObject, QThread, QTimer, Signal

from musclegui.core.errors import CancelledError, MuscleGuiError


def _decompose(case, params, progress=None, cancel=None, cache=None):
    # Imported late so that the window opens even when the engine cannot be imported;
    # the error then shows on the first run instead.
    from musclegui.core.pipeline import decompose
    return decompose(case, params, progress=progress, cancel=cancel, cache=cache)


def _engine_cache():
    try:
        from musclegui.core.cache import EngineCache
    except Exception:  # noqa: BLE001 - as above: the first run reports it
        return None
    return EngineCache()


class _Worker(QThread):
    progressed = Signal(int, float, str)
    succeeded = Signal(int, object)
    failed = Signal(int, str, str)
    cancelled = Signal(int)

    def __init__(self, rid: int, case, params, cache=None, parent=None):
        super().__init__(parent)
        self.rid, self.case, self.params, self.cache = rid, case, params, cache
        self.cancel_requested = False

    def run(self):  # runs in the worker thread: no widget or plotter access here
        try:
            result = _decompose(self.case, self.params,
                                progress=lambda f, phase: self.progressed.emit(self.rid, float(f), str(phase)),
                                cancel=lambda: self.cancel_requested, cache=self.cache)
        except CancelledError:
            self.cancelled.emit(self.rid)
        except MuscleGuiError as exc:
            self.failed.emit(self.rid, str(exc), "")
        except Exception as exc:  # noqa: BLE001 - a bug in a run must not take the window down
            self.failed.emit(self.rid, f"{type(exc).__name__}: {exc}", traceback.format_exc())
        else:
            self.succeeded.emit(self.rid, result)


class Runner(QObject):
    """Schedules decomposition runs.

    Parameters
    ----------
    make_input : callable () -> (MuscleCase, Parameters)
        Called on the main thread when a run starts; must return copies.
    debounce_ms : int
        Delay before a :meth:`request` starts a run; requests in between merge.

    Signals
    -------
    started(), progress(float, str), finished(object), failed(str, str), cancelled(), busyChanged(bool)
    """

    started = Signal()
    progress = Signal(float, str)
    finished = Signal(object)
    failed = Signal(str, str)
    cancelled = Signal()
    busyChanged = Signal(bool)

    def __init__(self, make_input, debounce_ms: int = 400, parent=None):
        super().__init__(parent)
        self.make_input = make_input
        self._timer = QTimer(self)
        self._timer.setSingleShot(True)
        self._timer.setInterval(debounce_ms)
        self._timer.timeout.connect(self.run_now)
        self._rid = 0
        self._worker: _Worker | None = None
        self._pending = None
        self._retired: list[_Worker] = []
        #: The engine's cache (locator, checks, cut areas), shared by this runner's runs; thread-safe.
        self.cache = _engine_cache()

    @property
    def busy(self) -> bool:
        return self._worker is not None or self._pending is not None

    def request(self, delay_ms: int | None = None) -> None:
        """Run soon; later requests within the delay merge into one.

        Parameters
        ----------
        delay_ms : int, optional
            Wait this long instead of the debounce interval. Edits that
            arrive one at a time (a released drag) use a short delay, so the
            live result follows at once; typing in a parameter field uses the
            full interval.
        """
        self._timer.start(self._timer.interval() if delay_ms is None else int(delay_ms))

    def run_now(self) -> None:
        """Start a run now; a run in progress is cancelled and this one starts after it."""
        self._timer.stop()
        try:
            case, params = self.make_input()
        except MuscleGuiError as exc:
            self.failed.emit(str(exc), "")
            return
        self._rid += 1
        if self._worker is not None:
            self._worker.cancel_requested = True
            self._pending = (self._rid, case, params)
            return
        self._start(self._rid, case, params)

    def cancel(self) -> None:
        self._timer.stop()
        self._pending = None
        if self._worker is not None:
            self._worker.cancel_requested = True

    def _start(self, rid, case, params) -> None:
        worker = _Worker(rid, case, params, self.cache, self)
        worker.progressed.connect(self._on_progress)
        worker.succeeded.connect(self._on_success)
        worker.failed.connect(self._on_failed)
        worker.cancelled.connect(self._on_cancelled)
        worker.finished.connect(self._on_thread_done)
        self._worker = worker
        self.busyChanged.emit(True)
        self.started.emit()
        worker.start()

    def _current(self, rid) -> bool:
        return self._worker is not None and rid == self._worker.rid and not self._worker.cancel_requested

    def _on_progress(self, rid, fraction, phase):
        if self._current(rid):
            self.progress.emit(fraction, phase)

    def _on_success(self, rid, result):
        if self._current(rid) and self._pending is None:
            self.finished.emit(result)

    def _on_failed(self, rid, message, details):
        if self._current(rid):
            self.failed.emit(message, details)

    def _on_cancelled(self, rid):
        if self._pending is None:
            self.cancelled.emit()

    def _on_thread_done(self):
        done = self.sender()
        if done is not self._worker:
            return
        self._worker = None
        done.deleteLater()
        if self._pending is not None:
            rid, case, params = self._pending
            self._pending = None
            self._start(rid, case, params)
        else:
            self.busyChanged.emit(False)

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
