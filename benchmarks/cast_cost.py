"""What one ray cast costs against how many rays it casts (the split search weighs the two).

Usage::

    python benchmarks/cast_cost.py [--sample two_head]

Random rays through the muscle's bounding box, in random directions, cast
with :meth:`musclegui.core.mesh.geometry.MeshQuery.depths` (the locator path:
the directions differ, as the split search's do). The fixed cost of a call
against the cost of each ray sets ``thickness.CAST_OVERHEAD_RAYS``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if not os.environ.get("PYTHONPATH"):
    sys.path.insert(0, str(ROOT))

from musclegui.core import load_case  # noqa: E402
from musclegui.core.mesh.geometry import MeshQuery  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sample", default="two_head")
    args = ap.parse_args(argv)
    case = load_case(ROOT / "resources" / "samples" / args.sample)
    query = MeshQuery(case.muscle)
    rng = np.random.default_rng(0)
    box = np.asarray(case.muscle.bounds).reshape(3, 2)
    print(f"{args.sample}: {case.muscle.n_cells} triangles; load average {os.getloadavg()[0]:.2f}")
    rows = []
    for n in (8, 16, 40, 120, 280, 600, 1800):
        origins = rng.uniform(box[:, 0], box[:, 1], (n, 3))
        dirs = rng.normal(size=(n, 3))
        dirs /= np.linalg.norm(dirs, axis=1)[:, None]
        times = []
        for _ in range(30):
            t = time.perf_counter()
            query.depths(origins, dirs)
            times.append((time.perf_counter() - t) * 1e3)
        rows.append((n, float(np.median(times))))
        print(f"{n:5d} rays  median {rows[-1][1]:7.3f} ms")
    n, ms = np.array(rows).T
    per_ray, fixed = np.polyfit(n, ms, 1)
    print(f"fit: {fixed:.3f} ms a call + {per_ray * 1e3:.2f} us a ray = {fixed / per_ray:.0f} rays' worth a call")
    return 0


if __name__ == "__main__":
    sys.exit(main())
