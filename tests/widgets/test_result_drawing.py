"""How a run's result is drawn in the 3D view: each result is built once and hiding a layer still reaches
the view, and the area-far mark is drawn thick and in front of its area."""

from __future__ import annotations

from PySide6.QtCore import Qt

from .conftest import open_from_above, run_and_settle, settle
from tests.helpers.gui import activate_window
from tests.helpers.gui import shortcut as _shortcut


def test_each_result_is_built_once(window, box_case, qtbot, monkeypatch):
    open_from_above(window, box_case)
    activate_window(window, qtbot)
    builds = []
    real = window.viewer.builder.build_result
    monkeypatch.setattr(window.viewer.builder, "build_result",
                        lambda item: (builds.append(item.decomposition), real(item))[1])
    for run in range(2):
        _shortcut(window, qtbot, Qt.Key_F5)
        qtbot.waitUntil(lambda: window.scene.result is not None and not window.runner.busy
                        and window.progress.format().startswith("done"), timeout=60000)
        dec = window.scene.result.decomposition
        assert [id(b) for b in builds] == [id(dec)], \
            f"run {run}: {len(builds)} builds, new? {[b is dec for b in builds]}"
        assert window.viewer.n_visible_fibres() == dec.n_fibres
        builds.clear()
    # Hiding an inner layer still reaches the viewer (the signal is held back only while filling).
    rows = [window.inspect.inner.item(i) for i in range(window.inspect.inner.count())]
    rows[0].setCheckState(Qt.Unchecked)
    qtbot.waitUntil(lambda: window.viewer.n_visible_fibres() < dec.n_fibres, timeout=3000)


def test_the_area_far_mark_is_drawn_thick_and_in_front_of_the_area(window, box_case, qtbot):
    import dataclasses

    import numpy as np

    from musclegui.core.errors import Notice

    open_from_above(window, box_case)
    dec = run_and_settle(window, qtbot)
    for mesh in [window.scene.muscle] + list(window.scene.bones):
        window.scene.set_style(mesh, visible=False)
    window.viewer.set_result_options(layers=set())    # the fibres would hide the area too
    # The START area faces along the fibres: look at it along them.
    window.viewer.plotter.view_yz(negative=True)          # from the START side
    window.viewer.fit_camera()
    settle(window)

    def magenta():
        img = np.asarray(window.viewer.screenshot())[:, :, :3].astype(int)
        return int(np.count_nonzero((img[:, :, 0] > 200) & (img[:, :, 1] < 80) & (img[:, :, 2] > 200)))

    before = magenta()
    window.runs.show_result(dataclasses.replace(dec, notices=list(dec.notices) + [
        Notice(code="area-far", message="START area 0 lies 12 mm from the muscle", area=0)]))
    settle(window)
    actors = window.viewer.actors[window.scene.result.uid]
    rim = actors["area_far_rim"]
    assert rim.GetProperty().GetLineWidth() >= 6 and rim.GetProperty().GetRenderLinesAsTubes()
    import vtk

    factor, units = vtk.reference(0.0), vtk.reference(0.0)
    rim.GetMapper().GetRelativeCoincidentTopologyLineOffsetParameters(factor, units)
    assert float(units) < 0
    # Seen: a ring of magenta round the area, not a few pixels.
    assert magenta() - before > 400, (before, magenta())
