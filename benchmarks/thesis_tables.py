"""Re-run the thesis's timing tables B.1-B.6 and the issue's reference rows on the box sample.

Usage::

    python benchmarks/thesis_tables.py [--quick] [--repeats N] [--no-plots] [--no-memory]

Every row builds a box case with :func:`musclegui.samples.generate.make_box_case`,
writes it as a case folder and loads it (not timed), runs one warm-up
decomposition, then ``--repeats`` timed ones. Each phase's own duration is
the median over the timed runs; the table shows them cumulated, like the
thesis's tables (the time at the end of each phase since the start).

Writes ``benchmarks/results/<table>.csv`` (``benchmarks/results/partial/``
for ``--quick`` or ``--only`` runs, which draw no plots) and the plots ``docs/perf_sweeps.png``
(figures 7.10-7.15: stacked phases against the varied parameter) and
``docs/perf_reference.png``, and prints every table. These are warm runs; the cold rows (whole
processes, a first run against a warm one, the window's first frame with a display) come from
``benchmarks/cold_start.py``, which the full run (and ``--only cold``) runs last, into
``<results>/cold_start.txt``.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from musclegui.core import Parameters, decompose, load_case  # noqa: E402
from musclegui.core.method.pipeline import PHASES  # noqa: E402

try:
    from musclegui.samples.generate import make_box_case, write_case
except ImportError:  # the samples package not there yet: the tests' own box
    make_box_case = write_case = None

RESULTS = ROOT / "benchmarks" / "results"
DOCS = ROOT / "docs"
#: The thesis's phases (``smoothing`` is ours: the thesis counts it in ``total``).
STEPS = PHASES[:-1]

#: The issue's reference rows: later C++ code, 14.7k-triangle box, 5 guides x 10 segments.
REFERENCE = [  # (IS, SS, VS, fibres, C++ ms low, C++ ms high, target ms or None)
    (10, 5, 5, 134, 26, 35, 30),
    (10, 10, 5, 254, 51, 51, None),
    (10, 20, 5, 494, 180, 180, None),
    (10, 50, 5, 1214, 2700, 2700, 270),
    (10, 5, 20, 479, 261, 261, None),
    (10, 5, 50, 1190, 2100, 2100, 210),
    (10, 10, 10, 469, 173, 173, None),
    (10, 20, 20, 1739, 6200, 6200, 600),
]
#: Thesis tables B.1-B.6 (2011 laptop): the total time at the ends of each range, for the docs.
THESIS = {"B1": "229-1,041 ms", "B2": "4.2-22.5 s", "B3": "0.72-2.85 s", "B4": "0.71-1.19 s",
          "B5": "0.32-17.8 s", "B6": "0.63-5.8 s"}


@dataclass
class Sweep:
    name: str
    title: str
    key: str                  # the varied quantity
    values: list
    quick: list

    def row(self, v) -> dict:
        base = dict(triangles=15000, guides=5, segments=10, IS=10, SS=5, VS=5)
        base[self.key] = v
        return base


SWEEPS = [
    Sweep("B1", "B.1 triangles", "triangles", [4812, 10000, 15000, 20000, 25000, 35004], [4812, 15000, 35004]),
    Sweep("B2", "B.2 guide fibres (15k box)", "guides", [10, 20, 30, 40, 50], [10, 30, 50]),
    Sweep("B3", "B.3 guide segments", "segments", [10, 20, 30, 40, 50], [10, 30, 50]),
    Sweep("B4", "B.4 InterpolationSubdivision", "IS", [1, 5, 10, 20, 30, 40, 50], [1, 10, 50]),
    Sweep("B5", "B.5 SurfaceSubdivision", "SS", [1, 5, 10, 20, 30, 40, 50], [1, 10, 50]),
    Sweep("B6", "B.6 VolumeSubdivision", "VS", [1, 5, 10, 20, 30, 40, 50], [1, 10, 50]),
]

_CASES: dict = {}


def box_case(triangles: int, guides: int, segments: int):
    """The box as a loaded case folder (built once per size, loading not timed)."""
    key = (triangles, guides, segments)
    if key not in _CASES:
        if make_box_case is not None:
            folder = Path(tempfile.mkdtemp(prefix="mg-bench-")) / "box"
            write_case(folder, make_box_case(triangles=triangles, guides=guides, segments=segments))
            _CASES[key] = load_case(folder)
        else:  # pragma: no cover - only before the samples package existed
            from tests.core.conftest import make_box_case as fallback
            level = int(round(np.sqrt(triangles / 12.0)))
            _CASES[key] = fallback(level=level, n_guides=guides, vertices=segments + 1)
    return _CASES[key]


def measure(row: dict, repeats: int) -> dict:
    """Median phase durations of one row, cumulated; plus fibre count and triangles."""
    case = box_case(row["triangles"], row["guides"], row["segments"])
    params = Parameters(interpolation_subdivision=row["IS"], surface_subdivision=row["SS"],
                        volume_subdivision=row["VS"], seed=1424763019)
    decompose(case, params)                      # warm-up: caches, locator, imports
    runs = []
    for _ in range(repeats):
        res = decompose(case, params)
        cum = [res.timings[p] for p in STEPS]
        runs.append(np.diff([0.0] + cum))
    own = np.median(np.array(runs), axis=0)
    out = dict(row)
    out.update(real_triangles=int(case.muscle.n_cells), fibres=len(res.fibres), rounds=res.shortening_rounds)
    for p, t in zip(STEPS, np.cumsum(own)):
        out[p] = round(float(t), 2)
    out["total"] = out[STEPS[-1]]
    out["spread"] = round(float(np.ptp([r.sum() for r in runs])), 2)
    return out


COLUMNS = ["triangles", "real_triangles", "guides", "segments", "IS", "SS", "VS", "fibres", "rounds",
           *STEPS, "total", "spread"]


def write_csv(name: str, rows: list[dict]):
    RESULTS.mkdir(parents=True, exist_ok=True)
    with open(RESULTS / f"{name}.csv", "w", newline="") as fh:
        cols = COLUMNS + [k for k in rows[0] if k not in COLUMNS]
        w = csv.DictWriter(fh, fieldnames=cols)
        w.writeheader()
        w.writerows(rows)


def print_table(title: str, key: str, rows: list[dict]):
    print(f"\n{title}  (cumulative ms, median)")
    head = f"{key:>10} {'fibres':>6} " + " ".join(f"{p[:9]:>9}" for p in STEPS)
    print(head)
    for r in rows:
        print(f"{r[key]:>10} {r['fibres']:>6} " + " ".join(f"{r[p]:9.1f}" for p in STEPS))


def markdown(results: dict[str, list[dict]], sweeps: list[Sweep]) -> str:
    """The tables as Markdown (cumulative ms), for docs/performance.md."""
    out = []
    for sw in sweeps:
        rows = results.get(sw.name)
        if not rows:
            continue
        out.append(f"**{sw.title}** (thesis total: {THESIS[sw.name]})\n")
        out.append(f"| {sw.key} | fibres | " + " | ".join(STEPS) + " |")
        out.append("|" + "---|" * (len(STEPS) + 2))
        for r in rows:
            key = f"{r[sw.key]} ({r['real_triangles']})" if sw.key == "triangles" else r[sw.key]
            out.append(f"| {key} | {r['fibres']} | " + " | ".join(f"{r[p]:.1f}" for p in STEPS) + " |")
        out.append("")
    if "ref" in results:
        out.append("**Reference rows** (box 14,960 triangles, 5 guides x 10 segments)\n")
        out.append("| IS SS VS | fibres (C++) | attachment | total | later C++ | target | speed-up |")
        out.append("|---|---|---|---|---|---|---|")
        for r in results["ref"]:
            out.append(f"| {r['IS']} {r['SS']} {r['VS']} | {r['fibres']} ({r['cpp_fibres']}) | "
                       f"{r['attachment'] - r['volume']:.1f} | {r['total']:.1f} | {r['cpp_ms']} | "
                       f"{r['target_ms'] or '-'} | {r['speedup']}x |")
        out.append("")
    return "\n".join(out)


def peak_memory(row=(10, 50, 50)) -> dict:
    """Peak resident memory (MB) of a fresh process decomposing one row of the box, and its time."""
    code = f"""
import resource, sys, time, json, tempfile
sys.path.insert(0, {str(ROOT)!r})
from benchmarks.thesis_tables import box_case
from musclegui.core import Parameters, decompose
case = box_case(15000, 5, 10)
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
p = Parameters(interpolation_subdivision={row[0]}, surface_subdivision={row[1]}, volume_subdivision={row[2]})
t = time.perf_counter()
res = decompose(case, p)
seconds = time.perf_counter() - t
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
import tracemalloc
tracemalloc.start()
decompose(case, p)
traced = tracemalloc.get_traced_memory()[1] / 2**20
print(json.dumps(dict(fibres=len(res.fibres), seconds=seconds, timings=res.timings, traced_peak_mb=traced,
                      before_mb=before / 1024, peak_mb=peak)))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def machine() -> dict:
    import numpy
    import scipy
    import vtk
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return dict(nproc=os.cpu_count(), cpu=cpu, python=platform.python_version(), numpy=numpy.__version__,
                scipy=scipy.__version__, vtk=vtk.vtkVersion.GetVTKVersion(), platform=platform.platform(),
                load=os.getloadavg() if hasattr(os, "getloadavg") else None)


def plot_sweeps(results: dict[str, list[dict]], sweeps: list[Sweep], path: Path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(2, 3, figsize=(15, 8.5))
    colours = plt.cm.tab10(np.arange(len(STEPS)))
    for ax, sw in zip(axes.ravel(), sweeps):
        rows = results[sw.name]
        x = np.array([r[sw.key] for r in rows], dtype=float)
        cum = np.array([[r[p] for p in STEPS] for r in rows])
        own = np.diff(np.concatenate([np.zeros((len(rows), 1)), cum], axis=1), axis=1)
        ax.stackplot(x, own.T, labels=STEPS, colors=colours, alpha=0.85)
        ax.plot(x, cum[:, -1], "k.-", lw=1)
        ax.set_title(f"{sw.title} (thesis: {THESIS[sw.name]})", fontsize=10)
        ax.set_xlabel(sw.key)
        ax.set_ylabel("time [ms]")
        ax.grid(alpha=0.3)
        ax2 = ax.twiny()
        ax2.set_xlim(ax.get_xlim())
        ax2.set_xticks(x)
        ax2.set_xticklabels([str(r["fibres"]) for r in rows], fontsize=7)
        ax2.set_xlabel("fibres", fontsize=8)
    axes[0, 0].legend(loc="upper left", fontsize=8)
    fig.suptitle("musclegui decomposition time per phase on the box sample (median, stacked)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def plot_reference(rows: list[dict], path: Path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(8, 5))
    f = np.array([r["fibres"] for r in rows])
    ours = np.array([r["total"] for r in rows])
    cpp = np.array([(lo + hi) / 2 for *_, lo, hi, _t in REFERENCE])
    order = np.argsort(f)
    ax.loglog(f[order], cpp[order], "s--", label="later C++ (issue 4)")
    ax.loglog(f[order], ours[order], "o-", label="musclegui")
    targ = [(r["fibres"], t) for r, (*_, t) in zip(rows, REFERENCE) if t]
    ax.loglog(*zip(*targ), "rv", label="target")
    ref = f[order].astype(float)
    ax.loglog(ref, ours[order][0] * ref / ref[0], "k:", lw=1, label="linear in fibres")
    for r in rows:
        ax.annotate(f"{r['IS']} {r['SS']} {r['VS']}", (r["fibres"], r["total"]), fontsize=7,
                    textcoords="offset points", xytext=(4, -10))
    ax.set_xlabel("fibres")
    ax.set_ylabel("decomposition time [ms]")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    ax.set_title("Reference rows: 14.7k-triangle box, 5 guides x 10 segments")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="three points per sweep, three runs each")
    ap.add_argument("--repeats", type=int, default=None, help="timed runs per row (default 7, quick 3)")
    ap.add_argument("--no-plots", action="store_true")
    ap.add_argument("--no-memory", action="store_true")
    ap.add_argument("--only", nargs="+", default=None, help="tables to run: B1 ... B6 ref cold")
    args = ap.parse_args(argv)
    repeats = args.repeats or (3 if args.quick else 7)
    global RESULTS
    if args.quick or args.only:
        # A partial run must not overwrite the full results and the docs' plots.
        RESULTS = RESULTS / "partial"
        args.no_plots = True
    wanted = set(args.only or [s.name for s in SWEEPS] + ["ref", "cold"])
    t0 = time.perf_counter()
    info = machine()
    print("machine:", json.dumps(info))
    results = {}
    for sw in SWEEPS:
        if sw.name not in wanted:
            continue
        rows = [measure(sw.row(v), repeats) for v in (sw.quick if args.quick else sw.values)]
        results[sw.name] = rows
        write_csv(sw.name, rows)
        print_table(sw.title, sw.key, rows)
    if "ref" in wanted:
        rows = []
        for is_, ss, vs, fib, lo, hi, target in REFERENCE:
            r = measure(dict(triangles=15000, guides=5, segments=10, IS=is_, SS=ss, VS=vs), repeats)
            r.update(cpp_fibres=fib, cpp_ms=f"{lo}-{hi}" if lo != hi else str(lo), target_ms=target or "",
                     speedup=round((lo + hi) / 2 / r["total"], 1))
            rows.append(r)
        write_csv("reference", rows)
        print("\nReference rows (14.7k box, 5 x 10)  cumulative ms, median")
        print(f"{'IS SS VS':>9} {'fibres':>6} {'attach':>8} {'total':>8} {'C++ ms':>9} {'target':>7} {'speedup':>7}")
        for r in rows:
            print(f"{r['IS']:>3}{r['SS']:>3}{r['VS']:>3} {r['fibres']:>6} {r['attachment'] - r['volume']:8.1f} "
                  f"{r['total']:8.1f} {r['cpp_ms']:>9} {str(r['target_ms']):>7} {r['speedup']:>7}")
        results["ref"] = rows
    if not args.no_memory:
        mem = peak_memory()
        print(f"\n10 50 50: {mem['fibres']} fibres in {mem['seconds']:.2f} s, peak RSS "
              f"{mem['peak_mb']:.0f} MB ({mem['before_mb']:.0f} MB before decomposing), peak of the "
              f"decomposition's own allocations {mem['traced_peak_mb']:.0f} MB")
        RESULTS.mkdir(parents=True, exist_ok=True)
        (RESULTS / "memory.json").write_text(json.dumps(mem, indent=2) + "\n")
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "machine.json").write_text(json.dumps(info, indent=2) + "\n")
    (RESULTS / "tables.md").write_text(markdown(results, SWEEPS))
    if not args.no_plots:
        sweeps = [s for s in SWEEPS if s.name in results]
        if len(sweeps) == len(SWEEPS):
            plot_sweeps(results, sweeps, DOCS / "perf_sweeps.png")
        if "ref" in results:
            plot_reference(results["ref"], DOCS / "perf_reference.png")
    if "cold" in wanted:
        import cold_start  # this folder is first on sys.path (python benchmarks/thesis_tables.py)

        print("\nCold start (benchmarks/cold_start.py)")
        cold_start.main(["--repeats", str(min(repeats, 5)), "--out", str(RESULTS / "cold_start.txt")]
                        + ([] if os.environ.get("DISPLAY") else ["--no-window"]))
    print(f"\nbenchmark took {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
