"""Guide and outline tools driven by mouse events at display coordinates."""

from __future__ import annotations

import numpy as np
from PySide6.QtCore import QPointF, Qt

from .conftest import settle, surface_distance, open_from_above
from musclegui.core.model import Side

TOP = 10.0  # z of the box muscle's top face




def _draw_guide(window, driver, targets):
    guide = window.editing.new_guide()
    for p in targets:
        driver.click(p)
    return guide


def test_guide_points_snap_onto_the_muscle(window, driver, box_case):
    open_from_above(window, box_case)
    muscle = window.scene.muscle.mesh
    n_before = len(window.scene.guides)
    targets = np.array([[4, 8, TOP], [12, 9, TOP], [20, 10, TOP], [28, 9, TOP], [36, 8, TOP]], float)
    guide = _draw_guide(window, driver, targets)
    assert len(guide.points) == 5
    # Exactly on the surface (picked on its triangles), and where the user clicked (within a pixel or two).
    assert surface_distance(muscle, guide.points).max() < 1e-6
    assert np.abs(guide.points[:, 2] - TOP).max() < 1e-6
    assert np.linalg.norm(guide.points[:, :2] - targets[:, :2], axis=1).max() < 0.5

    # A press-drag-release rotates the camera and must not place a point.
    camera_before = np.array(window.viewer.plotter.camera_position.to_list(), float)
    start = driver.qt_pos([20, 14, TOP])
    driver.drag(start, QPointF(start.x() + 80, start.y() + 30))
    assert len(guide.points) == 5
    assert not np.allclose(np.array(window.viewer.plotter.camera_position.to_list(), float), camera_before)

    # Bones and background cannot be picked by the guide tool.
    window.viewer.plotter.view_xy()
    window.viewer.fit_camera()
    settle(window)
    driver.click([-4, 10, 15.0])       # top of the START bone
    driver.click(pos=QPointF(5, 5))    # background corner
    assert len(guide.points) == 5

    driver.key(Qt.Key_Return)           # Enter finishes
    assert not window.editing.guide_tool.placing
    driver.click([30, 12, TOP])         # no longer appends
    assert len(guide.points) == 5
    assert len(window.scene.guides) == n_before + 1


def test_double_click_finishes_a_guide(window, driver, box_case):
    open_from_above(window, box_case)
    guide = _draw_guide(window, driver, [[5, 15, TOP], [20, 15.5, TOP]])
    driver.double_click([35, 15, TOP])
    assert not window.editing.guide_tool.placing
    assert len(guide.points) == 3
    assert surface_distance(window.scene.muscle.mesh, guide.points).max() < 1e-6


def test_drag_keeps_the_point_on_the_surface(window, driver, box_case):
    open_from_above(window, box_case)
    muscle = window.scene.muscle.mesh
    guide = _draw_guide(window, driver, [[4, 5, TOP], [20, 5, TOP], [36, 5, TOP]])
    driver.key(Qt.Key_Return)
    before = guide.points.copy()
    start = driver.qt_pos(guide.points[1])
    end = driver.qt_pos([22, 2, TOP])
    camera_before = np.array(window.viewer.plotter.camera_position.to_list(), float)
    driver.drag(start, end)
    assert np.allclose(np.array(window.viewer.plotter.camera_position.to_list(), float), camera_before), "drag moved the camera"
    moved = guide.points[1]
    assert np.linalg.norm(moved[:2] - [22, 2]) < 0.5
    assert surface_distance(muscle, guide.points).max() < 1e-6
    assert np.allclose(guide.points[[0, 2]], before[[0, 2]])
    window.undo_stack.undo()
    assert np.allclose(guide.points, before)
    window.undo_stack.redo()
    assert np.allclose(guide.points[1], moved)


def test_insert_delete_undo_redo(window, driver, box_case):
    open_from_above(window, box_case)
    guide = _draw_guide(window, driver, [[4, 16, TOP], [20, 16, TOP], [36, 16, TOP]])
    driver.key(Qt.Key_Return)
    base = guide.points.copy()

    driver.click([12, 16.5, TOP], modifiers=Qt.ControlModifier)   # Ctrl+click inserts on segment 0-1
    assert len(guide.points) == 4
    assert 4 < guide.points[1, 0] < 20 and np.allclose(guide.points[[0, 2, 3]], base)
    inserted = guide.points.copy()

    driver.click(guide.points[2], button=Qt.RightButton)           # right-click removes point 2
    assert len(guide.points) == 3
    assert np.allclose(guide.points, inserted[[0, 1, 3]])

    driver.click(pos=driver.qt_pos(guide.points[0]))               # select point 0 (a click on a handle)
    driver.key(Qt.Key_Delete)                                      # Delete removes the selected point
    assert len(guide.points) == 2
    assert np.allclose(guide.points, inserted[[1, 3]])

    stack = window.undo_stack
    stack.undo()
    assert np.allclose(guide.points, inserted[[0, 1, 3]])
    stack.undo()
    assert np.allclose(guide.points, inserted)
    stack.undo()
    assert np.allclose(guide.points, base)
    stack.redo()
    stack.redo()
    stack.redo()
    assert np.allclose(guide.points, inserted[[1, 3]])


def test_outline_on_a_bone_shows_its_area(window, driver, box_case, qtbot):
    open_from_above(window, box_case)
    bone = window.scene.bones[0]
    bone_mesh = bone.mesh
    n_areas = len(window.scene.outlines)
    outline = window.editing.new_outline(bone, Side.START)
    # A ring on the top face (z = 15) of the START bone; the muscle must not catch these clicks.
    ring = np.array([[-6, 4, 15], [-2, 4, 15], [-1.5, 10, 15], [-2, 16, 15], [-6, 16, 15], [-6.5, 10, 15]], float)
    for p in ring:
        driver.click(p)
    assert len(outline.points) == 6
    assert surface_distance(bone_mesh, outline.points).max() < 1e-6
    assert outline.area is None and not outline.closed
    driver.click(ring[0])   # clicking the first point closes the ring
    assert outline.closed
    # The cut runs on a worker thread; the area arrives shortly after.
    qtbot.waitUntil(lambda: outline.area is not None, timeout=10000)
    assert outline.area.n_cells > 0, outline.reason
    # The patch spans the ring: about 4.5 x 12 on the bone's top face.
    area = outline.area.compute_cell_sizes(length=False, volume=False)["Area"].sum()
    assert 35 < area < 75, area
    assert "area" in window.viewer.actors[outline.uid]
    assert len(window.scene.outlines) == n_areas + 1

    # Moving a point re-cuts the area right away.
    start = driver.qt_pos(outline.points[1])
    first = outline.area
    driver.drag(start, driver.qt_pos([-0.5, 3, 15]))
    qtbot.waitUntil(lambda: outline.area is not first and window.jobs.pending == 0, timeout=10000)
    area2 = outline.area.compute_cell_sizes(length=False, volume=False)["Area"].sum()
    assert area2 != area
    second = outline.area
    window.undo_stack.undo()
    qtbot.waitUntil(lambda: outline.area is not second and window.jobs.pending == 0, timeout=10000)
    area3 = outline.area.compute_cell_sizes(length=False, volume=False)["Area"].sum()
    assert abs(area3 - area) < 1e-9


def test_ring_round_a_hole_in_the_bone_is_cut_with_the_hole_filled(window, driver, box_case, tmp_path, qtbot):
    import pyvista as pv

    from musclegui.core.io.mesh_files import write_polydata
    from musclegui.logic.scene import BONE

    open_from_above(window, box_case)
    # A bone plate with a hole in the middle of its top face: the ring round it is cut, the hole filled.
    plate = pv.Box(bounds=(-8, 0, -5, 25, -5, 15), level=10, quads=False).triangulate().clean()
    centres = plate.cell_centers().points
    hole = np.linalg.norm(centres[:, :2] - [-4, 10], axis=1) < 1.5
    hole &= centres[:, 2] > 14.9
    holed = plate.remove_cells(np.flatnonzero(hole)).extract_surface(algorithm=None)
    path = tmp_path / "holed.vtk"
    write_polydata(path, holed)
    for b in list(window.scene.bones):
        window.scene.set_style(b, visible=False)
    bone = window.files.import_mesh(path, BONE, options={})
    assert bone is not None
    settle(window)
    outline = window.editing.new_outline(bone, Side.END)
    for p in ([-7, 5, 15], [-1, 5, 15], [-1, 15, 15], [-7, 15, 15]):
        driver.click(p)
    driver.key(Qt.Key_Return)
    qtbot.waitUntil(lambda: outline.area is not None, timeout=10000)  # the cut runs on a worker
    assert outline.closed and not outline.fallback and outline.reason is None
    area = outline.area.compute_cell_sizes(length=False, volume=False)["Area"].sum()
    # The ring the clicks placed (pixels land a little off the corners), on the plate's flat top: its
    # enclosed area by the shoelace formula; the patch, hole included, is within 3 % of it.
    ring = np.asarray(outline.points)[:, :2]
    enclosed = 0.5 * abs(np.dot(ring[:, 0], np.roll(ring[:, 1], -1)) - np.dot(ring[:, 1], np.roll(ring[:, 0], -1)))
    assert abs(area - enclosed) < 0.03 * enclosed, (area, enclosed)
    assert "area" in window.viewer.actors[outline.uid]
    assert "fallback" not in window.data_tree.row_for(outline).text(0)
    assert "filled for the cut" in window.log_panel.text.toPlainText()
