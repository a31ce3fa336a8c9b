"""Geometry services over one muscle mesh, built once and reused across runs.

The ray caster and the inside test are what stages 4 (sampling) and the
tests need. Building the locator is the only costly part, so
:func:`mesh_query` keeps one :class:`MeshQuery` per mesh content in the
caller's :class:`~musclegui.core.cache.EngineCache`; the GUI's live mode
re-runs the decomposition many times on the same mesh.
"""

from __future__ import annotations

import threading

import numpy as np
import pyvista as pv
import vtk
from vtk.util.numpy_support import numpy_to_vtk, vtk_to_numpy

from .cache import EngineCache, mesh_key
from .meshdata import faces_of
from .meshdata import faces_of as triangles  # noqa: F401  (tests import it from here)


def zorder(unit: np.ndarray) -> np.ndarray:
    """Indices that sort points of the unit cube [0, 1]^3 along a Z-order (Morton) curve.

    Neighbours along the curve are neighbours in space: used to lay out
    triangles for stratified sampling and to pair fibre ends with points.
    """
    q = np.clip((np.asarray(unit, dtype=float) * 1023).astype(np.int64), 0, 1023).astype(np.uint64)
    code = np.zeros(len(q), dtype=np.uint64)
    for bit in range(10):
        for axis in range(3):
            code |= ((q[:, axis] >> np.uint64(bit)) & np.uint64(1)) << np.uint64(3 * bit + axis)
    return np.argsort(code, kind="stable")


#: Direction of :meth:`MeshQuery.contains`'s test rays: fixed and oblique, clear of the edges of
#: axis-aligned models. Other casts of many parallel lines use it too, to share its triangle bins.
INSIDE_DIRECTION = np.array([0.3141, 0.5926, 0.7412]) / np.linalg.norm([0.3141, 0.5926, 0.7412])
INSIDE_DIRECTION.flags.writeable = False


#: Cell size of the bins of :meth:`MeshQuery._parallel_candidates`, in median triangle widths.
#: One width puts a triangle in about three cells (half a width: seven), which halves the build;
#: the bounding-box filter drops the extra candidates before the exact tests, so lookups cost
#: little more (benchmarks/quality.py: 3 ms less per quality check on the samples).
BIN_SIZE = 1.0
#: A new direction gets its triangle bins (kept with the query) only for at least this many parallel
#: lines; fewer ask the locator. A slice normal changes with every drag, and the split search casts
#: a split slice's moved fibres along one (SS - 1 rays): bins for it would cost milliseconds and a
#: megabyte per run, kept with the cached query.
PARALLEL_BUILD_MIN = 1024
#: Up to this many points, :meth:`MeshQuery.signed_distance` asks the cell locator point by point.
FEW_DISTANCES = 500


class MeshQuery:
    """Ray casting and inside tests against a closed triangle surface.

    Candidate triangles along each ray come from a VTK cell locator
    (``vtkStaticCellLocator.FindCellsAlongLine``); the exact ray-triangle
    tests then run for all rays at once in numpy. We do not use the
    locator's own ``IntersectWithLine``: on meshes like a subdivided box it
    misses hits where a ray passes exactly through a shared edge, which
    breaks the inside/outside parity for guides snapped onto the surface.
    Every hit carries the sign of its triangle's outward normal, so entries
    and exits are known without counting parity.

    Parameters
    ----------
    mesh : pyvista.PolyData
        Closed triangle surface.
    """

    def __init__(self, mesh: pv.PolyData):
        # Our own copy: the query outlives the call (it is cached by content), and
        # an edit of the caller's mesh must not reach the locator built on it.
        mesh = mesh.triangulate() if not mesh.is_all_triangles else mesh.copy(deep=True)
        self.mesh = mesh
        self.points = np.array(mesh.points, dtype=float)
        self.points.flags.writeable = False
        self.faces = faces_of(mesh)
        bounds = np.asarray(mesh.bounds, dtype=float).reshape(3, 2)
        self.diagonal = float(np.linalg.norm(bounds[:, 1] - bounds[:, 0]))
        self.center = bounds.mean(axis=1)
        corners = self.points[self.faces]
        self._a = corners[:, 0]
        self._e1 = corners[:, 1] - corners[:, 0]
        self._e2 = corners[:, 2] - corners[:, 0]
        normals = np.cross(self._e1, self._e2)
        # Orient consistently outwards: the signed volume of an outward surface is positive.
        volume = np.einsum("ij,ij->", self._a, normals) / 6.0
        self._outward = 1.0 if volume >= 0 else -1.0
        self._normals = normals * self._outward
        self._locator = vtk.vtkStaticCellLocator()
        self._locator.SetDataSet(mesh)
        self._locator.BuildLocator()
        self._implicit = None
        # vtkImplicitPolyDataDistance keeps per-call state: one evaluation at a time.
        self._implicit_lock = threading.Lock()
        self._eps = 1e-9 * max(self.diagonal, 1e-12)
        self._bins = {}  # direction -> triangles binned in the plane across it (see _parallel_candidates)

    def _parallel_candidates(self, origins: np.ndarray, d: np.ndarray):
        """Candidate triangles of many parallel lines, without a locator query per line.

        Projected along ``d``, a line is a point and a triangle a 2-D
        triangle; the triangles' 2-D bounding boxes are binned once into a
        uniform grid of about one triangle's size (kept per direction), and
        each line takes the triangles of its cell. That is a superset of the
        triangles the line crosses, as the locator's answer is, found by
        sorting and searching in numpy instead of one VTK call per line
        (the inside test of the quality check asks for tens of thousands).
        """
        key = tuple(np.round(d, 12))
        bins = self._bins.get(key)
        if bins is None:
            helper = np.array([1.0, 0.0, 0.0]) if abs(d[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
            u = np.cross(d, helper)
            u /= np.linalg.norm(u)
            plane = np.column_stack([u, np.cross(d, u)])
            flat = (self.points @ plane)[self.faces]                  # (T, 3, 2)
            pad = 1e-6 * self.diagonal
            # Corner by corner: a reduction over a short middle axis is several times slower.
            a, b, c = flat[:, 0], flat[:, 1], flat[:, 2]
            lo = np.minimum(np.minimum(a, b), c) - pad
            hi = np.maximum(np.maximum(a, b), c) + pad
            extent = hi - lo
            size = max(BIN_SIZE * float(np.median(np.maximum(extent[:, 0], extent[:, 1]))), 1e-4 * self.diagonal)
            corner = lo.min(axis=0)
            c0 = np.floor((lo - corner) / size).astype(np.int64)
            c1 = np.floor((hi - corner) / size).astype(np.int64)
            span = c1 - c0 + 1
            rows = int(c1[:, 1].max()) + 1
            per = span[:, 0] * span[:, 1]
            tri = np.repeat(np.arange(len(flat)), per)
            local = np.arange(len(tri)) - np.repeat(np.cumsum(per) - per, per)
            height = np.repeat(span[:, 1], per)
            cells = np.repeat(c0[:, 0] * rows + c0[:, 1], per) + (local // height) * rows + local % height
            order = np.argsort(cells, kind="stable")
            cols = int(c1[:, 0].max()) + 1
            cells = cells[order]
            # Where each cell's triangles start, for every cell of the grid: a lookup is then two
            # reads. Skipped when the grid is much larger than the table (very uneven triangles).
            starts = np.searchsorted(cells, np.arange(rows * cols + 1)) if rows * cols <= 4 * len(cells) + 4096 else None
            bins = (plane, corner, size, rows, cols, cells, tri[order], lo, hi, starts)
            self._bins[key] = bins
        plane, corner, size, rows, cols, cells, tri, lo, hi, starts = bins
        q = origins @ plane
        c = np.floor((q - corner) / size).astype(np.int64)
        inside = (c[:, 0] >= 0) & (c[:, 1] >= 0) & (c[:, 0] < cols) & (c[:, 1] < rows)
        want = np.where(inside, c[:, 0] * rows + c[:, 1], -1)
        if starts is not None:
            at = np.where(inside, want, 0)
            first, last = starts[at], starts[at + 1]
        else:
            # Searching sorted keys runs through the table once instead of jumping about in it.
            order = np.argsort(want, kind="stable")
            first, last = np.empty_like(want), np.empty_like(want)
            first[order] = np.searchsorted(cells, want[order], side="left")
            last[order] = np.searchsorted(cells, want[order], side="right")
        count = np.where(inside, last - first, 0)
        ray = np.repeat(np.arange(len(origins)), count)
        offset = np.arange(len(ray)) - np.repeat(np.cumsum(count) - count, count)
        cell = tri[np.repeat(first, count) + offset]
        # The cell's triangles whose box holds the line: most of the rest miss it.
        qr, lc, hc = q[ray], lo[cell], hi[cell]
        keep = (qr[:, 0] >= lc[:, 0]) & (qr[:, 0] <= hc[:, 0]) & (qr[:, 1] >= lc[:, 1]) & (qr[:, 1] <= hc[:, 1])
        return ray[keep], cell[keep]

    def _candidates(self, origins: np.ndarray, directions: np.ndarray):
        if len(origins) >= 16 and np.all(directions == directions[0]) and (
                len(origins) >= PARALLEL_BUILD_MIN or tuple(np.round(directions[0], 12)) in self._bins):
            return self._parallel_candidates(origins, directions[0])
        reach = self.diagonal * 1.5 + np.linalg.norm(origins - self.center, axis=1)
        p1 = origins - directions * reach[:, None]
        p2 = origins + directions * reach[:, None]
        tol = 1e-6 * self.diagonal
        ids = vtk.vtkIdList()  # one per call: a shared list breaks when two threads cast at once
        rays, cells = [], []
        find = self._locator.FindCellsAlongLine
        # One locator query per ray (about 5 us); everything after is batched.
        for k in range(len(origins)):
            find(p1[k], p2[k], tol, ids)
            n = ids.GetNumberOfIds()
            if n:
                cells.extend(ids.GetId(i) for i in range(n))
                rays.append(np.full(n, k))
        if not rays:
            return np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64)
        return np.concatenate(rays), np.asarray(cells, dtype=np.int64)

    def cast(self, origins: np.ndarray, directions: np.ndarray):
        """Every crossing of the lines through ``origins`` along ``directions``.

        Parameters
        ----------
        origins : (N, 3) array
        directions : (N, 3) or (3,) array of unit vectors

        Returns
        -------
        ray : (H,) int ndarray
            Ray of each hit; hits are sorted by ray, then distance.
        t : (H,) ndarray
            Signed distance of the hit from the ray's origin.
        sign : (H,) ndarray
            -1 where the line enters the muscle, +1 where it leaves.
        """
        origins = np.asarray(origins, dtype=float).reshape(-1, 3)
        directions = np.ascontiguousarray(np.broadcast_to(np.asarray(directions, dtype=float), origins.shape))
        ray, cell = self._candidates(origins, directions)
        if len(ray) == 0:
            return ray, np.empty(0), np.empty(0)
        # Moller-Trumbore with edges included: a ray through a shared edge hits
        # both triangles, and the duplicate is merged below.
        d = directions[ray]
        e1, e2 = self._e1[cell], self._e2[cell]
        pvec = np.cross(d, e2)
        det = np.einsum("ij,ij->i", e1, pvec)
        ok = np.abs(det) > 1e-30
        inv = np.divide(1.0, det, out=np.zeros_like(det), where=ok)
        tvec = origins[ray] - self._a[cell]
        u = np.einsum("ij,ij->i", tvec, pvec) * inv
        qvec = np.cross(tvec, e1)
        v = np.einsum("ij,ij->i", d, qvec) * inv
        t = np.einsum("ij,ij->i", e2, qvec) * inv
        tol = 1e-9
        hit = ok & (u >= -tol) & (v >= -tol) & (u + v <= 1 + tol)
        ray, t, cell, d = ray[hit], t[hit], cell[hit], d[hit]
        sign = np.sign(np.einsum("ij,ij->i", self._normals[cell], d))
        order = np.lexsort((sign, t, ray))
        ray, t, sign = ray[order], t[order], sign[order]
        if len(t) > 1:
            dup = (ray[1:] == ray[:-1]) & (np.abs(t[1:] - t[:-1]) <= self._eps * 1e3) & (sign[1:] == sign[:-1])
            keep = np.concatenate([[True], ~dup])
            ray, t, sign = ray[keep], t[keep], sign[keep]
        return ray, t, sign

    def depths(self, origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """Summed length of the inside segments of each ray beyond its origin.

        This is the thesis's thickness sample (5.5). The whole line is traced
        from far outside, so the result is right when the origin lies exactly
        on the surface or a little inside it (snapped guides, interpolated grid
        points); only the part in front of the origin is counted.

        Parameters
        ----------
        origins : (N, 3) array
        directions : (N, 3) or (3,) array of unit vectors

        Returns
        -------
        (N,) ndarray
        """
        return self.depths_and_entries(origins, directions)[0]

    def depths_and_entries(self, origins: np.ndarray, directions: np.ndarray):
        """:meth:`depths`, and where each ray's line enters the muscle nearest its origin.

        Returns
        -------
        depth : (N,) ndarray
            As :meth:`depths`.
        entry : (N,) ndarray
            Signed distance along the ray to the start of the first inside
            segment that ends in front of the origin: negative when the
            origin is inside the muscle, NaN when the ray meets no muscle.
        """
        origins = np.asarray(origins, dtype=float).reshape(-1, 3)
        out = np.zeros(len(origins))
        entry = np.full(len(origins), np.nan)
        ray, t, sign = self.cast(origins, directions)
        if len(ray) < 2:
            return out, entry
        # Nesting level after each hit: entries raise it, exits lower it.
        level = np.cumsum(-sign)
        first = np.flatnonzero(np.concatenate([[True], ray[1:] != ray[:-1]]))
        level -= np.repeat(np.concatenate([[0], level[first[1:] - 1]]), np.diff(np.append(first, len(ray))))
        same = ray[1:] == ray[:-1]
        inside = same & (level[:-1] > 0)
        seg = np.clip(t[1:] - np.maximum(t[:-1], 0.0), 0.0, None) * inside
        np.add.at(out, ray[:-1], seg)
        # Start of the inside run that the first segment ending ahead of the origin belongs to.
        starts = np.flatnonzero(inside & (np.concatenate([[True], ~inside[:-1]]) | ~np.concatenate([[False], same[:-1]])))
        run_start = np.maximum.accumulate(np.where(np.isin(np.arange(len(inside)), starts), np.arange(len(inside)), 0))
        ahead = np.flatnonzero(inside & (t[1:] > 0))
        if len(ahead):
            r = ray[ahead]
            firsts = np.unique(r, return_index=True)[1]
            entry[r[firsts]] = t[run_start[ahead[firsts]]]
        return out, entry

    def contains(self, points: np.ndarray, reach: bool = False):
        """Whether each point is inside the closed surface.

        With ``reach``, also return, for each point, the distance along the
        test ray to the nearest surface crossing (inf when the ray meets
        none): an upper bound of the point's distance to the surface that
        costs nothing more, so a caller can skip the exact distance of points
        that lie on the surface.
        """
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        ray, t, sign = self.cast(pts, INSIDE_DIRECTION)
        ahead = t > 0
        # Inside when more exits than entries lie ahead.
        balance = np.bincount(ray[ahead], weights=sign[ahead], minlength=len(pts))
        if not reach:
            return balance > 0
        gap = np.full(len(pts), np.inf)
        np.minimum.at(gap, ray, np.abs(t))
        return balance > 0, gap

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Distance to the surface, negative inside.

        The magnitude comes from the cell locator's closest point (up to
        :data:`FEW_DISTANCES` points) or vtkImplicitPolyDataDistance (more),
        the sign from :meth:`contains` (more robust than the implicit
        function's normals).
        """
        pts = np.ascontiguousarray(np.asarray(points, dtype=float).reshape(-1, 3))
        if len(pts) <= FEW_DISTANCES:
            # For a few points, one query each of the locator we already have (a few us) is far
            # cheaper than building vtkImplicitPolyDataDistance's own locator and links (milliseconds).
            # VTK has no vectorised closest-point query; the generic cell keeps the calls thread-safe.
            dist = np.empty(len(pts))
            cell, cid, sub, d2 = vtk.vtkGenericCell(), vtk.reference(0), vtk.reference(0), vtk.reference(0.0)
            closest = [0.0, 0.0, 0.0]
            for k, p in enumerate(pts):
                self._locator.FindClosestPoint(p, closest, cell, cid, sub, d2)
                dist[k] = float(d2) ** 0.5
            return np.where(self.contains(pts), -dist, dist)
        vpts = vtk.vtkPoints()
        vpts.SetData(numpy_to_vtk(pts, deep=True))
        values = vtk.vtkDoubleArray()
        with self._implicit_lock:
            if self._implicit is None:
                implicit = vtk.vtkImplicitPolyDataDistance()
                implicit.SetInput(self.mesh)
                self._implicit = implicit
            self._implicit.FunctionValue(vpts.GetData(), values)
        dist = np.abs(vtk_to_numpy(values))
        return np.where(self.contains(pts), -dist, dist)


def mesh_query(mesh: pv.PolyData, cache: EngineCache | None = None, key: tuple | None = None) -> MeshQuery:
    """Return the :class:`MeshQuery` of this mesh, from ``cache`` when it has one.

    Parameters
    ----------
    mesh : pyvista.PolyData
        Closed triangle surface.
    cache : EngineCache, optional
        Where queries are kept between calls (its ``locator`` store). Without
        one a new query is built.
    key : tuple, optional
        ``mesh_key(mesh)`` when the caller has it already (it hashes the mesh).

    Returns
    -------
    MeshQuery
        Built on a copy of the mesh, so it stays right whatever happens to
        ``mesh`` afterwards; an edited mesh has another key and gets its own.
    """
    if cache is None:
        return MeshQuery(mesh)
    return cache.get("locator", key if key is not None else mesh_key(mesh), lambda: MeshQuery(mesh))
