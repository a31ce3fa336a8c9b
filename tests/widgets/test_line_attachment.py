"""Line attachments and area shares in the window: drawn, cut as a band, run, saved and opened again."""

from __future__ import annotations

import json

import numpy as np
from PySide6.QtCore import Qt

from musclegui.core.model import Side
from musclegui.core.checks.quality_rows import quality_rows

from .conftest import open_from_above, settle, surface_distance


def _draw_line(window, driver, qtbot):
    """An END line attachment along the END bone's top face (z = 15), across the muscle's width."""
    bone = window.scene.bones[-1]
    n = len(window.scene.outlines)
    item = window.editing.new_outline(bone, Side.END, line=True)
    assert item is not None and item.line is True and "Line attachment tool" in window.tool_label.text()
    points = np.column_stack([np.full(6, 43.0), np.linspace(2.0, 18.0, 6), np.full(6, 15.0)])
    for p in points:
        driver.click(p)
    # A click near the first point adds a point: a line has no ring to close.
    assert len(item.points) == 6 and not item.closed
    driver.key(Qt.Key_Return)
    assert item.closed and len(window.scene.outlines) == n + 1
    qtbot.waitUntil(lambda: item.area is not None and window.jobs.pending == 0, timeout=10000)
    return item, bone


def test_a_line_attachment_is_drawn_open_cut_as_a_band_and_runs(window, driver, box_case, qtbot):
    open_from_above(window, box_case)
    item, bone = _draw_line(window, driver, qtbot)
    assert surface_distance(bone.mesh, item.points).max() < 1e-6
    # The band: every point within half the default width (3 mm) of the clicked line, about 3 x 16 mm.
    band = item.area
    dense = np.linspace(item.points[0], item.points[-1], 2000)
    from scipy.spatial import cKDTree
    d, _ = cKDTree(dense).query(np.asarray(band.points))
    assert d.max() <= 1.5 + 0.1
    length = float(np.linalg.norm(item.points[-1] - item.points[0]))
    assert abs(band.area - (3.0 * length + np.pi * 1.5 ** 2)) < 0.1 * 3.0 * length
    assert window.data_tree.row_for(item).text(0).endswith(": line")
    # Drawn as an open polyline: as many segments as gaps between its points.
    line = window.viewer.actors[item.uid]["line"].GetMapper().GetInput()
    assert line.GetNumberOfPoints() == len(item.points) and line.GetLines().GetNumberOfConnectivityIds() == 6
    # A run attaches fibres along it, in order along the line.
    window.runs.run()
    qtbot.waitUntil(lambda: window.scene.result is not None and not window.runner.busy, timeout=30000)
    dec = window.scene.result.decomposition
    k = window.scene.outlines.index(item)
    assert dec.line_areas and dec.area_shares is not None
    ends = np.array([f[-1] for f in dec.fibres])[dec.end_area_global == dec.line_areas[0]]
    assert len(ends) > 0
    assert cKDTree(dense).query(ends)[0].max() <= 1.5 + 1e-6
    assert dec.line_areas == (k,)


def test_area_settings_are_undoable_saved_in_case_json_and_opened_again(window, driver, box_case, qtbot, tmp_path):
    open_from_above(window, box_case)
    item, _ = _draw_line(window, driver, qtbot)
    ring = window.scene.outlines[-2]  # the case's own END ring
    window.session.set_area_settings(ring, share=0.25)
    assert ring.share == 0.25 and "share 25 %" in window.data_tree.row_for(ring).text(0)
    window.undo_stack.undo()
    assert ring.share is None
    window.undo_stack.redo()
    assert ring.share == 0.25
    folder = tmp_path / "project"
    assert window.files.save_project(folder)
    settings = json.loads((folder / "case.json").read_text())["areas"]
    assert settings == {"bo0": {"share": 0.25}, "bo1": {"line": True}}
    window.confirm_close = False
    assert window.files.open_case_folder(folder)
    settle(window)
    ends = [o for o in window.scene.outlines if o.side is Side.END]
    assert [o.share for o in ends] == [0.25, None] and [o.line for o in ends] == [None, True]
    # The run honours the share asked for the ring: a quarter of the fibres end there.
    window.runs.run()
    qtbot.waitUntil(lambda: window.scene.result is not None and not window.runner.busy, timeout=30000)
    q = window.scene.result.decomposition.quality
    assert abs(q.area_fibres["END 0"]["share"] - 0.25) <= 0.01
    rows = {name: value for name, value, *_ in quality_rows(q)}
    assert "asked 25.0 %" in rows["Fibres on END 0"]
