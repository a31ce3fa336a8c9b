"""What the engine process costs: a warm run in a thread of this process against the same run through the child.

Usage::

    python benchmarks/engine_transfer.py [sample ...] [--runs N]

For each sample (two_head and iliacus by default): the median of N warm
:func:`musclegui.core.decompose` calls with a shared ``EngineCache`` on this
process's main thread, and the median of N runs through
:class:`musclegui.logic.engine_process.EngineProcess`, from the request to the
result opened here (its meshes made here, as the GUI thread does), with the
time the draft arrived, the bytes a repeated run sends and the result's size.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if not os.environ.get("PYTHONPATH"):
    sys.path.insert(0, str(ROOT))


def main(argv=None) -> int:
    from musclegui.core import Parameters, decompose, load_case
    from musclegui.core.cache import EngineCache
    from musclegui.logic.engine_process import EngineProcess

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("samples", nargs="*", default=["two_head", "iliacus"])
    ap.add_argument("--runs", type=int, default=15)
    args = ap.parse_args(argv)
    proc = EngineProcess()
    proc.start()
    rid = 0
    try:
        for name in args.samples:
            case = load_case(ROOT / "resources" / "samples" / name)
            cache = EngineCache()
            decompose(case, Parameters(), cache=cache)
            here = []
            for _ in range(args.runs):
                t = time.perf_counter()
                decompose(case, Parameters(), cache=cache)
                here.append((time.perf_counter() - t) * 1e3)
            through, drafts, sizes, sent = [], [], [], []
            for _ in range(args.runs + 1):
                rid += 1
                before = proc.bytes_sent
                t = time.perf_counter()
                proc.run(rid, case, Parameters())
                ended = False
                while not ended:
                    for m in proc.take(block=True, timeout=120):
                        if m.kind == "died":
                            raise SystemExit(proc.open(m))
                        if m.kind == "draft":
                            proc.open(m)
                            drafts.append((time.perf_counter() - t) * 1e3)
                        elif m.kind == "done":
                            proc.open(m)
                            sizes.append(len(m.payload))
                        elif m.kind == "ended":
                            proc.forget(m)
                            ended = True
                through.append((time.perf_counter() - t) * 1e3)
                sent.append(proc.bytes_sent - before)
            print(f"{name}: in this process {statistics.median(here):.1f} ms, through the child "
                  f"{statistics.median(through[1:]):.1f} ms (draft at {statistics.median(drafts[1:]):.1f} ms); "
                  f"first run sent {sent[0] / 1024:.0f} KiB, later runs {statistics.median(sent[1:]) / 1024:.1f} KiB; "
                  f"result {statistics.median(sizes) / 1024:.0f} KiB")
    finally:
        proc.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
