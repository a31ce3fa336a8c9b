"""Saving a project and opening it again: where Save may write, what comes back (the fibres, that they are
out of date, the warnings), and the unsaved-changes mark that saving clears and quitting asks about."""

from __future__ import annotations

from pathlib import Path

import pytest
from PySide6.QtCore import QStandardPaths, Qt
from PySide6.QtTest import QTest
from PySide6.QtWidgets import QFileDialog, QMessageBox

from .conftest import open_from_above, run_and_settle, settle
from tests.helpers.gui import activate_window
from tests.helpers.gui import shortcut as _shortcut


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
