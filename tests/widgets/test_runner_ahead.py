"""Runner.prepare: a run ahead is silent, is served only to an identical request, and never outlives a cancel."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from musclegui.core import Parameters, load_case
from musclegui.widgets.runner import Runner

SAMPLES = Path(__file__).resolve().parents[2] / "resources" / "samples"


class _Input:
    """The runner's input source: a case whose guides a test can move."""

    def __init__(self):
        self.case = load_case(SAMPLES / "box")
        self.params = Parameters()

    def __call__(self):
        c = self.case
        copy = type(c)(muscle=c.muscle.copy(), guides=[g.copy() for g in c.guides], areas=list(c.areas),
                       folder=c.folder, space=c.space, muscle_path=c.muscle_path,
                       guide_paths=list(c.guide_paths), notices=list(c.notices))
        return copy, self.params

    def move(self, dy):
        self.case.guides[1] = self.case.guides[1].copy()
        self.case.guides[1][len(self.case.guides[1]) // 2, 1] += dy


@pytest.fixture
def runner(qtbot):
    source = _Input()
    r = Runner(source, debounce_ms=400, make_ahead_input=source)
    r.source = source
    r.events = []
    for name in ("started", "finished", "failed", "cancelled", "busyChanged", "progress"):
        getattr(r, name).connect(lambda *a, n=name: r.events.append(n))
    yield r
    r.shutdown()


def test_a_run_ahead_is_silent_and_served_to_the_same_input(runner, qtbot):
    runner.prepare(0)
    qtbot.waitUntil(lambda: runner.prepared is not None, timeout=30000)
    assert runner.events == [] and not runner.busy
    kept = runner.prepared[1]
    with qtbot.waitSignal(runner.finished, timeout=5000) as got:
        runner.request(5)
    assert got.args[0] is kept and runner.served_ahead == 1
    assert runner.prepared is None            # served once
    assert runner.events[:2] == ["started", "finished"]


def test_a_changed_input_gets_its_own_run(runner, qtbot):
    runner.prepare(0)
    qtbot.waitUntil(lambda: runner.prepared is not None, timeout=30000)
    kept = runner.prepared[1]
    runner.source.move(0.5)
    with qtbot.waitSignal(runner.finished, timeout=30000) as got:
        runner.request(5)
    dec = got.args[0]
    assert dec is not kept and runner.served_ahead == 0
    moved = runner.source.case.guides[1]
    assert np.allclose(dec.checked_case.guides[1], moved)
    assert not np.allclose(kept.checked_case.guides[1], moved)


def test_cancel_drops_the_run_ahead_and_its_result(runner, qtbot):
    runner.prepare(0)
    qtbot.waitUntil(lambda: runner.prepared is not None, timeout=30000)
    runner.cancel()
    assert runner.prepared is None
    with qtbot.waitSignal(runner.finished, timeout=30000):
        runner.request(5)
    assert runner.served_ahead == 0
    assert "cancelled" not in runner.events   # a run ahead's end is never announced


def test_a_failing_run_ahead_says_nothing_and_the_request_reports_it(runner, qtbot):
    runner.source.case.guides = [runner.source.case.guides[0][:1]]   # one guide of one point: no run
    working = []
    runner.workingChanged.connect(working.append)
    runner.prepare(0)
    qtbot.waitUntil(lambda: working == [True, False], timeout=30000)
    assert runner.events == [] and runner.prepared is None
    with qtbot.waitSignal(runner.failed, timeout=30000):
        runner.request(5)


def test_prepare_does_nothing_while_a_request_waits(runner, qtbot):
    runner.request(300)                       # a parameter edit's debounce is running
    runner.prepare(0)
    with qtbot.waitSignal(runner.finished, timeout=30000):
        pass
    assert runner.served_ahead == 0 and runner.prepared is None


def _busy_record(runner):
    shown = []
    runner.busyChanged.connect(shown.append)
    return shown


def test_cancel_of_a_request_waiting_behind_a_run_ahead_is_announced(runner, qtbot, held_engine):
    # The request arrived while a run ahead of another input was computing: it waits for that run
    # to stop, and the window shows it busy. A cancel then must say so and end the busy state,
    # though the run that is still stopping was never shown (CI saw the window wait for it in vain).
    shown = _busy_record(runner)
    working = []
    runner.workingChanged.connect(working.append)
    runner.prepare(0)
    qtbot.waitUntil(lambda: working == [True], timeout=30000)    # the run ahead, held at its first report
    runner.source.move(0.5)
    runner.request(5)
    qtbot.waitUntil(lambda: runner.busy, timeout=5000)
    assert shown == [True] and "started" not in runner.events
    with qtbot.waitSignal(runner.cancelled, timeout=2000):
        runner.cancel()
    assert shown == [True, False] and not runner.busy
    held_engine.open()
    qtbot.waitUntil(lambda: working == [True, False], timeout=30000)
    assert runner.events.count("cancelled") == 1 and "finished" not in runner.events
    assert shown == [True, False]


@pytest.mark.thread_engine
def test_a_cancelled_run_that_ends_anyway_is_announced_as_cancelled(runner, qtbot, monkeypatch):
    # The cancel came after the engine's last check: the run still returns its result. The
    # window was told 'cancelled' and shows nothing of it, so the runner must say 'cancelled'.
    import threading

    from musclegui.widgets import runner as runner_module

    gate = threading.Event()
    real = runner_module._decompose

    def deaf(case, params, progress=None, cancel=None, **engine):
        gate.wait(30)
        return real(case, params, **engine)            # never asks whether it was cancelled

    monkeypatch.setattr(runner_module, "_decompose", deaf)
    shown = _busy_record(runner)
    runner.run_now()
    assert runner.busy and shown == [True]
    runner.cancel()
    with qtbot.waitSignal(runner.cancelled, timeout=30000):
        gate.set()
    qtbot.waitUntil(lambda: shown == [True, False], timeout=5000)
    assert "finished" not in runner.events and runner.events.count("cancelled") == 1
