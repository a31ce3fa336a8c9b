"""The window's runner owns one engine cache: re-runs reuse it, and an in-place edit is never served stale."""

from __future__ import annotations

import numpy as np
import pytest

from musclegui.core import decompose


def test_reruns_share_the_runner_cache_and_see_in_place_edits(window, box_case):
    assert window.open_case_folder(box_case)
    cache = window.runner.cache
    first = window.runner.run_sync()
    hits = cache.stats()["locator"].hits
    again = window.runner.run_sync()
    assert cache.stats()["locator"].hits == hits + 1  # the muscle's locator was reused
    assert all(np.array_equal(a, b) for a, b in zip(first.fibres, again.fibres))
    # Lower the muscle's bottom face through a numpy view: VTK is not told.
    mesh = window.scene.muscle.mesh
    points = np.asarray(mesh.points)
    bottom = np.isclose(points[:, 2], points[:, 2].min())
    points[bottom, 2] -= 5.0
    edited = window.runner.run_sync()
    fresh = decompose(window.scene.to_case(), window.parameters.parameters())
    assert np.median(edited.thickness) == pytest.approx(np.median(first.thickness) + 5.0, abs=0.5)
    assert all(np.array_equal(a, b) for a, b in zip(edited.fibres, fresh.fibres))
