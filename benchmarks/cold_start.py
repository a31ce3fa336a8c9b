"""Cold start, measured as a user meets it: whole processes, a first run, a warm re-run, the window's first frame.

Usage::

    python benchmarks/cold_start.py [--repeats N] [--no-window] [--out FILE]

Issue 25's rows, each the median (and range) of ``--repeats`` fresh processes, the kinds
alternated so that a change in the machine's load touches all of them alike:

- ``python -c pass`` and the import of the fixed stack (numpy and the three scipy sub-packages
  the method uses, then with pyvista): the floor under any process of ours; with a display, the
  import of Qt's widgets and pyvistaqt, the floor under the window's first frame;
- ``musclegui-decompose`` on the box at 10 5 5 and on the iliacus, from a copy of the case
  without its cut areas (so the process reads, cuts both areas, decomposes and writes), as
  the console script runs;
- in-process, after the imports: the first ``decompose()`` of the box at 10 5 5 (no cache:
  the checks, the repair, the two cuts, the trust checks), then the median of 7 warm re-runs
  with the same :class:`~musclegui.core.cache.EngineCache` (the live mode), and the same at
  10 20 20;
- with a display (``DISPLAY`` set; ``xvfb-run -a`` is enough): ``musclegui two_head``, the
  real launcher, from the process's start to its splash on screen and to the end of the first
  frame that shows the case.

The C++ figures beside them are those of the issue, measured on this machine class; the C++
code is not part of the project. Prints a Markdown table (and writes it to ``--out``).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "resources" / "samples"
PYTHON = sys.executable
CONSOLE = Path(PYTHON).with_name("musclegui-decompose")

#: (row, the C++ code's figure in the issue, the issue's goal)
CPP = {
    "python -c pass": ("-", "-"),
    "import numpy, scipy (3)": ("-", "-"),
    "import numpy, scipy (3), pyvista": ("-", "-"),
    "import Qt's widgets, pyvistaqt": ("-", "-"),
    "CLI process, box 10 5 5": ("75 ms", "0.40 s"),
    "CLI process, iliacus 10 5 5": ("0.27 s", "0.6 s"),
    "first decompose(), box 10 5 5": ("21-24 ms, without the cut", "40 ms"),
    "warm re-run, box 10 5 5": ("-", "12 ms"),
    "first decompose(), box 10 20 20": ("5.2 s", "0.6 s"),
    "warm re-run, box 10 20 20": ("-", "20 x the 10 5 5 warm"),
    "window: launch to the splash on screen": ("-", "-"),
    "window: launch to two_head's first frame": ("-", "1.5 s"),
}

_IN_PROCESS = """
import json, sys, time
sys.path.insert(0, {root!r})
import gc
from pathlib import Path
from musclegui.core import EngineCache, Parameters, decompose, load_case
import musclegui.core.method.pipeline
case = load_case(Path({folder!r}))
out = {{}}
for label, sub in (("10 5 5", (10, 5, 5)), ("10 20 20", (10, 20, 20))):
    p = Parameters(interpolation_subdivision=sub[0], surface_subdivision=sub[1], volume_subdivision=sub[2])
    cache = EngineCache()
    t = time.perf_counter()
    decompose(case, p, cache=cache)
    first = time.perf_counter() - t
    warm = []
    for _ in range(7):
        t = time.perf_counter()
        decompose(case, p, cache=cache)
        warm.append(time.perf_counter() - t)
    out[label] = (first, sorted(warm)[3])
print(json.dumps(out))
"""

# The real launcher, its event loop replaced by one that ends at the first frame drawn after
# the case was opened (the launcher opens PATH just before it enters the loop). Nothing is
# imported before the launcher's main: its imports are part of what is measured, with the
# launcher's own process settings. The loop is swapped in by the launcher's last step before it.
_WINDOW = """
import sys, time
sys.path.insert(0, {root!r})
from musclegui import app as launcher

splash_at = []
try:
    from musclegui.widgets import splash
except ImportError:   # a checkout from before the splash
    pass
else:
    shows = splash.show_splash
    def show_splash(app):
        shown = shows(app)
        splash_at.append(time.monotonic())
        return shown
    splash.show_splash = show_splash

def first_frame(app, window):
    done = []
    window.viewer.plotter.ren_win.AddObserver("EndEvent", lambda *a: done.append(time.monotonic()))
    give_up = time.monotonic() + 60
    while not done and time.monotonic() < give_up:
        app.processEvents()
    if not done:
        sys.exit("no frame was drawn within 60 s of opening the case")
    sys.stdout.write(f"{{splash_at[0] if splash_at else float('nan')}} {{done[0]}}\\n")
    sys.stdout.flush()
    window.confirm_close = False
    window.close()
    return 0

signals = launcher.end_on_signals
def end_on_signals(app, window):
    type(app).exec = lambda self: first_frame(self, window)
    return signals(app, window)
launcher.end_on_signals = end_on_signals
sys.exit(launcher.main([{case!r}]))
"""


def _remove_cut_areas(folder: Path) -> None:
    for cut in [*folder.glob("aa*.vtk"), *folder.glob("ba*.vtk")]:
        cut.unlink()


def _case_without_areas(name: str, parent: Path) -> Path:
    target = parent / name
    shutil.copytree(SAMPLES / name, target)
    _remove_cut_areas(target)
    return target


def _process_seconds(argv, env=None) -> float:
    t = time.perf_counter()
    subprocess.run(argv, check=True, env=env, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t


def _window_seconds(env) -> tuple[float, float]:
    """Seconds from the launch to the splash on screen (NaN without one) and to two_head's first frame."""
    start = time.monotonic()  # CLOCK_MONOTONIC: the same clock in the child
    code = _WINDOW.format(root=str(ROOT), case=str(SAMPLES / "two_head"))
    out = subprocess.run([PYTHON, "-c", code], check=True, env=env, capture_output=True, text=True)
    splash_at, frame_at = map(float, out.stdout.strip().splitlines()[-1].split())
    return splash_at - start, frame_at - start


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--no-window", action="store_true")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args(argv)
    if not CONSOLE.exists():
        sys.exit(f"cold_start: {CONSOLE} not found: install musclegui into this Python first (make venv)")
    window = not args.no_window and bool(os.environ.get("DISPLAY"))
    work = Path(tempfile.mkdtemp(prefix="mg-cold-"))
    env = dict(os.environ, HOME=str(work / "home"), XDG_CONFIG_HOME=str(work / "home" / ".config"),
               XDG_DATA_HOME=str(work / "home" / ".local"))
    env.pop("PYTHONDONTWRITEBYTECODE", None)  # compiled once, not at every start
    samples = {}
    rows: dict[str, list[float]] = {k: [] for k in CPP}
    try:
        for name in ("box", "iliacus"):
            samples[name] = _case_without_areas(name, work)
        method = "import numpy, scipy.optimize, scipy.sparse.csgraph, scipy.spatial"
        kinds = {
            "python -c pass": lambda: _process_seconds([PYTHON, "-c", "pass"], env),
            "import numpy, scipy (3)": lambda: _process_seconds([PYTHON, "-c", method], env),
            "import numpy, scipy (3), pyvista": lambda: _process_seconds([PYTHON, "-c", method + ", pyvista"], env),
        }
        if window:
            # What the window's view needs before it can exist: pyvistaqt imports pyvista.plotting,
            # which imports matplotlib.pyplot and VTK's OpenGL back end.
            kinds["import Qt's widgets, pyvistaqt"] = lambda: _process_seconds(
                [PYTHON, "-c", "import PySide6.QtWidgets, pyvistaqt"], env)
        for name, label in (("box", "CLI process, box 10 5 5"), ("iliacus", "CLI process, iliacus 10 5 5")):
            def cli(folder=samples[name]):
                _remove_cut_areas(folder)  # the run before wrote them: each run cuts the areas again
                return _process_seconds([str(CONSOLE), str(folder), "10", "5", "5", "-q",
                                         "-o", str(work / "out.vtk")], env)
            kinds[label] = cli
        if window:
            kinds["window"] = lambda: _window_seconds(env)
        for kind in kinds.values():  # bytecode written, files in the page cache
            kind()
        code = _IN_PROCESS.format(root=str(ROOT), folder=str(samples["box"]))
        for _ in range(args.repeats):
            for label, kind in kinds.items():
                if label == "window":
                    splash_s, frame_s = kind()
                    if np.isfinite(splash_s):
                        rows["window: launch to the splash on screen"].append(splash_s)
                    rows["window: launch to two_head's first frame"].append(frame_s)
                else:
                    rows[label].append(kind())
            _remove_cut_areas(samples["box"])
            out = json.loads(subprocess.run([PYTHON, "-c", code], check=True, env=env, capture_output=True,
                                            text=True).stdout.strip().splitlines()[-1])
            for sub in ("10 5 5", "10 20 20"):
                rows[f"first decompose(), box {sub}"].append(out[sub][0])
                rows[f"warm re-run, box {sub}"].append(out[sub][1])
    finally:
        shutil.rmtree(work, ignore_errors=True)

    def shown(seconds) -> str:
        s = np.asarray(seconds)
        if s.max() < 1:
            return f"{1000 * np.median(s):.0f} ms ({1000 * s.min():.0f}-{1000 * s.max():.0f})"
        return f"{np.median(s):.2f} s ({s.min():.2f}-{s.max():.2f})"

    load = os.getloadavg() if hasattr(os, "getloadavg") else ("?",)
    lines = [f"{args.repeats} runs each, {os.cpu_count()} cores, load {load[0]:.2f} at the end "
             f"({time.strftime('%Y-%m-%d %H:%M')}):", "",
             "| what | musclegui, median (range) | the C++ code | goal |", "|---|---|---|---|"]
    for label, (cpp, goal) in CPP.items():
        if rows[label]:
            lines.append(f"| {label} | {shown(rows[label])} | {cpp} | {goal} |")
    w55, w2020 = rows["warm re-run, box 10 5 5"], rows["warm re-run, box 10 20 20"]
    lines += ["", f"Warm growth 10 20 20 / 10 5 5: {np.median(w2020) / np.median(w55):.1f} (goal <= 20)."]
    text = "\n".join(lines)
    print(text)
    if args.out is not None:
        args.out.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
