"""The harmonic method from the window: chosen in the parameters panel, run on a case without guides."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .conftest import run_and_settle, settle

SAMPLES = Path(__file__).resolve().parents[2] / "resources" / "samples"


def test_a_pennate_case_without_guides_runs_with_the_harmonic_method_chosen_in_the_panel(window, qtbot, tmp_path):
    assert window.files.open_case_folder(SAMPLES / "unipennate")
    assert not window.scene.guides
    combo = window.parameters.editors["fibre_method"]
    combo.setCurrentText("harmonic")
    qtbot.waitUntil(lambda: window.session.params.fibre_method == "harmonic", timeout=3000)
    first = run_and_settle(window, qtbot)
    assert first is not None and first.n_fibres == 300
    assert window.scene.result.decomposition.n_fibres == 300
    # A second run with another seed replaces the result, and the fibres still end on the END patch.
    window.parameters.editors["seed"].setValue(3)
    qtbot.waitUntil(lambda: window.session.params.seed == 3, timeout=3000)
    second = run_and_settle(window, qtbot)
    assert second is not None and second.n_fibres == 300
    assert not np.array_equal(first.fibres[0], second.fibres[0])
    lasts = np.array([f[-1] for f in second.fibres])
    assert np.allclose(lasts[:, 2], 15.0, atol=0.05)         # the superficial aponeurosis, z = 15
    assert window.scene.result.decomposition is second
    settle(window)
    shots = os.environ.get("MUSCLEGUI_SHOTS")
    if shots:
        window.grab().save(str(Path(shots) / "harmonic_unipennate.png"))


def test_a_harmonic_result_is_coloured_by_start_area_not_by_its_one_layer(window, qtbot):
    assert window.files.open_case_folder(SAMPLES / "two_origin")
    assert window.inspect.colour_by.currentText() == "Layer"
    window.parameters.editors["fibre_method"].setCurrentText("harmonic")
    qtbot.waitUntil(lambda: window.session.params.fibre_method == "harmonic", timeout=3000)
    result = run_and_settle(window, qtbot)
    assert result is not None and set(result.layer.tolist()) == {0}      # a layer legend would say "0"
    assert window.inspect.colour_by.currentText() == "Start area"
    legend = window.viewer.builder.results.legend
    assert legend.content.title == "Start area"
    assert len(set(result.start_area.tolist())) == 2                    # two_origin's two origins, told apart
    # Layer chosen again means as little for the next harmonic result: it is shown by start area again.
    window.inspect.colour_by.setCurrentText("Layer")
    run_and_settle(window, qtbot)
    assert window.inspect.colour_by.currentText() == "Start area"


def test_the_thesis_method_on_a_case_without_guides_says_what_to_choose(window, qtbot, no_modal_dialogs):
    assert window.files.open_case_folder(SAMPLES / "unipennate")
    with qtbot.waitSignal(window.runner.failed, timeout=30000) as blocker:
        window.runs.run()
    assert "harmonic" in str(blocker.args[0])
    assert [title for _, title, text in no_modal_dialogs] == ["Decomposition failed"]
    assert "Fibre method" in no_modal_dialogs[0][2]
    no_modal_dialogs.clear()


def test_the_architecture_tab_draws_the_result_when_looked_at_and_follows_a_second_run(window, qtbot):
    assert window.files.open_case_folder(SAMPLES / "bipennate_sheet")
    window.parameters.editors["fibre_method"].setCurrentText("harmonic")
    qtbot.waitUntil(lambda: window.session.params.fibre_method == "harmonic", timeout=3000)
    panel = window.architecture_panel
    first = run_and_settle(window, qtbot)
    assert panel.canvas is None                       # not drawn while nobody looks (matplotlib not even loaded)
    window.log_panel.setCurrentWidget(panel)
    qtbot.waitUntil(lambda: panel._drawn is first, timeout=5000)
    assert "pennation median 25." in panel.summary.text()
    axes = panel.canvas.figure.axes
    assert len(axes) == 2
    # The histogram bars hold every fibre once: their heights add up to the fibre count.
    heights = sum(p.get_height() for p in axes[0].patches)
    assert heights == first.n_fibres
    window.parameters.editors["seed"].setValue(5)
    qtbot.waitUntil(lambda: window.session.params.seed == 5, timeout=3000)
    second = run_and_settle(window, qtbot)
    qtbot.waitUntil(lambda: panel._drawn is second, timeout=5000)
    # The colour buttons set Inspect's colouring, and the view draws it.
    panel.colourRequested.emit("Pennation")
    assert window.inspect.colour_by.currentText() == "Pennation"
    assert window.viewer.options.colour_by == "Pennation"
    settle(window)
    shots = os.environ.get("MUSCLEGUI_SHOTS")
    if shots:
        window.grab().save(str(Path(shots) / "architecture_tab.png"))
    # Opening another case clears it.
    assert window.files.open_case_folder(SAMPLES / "box")
    assert panel.summary.text() == "No result yet."


def test_an_aponeurosis_outlined_on_the_muscle_itself_feeds_the_harmonic_method(window, qtbot):
    # A case with no bone: the outline tool takes the muscle as its surface, and the run cuts the
    # patch out of the muscle. Both patches of the case are replaced by rings drawn on its faces.
    from musclegui.core.model import Side
    from musclegui.logic.commands import SetPoints

    assert window.files.open_case_folder(SAMPLES / "unipennate")
    for item in list(window.scene.outlines):
        window.session.delete(item)
    shift = 15.0 / np.tan(np.radians(25.0))
    rings = {Side.START: (1.0, 59.0, 0.0), Side.END: (shift + 1.0, shift + 59.0, 15.0)}
    for side, (x0, x1, z) in rings.items():
        item = window.editing.new_outline(side=side)
        assert item is not None and item.bone is window.scene.muscle
        ring = np.array([(x0, 1, z), (x1, 1, z), (x1, 19, z), (x0, 19, z)], float)
        window.session.undo.push(SetPoints(window.scene, item, ring, "ring"))
        window.scene.set_closed(item, True)
        window.editing.stop_tool()
    window.parameters.editors["fibre_method"].setCurrentText("harmonic")
    qtbot.waitUntil(lambda: window.session.params.fibre_method == "harmonic", timeout=3000)
    result = run_and_settle(window, qtbot)
    assert result is not None and result.n_fibres == 300
    firsts = np.array([f[0] for f in result.fibres])
    lasts = np.array([f[-1] for f in result.fibres])
    assert np.allclose(firsts[:, 2], 0.0, atol=0.05) and np.allclose(lasts[:, 2], 15.0, atol=0.05)
    assert firsts[:, 0].min() >= 1.0 - 0.05 and firsts[:, 0].max() <= 59.0 + 0.05
    assert result.quality.ends_in_ring["START"] == 1.0 and result.quality.ends_in_ring["END"] == 1.0
