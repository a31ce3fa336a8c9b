"""What keeps VTK on one thread at a time (docs/decisions.md): jobs on the GUI thread, sequential SMP loops.

Under load a cut computing on a worker and a render on the GUI thread were
seen to deadlock inside VTK, and so were VTK's SMP thread pools of a run and a
render. These tests pin the two remedies: the logic layer's jobs (cuts,
autosaves) compute on the GUI thread from the event loop and wait while a
decomposition runs; and VTK's SMP backend is chosen as Sequential before VTK
is first imported, by the launcher and by the test suite.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np

from musclegui.logic.session import Job

ROOT = Path(__file__).resolve().parents[2]
VAR = "VTK_SMP_BACKEND_IN_USE"


def _recording_job(log, name="job"):
    def compute():
        log.append((name, "compute", threading.get_ident()))
        return name

    return Job(name, compute, lambda out: log.append((out, "apply", threading.get_ident())),
               lambda exc: log.append((name, "failed", repr(exc))))


def test_jobs_compute_on_the_gui_thread_from_the_event_loop(qtbot):
    from musclegui.widgets.jobs import JobRunner

    runner = JobRunner()
    log = []
    runner.submit(_recording_job(log, "a"))
    runner.submit(_recording_job(log, "b"))
    assert log == [], "submit returns at once: the job runs from the event loop, so the window repaints first"
    qtbot.waitUntil(lambda: runner.pending == 0, timeout=5000)
    gui = threading.main_thread().ident
    assert log == [("a", "compute", gui), ("a", "apply", gui), ("b", "compute", gui), ("b", "apply", gui)]


def test_jobs_wait_while_a_decomposition_runs(qtbot):
    from musclegui.widgets.jobs import JobRunner

    runner = JobRunner()
    log = []
    runner.hold()                       # a run started: its worker uses VTK
    runner.submit(_recording_job(log))
    qtbot.waitUntil(lambda: not runner._queue, timeout=2000)   # nothing queued to run yet
    assert log == [] and runner.pending == 1
    runner.release()                    # the run ended
    qtbot.waitUntil(lambda: runner.pending == 0, timeout=5000)
    assert [step for _, step, _ in log] == ["compute", "apply"]
    assert {t for _, _, t in log} == {threading.main_thread().ident}


def test_a_cut_asked_for_during_a_run_waits_for_it_and_runs_on_the_gui_thread(window, qtbot, box_case,
                                                                                 held_engine):
    """The window's path: an outline edited while a (held) run goes on is cut only after the run, on the GUI thread."""
    assert window.open_case_folder(box_case)
    qtbot.waitUntil(lambda: window.jobs.pending == 0, timeout=30000)
    outline = window.scene.outlines[0]
    threads = []
    submit = window.session.submit

    def recording(job):
        compute = job.compute
        submit(Job(job.title, lambda: (threads.append(threading.get_ident()), compute())[1], job.apply, job.failed))

    window.session.submit = recording
    phases = []
    window.runner.progress.connect(lambda f, p: phases.append(p))
    finished = []
    window.runner.finished.connect(finished.append)
    window.run()
    qtbot.waitUntil(lambda: len(phases) >= 1, timeout=10000)   # the run is under way, held by the test
    before = outline.area
    window.scene.set_points(outline, np.asarray(outline.points) * [0.98, 0.98, 1.0])
    window.session.recut(outline)
    qtbot.waitUntil(lambda: window.jobs.pending >= 1, timeout=2000)
    assert threads == [] and outline.area is before, "no cut while the run's worker uses VTK"
    held_engine.open()
    qtbot.waitUntil(lambda: bool(finished) and window.jobs.pending == 0, timeout=60000)
    assert threads and set(threads) == {threading.main_thread().ident}
    assert outline.area is not before


def _first_vtk_import_sees(code: str) -> str:
    """Run ``code`` in a fresh interpreter (the variable unset); what VAR held when VTK was first imported."""
    probe = f"""
import importlib.abc, os, sys
seen = []
class Probe(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if (name == "vtkmodules" or name == "vtk") and not seen:
            seen.append(os.environ.get({VAR!r}, "<unset>"))
        return None
sys.meta_path.insert(0, Probe())
{code}
import vtkmodules.vtkCommonCore
print(seen[0] if seen else "<never imported>")
"""
    env = {k: v for k, v in os.environ.items() if k != VAR}
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    out = subprocess.run([sys.executable, "-c", probe], env=env, cwd=ROOT, capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip().splitlines()[-1]


def test_the_launcher_makes_vtk_smp_sequential_before_vtk_is_imported():
    # The launcher module, then the window (which imports VTK through pyvista).
    assert _first_vtk_import_sees("import musclegui.app\nimport musclegui.widgets.main_window") == "Sequential"


def test_the_test_suite_makes_vtk_smp_sequential_before_vtk_is_imported():
    assert _first_vtk_import_sees("import tests.conftest") == "Sequential"
    assert os.environ.get(VAR) == "Sequential"   # and so it is in this very run
