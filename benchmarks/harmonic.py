"""Times of the harmonic method (issue 23) on the bundled samples, and the share of each phase.

Usage::

    python benchmarks/harmonic.py [NAME ...] [--repeat N]

Each run is a fresh ``decompose`` with a fresh cache (nothing kept between runs, as a first run
in the application); the table gives the median wall time, the voxels inside, the solver's
iterations and the phases' medians (field = voxelising and solving, tracing, checks).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from timing import call_seconds

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from musclegui.core import Parameters, decompose, load_case  # noqa: E402

NAMES = ("box", "two_head", "four_head", "half_ring", "pennate", "bipennate", "two_origin", "fan", "iliacus",
         "unipennate", "bipennate_sheet")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("names", nargs="*", default=list(NAMES))
    p.add_argument("--repeat", type=int, default=3)
    args = p.parse_args(argv)
    params = Parameters(fibre_method="harmonic")
    print(f"{'sample':16s} {'triangles':>9s} {'fibres':>6s} {'total s':>8s} {'areas':>6s} {'field':>6s} "
          f"{'trace':>6s} {'checks':>6s}")
    for name in args.names:
        case = load_case(ROOT / "resources" / "samples" / name)
        phases = []

        def run():
            r = decompose(case, params)
            t = r.timings
            phases.append((t["areas"], t["volume"] - t["sampling"], t["attachment"] - t["volume"],
                           t["quality"] - t["smoothing"]))
            return r

        seconds, result = call_seconds(run, args.repeat)
        a, f, tr, q = np.median(np.array(phases), axis=0)
        print(f"{name:16s} {case.muscle.n_cells:9d} {result.n_fibres:6d} {np.median(seconds):8.2f} {a / 1e3:6.2f} "
              f"{f / 1e3:6.2f} {tr / 1e3:6.2f} {q / 1e3:6.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
