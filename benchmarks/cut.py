"""Time the area cut: the ring-following cut against the edge-path cut it replaced.

Usage::

    python benchmarks/cut.py [--repeats N] [--old COMMIT|none]

Bones: a 90k-triangle femur (BodyParts3D FMA24474, subdivided and decimated
back to 90,000 triangles, not timed), the plate of the review (20k
triangles), the coarse hip bone (9.7k) and the sliver cylinder and coarse
plate of the hostile samples. Each cut runs ``--repeats`` times, old and new
alternating back to back (the machine is shared: compare the two columns,
not the absolute figures); the table shows medians. The old cut is
``musclegui/core/method/areas.py`` at ``--old`` (default: the commit before the
ring-following cut), imported from git. The iliacus sample's first run
(both cuts included) is timed in a fresh process.

The BodyParts3D meshes are found as in :func:`musclegui.samples.iliacus.data_folder`
(set ``MUSCLEGUI_BODYPARTS3D=/work/shared/data/bodyparts3d`` in a worktree).

Writes ``benchmarks/results/cut.txt``.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyvista as pv

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from musclegui.core.method.areas import cut_out_area  # noqa: E402
from musclegui.samples import hostile_bones  # noqa: E402
from musclegui.samples.geometry import decimate_to  # noqa: E402
from musclegui.samples.iliacus import data_folder  # noqa: E402

OLD = "a36c859"


def _module_at(commit: str, name: str, replace: dict[str, str] | None = None):
    """``musclegui/core/<name>.py`` at ``commit``, imported as ``musclegui.core._<name>_before``."""
    source = subprocess.run(["git", "-C", str(ROOT), "show", f"{commit}:musclegui/core/{name}.py"],
                            check=True, capture_output=True, text=True).stdout
    for a, b in (replace or {}).items():
        source = source.replace(a, b)
    spec = importlib.util.spec_from_loader(f"musclegui.core._{name}_before", loader=None)
    module = importlib.util.module_from_spec(spec)
    module.__package__ = "musclegui.core"
    sys.modules[spec.name] = module  # dataclasses look their module up there
    exec(compile(source, f"{name}.py@{commit}", "exec"), module.__dict__)
    return module


def old_cut(commit: str):
    """``cut_out_area`` of ``musclegui/core/method/areas.py`` at ``commit``.

    Its ``geometry`` helpers are taken from the same commit: some of them
    (the module-level lock) no longer exist.
    """
    _module_at(commit, "geometry")
    return _module_at(commit, "areas", {"from .geometry import": "from ._geometry_before import"}).cut_out_area


def femur(triangles: int = 90000) -> pv.PolyData:
    bone = pv.read(data_folder() / "FMA24474.stl").clean().triangulate()
    return decimate_to(bone.subdivide(2, "linear"), triangles)


def surface_ring(bone: pv.PolyData, centre, radius: float, count: int = 40) -> np.ndarray:
    """A circle of ``radius`` in the tangent plane at the bone point nearest ``centre``, laid on the bone."""
    normals = bone.compute_normals(cell_normals=False, auto_orient_normals=False)
    i = bone.find_closest_point(centre)
    p, n = np.asarray(bone.points[i]), np.asarray(normals.point_data["Normals"][i])
    u = np.cross(n, [1.0, 0, 0] if abs(n[0]) < 0.9 else [0, 1.0, 0])
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    th = np.linspace(0, 2 * np.pi, count, endpoint=False)
    ring = p + radius * (np.cos(th)[:, None] * u + np.sin(th)[:, None] * v)
    _, closest = bone.find_closest_cell(ring, return_closest_point=True)
    return np.asarray(closest)


def cases():
    fem = femur()
    mid = np.asarray(fem.center)
    hip = pv.read(data_folder() / "FMA16586.stl").clean().triangulate()
    plate = pv.Box(bounds=(-50, 50, -50, 50, -10, 0), level=40).triangulate().clean()
    th = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    circle = np.column_stack([5 + 15 * np.cos(th), -3 + 15 * np.sin(th), np.zeros_like(th)])
    sliver = hostile_bones.sliver_cylinder()
    coarse = hostile_bones.coarse_plate()
    return [
        (f"femur {fem.n_cells} tri, ring r=10 mm", fem, surface_ring(fem, mid + [30, 0, 0], 10.0)),
        (f"femur {fem.n_cells} tri, ring r=4 mm", fem, surface_ring(fem, mid + [30, 0, 0], 4.0)),
        (f"plate {plate.n_cells} tri, circle r=15", plate, circle),
        (f"hip bone {hip.n_cells} tri, ring r=12 mm", hip, surface_ring(hip, np.asarray(hip.center), 12.0)),
        (f"sliver cylinder {sliver.bone.n_cells} tri", sliver.bone, sliver.outline),
        (f"coarse plate {coarse.bone.n_cells} tri", coarse.bone, coarse.outline),
    ]


def timed(fn) -> tuple[float, float, object]:
    """Wall and CPU seconds of one call (CPU time is less inflated by the other helpers' load)."""
    t, c = time.perf_counter(), time.process_time()
    out = fn()
    return time.perf_counter() - t, time.process_time() - c, out


def iliacus_first_run() -> str:
    code = ("import time; from musclegui.core import Parameters, decompose, load_case; "
            "c=load_case('resources/samples/iliacus'); t, u = time.perf_counter(), time.process_time(); "
            "r = decompose(c, Parameters()); "
            "print(f'{time.perf_counter()-t:.3f} s wall, {time.process_time()-u:.3f} s cpu, "
            "areas phase {r.timings[\"areas\"]:.0f} ms wall')")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         env={**os.environ, "PYTHONPATH": str(ROOT)})
    return out.stdout.strip() or out.stderr.strip().splitlines()[-1]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--old", default=OLD)
    args = ap.parse_args(argv)
    try:
        before = old_cut(args.old) if args.old != "none" else None
    except ImportError as exc:
        # The old module imports helpers that later commits removed (e.g. the module-level lock).
        print(f"the cut at {args.old} cannot be imported against today's code ({exc}): timing the new cut only")
        before = None
    lines = [f"load average at start: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores",
             f"{'case (medians, ms)':40s} {'new wall':>8s} {'new cpu':>8s} {'old wall':>8s} {'old cpu':>8s} "
             f"{'new area':>9s} {'old area':>9s}  old fell back"]
    for name, bone, ring in cases():
        t_new, t_old = [], []
        for _ in range(args.repeats):  # alternate, so that both see the same load
            *a, new = timed(lambda: cut_out_area(bone, ring, "ring"))
            t_new.append(a)
            if before is not None:
                *b, old = timed(lambda: before(bone, ring, "ring"))
                t_old.append(b)
        assert not new.fallback, f"{name}: the new cut fell back: {new.reason}"
        nw, nc = 1e3 * np.median(t_new, axis=0)
        if before is None:
            lines.append(f"{name:40s} {nw:8.1f} {nc:8.1f} {'-':>8s} {'-':>8s} {new.area:9.1f} {'-':>9s}  -")
            continue
        ow, oc = 1e3 * np.median(t_old, axis=0)
        lines.append(f"{name:40s} {nw:8.1f} {nc:8.1f} {ow:8.1f} {oc:8.1f} {new.area:9.1f} {old.area:9.1f}  {old.fallback}")
    lines.append(f"iliacus sample, first decompose() in a fresh process (both cuts): {iliacus_first_run()}")
    text = "\n".join(lines)
    print(text)
    (ROOT / "benchmarks" / "results" / "cut.txt").write_text(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
