"""Rendering while a worker thread uses VTK must not hang (docs/decisions.md 138, 150, 152).

A mapper let its old input go inside the render that next drew the actor, holding VTK's
garbage-collector lock; a pyvista-made input then calls back into Python for the GIL, which a
worker constructing a VTK object holds while it waits for that lock. ``ActorBuilder.set_input``
hands the new input to the inner mapper at once, so that the old one goes there, the GIL held,
whether the actor is drawn next or not.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest

from .conftest import draws_from, moved_once, settle

SCRIPT = textwrap.dedent("""
    import sys, threading, time
    import numpy as np, pyvista as pv, vtk
    from musclegui.logic.scene import Scene
    from musclegui.widgets.view.actors import ActorBuilder
    from musclegui.widgets.view.result_actors import ResultOptions

    plotter = pv.Plotter(off_screen=True, window_size=(300, 300))
    builder = ActorBuilder(plotter, Scene(), ResultOptions())
    sphere = pv.Sphere(theta_resolution=60, phi_resolution=60)
    locator = vtk.vtkStaticCellLocator()
    locator.SetDataSet(sphere)
    locator.BuildLocator()
    rng = np.random.default_rng(0)

    def lines():
        return pv.PolyData(rng.random((200, 3)), lines=np.r_[200, np.arange(200)])

    actor = plotter.add_mesh(lines(), line_width=2)
    plotter.render()
    stop = threading.Event()

    def worker():   # what the engine's closest-point queries do: a new VTK cell per call, the GIL held
        c, cid, sub, d2 = [0.0] * 3, vtk.reference(0), vtk.reference(0), vtk.reference(0.0)
        while not stop.is_set():
            locator.FindClosestPoint([0.3, 0.2, 0.1], c, vtk.vtkGenericCell(), cid, sub, d2)

    threading.Thread(target=worker, daemon=True).start()
    for _ in range(int(sys.argv[1])):
        actor.SetVisibility(False)          # a hidden guide, or the fibres hidden, edited during a run
        builder.set_input(actor, lines())
        plotter.ren_win.Render()
        actor.SetVisibility(True)           # shown again: its mapper draws the new input
        plotter.ren_win.Render()
        builder.set_input(actor, lines())   # twice between frames, as a drawn-ahead frame dropped does
        builder.set_input(actor, lines())
        plotter.ren_win.Render()
    stop.set()
    print("done")
""")


def test_an_actor_shown_again_during_a_run_renders_without_a_hang(tmp_path):
    # With every old input let go after any frame (before decision 150) this hung within seconds.
    done = subprocess.run([sys.executable, "-c", SCRIPT, "300"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.split() == ["done"]


def _freed_in_render(window, change) -> list[bool]:
    """For each old input that ``change()`` replaced: whether it was freed inside a render."""
    rw = window.viewer.plotter.ren_win
    rendering, freed = [False], []

    def watch(data):
        data.AddObserver("DeleteEvent", lambda *_: freed.append(rendering[0]))

    tags = [rw.AddObserver("StartEvent", lambda *_: rendering.__setitem__(0, True)),
            rw.AddObserver("EndEvent", lambda *_: rendering.__setitem__(0, False))]
    try:
        change(watch)
        window.viewer.render()
        settle(window)
        window.viewer.render()
        settle(window)
    finally:
        for t in tags:
            rw.RemoveObserver(t)
    return freed


def test_no_render_frees_a_mappers_old_input(window, box_case, qtbot):
    """The old inputs of a drawn and of a hidden actor go when they are replaced, outside any render."""
    g = moved_once(window, box_case)
    builder = window.viewer.builder
    line = builder.actors[g.uid]["line"]
    points = builder.actors[g.uid]["points"]

    def change(watch):
        for actor in (line, points):
            watch(actor.GetMapper().GetInputDataObject(0, 0))
        points.SetVisibility(False)                    # a hidden actor: not drawn by the next frame
        for actor in (line, points):
            data = actor.GetMapper().GetInput().copy()
            builder.set_input(actor, data)
            assert draws_from(actor, data), "the inner mapper took the new input at once"
            watch(data)
            builder.set_input(actor, data.copy())      # replaced again before any frame
        points.SetVisibility(True)

    freed = _freed_in_render(window, change)
    assert freed == [False] * 4, f"old inputs freed inside a render: {freed}"
    assert np.allclose(np.asarray(line.GetMapper().GetInput().GetPoints().GetData()), g.points)


def test_set_input_takes_polydata_only(window, box_case):
    assert window.files.open_case_folder(box_case)
    settle(window)
    builder, g = window.viewer.builder, window.scene.guides[0]
    line = builder.actors[g.uid]["line"]
    grid = line.GetMapper().GetInput().cast_to_unstructured_grid()
    with pytest.raises(TypeError, match="polydata"):
        builder.set_input(line, grid)
