"""A live run's fibres drawn while its trust checks run (decision 151), and never shown wrong.

The viewer builds a run's fibres from the engine's draft and draws them into
the back buffer; the result adopts that frame when it comes with the same
fibres. Every test here asks what the view then shows, against what a fresh
build of the scene shows: the visible actors and their data, the legend, and
the pixels on screen. The engine is held after its draft (``_hold_after_draft``)
so that a cancel, a newer edit or a hold running out can come in between.
"""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
import vtk
from vtkmodules.util.numpy_support import vtk_to_numpy

from .conftest import live_on, open_editing, settle


@pytest.fixture(autouse=True)
def long_hold(monkeypatch):
    """Live mode's hold of the frame for the result, longer than the 250 ms the window uses.

    The fibres are drawn ahead only when the hold has time left for the checks; on a loaded
    test machine the box case's run could take most of 250 ms, and a test would then see the
    ordinary path instead of the one it is about.
    """
    from musclegui.widgets import runs

    monkeypatch.setattr(runs, "LIVE_HOLD_MS", 1500)


def _hold_after_draft(monkeypatch):
    """The engine waits after handing over its draft, until the returned event is set or it is cancelled."""
    from musclegui.widgets import runner as runner_module

    gate = threading.Event()
    real = runner_module._decompose

    def held(case, params, progress=None, cancel=None, cache=None, on_fibres=None):
        def draft(d):
            if on_fibres is not None:
                on_fibres(d)
            deadline = time.monotonic() + 60        # a failed test must not leave the worker waiting
            while not gate.wait(0.002) and time.monotonic() < deadline:
                if cancel is not None and cancel():
                    break
        return real(case, params, progress=progress, cancel=cancel, cache=cache, on_fibres=draft)

    monkeypatch.setattr(runner_module, "_decompose", held)
    return gate


def _edited_and_drawn_ahead(window, box_case, qtbot, monkeypatch):
    """Live on, one edit whose run's fibres are drawn ahead and whose engine then waits (see
    :func:`_hold_after_draft`); returns the guide edited, the results so far and the engine's gate."""
    guide = open_editing(window, box_case)
    results = live_on(window, qtbot)
    gate = _hold_after_draft(monkeypatch)
    window.session.set_many_points({guide: guide.points + [0.0, 0.6, 0.0]}, "Move a point")
    qtbot.waitUntil(lambda: window.viewer.builder.ahead is not None, timeout=60000)
    return guide, results, gate


def _visible_props(viewer) -> list[tuple]:
    """What the renderer draws: each visible actor's data (points, cells, rounded point sum) and colouring."""
    out = []
    actors = viewer.plotter.renderer.GetActors()
    actors.InitTraversal()
    for _ in range(actors.GetNumberOfItems()):
        a = actors.GetNextActor()
        if not a.GetVisibility():
            continue
        m = a.GetMapper()
        d = m.GetInputDataObject(0, 0)
        pts = vtk_to_numpy(d.GetPoints().GetData()) if d is not None and d.GetPoints() is not None else np.zeros((0, 3))
        colour = (m.GetScalarVisibility(), m.GetArrayName(), tuple(np.round(m.GetScalarRange(), 6)))
        out.append((d.GetNumberOfPoints(), d.GetNumberOfCells(), round(float(pts.sum()), 4), colour,
                    tuple(np.round(a.GetProperty().GetColor(), 4)), round(a.GetProperty().GetOpacity(), 4)))
    return sorted(out, key=repr)


def _shown_pixels(viewer) -> np.ndarray:
    """The frame on screen: VTK's displayed buffer, read without drawing again."""
    rw = viewer.plotter.ren_win
    rw.MakeCurrent()
    w, h = rw.GetSize()
    data = vtk.vtkUnsignedCharArray()
    rw.GetPixelData(0, 0, w - 1, h - 1, 1, data, 0)   # front: what the last frame shown left there
    return vtk_to_numpy(data).reshape(h, w, 3).copy()


def _fresh(viewer):
    """The visible actors, legend and pixels of the scene built and drawn anew, as the frame shown was.

    A quick frame (no smoothing) if the one on screen is one, else a smoothed one.
    """
    result = viewer.scene.result
    viewer.builder.build(result)
    viewer._draw(quick=viewer.quick_frame)
    return _visible_props(viewer), _legend(viewer), _shown_pixels(viewer)


def _assert_draws(builder, dec) -> None:
    """The fibre actor draws ``dec``'s fibres, point for point."""
    fibres = builder.fibre_actor().GetMapper().GetInputDataObject(0, 0)
    assert fibres.GetNumberOfCells() == dec.n_fibres
    assert np.allclose(vtk_to_numpy(fibres.GetPoints().GetData()), np.concatenate(dec.fibres))


def _assert_shows_the_scene(viewer) -> None:
    """What is on screen (actors, legend, pixels) is what the scene built and drawn anew gives."""
    shown = _visible_props(viewer), _legend(viewer), _shown_pixels(viewer)
    props, legend, pixels = _fresh(viewer)
    assert shown[0] == props, "the visible actors draw the scene's data"
    assert shown[1] == legend, "the legend is the scene's"
    assert np.array_equal(shown[2], pixels), "the frame on screen is the scene's, pixel for pixel"


def _legend(viewer):
    legend = viewer.builder.results.legend
    return None if legend is None else repr(legend.content)


def test_a_release_at_once_shows_the_frame_drawn_ahead_and_it_is_the_scene(window, box_case, qtbot, monkeypatch):
    guide = open_editing(window, box_case)
    results = live_on(window, qtbot)
    drawn = []
    real = window.viewer.draw_ahead
    monkeypatch.setattr(window.viewer, "draw_ahead", lambda d: drawn.append(real(d)) or drawn[-1])
    # Every frame shown, in order: a frame drawn now ("draw", quick or smoothed) or the frame drawn
    # ahead put on screen ("ahead").
    viewer = window.viewer
    shown = []
    real_draw, real_present = viewer._draw, viewer._present_drawn

    def draw(quick, present=True):
        real_draw(quick, present)
        if present:
            shown.append(("draw", quick))

    def present():
        real_present()
        shown.append(("ahead", True))

    monkeypatch.setattr(viewer, "_draw", draw)
    monkeypatch.setattr(viewer, "_present_drawn", present)
    window.session.set_many_points({guide: guide.points + [0.0, 0.6, 0.0]}, "Move a point")
    qtbot.waitUntil(lambda: len(results) == 2, timeout=60000)
    settle(window)
    assert drawn == [True], "the run's fibres were drawn while its checks ran"
    builder = window.viewer.builder
    assert builder.ahead is None, "and adopted by the result"
    dec = results[-1]
    assert window.scene.result.decomposition is dec
    _assert_draws(builder, dec)
    # The result's one frame is the one drawn ahead; what may follow is only the smoothed frame after
    # a quick one (its timer fires when the test is slow), never another drawing of the result. (A
    # frame of the edit may come before it when the hold ran out first, on a loaded machine.)
    assert shown.count(("ahead", True)) == 1, shown
    after = shown[shown.index(("ahead", True)) + 1:]
    assert all(event == ("draw", False) for event in after), shown
    _assert_shows_the_scene(window.viewer)


@pytest.mark.thread_engine
def test_a_cancel_after_the_draft_shows_the_old_result(window, box_case, qtbot, monkeypatch):
    guide, results, gate = _edited_and_drawn_ahead(window, box_case, qtbot, monkeypatch)
    old, builder = results[-1], window.viewer.builder
    window.runner.cancel()
    gate.set()
    qtbot.waitUntil(lambda: not window.runner.busy, timeout=60000)
    settle(window)
    assert len(results) == 1 and builder.ahead is None
    assert window.scene.result.decomposition is old
    _assert_draws(builder, old)
    _assert_shows_the_scene(window.viewer)


@pytest.mark.thread_engine
def test_an_edit_during_the_checks_drops_the_draft_and_shows_the_newest_result(window, box_case, qtbot,
                                                                                 monkeypatch):
    guide, results, gate = _edited_and_drawn_ahead(window, box_case, qtbot, monkeypatch)
    builder = window.viewer.builder
    first = builder.ahead.decomposition
    window.session.set_many_points({guide: guide.points + [0.0, 0.6, 0.0]}, "Move a point")
    gate.set()
    qtbot.waitUntil(lambda: len(results) >= 2 and not window.runner.busy, timeout=60000)
    settle(window)
    dec = results[-1]
    assert dec.fibres is not first.fibres, "the result shown is the newest edit's"
    assert np.allclose(np.asarray(dec.checked_case.guides[1]), guide.points)
    assert builder.ahead is None
    _assert_draws(builder, dec)
    _assert_shows_the_scene(window.viewer)


@pytest.mark.thread_engine
def test_a_hold_that_runs_out_before_the_result_shows_the_scene_not_the_draft(window, box_case, qtbot,
                                                                              monkeypatch):
    guide, results, gate = _edited_and_drawn_ahead(window, box_case, qtbot, monkeypatch)
    old, builder = results[-1], window.viewer.builder
    frames = window.viewer.frames
    qtbot.waitUntil(lambda: window.viewer.frames > frames, timeout=5000)   # the hold's end draws the scene
    assert builder.ahead is None
    _assert_draws(builder, old)
    gate.set()
    qtbot.waitUntil(lambda: len(results) == 2 and not window.runner.busy, timeout=60000)
    settle(window)
    dec = results[-1]
    _assert_draws(builder, dec)
    _assert_shows_the_scene(window.viewer)


@pytest.mark.thread_engine
def test_a_result_whose_checks_mark_other_fibres_is_drawn_with_its_own_marks(window, box_case, qtbot,
                                                                             monkeypatch):
    """The frame drawn ahead carries the old result's marks; a result that marks others is drawn again."""
    from musclegui.core.method import pipeline
    from musclegui.core.errors import Notice

    guide = open_editing(window, box_case)
    results = live_on(window, qtbot)
    assert not any(n.code == "fibres-outside" for n in results[-1].notices)
    real = pipeline.assess

    def marks_two(case, result, *args):
        quality, notices = real(case, result, *args)
        return quality, list(notices) + [Notice("fibres-outside", "test: fibres 0 and 2 marked", fibres=(0, 2))]

    monkeypatch.setattr(pipeline, "assess", marks_two)
    drawn = []
    ahead = window.viewer.draw_ahead
    monkeypatch.setattr(window.viewer, "draw_ahead", lambda d: drawn.append(ahead(d)) or drawn[-1])
    frames = window.viewer.frames
    window.session.set_many_points({guide: guide.points + [0.0, 0.6, 0.0]}, "Move a point")
    qtbot.waitUntil(lambda: len(results) == 2 and not window.runner.busy, timeout=60000)
    qtbot.waitUntil(lambda: not window.viewer.quick_frame, timeout=10000)
    assert drawn == [True]
    dec = results[-1]
    outside = window.viewer.builder.actors[window.scene.result.uid].get("outside")
    assert outside is not None and outside.GetVisibility(), "the new result's marks are drawn"
    marked = outside.GetMapper().GetInputDataObject(0, 0)
    assert marked.GetNumberOfCells() == 2
    assert np.allclose(vtk_to_numpy(marked.GetPoints().GetData()), np.concatenate([dec.fibres[0], dec.fibres[2]]))
    assert window.viewer.frames > frames + 1, "drawn again after the frame drawn ahead"
    _assert_shows_the_scene(window.viewer)
