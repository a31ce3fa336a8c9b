"""The window around the view: data tree, status bar, warnings, remembered layout, close prompt."""

from __future__ import annotations

import numpy as np
from PySide6.QtCore import QEvent, QSettings, Qt
from PySide6.QtWidgets import QMessageBox

from .conftest import settle
from musclegui.core.errors import Notice
from musclegui.core.parameters import Parameters


def test_data_tree_eye_colour_opacity_rename_delete(window, box_case):
    assert window.files.open_case_folder(box_case)
    tree = window.data_tree
    guide = window.scene.guides[0]
    row = tree.row_for(guide)
    row.setCheckState(0, Qt.Unchecked)                 # the eye toggle
    assert not guide.visible
    assert all(not a.GetVisibility() for a in window.viewer.actors[guide.uid].values())
    row.setCheckState(0, Qt.Checked)
    assert guide.visible and window.viewer.actors[guide.uid]["line"].GetVisibility()

    muscle = window.scene.muscle
    spin = tree.itemWidget(tree.row_for(muscle), 2)
    spin.setValue(0.8)
    assert window.viewer.actors[muscle.uid]["mesh"].GetProperty().GetOpacity() == 0.8
    window.scene.set_style(muscle, colour=(0.1, 0.2, 0.3))
    assert np.allclose(window.viewer.actors[muscle.uid]["mesh"].GetProperty().GetColor(), (0.1, 0.2, 0.3))

    tree.renameRequested.emit(guide, "medial")
    assert guide.name == "medial" and "medial" in tree.row_for(guide).text(0)
    tree.deleteRequested.emit(guide)
    assert guide not in window.scene and guide.uid not in window.viewer.actors
    window.undo_stack.undo()
    assert window.scene.guides[0] is guide and guide.uid in window.viewer.actors
    window.undo_stack.undo()
    assert guide.name == "Guide 0"


def test_status_bar_shows_coordinates_under_the_cursor(window, driver, box_case, qtbot):
    assert window.files.open_case_folder(box_case)
    window.viewer.plotter.view_xy()
    window.viewer.fit_camera()
    settle(window)

    def reading(prefix):
        window.coords.setText("")
        # The hover picker is throttled: move until a reading shows up.
        qtbot.waitUntil(lambda: (driver.send(QEvent.MouseMove, driver.qt_pos([20, 10, 10]), buttons=Qt.NoButton),
                                 window.coords.text().startswith(prefix))[1], timeout=5000)
        text = window.coords.text()
        return [float(v) for v in text.split()[2::2]]

    x, y, z = reading("LPS x ")
    assert abs(x - 20) < 0.5 and abs(y - 10) < 0.5 and abs(z - 10) < 1e-3
    # In the table's other system (Slicer's RAS) the readout follows it: x and y change sign.
    window.point_table.set_space("RAS")
    x, y, z = reading("RAS x ")
    assert abs(x + 20) < 0.5 and abs(y + 10) < 0.5 and abs(z - 10) < 1e-3
    window.point_table.set_space("LPS")


def test_clicking_a_warning_focuses_the_camera(window, qtbot, box_case):
    assert window.files.open_case_folder(box_case)
    dec = window.runner.run_sync()
    window.runs.show_result(dec)
    fibre = dec.fibres[7]
    window.warnings.focus_warning(("notice", Notice("test", "about fibre 7", fibres=(7,))))
    focal = np.array(window.viewer.plotter.renderer.GetActiveCamera().GetFocalPoint())
    lo, hi = fibre.min(axis=0), fibre.max(axis=0)
    assert np.linalg.norm(focal - (lo + hi) / 2) < 1e-6
    # Through the list itself: guide problems are entries too.
    g = window.scene.guides[2]
    pts = g.points.copy()
    pts[1, 2] += 2.0
    window.scene.set_points(g, pts)
    window.editing.check_guides()
    row = window.log_panel.warnings.item(0)
    assert "off the muscle" in row.text()
    window.log_panel.warnings.itemClicked.emit(row)
    focal = np.array(window.viewer.plotter.renderer.GetActiveCamera().GetFocalPoint())
    assert np.linalg.norm(focal - pts[1]) < 1e-6


def test_layout_and_recent_files_are_remembered(qtbot, tmp_path, box_case):
    from musclegui.widgets.main_window import MainWindow

    settings = QSettings(str(tmp_path / "s.ini"), QSettings.IniFormat)
    w = MainWindow(settings=settings, autosave_base=False)
    w.confirm_close = False
    w.show()
    qtbot.waitExposed(w)
    w.files.open_case_folder(box_case)
    w.log_dock.hide()
    w.close()
    w2 = MainWindow(settings=QSettings(str(tmp_path / "s.ini"), QSettings.IniFormat), autosave_base=False)
    w2.confirm_close = False
    w2.show()
    qtbot.waitExposed(w2)
    try:
        assert w2.files.recent_files()[0] == str(box_case)
        assert not w2.log_dock.isVisible()
    finally:
        w2.close()


def test_closing_with_unsaved_edits_asks(window, box_case, monkeypatch):
    assert window.files.open_case_folder(box_case)
    window.session.reverse_guide(window.scene.guides[0])
    window.confirm_close = True
    asked = []
    monkeypatch.setattr(QMessageBox, "question", lambda *a, **k: asked.append(a) or QMessageBox.Cancel)
    window.close()
    assert asked and window.isVisible()   # Cancel keeps the window open
    monkeypatch.setattr(QMessageBox, "question", lambda *a, **k: QMessageBox.Discard)
    window.close()
    assert not window.isVisible()


def test_parameters_panel_split_gaps_tooltips_and_defaults(window):
    panel = window.parameters
    seen = []
    panel.changed.connect(seen.append)
    editor = panel.editors["split_gaps"]
    editor.setText("2, 0")
    editor.editingFinished.emit()
    assert panel.parameters().split_gaps == (0, 2) and seen[-1].split_gaps == (0, 2)
    editor.setText("two")
    editor.editingFinished.emit()
    assert "split gaps" in panel.error.text() and panel.parameters().split_gaps == (0, 2)
    # Every parameter explains itself, and the thesis defaults come back in one click.
    assert all(w.toolTip() for w in panel.editors.values())
    panel.restore_defaults()
    assert panel.parameters() == Parameters() and editor.text() == ""
