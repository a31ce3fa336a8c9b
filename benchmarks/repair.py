"""Speed of the surface repair (:func:`musclegui.core.mesh.repair.repair_mesh`) on real and sample meshes.

Usage::

    python benchmarks/repair.py [--repeat N] [--out benchmarks/results/repair.txt]

For every BodyParts3D mesh in ``/work/shared/data/bodyparts3d`` (or
``$MUSCLEGUI_BODYPARTS3D``) and every bundled sample muscle, the median over
``--repeat`` runs of:

as read
    ``repair_mesh`` on the mesh as the STL reader gives it (real exports:
    loose shells, repeated triangles).
clean
    ``repair_mesh`` on its own output: the cost every later check pays.
damaged
    ``repair_mesh`` on a copy with every corner unmerged (STL soup), 10 % of
    the triangles turned, two fins, 20 one-triangle holes and a stray shell.

and, on the largest real mesh, each step against the VTK filter that could
do it (same input, back to back): the repeated-point check against always
running ``vtkCleanPolyData`` (tolerance 0), our merge (that filter plus the
counts) against the bare filter, winding (``vtkPolyDataNormals`` with
consistency and auto-orientation), shells (``vtkPolyDataConnectivityFilter``,
all regions) and hole filling (``vtkFillHolesFilter``).

The machine has 2 cores shared with other jobs: absolute times are inflated
by their load; compare the columns of one run.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import pyvista as pv  # noqa: E402
import vtk  # noqa: E402

from musclegui.core.mesh.meshdata import edge_table  # noqa: E402
from musclegui.core.mesh.holes import _fill_holes  # noqa: E402
from musclegui.core.mesh.repair import (_consistent_winding, _has_repeated_rows,  # noqa: E402
                                   _merge_points, _shell_labels, face_array, repair_mesh)
from musclegui.samples.geometry import make_polydata  # noqa: E402
from timing import median_ms  # noqa: E402

DATA = Path(os.environ.get("MUSCLEGUI_BODYPARTS3D", "/work/shared/data/bodyparts3d"))


def damaged(mesh: pv.PolyData, seed: int = 0) -> pv.PolyData:
    rng = np.random.default_rng(seed)
    points, faces = np.asarray(mesh.points, dtype=float), face_array(mesh).copy()
    turn = rng.random(len(faces)) < 0.1
    faces[turn] = faces[turn][:, ::-1]
    holes = rng.choice(len(faces), 20, replace=False)
    fins = faces[rng.choice(np.setdiff1d(np.arange(len(faces)), holes), 2, replace=False)]
    faces = np.concatenate([np.delete(faces, holes, axis=0), fins, fins[:, ::-1], fins])
    crumb = pv.Icosphere(radius=0.5, center=points.min(axis=0) - 5.0, nsub=1)
    soup = points[faces.ravel()]
    all_points = np.concatenate([soup, np.asarray(crumb.points)])
    tri = np.concatenate([np.arange(len(soup)).reshape(-1, 3), face_array(crumb) + len(soup)])
    return make_polydata(all_points, tri)


def vtk_filter(algorithm, mesh):
    algorithm.SetInputData(mesh)
    algorithm.Update()
    return algorithm.GetOutput()


def compare_steps(mesh: pv.PolyData, repeat: int) -> list[str]:
    lines = []
    clean, _ = repair_mesh(mesh, kind="muscle")
    points, faces = np.asarray(clean.points, dtype=float), face_array(clean)
    soup = make_polydata(points[faces.ravel()], np.arange(faces.size).reshape(-1, 3))
    soup_points = np.asarray(soup.points)

    def vtk_clean(poly):
        def run():
            f = vtk.vtkCleanPolyData()  # a new filter each time: a second Update() would do nothing
            f.SetTolerance(0.0)
            f.PointMergingOn()
            return vtk_filter(f, poly)
        return run

    # The repair runs vtkCleanPolyData only when a hash check finds repeated points.
    lines.append(("merge check (clean)", median_ms(lambda: _has_repeated_rows(points), repeat),
                  median_ms(vtk_clean(clean), repeat), "vtkCleanPolyData"))
    soup_faces = np.arange(faces.size).reshape(-1, 3)
    lines.append(("merge (STL soup)", median_ms(lambda: _merge_points(soup_points, soup_faces), repeat),
                  median_ms(vtk_clean(soup), repeat), "vtkCleanPolyData"))

    turned = faces.copy()
    flip = np.random.default_rng(1).random(len(faces)) < 0.1
    turned[flip] = turned[flip][:, ::-1]
    turned_mesh = make_polydata(points, turned)

    def vtk_normals():
        f = vtk.vtkPolyDataNormals()
        f.ConsistencyOn()
        f.AutoOrientNormalsOn()
        f.SplittingOff()
        f.ComputePointNormalsOff()
        f.ComputeCellNormalsOn()  # with no normals asked for, the filter returns at once
        return vtk_filter(f, turned_mesh)

    lines.append(("consistent winding", median_ms(lambda: _consistent_winding(turned), repeat),
                  median_ms(vtk_normals, repeat), "vtkPolyDataNormals"))

    def vtk_connectivity():
        f = vtk.vtkPolyDataConnectivityFilter()
        f.SetExtractionModeToAllRegions()
        f.ColorRegionsOn()
        return vtk_filter(f, mesh)

    raw_faces = face_array(mesh)
    lines.append(("shell labels", median_ms(lambda: _shell_labels(raw_faces, mesh.n_points), repeat),
                  median_ms(vtk_connectivity, repeat), "vtkPolyDataConnectivityFilter"))

    holes = np.random.default_rng(2).choice(len(faces), 20, replace=False)
    holed_faces = np.delete(faces, holes, axis=0)
    holed = make_polydata(points, holed_faces)
    label = np.zeros(len(holed_faces), dtype=np.int64)
    total = float(holed.area)

    def ours_fill():
        # The edge table is part of what the fill costs here (the repair shares it with other steps).
        return _fill_holes(points, holed_faces, label, 50, 0.01, edge_table(holed_faces, len(points)), total)

    def vtk_fill():
        f = vtk.vtkFillHolesFilter()
        f.SetHoleSize(10.0)
        return vtk_filter(f, holed)

    lines.append(("fill 20 holes", median_ms(ours_fill, repeat),
                  median_ms(vtk_fill, repeat), "vtkFillHolesFilter"))
    return [f"  {name:20s} ours {ours:8.1f} ms   {what} {theirs:8.1f} ms" for name, ours, theirs, what in lines]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "repair.txt")
    args = parser.parse_args(argv)
    meshes = [(p.name, pv.read(p)) for p in sorted(DATA.glob("*.stl"))]
    samples = sorted((ROOT / "resources" / "samples").glob("*/m0.vtk"))
    meshes += [(f"sample {p.parent.name}", pv.read(p)) for p in samples]
    out = [f"repair_mesh, median of {args.repeat} runs (ms); load average {os.getloadavg()[0]:.2f} on "
           f"{os.cpu_count()} cores", f"{'mesh':22s} {'triangles':>9s} {'as read':>9s} {'clean':>9s} {'damaged':>9s}"]
    for name, mesh in meshes:
        kind = "bone" if name in ("FMA16586.stl", "FMA24474.stl", "FMA24477.stl", "FMA24480.stl") else "muscle"
        first, _ = repair_mesh(mesh, kind=kind)
        bad = damaged(first)
        row = [median_ms(lambda: repair_mesh(mesh, kind=kind), args.repeat),
               median_ms(lambda: repair_mesh(first, kind=kind), args.repeat),
               median_ms(lambda: repair_mesh(bad, kind=kind), args.repeat)]
        out.append(f"{name:22s} {mesh.n_cells:9d} " + " ".join(f"{v:9.1f}" for v in row))
        print(out[-1], flush=True)
    largest = max((m for m in meshes if m[0].endswith(".stl")), key=lambda m: m[1].n_cells, default=None)
    if largest is not None:
        out.append(f"steps on {largest[0]} ({largest[1].n_cells} triangles), ours vs VTK's filter:")
        out += compare_steps(largest[1], args.repeat)
    text = "\n".join(out) + "\n"
    print("\n".join(out[len(meshes) + 2:]))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
