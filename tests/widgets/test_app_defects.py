"""Defects a user hit in the window (issue 22, part 1): unsaved work on open, the Lock box, state of the last case."""

from __future__ import annotations

import pytest

from PySide6.QtCore import Qt
from PySide6.QtWidgets import QMessageBox

from .conftest import open_from_above, run_and_settle, settle


def _activate(window, qtbot):
    """Window shortcuts fire only in the active window (Xvfb has no window manager to make it so)."""
    from PySide6.QtWidgets import QApplication

    window.activateWindow()
    window.raise_()
    qtbot.waitUntil(lambda: QApplication.activeWindow() is window, timeout=5000)


def _answer(monkeypatch, answer):
    asked = []

    def question(parent, title, text, *args, **kwargs):
        asked.append(text)
        return answer
    monkeypatch.setattr(QMessageBox, "question", staticmethod(question))
    return asked


def test_opening_another_case_over_unsaved_work_asks_first(window, box_case, box_sample, monkeypatch, qtbot):
    open_from_above(window, box_case)
    window.confirm_close = True
    window.parameters.editors["surface_subdivision"].setValue(3)      # unsaved work
    assert window.session.modified
    guides = len(window.scene.guides)
    asked = _answer(monkeypatch, QMessageBox.Cancel)
    assert not window.files.open_case_folder(box_sample)
    assert asked and "opening another case" in asked[0]
    # Cancel: the case, its edit and the folder stay as they were.
    assert len(window.scene.guides) == guides and window.session.modified
    assert window.session.params.surface_subdivision == 3
    asked = _answer(monkeypatch, QMessageBox.Discard)
    assert window.files.open_case_folder(box_sample)
    assert asked and len(window.scene.guides) == 5
    # Nothing unsaved: no question.
    asked = _answer(monkeypatch, QMessageBox.Cancel)
    assert window.files.open_case_folder(box_case)
    assert not asked
    window.confirm_close = False


def test_every_lock_and_show_cell_has_its_box(window, box_case, qtbot):
    open_from_above(window, box_case)
    guide = window.scene.guides[0]
    window.point_table.show_item(guide)
    table = window.point_table.table
    qtbot.waitUntil(lambda: table.rowCount() == len(guide.points), timeout=3000)
    from musclegui.widgets.panels.point_table import LOCKED, VISIBLE

    for row in range(table.rowCount()):
        for col in (LOCKED, VISIBLE):
            cell = table.item(row, col)
            # A box is drawn (and can be ticked) only where a check state is set.
            assert cell.data(Qt.CheckStateRole) is not None, (row, col)
            assert cell.flags() & Qt.ItemIsUserCheckable
    table.item(2, LOCKED).setCheckState(Qt.Checked)
    qtbot.waitUntil(lambda: bool(guide.point_locked[2]), timeout=3000)


def test_opening_another_case_shows_nothing_of_the_last_result(window, box_case, qtbot):
    from pathlib import Path

    two_head = Path(__file__).resolve().parents[2] / "resources" / "samples" / "two_head"
    open_from_above(window, two_head)
    window.runs.run()
    qtbot.waitUntil(lambda: window.scene.result is not None and not window.runner.busy, timeout=30000)
    dec = window.scene.result.decomposition
    window.inspect.show_fibre(dec, 0)
    assert window.progress.format().startswith("done")
    panel = window.warnings.splits
    assert dec.splits and window.log_panel.tabText(window.log_panel.indexOf(panel)) != "Splits"
    window.files.open_case_folder(box_case)
    settle(window)
    assert window.scene.result is None
    assert "Fibre 0" not in window.inspect.picked.text()
    assert not window.progress.format().startswith("done")
    assert window.log_panel.tabText(window.log_panel.indexOf(panel)) == "Splits"


def test_g_then_escape_from_any_widget_leaves_no_guide_and_nothing_out_of_date(window, box_case, qtbot):
    from PySide6.QtTest import QTest

    open_from_above(window, box_case)
    window.act_live.setChecked(False)
    run_and_settle(window, qtbot)
    assert not window.scene.result.stale
    n = len(window.scene.guides)
    _activate(window, qtbot)
    window.act_new_guide.trigger()                        # G
    qtbot.waitUntil(lambda: window.editing.guide_tool.placing, timeout=3000)
    window.data_tree.setFocus()
    assert len(window.scene.guides) == n + 1
    QTest.keyClick(window.data_tree, Qt.Key_Escape)      # the focus is not in the 3D view
    qtbot.waitUntil(lambda: len(window.scene.guides) == n, timeout=3000)
    assert not window.editing.guide_tool.active
    assert not window.scene.result.stale                  # nothing changed in the end


def test_undo_back_to_the_state_that_was_run_is_not_out_of_date(window, box_case, qtbot):
    open_from_above(window, box_case)
    window.act_live.setChecked(False)
    run_and_settle(window, qtbot)
    guide = window.scene.guides[1]
    moved = guide.points.copy()
    moved[3, 1] += 1.0
    from musclegui.logic.commands import SetPoints

    window.undo_stack.push(SetPoints(window.scene, guide, moved, "move"))
    assert window.scene.result.stale
    window.undo_stack.undo()
    assert not window.scene.result.stale
    window.undo_stack.redo()
    assert window.scene.result.stale
    window.parameters.editors["surface_subdivision"].setValue(4)
    window.undo_stack.undo()
    assert window.scene.result.stale                      # the parameter still differs from the run's
    window.parameters.editors["surface_subdivision"].setValue(5)
    assert not window.scene.result.stale


def test_escape_leaves_editing_and_a_click_while_editing_picks_a_fibre(window, box_case, driver, qtbot):
    import numpy as np

    from musclegui.core.model import GROUPS

    open_from_above(window, box_case)
    window.scene.set_style(window.scene.muscle, visible=False)
    dec = run_and_settle(window, qtbot)
    window.viewer.plotter.view_xy()
    window.viewer.fit_camera()
    settle(window)
    _activate(window, qtbot)
    window.editing.edit_points(window.scene.guides[0])
    assert window.editing.guide_tool.active and not window.editing.guide_tool.placing
    top = np.flatnonzero(dec.group == GROUPS.index("top"))
    f = dec.fibres[int(top[len(top) // 3])]
    with qtbot.waitSignal(window.viewer.fibrePicked, timeout=3000):
        driver.click(f[len(f) // 2])
    assert "Fibre" in window.inspect.picked.text()
    assert window.editing.guide_tool.active                       # the click picked; editing goes on
    driver.key(Qt.Key_Escape)                             # in the 3D view: the highlight goes first
    assert window.editing.guide_tool.active
    driver.key(Qt.Key_Escape)                             # then editing
    assert not window.editing.guide_tool.active
    assert "Left editing" in window.statusBar().currentMessage()


def test_the_area_far_mark_is_drawn_thick_and_in_front_of_the_area(window, box_case, qtbot):
    import dataclasses

    import numpy as np

    from musclegui.core.errors import Notice

    open_from_above(window, box_case)
    dec = run_and_settle(window, qtbot)
    for mesh in [window.scene.muscle] + list(window.scene.bones):
        window.scene.set_style(mesh, visible=False)
    window.viewer.set_result_options(layers=set())    # the fibres would hide the area too
    # The START area faces along the fibres: look at it along them.
    window.viewer.plotter.view_yz(negative=True)          # from the START side
    window.viewer.fit_camera()
    settle(window)

    def magenta():
        img = np.asarray(window.viewer.screenshot())[:, :, :3].astype(int)
        return int(np.count_nonzero((img[:, :, 0] > 200) & (img[:, :, 1] < 80) & (img[:, :, 2] > 200)))

    before = magenta()
    window.runs.show_result(dataclasses.replace(dec, notices=list(dec.notices) + [
        Notice(code="area-far", message="START area 0 lies 12 mm from the muscle", area=0)]))
    settle(window)
    actors = window.viewer.actors[window.scene.result.uid]
    rim = actors["area_far_rim"]
    assert rim.GetProperty().GetLineWidth() >= 6 and rim.GetProperty().GetRenderLinesAsTubes()
    import vtk

    factor, units = vtk.reference(0.0), vtk.reference(0.0)
    rim.GetMapper().GetRelativeCoincidentTopologyLineOffsetParameters(factor, units)
    assert float(units) < 0
    # Seen: a ring of magenta round the area, not a few pixels.
    assert magenta() - before > 400, (before, magenta())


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


def test_a_reopened_project_warns_as_after_its_run(window, qtbot, tmp_path):
    from pathlib import Path

    two_head = Path(__file__).resolve().parents[2] / "resources" / "samples" / "two_head"
    open_from_above(window, two_head)
    window.parameters.editors["pennation_threshold"].setValue(20.0)
    window.parameters.editors["max_rounds"].setValue(0)
    dec = run_and_settle(window, qtbot)
    warnings = window.log_panel.warnings
    after_run = [warnings.item(i).text() for i in range(warnings.count())]
    assert len(dec.exceeding) > 10 and len(after_run) >= len(dec.exceeding)
    assert window.files.save_project(tmp_path / "p")
    assert window.files.open_case_folder(tmp_path / "p")
    settle(window)
    reopened = [warnings.item(i).text() for i in range(warnings.count())]
    assert sorted(reopened) == sorted(after_run)
    log = window.log_panel.text.toPlainText()
    assert "duplicate points" not in log     # the areas it saved itself read back as they were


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



def test_the_help_reads_whole_at_the_default_size(window, qtbot):
    from PySide6.QtCore import QPoint
    from PySide6.QtTest import QTest
    from PySide6.QtWidgets import QLabel

    window.resize(1400, 900)
    _activate(window, qtbot)
    QTest.keyClick(window, Qt.Key_F1)
    qtbot.waitUntil(lambda: getattr(window, "help_box", None) is not None
                    and window.help_box.isVisible(), timeout=3000)
    box = window.help_box
    text = box.findChild(QLabel, "qt_msgbox_label")
    right = text.mapTo(box, QPoint(text.width(), 0)).x()
    assert right <= box.width(), (right, box.width())      # nothing clipped on the right
    icon = box.findChild(QLabel, "qt_msgboxex_icon_label")
    assert icon is None or icon.width() < 100
    assert box.width() <= window.width()
    assert "Line attachment (L" in text.text()
    box.close()


def test_a_long_status_hint_ends_on_a_whole_word(window, qtbot):
    hint = ("Editing Guide 0: drag points, Ctrl+click inserts, right-click or Delete removes, Enter finishes, "
            "Escape stops, and a few more words that do not fit anywhere at all in a status bar this wide")
    window.resize(1000, 700)
    window.tool_label.setText(hint)
    settle(window)
    shown = window.tool_label.shown()
    assert window.tool_label.text() == hint and window.tool_label.toolTip() == hint
    assert shown != hint and shown.endswith("…")
    assert hint.startswith(shown[:-2].rstrip(",;:")) and hint[len(shown[:-2].rstrip(",;:"))] in " ,;:"
    assert window.tool_label.fontMetrics().horizontalAdvance(shown) <= window.tool_label.contentsRect().width()
    window.tool_label.setText("Short.")
    assert window.tool_label.shown() == "Short." and window.tool_label.toolTip() == ""
