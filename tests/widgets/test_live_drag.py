"""Live mode runs ahead while a guide point is dragged, and shows that result only for the released input.

Driven by real mouse events on the 3D view (press on a point's handle, moves,
a rest, a release), as a user drags a guide point.
"""

from __future__ import annotations

import pytest

import numpy as np
from PySide6.QtCore import QEvent, QPointF, Qt
from PySide6.QtGui import QMouseEvent
from PySide6.QtWidgets import QApplication

from musclegui.core.cache import case_key

from .conftest import live_on, open_editing, open_from_above, settle

TOP = 10.0  # z of the box muscle's top face


def _move(driver, pos: QPointF):
    widget = driver.widget
    glob = QPointF(widget.mapToGlobal(pos.toPoint()))
    QApplication.sendEvent(widget, QMouseEvent(QEvent.MouseMove, pos, glob, Qt.NoButton, Qt.LeftButton,
                                               Qt.NoModifier))
    QApplication.processEvents()


def _gate_engine(monkeypatch, hears_cancel: bool):
    """The runner's engine waits on the worker thread until the test sets the returned event.

    With ``hears_cancel`` a cancelled run stops waiting. Returns the event and a dict
    counting the runs started (``calls``).
    """
    import threading
    import time

    from musclegui.widgets import runner as runner_module

    opened = threading.Event()
    gate = {"calls": 0}
    real = runner_module._decompose

    def gated(*args, **kwargs):
        gate["calls"] += 1
        cancel = kwargs.get("cancel") if hears_cancel else None
        deadline = time.monotonic() + 60        # a failed test must not leave the worker waiting
        while not opened.wait(0.005) and time.monotonic() < deadline:
            if cancel is not None and cancel():
                break
        return real(*args, **kwargs)

    monkeypatch.setattr(runner_module, "_decompose", gated)
    return opened, gate


def _result_guide(dec, index):
    return np.asarray(dec.checked_case.guides[index])


def test_a_rested_drag_is_computed_ahead_and_shown_on_release(window, driver, box_case, qtbot):
    guide = open_editing(window, box_case)
    results = live_on(window, qtbot)
    started = []
    window.runner.started.connect(lambda: started.append(True))
    served = window.runner.served_ahead
    smoothing = [r.GetUseFXAA() for r in window.viewer.plotter.ren_win.GetRenderers()]
    start = driver.qt_pos(guide.points[3])
    end = driver.qt_pos(guide.points[3] + [1.5, 2.0, 0.0])
    driver.send(QEvent.MouseButtonPress, start)
    for t in (0.3, 0.6, 1.0):
        _move(driver, QPointF(round(start.x() + t * (end.x() - start.x())), round(start.y() + t * (end.y() - start.y()))))
    # The mouse rests: the run ahead for where it rests starts and finishes, unseen. (A run ahead of
    # an earlier move may have finished first on a slow machine, if the moves came 40 ms apart: it
    # is for another input, and waiting for any prepared result would release too early.)
    here = case_key(*window.session.make_input())
    qtbot.waitUntil(lambda: window.runner.prepared is not None and window.runner.prepared[0] == here,
                    timeout=60000)
    assert len(results) == 1 and not started, "a run ahead must not show or announce anything"
    rested = guide.points.copy()
    driver.send(QEvent.MouseButtonRelease, end)
    qtbot.waitUntil(lambda: len(results) == 2, timeout=60000)
    assert window.runner.served_ahead == served + 1
    dec = results[-1]
    # The result shown is the one for the released points, and it is what the scene shows now.
    assert np.array_equal(guide.points, rested)
    assert np.array_equal(_result_guide(dec, 1), guide.points)
    assert window.scene.result.decomposition is dec
    assert not window.scene.result.stale
    # Drawn at once as a quick frame (no FXAA), then smoothed: FXAA is on again for every later frame.
    frames = window.viewer.frames
    qtbot.waitUntil(lambda: not window.viewer.quick_frame, timeout=10000)
    assert window.viewer.frames > frames
    assert [r.GetUseFXAA() for r in window.viewer.plotter.ren_win.GetRenderers()] == smoothing
    assert window.viewer.plotter.renderer.GetUseFXAA()
    # The same input run from scratch gives the same fibres: nothing stale was served.
    again = window.runner.run_sync()
    assert len(again.fibres) == len(dec.fibres)
    assert all(np.array_equal(a, b) for a, b in zip(again.fibres, dec.fibres))


def test_a_release_elsewhere_than_the_rest_never_shows_the_run_ahead(window, driver, box_case, qtbot):
    guide = open_editing(window, box_case)
    results = live_on(window, qtbot)
    start = driver.qt_pos(guide.points[3])
    rest = driver.qt_pos(guide.points[3] + [2.0, 0.0, 0.0])
    end = driver.qt_pos(guide.points[3] + [-2.0, 3.0, 0.0])
    driver.send(QEvent.MouseButtonPress, start)
    _move(driver, rest)
    qtbot.waitUntil(lambda: window.runner.prepared is not None, timeout=60000)
    ahead_key = window.runner.prepared[0]
    ahead_guide = _result_guide(window.runner.prepared[1], 1)
    _move(driver, end)          # moved on, and released (a run ahead may or may not start for it)
    driver.send(QEvent.MouseButtonRelease, end)
    qtbot.waitUntil(lambda: len(results) == 2 and not window.runner.busy, timeout=60000)
    dec = results[-1]
    # One result shown for the release, computed for the released points, never the rest's.
    assert len(results) == 2
    assert np.array_equal(_result_guide(dec, 1), guide.points)
    assert not np.allclose(_result_guide(dec, 1), ahead_guide)
    assert case_key(*window.session.make_input()) != ahead_key
    assert window.scene.result.decomposition is dec


@pytest.mark.thread_engine
def test_a_run_ahead_still_going_at_release_is_adopted_not_restarted(window, driver, box_case, qtbot, monkeypatch):
    guide = open_editing(window, box_case)
    results = live_on(window, qtbot)
    # Hold the engine until the release has come, so that the run ahead is still going then.
    opened, gate = _gate_engine(monkeypatch, hears_cancel=True)
    served = window.runner.served_ahead
    start = driver.qt_pos(guide.points[2])
    end = driver.qt_pos(guide.points[2] + [1.0, -2.0, 0.0])
    driver.send(QEvent.MouseButtonPress, start)
    _move(driver, end)
    qtbot.waitUntil(lambda: gate["calls"] == 1, timeout=30000)        # the run ahead has started
    assert not window.runner.busy                                     # and is not shown as a run
    driver.send(QEvent.MouseButtonRelease, end)
    qtbot.waitUntil(lambda: window.runner.served_ahead == served + 1, timeout=30000)
    assert window.runner.busy                                         # adopted: now it is the run
    opened.set()
    qtbot.waitUntil(lambda: len(results) == 2 and not window.runner.busy, timeout=60000)
    assert gate["calls"] == 1, "the release must not start a second run for the same input"
    assert np.array_equal(_result_guide(results[-1], 1), guide.points)


@pytest.mark.thread_engine
def test_cancel_while_the_release_waits_for_a_run_ahead_of_the_rest_to_stop(window, driver, box_case, qtbot,
                                                                            monkeypatch):
    # The mouse rested (a run ahead started for the rest), moved on and was released: the
    # release's run waits until the run ahead has stopped. Cancel during that wait must end it
    # at once, as any cancel does, and nothing of either run may be shown afterwards.
    from PySide6.QtTest import QTest

    guide = open_editing(window, box_case)
    results = live_on(window, qtbot)
    opened, gate = _gate_engine(monkeypatch, hears_cancel=False)   # a long step of the engine
    start = driver.qt_pos(guide.points[2])
    rest = driver.qt_pos(guide.points[2] + [1.0, -2.0, 0.0])
    end = driver.qt_pos(guide.points[2] + [-1.0, 2.0, 0.0])
    driver.send(QEvent.MouseButtonPress, start)
    _move(driver, rest)
    qtbot.waitUntil(lambda: gate["calls"] == 1, timeout=30000)        # the run ahead of the rest
    _move(driver, end)
    driver.send(QEvent.MouseButtonRelease, end)
    qtbot.waitUntil(lambda: window.runner.busy, timeout=10000)         # the release's run, waiting
    assert gate["calls"] == 1 and window.cancel_button.isEnabled()
    cancelled = []
    window.runner.cancelled.connect(lambda: cancelled.append(True))
    try:
        QTest.mouseClick(window.cancel_button, Qt.LeftButton)
        assert cancelled == [True] and not window.runner.busy
        assert window.progress.format() == "cancelled" and not window.cancel_button.isEnabled()
        assert not window.viewer._repaints.active, "the cancel ended the repaint hold"
    finally:
        opened.set()
    qtbot.waitUntil(lambda: not window.runner.working, timeout=30000)
    settle(window)
    assert len(results) == 1 and gate["calls"] == 1, "nothing ran or was shown after the cancel"
    assert window.progress.format() == "cancelled" and cancelled == [True]


def test_no_run_ahead_without_live_mode(window, driver, box_case, qtbot):
    guide = open_editing(window, box_case)
    started = []
    window.runner.workingChanged.connect(started.append)
    start = driver.qt_pos(guide.points[3])
    end = driver.qt_pos(guide.points[3] + [1.0, 1.0, 0.0])
    driver.send(QEvent.MouseButtonPress, start)
    _move(driver, end)
    with qtbot.assertNotEmitted(window.runner.workingChanged, wait=400):
        pass
    driver.send(QEvent.MouseButtonRelease, end)
    assert not started and window.runner.prepared is None
    assert window.scene.result is None


def test_the_drawn_guide_follows_the_drag_the_release_and_undo(window, driver, box_case, qtbot):
    guide = open_editing(window, box_case)
    before = guide.points.copy()

    def drawn():
        line = window.viewer.actors[guide.uid]["line"].GetMapper().GetInput()
        return np.asarray(line.GetPoints().GetData())

    start = driver.qt_pos(guide.points[3])
    end = driver.qt_pos(guide.points[3] + [1.0, 2.0, 0.0])
    driver.send(QEvent.MouseButtonPress, start)
    _move(driver, end)
    assert np.allclose(drawn(), guide.points) and not np.allclose(guide.points, before)
    moved = guide.points.copy()
    driver.send(QEvent.MouseButtonRelease, end)   # the points the preview drew: not rebuilt, still right
    assert np.allclose(drawn(), moved)
    window.undo_stack.undo()
    assert np.allclose(guide.points, before) and np.allclose(drawn(), before)
    window.undo_stack.redo()
    assert np.allclose(drawn(), moved)


def test_a_re_run_shows_the_same_legend_again_and_a_new_colouring_gets_its_own(window, box_case, qtbot):
    assert window.files.open_case_folder(box_case)
    window.runs.show_result(window.runner.run_sync())
    first = window.viewer.builder.results.legend
    content = first.content
    window.runs.show_result(window.runner.run_sync())            # what every live re-run does
    again = window.viewer.builder.results.legend
    assert again is first
    assert window.viewer.plotter.renderer.HasViewProp(again.actor)
    window.viewer.set_result_options(colour_by="Group")
    group = window.viewer.builder.results.legend
    assert group is not first and group.content.title == "Group"
    assert not window.viewer.plotter.renderer.HasViewProp(first.actor)
    window.viewer.set_result_options(colour_by="Layer")
    back = window.viewer.builder.results.legend
    assert back.content == content
    assert window.viewer.plotter.renderer.HasViewProp(back.actor)


def test_the_data_tree_lists_one_result_row_after_re_runs_and_none_after_removal(window, box_case, qtbot):
    from musclegui.logic.scene import RESULT

    assert window.files.open_case_folder(box_case)
    tree = window.data_tree
    group = tree.groups[RESULT]
    others = listed = None
    for _ in range(3):                                      # each re-run replaces the result
        window.runs.show_result(window.runner.run_sync())
        assert group.childCount() == 1
        row = tree.row_for(window.scene.result)
        assert row is group.child(0) and f"({window.scene.result.decomposition.n_fibres} fibres)" in row.text(0)
        # Only the result's row is new: the others, and their opacity boxes, are the same widgets.
        now = {it.uid: (tree.rows[it.uid], tree.itemWidget(tree.rows[it.uid], 2))
               for it in window.scene.items if it is not window.scene.result}
        assert others is None or now == others
        others = now
        # The guide list shows guides only: a new result leaves its rows alone.
        rows = [window.guide_list.list.item(k) for k in range(window.guide_list.list.count())]
        assert len(rows) == len(window.scene.guides)
        assert listed is None or all(a is b for a, b in zip(rows, listed))
        listed = rows
    tree.setCurrentItem(tree.row_for(window.scene.result))
    window.scene.set_result(None)                           # removed with no successor
    assert group.childCount() == 0 and window.scene.result is None
    assert all(r.treeWidget() is tree for r in tree.rows.values())
    assert len(tree.rows) == len(window.scene.items)


def test_a_drag_previews_as_quick_frames_and_is_smoothed_after_the_last(window, driver, box_case, qtbot):
    # A drag's previews are drawn without FXAA and order-independent blending (a third of a frame on
    # llvmpipe, which the run ahead competes for), and the smoothed frame follows once the moves
    # stop, as after a live result.
    open_from_above(window, box_case)
    guide = window.scene.guides[1]
    window.editing.edit_points(guide)
    settle(window)
    renderer = window.viewer.plotter.renderer
    smoothed = []   # for every frame: whether it was drawn with FXAA and order-independent blending
    rw = window.viewer.plotter.ren_win
    tag = rw.AddObserver("StartEvent", lambda *_: smoothed.append(bool(renderer.GetUseFXAA())
                                                                   and bool(renderer.GetUseOIT())))
    try:
        start = driver.qt_pos(guide.points[3])
        end = driver.qt_pos(guide.points[3] + [1.5, 2.0, 0.0])
        driver.send(QEvent.MouseButtonPress, start)
        # The press selects the point, and its frame may still be pending when the first move comes;
        # a preview that finds a frame pending is drawn by that (smoothed) frame. Let it be drawn first.
        settle(window)
        for t in (0.4, 1.0):
            # The smoothed frame after the last preview may have been asked for and not yet drawn
            # (its timer fires when the test is slow): a preview that finds it pending is drawn by
            # it. Nothing runs between this wait and the move, so the move's frame is its own.
            qtbot.waitUntil(lambda: not window.viewer._render_pending, timeout=10000)
            frames, seen = window.viewer.frames, len(smoothed)
            _move(driver, QPointF(round(start.x() + t * (end.x() - start.x())),
                                  round(start.y() + t * (end.y() - start.y()))))
            qtbot.waitUntil(lambda: window.viewer.frames > frames, timeout=10000)
            # The first frame after the move is the quick one (its smoothed frame may follow
            # before this line runs on a slow machine, so only that first frame is looked at).
            assert smoothed[seen] is False
        qtbot.waitUntil(lambda: not window.viewer.quick_frame, timeout=10000)
        assert smoothed[-1] is True
        assert renderer.GetUseFXAA() and renderer.GetUseOIT()
        driver.send(QEvent.MouseButtonRelease, end)
        qtbot.waitUntil(lambda: smoothed[-1] and not window.viewer.quick_frame, timeout=10000)
    finally:
        rw.RemoveObserver(tag)


def test_an_item_put_back_in_between_gets_its_row_back_in_between(window, box_case):
    from musclegui.logic.scene import OUTLINE

    assert window.files.open_case_folder(box_case)
    tree = window.data_tree
    outlines = window.scene.of_kind(OUTLINE)
    assert len(outlines) >= 2
    first = outlines[0]
    window.session.delete(first)
    window.undo_stack.undo()                                # the outline comes back first
    assert window.scene.of_kind(OUTLINE)[0] is first
    group = tree.groups[OUTLINE]
    assert [tree.scene_item(group.child(k)) for k in range(group.childCount())] == window.scene.of_kind(OUTLINE)


def test_a_point_edit_relabels_its_guide_and_its_tree_row_in_place(window, box_case):
    # Every live release changes a guide's points: the guide list and the data tree update that
    # row's text, and keep every row, swatch and eye as they were.
    from musclegui.logic.commands import Rename, SetPoints

    assert window.files.open_case_folder(box_case)
    tree, panel = window.data_tree, window.guide_list
    rows = [panel.list.item(k) for k in range(panel.list.count())]
    guide = window.scene.guides[1]
    tree_row = tree.row_for(guide)
    icon = tree_row.icon(1).cacheKey()
    window.undo_stack.push(SetPoints(window.scene, guide, guide.points[:-1], "Delete point"))
    n = len(guide.points)
    assert [panel.list.item(k) for k in range(panel.list.count())] == rows
    assert rows[1].text().endswith(f"({n} pts)") and f"({n} pts)" in tree_row.text(0)
    assert tree.row_for(guide) is tree_row and tree_row.icon(1).cacheKey() == icon
    assert panel.count.value() == max(len(g.points) for g in window.scene.guides)
    window.undo_stack.push(Rename(window.scene, guide, "Lateral edge"))
    assert "Lateral edge" in rows[1].text() and "Lateral edge" in tree_row.text(0)
    window.undo_stack.undo()
    window.undo_stack.undo()
    assert rows[1].text().endswith(f"({n + 1} pts)") and "Lateral edge" not in rows[1].text()
    # A colour or visibility change still reaches the tree's swatch and eye.
    window.scene.set_style(guide, colour=(1.0, 0.0, 0.0), visible=False)
    assert tree_row.icon(1).cacheKey() != icon and tree_row.checkState(0) == Qt.Unchecked
