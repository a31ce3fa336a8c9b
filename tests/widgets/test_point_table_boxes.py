"""The point table's Lock and Show columns: every cell has a check box, and ticking one locks the point."""

from __future__ import annotations

from PySide6.QtCore import Qt

from .conftest import open_from_above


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
