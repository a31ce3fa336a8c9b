"""Attachment outlines: rings on a bone around where the muscle touches it."""

from __future__ import annotations

import numpy as np
import pyvista as pv
from scipy.spatial import ConvexHull

from musclegui.core.mesh.meshdata import edge_keys, faces_of, group_keys
from musclegui.core.mesh.planefit import principal_axes
from musclegui.core.mesh.polyline import resample

from .geometry import SurfaceLocator, make_polydata, smooth_closed


def distance_to(surface: pv.PolyData, points: np.ndarray) -> np.ndarray:
    """Unsigned distance of each point to a closed surface."""
    probe = pv.PolyData(np.asarray(points, dtype=np.float64))
    return np.abs(np.asarray(probe.compute_implicit_distance(surface)["implicit_distance"]))


def contact_patches(muscle: pv.PolyData, bone: pv.PolyData, tol: float) -> list[np.ndarray]:
    """Muscle vertices within ``tol`` of the bone, grouped into connected patches.

    Returns the patches' points, largest patch first.
    """
    pts = np.asarray(muscle.points, dtype=np.float64)
    near = distance_to(bone, pts) <= tol
    tri = faces_of(muscle)
    keep = near[tri].all(axis=1)
    if not keep.any():
        raise RuntimeError("the muscle does not touch the bone")
    sub = make_polydata(pts, tri[keep]).clean()
    labelled = sub.connectivity("all")
    ids = np.asarray(labelled.point_data["RegionId"])
    lp = np.asarray(labelled.points)
    patches = [lp[ids == r] for r in np.unique(ids)]
    return sorted(patches, key=len, reverse=True)


def hull_outline(bone: pv.PolyData, points: np.ndarray, margin: float, n: int,
                 normal=None) -> np.ndarray:
    """A convex ring around a (near-planar) contact patch, put onto the bone.

    The patch points are flattened onto their best-fit plane (or the plane of
    ``normal``), their convex hull is grown by ``margin`` (Minkowski sum with a
    disc), resampled to ``n`` points at equal arc length, and every point is
    then moved to its closest point on the bone.
    """
    p = np.asarray(points, dtype=np.float64)
    c, axes = principal_axes(p)
    if normal is None:
        normal = axes[2]
    nrm = np.asarray(normal, dtype=np.float64)
    nrm = nrm / np.linalg.norm(nrm)
    u = np.cross(nrm, [1.0, 0.0, 0.0] if abs(nrm[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(nrm, u)
    q = np.column_stack([(p - c) @ u, (p - c) @ v])
    ang = np.linspace(0.0, 2 * np.pi, 48, endpoint=False)
    disc = margin * np.column_stack([np.cos(ang), np.sin(ang)])
    grown = (q[:, None, :] + disc[None, :, :]).reshape(-1, 2)
    hull = ConvexHull(grown)
    ring2 = grown[hull.vertices]
    ring3 = c + ring2[:, :1] * u + ring2[:, 1:] * v
    ring = resample(ring3, n, closed=True)
    return SurfaceLocator(bone).project(ring)


def _boundary_loops(patch: pv.PolyData) -> list[np.ndarray]:
    """Ordered vertex loops (indices into ``patch.points``) of a patch's boundary."""
    tri = faces_of(patch)
    e, key = edge_keys(tri, max(patch.n_points, 1))
    # One int64 key per edge: np.unique over rows (axis=0) is ~50x slower (benchmarks/meshdata.py).
    _, inv, counts = group_keys(key)
    # Boundary edges keep the direction they have in their one triangle, so
    # that following "next" walks each loop once, consistently.
    bnd = e[counts[inv.ravel()] == 1]
    nxt = {}
    for a, b in bnd:
        nxt.setdefault(int(a), []).append(int(b))
    loops, seen = [], set()
    for start in sorted(nxt):
        if start in seen:
            continue
        loop, cur = [], start
        while cur not in seen:
            seen.add(cur)
            loop.append(cur)
            cur = nxt[cur][0]
        loops.append(np.array(loop))
    return loops


def _grow(tri: np.ndarray, sel: np.ndarray, n_points: int) -> np.ndarray:
    """Triangles sharing a vertex with the selection (one ring of dilation)."""
    touched = np.zeros(n_points, dtype=bool)
    touched[tri[sel].ravel()] = True
    return touched[tri].any(axis=1)


def _shrink(tri: np.ndarray, sel: np.ndarray, n_points: int) -> np.ndarray:
    """Selected triangles not sharing a vertex with an unselected one (one ring of erosion)."""
    return ~_grow(tri, ~sel, n_points)


def region_outline(bone: pv.PolyData, muscle: pv.PolyData, dist: float, n: int,
                   smooth_mm: float = 3.0, close_rings: int = 2, open_rings: int = 1,
                   select=None) -> tuple[np.ndarray, pv.PolyData]:
    """Outline of the bone region lying within ``dist`` of the muscle.

    Procedure (repeatable, no randomness):

    1. bone triangles whose three vertices are within ``dist`` of the muscle;
    2. a morphological closing (``close_rings`` rings of triangles grown,
       then as many taken off) fills notches and pinholes, and an opening
       (``open_rings`` off, then back on) trims one-triangle tendrils;
    3. the connected patches of that; the largest is kept (or the one
       ``select`` picks from the list of patches, largest first);
    4. the longest boundary loop of that patch (holes inside are ignored);
    5. the loop resampled to 256 points at equal arc length and smoothed by
       repeated 1-2-1 averaging, as many passes as make a Gaussian of
       ``smooth_mm`` (about 2 (sigma / spacing)^2), which irons out the
       staircase of mesh edges but hardly shrinks the ring; then ``n``
       points at equal arc length;
    6. each point moved to its closest point on the patch grown by a few
       rings of triangles, which is part of the bone. Projecting onto that
       neighbourhood rather than the whole bone keeps points on the touched
       face of a thin bone.

    Returns
    -------
    ring : (n, 3) ndarray
    patch : pyvista.PolyData
        The selected bone region (for inspection).
    """
    bpts = np.asarray(bone.points, dtype=np.float64)
    tri = faces_of(bone)
    npts = len(bpts)
    d = distance_to(muscle, bpts)
    sel = (d[tri] <= dist).all(axis=1)
    if not sel.any():
        raise RuntimeError("no bone triangle is within reach of the muscle")
    for _ in range(close_rings):
        sel = _grow(tri, sel, npts)
    for _ in range(close_rings):
        sel = _shrink(tri, sel, npts)
    closed = sel
    for _ in range(open_rings):
        sel = _shrink(tri, sel, npts)
    for _ in range(open_rings):
        sel = _grow(tri, sel, npts) & closed
    if not sel.any():
        raise RuntimeError("the bone region near the muscle vanished when cleaned up")
    sub = make_polydata(bpts, tri[sel]).clean()
    labelled = sub.connectivity("all")
    cell_ids = np.asarray(labelled.cell_data["RegionId"])
    regions = sorted(np.unique(cell_ids), key=lambda r: (-np.sum(cell_ids == r), r))
    patches = []
    for r in regions:
        part = labelled.extract_cells(np.flatnonzero(cell_ids == r)).extract_surface(algorithm=None)
        patches.append(make_polydata(np.asarray(part.points, dtype=np.float64), faces_of(part.triangulate())))
    patch = patches[0] if select is None else select(patches)
    loops = _boundary_loops(patch)
    ppts = np.asarray(patch.points)
    loop = max(loops, key=lambda l: np.linalg.norm(np.diff(ppts[np.r_[l, l[:1]]], axis=0), axis=1).sum())
    dense = resample(ppts[loop], 256, closed=True)
    spacing = np.linalg.norm(dense - np.roll(dense, 1, axis=0), axis=1).mean()
    passes = max(1, int(round(2.0 * (smooth_mm / spacing) ** 2)))
    ring = resample(smooth_closed(dense, passes), n, closed=True)
    # Grow the patch by a few triangle rings so smoothed points near its edge
    # still find their own face.
    hood = sel.copy()
    for _ in range(3):
        hood = _grow(tri, hood, npts)
    ring = SurfaceLocator(make_polydata(bpts, tri[hood]).clean()).project(ring)
    return ring, patch
