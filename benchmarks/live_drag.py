"""Latency of the GUI's live mode after one guide point is dragged and released (two_head by default).

Usage::

    python benchmarks/live_drag.py [--sample two_head|box|...] [--moves N] [--gui]

To compare two versions back to back, point PYTHONPATH at each checkout in
turn (the script then imports that code and still reads the samples next
to itself)::

    PYTHONPATH=/path/to/old xvfb-run -a python benchmarks/live_drag.py --gui
    PYTHONPATH=$PWD        xvfb-run -a python benchmarks/live_drag.py --gui

Three measurements, each the median over ``--moves`` different drops of one
guide point (the middle vertex of the middle guide, moved 0.2-1 mm
sideways), at the thesis defaults (IS=10, SS=5, VS=5):

engine
    :func:`musclegui.core.decompose` after the move with a warm
    :class:`~musclegui.core.cache.EngineCache` (what the GUI's runner
    passes: locator, checks, cut areas and maps hit), the same with a fresh
    copy of the mesh per run (the cache is keyed by content, so it still
    hits), and without a cache (the locator is built on every run).
scene (pyvista)
    Replacing the fibres' PolyData in a ``pyvista.Plotter(off_screen=True)``
    that also shows the muscle, and rendering one frame.
gui (``--gui``, needs a display: run under ``xvfb-run -a``)
    The real path in :class:`musclegui.widgets.main_window.MainWindow`: the
    drop's undo command, the runner's worker thread, ``show_result`` and the
    viewer's rebuild, up to the end of the next render. Live mode's short
    wait after an edit (``EDIT_DELAY_MS``) is included. Timed four ways: drops
    that come at once (no drag before them: the engine runs after the
    release, and the guide's actors are rebuilt then); drops after a drag's
    last move whose preview was drawn, released with the move (0 ms) or
    100 ms after it (a short pause, in which live mode's run ahead may start:
    ``Runner.prepare``); and drops after the mouse rested until that run
    ahead was done, so the release finds its result ready.
    A live result's first frame is drawn without FXAA and the smoothed frame
    follows ``STILL_DELAY_MS`` later: "release -> rendered" is the first,
    "release -> smoothed frame" the second. The first reaches the screen
    with the window's next repaint pass, after the panels have taken the
    result: "release -> on screen".

The budget is 60 ms from the release to the new fibres on screen (issue 9).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if not os.environ.get("PYTHONPATH"):
    sys.path.insert(0, str(ROOT))

from musclegui.core import Parameters, decompose, load_case  # noqa: E402

BUDGET_MS = 60.0
#: Where the GUI's time went, filled by gui(): release -> result on the main thread, -> frame starts, -> frame ends.
GUI_PARTS: dict[str, list[float]] = {}
#: The same for drops after the mouse rested until live mode's run ahead was done (filled by gui()).
GUI_RESTED: dict[str, list[float]] = {"release -> rendered": []}
#: Releases after a drag's last move whose preview was drawn, that many ms after the move: release -> rendered ms.
PAUSES_MS = (0, 100)
GUI_PAUSED: dict[int, list[float]] = {}


def sample_folder(name: str = "two_head") -> Path:
    bundled = ROOT / "resources" / "samples" / name
    if (bundled / "m0.vtk").exists():
        return bundled
    import tempfile

    from musclegui.samples.generate import build, write_case
    return write_case(Path(tempfile.mkdtemp(prefix="mg-drag-")) / name, build(name))


#: The guide and vertex every drop moves (set from the case in main()).
TARGET = {"guide": 2, "vertex": 5}


def moves(n: int):
    """(guide, vertex, dy) of each drop: sideways on the top face, alternating direction."""
    for k in range(n):
        yield TARGET["guide"], TARGET["vertex"], (0.2 + 0.8 * (k % 5) / 4) * (1 if k % 2 == 0 else -1)


def engine(case, n: int, copy_mesh: bool, cached: bool = True) -> list[float]:
    from musclegui.core.cache import EngineCache
    params = Parameters()
    cache = EngineCache() if cached else None
    decompose(case, params, cache=cache)
    base = [g.copy() for g in case.guides]
    muscle = case.muscle
    out = []
    for gi, vi, dy in moves(n):
        guides = [g.copy() for g in base]
        guides[gi][vi, 1] += dy
        case.guides = guides
        if copy_mesh:
            case.muscle = muscle.copy()
        t = time.perf_counter()
        decompose(case, params, cache=cache)
        out.append((time.perf_counter() - t) * 1e3)
    case.guides, case.muscle = base, muscle
    return out


def scene(case, n: int) -> list[float]:
    import pyvista as pv
    params = Parameters()
    results = []
    base = [g.copy() for g in case.guides]
    for gi, vi, dy in moves(n):
        guides = [g.copy() for g in base]
        guides[gi][vi, 1] += dy
        case.guides = guides
        results.append(decompose(case, params))
    case.guides = base
    pl = pv.Plotter(off_screen=True, window_size=(1200, 800))
    pl.add_mesh(case.muscle, color="#d08070", opacity=0.25)
    shown = results[0].to_polydata()
    actor = pl.add_mesh(shown, scalars="layer", line_width=2)
    pl.show(auto_close=False)
    pl.render()
    readd, inplace, render = [], [], []
    for res in results:
        # What the viewer does: a new actor for the new fibres.
        t = time.perf_counter()
        pl.remove_actor(actor, render=False)
        shown = res.to_polydata()
        actor = pl.add_mesh(shown, scalars="layer", line_width=2, reset_camera=False, show_scalar_bar=False)
        pl.render()
        readd.append((time.perf_counter() - t) * 1e3)
        # The cheaper alternative: the same actor, its data replaced.
        t = time.perf_counter()
        shown.copy_from(res.to_polydata())
        pl.render()
        inplace.append((time.perf_counter() - t) * 1e3)
        t = time.perf_counter()
        pl.render()
        render.append((time.perf_counter() - t) * 1e3)
    info = pl.ren_win.ReportCapabilities().splitlines()
    pl.close()
    gl = next((ln.split(":", 1)[1].strip() for ln in info if "renderer string" in ln.lower()), "unknown")
    return readd, inplace, render, gl


DRAWN_AHEAD: dict[str, int] = {}


def gui(folder: Path, n: int) -> tuple[list[float], float, list[float]]:
    """(release-to-render ms, debounce ms, engine ms of those runs) through the real window."""
    from PySide6.QtCore import QEventLoop, QTimer
    from gui_window import open_window
    from musclegui.logic.commands import SetPoints

    app, w = open_window("mg-gui-")
    for _ in range(20):
        app.processEvents()
    if not w.files.open_case_folder(folder):
        raise SystemExit(f"could not open {folder}")
    from musclegui.logic.session import EDIT_DELAY_MS
    debounce = float(EDIT_DELAY_MS)
    done = {"t": None, "dec": None, "fin": None, "r0": None}
    drawn_ahead: list[int] = []
    real_render = w.viewer.render_now

    # Waiting in a Qt event loop, not in a Python loop of processEvents() and sleeps: such a loop
    # takes the GIL every half millisecond, competing with the worker thread for it.
    waiting = {"loop": None}

    def wake(*_):
        if waiting["loop"] is not None:
            waiting["loop"].quit()

    def wait_until(cond, seconds=30.0):
        deadline = time.perf_counter() + seconds
        while not cond() and time.perf_counter() < deadline:
            loop = QEventLoop()
            waiting["loop"] = loop
            QTimer.singleShot(int(seconds * 1e3), loop.quit)
            if not cond():
                loop.exec()
            waiting["loop"] = None

    if hasattr(w.runner, "workingChanged"):
        w.runner.workingChanged.connect(wake)

    # The frame reaches the screen with the window's next repaint pass (the panels' changes and
    # the 3D view's new image together): a low-priority event posted after the frame is taken
    # after that pass, which Qt posts at normal priority.
    from PySide6.QtCore import QCoreApplication, QEvent, QObject

    class Screen(QObject):
        kind = QEvent.Type(QEvent.registerEventType())

        def event(self, ev):
            if ev.type() == self.kind:
                done["screen"] = time.perf_counter()
                wake()
                return True
            return super().event(ev)

    screen = Screen()

    def render_now():
        r0 = time.perf_counter()
        real_render()
        if done["dec"] is not None and done["t"] is None:
            done["t"], done["r0"] = time.perf_counter(), r0
            QCoreApplication.postEvent(screen, QEvent(Screen.kind), -1)   # Qt.LowEventPriority
        wake()

    def finished(dec):
        done["dec"], done["fin"] = dec, time.perf_counter()

    real_show = w.runs.show_result

    def show_result(dec):
        finished(dec)
        real_show(dec)

    w.viewer.render_now = render_now
    if hasattr(w.viewer, "_present_drawn"):
        # A frame drawn ahead of the trust checks is shown, not drawn, when its result comes: the
        # frame is rendered when it is shown (its drawing overlapped the checks).
        real_present = w.viewer._present_drawn

        def present_drawn():
            r0 = time.perf_counter()
            real_present()
            if done["dec"] is not None and done["t"] is None:
                done["t"], done["r0"] = time.perf_counter(), r0
                QCoreApplication.postEvent(screen, QEvent(Screen.kind), -1)
            drawn_ahead.append(1)
            wake()

        w.viewer._present_drawn = present_drawn
    w.runs.show_result = show_result  # the window's finished handler calls it: stamped before its work

    def drop(gi, vi, dy, rest=False, pause_ms=None):
        item = w.scene.guides[gi]
        new = item.points.copy()
        new[vi, 1] += dy
        if pause_ms is not None:
            # A drag's last move: its preview is drawn (it comes before the release in the event
            # queue), and the button comes up ``pause_ms`` after the move (0: with it).
            frames = w.viewer.frames
            w.scene.preview_points(item, new)
            t_move = time.perf_counter()
            wait_until(lambda: w.viewer.frames > frames, 5.0)
            left = pause_ms / 1e3 - (time.perf_counter() - t_move)
            if left > 0:
                wait_until(lambda: time.perf_counter() - t_move >= pause_ms / 1e3, left)
        elif rest:
            # What the point tool does while the point is dragged; then the mouse rests until the
            # run ahead is done, as a user does who aims before letting go.
            w.scene.preview_points(item, new)
            t_move = time.perf_counter()
            wait_until(lambda: w.runner.prepared is not None)
            rests.append((time.perf_counter() - t_move) * 1e3)
        done.update(t=None, dec=None, fin=None, r0=None, screen=None)
        t0 = time.perf_counter()
        w.undo_stack.push(SetPoints(w.scene, item, new, "Move point"))
        wait_until(lambda: done["t"] is not None and done["screen"] is not None)
        if getattr(w.viewer, "quick_frame", False):
            # The quick frame (no FXAA) is what the release waited for; the smoothed one follows.
            wait_until(lambda: not w.viewer.quick_frame)
            smoothed.append((time.perf_counter() - t0) * 1e3)
        parts["until result"].append((done["fin"] - t0) * 1e3)
        parts["result to scene and actors"].append((done["r0"] - done["fin"]) * 1e3)
        parts["the frame"].append((done["t"] - done["r0"]) * 1e3)
        parts["release -> on screen"].append((done["screen"] - t0) * 1e3)
        return (done["t"] - t0) * 1e3, done["dec"].timings["total"]

    parts = {"until result": [], "result to scene and actors": [], "the frame": [], "release -> on screen": []}
    rests: list[float] = []
    smoothed: list[float] = []

    w.act_live.setChecked(True)
    drop(TARGET["guide"], TARGET["vertex"], 0.3)   # warm-up: first run, first fibre actor
    for v in parts.values():
        v.clear()
    lat, eng = [], []
    for gi, vi, dy in moves(n):
        a, b = drop(gi, vi, dy)
        lat.append(a)
        eng.append(b)
    GUI_PARTS.update({k: list(v) for k, v in parts.items()})
    DRAWN_AHEAD["at once"] = len(drawn_ahead)
    for v in parts.values():
        v.clear()
    if smoothed:
        GUI_PARTS["release -> smoothed frame"] = list(smoothed)
        smoothed.clear()
    if not hasattr(w.runner, "prepare"):  # an older checkout: no run ahead to time
        w.close()
        app.processEvents()
        return lat, debounce, eng
    served = w.runner.served_ahead
    for gi, vi, dy in moves(n):
        a, _ = drop(gi, vi, -dy, rest=True)
        GUI_RESTED["release -> rendered"].append(a)
    GUI_RESTED["rest until the run ahead is done"] = rests
    GUI_RESTED.update({k: list(v) for k, v in parts.items()})
    if smoothed:
        GUI_RESTED["release -> smoothed frame"] = list(smoothed)
    GUI_RESTED["served by the run ahead"] = [float(w.runner.served_ahead - served)]
    # After the rested drops, so that those stay comparable with the earlier measurements.
    for pause in PAUSES_MS:
        for gi, vi, dy in moves(n):
            a, _ = drop(gi, vi, dy if pause else -dy, pause_ms=pause)
            GUI_PAUSED.setdefault(pause, []).append(a)
    w.close()
    app.processEvents()
    return lat, debounce, eng


def line(name: str, ms: list[float]) -> str:
    return f"{name:42s} median {np.median(ms):7.1f} ms   min {min(ms):7.1f}   max {max(ms):7.1f}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--moves", type=int, default=15)
    ap.add_argument("--sample", default="two_head", help="bundled sample to drag on (default two_head)")
    ap.add_argument("--gui", action="store_true", help="also time the real window (needs a display)")
    args = ap.parse_args(argv)
    try:  # as the application's main() does first thing (an older checkout has no allocator module)
        from musclegui.allocator import keep_freed_memory
        kept = keep_freed_memory()
    except ImportError:
        kept = False
    folder = sample_folder(args.sample)
    case = load_case(folder)
    TARGET["guide"] = len(case.guides) // 2
    TARGET["vertex"] = len(case.guides[TARGET["guide"]]) // 2
    import musclegui
    print(f"{args.sample} sample {folder}: {case.muscle.n_cells} triangles, {len(case.guides)} guides, "
          f"defaults IS=10 SS=5 VS=5; code from {Path(musclegui.__file__).parent}")
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())} ({os.cpu_count()} cores); "
          f"freed memory kept as the application does: {kept}")
    e_same = engine(case, args.moves, copy_mesh=False)
    e_copy = engine(case, args.moves, copy_mesh=True)
    e_none = engine(case, args.moves, copy_mesh=False, cached=False)
    s, s_inplace, s_render, gl = scene(case, args.moves)
    print(f"OpenGL renderer: {gl}")
    print(line("engine, EngineCache warm (the GUI's)", e_same))
    print(line("engine, EngineCache warm, mesh copied", e_copy))
    print(line("engine, no cache (locator built per run)", e_none))
    print(line("scene: new fibre actor + render (pyvista)", s))
    print(line("scene: fibre data replaced + render", s_inplace))
    print(line("scene: one render alone", s_render))
    print(f"{'engine + scene (new actor)':42s} median {np.median(e_same) + np.median(s):7.1f} ms   "
          f"budget {BUDGET_MS:.0f} ms")
    if args.gui:
        lat, debounce, eng = gui(folder, args.moves)
        print(line("GUI: release -> rendered", lat))
        if "at once" in DRAWN_AHEAD:
            print(f"{'':42s} ({DRAWN_AHEAD['at once']} of {args.moves} drawn while the trust checks ran: "
                  "'the frame' is then the drawn frame shown)")
        print(line("GUI: engine time inside those runs", eng))
        for name, ms in GUI_PARTS.items():
            print(line(f"GUI:   {name}", ms))
        if "served by the run ahead" not in GUI_RESTED:
            print("(this checkout does not run ahead while a point is dragged)")
        else:
            print(f"released after resting until the run ahead was done ({GUI_RESTED['served by the run ahead'][0]:.0f} "
                  f"of {args.moves} served by it):")
            for name, ms in GUI_RESTED.items():
                if name != "served by the run ahead":
                    print(line(f"GUI rested: {name}", ms))
        for pause, ms in GUI_PAUSED.items():
            print(line(f"GUI: moved, drawn, released {pause} ms later", ms))
        wait = f"waits {debounce:.0f} ms after an edit to merge bursts" if debounce else \
            "starts a run as soon as an edit's signals are done"
        print(f"{'':42s} (live mode {wait}; budget {BUDGET_MS:.0f} ms)")
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
