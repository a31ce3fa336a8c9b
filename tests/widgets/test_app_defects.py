"""Defects a user hit in the window (issue 22, part 1): unsaved work on open, the Lock box, state of the last case."""

from __future__ import annotations

from PySide6.QtCore import Qt
from PySide6.QtWidgets import QMessageBox

from .conftest import open_from_above, settle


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
    assert not window.open_case_folder(box_sample)
    assert asked and "opening another case" in asked[0]
    # Cancel: the case, its edit and the folder stay as they were.
    assert len(window.scene.guides) == guides and window.session.modified
    assert window.session.params.surface_subdivision == 3
    asked = _answer(monkeypatch, QMessageBox.Discard)
    assert window.open_case_folder(box_sample)
    assert asked and len(window.scene.guides) == 5
    # Nothing unsaved: no question.
    asked = _answer(monkeypatch, QMessageBox.Cancel)
    assert window.open_case_folder(box_case)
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
    window.run()
    qtbot.waitUntil(lambda: window.scene.result is not None and not window.runner.busy, timeout=30000)
    dec = window.scene.result.decomposition
    window.inspect.show_fibre(dec, 0)
    assert window.progress.format().startswith("done")
    panel = window.view_actions.splits
    assert dec.splits and window.log_panel.tabText(window.log_panel.indexOf(panel)) != "Splits"
    window.open_case_folder(box_case)
    settle(window)
    assert window.scene.result is None
    assert "Fibre 0" not in window.inspect.picked.text()
    assert not window.progress.format().startswith("done")
    assert window.log_panel.tabText(window.log_panel.indexOf(panel)) == "Splits"
