"""The 3D view as a user sees it (issue 9: 1, 2, 5-8, 10, 11, 13): colours, highlights, markers, camera.

Every test drives the window with real Qt mouse and key events and reads back
what the view draws: the colours the mapper gives each fibre, the markers'
positions and the rendered pixels.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pyvista as pv
import pytest
from PySide6.QtCore import QEvent, QPoint, QPointF, Qt
from PySide6.QtGui import QWheelEvent
from PySide6.QtTest import QTest
from PySide6.QtWidgets import QApplication

from .conftest import activate, open_from_above, settle, surface_distance
from musclegui.core import GROUPS, load_case
from musclegui.core.errors import Notice
from musclegui.core.model import Side
from musclegui.widgets.view.camera import view_vectors

SAMPLES = Path(__file__).resolve().parents[2] / "resources" / "samples"
TOP = 10.0  # z of the box muscle's top face


@pytest.fixture(scope="session")
def two_head():
    path = SAMPLES / "two_head"
    if not (path / "m0.vtk").exists():
        pytest.skip("the two_head sample is not bundled")
    return path


def _press_run(window, qtbot, timeout=120000):
    """F5 as the user presses it (the shortcut, not a method call)."""
    activate(window, qtbot)
    with qtbot.waitSignal(window.runner.finished, timeout=timeout) as blocker:
        QTest.keyClick(window.viewer.widget, Qt.Key_F5)
    settle(window)
    return blocker.args[0]


def _fibre_actor(window):
    return window.viewer.actors[window.scene.result.uid]["fibres"]


def _drawn_colours(window) -> tuple[np.ndarray, np.ndarray]:
    """(fibre index, RGB the mapper gives it) for every drawn fibre cell."""
    actor = _fibre_actor(window)
    mapper = actor.GetMapper()
    data = mapper.GetInput()
    colours = mapper.MapScalars(1.0)
    from vtk.util.numpy_support import vtk_to_numpy

    rgb = vtk_to_numpy(colours)[:, :3].astype(int)
    ids = vtk_to_numpy(data.GetCellData().GetArray("fibre")).astype(int)
    assert len(rgb) == len(ids), "the colours are per cell"
    return ids, rgb


def _lut_colour(window, value) -> np.ndarray:
    lut = _fibre_actor(window).GetMapper().GetLookupTable()
    rgb = [0.0, 0.0, 0.0]
    lut.GetColor(float(value), rgb)
    return np.round(np.array(rgb) * 255).astype(int)


def _assert_coloured_by(window, dec, array):
    ids, rgb = _drawn_colours(window)
    values = np.asarray(getattr(dec, array))[ids]
    expected = np.array([_lut_colour(window, v) for v in values])
    assert np.abs(rgb - expected).max() <= 1
    # One colour per category, as many as there are categories drawn.
    assert len({tuple(c) for c in rgb}) == len(set(values.tolist())) > 1


def _image(window) -> np.ndarray:
    return window.viewer.screenshot()[:, :, :3].astype(int)


def _pixel_box(window, world, radius=8):
    """Slices (rows, cols) of the screenshot around a world point."""
    x, y = window.viewer.world_to_display(world)[0]
    h = window.viewer.plotter.GetRenderWindow().GetSize()[1]
    r, c = int(round(h - 1 - y)), int(round(x))
    return slice(max(r - radius, 0), r + radius + 1), slice(max(c - radius, 0), c + radius + 1)


def _changed_near(before, after, box) -> int:
    rows, cols = box
    return int(np.sum(np.abs(after[rows, cols] - before[rows, cols]).sum(axis=-1) > 30))


def _hover_to(window, qtbot, driver, pos):
    """Move the mouse there and wait until the view has handled the hover."""
    driver.send(QEvent.MouseMove, pos, buttons=Qt.NoButton)
    qtbot.waitUntil(lambda: not window.viewer.interaction._hover_timer.isActive(), timeout=2000)
    settle(window)




# --------------------------------------------------------------- defect 1
def test_layer_and_group_colours_hold_after_a_second_run(window, qtbot, two_head):
    assert window.files.open_case_folder(two_head)
    dec1 = _press_run(window, qtbot)
    _assert_coloured_by(window, dec1, "layer")
    dec2 = _press_run(window, qtbot)          # nothing changed: the same colours
    assert dec2 is not dec1
    _assert_coloured_by(window, dec2, "layer")
    window.inspect.colour_by.setCurrentText("Group")
    settle(window)
    _assert_coloured_by(window, dec2, "group")
    dec3 = _press_run(window, qtbot)
    _assert_coloured_by(window, dec3, "group")
    window.inspect.colour_by.setCurrentText("Layer")
    settle(window)
    _assert_coloured_by(window, dec3, "layer")


# --------------------------------------------------------------- defect 2
def test_areas_are_named_by_side_and_number_within_the_side(window, qtbot, driver, two_head):
    case = load_case(two_head)
    labels = {side: {f"{side.name} {a.index}" for a in case.areas if a.side is side} for side in Side}
    assert window.files.open_case_folder(two_head)
    dec = _press_run(window, qtbot)
    window.scene.set_style(window.scene.muscle, visible=False)
    window.viewer.plotter.view_xy()
    window.viewer.fit_camera()
    settle(window)
    top = np.flatnonzero(dec.group == GROUPS.index("top"))
    f = dec.fibres[int(top[len(top) // 2])]
    with qtbot.waitSignal(window.viewer.fibrePicked, timeout=5000):
        driver.click(f[len(f) // 2])
    text = window.inspect.picked.text()
    shown_start = [l for l in labels[Side.START] if f"starts on {l}," in text]
    shown_end = [l for l in labels[Side.END] if f"ends on {l}<" in text]
    assert len(shown_start) == 1 and len(shown_end) == 1, text
    # The legends list exactly the areas of their side.
    for choice, side in (("Start area", Side.START), ("End area", Side.END)):
        window.inspect.colour_by.setCurrentText(choice)
        settle(window)
        legend = window.viewer.builder.results.legend
        entries = set(legend.content.names)
        assert legend.content.title == choice and entries and entries <= labels[side], (choice, entries)
    # Every legend text is white on the dark box (the swatch alone carries the colour, so a dark
    # category colour does not make its name unreadable), and each swatch shows its fibres' colour.
    window.inspect.colour_by.setCurrentText("Layer")
    settle(window)
    legend = window.viewer.builder.results.legend
    lut = window.viewer.builder.fibre_actor().GetMapper().GetLookupTable()
    for k, colour in enumerate(legend.content.colours):
        rgb = [0.0, 0.0, 0.0]
        lut.GetColor(float(k), rgb)
        assert np.allclose(colour, rgb, atol=1 / 255), (k, colour, rgb)
    _legend_on_screen(window, legend)


def _legend_on_screen(window, legend):
    """The legend as drawn: each swatch in full in its colour, light text beside, on a dark box."""
    from musclegui.widgets.view.legend import SWATCH

    img = _image(window)
    x, y, w, h = legend.rect(window.viewer.plotter.renderer.GetSize())
    box = img[img.shape[0] - (y + h):img.shape[0] - y, x:x + w]
    for rgb in legend.content.colours:
        same = (np.abs(box - np.round(np.asarray(rgb) * 255)).max(axis=-1) <= 2).sum()
        assert same >= SWATCH * SWATCH, (rgb, same)
    light = box.min(axis=-1) > 200
    assert light.sum() > 20 * (1 + len(legend.content.names)), "the names are missing or not light"
    assert np.median(box.max(axis=-1)) < 90, "the box behind the names is not dark"


# --------------------------------------------------------------- defect 5
def _edit_guide(window, driver, box_case):
    open_from_above(window, box_case)
    guide = window.editing.new_guide()
    for p in ([6, 6, TOP], [20, 6, TOP], [34, 6, TOP]):
        driver.click(p)
    driver.key(Qt.Key_Return)
    settle(window)
    return guide


def test_hovering_a_point_highlights_it(window, qtbot, driver, box_case):
    guide = _edit_guide(window, driver, box_case)
    p = guide.points[1]
    away = driver.qt_pos([20, 16, TOP])
    _hover_to(window, qtbot, driver, away)
    before = _image(window)
    assert window.viewer.overlay_point("hover") is None
    _hover_to(window, qtbot, driver, driver.qt_pos(p))
    assert np.allclose(window.viewer.overlay_point("hover"), p)
    after = _image(window)
    assert _changed_near(before, after, _pixel_box(window, p, 14)) > 10
    # Leaving the point takes the highlight away again.
    _hover_to(window, qtbot, driver, away)
    assert window.viewer.overlay_point("hover") is None


def test_selected_point_is_shown_and_delete_removes_that_point(window, qtbot, driver, box_case):
    guide = _edit_guide(window, driver, box_case)
    _hover_to(window, qtbot, driver, driver.qt_pos([20, 16, TOP]))
    assert np.allclose(window.viewer.overlay_point("selected"), guide.points[2])   # the last one placed
    before = _image(window)
    target = guide.points[1].copy()
    driver.click(target)                       # press and release on the handle: select
    settle(window)
    assert np.allclose(window.viewer.overlay_point("selected"), target)
    _hover_to(window, qtbot, driver, driver.qt_pos([20, 16, TOP]))   # no hover marker in the picture
    after = _image(window)
    assert _changed_near(before, after, _pixel_box(window, target, 14)) > 10
    driver.key(Qt.Key_Delete)
    assert len(guide.points) == 2
    assert not np.any(np.all(np.isclose(guide.points, target), axis=1))
    assert window.viewer.overlay_point("selected") is None   # nothing selected: Delete does nothing
    driver.key(Qt.Key_Delete)
    assert len(guide.points) == 2


def test_the_point_selected_in_the_view_and_in_the_table_is_one(window, qtbot, driver, box_case):
    # As in Slicer's Markups: clicking a point in the view selects its row in the control-point
    # table, and clicking a row selects that point in the view, where Delete then removes it.
    guide = _edit_guide(window, driver, box_case)
    table = window.point_table.table
    assert window.point_table.item is guide and table.rowCount() == 3
    driver.click(guide.points[1].copy())
    settle(window)
    qtbot.waitUntil(lambda: table.currentRow() == 1, timeout=3000)
    first = guide.points[0].copy()
    rect = table.visualItemRect(table.item(0, 1))
    QTest.mouseClick(table.viewport(), Qt.LeftButton, Qt.NoModifier, rect.center())
    qtbot.waitUntil(lambda: window.viewer.overlay_point("selected") is not None
                    and np.allclose(window.viewer.overlay_point("selected"), first), timeout=3000)
    driver.key(Qt.Key_Delete)
    assert len(guide.points) == 2
    assert not np.any(np.all(np.isclose(guide.points, first), axis=1))


def test_placement_preview_snaps_to_the_surface_under_the_cursor(window, qtbot, driver, box_case):
    open_from_above(window, box_case)
    window.editing.new_guide()
    _hover_to(window, qtbot, driver, QPointF(4, 4))   # background
    assert window.viewer.overlay_point("preview") is None
    before = _image(window)
    target = np.array([18.0, 12.0, TOP])
    _hover_to(window, qtbot, driver, driver.qt_pos(target))
    p = window.viewer.overlay_point("preview")
    assert p is not None
    assert surface_distance(window.scene.muscle.mesh, p)[0] < 1e-6
    assert np.linalg.norm(p[:2] - target[:2]) < 0.5
    assert _changed_near(before, _image(window), _pixel_box(window, target, 10)) > 5
    _hover_to(window, qtbot, driver, QPointF(4, 4))
    assert window.viewer.overlay_point("preview") is None


def test_point_handles_stand_out_from_their_line(window, driver, box_case):
    guide = _edit_guide(window, driver, box_case)
    actors = window.viewer.actors[guide.uid]
    line = np.array(actors["line"].GetProperty().GetColor())
    handles = actors["points"].GetProperty()
    assert np.abs(np.array(handles.GetColor()) - line).max() > 0.2
    assert handles.GetPointSize() > actors["line"].GetProperty().GetLineWidth()


# --------------------------------------------------------------- defect 6
def _yellow(img, box) -> int:
    rows, cols = box
    px = img[rows, cols]
    return int(np.sum((px[..., 0] > 170) & (px[..., 1] > 140) & (px[..., 2] < 110)))


def test_picked_fibre_is_highlighted(window, qtbot, driver, box_case):
    assert window.files.open_case_folder(box_case)
    window.scene.set_style(window.scene.muscle, visible=False)
    dec = _press_run(window, qtbot)
    window.inspect.colour_by.setCurrentText("Group")
    window.viewer.plotter.view_xy()
    window.viewer.fit_camera()
    settle(window)
    top = np.flatnonzero(dec.group == GROUPS.index("top"))
    f = dec.fibres[int(top[len(top) // 2])]
    mid = f[len(f) // 2]
    before = _image(window)
    with qtbot.waitSignal(window.viewer.fibrePicked, timeout=5000) as blocker:
        driver.click(mid)
    settle(window)
    picked = blocker.args[0]
    assert list(window.viewer.highlighted) == [picked]
    box = _pixel_box(window, mid, 6)
    assert _yellow(_image(window), box) > _yellow(before, box) + 5
    driver.key(Qt.Key_Escape)
    assert len(window.viewer.highlighted) == 0


def _click_warning(window, qtbot, text):
    lst = window.log_panel.warnings
    window.log_panel.setCurrentWidget(lst)
    window.log_dock.raise_()
    settle(window)
    row = next(lst.item(i) for i in range(lst.count()) if lst.item(i).text() == text)
    rect = lst.visualItemRect(row)
    QTest.mouseClick(lst.viewport(), Qt.LeftButton, Qt.NoModifier, rect.center())
    settle(window)


def test_a_warning_isolates_its_bottom_fibre(window, qtbot, box_case):
    assert window.files.open_case_folder(box_case)
    dec = _press_run(window, qtbot)
    window.viewer.plotter.view_xy()   # from above: the bottom fibres lie under all the others
    window.viewer.fit_camera()
    settle(window)
    bottom = np.flatnonzero(dec.group == GROUPS.index("bottom"))
    i = int(bottom[len(bottom) // 2])
    window.log_panel.set_warnings("result", [(f"Fibre {i} is doubtful", ("fibre", i))])
    mid = dec.fibres[i][len(dec.fibres[i]) // 2]
    before = _image(window)
    _click_warning(window, qtbot, f"Fibre {i} is doubtful")
    assert list(window.viewer.highlighted) == [i]
    assert _fibre_actor(window).GetProperty().GetOpacity() < 0.2   # the others fade out
    box = _pixel_box(window, mid, 5)
    assert _yellow(_image(window), box) > _yellow(before, box) + 5


def test_a_guide_warning_selects_its_guide(window, qtbot, box_case):
    assert window.files.open_case_folder(box_case)
    guide = window.scene.guides[1]
    window.log_panel.set_warnings("result", [("Guide 1 doubles back", ("guide", guide.uid, None))])
    _click_warning(window, qtbot, "Guide 1 doubles back")
    assert window.data_tree.scene_item(window.data_tree.currentItem()) is guide
    assert window.guide_list.current() is guide
    assert window.viewer.tool is not None and window.viewer.tool.item is guide


# --------------------------------------------------------------- defect 7
def test_bend_overlay_follows_the_layer_switches(window, qtbot, box_case):
    assert window.files.open_case_folder(box_case)
    dec = _press_run(window, qtbot)
    inner = np.flatnonzero(dec.group == GROUPS.index("inner"))
    layers = sorted(set(dec.layer[inner].tolist()))
    assert len(layers) >= 2
    hidden_layer = layers[0]
    bent = inner[dec.layer[inner] == hidden_layer][:3]
    kept = inner[dec.layer[inner] == layers[1]][:2]
    flags = np.zeros(dec.n_fibres, bool)
    flags[np.concatenate([bent, kept])] = True
    window.runs.show_result(dataclasses.replace(dec, start_exceeds=flags, end_exceeds=np.zeros_like(flags)))
    settle(window)

    def overlay_cells():
        actor = window.viewer.actors[window.scene.result.uid].get("exceeding")
        return 0 if actor is None else actor.GetMapper().GetInput().GetNumberOfCells()

    assert overlay_cells() == len(bent) + len(kept)
    window.inspect.set_inner_layers(set(layers) - {hidden_layer})
    settle(window)
    assert overlay_cells() == len(kept)
    window.inspect.set_inner_layers(set(layers))
    settle(window)
    assert overlay_cells() == len(bent) + len(kept)


# --------------------------------------------------------------- defect 8
def test_splits_are_listed_and_a_click_focuses_one(window, qtbot, two_head):
    assert window.files.open_case_folder(two_head)
    dec = _press_run(window, qtbot)
    assert dec.splits, "two_head splits between its heads"
    panel = window.warnings.splits
    window.log_panel.setCurrentWidget(panel)
    assert window.log_panel.tabText(window.log_panel.indexOf(panel)) == f"Splits ({len(dec.splits)})"
    settle(window)
    table = panel.table
    assert table.rowCount() == len(dec.splits)
    k = len(dec.splits) - 1
    s = dec.splits[k]
    assert [table.item(k, c).text() for c in range(4)] == [str(s.slice), f"{s.gap}–{s.gap + 1}",
                                                            f"{s.t_a:.3f}", f"{s.t_b:.3f}"]
    window.viewer.standard_view("anterior")
    QTest.mouseClick(table.viewport(), Qt.LeftButton, Qt.NoModifier, table.visualItemRect(table.item(k, 0)).center())
    settle(window)
    focal = np.array(window.viewer.plotter.renderer.GetActiveCamera().GetFocalPoint())
    slice_pts = np.vstack([dec.top_grid[:, s.slice], [s.edge_a, s.edge_b]])
    assert np.linalg.norm(focal - slice_pts.mean(axis=0)) < 0.5 * np.ptp(slice_pts, axis=0).max() + 1e-6
    assert "split" in window.viewer.builder._overlays


def test_a_reopened_project_shows_its_splits_grid_and_warnings(window, qtbot, two_head, tmp_path):
    """A project saved with its result, reopened, looks as after the run: splits drawn and listed, grid, warnings."""
    assert window.files.open_case_folder(two_head)
    dec = _press_run(window, qtbot)
    assert dec.splits and dec.notices, "two_head splits and has trust notices"
    warnings = [window.log_panel.warnings.item(i).text() for i in range(window.log_panel.warnings.count())]
    assert window.files.save_project(tmp_path / "saved")
    assert window.files.open_case_folder(box_case_path(tmp_path))       # something else in between
    assert window.warnings.splits.table.rowCount() == 0
    assert window.files.open_case_folder(tmp_path / "saved")
    settle(window)
    res = window.scene.result
    assert res is not None and res.from_file
    actors = window.viewer.actors[res.uid]
    assert "splits" in actors
    assert pv_cells(actors["splits"]) == len(dec.splits)
    panel = window.warnings.splits
    assert panel.table.rowCount() == len(dec.splits)
    assert window.log_panel.tabText(window.log_panel.indexOf(panel)) == f"Splits ({len(dec.splits)})"
    window.inspect.switches["show_top_grid"].setChecked(True)
    settle(window)
    assert pv_cells(window.viewer.actors[res.uid]["top_grid"]) > 0
    assert [window.log_panel.warnings.item(i).text() for i in range(window.log_panel.warnings.count())] == warnings
    _assert_coloured_by(window, res.decomposition, "layer")


def box_case_path(tmp_path):
    from .casegen import write_box_case
    return write_box_case(tmp_path / "other")


def pv_cells(actor) -> int:
    return actor.GetMapper().GetInput().GetNumberOfCells()


# -------------------------------------------------------------- defect 10
def test_parameters_fit_the_dock_at_the_default_size(qtbot, tmp_path):
    from PySide6.QtCore import QSettings

    from musclegui.widgets.main_window import MainWindow

    w = MainWindow(settings=QSettings(str(tmp_path / "s.ini"), QSettings.IniFormat), autosave_base=False)
    w.confirm_close = False
    w.show()          # the window's own default size and dock widths
    qtbot.waitExposed(w)
    w.params_dock.raise_()
    settle(w)
    scroll = w.params_dock.widget()
    view = scroll.viewport()
    assert scroll.horizontalScrollBar().maximum() == 0
    for name, editor in w.parameters.editors.items():
        right = editor.mapTo(view, QPoint(editor.width(), 0)).x()
        assert right <= view.width() + 1, name
        assert editor.width() >= editor.minimumSizeHint().width(), name
    from PySide6.QtWidgets import QLabel

    for label in w.parameters.findChildren(QLabel):
        if label.text() and label.isVisible() and label.wordWrap():
            assert label.height() >= label.heightForWidth(label.width()) - 1, label.text()
    w.close()


def test_status_text_and_log_and_help_read_right(window, qtbot):
    window.tool_label.setText("Editing Guide 0: drag points, Ctrl+click inserts, right-click or Delete removes, "
                              "Enter finishes, Escape stops, and a few more words that do not fit anywhere")
    window.coords.setText("x 123.45  y 678.90  z 12.34")
    settle(window)
    label_right = window.tool_label.mapTo(window, QPoint(window.tool_label.width(), 0)).x()
    coords_left = window.coords.mapTo(window, QPoint(0, 0)).x()
    assert label_right <= coords_left
    for i in range(300):
        window.log(f"line {i}")
    settle(window)
    bar = window.log_panel.text.verticalScrollBar()
    assert bar.maximum() > 0 and bar.value() == bar.maximum()
    activate(window, qtbot)
    QTest.keyClick(window, Qt.Key_F1)
    qtbot.waitUntil(lambda: getattr(window, "help_box", None) is not None
                    and window.help_box.isVisible(), timeout=3000)
    text = window.help_box.text()
    for chunk in text.split("\n\n"):
        assert "\n" not in chunk.strip(), chunk   # paragraphs, wrapped by the dialog
    assert "Ctrl+R" in text and "Ctrl+1" in text
    window.help_box.close()


def test_a_picked_fibres_status_line_fits_beside_the_readout(window, qtbot, box_case):
    """Clicking a fibre's warning says which fibre in the status bar, in one line that is not cut off."""
    assert window.files.open_case_folder(box_case)
    window.parameters.editors["pennation_threshold"].setValue(5.0)
    window.parameters.editors["max_rounds"].setValue(0)
    dec = _press_run(window, qtbot)
    window.coords.setText("x 123.45  y 678.90  z 12.34")
    i = int(dec.exceeding[0])
    _click_warning(window, qtbot, window.log_panel.warnings.item(
        next(k for k in range(window.log_panel.warnings.count())
             if window.log_panel.warnings.item(k).data(Qt.UserRole) == ("fibre", i))).text())
    settle(window)
    message = window.statusBar().currentMessage()
    assert message.startswith(f"Fibre {i}")
    sb = window.statusBar()
    permanent = [w for w in (window.stale_label, window.coords, window.progress, window.cancel_button)
                 if w.isVisible() and w.width() > 0]
    room = min(w.mapTo(sb, QPoint(0, 0)).x() for w in permanent)
    assert sb.fontMetrics().horizontalAdvance(message) < room, (message, room)


def test_guide_list_after_a_reorder_names_positions(window, box_case):
    assert window.files.open_case_folder(box_case)
    g = window.scene.guides
    window.scene.reorder_guides([g[1], g[0]] + g[2:])
    rows = [window.guide_list.list.item(i).text() for i in range(window.guide_list.list.count())]
    for i, text in enumerate(rows):
        assert text.startswith(f"Guide {i} ") or text.startswith(f"{i}: "), text
        assert not (text.startswith(f"{i}: Guide ") and not text.startswith(f"{i}: Guide {i} ")), text


def test_legend_stays_put_between_runs(window, qtbot, two_head):
    assert window.files.open_case_folder(two_head)
    _press_run(window, qtbot)
    legend = window.viewer.builder.results.legend
    pos1 = legend.rect(window.viewer.plotter.renderer.GetSize())
    _press_run(window, qtbot)
    legend2 = window.viewer.builder.results.legend
    assert legend2.rect(window.viewer.plotter.renderer.GetSize()) == pos1
    assert len(legend2.content.names) >= 3
    _legend_on_screen(window, legend2)
    # A resized view keeps the legend in its corner at its size.
    window.resize(1000, 700)
    settle(window)
    size = window.viewer.plotter.renderer.GetSize()
    x, y, w, h = legend2.rect(size)
    assert (w, h) == pos1[2:] and x + w < size[0] and y + h < size[1]
    _legend_on_screen(window, legend2)


def test_colour_bar_stays_after_a_second_run_with_readable_labels_beside_it(window, qtbot, box_case):
    """Bend colouring: the bar is there after every run, no label on the colours, labels light on a dark box."""
    from musclegui.widgets.view.legend import ColourBar

    assert window.files.open_case_folder(box_case)
    window.inspect.colour_by.setCurrentText("Bend angle")
    for run in range(2):                    # the second run reuses the fibre actor
        dec = _press_run(window, qtbot)
        bar = window.viewer.builder.results.legend
        assert isinstance(bar, ColourBar), f"no colour bar after run {run + 1}"
        assert window.viewer.plotter.renderer.HasViewProp(bar.actor)
    assert bar.content.title == "Bend (°)" and bar.content.lo == 0.0
    assert bar.content.hi >= np.degrees(max(dec.start_angle.max(), dec.end_angle.max())) - 1e-9
    settle(window)
    img = _image(window)
    x, y, w, h = bar.bar_rect(window.viewer.plotter.renderer.GetSize())
    rows = slice(img.shape[0] - (y + h), img.shape[0] - y)
    colours = img[rows, x:x + w]
    # The colours as the fibres have them: the lookup table's, the highest value at the top.
    lut = window.viewer.builder.fibre_actor().GetMapper().GetLookupTable()
    for value, row in ((bar.content.lo, -1), (bar.content.hi, 0)):
        rgb = [0.0, 0.0, 0.0]
        lut.GetColor(value, rgb)
        assert np.abs(colours[row, w // 2] - np.round(np.asarray(rgb) * 255)).max() <= 2, (value, colours[row, w // 2])
    light = img.min(axis=-1) > 170          # label text; also a bone seen behind an unboxed label
    assert not light[rows, x:x + w].any(), "a label is drawn on the colours"
    beside = light[rows, x + w:x + w + 30]
    assert beside.sum() > 30, "the labels beside the bar are missing or too dark to read"
    # Thin text on a dark box: few light pixels. (Unboxed, the bone behind the labels fills the column.)
    assert beside.mean() < 0.15, beside.mean()
    # Layer colouring again: the legend replaces the bar.
    window.inspect.colour_by.setCurrentText("Layer")
    settle(window)
    assert not window.viewer.plotter.renderer.HasViewProp(bar.actor)
    assert window.viewer.builder.results.legend.content.title == "Layer"


def test_bend_colouring_follows_each_results_largest_bend_on_the_reused_actor(window, box_case):
    """A live re-run whose largest bend is over the threshold and differs: same actor, the new range everywhere."""
    import dataclasses

    assert window.files.open_case_folder(box_case)
    window.viewer.set_result_options(colour_by="Bend angle")
    base = window.runner.run_sync()
    threshold = np.degrees(base.params.pennation_threshold)
    highs = []
    actors = []
    for factor in (1.0, 1.5):
        # Every bend scaled so that the largest lies over the threshold by a different amount.
        scale = factor * 1.2 * threshold / np.degrees(max(base.start_angle.max(), base.end_angle.max()))
        dec = dataclasses.replace(base, start_angle=base.start_angle * scale, end_angle=base.end_angle * scale)
        window.runs.show_result(dec)
        settle(window)
        actor = window.viewer.builder.fibre_actor()
        hi = float(np.degrees(max(dec.start_angle.max(), dec.end_angle.max())))
        assert actor.GetMapper().GetScalarRange() == pytest.approx((0.0, hi))
        assert actor.GetMapper().GetLookupTable().GetRange() == pytest.approx((0.0, hi))
        bar = window.viewer.builder.results.legend
        assert bar.content.hi == pytest.approx(hi) and bar.content.lo == 0.0
        # The bar's top colour is the lookup table's colour of the largest bend.
        rgb = [0.0, 0.0, 0.0]
        actor.GetMapper().GetLookupTable().GetColor(hi, rgb)
        assert np.allclose(bar.content.colours[-1], rgb, atol=1 / 255)
        highs.append(hi)
        actors.append(actor)
    assert highs[1] > highs[0] + 1.0
    assert actors[1] is actors[0], "a new range alone does not need a new actor"


# -------------------------------------------------------------- defect 11
def _direction(window):
    cam = window.viewer.plotter.renderer.GetActiveCamera()
    d = np.array(cam.GetPosition()) - np.array(cam.GetFocalPoint())
    return d / np.linalg.norm(d), np.array(cam.GetViewUp())


@pytest.mark.parametrize("key,mods,view", [(Qt.Key_1, Qt.NoModifier, "anterior"),
                                           (Qt.Key_1, Qt.ControlModifier, "posterior"),
                                           (Qt.Key_3, Qt.NoModifier, "left"),
                                           (Qt.Key_3, Qt.ControlModifier, "right"),
                                           (Qt.Key_7, Qt.NoModifier, "superior"),
                                           (Qt.Key_7, Qt.ControlModifier, "inferior")])
def test_standard_view_keys(window, qtbot, box_case, key, mods, view):
    assert window.files.open_case_folder(box_case)
    window.viewer.plotter.view_isometric()
    activate(window, qtbot)
    QTest.keyClick(window.viewer.widget, key, mods)
    settle(window)
    to_cam, up = view_vectors(view, window.scene.space)
    d, u = _direction(window)
    assert np.allclose(d, to_cam, atol=1e-6) and np.allclose(u, up, atol=1e-6)


def test_toolbar_views_and_reset_orientation(window, qtbot, box_case, box_sample):
    assert window.files.open_case_folder(box_case)
    window.act_view_superior.trigger()
    settle(window)
    assert np.allclose(_direction(window)[0], view_vectors("superior", window.scene.space)[0])
    cam = window.viewer.plotter.renderer.GetActiveCamera()
    cam.Azimuth(40)
    cam.Elevation(25)
    activate(window, qtbot)
    QTest.keyClick(window.viewer.widget, Qt.Key_R, Qt.ControlModifier)
    settle(window)
    anterior = view_vectors("anterior", window.scene.space)
    assert np.allclose(_direction(window)[0], anterior[0], atol=1e-6)
    # Opening another case starts from the standard view, not the old camera.
    cam.Azimuth(70)
    assert window.files.open_case_folder(box_sample)
    settle(window)
    assert np.allclose(_direction(window)[0], view_vectors("anterior", window.scene.space)[0], atol=1e-6)


def test_importing_a_bone_brings_it_into_view_keeping_the_orientation(window, box_case, tmp_path):
    import pyvista as pv

    assert window.files.open_case_folder(box_case)
    cam = window.viewer.plotter.renderer.GetActiveCamera()
    cam.Azimuth(40)            # the user has turned the view
    cam.Elevation(25)
    cam.OrthogonalizeViewUp()
    settle(window)
    turned = _direction(window)
    far = pv.Sphere(radius=5, center=(400.0, 300.0, 200.0))
    path = tmp_path / "far_bone.vtk"
    far.save(path)
    item = window.files.import_mesh(path, "bone", options={})
    assert item is not None
    settle(window)
    # Refitted, not reset: the same direction and up as before (only opening a case resets them).
    after = _direction(window)
    assert np.allclose(after[0], turned[0], atol=1e-6) and np.allclose(after[1], turned[1], atol=1e-6)
    assert not np.allclose(after[0], view_vectors("anterior", window.scene.space)[0], atol=1e-3)
    corners = np.array(np.meshgrid(*np.array(far.bounds).reshape(3, 2))).reshape(3, -1).T
    xy = window.viewer.world_to_display(corners)
    w, h = window.viewer.plotter.GetRenderWindow().GetSize()
    assert (xy[:, 0] >= 0).all() and (xy[:, 0] <= w).all() and (xy[:, 1] >= 0).all() and (xy[:, 1] <= h).all()


def test_two_wheel_notches_zoom_at_most_two_times(window, box_case):
    assert window.files.open_case_folder(box_case)
    settle(window)
    cam = window.viewer.plotter.renderer.GetActiveCamera()
    before = cam.GetDistance() if not cam.GetParallelProjection() else cam.GetParallelScale()
    widget = window.viewer.widget
    pos = QPointF(widget.width() / 2, widget.height() / 2)
    for _ in range(2):
        ev = QWheelEvent(pos, QPointF(widget.mapToGlobal(pos.toPoint())), QPoint(0, 0), QPoint(0, 120),
                         Qt.NoButton, Qt.NoModifier, Qt.NoScrollPhase, False)
        QApplication.sendEvent(widget, ev)
        QApplication.processEvents()
    after = cam.GetDistance() if not cam.GetParallelProjection() else cam.GetParallelScale()
    assert 1.0 < before / after <= 2.0


# -------------------------------------------------------------- defect 13
def test_trust_notices_are_listed_and_marked(window, qtbot, box_case):
    assert window.files.open_case_folder(box_case)
    dec = _press_run(window, qtbot)
    outside = (3, 7)
    notices = list(dec.notices) + [
        Notice(code="fibres-outside", message="2 fibres leave the muscle by more than 1 mm", fibres=outside),
        Notice(code="area-far", message="START area 0 lies 12 mm from the muscle", area=0)]
    window.runs.show_result(dataclasses.replace(dec, notices=notices))
    settle(window)
    lst = window.log_panel.warnings
    texts = [lst.item(i).text() for i in range(lst.count())]
    assert notices[-2].message in texts and notices[-1].message in texts
    actors = window.viewer.actors[window.scene.result.uid]
    marked = actors["outside"].GetMapper().GetInput()
    assert marked.GetNumberOfCells() == len(outside)
    pts = np.array([marked.GetPoint(k) for k in range(marked.GetNumberOfPoints())])
    assert np.allclose(pts, np.concatenate([dec.fibres[i] for i in outside]))
    far = actors["area_far"].GetMapper().GetInput()
    area0 = dec.area_meshes[0]
    far_pts = np.array([far.GetPoint(k) for k in range(far.GetNumberOfPoints())])
    assert far.GetNumberOfPoints() > 0
    assert np.abs(far_pts.min(axis=0) - np.array(area0.bounds)[0::2]).max() < 1e-6
    _click_warning(window, qtbot, notices[-2].message)
    assert sorted(window.viewer.highlighted.tolist()) == list(outside)


# ------------------------------------------------------------- Markups
def test_ctrl_p_saves_the_3d_view_only_and_copy_view(window, qtbot, box_case, tmp_path, monkeypatch):
    from PySide6.QtWidgets import QFileDialog

    assert window.files.open_case_folder(box_case)
    settle(window)
    out = tmp_path / "view.png"
    monkeypatch.setattr(QFileDialog, "getSaveFileName", staticmethod(lambda *a, **k: (str(out), "PNG (*.png)")))
    activate(window, qtbot)
    QTest.keyClick(window.viewer.widget, Qt.Key_P, Qt.ControlModifier)
    qtbot.waitUntil(out.exists, timeout=5000)
    from PySide6.QtGui import QImage

    img = QImage(str(out))
    w, h = window.viewer.plotter.GetRenderWindow().GetSize()
    assert (img.width(), img.height()) == (w, h)
    assert (img.width(), img.height()) != (window.width(), window.height())
    QApplication.clipboard().clear()
    QTest.keyClick(window.viewer.widget, Qt.Key_C, Qt.ControlModifier | Qt.ShiftModifier)
    qtbot.waitUntil(lambda: not QApplication.clipboard().image().isNull(), timeout=3000)
    clip = QApplication.clipboard().image()
    assert (clip.width(), clip.height()) == (w, h)


def test_guide_index_labels_of_guides_starting_close_together_do_not_overlap(window, qtbot, two_head):
    # two_head's guides start in two tight groups (one per head); their index labels must still be
    # told apart: no two label centres within a label's size of each other on screen.
    assert window.files.open_case_folder(two_head)
    settle(window)
    centres = []
    for guide in window.scene.guides:
        text = window.viewer.builder.actors[guide.uid]["labels"]
        assert text.GetInput() == str(window.scene.index_in_kind(guide))
        at = window.viewer.world_to_display(np.asarray(text.GetPosition(), float))[0][:2]
        centres.append(np.asarray(at, float) + np.asarray(text.GetDisplayOffset(), float))
    centres = np.array(centres)
    # A one-digit label at font size 18 is about 14 x 22 px: two overlap when their centres are
    # closer than that across and up.
    d = np.abs(centres[:, None] - centres[None])
    i, j = np.triu_indices(len(centres), 1)
    overlapping = (d[i, j, 0] < 14) & (d[i, j, 1] < 22)
    assert not overlapping.any(), f"labels {list(zip(i[overlapping], j[overlapping]))} overlap"


def test_place_labels_keeps_boxes_apart_and_prefers_above():
    from musclegui.widgets.view.declutter import LABEL_SIZE, place_labels
    alone = place_labels(np.array([[100.0, 100.0]]))
    assert np.allclose(alone, [[0, 14]])                    # a lone label sits above its start
    # Five guide starts 4 px apart in a column (the worst case of two_head's heads).
    anchors = np.column_stack([np.full(5, 200.0), 300.0 + 4.0 * np.arange(5)])
    centres = anchors + place_labels(anchors)
    d = np.abs(centres[:, None] - centres[None])
    i, j = np.triu_indices(5, 1)
    assert not ((d[i, j, 0] < LABEL_SIZE[0]) & (d[i, j, 1] < LABEL_SIZE[1])).any()


def test_place_labels_would_rather_cover_a_marker_than_another_label():
    from musclegui.widgets.view.declutter import CANDIDATES, LABEL_SIZE, place_labels
    # Two guides starting 3 px apart, with other guides' start markers on every place either label
    # could take: the second label must still keep clear of the first.
    anchors = np.array([[0.0, 0.0], [3.0, 2.0]])
    markers_everywhere = np.vstack([anchors, anchors[0] + CANDIDATES, anchors[1] + CANDIDATES])
    offsets = place_labels(markers_everywhere)[:2]
    centres = anchors + offsets
    d = np.abs(centres[0] - centres[1])
    assert not (d[0] < LABEL_SIZE[0] and d[1] < LABEL_SIZE[1]), f"the two labels overlap at {centres}"


def _result_props(window):
    """Every prop in the renderer that draws the result, visible or not, by kind of overlay."""
    renderer = window.viewer.plotter.renderer
    acts = window.viewer.actors.get(window.scene.result.uid, {}) if window.scene.result is not None else {}
    return {name: a for name, a in acts.items() if renderer.HasViewProp(a)}


def test_a_re_run_hands_the_overlays_new_data_and_leaves_no_actor_behind(window, qtbot, two_head):
    from musclegui.widgets.view.result_actors import split_segments

    assert window.files.open_case_folder(two_head)
    settle(window)
    renderer = window.viewer.plotter.renderer
    first = _press_run(window, qtbot)
    assert first.splits, "two_head's heads are split"
    props = renderer.GetViewProps().GetNumberOfItems()
    before = _result_props(window)
    assert {"fibres", "splits"} <= set(before)
    window.parameters.editors["seed"].setValue(window.parameters.editors["seed"].value() + 1)
    settle(window)
    assert window.scene.result.stale and before["splits"].GetProperty().GetOpacity() < 1.0, "drawn faded"
    second = _press_run(window, qtbot)
    after = _result_props(window)
    # The same actors draw the new result, with its data, at full opacity again, and nothing is left over.
    assert after.keys() == before.keys() and all(after[k] is before[k] for k in after)
    assert renderer.GetViewProps().GetNumberOfItems() == props
    assert window.viewer.builder.n_visible_fibres() == second.n_fibres
    a, b = split_segments(second)
    drawn = pv.wrap(after["splits"].GetMapper().GetInput())
    assert np.allclose(np.asarray(drawn.points), np.column_stack([a, b]).reshape(-1, 3))
    assert all(act.GetVisibility() and act.GetProperty().GetOpacity() == 1.0 for act in after.values())
    # A result removed with no successor takes its actors with it at the next frame.
    window.scene.set_result(None)
    settle(window)
    assert all(not renderer.HasViewProp(act) for act in after.values())


def test_guides_opened_before_their_bones_are_sized_for_the_whole_scene(window, two_head):
    # A case opens muscle first, then guides, then bones: the guides' arrows were sized for the
    # muscle alone, and grew by ~20 % at the first edit of each guide.
    assert window.files.open_case_folder(two_head)
    builder = window.viewer.builder
    size = builder.scene_size()

    def cone_extent(guide):
        """The first cone's size (its corners are the first block of the arrows' points)."""
        points = np.asarray(builder.actors[guide.uid]["arrows"].GetMapper().GetInput().points)
        corners = len(points) // (len(guide.points) - 1)
        return float(np.linalg.norm(np.ptp(points[:corners], axis=0)))

    opened = [cone_extent(g) for g in window.scene.guides]
    assert all(builder.guides._looks[g.uid] == builder.guides._look(g, size) for g in window.scene.guides)
    window.viewer._refresh_guides()                   # as a first edit would build them
    assert np.allclose([cone_extent(g) for g in window.scene.guides], opened)
