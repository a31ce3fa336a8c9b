"""The issue's acceptance checks on the project's own box sample."""

from __future__ import annotations

import json

import numpy as np
from PySide6.QtCore import Qt

from .conftest import settle, surface_distance


def test_draw_a_guide_and_run_on_the_box_sample(window, driver, qtbot, box_sample):
    meta = json.loads((box_sample / "sample.json").read_text())
    assert window.files.open_case_folder(box_sample)
    window.viewer.plotter.view_xy()
    window.viewer.fit_camera()
    settle(window)
    muscle = window.scene.muscle.mesh
    top = muscle.bounds[5]
    n_guides = len(window.scene.guides)

    # A new guide between the last two, clicked on the top face.
    y = float(np.mean([g.points[:, 1].mean() for g in window.scene.guides[-2:]]))
    xs = np.linspace(muscle.bounds[0] + 6, muscle.bounds[1] - 6, 11)
    guide = window.editing.new_guide()
    for x in xs:
        driver.click([x, y, top])
    driver.key(Qt.Key_Return)
    assert len(guide.points) == 11
    assert surface_distance(muscle, guide.points).max() < 1e-6

    # Put it back out of the way and run the sample as shipped: the documented fibre count.
    window.editing.delete_item(guide)
    assert len(window.scene.guides) == n_guides
    with qtbot.waitSignal(window.runner.finished, timeout=60000) as blocker:
        window.runs.run()
    dec = blocker.args[0]
    assert dec.n_fibres == meta["expected_fibres_default"]
    settle(window)
    assert window.viewer.n_visible_fibres() == dec.n_fibres
