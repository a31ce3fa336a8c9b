"""Issue 9, defects 3 (GUI side), 4 and 9, driven by real mouse and key events on the real widgets."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from PySide6.QtCore import QPointF, QStandardPaths, Qt
from PySide6.QtTest import QTest
from PySide6.QtWidgets import QApplication, QFileDialog, QMessageBox

from .conftest import settle, open_from_above
from musclegui.widgets import runner as runner_module
from tests.helpers.gui import activate_window, click_row

TOP = 10.0  # z of the box muscle's top face
BONE_TOP = 15.0  # z of the START bone's top face (x in -8..0)




def _shortcut(window, qtbot, key, modifier=Qt.NoModifier):
    """Press a key as the user would, on the 3D view (window shortcuts fire from there)."""
    window.viewer.widget.setFocus()
    QTest.keyClick(window.viewer.widget, key, modifier)
    QApplication.processEvents()


def _tree_labels(window):
    tree = window.data_tree
    return [tree.groups[k].child(i).text(0) for k in tree.groups for i in range(tree.groups[k].childCount())]


# --------------------------------------------------------------------- defect 4
def test_g_then_escape_leaves_no_empty_guide(window, driver, box_case, qtbot):
    open_from_above(window, box_case)
    activate_window(window, qtbot)
    n = len(window.scene.guides)
    _shortcut(window, qtbot, Qt.Key_G)
    qtbot.waitUntil(lambda: len(window.scene.guides) == n + 1 and window.editing.guide_tool.placing, timeout=3000)
    driver.key(Qt.Key_Escape)
    qtbot.waitUntil(lambda: len(window.scene.guides) == n, timeout=3000)
    assert not any("(0 pts)" in label for label in _tree_labels(window))
    assert "removed" in window.statusBar().currentMessage()
    # Nothing to undo or redo for an item that never got a point.
    assert not window.act_redo.isEnabled()


def test_outline_whose_clicks_all_missed_is_removed_and_each_miss_says_why(window, driver, box_case, qtbot):
    open_from_above(window, box_case)
    activate_window(window, qtbot)
    bone = window.scene.bones[0]
    click_row(qtbot, window.data_tree, window.data_tree.row_for(bone))
    n = len(window.scene.outlines)
    _shortcut(window, qtbot, Qt.Key_A)
    qtbot.waitUntil(lambda: len(window.scene.outlines) == n + 1 and window.editing.outline_tool.placing, timeout=3000)
    outline = window.scene.outlines[-1]
    assert outline.bone is bone
    messages = []
    for pos in (QPointF(5, 5), QPointF(8, 30)):   # background corners
        window.statusBar().clearMessage()
        driver.click(pos=pos)
        messages.append(window.statusBar().currentMessage())
    window.statusBar().clearMessage()
    driver.click([20, 10, TOP])                    # the muscle, not the bone
    messages.append(window.statusBar().currentMessage())
    assert len(outline.points) == 0
    assert all(m.startswith("Nothing placed") for m in messages), messages
    assert "background" in messages[0] and "background" in messages[1]
    assert "muscle" in messages[2]
    driver.key(Qt.Key_Return)
    qtbot.waitUntil(lambda: len(window.scene.outlines) == n, timeout=3000)
    assert not any(": open" in label for label in _tree_labels(window))


def test_guide_clicks_on_a_bone_or_the_background_say_why(window, driver, box_case, qtbot):
    open_from_above(window, box_case)
    activate_window(window, qtbot)
    _shortcut(window, qtbot, Qt.Key_G)
    qtbot.waitUntil(lambda: window.editing.guide_tool.placing, timeout=3000)
    guide = window.editing.guide_tool.item
    window.statusBar().clearMessage()
    driver.click([-4, 10, BONE_TOP])  # top of the START bone
    on_bone = window.statusBar().currentMessage()
    window.statusBar().clearMessage()
    driver.click(pos=QPointF(5, 5))
    on_background = window.statusBar().currentMessage()
    assert len(guide.points) == 0
    assert "bone" in on_bone and "muscle" in on_bone, on_bone
    assert "background" in on_background, on_background
    driver.click([20, 10, TOP])  # a hit places a point and leaves no complaint
    assert len(guide.points) == 1


# --------------------------------------------------------------------- defect 3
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


# ------------------------------------------------------- a result reaches the model first
def test_each_result_is_built_once(window, box_case, qtbot, monkeypatch):
    open_from_above(window, box_case)
    activate_window(window, qtbot)
    builds = []
    real = window.viewer.builder.build_result
    monkeypatch.setattr(window.viewer.builder, "build_result",
                        lambda item: (builds.append(item.decomposition), real(item))[1])
    for run in range(2):
        _shortcut(window, qtbot, Qt.Key_F5)
        qtbot.waitUntil(lambda: window.scene.result is not None and not window.runner.busy
                        and window.progress.format().startswith("done"), timeout=60000)
        dec = window.scene.result.decomposition
        assert [id(b) for b in builds] == [id(dec)], \
            f"run {run}: {len(builds)} builds, new? {[b is dec for b in builds]}"
        assert window.viewer.n_visible_fibres() == dec.n_fibres
        builds.clear()
    # Hiding an inner layer still reaches the viewer (the signal is held back only while filling).
    rows = [window.inspect.inner.item(i) for i in range(window.inspect.inner.count())]
    rows[0].setCheckState(Qt.Unchecked)
    qtbot.waitUntil(lambda: window.viewer.n_visible_fibres() < dec.n_fibres, timeout=3000)


# --------------------------------------------------------------------- defect 9
@pytest.fixture
def file_dialogs(monkeypatch):
    """Record what the file dialogs were asked, and answer with ``answers[kind]``."""
    asked, answers = [], {}

    def save(parent, caption, directory="", filter="", *a, **k):
        asked.append(("save", caption, directory))
        return answers.get("save", ""), ""

    def existing(parent, caption, directory="", *a, **k):
        asked.append(("dir", caption, directory))
        return answers.get("dir", "")

    monkeypatch.setattr(QFileDialog, "getSaveFileName", staticmethod(save))
    monkeypatch.setattr(QFileDialog, "getExistingDirectory", staticmethod(existing))
    return asked, answers


def test_save_into_a_new_folder_never_in_resources_and_results_come_back(window, box_sample, qtbot, tmp_path,
                                                                          file_dialogs, qapp):
    asked, answers = file_dialogs
    assert window.files.open_case_folder(box_sample)
    activate_window(window, qtbot)
    target = tmp_path / "new" / "box project"
    answers["save"] = str(target)
    _shortcut(window, qtbot, Qt.Key_S, Qt.ControlModifier)
    assert asked, "Ctrl+S asked for a folder"
    kind, caption, start = asked[-1]
    assert kind == "save", "a folder that does not exist yet can be named"
    docs = QStandardPaths.writableLocation(QStandardPaths.DocumentsLocation)
    assert "resources" not in Path(start).parts and str(start).startswith(docs), start
    assert (target / "project.json").exists() and window.windowTitle().startswith("box project")

    # Never into the bundled samples, even when asked to.
    from musclegui.logic import bundled_resources

    shown = []
    window.interactive = True
    QMessageBox_critical = QMessageBox.critical
    try:
        QMessageBox.critical = staticmethod(lambda parent, title, text, *a, **k: shown.append(text))
        answers["save"] = str(bundled_resources() / "samples" / "box")
        before = {p.name: p.stat().st_mtime for p in (bundled_resources() / "samples" / "box").iterdir()}
        window.interactive = False  # one refusal, then give up (no loop of dialogs)
        _shortcut(window, qtbot, Qt.Key_S, Qt.ControlModifier | Qt.ShiftModifier)
        after = {p.name: p.stat().st_mtime for p in (bundled_resources() / "samples" / "box").iterdir()}
        assert before == after and "project.json" not in after
    finally:
        QMessageBox.critical = QMessageBox_critical
    assert "bundled" in window.log_panel.text.toPlainText()


def test_modified_marker_stale_fibres_results_saved_and_quit_prompt(window, driver, box_case, qtbot, tmp_path,
                                                                    file_dialogs, monkeypatch):
    asked, answers = file_dialogs
    open_from_above(window, box_case)
    activate_window(window, qtbot)
    assert "[*]" in window.windowTitle() and not window.isWindowModified()
    _shortcut(window, qtbot, Qt.Key_F5)
    qtbot.waitUntil(lambda: window.scene.result is not None and not window.runner.busy, timeout=60000)
    dec = window.scene.result.decomposition
    assert window.stale_label.text() == ""

    # Drag a guide point with Live off: the fibres go out of date, greyed, and the title is marked.
    guide = window.scene.guides[1]
    window.editing.edit_points(guide)
    settle(window)
    driver.drag(driver.qt_pos(guide.points[2]), driver.qt_pos(guide.points[2] + [1.5, 0.8, 0]))
    qtbot.waitUntil(lambda: window.scene.result.stale, timeout=3000)
    assert "out of date" in window.stale_label.text()
    assert window.isWindowModified()
    fibres = window.viewer.actors[window.scene.result.uid]["fibres"]
    assert fibres.GetProperty().GetOpacity() < 0.5

    # Export offers a default file name.
    _shortcut(window, qtbot, Qt.Key_E, Qt.ControlModifier)
    assert asked[-1][0] == "save" and Path(asked[-1][2]).name == "box_fibres.vtk"

    # Saving keeps the fibres (and that they are stale); reopening shows them.
    answers["save"] = str(tmp_path / "proj")
    _shortcut(window, qtbot, Qt.Key_S, Qt.ControlModifier)
    assert not window.isWindowModified()
    assert (tmp_path / "proj" / "results" / "fibres.vtp").exists()
    window.scene.clear()
    assert window.files.open_case_folder(tmp_path / "proj")
    res = window.scene.result
    assert res is not None and res.decomposition.n_fibres == dec.n_fibres and res.stale
    settle(window)
    assert window.viewer.n_visible_fibres() == dec.n_fibres

    # A parameter change alone marks the window and quitting asks.
    spin = window.parameters.editors["surface_subdivision"]
    spin.setFocus()
    QTest.keyClick(spin, Qt.Key_Up)
    qtbot.waitUntil(lambda: window.isWindowModified(), timeout=3000)
    questions = []
    monkeypatch.setattr(QMessageBox, "question", staticmethod(
        lambda parent, title, text, *a, **k: (questions.append(title), QMessageBox.Cancel)[1]))
    window.confirm_close = True
    _shortcut(window, qtbot, Qt.Key_Q, Qt.ControlModifier)
    assert questions == ["Unsaved changes"] and window.isVisible()
    window.confirm_close = False
