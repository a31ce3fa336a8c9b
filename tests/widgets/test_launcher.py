"""The launcher's process settings: start-up runs with the cyclic collector held, and its objects are frozen."""

from __future__ import annotations

import gc
import weakref

import pytest


@pytest.fixture
def unfreeze():
    yield
    gc.unfreeze()


class _Cycle:
    def __init__(self):
        self.me = self


def test_a_held_collector_collects_nothing_inside_and_freezing_keeps_its_objects_out_of_full_collections(unfreeze):
    from musclegui import collector

    runs = []

    def count(phase, info):
        if phase == "start":
            runs.append(info["generation"])

    gc.callbacks.append(count)
    try:
        with collector.held(freeze=True):
            made = [_Cycle() for _ in range(50_000)]   # many times the collector's threshold of 700
            assert not gc.isenabled()
        assert runs == [], "the collector ran inside the block"
        assert gc.isenabled()
    finally:
        gc.callbacks.remove(count)
    assert gc.get_freeze_count() > 50_000
    assert len(gc.get_objects()) < gc.get_freeze_count() / 20, "a full collection would still walk them"
    del made
    later = _Cycle()                   # made after: tracked and collectable as ever
    gone = weakref.ref(later)
    del later
    gc.collect()
    assert gone() is None


def test_a_held_collector_restores_a_collector_its_caller_had_switched_off():
    from musclegui import collector

    gc.disable()
    try:
        with collector.held():
            pass
        assert not gc.isenabled()
    finally:
        gc.enable()


def test_the_launcher_builds_the_window_with_the_collector_held_and_opens_the_case_after_freezing(
        monkeypatch, qapp, tmp_path, unfreeze):
    from musclegui import app as launcher
    from musclegui.core.io import safe_read
    from musclegui.widgets import main_window

    calls = []

    class Files:
        def offer_recovery(self):
            return False

        def open_path(self, path):
            calls.append(("open", str(path), gc.isenabled(), gc.get_freeze_count() > 0))
            return True

    class Window:
        def __init__(self, *a, **k):
            calls.append(("window", gc.isenabled()))
            self.files = Files()

        def show(self):
            calls.append(("show", gc.isenabled()))

    class Splash:
        def close(self):
            calls.append(("splash closed", gc.isenabled()))

    def show_splash(app):
        calls.append(("splash", gc.isenabled()))
        return Splash()

    from musclegui.widgets import splash

    monkeypatch.setattr(main_window, "MainWindow", Window)
    monkeypatch.setattr(splash, "show_splash", show_splash)
    monkeypatch.setattr(safe_read.READER, "start", lambda: calls.append(("reader", gc.isenabled())))
    monkeypatch.setattr(launcher, "end_on_signals", lambda app, window: None)
    monkeypatch.setattr(type(qapp), "exec", lambda self: 0)
    gc.unfreeze()
    assert launcher.main([str(tmp_path)]) == 0
    assert calls == [("splash", False), ("reader", False), ("window", False), ("show", False),
                     ("splash closed", False), ("open", str(tmp_path), True, True)]
    assert gc.isenabled()


def test_the_splash_is_on_screen_when_show_splash_returns(qapp):
    from musclegui.widgets.splash import SIZE, show_splash

    shown = show_splash(qapp)
    try:
        assert shown.isVisible()
        assert (shown.pixmap().width(), shown.pixmap().height()) == SIZE
        assert "Loading" in shown.message() and shown.painted
    finally:
        shown.close()
    assert not shown.isVisible()


def test_a_reading_child_that_cannot_start_early_does_not_stop_the_launch(monkeypatch, qapp, tmp_path, unfreeze):
    from musclegui import app as launcher
    from musclegui.core.io import safe_read
    from musclegui.widgets import main_window

    opened = []

    class Window:
        def __init__(self, *a, **k):
            self.files = self

        def show(self):
            pass

        def offer_recovery(self):
            return False

        def open_path(self, path):
            opened.append(str(path))
            return True

    def no_process():
        raise OSError(11, "Resource temporarily unavailable")

    monkeypatch.setattr(main_window, "MainWindow", Window)
    monkeypatch.setattr(safe_read.READER, "start", no_process)
    monkeypatch.setattr(launcher, "end_on_signals", lambda app, window: None)
    monkeypatch.setattr(type(qapp), "exec", lambda self: 0)
    assert launcher.main([str(tmp_path)]) == 0
    assert opened == [str(tmp_path)]   # the first read starts the child again, and says so if it cannot
    assert gc.isenabled()


def test_the_view_smooths_edges_with_fxaa_without_building_a_spare_render_window(monkeypatch, qtbot, tmp_path):
    # pyvista's enable_anti_aliasing("fxaa") asks uses_egl(), which on X constructs a render
    # window to find out (0.1 s of every window's start); on X with VTK's X build the view
    # switches FXAA on itself.
    from pyvista.plotting import renderer as pv_renderer
    from PySide6.QtGui import QGuiApplication

    from .conftest import shown_window

    if QGuiApplication.platformName() != "xcb":
        pytest.skip("the shortcut is for X; elsewhere pyvista decides")

    def probe():
        raise AssertionError("pyvista's EGL probe ran")

    monkeypatch.setattr(pv_renderer, "uses_egl", probe)
    window = shown_window(qtbot, tmp_path)
    try:
        renderers = list(window.viewer.plotter.renderers)
        assert renderers and all(r.GetUseFXAA() for r in renderers)
        assert window.viewer.plotter.render_window.GetMultiSamples() == 0
    finally:
        window.close()
