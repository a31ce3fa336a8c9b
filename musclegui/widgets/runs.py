"""The window's runs: the runner's signals shown in the progress bar, the view and the result panels.

:class:`Runs` (``window.runs``) owns the :class:`~musclegui.widgets.runner.Runner`;
the policy of when to run is the runner's scheduler's, and the result panels
(Quality, Inspect, the out-of-date label) follow the scene's result item.
"""

from __future__ import annotations

import sys

from PySide6.QtCore import Qt
from PySide6.QtWidgets import QMessageBox

from musclegui.logic.scene import RESULT, Change
from musclegui.logic.session import EDIT_DELAY_MS

from .runner import Runner

#: How long live mode holds the frame after an edit for the new result (ms).
LIVE_HOLD_MS = 250


class Runs:
    """Starts, cancels and shows runs for one window."""

    def __init__(self, window):
        self.w = window
        self.scene, self.session, self.viewer = window.scene, window.session, window.viewer
        self.runner = Runner(self._make_input, parent=window, make_ahead_input=self._make_ahead_input,
                             engine=window.engine)
        r = self.runner
        r.started.connect(self._started)
        r.progress.connect(self._progress)
        r.drafted.connect(self._drafted)
        r.finished.connect(self._finished)
        r.failed.connect(self._failed)
        r.cancelled.connect(self._cancelled_run)
        r.busyChanged.connect(self.busy_changed)
        r.workingChanged.connect(lambda busy: window.jobs.hold() if busy else window.jobs.release())
        self._cancelled = False  # the user cancelled: no progress is shown until the next run starts
        self.session.runRequested.connect(self._live_run)
        self.session.aheadRequested.connect(r.prepare)
        self.scene.itemAdded.connect(self._on_item_added)
        self.scene.itemChanged.connect(self._on_item_changed)
        self.scene.itemRemoved.connect(self._on_item_removed)

    # ------------------------------------------------------------ input
    def _make_input(self):
        # Cuts still running finish first: the run then takes their areas instead of cutting
        # again, and never computes beside a job (see JobRunner).
        self.w.jobs.wait()
        return self.session.make_input()

    def _make_ahead_input(self):
        # A cut still to come changes the input: the release's run waits for it instead.
        return None if self.w.jobs.pending else self.session.ahead_input()

    def _live_run(self, delay) -> None:
        if delay == EDIT_DELAY_MS:
            # The new result follows shortly: draw the edit and the result in one frame. (Held
            # first: a result computed ahead of a released drag arrives within the request.)
            self.viewer.hold(LIVE_HOLD_MS)
        # Taken at once, the request would wait for the cuts in flight and deliver them inside
        # this edit's signals: with cuts pending it waits for its delay instead.
        self.runner.request(delay, ahead_now=not self.w.jobs.pending)

    # -------------------------------------------------------- run, stop
    def run(self) -> None:
        self.runner.run_now()

    def cancel_run(self) -> None:
        """Cancel at once as far as the window is concerned: nothing of that run is shown any more."""
        if not self.runner.busy:
            return
        self.runner.cancel()
        self._cancelled = True
        self.viewer.release()
        self.w.progress.setFormat("cancelled")
        self.w.act_cancel.setEnabled(False)
        self.w.cancel_button.setEnabled(False)

    def busy_changed(self, busy: bool) -> None:
        w = self.w
        w.act_cancel.setEnabled(busy and not self._cancelled)
        w.cancel_button.setEnabled(busy and not self._cancelled)
        if not busy and not w.progress.format().startswith(("done", "failed", "cancelled")):
            w.progress.setFormat("idle")

    def _set_progress(self, value: int, text: str) -> None:
        # QProgressBar.setValue repaints at once, and with it every widget waiting for a repaint
        # (after a result rebuilt the panels, all of them): that made a live result's frame wait.
        # With updates off it only schedules a repaint, for when the frame is out.
        bar = self.w.progress
        bar.setUpdatesEnabled(False)
        try:
            bar.setValue(value)
            bar.setFormat(text)
        finally:
            bar.setUpdatesEnabled(True)

    # ------------------------------------------------ the runner's news
    def _started(self) -> None:
        self.viewer.drop_ahead()   # what an earlier run drew ahead is not this run's
        self._cancelled = False
        # A request served by a run ahead that had finished starts and ends at once, with no
        # busy signal either way: Cancel is offered only while something runs.
        self.busy_changed(self.runner.busy)
        self._set_progress(0, "starting")

    def _progress(self, fraction, phase) -> None:
        if self._cancelled:
            return  # a cancelled run's last reports must not bring its bar back
        self._set_progress(int(round(1000 * fraction)), f"{phase} %p%")

    def _drafted(self, draft) -> None:
        # The run's fibres before its trust checks: the viewer may draw them meanwhile, unseen
        # until the result comes with the same fibres (Viewer.draw_ahead).
        if not self._cancelled:
            self.viewer.draw_ahead(draft)

    def _finished(self, dec) -> None:
        if not self._cancelled:
            self.show_result(dec)

    def show_result(self, dec) -> None:
        # A harmonic result has no layers (every fibre is "layer 0"): coloured by layer, its legend
        # would say nothing. It is shown by start area instead, and Inspect's box says so.
        inspect = self.w.inspect.colour_by
        if dec.params.fibre_method == "harmonic" and inspect.currentText() == "Layer":
            inspect.setCurrentText("Start area")
        # The scene first: while live mode's hold is on, the viewer draws the new fibres as soon
        # as it has built them, before the panels observing the result rebuild.
        with self.viewer.taking(dec):
            entries = self.session.set_result(dec)
        self.viewer.release()
        self._set_progress(1000, f"done: {dec.n_fibres} fibres")
        self.w.log_panel.set_warnings("result", entries)
        self.busy_changed(self.runner.busy)

    def _failed(self, message, details) -> None:
        w = self.w
        self.viewer.release()
        w.progress.setFormat("failed")
        w.log(f"Run failed: {message}", "error")
        if details:
            w.log(details, "error")
        if not w.act_live.isChecked():
            if w.interactive:
                QMessageBox.warning(w, "Decomposition failed", message)
            else:
                print(f"musclegui: decomposition failed: {message}", file=sys.stderr)

    def _cancelled_run(self) -> None:
        self.viewer.release()
        self.w.progress.setFormat("cancelled")
        self.w.log("Run cancelled.")

    # ------------------------------------- the result panels follow the scene
    def _show_quality(self, res) -> None:
        """The Quality tab follows the scene's result: its figures, whether they are out of date, or none."""
        panel = self.w.quality_panel
        panel.set_result(None if res is None else res.decomposition, res is not None and res.stale)
        self.w.log_panel.set_count(panel, "Quality", panel.flagged)
        self.w.architecture_panel.set_result(None if res is None else res.decomposition)

    def _show_stale(self) -> None:
        res = self.scene.result
        stale = res is not None and res.stale
        label = self.w.stale_label
        label.setText("Fibres out of date: press F5" if stale else "")
        label.setToolTip("The case or the parameters changed after this run; Live (F6) re-runs "
                         "after every edit." if stale else "")

    def _on_item_added(self, item) -> None:
        if item.kind != RESULT:
            return
        self._show_quality(item)
        # The result reached the scene (and the viewer built it); the panels follow it from there.
        # Inspect's own option signal would make the viewer build the same result a second
        # time: it is held back, and the layer choice is passed on only if it changed.
        inspect = self.w.inspect
        inspect.blockSignals(True)
        try:
            inspect.set_result(item.decomposition)
        finally:
            inspect.blockSignals(False)
        rows = [inspect.inner.item(i) for i in range(inspect.inner.count())]
        ticked = {r.data(Qt.UserRole) for r in rows if r.checkState() == Qt.Checked}
        current = self.viewer.options.layers
        if not ((current is None and len(ticked) == len(rows)) or current == ticked):
            self.viewer.set_result_options(layers=ticked)
        self._show_stale()

    def _on_item_changed(self, item, what) -> None:
        if what == Change.STALE:
            self._show_stale()
            if item.kind == RESULT:
                self.w.quality_panel.set_stale(item.stale)

    def _on_item_removed(self, item) -> None:
        if item.kind != RESULT:
            return
        self._show_stale()
        if self.scene.result is None:
            self._show_quality(None)
            # Nothing of the old result stays on screen: its fibre in Inspect, its "done" line.
            self.w.inspect.set_result(None)
            self.w.inspect.picked.setText("Click a fibre to see its values.")
            if not self.runner.busy:
                self.w.progress.setValue(0)
                self.w.progress.setFormat("idle")
