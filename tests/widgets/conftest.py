"""Fixtures for the widget tests: a real MainWindow under Xvfb, and helpers that click in the 3D view."""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import pytest
from PySide6.QtCore import QCoreApplication, QEvent, QObject, QPointF, QSettings, Qt
from PySide6.QtGui import QMouseEvent
from PySide6.QtWidgets import QApplication

from .casegen import write_box_case


@pytest.fixture(scope="session")
def box_case(tmp_path_factory) -> Path:
    return write_box_case(tmp_path_factory.mktemp("box") / "box")


@pytest.fixture(scope="session")
def box_sample(tmp_path_factory) -> Path:
    """The project's box sample: the bundled folder, or built by the sample generator."""
    bundled = Path(__file__).resolve().parents[2] / "resources" / "samples" / "box"
    if (bundled / "m0.vtk").exists():
        return bundled
    from musclegui.samples.generate import build, write_case

    return write_case(tmp_path_factory.mktemp("sample") / "box", build("box"))


@pytest.fixture(autouse=True)
def no_modal_dialogs(monkeypatch):
    """A message box nobody answers would hang the run (and CI): record it and fail the test instead.

    Tests that expect a dialog patch ``QMessageBox`` themselves, after this.
    """
    from PySide6.QtWidgets import QMessageBox

    shown = []

    def record(kind):
        def box(parent, title, text, *args, **kwargs):
            shown.append((kind, title, text))
            return QMessageBox.Ok
        return staticmethod(box)

    for kind in ("critical", "warning", "information"):
        monkeypatch.setattr(QMessageBox, kind, record(kind))
    yield shown
    assert not shown, f"an unexpected message box was shown: {shown}"


@pytest.fixture
def dialogs(monkeypatch):
    """Error and warning boxes the test expects: recorded as (title, text), answered with Ok.

    Any other box (information, question) still fails the test through :func:`no_modal_dialogs`.
    """
    from PySide6.QtWidgets import QMessageBox

    shown = []

    def fake(parent, title, text, *a, **k):
        shown.append((title, text))
        return QMessageBox.Ok

    monkeypatch.setattr(QMessageBox, "critical", fake)
    monkeypatch.setattr(QMessageBox, "warning", fake)
    return shown


class HeldEngine:
    """The runner's engine, held at each progress report until the test opens it or the run is cancelled.

    A stand-in for a long run without a fixed delay: the run lasts exactly as
    long as the test needs. ``late_reports`` > 0 makes the engine notice a
    cancel late, as in a long phase: at its first cancel check after the
    click it still sends that many progress reports, then stops.
    """

    def __init__(self, real):
        self.real = real
        self.gate = threading.Event()
        self.late_reports = 0

    def open(self) -> None:
        self.gate.set()

    def __call__(self, case, params, progress=None, cancel=None, **engine):
        from musclegui.core.errors import CancelledError

        def cancelled():
            return cancel is not None and cancel()

        def report(f, phase):
            if progress:
                progress(f, phase)
            # A polling loop on the worker (the test thread never sleeps): a cancel frees it at once.
            while not self.gate.is_set() and not cancelled():
                self.gate.wait(0.01)

        def check():
            if cancelled():
                for k in range(self.late_reports):
                    if progress:
                        progress(0.5 + 0.4 * k / max(self.late_reports, 1), "volume")
                raise CancelledError("cancelled")
            return False

        return self.real(case, params, progress=report, cancel=check if self.late_reports else cancel, **engine)


@pytest.fixture(autouse=True)
def _engine_backend(request, monkeypatch):
    """Tests that hold or watch the engine from this process compute on a thread (see thread_engine).

    Autouse, so that it is in place before any window or runner fixture is made.
    """
    if "held_engine" in request.fixturenames or request.node.get_closest_marker("thread_engine"):
        from musclegui.widgets import engine as engine_module

        from .thread_engine import ThreadBridge

        monkeypatch.setattr(engine_module, "make_engine_bridge", ThreadBridge)


@pytest.fixture
def held_engine(monkeypatch):
    """Runs started by the window wait for the test (see :class:`HeldEngine`); freed at teardown."""
    from musclegui.widgets import runner as runner_module

    engine = HeldEngine(runner_module._decompose)
    monkeypatch.setattr(runner_module, "_decompose", engine)
    yield engine
    engine.open()


def shown_window(qtbot, tmp_path):
    """A MainWindow with its own settings and autosave folder under ``tmp_path``, shown and exposed."""
    from musclegui.widgets.main_window import MainWindow

    settings = QSettings(str(tmp_path / "settings.ini"), QSettings.IniFormat)
    w = MainWindow(settings=settings, autosave_base=tmp_path / "appdata")
    w.confirm_close = False
    w.resize(1200, 800)
    w.show()
    qtbot.waitExposed(w)
    return w


@pytest.fixture
def window(qtbot, tmp_path):
    w = shown_window(qtbot, tmp_path)
    yield w
    w.close()
    QApplication.processEvents()


class PostedMarker(QObject):
    """Counts the normal-priority events posted to it (:meth:`post`) as they are taken.

    Qt takes a thread's posted events of one priority in the order they were
    posted, so when a marker is taken, everything posted before it (queued
    signals from a worker, a widget's repaint) has been handled.
    """

    def __init__(self, on_taken=None):
        super().__init__()
        self.taken = 0
        self.on_taken = on_taken

    def post(self) -> None:
        QCoreApplication.postEvent(self, QEvent(QEvent.User))

    def event(self, event):
        if event.type() == QEvent.User:
            self.taken += 1
            if self.on_taken is not None:
                self.on_taken()
            return True
        return super().event(event)


def flush_posted(qtbot, timeout: int = 5000) -> None:
    """Wait until every event posted so far has been handled (instead of waiting a fixed time)."""
    marker = PostedMarker()
    marker.post()
    qtbot.waitUntil(lambda: marker.taken > 0, timeout=timeout)


def settle(window):
    window.viewer.render_now()
    for _ in range(3):
        QApplication.processEvents()


def run_and_settle(window, qtbot, timeout=60000):
    """Run (as the Run action does), wait for the result and its frame; returns the Decomposition."""
    with qtbot.waitSignal(window.runner.finished, timeout=timeout) as blocker:
        window.runs.run()
    settle(window)
    return blocker.args[0]


def live_on(window, qtbot):
    """Turn Live on and wait for the run it starts at once; returns the list the results are appended to."""
    results = []
    window.runner.finished.connect(results.append)
    window.act_live.setChecked(True)
    qtbot.waitUntil(lambda: len(results) == 1 and not window.runner.busy, timeout=60000)
    return results


def moved_once(window, case, index: int = 1):
    """Open a case and move guide ``index`` a little, so that its next moves update its actors in place.

    The first move may build them anew: the guide was drawn before the bones came (a smaller
    scene). Returns the guide.
    """
    assert window.files.open_case_folder(case)
    settle(window)
    guide = window.scene.guides[index]
    window.scene.preview_points(guide, guide.points + [0, 0.01, 0])
    settle(window)
    return guide


def draws_from(actor, data) -> bool:
    """Whether ``actor``'s mapper, and the inner polydata mapper that draws (pyvista's are
    ``vtkDataSetMapper``s), both take ``data`` as their input."""
    mapper = actor.GetMapper()
    inner = mapper.GetPolyDataMapper() if hasattr(mapper, "GetPolyDataMapper") else mapper
    key = data.GetAddressAsString("vtkDataObject")
    return all(m is not None and m.GetInputDataObject(0, 0) is not None
               and m.GetInputDataObject(0, 0).GetAddressAsString("vtkDataObject") == key
               for m in (mapper, inner))


def open_from_above(window, case):
    """Open a case folder and look straight down on it (+z up), fitted and drawn."""
    assert window.files.open_case_folder(case)
    window.viewer.plotter.view_xy()
    window.viewer.fit_camera()
    settle(window)


def activate(window, qtbot):
    """Make the window the active one: shortcuts only reach an active window (Xvfb has no window manager)."""
    window.windowHandle().requestActivate()
    qtbot.waitUntil(lambda: QApplication.activeWindow() is window, timeout=3000)
    window.viewer.widget.setFocus()


def open_editing(window, case, index: int = 1):
    """:func:`open_from_above`, then guide ``index`` in point editing; returns that guide."""
    open_from_above(window, case)
    guide = window.scene.guides[index]
    window.editing.edit_points(guide)
    settle(window)
    return guide


class ViewDriver:
    """Sends Qt mouse events to the interactor at the screen position of world points."""

    def __init__(self, window):
        self.window = window
        self.viewer = window.viewer
        self.widget = window.viewer.widget

    def qt_pos(self, world) -> QPointF:
        d = self.viewer.world_to_display(np.asarray(world, float))[0]
        x, y = self.viewer.display_to_qt(*d)
        return QPointF(round(x), round(y))

    def send(self, kind, pos: QPointF, button=Qt.LeftButton, buttons=None, modifiers=Qt.NoModifier):
        if buttons is None:
            buttons = Qt.NoButton if kind == QEvent.MouseButtonRelease else button
        if kind == QEvent.MouseMove:
            button = Qt.NoButton
        glob = QPointF(self.widget.mapToGlobal(pos.toPoint()))
        ev = QMouseEvent(kind, pos, glob, button, buttons, modifiers)
        QApplication.sendEvent(self.widget, ev)
        QApplication.processEvents()

    def click(self, world=None, pos=None, button=Qt.LeftButton, modifiers=Qt.NoModifier):
        pos = self.qt_pos(world) if pos is None else pos
        self.send(QEvent.MouseButtonPress, pos, button, modifiers=modifiers)
        self.send(QEvent.MouseButtonRelease, pos, button, modifiers=modifiers)

    def double_click(self, world):
        pos = self.qt_pos(world)
        self.click(pos=pos)
        self.send(QEvent.MouseButtonDblClick, pos)
        self.send(QEvent.MouseButtonRelease, pos)

    def drag(self, start_pos: QPointF, end_pos: QPointF, steps=6, button=Qt.LeftButton):
        self.send(QEvent.MouseButtonPress, start_pos, button)
        for t in np.linspace(0, 1, steps + 1)[1:]:
            p = QPointF(round(start_pos.x() + t * (end_pos.x() - start_pos.x())),
                        round(start_pos.y() + t * (end_pos.y() - start_pos.y())))
            glob = QPointF(self.widget.mapToGlobal(p.toPoint()))
            QApplication.sendEvent(self.widget, QMouseEvent(QEvent.MouseMove, p, glob, Qt.NoButton, button,
                                                            Qt.NoModifier))
            QApplication.processEvents()
        self.send(QEvent.MouseButtonRelease, end_pos, button)

    def key(self, key):
        from PySide6.QtTest import QTest
        QTest.keyClick(self.widget, key)
        QApplication.processEvents()


@pytest.fixture
def driver(window):
    return ViewDriver(window)


def surface_distance(mesh, points) -> np.ndarray:
    pts = np.asarray(points, float).reshape(-1, 3)
    _, closest = mesh.find_closest_cell(pts, return_closest_point=True)
    return np.linalg.norm(np.asarray(closest) - pts, axis=1)
