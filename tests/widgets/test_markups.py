"""Markups-like editing: the control-point table and the Data tree's folder actions, with real mouse and keys."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PySide6.QtCore import Qt, QTimer
from PySide6.QtTest import QTest
from PySide6.QtWidgets import QApplication, QLineEdit, QMessageBox

from .conftest import open_from_above, settle
from tests.helpers.gui import activate_window, click_row
from musclegui.widgets.panels.point_table import LABEL, LOCKED, VISIBLE, X


def _cell_pos(table, row, col):
    return table.visualItemRect(table.item(row, col)).center()


def _edit_cell(qtbot, table, row, col, text):
    table.scrollToItem(table.item(row, col))
    qtbot.mouseClick(table.viewport(), Qt.LeftButton, pos=_cell_pos(table, row, col))
    QTest.keyClick(table, Qt.Key_F2)  # F2 edits the current cell, as in a spreadsheet
    # The editor Qt opened on the cell (an earlier, closed one may linger until deleted).
    editors = lambda: [w for w in table.viewport().findChildren(QLineEdit) if w.isVisible()]  # noqa: E731
    qtbot.waitUntil(lambda: len(editors()) == 1, timeout=2000)
    editor = editors()[0]
    editor.selectAll()
    QTest.keyClicks(editor, text)
    QTest.keyClick(editor, Qt.Key_Return)
    QApplication.processEvents()


def _tick(qtbot, table, row, col):
    """Toggle a check-box cell as its delegate does on a click.

    A synthetic click on the check indicator (QTest, under Xvfb) selected the
    cell but did not reach the delegate's toggle here, so the toggle itself
    is sent to the cell; everything after it (the undoable command, the lock
    in the view, the handle hidden) is what the user's click causes.
    """
    item = table.item(row, col)
    table.scrollToItem(item)
    qtbot.mouseClick(table.viewport(), Qt.LeftButton, pos=_cell_pos(table, row, col))
    item.setCheckState(Qt.Unchecked if item.checkState() == Qt.Checked else Qt.Checked)
    QApplication.processEvents()


def test_point_table_edits_coordinates_labels_locks_and_visibility(window, driver, box_case, qtbot):
    open_from_above(window, box_case)
    activate_window(window, qtbot)
    guide = window.scene.guides[1]
    click_row(qtbot, window.data_tree, window.data_tree.row_for(guide))
    table = window.point_table.table
    qtbot.waitUntil(lambda: table.rowCount() == len(guide.points), timeout=3000)
    assert guide.name in window.point_table.title.text()
    original = guide.points.copy()

    # A label (undoable like every change here).
    _edit_cell(qtbot, table, 0, LABEL, "origin")
    qtbot.waitUntil(lambda: guide.point_labels[0] == "origin", timeout=3000)

    # Edit the x of point 2: one undoable step.
    _edit_cell(qtbot, table, 2, X, "17.5")
    qtbot.waitUntil(lambda: guide.points[2, 0] == 17.5, timeout=3000)
    assert np.allclose(np.delete(guide.points, 2, axis=0), np.delete(original, 2, axis=0))
    qtbot.waitUntil(lambda: table.item(2, X).text() == "17.500", timeout=3000)  # re-read in the table's format
    window.viewer.widget.setFocus()
    QTest.keyClick(window.viewer.widget, Qt.Key_Z, Qt.ControlModifier)
    qtbot.waitUntil(lambda: np.allclose(guide.points, original), timeout=3000)
    qtbot.waitUntil(lambda: table.item(2, X).text() == f"{original[2, 0]:.3f}", timeout=3000)

    # A text that is no number is refused with a word.
    _edit_cell(qtbot, table, 1, X, "abc")
    qtbot.waitUntil(lambda: "not a number" in window.point_table.title.text(), timeout=3000)
    assert np.allclose(guide.points, original)

    # Lock point 3: dragging it in the view no longer moves it.
    _tick(qtbot, table, 3, LOCKED)
    qtbot.waitUntil(lambda: guide.point_locked[3], timeout=3000)
    settle(window)
    driver.drag(driver.qt_pos(guide.points[3]), driver.qt_pos(guide.points[3] + [2.0, 1.0, 0]))
    assert np.allclose(guide.points, original), "a locked point does not move"
    # ...and unlocked, it does.
    _tick(qtbot, table, 3, LOCKED)
    qtbot.waitUntil(lambda: not guide.point_locked[3], timeout=3000)
    settle(window)
    driver.drag(driver.qt_pos(guide.points[3]), driver.qt_pos(guide.points[3] + [2.0, 1.0, 0]))
    assert not np.allclose(guide.points[3], original[3])

    # Hide point 0's handle: the view draws one handle fewer.
    n_handles = window.viewer.actors[guide.uid]["points"].GetMapper().GetInput().GetNumberOfPoints()
    _tick(qtbot, table, 0, VISIBLE)
    qtbot.waitUntil(lambda: not guide.point_visible[0], timeout=3000)
    shown = window.viewer.actors[guide.uid]["points"].GetMapper().GetInput().GetNumberOfPoints()
    assert shown == n_handles - 1


def _choose_from_popup(qtbot, text):
    """Click the entry ``text`` of the context menu that is about to open."""
    chosen = []

    def pick():
        menu = QApplication.activePopupWidget()
        if menu is None:
            QTimer.singleShot(50, pick)
            return
        for a in menu.actions():
            if a.text() == text:
                chosen.append(a.text())
                qtbot.mouseClick(menu, Qt.LeftButton, pos=menu.actionGeometry(a).center())
                return
        menu.close()

    QTimer.singleShot(50, pick)
    return chosen


def _right_click(tree, row):
    """The context-menu event a right-click on a row sends (QTest's clicks do not make one)."""
    from PySide6.QtGui import QContextMenuEvent

    pos = tree.visualItemRect(row).center()
    QApplication.sendEvent(tree.viewport(), QContextMenuEvent(QContextMenuEvent.Mouse, pos,
                                                             tree.viewport().mapToGlobal(pos)))


def test_folder_actions_show_hide_delete_all_in_one_undo_step(window, box_case, qtbot, monkeypatch):
    open_from_above(window, box_case)
    activate_window(window, qtbot)
    tree = window.data_tree
    guides = list(window.scene.guides)
    folder = tree.groups["guide"]

    chosen = _choose_from_popup(qtbot, "Hide all guide fibres")
    _right_click(tree, folder)
    qtbot.waitUntil(lambda: not any(g.visible for g in guides), timeout=5000)
    assert chosen == ["Hide all guide fibres"]
    assert all(tree.row_for(g).checkState(0) == Qt.Unchecked for g in guides)
    assert all(not window.viewer.actors[g.uid]["line"].GetVisibility() for g in guides)
    window.viewer.widget.setFocus()
    QTest.keyClick(window.viewer.widget, Qt.Key_Z, Qt.ControlModifier)  # one step brings all six back
    qtbot.waitUntil(lambda: all(g.visible for g in guides), timeout=3000)

    monkeypatch.setattr(QMessageBox, "question", staticmethod(lambda *a, **k: QMessageBox.Yes))
    outlines = list(window.scene.outlines)
    chosen = _choose_from_popup(qtbot, "Delete all attachment areas…")
    _right_click(tree, tree.groups["outline"])
    qtbot.waitUntil(lambda: not window.scene.outlines, timeout=5000)
    QTest.keyClick(window.viewer.widget, Qt.Key_Z, Qt.ControlModifier)
    qtbot.waitUntil(lambda: window.scene.outlines == outlines, timeout=3000)


def test_point_table_shows_coordinates_to_the_micrometre_without_exponents(window, qtbot, box_case):
    """A case in micrometres (or far from the origin) reads in full: three decimals, never 1.235e+04."""
    assert window.files.open_case_folder(box_case)
    guide = window.scene.guides[0]
    big = guide.points * 1000.0 + [12345.6789, -144.3712, 0.0]
    window.scene.set_points(guide, big)
    window.point_table.show_item(guide)
    table = window.point_table.table
    qtbot.waitUntil(lambda: table.rowCount() == len(big), timeout=3000)
    for col in (X, X + 1, X + 2):
        texts = [table.item(r, col).text() for r in range(table.rowCount())]
        assert all("e" not in t for t in texts), texts
        assert np.allclose([float(t) for t in texts], big[:, col - X], atol=5e-4, rtol=0)
        widest = max(table.fontMetrics().horizontalAdvance(t) for t in texts)
        assert table.columnWidth(col) >= widest, "the numbers are cut off"
        assert table.item(0, col).textAlignment() & Qt.AlignRight


def test_point_table_columns_fit_the_dock_at_the_default_size(qtbot, tmp_path):
    """At the window's own size, on real anatomy's coordinates (BodyParts3D: -102.711, 936.925), a label such as
    "insertion" and every coordinate read in full, with no scrolling."""
    from PySide6.QtCore import QSettings

    from musclegui.widgets.main_window import MainWindow
    from musclegui.widgets.panels.point_table import LABEL as LABEL_COL

    w = MainWindow(settings=QSettings(str(tmp_path / "s.ini"), QSettings.IniFormat), autosave_base=False)
    w.confirm_close = False
    w.show()          # the window's own default size and dock widths
    qtbot.waitExposed(w)
    iliacus = Path(__file__).resolve().parents[2] / "resources" / "samples" / "iliacus"
    if not (iliacus / "m0.vtk").exists():
        pytest.skip("the iliacus sample is not bundled")
    assert w.files.open_case_folder(iliacus)
    guide = w.scene.guides[0]
    w.editing.edit_points(guide)
    table = w.point_table.table
    qtbot.waitUntil(lambda: table.rowCount() == len(guide.points), timeout=3000)
    table.item(len(guide.points) - 1, LABEL_COL).setText("insertion")
    qtbot.waitUntil(lambda: guide.point_labels[-1] == "insertion", timeout=3000)
    QApplication.processEvents()
    fm = table.fontMetrics()
    assert table.horizontalScrollBar().maximum() == 0, "a column is out of sight"
    for col in range(table.columnCount()):
        texts = [table.item(r, col).text() for r in range(table.rowCount())]
        widest = max(fm.horizontalAdvance(t) for t in texts + [table.horizontalHeaderItem(col).text()])
        assert table.columnWidth(col) >= widest + 6, (table.horizontalHeaderItem(col).text(), widest)
    w.close()


def test_point_table_speaks_ras_or_lps_copies_pastes_and_locks_a_whole_item(window, box_case, qtbot):
    from PySide6.QtWidgets import QApplication

    from musclegui.widgets.panels.point_table import PointTable

    open_from_above(window, box_case)
    guide = window.scene.guides[1]
    panel = window.point_table
    panel.show_item(guide)
    table = panel.table
    qtbot.waitUntil(lambda: table.rowCount() == len(guide.points), timeout=3000)
    length = float(np.linalg.norm(np.diff(guide.points, axis=0), axis=1).sum())
    assert f"length {length:.1f} mm" in panel.title.text()
    original = guide.points.copy()
    # RAS, as Slicer shows it: x and y change sign in the table, the points stay LPS.
    panel.set_space("RAS")
    assert table.item(2, X).text() == f"{-original[2, 0]:.3f}"
    table.item(2, X).setText("-17.500")              # typed in RAS
    qtbot.waitUntil(lambda: guide.points[2, 0] == 17.5, timeout=3000)
    window.undo_stack.undo()
    assert np.allclose(guide.points, original)
    # The choice is remembered for the next window.
    assert PointTable(window.scene, window.undo_stack, settings=window.settings).space == "RAS"
    # Copy as CSV, paste elsewhere: the same points, one undo step.
    panel.copy_csv()
    text = QApplication.clipboard().text()
    assert text.splitlines()[0].startswith("label,x (RAS)") and len(text.splitlines()) == len(original) + 1
    other = window.scene.guides[2]
    panel.show_item(other)
    before = other.points.copy()
    assert panel.paste_text(text)
    assert np.allclose(other.points, original, atol=5e-4)
    window.undo_stack.undo()
    assert np.allclose(other.points, before)
    assert not panel.paste_text("these are not points")
    assert "nothing pasted" in panel.title.text() and np.allclose(other.points, before)
    # Lock and hide the whole item, and back.
    panel.lock_button.click()
    assert other.point_locked.all() and panel.lock_button.text() == "Unlock all"
    panel.lock_button.click()
    assert not other.point_locked.any()
    panel.show_button.click()
    assert not other.point_visible.any() and panel.show_button.text() == "Show all"
    window.undo_stack.undo()
    assert other.point_visible.all()
    panel.set_space("LPS")


def test_an_outlines_perimeter_and_area_are_in_the_table(window, box_case, qtbot):
    open_from_above(window, box_case)
    outline = window.scene.outlines[0]
    qtbot.waitUntil(lambda: outline.area is not None, timeout=10000)
    window.point_table.show_item(outline)
    title = window.point_table.title.text()
    assert "perimeter" in title and "area" in title
    area = float(title.split("area ")[1].split()[0])
    assert abs(area - outline.area.area) < 0.1
