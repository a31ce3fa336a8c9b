"""Ctrl-C and SIGTERM on the running application: close without asking, keep unsaved work, exit 130/143."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import threading
from pathlib import Path

import numpy as np
import pytest

from musclegui.logic import project as projects
from musclegui.logic.autosave import Autosaver, autosave_root
from musclegui.logic.session import Session

ROOT = Path(__file__).resolve().parents[2]

#: The application as app.main runs it, with its settings and autosave in a test folder, and an
#: edit made when asked: then it says "ready" and waits in Qt's event loop for the signal.
DRIVER = textwrap.dedent("""
    import sys
    from pathlib import Path
    from PySide6.QtCore import QSettings, QTimer
    from PySide6.QtWidgets import QApplication
    from musclegui.app import end_on_signals
    from musclegui.logic.commands import SetPoints
    from musclegui.widgets.main_window import MainWindow

    case, base, edit = sys.argv[1], Path(sys.argv[2]), sys.argv[3] == "edit"
    app = QApplication(sys.argv[:1])
    w = MainWindow(settings=QSettings(str(base / "s.ini"), QSettings.IniFormat), autosave_base=base)
    w.show()
    ticker = end_on_signals(app, w)
    assert w.files.open_case_folder(case)
    if edit:
        g = w.scene.guides[0]
        moved = g.points.copy()
        moved[1, 1] += 0.25
        w.undo_stack.push(SetPoints(w.scene, g, moved, "Move point"))
    def ready():
        print("ready", flush=True)
    QTimer.singleShot(0, ready)
    sys.exit(app.exec())
""")


def _run_and_signal(case, base, number, edit):
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen([sys.executable, "-c", DRIVER, str(case), str(base), "edit" if edit else "none"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=ROOT)
    watchdog = threading.Timer(120, proc.kill)   # a child that never says "ready" must not hang the run
    watchdog.start()
    try:
        line = proc.stdout.readline()   # blocks until the window is up and the edit made
        assert line.strip() == "ready", proc.stderr.read()
        proc.send_signal(number)
        _, err = proc.communicate(timeout=60)
    finally:
        watchdog.cancel()
        if proc.poll() is None:
            proc.kill()
    return proc.returncode, err


@pytest.mark.parametrize("number, status, word", [(signal.SIGINT, 130, "interrupted"),
                                                  (signal.SIGTERM, 143, "terminated")])
def test_a_signal_keeps_unsaved_work_for_the_next_start(box_case, tmp_path, number, status, word):
    code, err = _run_and_signal(box_case, tmp_path, number, edit=True)
    assert code == status, err
    lines = [x for x in err.splitlines() if x.startswith("musclegui:")]
    assert len(lines) == 1 and lines[0].startswith(f"musclegui: {word}; the unsaved work is in ")
    assert "Traceback" not in err
    # The next start offers it, with the edit in it.
    found = Session(tmp_path).crashed_autosaves()
    assert len(found) == 1
    data = projects.read_project_file(found[0]["folder"])
    assert data is not None and "autosave" in data
    session = Session(None)
    session.recover(found[0])
    original = Session(None)
    original.open_case(box_case)
    moved = np.asarray(session.scene.guides[0].points)
    before = np.asarray(original.scene.guides[0].points)
    assert np.isclose(moved[1, 1] - before[1, 1], 0.25) and np.allclose(np.delete(moved, 1, 0),
                                                                          np.delete(before, 1, 0))


def test_a_signal_with_nothing_unsaved_leaves_no_autosave(box_case, tmp_path):
    code, err = _run_and_signal(box_case, tmp_path, signal.SIGINT, edit=False)
    assert code == 130, err
    assert [x for x in err.splitlines() if x.startswith("musclegui:")] == ["musclegui: interrupted"]
    root = autosave_root(tmp_path)
    assert not root.exists() or not any(root.iterdir())
    assert Session(tmp_path).crashed_autosaves() == []


def test_end_on_signal_closes_without_asking_and_keeps_the_autosave(window, box_case, qtbot, monkeypatch):
    """The window's part alone: no question even with unsaved work; a clean close would delete the autosave."""
    from PySide6.QtWidgets import QMessageBox

    from musclegui.logic.commands import SetPoints

    asked = []
    monkeypatch.setattr(QMessageBox, "question", lambda *a, **k: asked.append(a) or QMessageBox.Cancel)
    assert window.files.open_case_folder(box_case)
    qtbot.waitUntil(lambda: window.jobs.pending == 0, timeout=30000)
    g = window.scene.guides[0]
    window.session.undo.push(SetPoints(window.scene, g, g.points + [0, 0.1, 0], "nudge"))
    assert window.session.modified
    window.confirm_close = True         # as in the application: a normal close would ask
    kept = window.end_on_signal()
    assert asked == [] and not window.isVisible()
    assert kept is not None and (kept / projects.PROJECT_FILE).exists()
    data = projects.read_project_file(kept)
    assert data is not None and "autosave" in data
    Autosaver.discard_other(kept)


def test_a_normal_close_still_deletes_this_instances_autosave(window, box_case, qtbot):
    from musclegui.logic.commands import SetPoints

    assert window.files.open_case_folder(box_case)
    g = window.scene.guides[0]
    window.session.undo.push(SetPoints(window.scene, g, g.points + [0, 0.1, 0], "nudge"))
    folder = window.session.autosave()
    qtbot.waitUntil(lambda: window.jobs.pending == 0 and (folder / projects.PROJECT_FILE).exists(),
                    timeout=30000)
    window.close()                      # confirm_close is off in tests: no question
    assert not folder.exists()


def test_end_on_signal_during_a_run_keeps_the_newest_work(window, box_case, qtbot, held_engine):
    """An autosave asked for while a run holds the jobs is dropped on close: the kept autosave is still current."""
    from musclegui.logic.commands import SetPoints

    assert window.files.open_case_folder(box_case)
    qtbot.waitUntil(lambda: window.jobs.pending == 0, timeout=30000)
    phases = []
    window.runner.progress.connect(lambda f, p: phases.append(p))
    window.runs.run()
    qtbot.waitUntil(lambda: len(phases) >= 1, timeout=10000)   # held by the test: jobs wait
    g = window.scene.guides[0]
    moved = g.points + [0, 0.3, 0]
    window.session.undo.push(SetPoints(window.scene, g, moved, "nudge"))
    window.session.autosave()            # held behind the run
    assert window.jobs.pending >= 1
    kept = window.end_on_signal()        # cancels the held run, drops the held autosave
    assert kept is not None
    again = Session(None)
    again.recover({"folder": kept})
    assert np.allclose(again.scene.guides[0].points, moved)
    Autosaver.discard_other(kept)
