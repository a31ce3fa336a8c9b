"""The Quality tab: the trust figures of the result on screen, never those of an earlier one."""

from __future__ import annotations

from pathlib import Path

from PySide6.QtGui import QColor

from musclegui.core.checks.quality_rows import quality_rows
from musclegui.widgets.panels.quality import FLAG_COLOUR

from .conftest import run_and_settle, settle

SAMPLES = Path(__file__).resolve().parents[2] / "resources" / "samples"


def _shown(window) -> dict[str, str]:
    panel = window.quality_panel
    return {name: panel.value(name) for name, *_ in quality_rows(window.scene.result.decomposition.quality)}


def _expected(dec) -> dict[str, str]:
    return {name: value for name, value, *_ in quality_rows(dec.quality)}


def test_the_figures_follow_every_run_and_say_when_they_are_out_of_date(window, qtbot, box_case):
    assert window.files.open_case_folder(box_case)
    first = run_and_settle(window, qtbot)
    assert _shown(window) == _expected(first)
    assert window.quality_panel.summary.text().startswith(f"{first.n_fibres} fibres")
    # A parameter changed with Live off: the figures are those of fibres now out of date, and say so.
    vs = window.parameters.editors["volume_subdivision"]
    vs.setValue(3 if vs.value() != 3 else 4)
    settle(window)
    assert window.scene.result.stale
    assert "out of date" in window.quality_panel.summary.text()
    # The second run's figures replace the first's, every one of them.
    second = run_and_settle(window, qtbot)
    assert second.n_fibres != first.n_fibres
    assert _shown(window) == _expected(second)
    assert _expected(second) != _expected(first)
    assert "out of date" not in window.quality_panel.summary.text()
    assert window.quality_panel.summary.text().startswith(f"{second.n_fibres} fibres")
    # Another case: no figures until it runs.
    assert window.files.open_case_folder(box_case)
    settle(window)
    assert window.scene.result is None
    assert window.quality_panel.table.rowCount() == 0
    assert window.quality_panel.summary.text() == "No result yet."


def test_a_figure_that_falls_short_is_flagged_in_the_trust_colour(window, qtbot):
    # The bundled pennate sample has one crossing pair of neighbouring fibres (docs/performance.md).
    assert window.files.open_case_folder(SAMPLES / "pennate")
    dec = run_and_settle(window, qtbot)
    assert dec.quality.crossing_pairs >= 1
    panel = window.quality_panel
    flagged = [name for name, _, short, _ in quality_rows(dec.quality) if short]
    assert "Crossing pairs of neighbours" in flagged
    assert panel.flagged == len(flagged)
    tab = window.log_panel.tabText(window.log_panel.indexOf(panel))
    assert tab == f"Quality ({len(flagged)})"
    colours = {}
    for r in range(panel.table.rowCount()):
        for c in range(0, panel.table.columnCount(), 2):
            cell = panel.table.item(r, c)
            if cell is not None:
                colours[cell.text()] = cell.foreground().color()
    assert colours["Crossing pairs of neighbours"] == QColor(FLAG_COLOUR)
    assert colours["Coverage (95 % of the volume within)"] != QColor(FLAG_COLOUR)


def test_a_reopened_project_shows_the_saved_figures(window, qtbot, box_case, tmp_path):
    assert window.files.open_case_folder(box_case)
    dec = run_and_settle(window, qtbot)
    folder = tmp_path / "project"
    window.session.save_project(folder)
    assert window.files.open_case_folder(box_case)
    settle(window)
    assert window.quality_panel.table.rowCount() == 0
    assert window.files.open_case_folder(folder)
    settle(window)
    assert window.scene.result is not None and window.scene.result.from_file
    assert _shown(window) == _expected(dec)
