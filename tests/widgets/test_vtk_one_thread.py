"""No VTK object is made or used off the GUI thread: a run, a live drag with a run ahead, a cut, a
suggestion and an autosave all compute in the engine process (docs/decisions.md, 168).

A profile hook on every thread started after it records each Python call into pyvista, VTK's
Python modules or musclegui.core, and each call of a VTK object's method, made on a thread other
than the main one. A positive control shows the hook sees such a call.
"""

from __future__ import annotations

import sys
import threading
from pathlib import Path

import numpy as np
import pytest
from PySide6.QtCore import QEvent, QPointF
from PySide6.QtWidgets import QApplication

from .conftest import ViewDriver, flush_posted, live_on, open_editing, run_and_settle, shown_window

WATCHED = tuple(str(Path(m.__file__).resolve().parent) for m in (
    __import__("pyvista"), __import__("vtkmodules"), __import__("musclegui.core", fromlist=["core"])))


class OffThreadVTK:
    """Records calls into VTK (or code that uses it) made off the main thread."""

    def __init__(self):
        self.calls: list[str] = []
        self.main = threading.main_thread()

    def __call__(self, frame, event, arg):
        if threading.current_thread() is self.main:
            return
        if event == "call":
            name = frame.f_code.co_filename
            if name.startswith(WATCHED):
                self.calls.append(f"{threading.current_thread().name}: {name}:{frame.f_code.co_name}")
        elif event == "c_call":
            owner = getattr(arg, "__self__", None)
            module = type(owner).__module__ if owner is not None else getattr(arg, "__module__", "") or ""
            if module.startswith("vtkmodules"):
                self.calls.append(f"{threading.current_thread().name}: {module}.{arg.__name__}")

    def __enter__(self):
        threading.setprofile(self)
        return self

    def __exit__(self, *exc):
        threading.setprofile(None)


@pytest.fixture
def watched_window(qtbot, tmp_path):
    """A window made after the hook is on, so that every thread it starts is watched."""
    with OffThreadVTK() as hook:
        w = shown_window(qtbot, tmp_path)
        w.hook = hook
        yield w
        w.close()
        QApplication.processEvents()


def test_the_hook_sees_vtk_used_on_a_thread():
    import pyvista as pv

    with OffThreadVTK() as hook:
        t = threading.Thread(target=lambda: pv.Sphere().n_points, name="control")
        t.start()
        t.join()
    assert any(c.startswith("control:") for c in hook.calls)


def test_runs_drags_cuts_suggestions_and_autosaves_use_vtk_on_the_gui_thread_only(watched_window, box_case,
                                                                                      qtbot):
    window = watched_window
    guide = open_editing(window, box_case)
    run_and_settle(window, qtbot)
    # A live drag that rests (a run ahead) and is released where it rested.
    results = live_on(window, qtbot)
    driver = ViewDriver(window)
    start = driver.qt_pos(guide.points[3])
    end = driver.qt_pos(guide.points[3] + [1.0, 1.5, 0.0])
    driver.send(QEvent.MouseButtonPress, start)
    driver.send(QEvent.MouseMove, QPointF(end))
    qtbot.waitUntil(lambda: window.runner.prepared is not None, timeout=60000)
    driver.send(QEvent.MouseButtonRelease, end)
    qtbot.waitUntil(lambda: len(results) >= 2 and not window.runner.busy, timeout=60000)
    window.act_live.setChecked(False)
    # A cut of an edited outline.
    outline = window.scene.outlines[0]
    window.scene.set_points(outline, np.asarray(outline.points) * [0.98, 0.98, 1.0])
    window.session.recut(outline)
    qtbot.waitUntil(lambda: window.jobs.pending == 0, timeout=60000)
    assert outline.area is not None
    # Suggested guides and an autosave.
    assert window.editing.suggest_guides(3)
    qtbot.waitUntil(lambda: window.jobs.pending == 0, timeout=60000)
    assert len(window.scene.guides) == 3
    window.session._autosave_pending = True
    assert window.autosave() is not None
    qtbot.waitUntil(lambda: window.jobs.pending == 0, timeout=60000)
    assert (window.session.autosaver.folder / "project.json").exists()
    flush_posted(qtbot)
    assert window.hook.calls == [], f"VTK used off the GUI thread: {sorted(set(window.hook.calls))[:10]}"
    assert sys.getprofile() is None
