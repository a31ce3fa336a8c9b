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
from musclegui.core import vtk_classes as vtk

from musclegui.core.cache import EngineCache, mesh_key
from musclegui.core.mesh.closest import FEW_DISTANCES, cell_locator, implicit_distance, surface_distances
from musclegui.core.mesh.meshdata import faces_of, signed_volume
from musclegui.core.mesh.meshdata import faces_of as triangles  # noqa: F401  (tests import it from here)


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

#: Further directions of the inside test, for the few points whose line along :data:`INSIDE_DIRECTION`
#: passes through an edge or a corner of the surface (see :meth:`MeshQuery.contains`).
INSIDE_RETRIES = tuple(np.array(v) / np.linalg.norm(v) for v in ([-0.6324, 0.2213, 0.7425], [0.5477, -0.7071, 0.4472]))
for _v in INSIDE_RETRIES:
    _v.flags.writeable = False
#: Barycentric tolerance of a ray-triangle hit: a line through a shared edge meets both triangles.
HIT_TOLERANCE = 1e-9


def inside_spans(ray: np.ndarray, sign: np.ndarray) -> np.ndarray:
    """Which spans between consecutive hits of :meth:`MeshQuery.cast` lie inside the muscle.

    Parameters
    ----------
    ray, sign : (H,) ndarray
        As :meth:`MeshQuery.cast` gives them (sorted by ray, then distance).

    Returns
    -------
    (H - 1,) bool ndarray
        Span ``i`` runs from hit ``i`` to hit ``i + 1`` of the same ray, inside the surface
        (more entries than exits behind it on its ray).
    """
    # Nesting level after each hit: entries raise it, exits lower it; counted per ray.
    level = np.cumsum(-sign)
    first = np.flatnonzero(np.concatenate([[True], ray[1:] != ray[:-1]]))
    level -= np.repeat(np.concatenate([[0], level[first[1:] - 1]]), np.diff(np.append(first, len(ray))))
    return (ray[1:] == ray[:-1]) & (level[:-1] > 0)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of two (N, 3) arrays.

    Half the time of ``np.cross``, whose axis handling dominates for small
    arrays: the ray-triangle test runs it twice in each of a run's small casts.
    """
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def _on_edge(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Whether hits at barycentric ``(u, v)`` lie on or next to their triangle's boundary.

    A hundred times :data:`HIT_TOLERANCE`: both of a shared edge's hits are within it, whatever the rounding.
    """
    margin = 100 * HIT_TOLERANCE
    return (u <= margin) | (v <= margin) | (u + v >= 1 - margin)


#: Cell size of the bins of :meth:`MeshQuery._parallel_candidates`, in median triangle widths.
#: One width puts a triangle in about three cells (half a width: seven), which halves the build;
#: the bounding-box filter drops the extra candidates before the exact tests, so lookups cost
#: little more (benchmarks/quality.py measures the quality check on the samples).
BIN_SIZE = 1.0
#: A new direction gets its triangle bins (kept with the query) only for at least this many parallel
#: lines; fewer ask the locator. A slice normal changes with every drag, and the split search casts
#: a split slice's moved fibres along one (SS - 1 rays): bins for it would cost milliseconds and a
#: megabyte per run, kept with the cached query.
PARALLEL_BUILD_MIN = 1024
#: Cells per bucket of the query's cell locator (VTK's default is 10). Its line queries (the split
#: search, the thickness samples) walk the buckets a line passes and test each cell in them: one cell
#: a bucket made them clearly quicker, with the same cells found, for a locator that takes about twice
#: as long to build (once per mesh). Distances from it are the same too (docs/decisions.md 149, whose
#: measurements are in docs/performance.md).
LOCATOR_CELLS_PER_BUCKET = 1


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
        #: (3, 2): each axis's least and greatest coordinate.
        self.bounds = bounds
        self.bounds.flags.writeable = False
        self.diagonal = float(np.linalg.norm(bounds[:, 1] - bounds[:, 0]))
        self.center = bounds.mean(axis=1)
        corners = self.points[self.faces]
        self._a = corners[:, 0]
        self._e1 = corners[:, 1] - corners[:, 0]
        self._e2 = corners[:, 2] - corners[:, 0]
        normals = np.cross(self._e1, self._e2)
        # Orient consistently outwards: the signed volume of an outward surface is positive.
        self._outward = 1.0 if signed_volume(self.points, self.faces) >= 0 else -1.0
        self._normals = normals * self._outward
        self._locator = cell_locator(mesh, LOCATOR_CELLS_PER_BUCKET)
        self._implicit = None
        # vtkImplicitPolyDataDistance keeps per-call state: one evaluation at a time.
        self._implicit_lock = threading.Lock()
        # Two crossings of one ray this close are one (a shared edge's two triangles), and a crossing
        # this close to the ray's origin is the origin itself on the surface.
        self._same_crossing = 1e3 * (1e-9 * max(self.diagonal, 1e-12))
        self._bins = {}  # direction -> triangles binned in the plane across it (see _parallel_candidates)
        #: Results that depend on this mesh only, kept by the stages that compute them (by name);
        #: the query is built on its own copy of the mesh, so they never go stale.
        self.memo: dict = {}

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
            v = np.cross(d, u)
            plane = np.column_stack([u, v])
            f = self.faces
            pad = 1e-6 * self.diagonal
            # One coordinate at a time, gathered as (T, 3) and reduced corner by corner: gathering
            # (T, 2) rows, or reducing over a short middle axis, is several times slower.
            px, py = (self.points @ u)[f], (self.points @ v)[f]
            x0, y0 = np.ascontiguousarray(px[:, 0]), np.ascontiguousarray(py[:, 0])
            lo0 = np.minimum(np.minimum(x0, px[:, 1]), px[:, 2]) - pad
            hi0 = np.maximum(np.maximum(x0, px[:, 1]), px[:, 2]) + pad
            lo1 = np.minimum(np.minimum(y0, py[:, 1]), py[:, 2]) - pad
            hi1 = np.maximum(np.maximum(y0, py[:, 1]), py[:, 2]) + pad
            size = max(BIN_SIZE * float(np.median(np.maximum(hi0 - lo0, hi1 - lo1))), 1e-4 * self.diagonal)
            corner = np.array([lo0.min(), lo1.min()])
            # Offsets from the corner are >= 0, so truncating is the floor. 32-bit indices
            # whenever they fit: the arrays below have a few entries per triangle, and
            # this build is a large part of the first inside test of a run.
            c0x, c1x = ((lo0 - corner[0]) / size).astype(np.int64), ((hi0 - corner[0]) / size).astype(np.int64)
            c0y, c1y = ((lo1 - corner[1]) / size).astype(np.int64), ((hi1 - corner[1]) / size).astype(np.int64)
            rows = int(c1y.max()) + 1
            cols = int(c1x.max()) + 1
            span_y = c1y - c0y + 1
            per = (c1x - c0x + 1) * span_y
            total = int(per.sum())
            small = np.int32 if max(total, rows * cols, len(f)) < 2**31 - 1 else np.int64
            per, span_y = per.astype(small), span_y.astype(small)
            tri = np.repeat(np.arange(len(f), dtype=small), per)
            local = np.arange(total, dtype=small) - np.repeat(np.cumsum(per, dtype=small) - per, per)
            across, up = np.divmod(local, np.repeat(span_y, per))
            cells = np.repeat((c0x * rows + c0y).astype(small), per) + across * rows + up
            # Triangles sorted by cell, and by index within a cell (what a stable sort by cell
            # gives). Up to 65,536 cells the cells fit 16 bits, for which NumPy's stable sort is a
            # radix sort (2-3x quicker still); otherwise each (cell, triangle) key is unique, so the
            # fast unstable sort of the combined keys yields that order, about 5x quicker than a
            # stable sort of 32-bit cells.
            if rows * cols <= 2**16:
                order = np.argsort(cells.astype(np.uint16), kind="stable")
                cells, tri = cells[order], tri[order]
            else:
                packed = np.sort(cells.astype(np.int64) * len(f) + tri)
                cells, tri = np.divmod(packed, len(f))
            # Where each cell's triangles start, for every cell of the grid: a lookup is then two
            # reads. Skipped when the grid is much larger than the table (very uneven triangles).
            starts = np.searchsorted(cells, np.arange(rows * cols + 1)) if rows * cols <= 4 * len(cells) + 4096 else None
            # Each entry's box, in entry order and one coordinate per array: the lookup's
            # filter then reads four flat arrays instead of gathering rows of lo and hi twice.
            boxes = (lo0[tri], lo1[tri], hi0[tri], hi1[tri])
            # Along parallel lines the ray-triangle test is a 2-D one in this plane: each
            # triangle's corner, the inverse of its edge matrix, its depths along ``d`` and
            # which way it faces are all the per-triangle work, done once (see _parallel_hits).
            e1x, e1y = px[:, 1] - x0, py[:, 1] - y0
            e2x, e2y = px[:, 2] - x0, py[:, 2] - y0
            det = e1x * e2y - e1y * e2x
            ok = np.abs(det) > 1e-30
            inv = np.divide(1.0, det, out=np.zeros_like(det), where=ok)
            z = (self.points @ d)[f]
            z0 = np.ascontiguousarray(z[:, 0])
            flat = (x0, y0, e2y * inv, -e2x * inv, -e1y * inv, e1x * inv,
                    z0, z[:, 1] - z0, z[:, 2] - z0, ok, np.sign(self._normals @ d))
            bins = (plane, corner, size, rows, cols, cells, tri, boxes, starts, flat)
            self._bins[key] = bins
        plane, corner, size, rows, cols, cells, tri, (lo0, lo1, hi0, hi1), starts, _ = bins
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
        entry = np.arange(len(ray)) + np.repeat(first - (np.cumsum(count) - count), count)
        # The cell's triangles whose box holds the line: most of the rest miss it.
        qx, qy = np.repeat(q[:, 0], count), np.repeat(q[:, 1], count)
        keep = (qx >= lo0[entry]) & (qx <= hi0[entry]) & (qy >= lo1[entry]) & (qy <= hi1[entry])
        return ray[keep], tri[entry[keep]]

    def _parallel_hits(self, origins: np.ndarray, d: np.ndarray):
        """:meth:`_hits` of parallel lines, through the triangle bins of their direction.

        The same test as the locator path's Moller-Trumbore, with the same
        barycentric coordinates and tolerance, written in the plane across
        ``d`` where it needs no cross product per candidate.
        """
        ray, cell = self._parallel_candidates(origins, d)
        plane, *_, flat = self._bins[tuple(np.round(d, 12))]
        ax, ay, m00, m01, m10, m11, z0, dz1, dz2, ok, facing = flat
        q = origins @ plane
        dx, dy = q[ray, 0] - ax[cell], q[ray, 1] - ay[cell]
        u = m00[cell] * dx + m01[cell] * dy
        v = m10[cell] * dx + m11[cell] * dy
        hit = ok[cell] & (u >= -HIT_TOLERANCE) & (v >= -HIT_TOLERANCE) & (u + v <= 1 + HIT_TOLERANCE)
        ray, cell, u, v = ray[hit], cell[hit], u[hit], v[hit]
        t = z0[cell] + u * dz1[cell] + v * dz2[cell] - (origins @ d)[ray]
        return ray, t, facing[cell], _on_edge(u, v)

    def _binned(self, origins: np.ndarray, directions: np.ndarray) -> bool:
        """Whether these lines are cast through the triangle bins of their (common) direction.

        Only parallel lines qualify, and a direction without bins gets them only for at least
        :data:`PARALLEL_BUILD_MIN` lines (a slice normal changes with every drag).
        """
        return len(origins) >= 16 and bool(np.all(directions == directions[0])) and (
            len(origins) >= PARALLEL_BUILD_MIN or tuple(np.round(directions[0], 12)) in self._bins)

    def _candidates(self, origins: np.ndarray, directions: np.ndarray):
        """Candidate triangles of each line, from the cell locator one line at a time."""
        away = origins - self.center
        reach = self.diagonal * 1.5 + np.sqrt(np.einsum("ij,ij->i", away, away))
        # Plain lists: VTK reads a list of floats faster than a NumPy row.
        p1 = (origins - directions * reach[:, None]).tolist()
        p2 = (origins + directions * reach[:, None]).tolist()
        tol = 1e-6 * self.diagonal
        ids = vtk.vtkIdList()  # one per call: a shared list breaks when two threads cast at once
        find, get = self._locator.FindCellsAlongLine, ids.GetId
        counts = np.empty(len(p1), dtype=np.int64)
        cells: list[int] = []
        # One locator query per ray (cheap); everything after is batched. The engine's
        # small casts (a split search's bisection: ~45 casts of ~15 rays per run) pay this loop.
        for k in range(len(p1)):
            find(p1[k], p2[k], tol, ids)
            n = ids.GetNumberOfIds()
            counts[k] = n
            cells += [get(i) for i in range(n)]
        return np.repeat(np.arange(len(p1)), counts), np.asarray(cells, dtype=np.int64)

    def _hits(self, origins: np.ndarray, directions: np.ndarray):
        """Every crossing of the lines, unsorted and with a shared edge's duplicates.

        Parameters
        ----------
        origins : (N, 3) float ndarray
        directions : (N, 3) float ndarray, C-contiguous

        Returns
        -------
        ray, t, sign : (H,) ndarrays
            As :meth:`cast`'s.
        edge : (H,) bool ndarray
            The hit lies on (or next to) its triangle's boundary: a line
            through a shared edge or corner meets every triangle there.
        """
        if self._binned(origins, directions):
            return self._parallel_hits(origins, directions[0])
        ray, cell = self._candidates(origins, directions)
        # Moller-Trumbore with edges included: a ray through a shared edge hits both triangles.
        d = directions[ray]
        e1, e2 = self._e1[cell], self._e2[cell]
        pvec = _cross(d, e2)
        det = np.einsum("ij,ij->i", e1, pvec)
        ok = np.abs(det) > 1e-30
        inv = np.divide(1.0, det, out=np.zeros_like(det), where=ok)
        tvec = origins[ray] - self._a[cell]
        u = np.einsum("ij,ij->i", tvec, pvec) * inv
        qvec = _cross(tvec, e1)
        v = np.einsum("ij,ij->i", d, qvec) * inv
        t = np.einsum("ij,ij->i", e2, qvec) * inv
        hit = ok & (u >= -HIT_TOLERANCE) & (v >= -HIT_TOLERANCE) & (u + v <= 1 + HIT_TOLERANCE)
        ray, t, cell, d, u, v = ray[hit], t[hit], cell[hit], d[hit], u[hit], v[hit]
        sign = np.sign(np.einsum("ij,ij->i", self._normals[cell], d))
        return ray, t, sign, _on_edge(u, v)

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
        ray, t, sign, _ = self._hits(origins, directions)
        if len(ray) == 0:
            return ray, np.empty(0), np.empty(0)
        order = np.lexsort((sign, t, ray))
        ray, t, sign = ray[order], t[order], sign[order]
        if len(t) > 1:
            # A line through a shared edge met both triangles: one crossing.
            dup = (ray[1:] == ray[:-1]) & (np.abs(t[1:] - t[:-1]) <= self._same_crossing) & (sign[1:] == sign[:-1])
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
        same = ray[1:] == ray[:-1]
        inside = inside_spans(ray, sign)
        seg = np.clip(t[1:] - np.maximum(t[:-1], 0.0), 0.0, None) * inside
        np.add.at(out, ray[:-1], seg)
        # Start of the inside run that the first segment ending ahead of the origin belongs to.
        starts = inside & (np.concatenate([[True], ~inside[:-1]]) | ~np.concatenate([[False], same[:-1]]))
        run_start = np.maximum.accumulate(np.where(starts, np.arange(len(inside)), 0))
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
        ray, t, sign, edge = self._hits(pts, np.ascontiguousarray(np.broadcast_to(INSIDE_DIRECTION, pts.shape)))
        ahead = t > 0
        # Inside when more exits than entries lie ahead. No sort is needed for the count, and
        # no merging of duplicates: a line through an edge or a corner ahead of its point meets
        # every triangle there, and how many of them count, entering or leaving, is a matter of
        # rounding (at a corner where the surface turns, even merging them can be wrong), so
        # such a point is asked again along another direction, which misses that edge.
        balance = np.bincount(ray[ahead], weights=sign[ahead], minlength=len(pts))
        away = np.abs(t) > self._same_crossing
        unsure = np.unique(ray[edge & away])
        for other in INSIDE_RETRIES:
            if not len(unsure):
                break
            r, tt, s, e = self._hits(pts[unsure], np.ascontiguousarray(np.broadcast_to(other, (len(unsure), 3))))
            ahead_r = tt > 0
            balance[unsure] = np.bincount(r[ahead_r], weights=s[ahead_r], minlength=len(unsure))
            unsure = unsure[np.unique(r[e & (np.abs(tt) > self._same_crossing)])]
        if not reach:
            return balance > 0
        gap = np.full(len(pts), np.inf)
        np.minimum.at(gap, ray, np.abs(t))
        return balance > 0, gap

    def outside_by(self, points: np.ndarray, tol: float) -> np.ndarray:
        """Whether each point lies outside the surface by more than ``tol``.

        The inside test and its ray's reach (an upper bound of the distance)
        settle most points; an exact distance is measured only for the others.
        """
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        inside, reach = self.contains(pts, reach=True)
        out = ~inside & (reach > tol)
        k = np.flatnonzero(out)
        if len(k):
            out[k] = self.distance(pts[k]) > tol
        return out

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Unsigned distance to the surface.

        From the cell locator's closest point (up to :data:`FEW_DISTANCES`
        points) or vtkImplicitPolyDataDistance (more).
        """
        pts = np.ascontiguousarray(np.asarray(points, dtype=float).reshape(-1, 3))
        if len(pts) <= FEW_DISTANCES:
            return surface_distances(self.mesh, pts, self._locator)  # with the locator we already have
        with self._implicit_lock:  # the implicit function keeps per-call state; set up once, kept
            if self._implicit is None:
                self._implicit = implicit_distance(self.mesh)
            return surface_distances(self.mesh, pts, implicit=self._implicit)

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Distance to the surface, negative inside.

        The magnitude is :meth:`distance`, the sign from :meth:`contains`
        (more robust than the implicit function's normals).
        """
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        dist = self.distance(pts)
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
