"""When to run the engine: debounce, run ahead, serve an identical input, supersede, cancel.

This is the live mode's policy, without Qt and without an engine, so that
tests drive it with a fake clock and a fake engine (tests/logic/test_live.py).
The window's :class:`musclegui.widgets.runner.Runner` is a thin adaptor: Qt
timers for :class:`Timers`, the engine process for :class:`Engine`, Qt
signals for :class:`Listener`.

The policy
----------
- :meth:`LiveScheduler.request` asks for a run after a delay; requests in
  between merge into one. A request with no delay runs as soon as the
  caller's own call has returned (:meth:`Timers.post_soon`), so the edits of
  one call (a macro) still make one run.
- :meth:`LiveScheduler.prepare` runs *ahead* once nothing new came for a
  while (a dragged point rests): its result is kept unseen and serves the
  next request only if that request's input is the same, content for
  content (``key_of``, :func:`musclegui.core.cache.case_key`). A result is
  only ever shown for the input it was computed from.
- A newer run supersedes an older one still going: the older is asked to
  cancel, and the newer starts when the engine says the older has ended.
- :meth:`LiveScheduler.cancel` stops what is requested or computing; a
  visible run that was cancelled always ends with ``cancelled`` and then
  ``busy_changed(False)`` (docs/decisions.md, 147).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Protocol

from musclegui.core.errors import MuscleGuiError

#: Timer names the scheduler starts and stops (:class:`Timers`).
DEBOUNCE, AHEAD = "debounce", "ahead"


class Timers(Protocol):
    """Single-shot timers and a 'soon' call, provided by whoever hosts the scheduler.

    A fired timer calls :meth:`LiveScheduler.timer_fired` with its name; a
    posted 'soon' calls :meth:`LiveScheduler.soon`.
    """

    def start(self, name: str, ms: int) -> None: ...

    def stop(self, name: str) -> None: ...

    def active(self, name: str) -> bool: ...

    def post_soon(self) -> None: ...


class Engine(Protocol):
    """Computes runs; reports through :meth:`LiveScheduler.run_progress` and its siblings.

    Every started run ends with exactly one :meth:`LiveScheduler.run_ended`,
    after its last other report, whether it succeeded, failed or was cancelled.
    """

    def start(self, run: Run) -> None: ...

    def cancel(self, run: Run) -> None: ...


class Listener:
    """What the scheduler tells its host; every method does nothing unless overridden.

    ``started``, ``progress``, ``drafted``, ``finished``, ``failed`` and
    ``cancelled`` are about requested runs only: a run ahead is silent until
    a request adopts it. ``working_changed`` says whether the engine is
    computing anything (requested or ahead).
    """

    def started(self) -> None: ...

    def progress(self, fraction: float, phase: str) -> None: ...

    def drafted(self, draft) -> None: ...

    def finished(self, result) -> None: ...

    def failed(self, message: str, details: str) -> None: ...

    def cancelled(self) -> None: ...

    def busy_changed(self, busy: bool) -> None: ...

    def working_changed(self, working: bool) -> None: ...


@dataclass(eq=False)
class Run:
    """One run given to the engine.

    Attributes
    ----------
    rid : int
        Increases with every run; the engine's reports carry the run, not the rid.
    case, params
        The engine's input (copies, made when the run was decided).
    key : tuple or None
        Content key of (case, params), when it was needed to match a run ahead.
    ahead : bool
        A run ahead: reports nothing until a request adopts it.
    cancel_requested : bool
    adopted_from : int or None
        The rid this run had before a request adopted it.
    failure : (str, str) or None
        The failure a run ahead reported while still silent, told if a request adopts it.
    engine_state : object
        Whatever the engine keeps with the run (its transfer state); the scheduler never reads it.
    """

    rid: int
    case: Any
    params: Any
    key: Any = None
    ahead: bool = False
    cancel_requested: bool = False
    adopted_from: int | None = None
    failure: tuple[str, str] | None = None
    engine_state: Any = field(default=None, repr=False)


class LiveScheduler:
    """Decides when the engine runs and which of its results are shown.

    Parameters
    ----------
    make_input : callable () -> (case, params)
        Called when a requested run is decided; must return copies. May raise
        :class:`~musclegui.core.errors.MuscleGuiError`, which is reported as ``failed``.
    engine : Engine
    timers : Timers
    listener : Listener
    debounce_ms : int
        Delay of a :meth:`request` without one of its own.
    make_ahead_input : callable () -> (case, params) or None, optional
        The input of a run ahead: quiet, and None when no run should start now.
        Without it, :meth:`prepare` does nothing.
    key_of : callable (case, params) -> hashable, optional
        Content key of an input; :func:`musclegui.core.cache.case_key` by default.
    """

    def __init__(self, make_input: Callable, engine: Engine, timers: Timers, listener: Listener,
                 debounce_ms: int = 400, make_ahead_input: Callable | None = None,
                 key_of: Callable | None = None):
        self.make_input = make_input
        self.make_ahead_input = make_ahead_input
        self.engine, self.timers, self.listener = engine, timers, listener
        self.debounce_ms = int(debounce_ms)
        self._key_of = key_of
        self._ahead_wanted = False
        self._soon = False               # a no-delay request's 'soon' is posted and not yet taken
        self._rid = 0
        self._run: Run | None = None     # the run the engine computes
        self._pending: Run | None = None  # the run to start when that one has ended
        self._busy_shown = False         # the last busy_changed value sent
        self._cancel_owed = False        # cancel() stopped a visible run: 'cancelled' is still to be sent
        #: (key, result) of the last run ahead that finished and no request has taken yet.
        self.prepared: tuple | None = None
        #: Requests answered by a run ahead (finished or adopted while running), for tests and benchmarks.
        self.served_ahead = 0

    # ------------------------------------------------------------ state
    @property
    def busy(self) -> bool:
        """Whether a requested run is under way or waiting (a run ahead does not count)."""
        return (self._run is not None and not self._run.ahead) or \
            (self._pending is not None and not self._pending.ahead)

    @property
    def working(self) -> bool:
        """Whether the engine is computing a run (requested or ahead)."""
        return self._run is not None

    @property
    def _request_coming(self) -> bool:
        """A request waits for its delay or its 'soon': it decides, not a run ahead."""
        return self._soon or self.timers.active(DEBOUNCE)

    def _key(self, case, params):
        if self._key_of is None:
            from musclegui.core.cache import case_key
            return case_key(case, params)
        return self._key_of(case, params)

    # --------------------------------------------------------- requests
    def request(self, delay_ms: int | None = None, ahead_now: bool = True) -> None:
        """Run soon; later requests within the delay merge into one.

        Parameters
        ----------
        delay_ms : int, optional
            Wait this long instead of the debounce interval; 0 or less: as
            soon as the caller's call has returned.
        ahead_now : bool
            With a delay, and a run ahead done or going, decide at once (the
            input is made now) rather than after the delay: a run ahead may
            hold exactly this input. The window says False while other work
            on the scene is queued.
        """
        self.timers.stop(AHEAD)
        self._ahead_wanted = False
        if ahead_now and delay_ms is not None and \
                (self.prepared is not None or (self._run is not None and self._run.ahead)):
            self.run_now()
            return
        if delay_ms is not None and delay_ms <= 0:
            self.timers.stop(DEBOUNCE)
            if not self._soon:
                self._soon = True
                self.timers.post_soon()
            return
        self.timers.start(DEBOUNCE, self.debounce_ms if delay_ms is None else int(delay_ms))

    def soon(self) -> None:
        """The host's 'soon' came (see :meth:`Timers.post_soon`)."""
        if self._soon:
            self.run_now()

    def timer_fired(self, name: str) -> None:
        """The host's timer ``name`` ran out."""
        if name == DEBOUNCE:
            self.run_now()
        elif name == AHEAD:
            self._run_ahead()

    def prepare(self, delay_ms: int) -> None:
        """Run ahead once nothing new has come for ``delay_ms``: the result waits for a request."""
        if self.make_ahead_input is not None and not self._request_coming:
            self.timers.start(AHEAD, int(delay_ms))

    def run_now(self) -> None:
        """Decide a requested run now; a run in progress is cancelled and this one starts after it."""
        self._soon = False
        self.timers.stop(DEBOUNCE)
        self.timers.stop(AHEAD)
        try:
            case, params = self.make_input()
        except MuscleGuiError as exc:
            self.listener.failed(str(exc), "")
            return
        self._rid += 1
        # The key only tells whether a run ahead answers this request: without one, hashing the
        # meshes would only delay the engine.
        answerable = self.prepared is not None or (self._run is not None and self._run.ahead)
        key = self._key(case, params) if self.make_ahead_input is not None and answerable else None
        if key is not None and self._serve_ahead(key):
            return
        self.prepared = None
        run = Run(self._rid, case, params, key)
        if self._run is not None:
            self._supersede(run)
            self._show_busy()  # visible from now, though it may wait for a run ahead to stop
            return
        self._start(run)

    def _supersede(self, run: Run) -> None:
        current = self._run
        if not current.cancel_requested:
            current.cancel_requested = True
            self.engine.cancel(current)
        self._pending = run

    def _serve_ahead(self, key) -> bool:
        """Answer the request with a run ahead of the same input, if there is one."""
        if self.prepared is not None and self.prepared[0] == key:
            _, result = self.prepared
            self.prepared = None
            self.served_ahead += 1
            self.listener.started()
            self.listener.finished(result)
            return True
        run = self._run
        if run is not None and run.ahead and not run.cancel_requested and run.key == key \
                and self._pending is None:
            # Adopt the run: from now on it reports as if the request had started it.
            run.ahead = False
            run.adopted_from, run.rid = run.rid, self._rid
            self.served_ahead += 1
            self._show_busy()
            self.listener.started()
            if run.failure is not None:
                # It failed before the request came, its "ended" not yet in: the request's answer.
                self.listener.failed(*run.failure)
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
        key = self._key(case, params)
        if self.prepared is not None and self.prepared[0] == key:
            return
        run = self._run
        if run is not None and not run.cancel_requested and run.key == key:
            return  # already computing exactly this
        self.prepared = None
        self._rid += 1
        ahead = Run(self._rid, case, params, key, ahead=True)
        if run is not None:
            self._supersede(ahead)
            return
        self._start(ahead)

    def cancel(self) -> None:
        """Cancel what is requested or computing; a visible run ends with ``cancelled``.

        ``cancelled`` is sent once the run shown busy has ended, whether the
        engine noticed the cancel or returned its result anyway (that result
        is dropped), and ``busy_changed(False)`` follows. A request still
        waiting for a run ahead to stop never started: it is announced
        cancelled at once.
        """
        self._soon = False
        self.timers.stop(DEBOUNCE)
        self.timers.stop(AHEAD)
        self._ahead_wanted = False
        self._cancel_owed = self._cancel_owed or self.busy
        self._pending = None
        self.prepared = None
        if self._run is not None and not self._run.cancel_requested:
            self._run.cancel_requested = True
            self.engine.cancel(self._run)
        if not self.busy:
            self._settle_cancel()

    def _show_busy(self) -> None:
        busy = self.busy
        if busy != self._busy_shown:
            self._busy_shown = busy
            self.listener.busy_changed(busy)

    def _settle_cancel(self) -> None:
        if self._cancel_owed:
            self._cancel_owed = False
            self.listener.cancelled()
        self._show_busy()

    def _start(self, run: Run) -> None:
        self._run = run
        self.listener.working_changed(True)
        if not run.ahead:
            self._show_busy()
            self.listener.started()
        self.engine.start(run)

    # ------------------------------------------------- engine's reports
    def _current(self, run: Run) -> bool:
        return run is self._run and not run.cancel_requested

    def run_progress(self, run: Run, fraction: float, phase: str) -> None:
        if self._current(run) and not run.ahead:
            self.listener.progress(fraction, phase)

    def run_drafted(self, run: Run, draft) -> None:
        if self._current(run) and self._pending is None and not run.ahead:
            self.listener.drafted(draft)

    def run_succeeded(self, run: Run, result) -> None:
        if not (self._current(run) and self._pending is None):
            return
        if run.ahead:
            self.prepared = (run.key, result)
        else:
            self.listener.finished(result)

    def run_failed(self, run: Run, message: str, details: str = "") -> None:
        if not self._current(run):
            return
        if run.ahead:
            run.failure = (message, details)
        else:
            self.listener.failed(message, details)

    def run_ended(self, run: Run) -> None:
        """The engine is done with ``run`` (after its last report)."""
        if run is not self._run:
            return
        self._run = None
        if self._pending is not None:
            # A newer request took over after the cancel: it reports, not the run it replaced.
            self._cancel_owed = False
            nxt, self._pending = self._pending, None
            self._start(nxt)
            self._show_busy()
            return
        self.listener.working_changed(False)
        self._settle_cancel()
        if self._ahead_wanted and not self._request_coming:
            self.timers.start(AHEAD, 0)

    def report(self, run: Run, kind: str, value=None) -> None:
        """An engine's report by name: ``progress`` (fraction, phase), ``draft``, ``done``,
        ``failed`` (message, details) or ``ended``; any other kind is ignored."""
        if kind == "progress":
            self.run_progress(run, *value)
        elif kind == "draft":
            self.run_drafted(run, value)
        elif kind == "done":
            self.run_succeeded(run, value)
        elif kind == "failed":
            self.run_failed(run, *value)
        elif kind == "ended":
            self.run_ended(run)
