"""Stress the window's two VTK threads: cuts on the jobs' worker and runs on the runner's, renders between.

Usage (needs a display)::

    xvfb-run -a python benchmarks/stress_threads.py [--sample two_head] [--seconds 90] [--load 2]

Opens a bundled sample in the real window with Live on and, for
``--seconds``, alternates an outline edit (the outline scaled by ~1 %: a cut
on the jobs' worker, then a live run) and a guide edit (a live run), turning
the camera at each and moving the hover marker three times, 6-240 ms apart. ``--load N`` starts N busy processes for
the duration, as a loaded machine. A hang (the deadlock docs/decisions.md 78
recalls) makes ``faulthandler`` print every thread's stack and exit 1; a
clean end prints what was done. Not a test: it takes minutes, and a hang it
does not see is not proof that none can happen.
"""

from __future__ import annotations

import argparse
import faulthandler
import multiprocessing
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if not os.environ.get("PYTHONPATH"):
    sys.path.insert(0, str(ROOT))
os.environ.setdefault("VTK_SMP_BACKEND_IN_USE", "Sequential")  # as the launcher does


def _busy():
    while True:
        pass


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sample", default="two_head")
    ap.add_argument("--seconds", type=float, default=90.0)
    ap.add_argument("--load", type=int, default=0, help="busy processes to run meanwhile")
    args = ap.parse_args(argv)
    faulthandler.dump_traceback_later(args.seconds + 90, exit=True)

    import numpy as np
    from PySide6.QtCore import QEventLoop, QTimer

    from gui_window import open_window
    from musclegui.allocator import keep_freed_memory
    from musclegui.logic.commands import SetPoints

    keep_freed_memory()
    app, w = open_window("mg-stress-")
    if not w.files.open_case_folder(ROOT / "resources" / "samples" / args.sample):
        print(f"could not open {args.sample}", file=sys.stderr)
        return 2
    w.act_live.setChecked(True)

    def spin(ms):
        loop = QEventLoop()
        QTimer.singleShot(int(ms), loop.quit)
        loop.exec()

    spin(2000)
    shown, cuts = [0], [0]
    w.runner.finished.connect(lambda _d: shown.__setitem__(0, shown[0] + 1))
    submit = w.session.submit

    def counting(job):
        cuts[0] += job.title.startswith("Cut")
        submit(job)

    w.session.submit = counting
    hogs = [multiprocessing.Process(target=_busy, daemon=True) for _ in range(args.load)]
    for h in hogs:
        h.start()
    rng = np.random.default_rng(0)
    t0, k = time.time(), 0
    try:
        while time.time() - t0 < args.seconds:
            k += 1
            if k % 2 and w.scene.outlines:
                o = w.scene.outlines[k % len(w.scene.outlines)]
                c = o.points.mean(0)
                w.undo_stack.push(SetPoints(w.scene, o, c + (o.points - c) * (1 + 0.01 * rng.standard_normal()),
                                            "Scale outline"))
            else:
                g = w.scene.guides[k % len(w.scene.guides)]
                new = g.points.copy()
                new[len(new) // 2, 1] += 0.05 * rng.standard_normal()
                w.undo_stack.push(SetPoints(w.scene, g, new, "Move point"))
            w.viewer.plotter.camera.Azimuth(2)
            # The hover marker, as a mouse over the muscle moves it: new mapper data at every move.
            muscle = w.scene.muscle.mesh
            for _ in range(3):
                w.viewer.builder.set_overlay("hover", muscle.points[rng.integers(muscle.n_points)])
                w.viewer.render()
                spin(rng.integers(2, 40))
        t_end = time.time()
        while (w.jobs.pending or w.runner.busy) and time.time() - t_end < 60:
            spin(50)
        settle = time.time() - t_end
        spin(500)
    finally:
        for h in hogs:
            h.terminate()
    print(f"{args.sample}, {args.seconds:.0f} s, {args.load} busy processes: {k} edits, {cuts[0]} cuts, "
          f"{shown[0]} results shown; settled {settle:.1f} s after the last edit: jobs pending {w.jobs.pending} "
          f"(held {len(w.jobs._held or [])}, started {len(w.jobs._started)}), run busy {w.runner.busy}, "
          f"areas cut {sum(o.area is not None for o in w.scene.outlines)} of {len(w.scene.outlines)}")
    w.close()
    app.processEvents()
    faulthandler.cancel_dump_traceback_later()
    return 0


if __name__ == "__main__":
    sys.exit(main())
