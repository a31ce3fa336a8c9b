"""The launcher's process settings: start-up's objects are left out of Python's full collections."""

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


def test_freezing_keeps_start_up_out_of_full_collections_and_its_garbage_out_of_the_freeze(unfreeze):
    from musclegui.app import freeze_startup_objects

    garbage = _Cycle()
    gone = weakref.ref(garbage)
    del garbage                        # unreachable, but only the cyclic collector frees it
    frozen = freeze_startup_objects()
    assert gone() is None, "start-up's garbage was frozen instead of freed"
    assert frozen > 10_000             # VTK, pyvista and Qt are imported in this process
    assert len(gc.get_objects()) < frozen / 20, "a full collection would still walk start-up's objects"
    later = _Cycle()                   # made after: tracked and collectable as ever
    gone = weakref.ref(later)
    del later
    gc.collect()
    assert gone() is None


def test_the_launcher_freezes_after_showing_the_window_and_before_opening_the_case(monkeypatch, qapp, tmp_path,
                                                                                    unfreeze):
    from musclegui import app as launcher
    from musclegui.widgets import main_window

    calls = []

    class Files:
        def offer_recovery(self):
            return False

        def open_path(self, path):
            calls.append(("open", str(path)))
            return True

    class Window:
        def __init__(self, *a, **k):
            calls.append("window")
            self.files = Files()

        def show(self):
            calls.append("show")

    def freeze():
        calls.append("freeze")
        return 0

    monkeypatch.setattr(main_window, "MainWindow", Window)
    monkeypatch.setattr(launcher, "freeze_startup_objects", freeze)
    monkeypatch.setattr(launcher, "end_on_signals", lambda app, window: None)
    monkeypatch.setattr(type(qapp), "exec", lambda self: 0)
    assert launcher.main([str(tmp_path)]) == 0
    assert calls == ["window", "show", "freeze", ("open", str(tmp_path))]
