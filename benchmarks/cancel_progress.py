"""How often a large run polls cancel and moves the progress bar, phase by phase.

The GUI must be able to cancel within 0.3 s in every phase and show progress
at least every 0.5 s (issue 9, defect 3). This runs one decomposition at
SS = VS = 40 (by default) and prints, per phase, the longest wait between two
cancel polls and between two progress reports. Wall times: run it on a quiet
machine, and read them as upper bounds when others share the cores.

    PYTHONPATH=$PWD python benchmarks/cancel_progress.py [sample] [SS]
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from musclegui.core import Parameters, decompose, load_case

ROOT = Path(__file__).resolve().parents[1] / "resources" / "samples"


def main(argv: list[str]) -> int:
    name = argv[0] if argv else "iliacus"
    size = int(argv[1]) if len(argv) > 1 else 40
    case = load_case(ROOT / name)
    polls, reports = [], []
    phase = ["start"]

    def progress(fraction, ph):
        reports.append((time.perf_counter(), fraction, ph))
        phase[0] = ph

    def cancel():
        polls.append((time.perf_counter(), phase[0]))
        return False

    t0 = time.perf_counter()
    result = decompose(case, Parameters(seed=0, surface_subdivision=size, volume_subdivision=size),
                       progress=progress, cancel=cancel)
    total = time.perf_counter() - t0
    print(f"{name} SS=VS={size}: {result.n_fibres} fibres in {total:.1f} s, "
          f"{len(polls)} cancel polls, {len(reports)} progress reports")
    fractions = [f for _, f, _ in reports]
    print(f"progress monotone: {fractions == sorted(fractions)}")
    times = np.array([t0] + [t for t, _ in polls])
    gaps = np.diff(times)
    print("longest wait between cancel polls: %.3f s (after a poll in phase %s)"
          % (gaps.max(), polls[int(gaps.argmax()) - 1][1] if gaps.argmax() else "start"))
    rt = np.array([t0] + [t for t, _, _ in reports])
    rg = np.diff(rt)
    print("longest wait between progress reports: %.3f s (ending at %s)" % (rg.max(), reports[int(rg.argmax())][2]))
    by_phase = {}
    for (t, ph), g in zip(polls, gaps):
        by_phase[ph] = max(by_phase.get(ph, 0.0), g)
    print("longest poll gap after the end of each phase:", {k: round(v, 3) for k, v in by_phase.items()})
    print("timings (ms):", {k: round(v) for k, v in result.timings.items()})
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
