"""Progress and cancellation inside the long stages of a decomposition.

:func:`musclegui.core.decompose` takes two plain callables, ``progress`` and
``cancel``. The long loops of the stages (the matching rounds and the
auction, the split bisection, the cuts) need both at a finer grain than the
phases, so the pipeline hands each stage a :class:`Progress` that covers the
stage's share of the bar. A stage calls it with its own fraction in [0, 1]
(or with nothing, just to poll cancel) and can hand a part of its share to a
helper with :meth:`Progress.sub`.
"""

from __future__ import annotations

import time
from typing import Callable

from .errors import CancelledError

#: Fewest seconds between two progress reports inside a phase; the GUI repaints on each.
REPORT_INTERVAL = 0.05


class _Bar:
    """What the sub-ranges of one run share: the callbacks, the last value shown, its time."""

    def __init__(self, report, cancel, interval):
        self.report, self.cancel, self.interval = report, cancel, interval
        self.value = 0.0
        self.time = -float("inf")


class Progress:
    """A share [lo, hi] of the progress bar, with the run's cancel poll.

    Parameters
    ----------
    report : callable, optional
        ``report(fraction, phase)`` with the fraction of the whole run.
    cancel : callable, optional
        Polled on every call; returning True raises :class:`CancelledError`.
    lo, hi : float
        The share of the whole bar this object covers.
    phase : str
        Phase name passed to ``report`` and named in the cancel message.
    interval : float, optional
        Fewest seconds between two reports; :data:`REPORT_INTERVAL` by default.

    Notes
    -----
    Reported fractions never go down: a stage that cannot know its total in
    advance (the matching stops when a round no longer helps) may move
    forward unevenly, but the bar never flips back.
    """

    def __init__(self, report: Callable[[float, str], None] | None = None,
                 cancel: Callable[[], bool] | None = None, lo: float = 0.0, hi: float = 1.0,
                 phase: str = "", interval: float | None = None, _bar: _Bar | None = None):
        if _bar is None:
            _bar = _Bar(report, cancel, REPORT_INTERVAL if interval is None else interval)
        self._bar = _bar
        self.lo, self.hi, self.phase = float(lo), float(hi), phase

    def check(self) -> None:
        """Raise :class:`CancelledError` when ``cancel()`` says so."""
        cancel = self._bar.cancel
        if cancel is not None and cancel():
            where = f" during {self.phase}" if self.phase else ""
            raise CancelledError(f"decomposition cancelled{where}")

    def __call__(self, fraction: float | None = None, force: bool = False) -> None:
        """Poll cancel, then report ``fraction`` of this share (None reports nothing)."""
        self.check()
        bar = self._bar
        if fraction is None or bar.report is None:
            return
        value = self.lo + min(max(float(fraction), 0.0), 1.0) * (self.hi - self.lo)
        if value <= bar.value and not force:
            return
        now = time.perf_counter()
        if not force and now - bar.time < bar.interval:
            return
        bar.value, bar.time = max(value, bar.value), now
        bar.report(bar.value, self.phase)

    def sub(self, lo: float, hi: float, phase: str | None = None) -> "Progress":
        """The part [lo, hi] of this share (fractions of it), for a helper."""
        span = self.hi - self.lo
        return Progress(lo=self.lo + lo * span, hi=self.lo + hi * span,
                        phase=self.phase if phase is None else phase, _bar=self._bar)

    def steps(self, n: int) -> "list[Progress]":
        """This share cut into ``n`` equal parts."""
        n = max(int(n), 1)
        return [self.sub(k / n, (k + 1) / n) for k in range(n)]


def polling(progress: "Progress | Callable[[], bool] | None") -> Progress:
    """A :class:`Progress` from what a stage was given: a Progress, a bare cancel callable or None."""
    if isinstance(progress, Progress):
        return progress
    return Progress(cancel=progress)


class PhaseClock:
    """A run's phases: their cumulative times, their ends on the bar, and the cancel poll between them.

    Parameters
    ----------
    shares : dict of str to float
        Each phase's end on the bar (fractions of the whole run, in order).
    report : callable, optional
        ``report(fraction, phase)``.
    cancel : callable, optional
        Returns True to stop; polled at every phase's end and inside its loops.

    Attributes
    ----------
    timings : dict of str to float
        Phase name to milliseconds since the clock was made, at the phase's end.
    """

    def __init__(self, shares: dict[str, float], report: Callable[[float, str], None] | None = None,
                 cancel: Callable[[], bool] | None = None):
        self.shares, self.report, self.cancel = dict(shares), report, cancel
        self.timings: dict[str, float] = {}
        self._start = time.perf_counter()

    def check(self, where: str) -> None:
        """Raise :class:`CancelledError` when ``cancel()`` says so."""
        if self.cancel is not None and self.cancel():
            raise CancelledError(f"decomposition cancelled during {where}")

    def mark(self, phase: str) -> None:
        """The end of ``phase``: its time, its place on the bar, and a cancel poll."""
        self.timings[phase] = (time.perf_counter() - self._start) * 1e3
        if self.report is not None:
            self.report(self.shares[phase], phase)
        self.check(phase)

    def within(self, phase: str) -> Progress:
        """The share of the bar from the previous phase's end to this one's, for the phase's own loops."""
        lo = max([v for v in self.shares.values() if v < self.shares[phase]], default=0.0)
        return Progress(self.report, self.cancel, lo, self.shares[phase], phase)
