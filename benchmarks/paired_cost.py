"""What a change costs a default run: paired timings of two versions of the engine, side by side.

Usage::

    python benchmarks/paired_cost.py REV [--rounds N] [--runs K] [--samples box,two_head,...]

``REV`` is the git revision to compare with (say the commit before a change).
Its tree is exported with ``git archive`` into a temporary folder; each round
runs one child process per version, in alternating order, and each child
times ``K`` default decompositions of every sample (after one warm-up, a
fresh cache each time, as the command line runs) and reports their median.
The ratio new / old is taken per round and per sample, so that a machine
getting busier or quieter shifts both sides of a pair alike; the median of
the paired ratios is printed and written to ``benchmarks/results/paired_cost.txt``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tarfile
import tempfile
import time
from io import BytesIO
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"

CHILD = r"""
import json, sys, time
import numpy as np
sys.path.insert(0, sys.argv[1])
from musclegui.core import Parameters, decompose, load_case
out = {}
for name in sys.argv[3].split(","):
    case = load_case(sys.argv[2] + "/" + name)
    decompose(case, Parameters(seed=0))
    times = []
    for _ in range(int(sys.argv[4])):
        t = time.perf_counter()
        decompose(case, Parameters(seed=0))
        times.append(time.perf_counter() - t)
    out[name] = float(np.median(times))
print(json.dumps(out))
"""


def export(rev: str, into: Path) -> Path:
    """The tree of ``rev`` (its ``musclegui`` package) in a folder."""
    data = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "musclegui"], check=True,
                          capture_output=True).stdout
    with tarfile.open(fileobj=BytesIO(data)) as tar:
        tar.extractall(into, filter="data")
    return into


def timed(tree: Path, samples: list[str], runs: int) -> dict:
    done = subprocess.run([sys.executable, "-c", CHILD, str(tree), str(ROOT / "resources" / "samples"),
                           ",".join(samples), str(runs)], check=True, capture_output=True, text=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("rev", help="the revision to compare with")
    parser.add_argument("--rounds", type=int, default=8)
    parser.add_argument("--runs", type=int, default=7)
    parser.add_argument("--samples", default="box,two_head,four_head,half_ring,pennate,bipennate,iliacus")
    args = parser.parse_args(argv)
    samples = args.samples.split(",")
    with tempfile.TemporaryDirectory() as tmp:
        old = export(args.rev, Path(tmp))
        ratios = {s: [] for s in samples}
        news, olds = {s: [] for s in samples}, {s: [] for s in samples}
        for r in range(args.rounds):
            order = [("old", old), ("new", ROOT)] if r % 2 == 0 else [("new", ROOT), ("old", old)]
            got = {label: timed(tree, samples, args.runs) for label, tree in order}
            for s in samples:
                ratios[s].append(got["new"][s] / got["old"][s])
                news[s].append(got["new"][s])
                olds[s].append(got["old"][s])
    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                          text=True).stdout.strip()
    lines = [f"paired_cost.py {args.rev} -> {head} (working tree), {args.rounds} rounds x {args.runs} runs, "
             f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}",
             f"{'sample':12s} {'old ms':>8s} {'new ms':>8s} {'ratio (median of pairs)':>24s} {'range':>14s}"]
    for s in samples:
        rr = np.array(ratios[s])
        lines.append(f"{s:12s} {1e3 * np.median(olds[s]):8.1f} {1e3 * np.median(news[s]):8.1f} "
                     f"{np.median(rr):24.3f} {rr.min():6.3f}-{rr.max():.3f}")
    text = "\n".join(lines)
    print(text)
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "paired_cost.txt").write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
