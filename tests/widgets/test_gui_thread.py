"""Where the window's jobs compute, and the job runner's order (docs/decisions.md, 78 and 168).

The logic layer's jobs (cuts, suggestions, autosaves) compute in the engine
process, one at a time, in order, and are delivered on the GUI thread in that
order; the window's event loop runs meanwhile. The policy tests here use the
tests' thread bridge (their jobs are closures over threading events); the
process itself is tested in test_engine_process.py. They never compute beside a
decomposition: held while one runs, and delivered before a run makes its
input. VTK's SMP backend is chosen as Sequential before VTK is first
imported, by the launcher and by the test suite (a run's and a render's SMP
thread pools were seen to deadlock under load).
"""

from __future__ import annotations

import pytest

import os
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np

from musclegui.logic.jobs import Job

from .conftest import PostedMarker, flush_posted
from .thread_engine import ThreadBridge

ROOT = Path(__file__).resolve().parents[2]
VAR = "VTK_SMP_BACKEND_IN_USE"


def _recording_job(log, name="job", gate: threading.Event | None = None, fail=False,
                   started: threading.Event | None = None):
    def compute():
        log.append((name, "compute", threading.get_ident()))
        if started is not None:
            started.set()
        if gate is not None:
            gate.wait(5)
        if fail:
            raise ValueError(f"{name} failed")
        return name

    return Job(name, compute, lambda out: log.append((out, "apply", threading.get_ident())),
               lambda exc: log.append((name, "failed", threading.get_ident())))


def test_jobs_compute_on_a_worker_in_order_and_are_delivered_on_the_gui_thread(qtbot):
    from musclegui.widgets.jobs import JobRunner

    runner = JobRunner(ThreadBridge())
    log = []
    for name, fail in (("a", False), ("b", True), ("c", False)):
        runner.submit(_recording_job(log, name, fail=fail))
    qtbot.waitUntil(lambda: runner.pending == 0, timeout=5000)
    gui = threading.main_thread().ident
    computed = [t for _, step, t in log if step == "compute"]
    delivered = [(n, t) for n, step, t in log if step != "compute"]
    assert len(set(computed)) == 1 and computed[0] != gui, "every job computes on the one worker thread"
    assert delivered == [("a", gui), ("b", gui), ("c", gui)], "delivered on the GUI thread, in order"
    runner.shutdown()


def test_the_event_loop_runs_while_a_job_computes(qtbot):
    """A slow job (a large bone's cut, a suggestion) leaves the window responsive."""
    from musclegui.widgets.jobs import JobRunner

    runner = JobRunner(ThreadBridge())
    gate, log = threading.Event(), []
    runner.submit(_recording_job(log, "slow", gate=gate))
    ticks = []
    # Taken on the GUI thread, and only if its event loop turns while the job is still computing.
    marker = PostedMarker(lambda: (ticks.append(runner.pending), gate.set()))
    marker.post()
    qtbot.waitUntil(lambda: runner.pending == 0, timeout=8000)
    assert ticks == [1], "the timer fired while the job was still computing"
    assert [step for _, step, _ in log] == ["compute", "apply"]
    runner.shutdown()


def test_wait_delivers_the_jobs_in_flight_at_once(qtbot):
    from musclegui.widgets.jobs import JobRunner

    runner = JobRunner(ThreadBridge())
    gate, started, log = threading.Event(), threading.Event(), []
    runner.submit(_recording_job(log, "a", gate=gate, started=started))
    runner.submit(_recording_job(log, "b"))

    def open_gate():  # another thread: the GUI thread is blocked in wait()
        started.wait(5)
        log.append(("gate", "opened", threading.get_ident()))
        gate.set()

    threading.Thread(target=open_gate, daemon=True).start()
    assert runner.wait()
    steps = [(n, step) for n, step, _ in log]
    assert steps.index(("gate", "opened")) < steps.index(("a", "apply")), "wait() waited for the job"
    assert [(n, step) for n, step, _ in log if step == "apply"] == [("a", "apply"), ("b", "apply")]
    assert runner.pending == 0
    flush_posted(qtbot)     # the worker's queued signals arrive later and deliver nothing twice
    assert len(log) == 5 and runner.pending == 0
    runner.shutdown()


def test_jobs_wait_while_a_decomposition_runs(qtbot):
    from musclegui.widgets.jobs import JobRunner

    runner = JobRunner(ThreadBridge())
    log = []
    runner.hold()                       # a run started: its worker uses VTK
    runner.submit(_recording_job(log))
    flush_posted(qtbot)
    assert runner.wait()                # a started job would be computed here: held ones are not
    assert log == [] and runner.pending == 1 and not runner.computing
    runner.release()                    # the run ended
    qtbot.waitUntil(lambda: runner.pending == 0, timeout=5000)
    assert [step for _, step, _ in log] == ["compute", "apply"]
    assert log[0][2] != threading.main_thread().ident
    runner.shutdown()


def _keyed(log, name, key, gate=None):
    job = _recording_job(log, name, gate=gate)
    job.supersedes = key
    return job


def test_a_newer_job_drops_the_older_one_it_supersedes_if_that_has_not_started(qtbot):
    """Edits during a run must not pile up cuts: only the newest cut of an outline is computed."""
    from musclegui.widgets.jobs import JobRunner

    runner = JobRunner(ThreadBridge())
    log = []
    runner.hold()                                       # a run is going: jobs wait
    for k in range(5):
        runner.submit(_keyed(log, f"cut A{k}", ("cut", 1)))
    runner.submit(_keyed(log, "cut B", ("cut", 2)))
    runner.submit(_recording_job(log, "plain"))
    assert runner.pending == 3
    runner.release()
    qtbot.waitUntil(lambda: runner.pending == 0, timeout=5000)
    assert [n for n, step, _ in log if step == "apply"] == ["cut A4", "cut B", "plain"]
    # Not held, but queued behind a job that is computing: dropped too; the one computing is not.
    log.clear()
    gate = threading.Event()
    runner.submit(_keyed(log, "cut A5", ("cut", 1), gate=gate))
    qtbot.waitUntil(lambda: any(n == "cut A5" for n, _, _ in log), timeout=5000)   # it is computing
    runner.submit(_keyed(log, "cut B1", ("cut", 2)))
    runner.submit(_keyed(log, "cut B2", ("cut", 2)))
    runner.submit(_keyed(log, "cut A6", ("cut", 1)))
    gate.set()
    qtbot.waitUntil(lambda: runner.pending == 0, timeout=5000)
    assert [n for n, step, _ in log if step == "apply"] == ["cut A5", "cut B2", "cut A6"]
    runner.shutdown()


def test_after_shutdown_a_job_still_runs_and_nothing_raises(qtbot):
    """A job submitted while the window closes (after the worker ended) runs where it was submitted."""
    from musclegui.widgets.jobs import JobRunner

    runner = JobRunner(ThreadBridge())
    log = []
    runner.hold()
    runner.submit(_recording_job(log, "held"))
    assert runner.shutdown()
    assert runner.pending == 0 and log == [], "a held job is dropped on close"
    runner.submit(_recording_job(log, "late"))
    gui = threading.main_thread().ident
    assert log == [("late", "compute", gui), ("late", "apply", gui)]


def test_a_cut_asked_for_during_a_run_waits_for_it_and_runs_off_the_gui_thread(window, qtbot, box_case,
                                                                                  held_engine):
    """The window's path: an outline edited while a (held) run goes on is cut only after the run, on the worker."""
    assert window.files.open_case_folder(box_case)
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
    window.runs.run()
    qtbot.waitUntil(lambda: len(phases) >= 1, timeout=10000)   # the run is under way, held by the test
    before = outline.area
    window.scene.set_points(outline, np.asarray(outline.points) * [0.98, 0.98, 1.0])
    window.session.recut(outline)
    qtbot.waitUntil(lambda: window.jobs.pending >= 1, timeout=2000)
    assert window.jobs.wait()           # a started cut would be computed here: a held one is not
    assert threads == [] and outline.area is before, "no cut while the run's worker uses VTK"
    held_engine.open()
    qtbot.waitUntil(lambda: bool(finished) and window.jobs.pending == 0, timeout=60000)
    assert threads and threading.main_thread().ident not in threads
    assert outline.area is not before


@pytest.mark.thread_engine
def test_a_run_takes_the_cut_in_flight_and_never_computes_beside_it(window, qtbot, box_case, monkeypatch):
    """F5 right after an outline edit: the run waits for the cut on the worker, and its input has the new area."""
    assert window.files.open_case_folder(box_case)
    qtbot.waitUntil(lambda: window.jobs.pending == 0, timeout=30000)
    outline = window.scene.outlines[0]
    from musclegui.core.method import areas

    cut = areas.cut_out_area
    inside, overlap, gate = threading.Event(), [], threading.Event()

    def held_cut(*args, **kwargs):
        # Still computing when F5 comes: it ends once the run waits for it (the gate, below).
        inside.set()
        gate.wait(30)
        try:
            return cut(*args, **kwargs)
        finally:
            inside.clear()

    monkeypatch.setattr(areas, "cut_out_area", held_cut)
    wait = window.jobs.wait

    def waiting(*args, **kwargs):
        gate.set()
        return wait(*args, **kwargs)

    monkeypatch.setattr(window.jobs, "wait", waiting)
    from musclegui.widgets import runner as runner_module

    engine = runner_module._decompose
    inputs = []

    def watched(case, params, **kwargs):
        overlap.append(inside.is_set())
        inputs.append(case)
        return engine(case, params, **kwargs)

    monkeypatch.setattr(runner_module, "_decompose", watched)
    window.scene.set_points(outline, np.asarray(outline.points) * [0.98, 0.98, 1.0])
    window.session.recut(outline)
    qtbot.waitUntil(inside.is_set, timeout=10000)   # the cut is computing on the worker
    assert window.jobs.computing
    finished = []
    window.runner.finished.connect(finished.append)
    window.runs.run()
    assert outline.area is not None and window.jobs.pending == 0, "the run delivered the cut before its input"
    qtbot.waitUntil(lambda: bool(finished), timeout=60000)
    assert overlap == [False]
    new = np.asarray(outline.area.points)
    taken = [np.asarray(a.area.points) for a in inputs[0].areas if a.area is not None]
    assert any(t.shape == new.shape and np.array_equal(t, new) for t in taken), "the run took the new cut"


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
