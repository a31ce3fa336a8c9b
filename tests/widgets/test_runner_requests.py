"""Runner.request with no delay, and how often a run's progress reaches the window."""

from __future__ import annotations

import time

from PySide6.QtCore import QCoreApplication, QEvent, QObject, QTimer

from musclegui.widgets import runner as runner_module
from musclegui.widgets.runner import Runner


class _Engine:
    """A stand-in engine: records its inputs, reports ``reports`` times over ``seconds``, returns its input."""

    def __init__(self, reports=0, seconds=0.0):
        self.inputs, self.reports, self.seconds = [], reports, seconds

    def __call__(self, case, params, progress=None, cancel=None, cache=None):
        self.inputs.append(case)
        for k in range(self.reports):
            time.sleep(self.seconds / max(self.reports, 1))
            if progress is not None:
                progress((k + 1) / self.reports, f"phase {k % 9}")
        return case


class _Poster(QObject):
    """Records when a normal-priority event posted to it is taken (a widget's repaint stands for it)."""

    def __init__(self, log):
        super().__init__()
        self.log = log

    def event(self, event):
        if event.type() == QEvent.User:
            self.log.append("repaint")
            return True
        return super().event(event)


def test_a_no_delay_request_runs_before_posted_repaints_and_merges_one_calls_edits(qtbot, monkeypatch):
    engine = _Engine()
    monkeypatch.setattr(runner_module, "_decompose", engine)
    made = []

    def make_input():
        made.append(len(made))
        return f"input {len(made)}", None

    runner = Runner(make_input, debounce_ms=400)
    log = []
    poster = _Poster(log)
    runner.started.connect(lambda: log.append("started"))
    # One call that edits three times (a macro), after posting the repaint its first edit caused.
    QCoreApplication.postEvent(poster, QEvent(QEvent.User))
    for _ in range(3):
        runner.request(0)
    assert made == [], "the run waits until the call that edited has returned"
    qtbot.waitUntil(lambda: len(engine.inputs) == 1, timeout=5000)
    qtbot.wait(50)
    assert log[:2] == ["started", "repaint"], "the run starts before the repaints already posted"
    assert made == [0] and engine.inputs == ["input 1"], "three edits of one call, one run"
    runner.shutdown()


def test_cancel_drops_a_no_delay_request_not_yet_taken(qtbot, monkeypatch):
    engine = _Engine()
    monkeypatch.setattr(runner_module, "_decompose", engine)
    runner = Runner(lambda: ("input", None), debounce_ms=400)
    runner.request(0)
    runner.cancel()
    qtbot.wait(100)
    assert engine.inputs == [] and not runner.busy
    runner.shutdown()


def test_progress_reaches_the_window_at_most_every_interval_and_the_first_at_once(qtbot, monkeypatch):
    engine = _Engine(reports=60, seconds=0.6)     # a report every 10 ms, as the phase ends of a live run
    monkeypatch.setattr(runner_module, "_decompose", engine)
    runner = Runner(lambda: ("input", None), debounce_ms=400)
    times = []
    runner.progress.connect(lambda f, p: times.append(time.perf_counter()))
    t0 = time.perf_counter()
    with qtbot.waitSignal(runner.finished, timeout=10000):
        runner.run_now()
    interval = runner_module.PROGRESS_INTERVAL
    assert times and times[0] - t0 < 0.1, "the first report shows at once"
    assert 3 <= len(times) <= 0.6 / interval + 2, f"{len(times)} reports for 60 over 0.6 s"
    gaps = [b - a for a, b in zip(times, times[1:])]
    assert max(gaps) < 0.5, "the bar still moves at least every 0.5 s"
    runner.shutdown()
