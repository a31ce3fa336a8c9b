"""Rendering while a worker thread uses VTK must not hang (docs/decisions.md 138, 150).

A mapper lets its old input go inside the render that next draws the actor, holding VTK's
garbage-collector lock; a pyvista-made input then calls back into Python for the GIL, which a
worker constructing a VTK object holds while it waits for that lock. ``ActorBuilder`` keeps
each old input until its mapper has drawn the new one; a hidden actor's mapper draws nothing.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np

from .conftest import settle

SCRIPT = textwrap.dedent("""
    import sys, threading, time
    import numpy as np, pyvista as pv, vtk
    from musclegui.logic.scene import Scene
    from musclegui.widgets.view.actors import ActorBuilder, ResultOptions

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
        builder.release_retired()
        actor.SetVisibility(True)           # shown again: its mapper draws the new input
        plotter.ren_win.Render()
        builder.release_retired()
    stop.set()
    print("done", len(builder._retired))
""")


def test_an_actor_shown_again_during_a_run_renders_without_a_hang(tmp_path):
    # Before the fix (every old input let go after any frame) this hung within seconds.
    done = subprocess.run([sys.executable, "-c", SCRIPT, "300"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.split() == ["done", "0"]   # and nothing is kept once the actor was drawn


def test_a_hidden_actors_old_input_is_kept_until_it_is_drawn(window, box_case, qtbot):
    assert window.open_case_folder(box_case)
    settle(window)
    builder, scene, viewer = window.viewer.builder, window.scene, window.viewer
    g = scene.guides[1]
    scene.preview_points(g, g.points + [0, 0.01, 0])   # the first move may build anew
    settle(window)
    line = builder.actors[g.uid]["line"]
    drawn = line.GetMapper().GetInputDataObject(0, 0).GetAddressAsString("vtkDataObject")
    line.SetVisibility(False)
    builder.set_input(line, line.GetMapper().GetInput().copy())
    viewer.render()
    settle(window)
    kept = builder._retired.get(line)
    assert kept is not None and kept.GetAddressAsString("vtkDataObject") == drawn, \
        "a frame without the actor leaves its mapper on the old input: it is kept"
    line.SetVisibility(True)
    viewer.render()
    settle(window)
    assert line not in builder._retired, "drawn once, it is let go"
    assert np.allclose(np.asarray(line.GetMapper().GetInput().GetPoints().GetData()), g.points)
