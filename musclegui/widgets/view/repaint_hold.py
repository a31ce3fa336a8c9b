"""Put off a window's repaints for a short while (live mode's edit and result share one flush)."""

from __future__ import annotations

from PySide6.QtCore import QCoreApplication, QEvent, QObject, QTimer
from PySide6.QtWidgets import QWidget


class RepaintHold(QObject):
    """Hold back a top-level window's backing-store flushes until :meth:`release` or a timeout.

    Qt repaints a window in one pass per ``UpdateRequest`` event, which it
    posts to the top-level widget after the first ``update()`` of any of
    its widgets and then not again until that pass ran. A window that holds
    an OpenGL widget (the 3D view) composes every such pass through OpenGL;
    on a software renderer (llvmpipe) that costs milliseconds of both cores
    per pass. After a live edit the window would pass two or three times
    (the edited point's table, the status bar, the progress bar) while the
    engine computes the new result, and the engine ran ~40 % slower for it
    (``benchmarks/live_drag.py``). While held, that event is taken away and
    remembered, so the widgets stay marked for repainting; the release
    posts one, and everything changed meanwhile is painted in one pass.

    Parameters
    ----------
    window : QWidget
        The top-level window whose repaints are held.
    """

    def __init__(self, window: QWidget):
        super().__init__(window)
        self._window = window
        self._taken = False
        self._timer = QTimer(self)
        self._timer.setSingleShot(True)
        self._timer.timeout.connect(self.release)
        window.installEventFilter(self)

    @property
    def active(self) -> bool:
        """Whether repaints are held now."""
        return self._timer.isActive()

    def hold(self, ms: float) -> None:
        """Hold repaints for at most ``ms`` milliseconds (a longer task shows its progress after that).

        A hold under way is not extended: a burst of edits faster than the
        engine (a held Ctrl+Z) still repaints the window every ``ms``.
        """
        if not self._timer.isActive():
            self._timer.start(max(0, int(ms)))

    def release(self) -> None:
        """End the hold; a repaint asked for meanwhile follows from the event loop."""
        self._timer.stop()
        if self._taken:
            self._taken = False
            QCoreApplication.postEvent(self._window, QEvent(QEvent.UpdateRequest))

    def eventFilter(self, obj, event) -> bool:  # noqa: N802 (Qt's name)
        if obj is self._window and event.type() == QEvent.UpdateRequest and self._timer.isActive():
            self._taken = True
            return True
        return False
