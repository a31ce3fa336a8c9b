"""Runner.request with no delay: before the repaints posted, and one run for one call's edits."""

from __future__ import annotations

import pytest

from musclegui.widgets import runner as runner_module
from musclegui.widgets.runner import Runner

from .conftest import PostedMarker, flush_posted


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


@pytest.mark.thread_engine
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


@pytest.mark.thread_engine
def test_cancel_drops_a_no_delay_request_not_yet_taken(qtbot, monkeypatch):
    engine = _Engine()
    monkeypatch.setattr(runner_module, "_decompose", engine)
    runner = Runner(lambda: ("input", None), debounce_ms=400)
    runner.request(0)
    runner.cancel()
    flush_posted(qtbot)         # the request's event came before the marker: it has been taken
    assert engine.inputs == [] and not runner.busy
    runner.shutdown()
