"""What the trust checks (stage 8, musclegui.core.checks.quality) add to a default run.

Runs each sample back to back with and without the checks (the pipeline's
call to :func:`musclegui.core.checks.quality.assess` swapped for one that does
nothing), alternating, and prints the best (least) CPU time of each, their
ratio, and the median of the ratios of the repeats' back-to-back pairs
("paired", the figure the budget is read from). The budget is 20 % of a
default run (issue 7.4). Times are this process's CPU time: on a shared
machine others' load still inflates both (cache misses, frequency), and the
least time, or a ratio of two runs back to back, is the least swayed by it.
The process keeps freed memory, as the programs do
(:mod:`musclegui.allocator`).

With ``--warm``, every run passes one :class:`~musclegui.core.cache.EngineCache`
per sample, as the GUI's live mode does: the locator, the triangle bins and
the checks' memo are then already there, and the engine itself is faster.
With ``--cli``, each run is a whole default command-line run in this process
(``musclegui-decompose DIR -o OUT -q``: reading and repairing the case, the
decomposition, writing the fibres), the checks' share of what a user waits
for. It runs on a copy of each sample, from which the areas it cut (aa#.vtk,
ba#.vtk, which a later run would read instead of cutting) and Times.csv are
removed before every run: never on the bundled samples themselves.

    PYTHONPATH=$PWD python benchmarks/quality.py [--warm | --cli] [repeats] [sample ...]
"""

from __future__ import annotations

import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import musclegui.cli.run as cli
import musclegui.core.method.pipeline as pipeline
from musclegui.core import Parameters, decompose, load_case
from musclegui.allocator import keep_freed_memory
from musclegui.core.cache import EngineCache

ROOT = Path(__file__).resolve().parents[1] / "resources" / "samples"
SAMPLES = ["box", "iliacus", "two_head", "four_head", "pennate", "bipennate", "half_ring"]


def _no_checks(case, result, query, scale=1.0, progress=None):
    return None, []


def main(argv: list[str]) -> int:
    warm = "--warm" in argv
    whole = "--cli" in argv
    argv = [a for a in argv if a not in ("--warm", "--cli")]
    repeats = int(argv[0]) if argv else 9
    # As the command line, the application and a batch worker do (musclegui.allocator).
    mode = "warm EngineCache" if warm else "whole command-line runs" if whole else "first runs"
    print(f"allocator keeps freed memory: {keep_freed_memory()}; {mode}")
    scratch = Path(tempfile.mkdtemp(prefix="mg-quality-"))
    out = scratch / "fibres.vtk"
    names = argv[1:] or SAMPLES
    real = pipeline.assess
    print(f"{'sample':<10} {'with (ms)':>10} {'without':>10} {'added':>7} {'paired':>8}  quality phase (wall ms, best)")
    ratios = []
    for name in names:
        case = load_case(ROOT / name)
        params = Parameters(seed=0)
        cache = EngineCache() if warm else None
        decompose(case, params, cache=cache)          # warm what both runs share
        with_t, without_t, phase = [], [], []
        for _ in range(repeats):
            for checks in (True, False):
                pipeline.assess = real if checks else _no_checks
                # CPU time of this process: less swayed than wall time by others sharing the cores.
                # A command-line run reads its files in a child process (core/io/safe_read.py), whose CPU
                # time this process's does not count: those runs are timed by the wall clock.
                clock = time.perf_counter if whole else time.process_time
                if whole:
                    folder = scratch / name
                    if not folder.exists():
                        shutil.copytree(ROOT / name, folder)
                    for made in [*folder.glob("aa*.vtk"), *folder.glob("ba*.vtk"), folder / "Times.csv"]:
                        made.unlink(missing_ok=True)   # a first run each time: it cuts its areas again
                t = clock()
                if whole:
                    if cli.main([str(folder), "-o", str(out), "-q"]) != 0:
                        raise SystemExit(f"{name}: the command line failed")
                else:
                    result = decompose(case, params, cache=cache)
                (with_t if checks else without_t).append(clock() - t)
                if checks and not whole:
                    phase.append(result.timings["quality"] - result.timings["smoothing"])
        pipeline.assess = real
        w, wo = min(with_t) * 1e3, min(without_t) * 1e3
        # Each repeat's two runs came back to back: the median of their ratios is less swayed
        # than the ratio of the two bests by a slow spell that hit only some of the repeats.
        paired = float(np.median(np.array(with_t) / np.array(without_t))) - 1
        ratios.append(paired)
        print(f"{name:<10} {w:10.1f} {wo:10.1f} {100 * (w / wo - 1):6.1f}% {100 * paired:7.1f}%  "
              + (f"{min(phase):.1f}" if phase else "-"))
    print(f"median added (paired): {100 * np.median(ratios):.1f}%, most {100 * max(ratios):.1f}%  (budget 20 % each)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
