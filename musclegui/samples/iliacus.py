"""The real sample: the right iliacus from BodyParts3D, with hip bone and femur.

Source data: ``../shared/data/bodyparts3d`` next to the repository (or the
folder named by the ``MUSCLEGUI_BODYPARTS3D`` environment variable):
FMA22322.stl (right iliacus), FMA16586.stl (right hip bone), FMA24474.stl
(right femur). BodyParts3D, Copyright(c) 2008 Life Science Integrated
Database Center licensed by CC Attribution-Share Alike 2.1 Japan; the files
derived here keep that licence (see the sample's README).

Every step is scripted and deterministic; :data:`PROCEDURE` documents it and
is written into the sample's README.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pyvista as pv

from musclegui.core.mesh.meshdata import faces_of
from musclegui.core.mesh.planefit import principal_axes

from .case import SampleArea, SampleCase
from .geometry import (SurfaceLocator, check_closed_manifold, decimate_to, edge_report, implicit_surface,
                       make_polydata, orient_outward)
from .outlines import region_outline

CREDIT = ("BodyParts3D, Copyright(c) 2008 Life Science Integrated Database Center "
          "licensed by CC Attribution-Share Alike 2.1 Japan")
LICENCE_FILE = "LICENSE_BodyParts3D.txt"
MUSCLE_FILE, HIP_FILE, FEMUR_FILE = "FMA22322.stl", "FMA16586.stl", "FMA24474.stl"

#: Sizes after decimation (triangles).
MUSCLE_TRIANGLES = 10000
FEMUR_TRIANGLES = 4000
#: Guides: how many, segments each, where they lie across the muscle (fractions
#: of its width seen from the view direction) and along it (fractions of its
#: extent along the main axis).
N_GUIDES, N_SEGMENTS = 6, 22
ACROSS = (0.2, 0.8)
ALONG = (0.10, 0.86)
#: Where the belly plane (for spacing tests) cuts the guides, as a fraction of
#: their extent along the axis: past the middle, so that START-side fibres
#: shortened by the bend check still reach it.
BELLY_AT = 0.6
#: Outline settings: bone within this distance (mm) of the muscle, ring size.
START_DIST, START_POINTS, START_PART = 1.0, 36, 1.0
END_DIST, END_POINTS, END_PART = 3.0, 24, 0.13

PROCEDURE = f"""\
1. **Muscle** ({MUSCLE_FILE}, 44,402 triangles): merge coincident points, keep
   the largest connected shell (drops ~25 tiny shells), check it is closed
   and edge-manifold (it is; small holes would be filled with
   vtkFillHolesFilter). Then reduce it to about {MUSCLE_TRIANGLES:,} triangles by
   *remeshing*: its signed distance is sampled on a regular grid (step
   chosen from the surface area, about 3 mm), the zero level set extracted
   by marching cubes (vtkFlyingEdges3D) and smoothed (30 passes of
   vtkWindowedSincPolyDataFilter). Decimating the original directly
   (vtkQuadricDecimation or vtkDecimatePro) leaves 1-8 non-manifold edges
   where its sheets nearly touch; the remeshed surface is always closed and
   manifold, with well-shaped triangles, and keeps the volume to about 2 %.
   It is then checked (closed, manifold, one shell) and oriented outward
   (positive signed volume).
2. **Hip bone** ({HIP_FILE}, 9,716 triangles): merge points, kept whole at full
   resolution. **Femur** ({FEMUR_FILE}, 12,990 triangles): merge points, quadric
   decimation to {FEMUR_TRIANGLES:,} triangles. Both are closed single shells and
   are kept whole (not cropped).
3. **Frame.** Principal axes of the muscle's vertices: the first (longest)
   is the main axis, pointing from the iliac crest (START) towards the
   femur (END); the third (thinnest) is the view direction, pointing away
   from the hip bone (anteromedially, out of the iliac fossa). The view
   direction is fixed for the whole muscle; the across direction is
   view x axis.
4. **Guides.** {N_SEGMENTS + 1} stations evenly spaced along the main axis from
   {ALONG[0]:.0%} to {ALONG[1]:.0%} of the muscle's extent along it. At each station a
   fan of rays parallel to the view direction, 0.5 mm apart across, is cast
   at the muscle from in front; the longest run of rays that hit gives the
   muscle's width there. {N_GUIDES} guides sit at evenly spaced fractions
   {ACROSS[0]:.2f}-{ACROSS[1]:.2f} of that width; each guide vertex is the first hit of its
   ray (the surface facing the viewer, i.e. the top surface away from the
   bone), snapped with a closest-point query so it lies on the triangles to
   float precision. All vertices of one slice lie in one station plane.
   Why {N_SEGMENTS} segments rather than the usual 10: the muscle curves strongly
   where it wraps over the pelvic brim and the femoral head, and the
   method's top and bottom fibre layers lie on the surface only at the guide
   stations; with 10 stations (19 mm apart) about 6 % of the fibre points
   ended more than 0.5 mm outside the muscle between them, with {N_SEGMENTS}
   (about 8 mm apart) and the guides kept off the curled edges
   ({ACROSS[0]:.2f}-{ACROSS[1]:.2f}) it is under 1 %.
5. **START outline** (hip bone): the hip-bone triangles whose three
   vertices are within {START_DIST} mm of the muscle; a morphological closing
   (2 rings of triangles grown, then 2 taken off) to fill notches and an
   opening (1 ring) to trim tendrils; the largest connected patch (the iliac
   fossa under the muscle); its longest boundary loop, resampled to 256
   points and smoothed by repeated 1-2-1 averaging equivalent to a 3 mm
   Gaussian; {START_POINTS} points at equal arc length; each moved to its closest
   point on the patch grown by 3 triangle rings (so it stays on the fossa
   side of the thin iliac wing).
6. **END outline** (femur): the same on the femur, measured to the muscle's
   distal part only (the last {END_PART:.0%} along the main axis: the tendon at the
   lesser trochanter, not where the muscle slides over the femoral head),
   within {END_DIST} mm, with a closing of 1 ring and no opening (the patch is
   only a few dozen triangles of the decimated femur), 1.5 mm smoothing,
   {END_POINTS} points.
7. Nothing is random; rebuilding gives the same files:
   `python -m musclegui.samples.generate resources/samples --only iliacus`.
"""


def data_folder() -> Path:
    """Where the BodyParts3D meshes are (``MUSCLEGUI_BODYPARTS3D`` overrides)."""
    env = os.environ.get("MUSCLEGUI_BODYPARTS3D")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[2].parent / "shared" / "data" / "bodyparts3d"


def _read(path: Path) -> pv.PolyData:
    if not path.is_file():
        raise FileNotFoundError(f"{path}: BodyParts3D mesh not found (set MUSCLEGUI_BODYPARTS3D)")
    mesh = pv.read(path)
    mesh = mesh.triangulate().clean(tolerance=0.0, lines_to_points=False, polys_to_lines=False,
                                    strips_to_polys=False)
    return make_polydata(np.asarray(mesh.points, dtype=np.float64), faces_of(mesh))


def _largest_shell(mesh: pv.PolyData) -> pv.PolyData:
    big = mesh.connectivity("largest").extract_surface(algorithm=None).clean()
    return make_polydata(np.asarray(big.points, dtype=np.float64), faces_of(big))


def _close_holes(mesh: pv.PolyData, max_size: float = 20.0) -> pv.PolyData:
    """Fill small holes (perimeter up to ``max_size`` mm) if there are any."""
    if edge_report(mesh)["boundary_edges"] == 0:
        return mesh
    import vtk
    f = vtk.vtkFillHolesFilter()
    f.SetInputData(mesh)
    f.SetHoleSize(max_size)
    f.Update()
    out = pv.PolyData(f.GetOutput()).triangulate().clean()
    return make_polydata(np.asarray(out.points, dtype=np.float64), faces_of(out))


#: Marching-cubes triangles per (surface area / grid step squared), measured on
#: these meshes (windowed-sinc smoothed output); used to pick the grid step.
_MC_TRIANGLES_PER_CELL = 3.0


def _remesh(mesh: pv.PolyData, triangles: int) -> pv.PolyData:
    """Rebuild a closed surface at about ``triangles`` triangles.

    The muscle's signed distance is sampled on a regular grid whose step is
    chosen from the surface area, and its zero level set is extracted by
    marching cubes and smoothed (:func:`.geometry.implicit_surface`). Unlike
    decimating the original, which leaves a few non-manifold edges where this
    mesh's sheets nearly touch, this always gives a closed manifold surface
    with well-shaped triangles; details below the grid step (about 3 mm)
    are lost.
    """
    step = float(np.sqrt(_MC_TRIANGLES_PER_CELL * mesh.area / triangles))

    def field(X, Y, Z):
        pts = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])
        d = pv.PolyData(pts).compute_implicit_distance(mesh)["implicit_distance"]
        return np.asarray(d).reshape(X.shape)

    return implicit_surface(field, mesh.bounds, step)


def _frame(muscle: pv.PolyData, hip_contact: np.ndarray, femur: pv.PolyData):
    """Main axis (START->END) and view direction (away from the bone) from the principal axes."""
    c, axes = principal_axes(muscle.points)
    axis, view = axes[0], axes[2]
    if np.dot(axis, np.asarray(femur.center) - c) < 0:
        axis = -axis
    if np.dot(view, c - hip_contact) < 0:
        view = -view
    return c, axis, view


def _guides(muscle: pv.PolyData, c, axis, view):
    loc = SurfaceLocator(muscle)
    p = np.asarray(muscle.points)
    s = (p - c) @ axis
    lat = np.cross(view, axis)
    lat /= np.linalg.norm(lat)
    w = (p - c) @ lat
    offsets = np.arange(w.min() - 2.0, w.max() + 2.0, 0.5)
    depth = float(np.ptp((p - c) @ view)) + 50.0
    stations = s.min() + np.ptp(s) * np.linspace(ALONG[0], ALONG[1], N_SEGMENTS + 1)
    rows = []
    for st in stations:
        base = c + st * axis + depth * view
        hits = np.array([loc.first_hit(base + o * lat, -view, 2 * depth)[0] is not None for o in offsets])
        # Longest run of consecutive hits: the muscle's width at this station.
        edges = np.flatnonzero(np.diff(np.r_[0, hits.astype(int), 0]))
        runs = edges.reshape(-1, 2)
        lo, hi = runs[np.argmax(runs[:, 1] - runs[:, 0])]
        w_lo, w_hi = offsets[lo], offsets[hi - 1]
        across = w_lo + (w_hi - w_lo) * np.linspace(ACROSS[0], ACROSS[1], N_GUIDES)
        pts = []
        for o in across:
            hit, _ = loc.first_hit(base + o * lat, -view, 2 * depth)
            pts.append(hit)
        rows.append(loc.project(np.array(pts)))
    return [np.array([row[i] for row in rows]) for i in range(N_GUIDES)], stations


def make_iliacus_case() -> SampleCase:
    """Build the iliacus sample from the BodyParts3D meshes (see :data:`PROCEDURE`)."""
    src = data_folder()
    muscle = _close_holes(_largest_shell(_read(src / MUSCLE_FILE)))
    check_closed_manifold(orient_outward(muscle), "iliacus (cleaned)")
    muscle = _remesh(orient_outward(muscle), MUSCLE_TRIANGLES)
    check_closed_manifold(muscle, "iliacus (remeshed)")
    hip = orient_outward(_read(src / HIP_FILE))
    femur = orient_outward(decimate_to(_read(src / FEMUR_FILE), FEMUR_TRIANGLES))

    _, hip_patch = region_outline(hip, muscle, START_DIST, START_POINTS)
    c, axis, view = _frame(muscle, np.asarray(hip_patch.points).mean(axis=0), femur)
    guides, stations = _guides(muscle, c, axis, view)

    # Parts of the muscle measured against each bone: the proximal START_PART
    # and the distal END_PART along the main axis.
    mp = np.asarray(muscle.points)
    s = (mp - c) @ axis
    tri = faces_of(muscle)
    if START_PART < 1.0:
        cut = s.min() + START_PART * np.ptp(s)
        proximal = make_polydata(mp, tri[(s[tri] <= cut).all(axis=1)]).clean()
        start_ring, _ = region_outline(hip, proximal, START_DIST, START_POINTS)
    else:
        start_ring, _ = region_outline(hip, muscle, START_DIST, START_POINTS)
    cut = s.max() - END_PART * np.ptp(s)
    distal = make_polydata(mp, tri[(s[tri] >= cut).all(axis=1)]).clean()
    end_ring, _ = region_outline(femur, distal, END_DIST, END_POINTS, smooth_mm=1.5, close_rings=1,
                                 open_rings=0)

    mid = c + (stations[0] + BELLY_AT * (stations[-1] - stations[0])) * axis
    return SampleCase(
        name="iliacus",
        description=("Right iliacus from BodyParts3D (FMA22322), cleaned and decimated to about "
                     f"{MUSCLE_TRIANGLES:,} triangles, with the right hip bone (FMA16586, START: iliac fossa) and "
                     f"the right femur (FMA24474, END: lesser trochanter). {N_GUIDES} guides of {N_SEGMENTS} "
                     "segments placed by the scripted procedure in README.md. Sharp pennation at the pelvis."),
        muscle=muscle, guides=guides,
        start=[SampleArea(hip, start_ring, note="START: hip bone (FMA16586), the iliac fossa region within "
                                                 f"{START_DIST} mm of the muscle")],
        end=[SampleArea(femur, end_ring, note="END: femur (FMA24474), the lesser-trochanter region within "
                                              f"{END_DIST} mm of the muscle's distal {END_PART:.0%}")],
        belly_plane=(mid, axis),
        top_direction=view,
        extra={"source": {"muscle": MUSCLE_FILE, "start_bone": HIP_FILE, "end_bone": FEMUR_FILE,
                          "dataset": "BodyParts3D", "licence": "CC BY-SA 2.1 Japan", "credit": CREDIT},
               "frame": {"centroid": c.tolist(), "main_axis": axis.tolist(), "view_direction": view.tolist()},
               "expect_shortening": True},
    )


def after_write(folder: str | Path) -> None:
    """Put the licence and a README with the credit line and procedure next to the files."""
    folder = Path(folder)
    shutil.copyfile(data_folder() / LICENCE_FILE, folder / LICENCE_FILE)
    (folder / "README.md").write_text(f"""\
# iliacus: a real sample from BodyParts3D

Right iliacus with the right hip bone and femur, in the case-folder layout
(`m0.vtk` muscle, `f0..f{N_GUIDES - 1}.vtk` guides, `ab0/ao0` hip bone and iliac-fossa outline
(START), `bb0/bo0` femur and lesser-trochanter outline (END), `sample.json`
metadata). Millimetres, in the BodyParts3D body frame (z up).

## Licence and credit

The meshes in this folder are derived from BodyParts3D ({MUSCLE_FILE}, {HIP_FILE},
{FEMUR_FILE}) and keep its licence, Creative Commons Attribution-ShareAlike 2.1
Japan ({LICENCE_FILE}, copied here):

> {CREDIT}

This applies to the data files here only; musclegui's code is not affected.

## How it was made

Generated by `musclegui/samples/iliacus.py`:

{PROCEDURE}""")
