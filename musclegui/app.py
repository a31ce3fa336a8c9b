"""The ``musclegui`` launcher.

::

    musclegui [PATH]
    musclegui PATH [--decompose] --screenshot out.png [--size WxH]

The second form loads PATH, optionally decomposes it (synchronously), saves
a picture of the window and exits; it is for documentation and tests.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from pathlib import Path

# A decomposition on a worker thread and a render on the GUI thread both enter
# VTK's SMP thread pool; under load that was seen to hang the window. Set
# before VTK is first imported.
os.environ.setdefault("VTK_SMP_BACKEND_IN_USE", "Sequential")


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must look like 1600x1000, got {text!r}") from None
    if w < 200 or h < 200:
        raise argparse.ArgumentTypeError("size must be at least 200x200")
    return w, h


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="musclegui", description="Draw guide fibres and attachment areas on a muscle, "
                                "decompose it into fibres and inspect them.")
    p.add_argument("path", nargs="?", help="case folder, project folder or mesh file to open")
    p.add_argument("--decompose", action="store_true", help="decompose after loading")
    p.add_argument("--screenshot", metavar="PNG", help="save a screenshot of the window and exit")
    p.add_argument("--size", type=_size, default=(1600, 1000), metavar="WxH",
                   help="window size for --screenshot (default 1600x1000)")
    p.add_argument("--colour-by", default=None, help="colour the fibres by: Layer, Group, 'Bend angle', "
                   "'Start area', 'End area' (screenshots)")
    p.add_argument("--show", default="", help="comma list of extras to show: top_grid, normals, "
                   "attachment_points, splits (screenshots)")
    p.add_argument("--zoom", type=float, default=1.0, help="camera zoom factor after framing (screenshots)")
    p.add_argument("--elevation", type=float, default=0.0, help="raise the camera by this many degrees "
                   "(screenshots)")
    p.add_argument("--azimuth", type=float, default=0.0, help="turn the camera by this many degrees "
                   "(screenshots)")
    p.add_argument("--focus", choices=("all", "muscle"), default="all",
                   help="frame everything or just the muscle (screenshots)")
    p.add_argument("--dock", choices=("parameters", "inspect"), default=None,
                   help="which right-hand panel to show (screenshots)")
    p.add_argument("--hide", default="", help="comma list of what to hide: muscle, bones, guides, areas "
                   "(screenshots)")
    p.add_argument("--select", default=None, metavar="NAME",
                   help="select the guide or outline of this name: its points show in the Control points "
                   "table (screenshots)")
    p.add_argument("--stale", action="store_true",
                   help="after --decompose, nudge the first guide so the fibres show as out of date "
                   "(screenshots)")
    p.add_argument("--view", choices=("iso", "xy", "xz", "yz", "-xy", "-xz", "-yz"), default=None,
                   help="camera direction (screenshots)")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    # Before Qt is imported: a missing xcb library makes Qt abort the process with no word of why.
    from .gui_check import message, missing_packages, no_display

    missing = missing_packages()
    if missing:
        print(f"musclegui: {message(missing)}", file=sys.stderr)
        return 2
    if no_display():
        print("musclegui: the musclegui window cannot start: there is no display (DISPLAY is not set); "
              "run it in a desktop session, or under xvfb-run for --screenshot", file=sys.stderr)
        return 2
    from . import collector
    from .allocator import keep_freed_memory

    keep_freed_memory()  # the application's process: see musclegui.allocator
    # Qt, VTK, pyvista, the engine and the window are made with the cyclic collector held, and
    # what they made is frozen once the window is shown, before a case is opened, so that a
    # case's objects stay collectable (musclegui.collector; decision 211).
    with collector.held(freeze=not args.screenshot):
        from PySide6.QtWidgets import QApplication

        app = QApplication.instance() or QApplication(sys.argv[:1])
        app.setApplicationName("musclegui")
        app.setOrganizationName("musclegui")
        if not args.screenshot:
            # On screen almost at once, while the window's libraries take seconds to import.
            from .widgets.splash import show_splash

            splash = show_splash(app)
        from .core.io.safe_read import READER

        # The file-reading child (a Python with VTK's readers) starts on the other core while VTK
        # and pyvista are imported here, instead of at the first file the window opens. One that
        # cannot start now is started again, and its failure reported, at the first read.
        with contextlib.suppress(OSError):
            READER.start()
        from .widgets.main_window import MainWindow

        if not args.screenshot:
            try:
                window = MainWindow()
                window.show()
            finally:
                splash.close()
    if args.screenshot:
        return _screenshot(app, args)
    ticker = end_on_signals(app, window)  # noqa: F841 - kept alive while the loop runs
    if not window.files.offer_recovery() and args.path:
        window.files.open_path(args.path)
    return app.exec()


def end_on_signals(app, window):
    """Ctrl-C and SIGTERM close the window without asking, keep unsaved work, exit 130 or 143.

    Without this, Ctrl-C in the terminal did nothing (Python's default handler
    raises KeyboardInterrupt only when Python code runs, and Qt's event loop is
    C++), and SIGTERM killed the process with its autosave out of date. Now
    the window closes as on a normal close but without the question
    (:meth:`MainWindow.end_on_signal`): unsaved work goes into this instance's
    autosave, which is kept for the next start to offer. One line on stderr
    says so. A second signal while closing ends the process at once. The
    statuses are the command line's (:mod:`musclegui.cli.signals`).

    Returns the timer that lets Python's signal handlers run every 0.2 s
    while Qt waits; keep a reference to it.
    """
    import signal

    from PySide6.QtCore import QTimer

    from .cli.signals import signal_outcome

    got: list[int] = []

    def finish():
        kept = window.end_on_signal()
        word, status = signal_outcome(got[0])
        tail = f"; the unsaved work is in {kept}, offered at the next start" if kept else ""
        print(f"musclegui: {word}{tail}", file=sys.stderr, flush=True)
        app.exit(status)

    def handler(number, _frame):
        if got:  # closing hangs, or the user insists
            os._exit(signal_outcome(number)[1])
        got.append(number)
        QTimer.singleShot(0, finish)  # out of the handler: it may have interrupted anything

    for number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(number, handler)
    ticker = QTimer(app)
    ticker.timeout.connect(lambda: None)
    ticker.start(200)
    return ticker


def _screenshot(app, args) -> int:
    import tempfile

    from PySide6.QtCore import QSettings

    from .widgets.main_window import MainWindow

    # A throw-away settings file: a documentation run must not inherit or change the user's layout.
    tmp = tempfile.TemporaryDirectory()
    settings = QSettings(str(Path(tmp.name) / "settings.ini"), QSettings.IniFormat)
    window = MainWindow(settings=settings, autosave_base=False)
    window.confirm_close = False
    window.interactive = False  # errors go to stderr: no one is there to close a dialog
    from .logic.jobs import run_job_now

    window.session.submit = run_job_now  # cuts finish before the picture is taken
    window.resize(*args.size)
    window.show()
    app.processEvents()
    window.fit_docks()
    app.processEvents()
    status = 0
    if args.path and not window.files.open_path(args.path):
        status = 1
    elif args.decompose:
        try:
            dec = window.runner.run_sync()
        except Exception as exc:  # noqa: BLE001 - report and still take the picture
            print(f"musclegui: decomposition failed: {exc}", file=sys.stderr)
            status = 1
        else:
            window.runs.show_result(dec)
            window.inspect_dock.raise_()
    if args.stale and window.scene.result is not None and window.scene.guides:
        from .logic.commands import SetPoints

        g = window.scene.guides[0]
        window.undo_stack.push(SetPoints(window.scene, g, g.points, f"Touch {g.name}"))
    if args.select:
        chosen = [it for it in window.scene.guides + window.scene.outlines if it.name == args.select]
        if not chosen:
            print(f"musclegui: --select: no guide or outline named {args.select!r}", file=sys.stderr)
            status = 1
        else:
            window.data_tree.setCurrentItem(window.data_tree.row_for(chosen[0]))
            window.points_dock.raise_()
    if args.colour_by:
        window.inspect.colour_by.setCurrentText(args.colour_by)
    for extra in filter(None, (s.strip() for s in args.show.split(","))):
        key = extra if extra.startswith(("show_", "highlight")) else f"show_{extra}"
        if key in window.inspect.switches:
            window.inspect.switches[key].setChecked(True)
    kinds = {"muscle": "muscle", "bones": "bone", "guides": "guide", "areas": "outline"}
    for what in filter(None, (s.strip() for s in args.hide.split(","))):
        for item in window.scene.of_kind(kinds.get(what, what)):
            window.scene.set_style(item, visible=False)
    if args.view:
        p = window.viewer.plotter
        {"iso": p.view_isometric, "xy": p.view_xy, "xz": p.view_xz, "yz": p.view_yz,
         "-xy": lambda: p.view_xy(negative=True), "-xz": lambda: p.view_xz(negative=True),
         "-yz": lambda: p.view_yz(negative=True)}[args.view]()
    window.viewer.fit_camera() if args.view else window.viewer.reset_camera()
    if args.focus == "muscle" and window.scene.muscle is not None:
        window.viewer.focus_item(window.scene.muscle)
    cam = window.viewer.plotter.renderer.GetActiveCamera()
    cam.Azimuth(args.azimuth)
    cam.Elevation(args.elevation)
    cam.OrthogonalizeViewUp()
    if args.zoom != 1.0:
        cam.Zoom(args.zoom)
    window.viewer.plotter.renderer.ResetCameraClippingRange()
    if args.dock == "parameters":
        window.params_dock.raise_()
    elif args.dock == "inspect":
        window.inspect_dock.raise_()
    window.viewer.render_now()
    for _ in range(5):
        app.processEvents()
    out = window.files.save_screenshot(args.screenshot)
    got = (window.width(), window.height())
    if got != tuple(args.size):
        print(f"musclegui: the window could not be made {args.size[0]}x{args.size[1]} "
              f"(its panels need more room); the picture is {got[0]}x{got[1]}", file=sys.stderr)
    print(f"musclegui: screenshot saved to {out}")
    window.close()
    app.processEvents()
    tmp.cleanup()
    return status


if __name__ == "__main__":
    sys.exit(main())
