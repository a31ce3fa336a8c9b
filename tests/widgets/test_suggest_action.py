"""Suggest guides (issue 10) from the window: toolbar button and Tools menu, one undo step, then a run."""

from __future__ import annotations

import numpy as np
import pyvista as pv
from PySide6.QtCore import QSettings, Qt
from PySide6.QtTest import QTest
from PySide6.QtWidgets import QApplication

from musclegui.core.mesh.geometry import MeshQuery
from musclegui.logic import GUIDE, OUTLINE

from .conftest import settle


def _activate(window, qtbot):
    window.activateWindow()
    window.raise_()
    qtbot.waitUntil(lambda: QApplication.activeWindow() is window, timeout=5000)


def _keys(window, key, modifier=Qt.NoModifier):
    """A key press on the 3D view, as the user gives it (the window's shortcuts fire from there)."""
    window.viewer.widget.setFocus()
    QTest.keyClick(window.viewer.widget, key, modifier)
    QApplication.processEvents()


def _shown(window) -> bool:
    """The tree lists exactly the scene's guides and the view has a visible line actor for each, on its points."""
    guides = window.scene.guides
    group = window.data_tree.groups[GUIDE]
    if group.childCount() != len(guides):
        return False
    for g in guides:
        actor = window.viewer.actors.get(g.uid, {}).get("line")
        if actor is None or not actor.GetVisibility():
            return False
        drawn = np.asarray(pv.wrap(actor.GetMapper().GetInput()).points)
        if drawn.shape != g.points.shape or not np.allclose(drawn, g.points):
            return False
    return True


def _no_stray_actors(window, uids) -> bool:
    return not any(uid in window.viewer.actors for uid in uids)


def test_toolbar_button_suggests_then_ctrl_z_and_redo_and_a_run(window, qtbot, box_case, tmp_path):
    assert window.files.open_case_folder(box_case)
    _activate(window, qtbot)
    before = [(g.uid, g.points.copy()) for g in window.scene.guides]
    assert len(before) == 4
    spin = window.suggest_count
    assert spin.value() == 5
    QTest.keyClick(spin, Qt.Key_Up)  # 6, as a user would step it
    assert spin.value() == 6

    button = window.main_toolbar.widgetForAction(window.act_suggest)
    assert button is not None and button.isVisible()
    qtbot.mouseClick(button, Qt.LeftButton)
    qtbot.waitUntil(lambda: len(window.scene.guides) == 6 and _shown(window), timeout=20000)
    suggested = [(g.uid, g.points.copy()) for g in window.scene.guides]
    assert _no_stray_actors(window, [uid for uid, _ in before])
    q = MeshQuery(window.scene.muscle.mesh)
    assert np.abs(q.signed_distance(np.concatenate([p for _, p in suggested]))).max() < 1e-6 * q.diagonal
    assert "Suggested 6 guide fibres, replacing the 4 there before" in window.statusBar().currentMessage()
    assert window.act_undo.text() == "&Undo Suggest 6 guide fibres"

    _keys(window, Qt.Key_Z, Qt.ControlModifier)
    qtbot.waitUntil(lambda: [g.uid for g in window.scene.guides] == [uid for uid, _ in before] and _shown(window),
                    timeout=5000)
    assert all(np.array_equal(g.points, p) for g, (_, p) in zip(window.scene.guides, before))
    assert _no_stray_actors(window, [uid for uid, _ in suggested])

    _keys(window, Qt.Key_Z, Qt.ControlModifier | Qt.ShiftModifier)
    qtbot.waitUntil(lambda: [g.uid for g in window.scene.guides] == [uid for uid, _ in suggested]
                    and _shown(window), timeout=5000)

    finished = []
    window.runner.finished.connect(finished.append)
    _keys(window, Qt.Key_F5)
    qtbot.waitUntil(lambda: bool(finished) and not window.runner.busy and window.scene.result is not None,
                    timeout=60000)
    settle(window)
    dec = finished[0]
    assert dec.n_fibres >= 6 and window.viewer.n_visible_fibres() == dec.n_fibres
    # The fibres made from the suggested guides pass the checks the drawn guides' fibres pass.
    assert dec.quality.inside_fraction >= 0.99 and min(dec.quality.ends_in_ring.values()) >= 0.99
    assert len(window.scene.guides) == 6 and not window.scene.result.stale

    # The count is remembered for the next window.
    assert int(window.settings.value("suggest/count")) == 6


def test_tools_menu_entry_replaces_and_says_so(window, qtbot, box_case):
    assert window.files.open_case_folder(box_case)
    tools = next(a.menu() for a in window.menuBar().actions()
                 if a.menu() is not None and a.text().replace("&", "") == "Tools")
    entry = next(a for a in tools.actions() if a.text().replace("&", "") == "Suggest guides")
    entry.trigger()
    qtbot.waitUntil(lambda: len(window.scene.guides) == 5 and _shown(window), timeout=20000)
    assert window.statusBar().currentMessage().startswith("Suggested 5 guide fibres, replacing the 4 there before")
    # A second suggestion, after an edit, replaces the edited guides and one undo brings them back.
    g = window.scene.guides[0]
    window.session.reverse_guide(g)
    reversed_points = g.points.copy()
    entry.trigger()
    qtbot.waitUntil(lambda: g not in window.scene and len(window.scene.guides) == 5 and _shown(window),
                    timeout=20000)
    window.act_undo.trigger()
    qtbot.waitUntil(lambda: window.scene.guides[0] is g and _shown(window), timeout=5000)
    assert np.array_equal(g.points, reversed_points)


def test_missing_area_is_a_status_line_not_a_dialog(window, qtbot, box_case, no_modal_dialogs):
    assert window.files.open_case_folder(box_case)
    window.session.delete_all(OUTLINE)
    before = [g.uid for g in window.scene.guides]
    window.act_suggest.trigger()
    qtbot.waitUntil(lambda: "No guides suggested" in window.statusBar().currentMessage(), timeout=5000)
    assert "without a START area" in window.statusBar().currentMessage()
    assert [g.uid for g in window.scene.guides] == before
    assert not no_modal_dialogs
    log = window.log_panel.text.toPlainText().splitlines()
    assert sum("No guides suggested" in line for line in log) == 1
    assert window.undo_stack.undoText() == "Delete all outlines"  # nothing was pushed


def test_a_suggestion_waits_while_a_run_holds_the_jobs(window, qtbot, box_case):
    assert window.files.open_case_folder(box_case)
    before = [g.uid for g in window.scene.guides]
    window.jobs.hold()  # what a running decomposition does
    window.act_suggest.trigger()
    QApplication.processEvents()
    assert [g.uid for g in window.scene.guides] == before
    assert window.statusBar().currentMessage() == "Suggesting 5 guide fibres…"
    window.jobs.release()
    qtbot.waitUntil(lambda: len(window.scene.guides) == 5 and _shown(window), timeout=20000)


def test_the_spin_box_starts_at_the_remembered_count(qtbot, tmp_path):
    from musclegui.widgets.main_window import MainWindow

    settings = QSettings(str(tmp_path / "settings.ini"), QSettings.IniFormat)
    settings.setValue("suggest/count", 9)
    w = MainWindow(settings=settings, autosave_base=False)
    w.confirm_close = False
    qtbot.addWidget(w)
    assert w.suggest_count.value() == 9
    # With no muscle the action says so in the status bar.
    w.act_suggest.trigger()
    assert w.statusBar().currentMessage() == ("No guides suggested: load or import a muscle before suggesting "
                                              "guide fibres")
    w.close()

    settings.setValue("suggest/count", "many")  # a hand-edited settings file
    w = MainWindow(settings=settings, autosave_base=False)
    w.confirm_close = False
    qtbot.addWidget(w)
    assert w.suggest_count.value() == 5
    w.close()
