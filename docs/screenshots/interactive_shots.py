"""README screenshots that need the mouse or the keys: editing highlights and the point table, a warning's
fibre, the window after a second run, the Splits list, the Quality tab.

Run under a display (``xvfb-run -a python docs/screenshots/interactive_shots.py [SHOT ...]``, every shot
by default; names: editing, warning_fibre, second_run, splits, quality); it drives the real
window with Qt mouse and key events, as the GUI tests do, and writes PNGs next to itself. Each shot
checks what it is meant to show before it is saved, and stops with an error instead of saving a
picture that would mislead.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np
from PySide6.QtCore import QEvent, QPointF, QSettings, Qt
from PySide6.QtGui import QMouseEvent
from PySide6.QtTest import QTest
from PySide6.QtWidgets import QApplication

HERE = Path(__file__).resolve().parent
SAMPLES = HERE.parents[1] / "resources" / "samples"



def save_and_close(w, name: str) -> Path:
    """Save the window's picture as docs/screenshots/NAME and close the window."""
    out = w.files.save_screenshot(HERE / name)
    w.close()
    return out

def pump(app, n=5):
    for _ in range(n):
        app.processEvents()


def until(app, condition, what, limit=200000):
    """Process events until ``condition()``; a script, so it polls the event loop instead of sleeping."""
    for _ in range(limit):
        if condition():
            return
        app.processEvents()
    raise RuntimeError(f"gave up waiting for {what}")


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


def press_run(app, w):
    """F5 as a user presses it; returns the result."""
    done = []
    w.runner.finished.connect(done.append)
    w.windowHandle().requestActivate()
    until(app, lambda: QApplication.activeWindow() is w, "the window to become active")
    w.viewer.widget.setFocus()
    QTest.keyClick(w.viewer.widget, Qt.Key_F5)
    until(app, lambda: bool(done), "the run to finish")
    w.runner.finished.disconnect(done.append)
    pump(app, 10)
    return done[0]


def check_layer_colours(w, dec):
    """Stop unless every drawn fibre has its layer's colour and the layers have different colours."""
    from vtk.util.numpy_support import vtk_to_numpy

    mapper = w.viewer.actors[w.scene.result.uid]["fibres"].GetMapper()
    rgb = vtk_to_numpy(mapper.MapScalars(1.0))[:, :3].astype(int)
    ids = vtk_to_numpy(mapper.GetInput().GetCellData().GetArray("fibre")).astype(int)
    lut = mapper.GetLookupTable()
    want = []
    for v in dec.layer[ids]:
        c = [0.0, 0.0, 0.0]
        lut.GetColor(float(v), c)
        want.append(np.round(np.array(c) * 255))
    if np.abs(rgb - np.array(want)).max() > 1 or len({tuple(c) for c in rgb}) != len(set(dec.layer[ids].tolist())):
        raise RuntimeError("the fibres are not coloured by layer")


def click_row(table_or_list, rect):
    QTest.mouseClick(table_or_list.viewport(), Qt.LeftButton, Qt.NoModifier, rect.center())


def editing(app) -> Path:
    """two_head, guide 2 being edited: point 4 selected (yellow), the cursor over point 8 (white halo); the
    Control points table lists the guide's points, with a label and a locked point set in the table."""
    from musclegui.widgets.panels.point_table import LABEL, LOCKED

    w = window(app)
    w.files.open_case_folder(SAMPLES / "two_head")
    guide = w.scene.guides[2]
    w.editing.edit_points(guide)
    table = w.point_table.table
    until(app, lambda: table.rowCount() == len(guide.points), "the point table")
    table.item(0, LABEL).setText("origin")          # through the table, as a user types it
    table.item(len(guide.points) - 1, LABEL).setText("insertion")
    table.item(len(guide.points) - 1, LOCKED).setCheckState(Qt.Checked)
    pump(app, 10)
    if guide.point_labels[0] != "origin" or not guide.point_locked[-1]:
        raise RuntimeError("the point table did not take the label or the lock")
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
    until(app, lambda: not w.viewer.interaction._hover_timer.isActive(), "the hover")
    pump(app, 10)
    hover, selected = w.viewer.overlay_point("hover"), w.viewer.overlay_point("selected")
    if hover is None or selected is None or not np.allclose(selected, guide.points[4]) \
            or not np.allclose(hover, guide.points[8]):
        raise RuntimeError(f"hover {hover} / selection {selected} are not on points 8 / 4")
    return save_and_close(w, "editing_hover_selection.png")


def warning_fibre(app) -> Path:
    """two_head with a 20° bend threshold and no shortening: the warning of a bottom fibre clicked, that fibre highlighted and the
    others faded, so it shows through the layers above it."""
    from musclegui.core import GROUPS

    w = window(app)
    w.files.open_case_folder(SAMPLES / "two_head")
    w.parameters.editors["pennation_threshold"].setValue(20.0)
    w.parameters.editors["max_rounds"].setValue(0)      # keep the bends: shortening would take them away
    dec = press_run(app, w)
    bottom = [int(i) for i in dec.exceeding if dec.group[i] == GROUPS.index("bottom")]
    if not bottom:
        raise RuntimeError("no bottom fibre bends over 20°: pick another threshold")
    lst = w.log_panel.warnings
    w.log_panel.setCurrentWidget(lst)
    pump(app)
    row = next(lst.item(k) for k in range(lst.count()) if lst.item(k).data(Qt.UserRole) == ("fibre", bottom[0]))
    lst.scrollToItem(row)
    click_row(lst, lst.visualItemRect(row))
    pump(app, 10)
    if list(w.viewer.highlighted) != [bottom[0]]:
        raise RuntimeError(f"the warning's fibre {bottom[0]} is not highlighted: {list(w.viewer.highlighted)}")
    w.viewer.standard_view("anterior")
    cam = w.viewer.plotter.renderer.GetActiveCamera()
    cam.Elevation(25)
    cam.OrthogonalizeViewUp()
    w.viewer.plotter.renderer.ResetCameraClippingRange()
    return save_and_close(w, "warning_fibre.png")


def second_run(app) -> Path:
    """two_head after F5 twice with nothing changed: still coloured by layer (issue 9.1)."""
    w = window(app)
    w.files.open_case_folder(SAMPLES / "two_head")
    for g in w.scene.guides:          # the fibres' colours are the point here
        w.scene.set_style(g, visible=False)
    w.viewer.standard_view("anterior")
    cam = w.viewer.plotter.renderer.GetActiveCamera()
    cam.Elevation(35)
    cam.Azimuth(-20)
    cam.OrthogonalizeViewUp()
    w.viewer.fit_camera()
    cam.Zoom(0.9)                     # clear of the legend
    first = press_run(app, w)
    check_layer_colours(w, first)
    second = press_run(app, w)
    if second is first:
        raise RuntimeError("the second run gave no new result")
    check_layer_colours(w, second)
    w.log_panel.setCurrentWidget(w.log_panel.text)
    pump(app, 10)
    return save_and_close(w, "two_head_second_run.png")


def splits(app) -> Path:
    """two_head after a run: the Splits list, one split clicked (marked in yellow and focused)."""
    w = window(app)
    w.files.open_case_folder(SAMPLES / "two_head")
    dec = press_run(app, w)
    if len(dec.splits) < 2:
        raise RuntimeError("two_head gave fewer than two splits")
    panel = w.warnings.splits
    w.log_panel.setCurrentWidget(panel)
    w.resizeDocks([w.log_dock], [230], Qt.Vertical)   # room for every row of the list
    w.scene.set_style(w.scene.muscle, visible=False)
    pump(app)
    w.viewer.standard_view("superior")    # from above: the two heads side by side, the splits between them
    cam = w.viewer.plotter.renderer.GetActiveCamera()
    table = panel.table
    k = 1
    click_row(table, table.visualItemRect(table.item(k, 0)))
    pump(app, 10)
    if "split" not in w.viewer.builder._overlays:
        raise RuntimeError("the clicked split is not marked")
    cam.Zoom(0.45)   # the focus frames the slice; step back so the heads on both sides show
    w.viewer.plotter.renderer.ResetCameraClippingRange()
    return save_and_close(w, "splits.png")


def quality(app) -> Path:
    """The iliacus after a run: the Quality tab, with the figures that fall short in magenta."""
    from musclegui.widgets.panels.quality import quality_rows

    w = window(app)
    w.files.open_case_folder(SAMPLES / "iliacus")
    dec = press_run(app, w)
    panel = w.quality_panel
    rows = quality_rows(dec.quality)
    if panel.flagged != sum(1 for r in rows if r[2]) or not panel.flagged:
        raise RuntimeError("the Quality tab does not flag the figures that fall short")
    if any(panel.value(name) != value for name, value, *_ in rows):
        raise RuntimeError("the Quality tab does not show the result's figures")
    w.log_panel.setCurrentWidget(panel)
    w.resizeDocks([w.log_dock], [200], Qt.Vertical)   # room for every row
    w.viewer.standard_view("anterior")
    w.viewer.fit_camera()
    pump(app, 10)
    return save_and_close(w, "quality.png")


SHOTS = {"editing": editing, "warning_fibre": warning_fibre, "second_run": second_run, "splits": splits,
         "quality": quality}


def main(argv: list[str] | None = None) -> int:
    """Take the shots named in ``argv`` (default: all of them)."""
    names = (sys.argv[1:] if argv is None else argv) or list(SHOTS)
    unknown = [n for n in names if n not in SHOTS]
    if unknown:
        print(f"unknown shot(s): {', '.join(unknown)}; known: {', '.join(SHOTS)}", file=sys.stderr)
        return 2
    app = QApplication.instance() or QApplication(sys.argv[:1])
    for name in names:
        print(SHOTS[name](app))
    return 0


if __name__ == "__main__":
    sys.exit(main())
