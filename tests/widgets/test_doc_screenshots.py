"""The README's screenshot scripts run against the current window and engine.

They had drifted: ``interactive_shots.py`` still called the window's methods from before the
window was split into parts (``open_case_folder``, ``edit_points``, ``save_screenshot``), and
``suggest_shots.py`` imported ``musclegui.core.suggest`` after it had moved to
``core/method``; nothing ran them, so ``make_screenshots.sh`` (which the README promises)
failed at its first interactive shot. Here every interactive shot runs, into a temporary
folder, with the checks each makes of what it shows.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

SHOTS_DIR = Path(__file__).resolve().parents[2] / "docs" / "screenshots"


def _script(name: str):
    spec = importlib.util.spec_from_file_location(f"doc_{name}", SHOTS_DIR / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def interactive():
    return _script("interactive_shots")


@pytest.mark.parametrize("shot", ["editing", "warning_fibre", "second_run", "splits", "quality"])
def test_each_interactive_readme_shot_shows_what_its_caption_says(interactive, shot, qapp, tmp_path, monkeypatch):
    monkeypatch.setattr(interactive, "HERE", tmp_path)
    out = Path(interactive.SHOTS[shot](qapp))   # raises if the picture would not show what it should
    assert out.parent == tmp_path and out.stat().st_size > 10_000


def test_the_suggestion_figure_s_decompositions_are_those_the_readme_tabulates():
    suggest = _script("suggest_shots")
    case, drawn, guides, suggested, _ = suggest.decompositions(suggest.SAMPLES / "two_head")
    assert len(guides) == len(case.guides) and suggested.n_fibres == drawn.n_fibres
    # The README's table reads both heads at half the fibres each, for drawn and suggested guides.
    assert suggest._heads(case, suggested) == suggest._heads(case, drawn) == "50 % / 50 %"
