"""Speed of the issue-11 outputs and inputs on a bundled sample.

Usage::

    python benchmarks/interop.py [--sample NAME] [--repeat N]

Times (best of ``--repeat``): ``direction_field`` at 100k random points, a
``.vti`` grid at 1 mm and 2 mm (inside test + field), a tetra mesh's cell
field, the tubes, and ``load_segmentation`` of the sample voxelised at
0.5 mm. The machine may be shared: compare the numbers printed together.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
import pyvista as pv

from musclegui.core import Parameters, decompose, load_case, load_segmentation
from musclegui.core.analysis.fibre_field import direction_field, direction_grid, direction_mesh, fibre_tubes
from musclegui.core.mesh.voxels import inside_voxels
from timing import call_seconds

SAMPLES = Path(__file__).resolve().parents[1] / "resources" / "samples"


def best(fn, repeat):
    """Milliseconds of the fastest of ``repeat`` calls, and what the last call returned."""
    seconds, out = call_seconds(fn, repeat)
    return 1e3 * seconds.min(), out


def voxelize(mesh, h):
    lo = np.array(mesh.bounds[::2]) - 2
    dims = tuple((np.ceil((np.array(mesh.bounds[1::2]) + 2 - lo) / h) + 1).astype(int))
    return inside_voxels(mesh, lo, dims, h).astype(np.uint8), lo


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sample", default="box")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    case = load_case(SAMPLES / args.sample)
    result = decompose(case, Parameters())
    print(f"{args.sample}: {result.n_fibres} fibres, {sum(len(f) for f in result.fibres)} points")
    lo, hi = np.array(case.muscle.bounds[::2]), np.array(case.muscle.bounds[1::2])
    pts = np.random.default_rng(0).uniform(lo, hi, size=(100_000, 3))
    ms, _ = best(lambda: direction_field(result, pts), args.repeat)
    print(f"direction_field, 100k points: {ms:.0f} ms")
    for step in (2.0, 1.0):
        ms, grid = best(lambda: direction_grid(result, step), args.repeat)
        print(f"direction_grid {step} mm: {grid.n_points} points, {int(grid['inside'].sum())} inside: {ms:.0f} ms")
    tet = pv.PolyData(np.asarray(case.muscle.points)).delaunay_3d()
    ms, _ = best(lambda: direction_mesh(result, tet), args.repeat)
    print(f"direction_mesh, {tet.n_cells} tetra: {ms:.0f} ms")
    ms, tubes = best(lambda: fibre_tubes(result, 0.25), args.repeat)
    print(f"fibre_tubes: {tubes.n_cells} triangles: {ms:.0f} ms")
    import nrrd

    labels, origin = voxelize(case.muscle, 0.5)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "m.nrrd"
        nrrd.write(str(path), labels, {"space": "left-posterior-superior", "space directions": np.eye(3) * 0.5,
                                       "space origin": origin})
        ms, surfaces = best(lambda: load_segmentation(path), args.repeat)
    print(f"load_segmentation, {labels.size} voxels at 0.5 mm: {surfaces[1].n_cells} triangles: {ms:.0f} ms")


if __name__ == "__main__":
    main()
