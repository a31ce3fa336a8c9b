"""Running the decomposition from the GUI: result, layer toggles, cancel, debounce, export."""

from __future__ import annotations

import numpy as np
import pytest
import pyvista as pv

from .conftest import run_and_settle, settle
from musclegui.core import GROUPS, decompose, load_case


def test_run_shows_the_result_and_layer_toggles_change_it(window, qtbot, box_case):
    assert window.files.open_case_folder(box_case)
    params = window.parameters.parameters()
    expected = decompose(load_case(box_case), params)
    dec = run_and_settle(window, qtbot)
    assert window.scene.result is not None and window.scene.result.decomposition is dec
    assert dec.n_fibres == expected.n_fibres
    viewer = window.viewer
    assert viewer.n_visible_fibres() == dec.n_fibres

    n_top = int(np.sum(dec.group == GROUPS.index("top")))
    assert n_top > 0
    window.inspect.top.setChecked(False)
    assert viewer.n_visible_fibres() == dec.n_fibres - n_top
    window.inspect.top.setChecked(True)
    assert viewer.n_visible_fibres() == dec.n_fibres

    inner = dec.group == GROUPS.index("inner")
    layers = sorted(set(dec.layer[inner].tolist()))
    assert len(layers) >= 2
    keep = {layers[0]}
    window.inspect.set_inner_layers(keep)
    hidden = int(np.sum(inner & ~np.isin(dec.layer, list(keep))))
    assert hidden > 0
    assert viewer.n_visible_fibres() == dec.n_fibres - hidden
    # What is drawn is exactly the chosen fibres.
    ids = np.array(viewer.shown_fibres.cell_data["fibre"])
    assert set(ids) == set(viewer.visible_fibres(dec).tolist())
    window.inspect.set_inner_layers(set(layers))
    assert viewer.n_visible_fibres() == dec.n_fibres

    # The eye toggle in the data tree hides the whole result.
    window.scene.set_style(window.scene.result, visible=False)
    assert viewer.n_visible_fibres() == 0

    # Colouring and intermediate products build without error and add their actors.
    for label in ("Group", "Bend angle", "Start area", "End area", "Layer"):
        window.inspect.colour_by.setCurrentText(label)
    for key in ("show_top_grid", "show_normals", "show_attachment_points"):
        window.inspect.switches[key].setChecked(True)
    actors = viewer.actors[window.scene.result.uid]
    for name in ("top_grid", "normals", "attachment_points"):
        assert name in actors
    # Normals are drawn with their thickness length: on the 10-high box, about 10.
    normals = pv.wrap(actors["normals"].GetMapper().GetInput())
    lengths = np.linalg.norm(normals.points[1::2] - normals.points[0::2], axis=1)
    assert np.median(lengths) == pytest.approx(10.0, rel=0.1)


def test_picking_a_fibre_shows_its_values(window, qtbot, driver, box_case):
    assert window.files.open_case_folder(box_case)
    window.scene.set_style(window.scene.muscle, visible=False)
    dec = run_and_settle(window, qtbot)
    window.viewer.plotter.view_xy()
    window.viewer.fit_camera()
    settle(window)
    top = np.flatnonzero(dec.group == GROUPS.index("top"))
    i = int(top[len(top) // 2])
    f = dec.fibres[i]
    with qtbot.waitSignal(window.viewer.fibrePicked, timeout=3000) as blocker:
        driver.click(f[len(f) // 2])
    picked = blocker.args[0]
    assert dec.group[picked] == GROUPS.index("top")  # the top fibre under the cursor, seen from above
    assert f"Fibre {picked}" in window.inspect.picked.text()


def test_cancel_a_run(window, qtbot, box_case, held_engine):
    assert window.files.open_case_folder(box_case)
    phases = []
    window.runner.progress.connect(lambda f, p: phases.append(p))
    finished = []
    window.runner.finished.connect(finished.append)
    window.runs.run()
    qtbot.waitUntil(lambda: len(phases) >= 1, timeout=10000)
    assert window.cancel_button.isEnabled()
    assert phases[0] in window.progress.format()
    with qtbot.waitSignal(window.runner.cancelled, timeout=10000):
        window.cancel_button.click()
    qtbot.waitUntil(lambda: not window.runner.busy, timeout=10000)
    assert not finished
    assert window.scene.result is None
    assert not window.cancel_button.isEnabled()
    assert "cancelled" in window.progress.format()


def test_newer_request_cancels_older_and_debounces(window, qtbot, box_case, held_engine):
    assert window.files.open_case_folder(box_case)
    finished = []
    window.runner.finished.connect(finished.append)
    phases = []
    window.runner.progress.connect(lambda f, p: phases.append(p))
    window.runs.run()
    qtbot.waitUntil(lambda: len(phases) >= 1, timeout=10000)  # the first run is under way, held
    window.parameters.editors["surface_subdivision"].setValue(3)
    window.runs.run()  # cancels the first, runs with SS=3
    held_engine.open()
    qtbot.waitUntil(lambda: not window.runner.busy, timeout=30000)
    assert len(finished) == 1
    assert finished[0].params.surface_subdivision == 3

    # Live mode: a burst of edits gives one run.
    finished.clear()
    window.act_live.setChecked(True)
    for v in (4, 5, 6):
        window.parameters.editors["surface_subdivision"].setValue(v)
    qtbot.waitUntil(lambda: len(finished) == 1 and not window.runner.busy, timeout=30000)
    with qtbot.assertNotEmitted(window.runner.finished, wait=600):  # and no second run follows
        pass
    assert len(finished) == 1
    assert finished[0].params.surface_subdivision == 6


def test_export_round_trip(window, qtbot, box_case, tmp_path):
    assert window.files.open_case_folder(box_case)
    dec = run_and_settle(window, qtbot)
    for name in ("fibres.vtk", "fibres.vtp"):
        path = tmp_path / name
        assert window.files.export_fibres(path)
        back = pv.read(path)
        assert back.n_cells == dec.n_fibres
        assert np.array_equal(np.asarray(back.cell_data["layer"]), dec.layer)
        assert np.array_equal(np.asarray(back.cell_data["group"]), dec.group)
        assert np.allclose(back.points, np.concatenate(dec.fibres), atol=1e-5)
    if (tmp_path / "fibres.vtk").exists():
        header = (tmp_path / "fibres.vtk").read_bytes()[:200]
        assert header.startswith(b"# vtk DataFile Version 4.2")
    written = window.files.export_areas(tmp_path / "areas")
    assert sorted(p.name for p in written) == ["aa0.vtk", "ba0.vtk"]
    for p, o in zip(written, window.scene.outlines):
        assert pv.read(p).n_cells == o.area.n_cells


def test_a_run_on_bad_input_reports_and_keeps_the_window(window, qtbot, box_case, monkeypatch):
    from PySide6.QtWidgets import QMessageBox

    assert window.files.open_case_folder(box_case)
    shown = []
    monkeypatch.setattr(QMessageBox, "warning", lambda parent, title, text: shown.append(text))
    for g in list(window.scene.guides)[1:]:
        window.editing.delete_item(g)
    with qtbot.waitSignal(window.runner.failed, timeout=30000):
        window.runs.run()
    qtbot.waitUntil(lambda: not window.runner.busy, timeout=10000)
    assert shown and "guide" in shown[0].lower()
    assert window.scene.result is None
    for _ in range(3):
        window.undo_stack.undo()
    dec = run_and_settle(window, qtbot)
    assert dec.n_fibres > 0


def test_fibres_over_the_bend_threshold_are_highlighted_and_listed(window, qtbot, box_case):
    assert window.files.open_case_folder(box_case)
    window.parameters.editors["pennation_threshold"].setValue(5.0)   # degrees: most ends bend more
    window.parameters.editors["max_rounds"].setValue(0)
    dec = run_and_settle(window, qtbot)
    bad = dec.exceeding
    assert len(bad) > 0
    actor = window.viewer.actors[window.scene.result.uid]["exceeding"]
    assert pv.wrap(actor.GetMapper().GetInput()).n_cells == len(bad)
    rows = [window.log_panel.warnings.item(i) for i in range(window.log_panel.warnings.count())]
    fibre_rows = [r for r in rows if r.text().startswith("Fibre ")]
    assert len(fibre_rows) == min(len(bad), 200)
    window.log_panel.warnings.itemClicked.emit(fibre_rows[0])
    i = fibre_rows[0].data(0x0100)[1]
    assert f"Fibre {i}" in window.inspect.picked.text()
    f = dec.fibres[i]
    focal = np.array(window.viewer.plotter.renderer.GetActiveCamera().GetFocalPoint())
    assert np.linalg.norm(focal - (f.min(axis=0) + f.max(axis=0)) / 2) < 1e-6


def test_fibres_coloured_by_pennation_and_fascicle_length_show_the_architecture(window, qtbot, box_case):
    from musclegui.core.analysis.architecture import architecture

    assert window.files.open_case_folder(box_case)
    dec = run_and_settle(window, qtbot)
    arch = architecture(dec, dec.checked_case)
    for label, array, expected, title in (("Pennation", "pennation", arch.pennation, "Pennation (°)"),
                                          ("Fascicle length", "fascicle_length", arch.fascicle_length,
                                           "Fascicle length")):
        window.inspect.colour_by.setCurrentText(label)
        settle(window)
        actor = window.viewer.builder.fibre_actor()
        mapper = actor.GetMapper()
        shown = pv.wrap(mapper.GetInput())
        assert mapper.GetArrayName() == array
        assert np.allclose(shown.cell_data[array], expected, equal_nan=True)
        lo, hi = mapper.GetScalarRange()
        assert lo == pytest.approx(np.nanmin(expected)) and hi == pytest.approx(np.nanmax(expected))
        assert window.viewer.builder.results.legend.content.title == title
    # On the box (parallel fibres) the pennation stays small and the fascicles are about its length.
    assert np.nanmedian(arch.pennation) < 3.0
