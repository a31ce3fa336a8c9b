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
