"""Opening another case while one is open: over unsaved work it asks first, and nothing of the last
case's result (fibres, picked fibre, progress, splits) stays on show."""

from __future__ import annotations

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
