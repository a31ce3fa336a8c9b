"""Placing a new guide or outline and editing one's points, by key and mouse: Escape before any point
leaves no empty item, clicks that miss say why, and Escape leaves editing one step at a time."""

from __future__ import annotations

from PySide6.QtCore import QPointF, Qt

from .conftest import open_from_above, run_and_settle, settle
from tests.helpers.gui import activate_window, click_row
from tests.helpers.gui import shortcut as _shortcut

TOP = 10.0  # z of the box muscle's top face
BONE_TOP = 15.0  # z of the START bone's top face (x in -8..0)

_activate = activate_window


def _tree_labels(window):
    tree = window.data_tree
    return [tree.groups[k].child(i).text(0) for k in tree.groups for i in range(tree.groups[k].childCount())]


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
