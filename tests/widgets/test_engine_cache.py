"""The engine process keeps one engine cache: re-runs reuse it, and an in-place edit is never served stale."""

from __future__ import annotations

import numpy as np
import pytest

from musclegui.core import decompose

from .conftest import run_and_settle


def test_reruns_share_the_engine_cache_and_see_in_place_edits(window, box_case, qtbot):
    assert window.files.open_case_folder(box_case)
    first = run_and_settle(window, qtbot)
    hits = window.runner.cache_stats()["locator"].hits
    sent = window.engine.process.bytes_sent
    again = run_and_settle(window, qtbot)
    assert window.runner.cache_stats()["locator"].hits == hits + 1  # the muscle's locator was reused
    assert window.engine.process.bytes_sent - sent < 20_000            # the meshes went by key
    assert all(np.array_equal(a, b) for a, b in zip(first.fibres, again.fibres))
    # Lower the muscle's bottom face through a numpy view: VTK is not told.
    mesh = window.scene.muscle.mesh
    points = np.asarray(mesh.points)
    bottom = np.isclose(points[:, 2], points[:, 2].min())
    points[bottom, 2] -= 5.0
    edited = run_and_settle(window, qtbot)
    fresh = decompose(window.scene.to_case(), window.parameters.parameters())
    assert np.median(edited.thickness) == pytest.approx(np.median(first.thickness) + 5.0, abs=0.5)
    assert all(np.array_equal(a, b) for a, b in zip(edited.fibres, fresh.fibres))
