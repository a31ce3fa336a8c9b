"""Stage 1 (thesis 5.2): cut attachment areas out of bones, sample attachment points.

The cut-out follows the thesis's filter: insert the outline points into the
bone mesh, join them by shortest edge paths (Dijkstra), flood-fill the
triangles on both sides of that loop and keep the smaller part. When the
outline does not separate the bone (an open outline, a bone with a hole in
the area) the outline itself is triangulated instead, as the thesis suggests.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import pyvista as pv
import vtk
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components, dijkstra

from .errors import InputError, Notice
from .cache import EngineCache, array_key, mesh_key
from .geometry import triangles, zorder


@dataclass
class AreaCut:
    """The result of :func:`cut_out_area`.

    Attributes
    ----------
    mesh : pyvista.PolyData
        The area patch (triangles).
    fallback : bool
        True when the outline could not be cut out of the bone and was
        triangulated instead.
    reason : str or None
        Why the fallback was used.
    notices : list of Notice
    """

    mesh: pv.PolyData
    fallback: bool = False
    reason: str | None = None
    notices: list[Notice] = field(default_factory=list)

    @property
    def area(self) -> float:
        return float(triangle_areas(self.mesh).sum())


def triangle_areas(mesh: pv.PolyData) -> np.ndarray:
    """Area of every triangle of a PolyData."""
    faces = triangles(mesh)
    p = np.asarray(mesh.points, dtype=float)
    return 0.5 * np.linalg.norm(np.cross(p[faces[:, 1]] - p[faces[:, 0]], p[faces[:, 2]] - p[faces[:, 0]]), axis=1)


def _closest_points(mesh: pv.PolyData, points: np.ndarray):
    locator = vtk.vtkStaticCellLocator()
    locator.SetDataSet(mesh)
    locator.BuildLocator()
    closest = np.empty_like(points)
    cells = np.empty(len(points), dtype=np.int64)
    c = [0.0, 0.0, 0.0]
    cell_id, sub_id, d2 = vtk.reference(0), vtk.reference(0), vtk.reference(0.0)
    for k, p in enumerate(points):
        locator.FindClosestPoint(p, c, cell_id, sub_id, d2)
        closest[k] = c
        cells[k] = int(cell_id)
    return closest, cells


def _barycentric(p, a, b, c):
    v0, v1, v2 = b - a, c - a, p - a
    d00, d01, d11 = v0 @ v0, v0 @ v1, v1 @ v1
    d20, d21 = v2 @ v0, v2 @ v1
    den = d00 * d11 - d01 * d01
    if den <= 0:
        return np.array([1.0, 0.0, 0.0])
    v = (d11 * d20 - d01 * d21) / den
    w = (d00 * d21 - d01 * d20) / den
    return np.array([1.0 - v - w, v, w])


def _insert_points(points: np.ndarray, faces: np.ndarray, targets: np.ndarray, cells: np.ndarray):
    """Insert each target into the mesh by splitting its triangle into three.

    Returns the new points, faces and the vertex index of every target. A
    target within a hair of an existing vertex reuses that vertex. Several
    targets may fall in one original triangle: each then goes into whichever
    of that triangle's pieces contains it best.
    """
    coords = list(points)
    all_faces = list(faces)
    pieces: dict[int, list[int]] = {}  # original face -> the faces it has been split into
    scale = np.linalg.norm(points.max(0) - points.min(0)) if len(points) else 1.0
    eps = 1e-9 * scale
    vertex_of = np.empty(len(targets), dtype=np.int64)
    for k, (q, cell) in enumerate(zip(targets, cells)):
        group = pieces.setdefault(int(cell), [int(cell)])
        best = max(group, key=lambda f: _barycentric(q, *(coords[i] for i in all_faces[f])).min())
        tri = all_faces[best]
        dists = [np.linalg.norm(q - coords[i]) for i in tri]
        if min(dists) <= eps:
            vertex_of[k] = tri[int(np.argmin(dists))]
            continue
        v = len(coords)
        coords.append(q)
        a, b, c = tri
        all_faces[best] = np.array([a, b, v])
        all_faces.append(np.array([b, c, v]))
        all_faces.append(np.array([c, a, v]))
        group.extend([len(all_faces) - 2, len(all_faces) - 1])
        vertex_of[k] = v
    return np.asarray(coords, dtype=float), np.asarray(all_faces, dtype=np.int64), vertex_of


def _edge_graph(points: np.ndarray, faces: np.ndarray):
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    e = np.sort(e, axis=1)
    e = np.unique(e, axis=0)
    w = np.linalg.norm(points[e[:, 0]] - points[e[:, 1]], axis=1)
    w = np.maximum(w, 1e-12)  # zero-length edges from inserted points must stay edges
    n = len(points)
    graph = coo_matrix((w, (e[:, 0], e[:, 1])), shape=(n, n)).tocsr()
    return graph


def _loop_edges(graph, ring: np.ndarray) -> set[tuple[int, int]]:
    """Edges of the closed shortest-path loop through the ring vertices."""
    sources = np.unique(ring)
    _, pred = dijkstra(graph, directed=False, indices=sources, return_predecessors=True)
    row_of = {int(s): r for r, s in enumerate(sources)}
    edges: set[tuple[int, int]] = set()
    k = len(ring)
    for i in range(k):
        a, b = int(ring[i]), int(ring[(i + 1) % k])
        if a == b:
            continue
        row = pred[row_of[a]]
        v = b
        steps = 0
        while v != a:
            u = int(row[v])
            if u < 0:
                raise _CutFailed("the bone's surface does not connect two outline points")
            edges.add((min(u, v), max(u, v)))
            v = u
            steps += 1
            if steps > len(row):
                raise _CutFailed("shortest path did not terminate")
    return edges


class _CutFailed(Exception):
    pass


def _face_components(faces: np.ndarray, barrier: set[tuple[int, int]]):
    """Label triangles connected through edges that are not in ``barrier``."""
    t = len(faces)
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    e = np.sort(e, axis=1)
    owner = np.tile(np.arange(t), 3)
    n = int(faces.max()) + 1
    key = e[:, 0] * n + e[:, 1]
    order = np.argsort(key, kind="stable")
    key, owner, e = key[order], owner[order], e[order]
    same = key[1:] == key[:-1]
    if barrier:
        bar = np.array(sorted(barrier), dtype=np.int64)
        bar_keys = bar[:, 0] * n + bar[:, 1]
        blocked = np.isin(key[1:], bar_keys)
        same &= ~blocked
    a, b = owner[:-1][same], owner[1:][same]
    adj = coo_matrix((np.ones(len(a)), (a, b)), shape=(t, t))
    return connected_components(adj, directed=False)


def _triangulate_outline(outline: np.ndarray, bone: pv.PolyData | None) -> pv.PolyData:
    """Triangulate the outline's own polygon, then lay it onto the bone.

    The polygon is projected onto its best-fit plane, filled with a regular
    grid of interior points so the patch can follow a curved bone, Delaunay
    triangulated with the outline as its boundary, and each vertex is moved
    to the closest point on the bone.
    """
    centre = outline.mean(axis=0)
    _, _, vt = np.linalg.svd(outline - centre)
    axes = vt[:2]
    uv = (outline - centre) @ axes.T
    edge = np.linalg.norm(np.diff(np.vstack([uv, uv[:1]]), axis=0), axis=1)
    step = max(np.median(edge), 1e-9)
    lo, hi = uv.min(0), uv.max(0)
    gu, gv = np.meshgrid(np.arange(lo[0] + step / 2, hi[0], step), np.arange(lo[1] + step / 2, hi[1], step))
    grid = np.column_stack([gu.ravel(), gv.ravel()])
    if len(grid):
        # Winding-number test of the grid points against the polygon, vectorised.
        a = uv[None, :, :] - grid[:, None, :]
        b = np.roll(uv, -1, axis=0)[None, :, :] - grid[:, None, :]
        ang = np.arctan2(a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0], (a * b).sum(-1))
        inside = np.abs(ang.sum(axis=1)) > np.pi
        grid = grid[inside]
        # Keep interior points off the boundary so Delaunay keeps the boundary edges.
        if len(grid):
            seg_a, seg_b = uv, np.roll(uv, -1, axis=0)
            d = seg_b - seg_a
            tt = np.clip(((grid[:, None, :] - seg_a) * d).sum(-1) / np.maximum((d * d).sum(-1), 1e-30), 0, 1)
            near = np.linalg.norm(seg_a + tt[..., None] * d - grid[:, None, :], axis=-1).min(1)
            grid = grid[near > 0.35 * step]
    all_uv = np.vstack([uv, grid])
    pts3 = np.column_stack([all_uv, np.zeros(len(all_uv))])
    cloud = pv.PolyData(pts3)
    k = len(uv)
    ring = np.column_stack([np.full(k, 2), np.arange(k), (np.arange(k) + 1) % k]).ravel()
    boundary = pv.PolyData(pts3[:k].copy(), lines=ring)
    patch = cloud.delaunay_2d(edge_source=boundary)
    flat = np.asarray(patch.points)[:, :2]
    xyz = centre + flat @ axes
    patch.points = xyz
    if bone is not None and bone.n_cells:
        closest, _ = _closest_points(bone, xyz)
        patch.points = closest
    return patch.clean()


def _plane_coords(outline: np.ndarray) -> np.ndarray:
    centre = outline.mean(axis=0)
    _, _, vt = np.linalg.svd(outline - centre)
    return (outline - centre) @ vt[:2].T


def _first_crossing(uv: np.ndarray) -> tuple[int, int] | None:
    """The first pair of non-adjacent edges of a closed 2D polygon that cross, or None."""
    k = len(uv)
    a, b = uv, np.roll(uv, -1, axis=0)
    i, j = np.triu_indices(k, 2)
    keep = ~((i == 0) & (j == k - 1))  # the closing edge touches the first one
    i, j = i[keep], j[keep]

    def orient(p, q, r):
        return np.sign((q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0]))

    d1, d2 = orient(a[i], b[i], a[j]), orient(a[i], b[i], b[j])
    d3, d4 = orient(a[j], b[j], a[i]), orient(a[j], b[j], b[i])
    cross = (d1 * d2 < 0) & (d3 * d4 < 0)
    if not cross.any():
        return None
    n = int(np.argmax(cross))
    return int(i[n]), int(j[n])


def untangle_outline(outline: np.ndarray, label: str = "outline") -> tuple[np.ndarray, list[Notice]]:
    """Make an outline a simple ring: reorder points that were clicked out of order.

    A ring that crosses itself cannot be cut or triangulated (VTK's Delaunay
    filter aborts the whole process on such a boundary). Points out of order
    are sorted by angle around their centre; if the ring still crosses itself
    (a strongly non-convex outline), its convex hull is used.

    Returns
    -------
    outline : (k, 3) ndarray
        The input itself when it was a simple ring.
    notices : list of Notice
    """
    uv = _plane_coords(outline)
    hit = _first_crossing(uv)
    if hit is None:
        return outline, []
    i, j = hit
    centre = uv.mean(axis=0)
    order = np.argsort(np.arctan2(uv[:, 1] - centre[1], uv[:, 0] - centre[0]), kind="stable")
    fixed = outline[order]
    how = "sorted its points by angle around their centre"
    if _first_crossing(uv[order]) is not None:
        from scipy.spatial import ConvexHull

        fixed = outline[ConvexHull(uv).vertices]
        how = "used the convex hull of its points"
    return fixed, [Notice("outline-untangled",
                          f"{label}: the outline crosses itself (between its points {i}-{i + 1} and {j}-{(j + 1) % len(uv)}); "
                          f"{how}, check the order of its points")]


def _planar_area(outline: np.ndarray) -> float:
    centre = outline.mean(axis=0)
    _, _, vt = np.linalg.svd(outline - centre)
    uv = (outline - centre) @ vt[:2].T
    x, y = uv[:, 0], uv[:, 1]
    return 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def cut_out_area(bone: pv.PolyData | None, outline: np.ndarray, label: str = "outline") -> AreaCut:
    """Cut the attachment area enclosed by ``outline`` out of ``bone``.

    Parameters
    ----------
    bone : pyvista.PolyData or None
        Bone surface. ``None`` triangulates the outline directly.
    outline : (k, 3) array
        Ordered ring of points on the bone (implicitly closed; a repeated
        first point at the end is ignored).
    label : str
        Name used in notices, e.g. the outline's file name.

    Returns
    -------
    AreaCut
        The patch; ``fallback`` is True when the outline had to be
        triangulated, and ``reason`` says why.
    """
    outline = np.asarray(outline, dtype=float).reshape(-1, 3)
    if len(outline) > 3 and np.allclose(outline[0], outline[-1]):
        outline = outline[:-1]
    if len(outline) < 3:
        raise InputError(f"an outline needs at least 3 points, got {len(outline)}", label)
    if not np.isfinite(outline).all():
        raise InputError("the outline has NaN or infinite coordinates", label)
    outline, untangled = untangle_outline(outline, label)
    result = _cut_or_fall_back(bone, outline, label)
    result.notices[:0] = untangled
    return result


def _cut_or_fall_back(bone: pv.PolyData | None, outline: np.ndarray, label: str) -> AreaCut:
    if bone is None or bone.n_cells == 0:
        mesh = _triangulate_outline(outline, None)
        return AreaCut(mesh, True, "no bone given", [Notice(
            "area-triangulated", f"{label}: no bone, the outline itself was triangulated as the area")])
    edges = np.linalg.norm(np.diff(outline, axis=0), axis=1)
    closing = float(np.linalg.norm(outline[0] - outline[-1]))
    if len(edges) >= 3 and closing > 4.0 * np.median(edges):
        reason = (f"the outline is not closed: its last point is {closing:.3g} from its first, "
                  f"{closing / np.median(edges):.0f} times its usual point spacing")
        mesh = _triangulate_outline(outline, bone)
        return AreaCut(mesh, True, reason, [Notice(
            "area-fallback", f"{label}: {reason}; the outline itself was triangulated as the area instead")])
    try:
        mesh = _cut(bone, outline)
        spanned = _planar_area(outline)
        got = float(triangle_areas(mesh).sum())
        # A cut far larger or smaller than the ring spans means the loop leaked
        # (an open outline, a hole in the bone) or collapsed.
        if spanned > 0 and not (0.2 <= got / spanned <= 5.0):
            raise _CutFailed(f"the cut area ({got:.3g}) is {got / spanned:.2g} times the area the outline spans ({spanned:.3g})")
        return AreaCut(mesh)
    except _CutFailed as exc:
        reason = str(exc)
        mesh = _triangulate_outline(outline, bone)
        return AreaCut(mesh, True, reason, [Notice(
            "area-fallback", f"{label}: could not cut the area out of the bone ({reason}); "
            "the outline itself was triangulated as the area instead")])


def _cut(bone: pv.PolyData, outline: np.ndarray) -> pv.PolyData:
    bone = bone.triangulate() if not bone.is_all_triangles else bone
    points = np.asarray(bone.points, dtype=float)
    faces = triangles(bone)
    closest, cells = _closest_points(bone, outline)
    points, faces, ring = _insert_points(points, faces, closest, cells)
    graph = _edge_graph(points, faces)
    barrier = _loop_edges(graph, ring)
    if len(barrier) < 3:
        raise _CutFailed("the outline collapses to fewer than three mesh edges")
    n_comp, labels = _face_components(faces, barrier)
    p = points
    areas = 0.5 * np.linalg.norm(np.cross(p[faces[:, 1]] - p[faces[:, 0]], p[faces[:, 2]] - p[faces[:, 0]]), axis=1)
    # Only the components that touch the loop matter: other shells of the bone do not.
    loop_vertices = np.unique(np.array(sorted(barrier)).ravel())
    touching = np.unique(labels[np.isin(faces, loop_vertices).any(axis=1)])
    if len(touching) < 2:
        raise _CutFailed("the outline does not split the bone into two parts "
                         "(it may be open, or the bone has a hole inside the area)")
    comp_area = np.bincount(labels, weights=areas, minlength=n_comp)
    outside = touching[np.argmax(comp_area[touching])]
    inside = np.setdiff1d(touching, [outside])
    keep = np.isin(labels, inside)
    sub = faces[keep]
    # Boundary edges of the patch that are not on the loop mean a hole in the bone inside the area.
    e = np.sort(np.concatenate([sub[:, [0, 1]], sub[:, [1, 2]], sub[:, [2, 0]]]), axis=1)
    uniq, counts = np.unique(e, axis=0, return_counts=True)
    open_edges = {tuple(x) for x in uniq[counts == 1].tolist()} - barrier
    if open_edges:
        raise _CutFailed(f"the bone has a hole inside the area ({len(open_edges)} open edges)")
    used, inverse = np.unique(sub, return_inverse=True)
    cells_out = np.column_stack([np.full(len(sub), 3), inverse.reshape(-1, 3)]).ravel()
    return pv.PolyData(points[used], faces=cells_out)


def cached_cut_out_area(bone: pv.PolyData | None, outline: np.ndarray, label: str = "outline",
                        cache: EngineCache | None = None) -> AreaCut:
    """:func:`cut_out_area`, kept in ``cache`` (its ``cut`` store) by the content of bone and outline.

    The label is part of the key because it is part of the notices. The
    patch handed out is a copy, so a caller who edits it does not change
    what the next run is given.
    """
    if cache is None:
        return cut_out_area(bone, outline, label)
    key = (mesh_key(bone), array_key(np.asarray(outline, dtype=float)), label)
    kept = cache.get("cut", key, lambda: cut_out_area(bone, outline, label))
    return replace(kept, mesh=kept.mesh.copy(deep=True), notices=list(kept.notices))


def _morton_order(centroids: np.ndarray) -> np.ndarray:
    """Order points along a Z-order curve over their bounding box."""
    lo = centroids.min(0)
    return zorder((centroids - lo) / np.maximum(centroids.max(0) - lo, 1e-30))


def _stratified_map(area: pv.PolyData, count: int, cache: EngineCache | None = None):
    """Triangle corners in Z-order and their cumulative areas, kept in ``cache`` per area and density.

    The arrays are read-only: they are shared by every run that hits.
    """
    mesh = area if area.is_all_triangles else area.triangulate()
    levels = 0
    a = triangle_areas(mesh)
    if a.size == 0 or a.sum() <= 0:
        raise InputError("the attachment area has no surface")
    # Each linear subdivision quarters the triangles; stop once none holds more than ~2 strata.
    while levels < 4 and a.max() / 4 ** levels > 2.0 * a.sum() / count:
        levels += 1
    if cache is None:
        return _build_map(mesh, levels)
    return cache.get("map", (mesh_key(area), levels), lambda: _build_map(mesh, levels))


def _build_map(mesh: pv.PolyData, levels: int):
    if levels:
        mesh = mesh.subdivide(levels, "linear")
    faces = triangles(mesh)
    corners = np.asarray(mesh.points, dtype=float)[faces]
    order = _morton_order(corners.mean(axis=1))
    corners = corners[order]
    cum = np.cumsum(triangle_areas(mesh)[order])
    corners.flags.writeable = cum.flags.writeable = False
    return corners, cum


def sample_attachment_points(area: pv.PolyData, count: int, rng: np.random.Generator,
                             cache: EngineCache | None = None) -> np.ndarray:
    """Area-weighted stratified attachment points (thesis 5.2).

    Every triangle owns a share of a map in proportion to its area; the map
    is cut into ``count`` equal strata and the triangle at the start of each
    stratum receives one point at random barycentric coordinates. Unlike the
    thesis we lay the triangles out along a Z-order curve first, so that
    consecutive strata are neighbours in space whatever order the mesh's
    triangles come in; and a coarse patch is subdivided until no triangle
    holds more than about two strata.

    Parameters
    ----------
    area : pyvista.PolyData
        Area patch.
    count : int
        Number of points.
    rng : numpy.random.Generator
    cache : EngineCache, optional
        Keeps the triangle map between calls (its ``map`` store).

    Returns
    -------
    (count, 3) ndarray
    """
    if count <= 0:
        return np.empty((0, 3))
    corners, cum = _stratified_map(area, count, cache)
    starts = np.arange(count) * (cum[-1] / count)
    chosen = np.minimum(np.searchsorted(cum, starts, side="right"), len(cum) - 1)
    r1, r2 = rng.random(count), rng.random(count)
    s = np.sqrt(r1)
    w = np.column_stack([1 - s, s * (1 - r2), s * r2])
    return np.einsum("ki,kij->kj", w, corners[chosen])
