"""Mesh building blocks for the sample muscles: boxes, implicit shapes, projection.

Everything here is deterministic and works in float64, so that points
projected onto a mesh stay on it to within float precision after a round
trip through a (binary, double) legacy VTK file.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
import pyvista as pv

import vtk
from vtk.util import numpy_support as nps

from musclegui.core.mesh.closest import closest_points
from musclegui.core.mesh.isosurface import contour, sinc_smooth
from musclegui.core.mesh.meshdata import edge_keys, face_normals, faces_of, signed_volume, triangle_areas


# --------------------------------------------------------------------------
# small mesh utilities
# --------------------------------------------------------------------------

def make_polydata(points: np.ndarray, triangles: np.ndarray) -> pv.PolyData:
    """A float64 triangle PolyData from points and (T, 3) indices."""
    tri = np.asarray(triangles, dtype=np.int64)
    faces = np.column_stack([np.full(len(tri), 3, dtype=np.int64), tri]).ravel()
    return pv.PolyData(np.asarray(points, dtype=np.float64), faces=faces)


def polyline(points: np.ndarray, closed: bool = False) -> pv.PolyData:
    """One polyline through ``points`` (no repeated point when ``closed``).

    A closed ring is stored as an open polyline over its points, so the
    first point is never repeated; readers treat the outline as a ring.
    """
    pts = np.asarray(points, dtype=np.float64)
    n = len(pts)
    ids = list(range(n)) + ([0] if closed else [])
    return pv.PolyData(pts, lines=np.array([len(ids)] + ids, dtype=np.int64))


def orient_outward(poly: pv.PolyData) -> pv.PolyData:
    """Make the triangle winding consistent and outward (positive volume)."""
    f = vtk.vtkPolyDataNormals()
    f.SetInputData(poly)
    f.ConsistencyOn()
    f.AutoOrientNormalsOn()
    f.SplittingOff()
    f.ComputePointNormalsOff()
    f.ComputeCellNormalsOff()
    f.Update()
    out = pv.PolyData(f.GetOutput())
    pts = np.asarray(out.points, dtype=np.float64)
    tri = faces_of(out)
    if signed_volume(pts, tri) < 0:
        tri = tri[:, ::-1]
    return make_polydata(pts, tri)


def edge_report(poly: pv.PolyData) -> dict:
    """Topology figures of a triangle surface (boundary/non-manifold edges, shells...)."""
    tri = faces_of(poly)
    n = max(poly.n_points, 1)
    e, key = edge_keys(tri, n)
    # One int64 key per edge: np.unique over rows (axis=0) is ~50x slower (benchmarks/meshdata.py).
    _, counts = np.unique(key, return_counts=True)
    _, dcounts = np.unique(e[:, 0].astype(np.int64) * n + e[:, 1], return_counts=True)
    labelled = poly.connectivity("all")
    return {
        "triangles": int(len(tri)),
        "boundary_edges": int(np.sum(counts == 1)),
        "nonmanifold_edges": int(np.sum(counts > 2)),
        "misoriented_edges": int(np.sum(dcounts > 1)),
        "shells": int(np.unique(labelled.cell_data["RegionId"]).size),
        "euler": int(poly.n_points - len(counts) + len(tri)),
        "volume": signed_volume(np.asarray(poly.points), tri),
    }


def check_closed_manifold(poly: pv.PolyData, what: str) -> dict:
    """Raise if a generated surface is not one closed, manifold, outward shell."""
    rep = edge_report(poly)
    bad = (rep["boundary_edges"] or rep["nonmanifold_edges"] or rep["misoriented_edges"]
           or rep["shells"] != 1 or rep["volume"] <= 0)
    if bad:
        raise RuntimeError(f"{what}: generated surface is not a closed manifold shell: {rep}")
    return rep


# --------------------------------------------------------------------------
# boxes
# --------------------------------------------------------------------------

def grid_box(bounds, counts) -> pv.PolyData:
    """A closed box surface with each face cut into a regular triangle grid.

    Parameters
    ----------
    bounds : sequence of 6 floats
        ``(xmin, xmax, ymin, ymax, zmin, zmax)``.
    counts : sequence of 3 ints
        Grid cells along x, y and z (each face gets 2 triangles per cell).

    Returns
    -------
    pyvista.PolyData
        ``4 * (nx*ny + ny*nz + nz*nx)`` triangles, outward winding.
    """
    lo = np.array(bounds[0::2], dtype=np.float64)
    hi = np.array(bounds[1::2], dtype=np.float64)
    n = [max(1, int(c)) for c in counts]
    axes = [np.linspace(lo[k], hi[k], n[k] + 1) for k in range(3)]
    pts, tris = [], []
    offset = 0
    for k in range(3):
        a, b = (k + 1) % 3, (k + 2) % 3  # e_a x e_b = e_k
        ga, gb = np.meshgrid(axes[a], axes[b], indexing="ij")
        for value, sign in ((lo[k], -1), (hi[k], +1)):
            p = np.zeros(ga.shape + (3,))
            p[..., a], p[..., b], p[..., k] = ga, gb, value
            na, nb = n[a], n[b]
            idx = np.arange((na + 1) * (nb + 1)).reshape(na + 1, nb + 1) + offset
            p00, p10 = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel()
            p01, p11 = idx[:-1, 1:].ravel(), idx[1:, 1:].ravel()
            t = np.concatenate([np.column_stack([p00, p10, p11]), np.column_stack([p00, p11, p01])])
            if sign < 0:
                t = t[:, ::-1]
            pts.append(p.reshape(-1, 3))
            tris.append(t)
            offset += p.shape[0] * p.shape[1]
    pts = np.concatenate(pts)
    tris = np.concatenate(tris)
    # Face grids share their border points exactly (same linspace values): merge them.
    uniq, inverse = np.unique(pts, axis=0, return_inverse=True)
    return make_polydata(uniq, inverse.reshape(-1)[tris])


def box_counts_for(size, triangles: int) -> tuple[int, int, int]:
    """Grid counts that give a box of ``size`` about ``triangles`` triangles, cells near-square."""
    size = np.asarray(size, dtype=np.float64)
    area = size[0] * size[1] + size[1] * size[2] + size[2] * size[0]
    h0 = np.sqrt(4.0 * area / max(triangles, 12))
    best = None
    for h in h0 * np.linspace(0.7, 1.4, 141):
        c = np.maximum(1, np.rint(size / h)).astype(int)
        t = 4 * (c[0] * c[1] + c[1] * c[2] + c[2] * c[0])
        err = abs(t - triangles)
        if best is None or err < best[0]:
            best = (err, tuple(int(v) for v in c))
    return best[1]


def bone_box(bounds, spacing: float = 2.5) -> pv.PolyData:
    """A box-shaped bone with faces meshed at about ``spacing`` mm."""
    size = np.array(bounds[1::2], dtype=float) - np.array(bounds[0::2], dtype=float)
    counts = np.maximum(1, np.rint(size / spacing)).astype(int)
    return grid_box(bounds, counts)


def oriented_box(origin, axes, local_bounds, spacing: float = 2.5) -> pv.PolyData:
    """A box bone in its own frame: ``world = origin + local @ axes``.

    ``axes`` holds the frame's unit vectors as rows (right-handed, so the
    winding stays outward); ``local_bounds`` are the box's bounds in that frame.
    """
    axes = np.asarray(axes, dtype=np.float64)
    if np.linalg.det(axes) <= 0:
        raise ValueError("oriented_box needs a right-handed frame")
    local = bone_box(local_bounds, spacing)
    pts = np.asarray(local.points) @ axes + np.asarray(origin, dtype=np.float64)
    return make_polydata(pts, faces_of(local))


# --------------------------------------------------------------------------
# implicit shapes (signed-distance-like fields, negative inside)
# --------------------------------------------------------------------------

#: Fraction of a cell by which the sampling grid is shifted (see implicit_surface).
_GRID_PHASE = (0.3141, 0.4271, 0.3719)

Field = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]


def rounded_box_2d(u: np.ndarray, v: np.ndarray, hu, hv, r) -> np.ndarray:
    """Signed distance to a rounded rectangle of half sizes ``hu``, ``hv`` and corner radius ``r``."""
    r = np.minimum(r, np.minimum(hu, hv))
    qu = np.abs(u) - (hu - r)
    qv = np.abs(v) - (hv - r)
    outside = np.hypot(np.maximum(qu, 0.0), np.maximum(qv, 0.0))
    inside = np.minimum(np.maximum(qu, qv), 0.0)
    return outside + inside - r


def smooth_union(a: np.ndarray, b: np.ndarray, k: float) -> np.ndarray:
    """Polynomial smooth minimum: a union whose crease is filleted over ``k`` mm."""
    h = np.clip(0.5 + 0.5 * (b - a) / k, 0.0, 1.0)
    return b + (a - b) * h - k * h * (1.0 - h)


def smooth_intersection(a: np.ndarray, b: np.ndarray, k: float) -> np.ndarray:
    """Smooth maximum (intersection with a filleted edge of about ``k`` mm)."""
    return -smooth_union(-a, -b, k)


def implicit_surface(field: Field, bounds, spacing: float, smooth_iterations: int = 30,
                     target_triangles: int | None = None) -> pv.PolyData:
    """Extract the zero level set of ``field`` as a closed, outward triangle surface.

    Parameters
    ----------
    field : callable
        ``field(x, y, z)`` on broadcast arrays, negative inside the shape.
    bounds : sequence of 6 floats
        Box that holds the shape; a margin of two cells is added so the surface
        never touches the grid's border (which would leave it open).
    spacing : float
        Grid step in mm; it sets the triangle size.
    smooth_iterations : int
        Windowed-sinc smoothing passes that even out marching-cubes slivers
        without shrinking the shape. 0 turns it off.
    target_triangles : int or None
        When given, ``spacing`` is only the first guess: the grid step is
        rescaled (a few deterministic trials) to come near this triangle
        count. Changing the grid keeps the well-shaped marching-cubes
        triangles, which decimating would not.
    """
    if target_triangles is None:
        return _level_set(field, bounds, spacing, smooth_iterations)
    best = None
    h = spacing
    for _ in range(4):
        poly = _level_set(field, bounds, h, smooth_iterations)
        if best is None or abs(poly.n_cells - target_triangles) < abs(best.n_cells - target_triangles):
            best = poly
        if abs(poly.n_cells - target_triangles) < 0.03 * target_triangles:
            break
        # Triangle count goes with the surface area over the cell area.
        h *= np.sqrt(poly.n_cells / target_triangles)
    return best


def _level_set(field: Field, bounds, spacing: float, smooth_iterations: int) -> pv.PolyData:
    # The odd phase keeps grid points off the round coordinates that flat
    # faces sit on (x=0, ...): a field value of exactly 0 at a grid point
    # makes marching cubes emit degenerate triangles.
    lo = np.array(bounds[0::2], dtype=np.float64) - (2 + np.array(_GRID_PHASE)) * spacing
    hi = np.array(bounds[1::2], dtype=np.float64) + 2 * spacing
    dims = np.ceil((hi - lo) / spacing).astype(int) + 1
    xs, ys, zs = (lo[k] + spacing * np.arange(dims[k]) for k in range(3))
    X, Y, Z = np.meshgrid(xs, ys, zs, indexing="ij")
    values = np.asarray(field(X, Y, Z), dtype=np.float64)
    img = vtk.vtkImageData()
    img.SetDimensions(*[int(d) for d in dims])
    img.SetOrigin(*lo)
    img.SetSpacing(spacing, spacing, spacing)
    # vtkImageData is x-fastest: Fortran order of the (x, y, z) array.
    arr = nps.numpy_to_vtk(values.ravel(order="F"), deep=True)
    arr.SetName("f")
    img.GetPointData().SetScalars(arr)
    clean = vtk.vtkCleanPolyData()
    clean.SetInputData(contour(img, 0.0))
    clean.PointMergingOn()
    clean.SetTolerance(0.0)
    clean.Update()
    surf = clean.GetOutput()
    if smooth_iterations:
        surf = sinc_smooth(surf, smooth_iterations, 0.1)
    poly = pv.PolyData(surf)
    return orient_outward(drop_degenerate(make_polydata(np.asarray(poly.points, dtype=np.float64),
                                                        faces_of(poly))))


def flatten_beyond(poly: pv.PolyData, origin, normal) -> pv.PolyData:
    """Project every vertex beyond a plane onto it (the plane's normal points out).

    Shapes are built reaching slightly past the plane where a bone is, so
    that after smoothing this gives a flat end face that exactly touches the
    bone's face. The part beyond the plane must be a graph over the plane (an
    end cap), so that projecting it folds no triangle.
    """
    p = np.array(poly.points, dtype=np.float64)
    n = np.asarray(normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    d = (p - np.asarray(origin, dtype=np.float64)) @ n
    p[d > 0] -= d[d > 0, None] * n
    return make_polydata(p, faces_of(poly))


def drop_degenerate(poly: pv.PolyData, min_area: float = 1e-10) -> pv.PolyData:
    """Remove zero-area triangles (they carry no surface and confuse ray tests)."""
    pts = np.asarray(poly.points, dtype=np.float64)
    tri = faces_of(poly)
    area = triangle_areas(pts, tri)
    keep = area > min_area
    if keep.all():
        return poly
    used = np.unique(tri[keep])
    remap = -np.ones(len(pts), dtype=np.int64)
    remap[used] = np.arange(len(used))
    return make_polydata(pts[used], remap[tri[keep]])


def decimate_to(poly: pv.PolyData, triangles: int) -> pv.PolyData:
    """Decimate a closed surface to about ``triangles`` triangles, keeping it closed.

    Quadric decimation gives the best-shaped triangles; if it breaks the
    topology (it may, rarely) the topology-preserving ``decimate_pro`` is used.
    """
    if poly.n_cells <= triangles:
        return poly
    reduction = 1.0 - triangles / poly.n_cells
    dec = vtk.vtkQuadricDecimation()
    dec.SetInputData(poly)
    dec.SetTargetReduction(reduction)
    dec.VolumePreservationOn()
    dec.Update()
    out = pv.PolyData(dec.GetOutput())
    out = orient_outward(drop_degenerate(make_polydata(np.asarray(out.points, dtype=np.float64), faces_of(out))))
    rep = edge_report(out)
    if rep["boundary_edges"] or rep["nonmanifold_edges"] or rep["shells"] != 1:
        out = pv.PolyData(poly).decimate_pro(reduction, preserve_topology=True, boundary_vertex_deletion=False)
        out = orient_outward(make_polydata(np.asarray(out.points, dtype=np.float64), faces_of(out)))
    return out


# --------------------------------------------------------------------------
# projection and ray casting
# --------------------------------------------------------------------------

class SurfaceLocator:
    """Closest-point and ray queries on one triangle mesh (vtkCellLocator)."""

    def __init__(self, poly: pv.PolyData):
        self.poly = poly
        self.locator = vtk.vtkCellLocator()
        self.locator.SetDataSet(poly)
        self.locator.BuildLocator()
        pts = np.asarray(poly.points, dtype=np.float64)
        tri = faces_of(poly)
        self.cell_normals = face_normals(pts, tri)

    def closest(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Closest surface points, their cell ids and distances to the query points."""
        return closest_points(self.locator, points)

    def project(self, points: np.ndarray, passes: int = 2) -> np.ndarray:
        """Points moved onto the surface (closest point, repeated to settle rounding)."""
        out = np.asarray(points, dtype=np.float64)
        for _ in range(passes):
            out, _, _ = self.closest(out)
        return out

    def first_hit(self, origin, direction, length: float = 1e4):
        """First intersection of a ray with the surface: (point, cell) or (None, -1)."""
        o = np.asarray(origin, dtype=np.float64)
        d = np.asarray(direction, dtype=np.float64)
        d = d / np.linalg.norm(d)
        p1 = o + d * length
        t, x, pc = vtk.reference(0.0), [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
        sub, cid = vtk.reference(0), vtk.reference(0)
        hit = self.locator.IntersectWithLine(o.tolist(), p1.tolist(), 1e-9, t, x, pc, sub, cid)
        if not hit:
            return None, -1
        return np.array(x, dtype=np.float64), int(cid)

    def drop(self, points: np.ndarray, direction, back: float = 500.0) -> np.ndarray:
        """Put points onto the surface by casting rays along ``direction``.

        Each ray starts ``back`` mm behind its point (against ``direction``),
        so the first hit is the surface facing the viewer: the *top* surface
        seen from that side. The hit is then snapped with a closest-point query.

        Raises
        ------
        RuntimeError
            If a ray misses the mesh.
        """
        d = np.asarray(direction, dtype=np.float64)
        d = d / np.linalg.norm(d)
        out = np.empty((len(points), 3))
        for i, p in enumerate(np.asarray(points, dtype=np.float64)):
            hit, _ = self.first_hit(p - back * d, d, 2 * back)
            if hit is None:
                raise RuntimeError(f"ray through {p} along {d} misses the surface")
            out[i] = hit
        return self.project(out)


# --------------------------------------------------------------------------
# curves
# --------------------------------------------------------------------------

def smooth_closed(points: np.ndarray, passes: int) -> np.ndarray:
    """Laplacian smoothing of a closed polygon (``passes`` rounds of 1-2-1 averaging)."""
    p = np.asarray(points, dtype=np.float64)
    for _ in range(passes):
        p = 0.25 * np.roll(p, 1, axis=0) + 0.5 * p + 0.25 * np.roll(p, -1, axis=0)
    return p


def smoothstep(x: np.ndarray, a: float, b: float) -> np.ndarray:
    """C1 ramp from 0 at ``a`` to 1 at ``b``."""
    t = np.clip((np.asarray(x, dtype=np.float64) - a) / (b - a), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


# --------------------------------------------------------------------------
# parametric bones
# --------------------------------------------------------------------------

def bone_cylinder(centre, axis, radius: float, length: float, around: int = 60,
                  along: int = 30) -> pv.PolyData:
    """A closed, capped cylinder bone (a long-bone shaft).

    Parameters
    ----------
    centre : (3,) array
        Middle of the axis.
    axis : (3,) array
        Axis direction (normalised here).
    radius, length : float
        In mm.
    around, along : int
        Facets around the axis and rings of quads along it. The side has
        ``2 * around * along`` triangles and each cap a fan of ``around``.

    Returns
    -------
    pyvista.PolyData
        Outward-wound triangles. Its vertices lie on the exact cylinder, its
        facets up to ``radius * (1 - cos(pi / around))`` inside it.
    """
    c = np.asarray(centre, dtype=np.float64)
    a = np.asarray(axis, dtype=np.float64)
    a = a / np.linalg.norm(a)
    u = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(a, u)
    ang = 2.0 * np.pi * np.arange(around) / around
    ring = radius * (np.cos(ang)[:, None] * u + np.sin(ang)[:, None] * v)
    ts = np.linspace(-0.5 * length, 0.5 * length, along + 1)
    pts = (c + ts[:, None, None] * a + ring[None, :, :]).reshape(-1, 3)
    idx = np.arange((along + 1) * around).reshape(along + 1, around)
    nxt = np.roll(idx, -1, axis=1)
    p00, p01 = idx[:-1].ravel(), nxt[:-1].ravel()
    p10, p11 = idx[1:].ravel(), nxt[1:].ravel()
    side = np.concatenate([np.column_stack([p00, p01, p11]), np.column_stack([p00, p11, p10])])
    bottom, top = len(pts), len(pts) + 1
    caps = np.concatenate([np.column_stack([np.full(around, bottom), idx[0, 1:].tolist() + [idx[0, 0]], idx[0]]),
                           np.column_stack([np.full(around, top), idx[-1], nxt[-1]])])
    pts = np.vstack([pts, c - 0.5 * length * a, c + 0.5 * length * a])
    return orient_outward(make_polydata(pts, np.concatenate([side, caps])))


def thick_sheet(inner: np.ndarray, outer: np.ndarray) -> pv.PolyData:
    """A closed plate between two grids of points with the same layout (a shell of bone).

    Parameters
    ----------
    inner, outer : (nu+1, nv+1, 3) arrays
        The plate's two faces; point ``[i, j]`` of one lies across the
        thickness from point ``[i, j]`` of the other.

    Returns
    -------
    pyvista.PolyData
        The two faces as triangle grids, joined along their borders by one
        strip of quads; outward winding.
    """
    inner = np.asarray(inner, dtype=np.float64)
    outer = np.asarray(outer, dtype=np.float64)
    nu, nv = inner.shape[0] - 1, inner.shape[1] - 1
    n = (nu + 1) * (nv + 1)
    idx = np.arange(n).reshape(nu + 1, nv + 1)
    p00, p10 = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel()
    p01, p11 = idx[:-1, 1:].ravel(), idx[1:, 1:].ravel()
    face = np.concatenate([np.column_stack([p00, p10, p11]), np.column_stack([p00, p11, p01])])
    border = np.concatenate([idx[:, 0], idx[-1, 1:], idx[-2::-1, -1], idx[0, -2:0:-1]])
    a, b = border, np.roll(border, -1)
    # The face grid runs round its border a -> b, so the rim runs b -> a.
    rim = np.concatenate([np.column_stack([b, a, a + n]), np.column_stack([b, a + n, b + n])])
    tri = np.concatenate([face, face[:, ::-1] + n, rim])
    poly = make_polydata(np.vstack([inner.reshape(-1, 3), outer.reshape(-1, 3)]), tri)
    # Consistent as built; outward or inside out depending on the grids' handedness.
    return orient_outward(poly)
