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
