"""Cancelling a run from the window: Cancel is offered only while a run goes on, says "cancelled" at once
with no stale progress after it, and ends with no result even inside the last phase."""

from __future__ import annotations

import time

import pytest
from PySide6.QtCore import Qt

from .conftest import open_from_above
from musclegui.widgets import runner as runner_module


def test_cancel_is_offered_only_while_a_run_goes_on(window, box_case, qtbot, held_engine):
    open_from_above(window, box_case)
    assert not window.act_cancel.isEnabled() and not window.cancel_button.isEnabled()
    window.runs.run()
    qtbot.waitUntil(lambda: window.runner.busy and window.cancel_button.isEnabled(), timeout=10000)
    assert window.act_cancel.isEnabled()
    held_engine.open()
    qtbot.waitUntil(lambda: not window.runner.busy and window.scene.result is not None, timeout=30000)
    assert not window.act_cancel.isEnabled() and not window.cancel_button.isEnabled()
    # A request that a finished run ahead answers starts and ends at once, with no busy signal
    # (the runner's _serve_ahead): nothing runs afterwards, so Cancel stays off.
    dec = window.scene.result.decomposition
    window.runner.started.emit()
    window.runner.finished.emit(dec)
    assert not window.runner.busy
    assert not window.act_cancel.isEnabled() and not window.cancel_button.isEnabled()


def test_cancel_shows_cancelled_at_once_and_no_stale_progress_after(window, box_case, qtbot, monkeypatch,
                                                                   held_engine):
    assert window.files.open_case_folder(box_case)
    # An engine that keeps reporting after the click and only then stops (a long phase): the late
    # reports must not bring the bar back.
    held_engine.late_reports = 40
    shown = []
    original = window.progress.setFormat
    monkeypatch.setattr(window.progress, "setFormat", lambda text: (shown.append(text), original(text)))
    qtbot.mouseClick(window.cancel_button, Qt.LeftButton)  # disabled: nothing to cancel
    window.runs.run()
    qtbot.waitUntil(lambda: "%" in window.progress.format(), timeout=20000)
    assert window.cancel_button.isEnabled()
    clicked = len(shown)
    t0 = time.monotonic()
    qtbot.mouseClick(window.cancel_button, Qt.LeftButton)
    qtbot.waitUntil(lambda: "cancel" in window.progress.format(), timeout=300)
    assert time.monotonic() - t0 < 0.3
    qtbot.waitUntil(lambda: not window.runner.busy, timeout=30000)
    after = shown[clicked:]
    assert after and not any("%" in text for text in after), after
    assert window.progress.format() == "cancelled"
    assert window.scene.result is None
    # A new run after the cancel shows its progress again.
    monkeypatch.setattr(runner_module, "_decompose", held_engine.real)
    with qtbot.waitSignal(window.runner.finished, timeout=60000):
        window.runs.run()
    qtbot.waitUntil(lambda: window.progress.format().startswith("done"), timeout=5000)


@pytest.mark.thread_engine
def test_cancel_in_the_trust_checks_ends_as_cancelled_with_no_result(window, qtbot, monkeypatch, box_sample):
    import threading

    from musclegui.widgets import runner as runner_module

    real = runner_module._decompose
    reached = threading.Event()

    def held_in_checks(case, params, progress=None, cancel=None, **engine):
        # The run waits inside its last phase, the trust checks, until it is cancelled.
        def report(fraction, phase):
            if progress:
                progress(fraction, phase)
            if phase == "quality" and cancel is not None:
                reached.set()
                while not cancel():
                    threading.Event().wait(0.005)
        return real(case, params, progress=report, cancel=cancel, **engine)

    monkeypatch.setattr(runner_module, "_decompose", held_in_checks)
    open_from_above(window, box_sample)
    window.runs.run()
    qtbot.waitUntil(reached.is_set, timeout=30000)
    assert window.cancel_button.isEnabled()
    window.runs.cancel_run()
    qtbot.waitUntil(lambda: not window.runner.busy, timeout=30000)
    assert window.progress.format() == "cancelled"
    assert window.scene.result is None
    assert not window.cancel_button.isEnabled()
