"""The live scheduler (:mod:`musclegui.logic.live`) with Qt timers and signals, and the engine in its process.

The policy (debounce, run ahead, serve an identical input, supersede,
cancel) is :class:`~musclegui.logic.live.LiveScheduler`'s, tested without Qt.
This adaptor gives it Qt timers, a high-priority posted event for a request
with no delay, the engine process (:class:`~musclegui.widgets.engine.EngineBridge`)
and turns its announcements into signals.
"""

from __future__ import annotations

from PySide6.QtCore import QCoreApplication, QEvent, QObject, Qt, QTimer, Signal

from musclegui.logic.live import AHEAD, DEBOUNCE, Listener, LiveScheduler

from . import engine as engine_module


def _decompose(case, params, progress=None, cancel=None, cache=None, on_fibres=None):
    # Imported late so that the window opens even when the engine cannot be imported. Only
    # run_sync (screenshots from the command line, on the calling thread) and the tests' thread
    # engine call this in the window's process; the window's runs go to the engine process.
    from musclegui.core.method.pipeline import decompose
    return decompose(case, params, progress=progress, cancel=cancel, cache=cache, on_fibres=on_fibres)


#: The event a request with no delay posts to the runner (see Runner.request).
_RUN_SOON = QEvent.Type(QEvent.registerEventType())


class _QtTimers:
    """:class:`~musclegui.logic.live.Timers` on single-shot QTimers and a posted event."""

    def __init__(self, runner: Runner):
        self.runner = runner
        self._timers = {}
        for name in (DEBOUNCE, AHEAD):
            timer = QTimer(runner)
            timer.setSingleShot(True)
            timer.timeout.connect(lambda name=name: runner.scheduler.timer_fired(name))
            self._timers[name] = timer

    def start(self, name: str, ms: int) -> None:
        self._timers[name].start(int(ms))

    def stop(self, name: str) -> None:
        self._timers[name].stop()

    def active(self, name: str) -> bool:
        return self._timers[name].isActive()

    def post_soon(self) -> None:
        # High priority: taken before the normal-priority events already posted (the widgets'
        # repaints), but only once the current call has returned.
        QCoreApplication.postEvent(self.runner, QEvent(_RUN_SOON), Qt.HighEventPriority.value)


class _Signals(Listener):
    def __init__(self, runner: Runner):
        self.r = runner

    def started(self):
        self.r.started.emit()

    def progress(self, fraction, phase):
        self.r.progress.emit(fraction, phase)

    def drafted(self, draft):
        self.r.drafted.emit(draft)

    def finished(self, result):
        self.r.finished.emit(result)

    def failed(self, message, details):
        self.r.failed.emit(message, details)

    def cancelled(self):
        self.r.cancelled.emit()

    def busy_changed(self, busy):
        self.r.busyChanged.emit(busy)

    def working_changed(self, working):
        self.r.workingChanged.emit(working)


class Runner(QObject):
    """Schedules decomposition runs (see :class:`~musclegui.logic.live.LiveScheduler`).

    Parameters
    ----------
    make_input : callable () -> (MuscleCase, Parameters)
        Called on the main thread when a run is decided; must return copies.
    debounce_ms : int
        Delay before a :meth:`request` starts a run; requests in between merge.
    make_ahead_input : callable () -> (MuscleCase, Parameters) or None, optional
        The input of a run ahead (:meth:`prepare`); without it, :meth:`prepare` does nothing.
    engine : EngineBridge, optional
        Where runs are computed; by default a bridge of its own (:func:`engine.make_engine_bridge`).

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
        Whether the engine computes a run (requested or ahead): jobs wait meanwhile.
    """

    started = Signal()
    progress = Signal(float, str)
    drafted = Signal(object)
    finished = Signal(object)
    failed = Signal(str, str)
    cancelled = Signal()
    busyChanged = Signal(bool)
    workingChanged = Signal(bool)

    def __init__(self, make_input, debounce_ms: int = 400, parent=None, make_ahead_input=None, engine=None):
        super().__init__(parent)
        self.make_input = make_input
        self._owns_engine = engine is None
        self.engine = engine_module.make_engine_bridge(self) if engine is None else engine
        self.scheduler = LiveScheduler(make_input, self.engine, _QtTimers(self), _Signals(self),
                                       debounce_ms=debounce_ms, make_ahead_input=make_ahead_input)
        self.engine.attach(self.scheduler)

    # The scheduler's state, as the window and the tests read it.
    @property
    def busy(self) -> bool:
        """Whether a requested run is under way or waiting (a run ahead does not count)."""
        return self.scheduler.busy

    @property
    def working(self) -> bool:
        return self.scheduler.working

    @property
    def prepared(self):
        return self.scheduler.prepared

    @property
    def served_ahead(self) -> int:
        return self.scheduler.served_ahead

    def request(self, delay_ms: int | None = None, ahead_now: bool = True) -> None:
        """See :meth:`LiveScheduler.request`."""
        self.scheduler.request(delay_ms, ahead_now)

    def prepare(self, delay_ms: int) -> None:
        """See :meth:`LiveScheduler.prepare`."""
        self.scheduler.prepare(delay_ms)

    def run_now(self) -> None:
        """See :meth:`LiveScheduler.run_now`."""
        self.scheduler.run_now()

    def cancel(self) -> None:
        """See :meth:`LiveScheduler.cancel`."""
        self.scheduler.cancel()

    def event(self, event) -> bool:
        if event.type() == _RUN_SOON:
            self.scheduler.soon()
            return True
        return super().event(event)

    def cache_stats(self) -> dict:
        """The engine cache's statistics (it lives with the engine, in its process)."""
        return self.engine.stats()

    def run_sync(self):
        """Run on the calling thread (command-line screenshots); returns the Decomposition."""
        case, params = self.make_input()
        return _decompose(case, params, progress=lambda f, p: self.progress.emit(f, p))

    def shutdown(self, timeout_ms: int = 10000) -> None:
        """Cancel; end the engine if this runner owns it (call before the window goes away)."""
        self.cancel()
        if self._owns_engine:
            self.engine.shutdown(timeout_ms / 1000.0)
