"""Time the copies of the mesh and polyline helpers that :mod:`musclegui.core.mesh.meshdata` and
:mod:`musclegui.core.mesh.polyline` replaced, against the one kept.

Usage::

    python benchmarks/meshdata.py [--repeats N]

On a 180k-triangle sphere: edge counts by ``np.unique`` over (E, 2) rows (the
samples' old ``edge_report`` and outline loops) against one int64 key per
edge; ``np.unique`` on the keys against :func:`~musclegui.core.mesh.meshdata.group_keys`
with and without the inverse; and resampling a 2000-point polyline. Each
variant runs ``--repeats`` times back to back; the table shows medians (the
machine is shared: compare rows, not absolute figures).

Writes ``benchmarks/results/meshdata.txt``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pyvista as pv

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from musclegui.core.mesh.meshdata import edge_keys, faces_of, group_keys  # noqa: E402
from musclegui.core.mesh.polyline import resample  # noqa: E402
from timing import median_ms  # noqa: E402


def _interp_columns(p, n):
    """The samples' old resample_open: the same arithmetic, without the exact end points."""
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    t = np.linspace(0.0, s[-1], n)
    return np.column_stack([np.interp(t, s, p[:, k]) for k in range(p.shape[1])])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args(argv)

    mesh = pv.Sphere(theta_resolution=300, phi_resolution=300)
    faces = faces_of(mesh)
    edges, key = edge_keys(faces, mesh.n_points)
    rows = np.sort(edges, axis=1)
    line = np.cumsum(np.random.default_rng(0).normal(size=(2000, 3)), axis=0)
    same = np.array_equal(np.unique(rows, axis=0, return_counts=True)[1], np.unique(key, return_counts=True)[1])
    assert same, "row and key edge counts disagree"
    assert np.array_equal(resample(line, 500), _interp_columns(line, 500))

    table = [
        ("edge counts, np.unique(rows, axis=0)", lambda: np.unique(rows, axis=0, return_counts=True)),
        ("edge counts, np.unique(int64 keys)", lambda: np.unique(key, return_counts=True)),
        ("edges + inverse, np.unique(keys, inverse)", lambda: np.unique(key, return_inverse=True,
                                                                         return_counts=True)),
        ("edges + inverse, group_keys (one argsort)", lambda: group_keys(key)),
        ("edge keys (edge_keys)", lambda: edge_keys(faces, mesh.n_points)),
        ("resample 2000 -> 500 points (polyline.resample)", lambda: resample(line, 500)),
    ]
    out = [f"{len(faces)} triangles, {len(key)} triangle sides; medians of {args.repeats} runs (shared machine)"]
    for name, fn in table:
        out.append(f"{name:<50} {median_ms(fn, args.repeats, warmup=1):9.2f} ms")
    text = "\n".join(out) + "\n"
    print(text, end="")
    results = ROOT / "benchmarks" / "results"
    results.mkdir(parents=True, exist_ok=True)
    (results / "meshdata.txt").write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
