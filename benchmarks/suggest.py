"""Time :func:`musclegui.core.method.suggest.suggest_guides` on the bundled samples and on denser boxes.

Usage::

    python benchmarks/suggest.py [--repeat N] [--large]

Prints a Markdown table: sample, muscle triangles, guides, the median time of
``--repeat`` calls (after one warm-up call), the same with the areas already
cut (as the GUI hands them over: its outlines are cut when they are closed),
its CPU time (less inflated than the wall time on a loaded machine), and the
time of its parts (the harmonic field, the level sets and the choice of the
face by a trial decomposition) from one profiled call. The budget (issue 10)
is 0.5 s on a 15k-triangle muscle.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from musclegui.core import load_case
from musclegui.core.method.areas import cut_out_area
from musclegui.core.method import suggest as S
from musclegui.samples.box import make_box_case
from musclegui.samples.case import write_case

ROOT = Path(__file__).resolve().parents[1] / "resources" / "samples"


def _parts(case, count, segments) -> dict[str, float]:
    spent = {"field": 0.0, "levels": 0.0, "trial": 0.0}
    wrapped = {}
    for name, key in (("harmonic_field", "field"), ("_level_pieces", "levels"), ("_trial_score", "trial")):
        original = getattr(S, name)

        def timed(*a, _f=original, _k=key, **kw):
            t = time.perf_counter()
            try:
                return _f(*a, **kw)
            finally:
                spent[_k] += time.perf_counter() - t

        wrapped[name] = original
        setattr(S, name, timed)
    try:
        S.suggest_guides(case, count, segments)
    finally:
        for name, original in wrapped.items():
            setattr(S, name, original)
    return spent


def _with_cut_areas(case):
    """The case as the GUI hands it to the engine: every outline already cut out of its bone."""
    areas = [replace(a, area=cut_out_area(a.bone, a.outline).mesh) if a.area is None and a.outline is not None
             else a for a in case.areas]
    return replace(case, areas=areas)


def _median(case, count, segments, repeat, clock) -> float:
    S.suggest_guides(case, count, segments)
    times = []
    for _ in range(repeat):
        t = clock()
        S.suggest_guides(case, count, segments)
        times.append(clock() - t)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--large", action="store_true", help="add a 240k-triangle box (about a minute per column)")
    args = ap.parse_args()
    cases = [(name, load_case(ROOT / name)) for name in
             ("box", "bipennate", "two_head", "four_head", "half_ring", "pennate", "iliacus")]
    with tempfile.TemporaryDirectory() as tmp:
        for triangles in (60_000, 240_000) if args.large else (60_000,):
            folder = write_case(Path(tmp) / f"box{triangles}", make_box_case(triangles=triangles))
            cases.append((f"box {triangles // 1000}k", load_case(folder)))
    print("| sample | triangles | guides | median (ms) | areas cut, as in the GUI (ms) | CPU (ms) | field (ms) "
          "| level sets (ms) | face trial (ms) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, case in cases:
        count = len(case.guides) or 5
        segments = (len(case.guides[0]) - 1) if case.guides else 10
        wall = _median(case, count, segments, args.repeat, time.perf_counter)
        gui = _median(_with_cut_areas(case), count, segments, args.repeat, time.perf_counter)
        cpu = _median(case, count, segments, args.repeat, time.process_time)
        parts = _parts(case, count, segments)
        print(f"| {name} | {case.muscle.n_cells} | {count} | {1e3 * wall:.0f} | {1e3 * gui:.0f} | {1e3 * cpu:.0f} | "
              f"{1e3 * parts['field']:.0f} | {1e3 * parts['levels']:.0f} | {1e3 * parts['trial']:.0f} |")


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
