"""An engine bridge that computes on a thread of the test's own process, for tests that hold the engine.

The application computes in the engine process (:mod:`musclegui.widgets.engine`);
a test that must stop the engine inside a phase, or watch what it was given,
replaces :func:`musclegui.widgets.runner._decompose` (and for jobs, a function
the job calls), which only a thread of this process sees. Such tests ask for
this bridge with ``@pytest.mark.thread_engine`` or the ``held_engine`` fixture
(tests/widgets/conftest.py). Everything above the bridge, the scheduler, the
runner's signals, the window, is the application's own code.
"""

from __future__ import annotations

import threading
import time
import traceback
from concurrent.futures import ThreadPoolExecutor

from PySide6.QtCore import QObject, Qt, Signal

from musclegui.core.errors import CancelledError, MuscleGuiError
from musclegui.logic.engine_process import throttled


class ThreadBridge(QObject):
    """:class:`musclegui.widgets.engine.EngineBridge`'s interface, on threads."""

    _report = Signal(object, str, object)   # run, kind, value
    _called = Signal(int, bool, object)

    def __init__(self, parent=None):
        super().__init__(parent)
        self.scheduler = None
        self._report.connect(self._on_report, Qt.QueuedConnection)
        self._called.connect(self._on_called, Qt.QueuedConnection)
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="test-jobs")
        self._calls: dict = {}
        self._futures: dict = {}
        self._threads: list = []
        self._next = 0

    def warm_up(self):
        pass

    def attach(self, scheduler):
        self.scheduler = scheduler

    def start(self, run):
        from musclegui.widgets import runner as runner_module

        def work():
            progress = throttled(lambda fraction, phase: self._report.emit(run, "progress", (fraction, phase)))

            def draft(d):
                if not run.cancel_requested:
                    self._report.emit(run, "draft", d)

            try:
                result = runner_module._decompose(run.case, run.params, progress=progress,
                                                  cancel=lambda: run.cancel_requested, on_fibres=draft)
            except CancelledError:
                pass
            except MuscleGuiError as exc:
                self._report.emit(run, "failed", (str(exc), ""))
            except Exception as exc:  # noqa: BLE001
                self._report.emit(run, "failed", (f"{type(exc).__name__}: {exc}", traceback.format_exc()))
            else:
                self._report.emit(run, "done", result)
            self._report.emit(run, "ended", None)

        thread = threading.Thread(target=work, daemon=True)
        self._threads.append(thread)
        thread.start()

    def cancel(self, run):
        run.cancel_requested = True

    def _on_report(self, run, kind, value):
        self.scheduler.report(run, kind, value)

    def call(self, fn, done):
        self._next += 1
        cid = self._next
        self._calls[cid] = done

        def work():
            try:
                out, ok = fn(), True
            except Exception as exc:  # noqa: BLE001
                out, ok = exc, False
            self._called.emit(cid, ok, out)
            return ok, out

        self._futures[cid] = self._pool.submit(work)
        return cid

    def _on_called(self, cid, ok, out):
        self._futures.pop(cid, None)
        done = self._calls.pop(cid, None)
        if done is not None:
            done(ok, out)

    def wait_calls(self, cids, timeout):
        deadline = time.monotonic() + timeout
        for cid in cids:
            future = self._futures.get(cid)
            if future is None:
                continue
            try:
                ok, out = future.result(timeout=max(0.0, deadline - time.monotonic()))
            except TimeoutError:
                return False
            self._on_called(cid, ok, out)
        return True

    def stats(self, timeout=30.0):
        raise NotImplementedError("the thread engine keeps no engine cache")

    def pump(self):
        pass

    def shutdown(self, timeout=5.0):
        for thread in self._threads:
            thread.join(timeout)
        self._pool.shutdown(wait=True)
