"""The live scheduler's policy, with a fake clock and a fake engine: no Qt, no waiting, no engine."""

from __future__ import annotations

import pytest

from musclegui.core.errors import InputError
from musclegui.logic.live import AHEAD, DEBOUNCE, Listener, LiveScheduler


class FakeTimers:
    """Single-shot timers on a clock that only :meth:`advance` moves; 'soon' runs at :meth:`flush`."""

    def __init__(self):
        self.now = 0
        self.due: dict[str, int] = {}
        self.soon_posted = 0
        self.scheduler = None

    def start(self, name, ms):
        self.due[name] = self.now + int(ms)

    def stop(self, name):
        self.due.pop(name, None)

    def active(self, name):
        return name in self.due

    def post_soon(self):
        self.soon_posted += 1

    def flush(self):
        """The event loop takes what was posted (the caller's call has returned)."""
        while self.soon_posted:
            self.soon_posted -= 1
            self.scheduler.soon()

    def advance(self, ms):
        end = self.now + ms
        while True:
            fired = [(t, n) for n, t in self.due.items() if t <= end]
            if not fired:
                break
            t, name = min(fired)
            self.now = t
            del self.due[name]
            self.scheduler.timer_fired(name)
        self.now = end


class FakeEngine:
    """Records runs; the test finishes them."""

    def __init__(self):
        self.started, self.cancelled = [], []
        self.scheduler = None

    def start(self, run):
        self.started.append(run)

    def cancel(self, run):
        self.cancelled.append(run)

    def succeed(self, run, result="result"):
        self.scheduler.run_succeeded(run, result)
        self.scheduler.run_ended(run)

    def end(self, run):
        self.scheduler.run_ended(run)


class Recorder(Listener):
    def __init__(self):
        self.events = []

    def started(self):
        self.events.append("started")

    def progress(self, fraction, phase):
        self.events.append(("progress", fraction))

    def drafted(self, draft):
        self.events.append(("drafted", draft))

    def finished(self, result):
        self.events.append(("finished", result))

    def failed(self, message, details):
        self.events.append(("failed", message))

    def cancelled(self):
        self.events.append("cancelled")

    def busy_changed(self, busy):
        self.events.append(("busy", busy))


class Scene:
    """What make_input copies: a value the test edits."""

    def __init__(self):
        self.value, self.error = 0, None

    def make_input(self):
        if self.error:
            raise InputError(self.error)
        return self.value, "params"


@pytest.fixture
def live():
    scene, timers, engine, rec = Scene(), FakeTimers(), FakeEngine(), Recorder()
    s = LiveScheduler(scene.make_input, engine, timers, rec, debounce_ms=400,
                      make_ahead_input=scene.make_input, key_of=lambda case, params: (case, params))
    timers.scheduler = engine.scheduler = s
    s.scene, s.timers_, s.engine_, s.rec = scene, timers, engine, rec
    return s


def test_requests_within_the_debounce_merge_into_one_run_after_the_last(live):
    for _ in range(3):
        live.request()
        live.timers_.advance(300)
    assert live.engine_.started == []
    live.timers_.advance(100)
    assert len(live.engine_.started) == 1
    assert live.rec.events == [("busy", True), "started"]


def test_requests_with_no_delay_in_one_call_make_one_run_when_the_call_returns(live):
    live.request(0)
    live.request(0)
    assert live.engine_.started == [] and live.timers_.soon_posted == 1
    live.timers_.flush()
    assert len(live.engine_.started) == 1


def test_a_newer_request_supersedes_the_run_going_and_starts_when_it_has_ended(live):
    live.run_now()
    old = live.engine_.started[0]
    live.scene.value = 1
    live.run_now()
    assert live.engine_.cancelled == [old] and len(live.engine_.started) == 1, "waits for the old run"
    live.engine_.succeed(old, "old result")           # it ended anyway: its result is not shown
    assert len(live.engine_.started) == 2 and live.engine_.started[1].case == 1
    live.engine_.succeed(live.engine_.started[1], "new result")
    finished = [e for e in live.rec.events if isinstance(e, tuple) and e[0] == "finished"]
    assert finished == [("finished", "new result")]
    assert live.rec.events[-1] == ("busy", False) and "cancelled" not in live.rec.events


def test_a_run_ahead_is_silent_and_serves_a_request_with_the_same_input(live):
    live.prepare(40)
    live.timers_.advance(39)
    assert live.engine_.started == []
    live.timers_.advance(1)
    ahead = live.engine_.started[0]
    assert ahead.ahead and live.rec.events == [] and not live.busy
    live.engine_.succeed(ahead, "ahead result")
    assert live.prepared == ((0, "params"), "ahead result") and live.rec.events == []
    live.request(5)
    assert live.rec.events == ["started", ("finished", "ahead result")]
    assert len(live.engine_.started) == 1 and live.served_ahead == 1 and live.prepared is None


def test_a_run_ahead_still_going_is_adopted_by_a_request_with_its_input(live):
    live.prepare(0)
    live.timers_.advance(0)
    ahead = live.engine_.started[0]
    live.request(5)
    assert not ahead.ahead and live.busy and live.served_ahead == 1
    live.engine_.scheduler.run_progress(ahead, 0.5, "volume")
    live.engine_.succeed(ahead, "adopted")
    assert live.rec.events == [("busy", True), "started", ("progress", 0.5), ("finished", "adopted"),
                               ("busy", False)]
    assert len(live.engine_.started) == 1


def test_a_run_ahead_that_failed_before_the_request_came_reports_its_failure_to_it(live):
    live.prepare(0)
    live.timers_.advance(0)
    ahead = live.engine_.started[0]
    live.engine_.scheduler.run_failed(ahead, "guide fibre 1 does not lie on the muscle")
    assert live.rec.events == []                 # silent while nobody asked
    live.request(5)                              # came before the engine's "ended"
    live.engine_.end(ahead)
    assert live.rec.events == [("busy", True), "started", ("failed", "guide fibre 1 does not lie on the muscle"),
                               ("busy", False)]
    assert len(live.engine_.started) == 1


def test_a_request_with_another_input_drops_the_run_ahead(live):
    live.prepare(0)
    live.timers_.advance(0)
    ahead = live.engine_.started[0]
    live.scene.value = 7                    # released somewhere else than it rested
    live.request(5)
    assert live.engine_.cancelled == [ahead] and live.served_ahead == 0
    live.engine_.succeed(ahead, "stale")
    new = live.engine_.started[1]
    assert new.case == 7 and not new.ahead
    live.engine_.succeed(new, "fresh")
    assert ("finished", "stale") not in live.rec.events and ("finished", "fresh") in live.rec.events


def test_cancel_of_a_visible_run_is_announced_once_it_has_ended_even_with_a_result(live):
    live.run_now()
    run = live.engine_.started[0]
    live.cancel()
    assert live.engine_.cancelled == [run] and live.busy
    live.engine_.succeed(run, "too late")    # the cancel came after the engine's last check
    assert live.rec.events == [("busy", True), "started", "cancelled", ("busy", False)]


def test_cancel_of_a_request_waiting_behind_a_run_ahead_is_announced_at_once(live):
    live.prepare(0)
    live.timers_.advance(0)
    ahead = live.engine_.started[0]
    live.scene.value = 3
    live.request(5)                          # waits for the run ahead to stop
    assert live.busy and live.rec.events == [("busy", True)]
    live.cancel()
    assert live.rec.events == [("busy", True), "cancelled", ("busy", False)]
    live.engine_.end(ahead)
    assert len(live.engine_.started) == 1 and live.rec.events.count("cancelled") == 1


def test_an_input_error_is_reported_and_starts_nothing(live):
    live.scene.error = "there is no muscle to decompose"
    live.run_now()
    assert live.rec.events == [("failed", "there is no muscle to decompose")] and live.engine_.started == []


def test_a_pause_during_a_requested_run_runs_ahead_after_it(live):
    live.run_now()
    run = live.engine_.started[0]
    live.prepare(0)
    live.timers_.advance(0)
    assert len(live.engine_.started) == 1, "a requested run is not cancelled for a run ahead"
    live.scene.value = 2
    live.engine_.succeed(run)
    assert live.timers_.active(AHEAD)
    live.timers_.advance(0)
    assert live.engine_.started[1].ahead and live.engine_.started[1].case == 2


def test_a_parameter_edits_debounce_keeps_a_pause_from_running_ahead(live):
    live.request(300)
    live.prepare(0)
    live.timers_.advance(0)
    assert live.engine_.started == [] and live.timers_.active(DEBOUNCE)
    live.timers_.advance(300)
    assert len(live.engine_.started) == 1 and not live.engine_.started[0].ahead


def test_a_draft_of_a_superseded_run_is_not_shown(live):
    live.run_now()
    first = live.engine_.started[0]
    live.engine_.scheduler.run_drafted(first, "draft 1")
    live.scene.value = 1
    live.run_now()
    live.engine_.scheduler.run_drafted(first, "late draft")
    assert [e for e in live.rec.events if isinstance(e, tuple) and e[0] == "drafted"] == [("drafted", "draft 1")]
