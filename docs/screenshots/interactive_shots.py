"""README screenshots that need the mouse: hover and selection while editing, a warning's highlighted fibre.

Run under a display (``xvfb-run -a python docs/screenshots/interactive_shots.py``); it drives the real
window with Qt mouse events, as the GUI tests do, and writes PNGs next to itself.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np
from PySide6.QtCore import QEvent, QPointF, QSettings, Qt
from PySide6.QtGui import QMouseEvent
from PySide6.QtWidgets import QApplication

HERE = Path(__file__).resolve().parent
SAMPLES = HERE.parents[1] / "resources" / "samples"


def pump(app, n=5):
    for _ in range(n):
        app.processEvents()


def send(w, kind, world, buttons=Qt.NoButton, button=Qt.NoButton):
    viewer = w.viewer
    d = viewer.world_to_display(np.asarray(world, float))[0]
    x, y = viewer.display_to_qt(*d)
    pos = QPointF(round(x), round(y))
    widget = viewer.widget
    ev = QMouseEvent(kind, pos, QPointF(widget.mapToGlobal(pos.toPoint())), button, buttons, Qt.NoModifier)
    QApplication.sendEvent(widget, ev)


def window(app):
    from musclegui.widgets.main_window import MainWindow

    tmp = Path(tempfile.mkdtemp(prefix="mg-shots-"))
    w = MainWindow(settings=QSettings(str(tmp / "s.ini"), QSettings.IniFormat), autosave_base=False)
    w.confirm_close = False
    w.interactive = False
    w.resize(1600, 1000)
    w.show()
    pump(app, 20)
    return w


def editing(app) -> Path:
    """two_head, one guide being edited: point 4 selected (yellow), the cursor over point 8 (white halo)."""
    w = window(app)
    w.open_case_folder(SAMPLES / "two_head")
    guide = w.scene.guides[2]
    w.edit_points(guide)
    w.viewer.standard_view("superior")
    cam = w.viewer.plotter.renderer.GetActiveCamera()
    cam.Elevation(-35)
    cam.OrthogonalizeViewUp()
    w.viewer.focus_points(guide.points)
    pump(app)
    w.viewer.render_now()
    # A click on a handle selects it; then the mouse rests over another one.
    send(w, QEvent.MouseButtonPress, guide.points[4], Qt.LeftButton, Qt.LeftButton)
    send(w, QEvent.MouseButtonRelease, guide.points[4], Qt.NoButton, Qt.LeftButton)
    for _ in range(3):
        send(w, QEvent.MouseMove, guide.points[8])
        pump(app)
    import time
    time.sleep(0.1)   # let the trailing hover fire (a script, not a test)
    pump(app, 10)
    out = w.save_screenshot(HERE / "editing_hover_selection.png")
    w.close()
    return out


def warning_fibre(app) -> Path:
    """two_head after a run: the first fibre warning clicked, its fibre highlighted and the others faded."""
    w = window(app)
    w.open_case_folder(SAMPLES / "two_head")
    done = []
    w.runner.finished.connect(done.append)
    w.run()
    while not done:
        pump(app)
    pump(app, 10)
    dec = done[0]
    bottom = np.flatnonzero(dec.group == 2)
    i = int(dec.exceeding[0]) if len(dec.exceeding) else int(bottom[len(bottom) // 2])
    if not len(dec.exceeding):
        w.log_panel.set_warnings("result", [(f"Fibre {i}: a bottom fibre", ("fibre", i))])
    lst = w.log_panel.warnings
    w.log_panel.setCurrentWidget(lst)
    row = next(lst.item(k) for k in range(lst.count()) if (lst.item(k).data(Qt.UserRole) or ("",))[0] == "fibre")
    lst.setCurrentItem(row)
    lst.itemClicked.emit(row)
    pump(app, 10)
    w.viewer.standard_view("anterior")
    cam = w.viewer.plotter.renderer.GetActiveCamera()
    cam.Elevation(25)
    cam.OrthogonalizeViewUp()
    w.viewer.plotter.renderer.ResetCameraClippingRange()
    out = w.save_screenshot(HERE / "warning_fibre.png")
    w.close()
    return out


def main() -> int:
    app = QApplication.instance() or QApplication(sys.argv[:1])
    for f in (editing, warning_fibre):
        print(f(app))
    return 0


if __name__ == "__main__":
    sys.exit(main())
