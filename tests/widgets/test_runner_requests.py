"""Runner.request with no delay, and how often a run's progress reaches the window."""

from __future__ import annotations

import numpy as np

from musclegui.widgets import runner as runner_module
from musclegui.widgets.runner import Runner

from .conftest import PostedMarker, flush_posted


class _Clock:
    """The runner's ``time`` module, with a clock the stand-in engine moves: no test waits real time."""

    def __init__(self):
        self.now = 0.0

    def perf_counter(self) -> float:
        return self.now


class _Engine:
    """A stand-in engine: records its inputs, reports ``reports`` times ``step`` seconds apart, returns its input."""

    def __init__(self, reports=0, step=0.0, clock=None):
        self.inputs, self.reports, self.step, self.clock = [], reports, step, clock

    def __call__(self, case, params, progress=None, cancel=None, cache=None, on_fibres=None):
        self.inputs.append(case)
        for k in range(self.reports):
            if self.clock is not None:
                self.clock.now += self.step
            if progress is not None:
                progress((k + 1) / self.reports, f"phase {k % 9}")
        return case


def test_a_no_delay_request_runs_before_posted_repaints_and_merges_one_calls_edits(qtbot, monkeypatch):
    engine = _Engine()
    monkeypatch.setattr(runner_module, "_decompose", engine)
    made = []

    def make_input():
        made.append(len(made))
        return f"input {len(made)}", None

    runner = Runner(make_input, debounce_ms=400)
    log = []
    repaint = PostedMarker(lambda: log.append("repaint"))   # a widget's repaint stands for it
    runner.started.connect(lambda: log.append("started"))
    # One call that edits three times (a macro), after posting the repaint its first edit caused.
    repaint.post()
    for _ in range(3):
        runner.request(0)
    assert made == [], "the run waits until the call that edited has returned"
    qtbot.waitUntil(lambda: "repaint" in log and len(engine.inputs) == 1 and not runner.busy, timeout=5000)
    flush_posted(qtbot)         # whatever the run posted (its result) is in too
    assert log[:2] == ["started", "repaint"], "the run starts before the repaints already posted"
    assert made == [0] and engine.inputs == ["input 1"], "three edits of one call, one run"
    runner.shutdown()


def test_cancel_drops_a_no_delay_request_not_yet_taken(qtbot, monkeypatch):
    engine = _Engine()
    monkeypatch.setattr(runner_module, "_decompose", engine)
    runner = Runner(lambda: ("input", None), debounce_ms=400)
    runner.request(0)
    runner.cancel()
    flush_posted(qtbot)         # the request's event came before the marker: it has been taken
    assert engine.inputs == [] and not runner.busy
    runner.shutdown()


def test_progress_reaches_the_window_at_most_every_interval_and_the_first_at_once(qtbot, monkeypatch):
    clock = _Clock()
    monkeypatch.setattr(runner_module, "time", clock)
    engine = _Engine(reports=60, step=0.01, clock=clock)   # a report every 10 ms, as a live run's phase ends
    monkeypatch.setattr(runner_module, "_decompose", engine)
    runner = Runner(lambda: ("input", None), debounce_ms=400)
    fractions = []
    runner.progress.connect(lambda f, p: fractions.append(f))
    with qtbot.waitSignal(runner.finished, timeout=10000):
        runner.run_now()
    flush_posted(qtbot)
    interval, step = runner_module.PROGRESS_INTERVAL, engine.step
    shown = np.rint(np.asarray(fractions) * engine.reports) * step   # the engine's clock at each report shown
    assert len(shown) and np.isclose(shown[0], step), "the first report shows at once"
    assert 0.6 / (interval + step) <= len(shown) <= 0.6 / interval + 1, f"{len(shown)} reports for 60 over 0.6 s"
    gaps = np.diff(shown)
    assert gaps.min() >= interval - 1e-9, "never two within the interval"
    assert gaps.max() <= interval + step + 1e-9 < 0.5, "the bar moves at least every 0.5 s"
    runner.shutdown()
