"""The launcher's splash: something on screen while VTK, pyvista and the engine are imported.

The window needs seconds of imports before it can be built (VTK's OpenGL
back end, pyvista and the matplotlib it loads, docs/performance.md); until
then a user saw nothing. This module imports Qt only, so that the splash
shows almost at once.

Not a ``QSplashScreen``: its ``show()`` waits for the window manager to
report the window mapped, which on X11 and Wayland never comes while the
program is busy, so it returned only after its timeout (decision 216).
"""

from __future__ import annotations

import time

from PySide6.QtCore import QEventLoop, QRectF, Qt
from PySide6.QtGui import QColor, QFont, QGuiApplication, QLinearGradient, QPainter, QPixmap
from PySide6.QtWidgets import QApplication, QWidget

#: The splash's size in pixels, and its colours: those of the 3D view's background.
SIZE = (460, 180)
TOP, BOTTOM, TEXT, SUBTITLE = "#4a5060", "#26282c", "#e8e8ea", "#b8bcc6"
#: How long :func:`show_splash` waits for the splash's first paint (the X server's expose).
PAINT_WAIT_S = 0.25


def _picture() -> QPixmap:
    w, h = SIZE
    pixmap = QPixmap(w, h)
    painter = QPainter(pixmap)
    gradient = QLinearGradient(0, 0, 0, h)
    gradient.setColorAt(0.0, QColor(TOP))
    gradient.setColorAt(1.0, QColor(BOTTOM))
    painter.fillRect(0, 0, w, h, gradient)
    painter.setPen(QColor(TEXT))
    title = QFont()
    title.setPointSize(24)
    title.setBold(True)
    painter.setFont(title)
    painter.drawText(QRectF(24, 24, w - 48, 44), Qt.AlignLeft | Qt.AlignVCenter, "musclegui")
    body = QFont()
    body.setPointSize(10)
    painter.setFont(body)
    painter.setPen(QColor(SUBTITLE))
    painter.drawText(QRectF(24, 72, w - 48, 40), Qt.AlignLeft | Qt.TextWordWrap,
                     "Muscle fibres through the volume of a surface model")
    painter.end()
    return pixmap


class Splash(QWidget):
    """A frameless window on top of the others, showing a picture and one line of status.

    Parameters
    ----------
    pixmap : QPixmap
        Its picture; the window takes its size.
    """

    def __init__(self, pixmap: QPixmap):
        super().__init__(None, Qt.SplashScreen | Qt.FramelessWindowHint | Qt.WindowStaysOnTopHint)
        self._pixmap = pixmap
        self._message = ""
        #: Whether it has been painted at least once.
        self.painted = False
        self.setFixedSize(pixmap.size())
        screen = QGuiApplication.primaryScreen()
        if screen is not None:
            self.move(screen.availableGeometry().center() - self.rect().center())

    def pixmap(self) -> QPixmap:
        return self._pixmap

    def message(self) -> str:
        return self._message

    def showMessage(self, text: str) -> None:  # noqa: N802 - the name QSplashScreen gives it
        """Show ``text`` as the status line."""
        self._message = text
        self.update()

    def paintEvent(self, event) -> None:  # noqa: N802 - Qt's name
        painter = QPainter(self)
        painter.drawPixmap(0, 0, self._pixmap)
        painter.setPen(QColor(TEXT))
        painter.drawText(QRectF(self.rect()).adjusted(24, 0, -24, -18), Qt.AlignLeft | Qt.AlignBottom,
                         self._message)
        painter.end()
        self.painted = True


def show_splash(app: QApplication) -> Splash:
    """Show the splash and return it once painted; ``close()`` it when the window is shown.

    Parameters
    ----------
    app : QApplication
        Its events are handled until the splash is painted (at most
        :data:`PAINT_WAIT_S`): the imports that follow keep the event loop
        from running, so an unpainted splash would stay an empty frame.

    Returns
    -------
    Splash
    """
    splash = Splash(_picture())
    splash.showMessage("Loading the 3D view and the engine...")
    splash.show()
    give_up = time.monotonic() + PAINT_WAIT_S
    while not splash.painted and time.monotonic() < give_up:
        app.processEvents(QEventLoop.AllEvents, 10)
    return splash
