"""Live mode holds the window's repaints while the engine computes an edit's result, and then repaints once.

Driven by real mouse events: a guide point of the box sample is dragged with
Live on, and the engine is held (``held_engine``) so that the test decides
how long the run lasts.
"""

from __future__ import annotations

import pytest

from PySide6.QtCore import QEvent, QObject, QPointF, Qt
from PySide6.QtTest import QTest
from PySide6.QtWidgets import QApplication, QWidget

from musclegui.widgets.runs import LIVE_HOLD_MS

from .conftest import activate, flush_posted, open_editing, settle


class PaintCounter(QObject):
    """Counts the paint events that reach the window's widgets (an application-wide filter)."""

    def __init__(self, window):
        super().__init__()
        self.window = window
        self.painted: list[str] = []
        QApplication.instance().installEventFilter(self)

    def eventFilter(self, obj, event):  # noqa: N802
        if event.type() == QEvent.Paint and isinstance(obj, QWidget) and obj.window() is self.window:
            self.painted.append(type(obj).__name__)
        return False

    def close(self):
        QApplication.instance().removeEventFilter(self)


def _live_on(window):
    """Turn Live on (which runs once at once); returns the list the results are appended to."""
    results = []
    window.runner.finished.connect(results.append)
    window.act_live.setChecked(True)
    return results


def _live_and_held(window, box_case, qtbot, held_engine):
    """Guide 1 in editing and Live on, its first run done; the next run waits for the test."""
    guide = open_editing(window, box_case)
    results = _live_on(window)
    held_engine.open()
    qtbot.waitUntil(lambda: len(results) == 1 and not window.runner.busy, timeout=60000)
    settle(window)
    held_engine.gate.clear()
    return guide, results


def _drag(driver, guide, qtbot, before_release=None):
    """A real drag of guide point 3 sideways on the box's top face; ``before_release()`` once the moves are drawn."""
    start = driver.qt_pos(guide.points[3])
    end = driver.qt_pos(guide.points[3] + [1.0, 1.5, 0.0])
    driver.send(QEvent.MouseButtonPress, start)
    for t in (0.5, 1.0):
        driver.send(QEvent.MouseMove, QPointF(round(start.x() + t * (end.x() - start.x())),
                                              round(start.y() + t * (end.y() - start.y()))))
    flush_posted(qtbot)                               # the previews are drawn and on screen
    if before_release is not None:
        before_release()
    driver.send(QEvent.MouseButtonRelease, end)


def test_a_live_edit_repaints_the_window_once_with_its_result(window, driver, box_case, qtbot, held_engine):
    guide, results = _live_and_held(window, box_case, qtbot, held_engine)
    counter = None
    try:
        before = guide.points.copy()

        def count():
            nonlocal counter
            counter = PaintCounter(window)

        _drag(driver, guide, qtbot, count)
        assert (guide.points != before).any(), "the drag moved the point"
        qtbot.waitUntil(lambda: window.runner.busy, timeout=10000)
        flush_posted(qtbot)                           # the repaint the edit asked for has had its turn
        assert counter.painted == [], f"the window repainted while the result was computed: {counter.painted}"
        frames = window.viewer.frames
        held_engine.open()
        qtbot.waitUntil(lambda: len(results) == 2, timeout=60000)
        # One pass paints everything the edit and the result changed, the 3D view's new frame with it.
        qtbot.waitUntil(lambda: "QtInteractor" in counter.painted, timeout=10000)
        assert window.viewer.frames > frames
        assert any(name != "QtInteractor" for name in counter.painted), "the panels repainted too"
    finally:
        if counter is not None:
            counter.close()


def test_a_long_live_run_shows_its_progress_after_the_hold(window, driver, box_case, qtbot, held_engine):
    guide, results = _live_and_held(window, box_case, qtbot, held_engine)
    counter = PaintCounter(window)
    try:
        _drag(driver, guide, qtbot, counter.painted.clear)
        qtbot.waitUntil(lambda: window.runner.busy, timeout=10000)
        # The run does not end, yet the window repaints (the progress bar among them) once the
        # hold of LIVE_HOLD_MS is over: a hold never hides a long run.
        qtbot.waitUntil(lambda: "QProgressBar" in counter.painted, timeout=LIVE_HOLD_MS + 5000)
        assert window.runner.busy and len(results) == 1
    finally:
        counter.close()
        held_engine.open()
    qtbot.waitUntil(lambda: len(results) == 2, timeout=60000)


@pytest.mark.thread_engine
def test_a_failed_live_run_ends_the_hold_at_once(window, driver, box_case, qtbot, monkeypatch):
    from musclegui.core.errors import InputError
    from musclegui.widgets import runner as runner_module

    guide = open_editing(window, box_case)
    results = _live_on(window)
    qtbot.waitUntil(lambda: len(results) == 1 and not window.runner.busy, timeout=60000)
    settle(window)

    def failing(case, params, **_):
        raise InputError("guide fibre 1 does not lie on the muscle")

    monkeypatch.setattr(runner_module, "_decompose", failing)
    with qtbot.waitSignal(window.runner.failed, timeout=60000):
        _drag(driver, guide, qtbot)
    hold = window.viewer._repaints
    assert hold is not None and not hold.active, "the failure ended the hold"
    counter = PaintCounter(window)
    try:
        flush_posted(qtbot)
        assert counter.painted, "the window repainted right after the failure, not after the hold's timeout"
    finally:
        counter.close()


def test_a_cancelled_live_run_ends_the_hold_at_once(window, driver, box_case, qtbot, held_engine):
    guide, results = _live_and_held(window, box_case, qtbot, held_engine)
    _drag(driver, guide, qtbot)
    qtbot.waitUntil(lambda: window.runner.busy, timeout=10000)
    hold = window.viewer._repaints
    assert hold.active
    counter = PaintCounter(window)
    try:
        with qtbot.waitSignal(window.runner.cancelled, timeout=10000):
            QTest.mouseClick(window.cancel_button, Qt.LeftButton)   # enabled, though not yet repainted so
        assert not hold.active, "the cancel ended the hold"
        flush_posted(qtbot)
        assert "QProgressBar" in counter.painted, "the bar says 'cancelled' at once, not after the hold's timeout"
        assert window.progress.format() == "cancelled"
    finally:
        counter.close()
    assert len(results) == 1


def test_a_burst_of_edits_faster_than_the_engine_still_repaints(window, driver, box_case, qtbot, held_engine):
    # Ctrl+Z and Ctrl+Shift+Z held down: every edit cancels the run before and holds the window
    # anew. A hold under way is not extended, so the window and the 3D view still draw.
    guide, results = _live_and_held(window, box_case, qtbot, held_engine)
    _drag(driver, guide, qtbot)                        # something to undo and redo
    qtbot.waitUntil(lambda: window.runner.busy, timeout=10000)
    activate(window, qtbot)
    counter = PaintCounter(window)
    frames = window.viewer.frames
    presses = []

    def edit_and_look():
        undo = len(presses) % 2 == 0
        QTest.keyClick(window.viewer.widget, Qt.Key_Z,
                       Qt.ControlModifier if undo else Qt.ControlModifier | Qt.ShiftModifier)
        presses.append(undo)
        return "QtInteractor" in counter.painted and window.viewer.frames > frames

    try:
        qtbot.waitUntil(edit_and_look, timeout=LIVE_HOLD_MS + 5000)
        assert len(presses) > 3 and len(results) == 1, "edits kept coming and no run could finish"
    finally:
        counter.close()
        held_engine.open()
