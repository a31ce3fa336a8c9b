"""Stage 1 (thesis 5.2): cut attachment areas out of bones, sample attachment points.

:func:`cut_out_area` checks the outline, puts its points in order along the
bone and has the area cut along the ring (:mod:`musclegui.core.method.cut`).
Only an outline that is not closed, or one without a bone, is triangulated
instead, as the thesis suggests. :func:`sample_attachment_points` spreads the
attachment points over the cut area.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import pyvista as pv

from musclegui.core.errors import InputError, Notice
from musclegui.core.cache import EngineCache, RunCache, array_key
from musclegui.core.mesh.closest import cell_locator, closest_points
from musclegui.core.mesh.geometry import zorder
from musclegui.core.mesh.meshdata import random_in_triangles, surface_arrays, triangle_areas
from musclegui.core.mesh.planefit import principal_axes
from musclegui.core.mesh.rings import untangle_outline, view_coords
from musclegui.core.method.cut import _cut, _CutFailed

__all__ = ["AreaCut", "cut_out_area", "cached_cut_out_area", "sample_attachment_points"]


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
        return float(triangle_areas(*surface_arrays(self.mesh)).sum())


# The fallback triangulation keeps at most this many outline points and about this many grid points.
_TRIANGULATED_POINTS = 400
_TRIANGULATED_GRID = 4000


def thinned(outline: np.ndarray) -> np.ndarray:
    """Every n-th point of an outline, so that at most :data:`_TRIANGULATED_POINTS` remain."""
    step = int(np.ceil(len(outline) / _TRIANGULATED_POINTS))
    return outline if step <= 1 else outline[::step]


def _triangulate_outline(outline: np.ndarray, bone: pv.PolyData | None) -> pv.PolyData:
    """Triangulate the outline's own polygon, then lay it onto the bone.

    The polygon is projected onto its best-fit plane, filled with a regular
    grid of interior points so the patch can follow a curved bone, Delaunay
    triangulated with the outline as its boundary, and each vertex is moved
    to the closest point on the bone. The winding test costs grid points
    times outline points, so a dense outline is thinned to
    :data:`_TRIANGULATED_POINTS` points first (see :func:`thinned`) and the
    grid kept to about :data:`_TRIANGULATED_GRID` points.
    """
    outline = thinned(outline)
    centre, axes = principal_axes(outline)
    axes = axes[:2]
    uv = (outline - centre) @ axes.T
    edge = np.linalg.norm(np.diff(np.vstack([uv, uv[:1]]), axis=0), axis=1)
    lo, hi = uv.min(0), uv.max(0)
    step = max(np.median(edge), float(np.sqrt(np.prod(hi - lo) / _TRIANGULATED_GRID)), 1e-9)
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
        patch.points = closest_points(cell_locator(bone), xyz)[0]
    return patch.clean()


def cut_out_area(bone: pv.PolyData | None, outline: np.ndarray, label: str = "outline") -> AreaCut:
    """Cut the attachment area enclosed by ``outline`` out of ``bone``.

    Parameters
    ----------
    bone : pyvista.PolyData or None
        Bone surface. ``None`` triangulates the outline directly.
    outline : (k, 3) array
        Ring of points on the bone (implicitly closed; a repeated first point
        at the end is ignored). Points out of order along the ring are put
        in order along the bone's surface, with a notice.
    label : str
        Name used in notices, e.g. the outline's file name.

    Returns
    -------
    AreaCut
        The patch, whose boundary follows the ring; ``fallback`` is True when
        the outline had to be triangulated instead (no bone, or an outline
        that is not closed), and ``reason`` says why.
    """
    outline = np.asarray(outline, dtype=float).reshape(-1, 3)
    if len(outline) > 3 and np.allclose(outline[0], outline[-1]):
        outline = outline[:-1]
    if len(outline) < 3:
        raise InputError(f"an outline needs at least 3 points, got {len(outline)}", label)
    if not np.isfinite(outline).all():
        raise InputError("the outline has NaN or infinite coordinates", label)
    # A point clicked twice in a row is one point (it would make a zero-length edge).
    step = np.linalg.norm(np.diff(outline, axis=0), axis=1)
    outline = outline[np.concatenate([[True], step > 1e-12 * max(float(np.ptp(outline, axis=0).max()), 1e-300)])]
    if len(outline) < 3:
        raise InputError(f"an outline needs at least 3 distinct points, got {len(outline)}", label)
    uv = view_coords(outline)
    perimeter = float(np.linalg.norm(np.roll(uv, -1, axis=0) - uv, axis=1).sum())
    x, y = uv[:, 0], uv[:, 1]
    if 0.5 * abs(x @ np.roll(y, -1) - y @ np.roll(x, -1)) <= 1e-9 * perimeter ** 2:
        raise InputError(f"the outline encloses no area: its {len(outline)} points lie on a line", label)
    outline, untangled = untangle_outline(outline, label)
    result = _cut_or_fall_back(bone, outline, label)
    result.notices[:0] = untangled
    # The clip leaves each triangle its own corners: merged, so that the patch written as aa#/ba#
    # reads back without a "merged duplicate points" notice (triangles and their order unchanged).
    result.mesh = result.mesh.clean(tolerance=0.0, absolute=True, lines_to_points=False, polys_to_lines=False,
                                    strips_to_polys=False)
    return result


def _thinned_note(outline: np.ndarray) -> str:
    kept = len(thinned(outline))
    return "" if kept == len(outline) else f" (thinned from {len(outline)} to {kept} points for that)"


def _cut_or_fall_back(bone: pv.PolyData | None, outline: np.ndarray, label: str) -> AreaCut:
    if bone is None or bone.n_cells == 0:
        mesh = _triangulate_outline(outline, None)
        return AreaCut(mesh, True, "no bone given", [Notice(
            "area-triangulated", f"{label}: no bone, the outline itself was triangulated as the area"
            + _thinned_note(outline))])
    edges = np.linalg.norm(np.diff(outline, axis=0), axis=1)
    closing = float(np.linalg.norm(outline[0] - outline[-1]))
    if len(edges) >= 3 and closing > 4.0 * np.median(edges):
        reason = (f"the outline is not closed: its last point is {closing:.3g} from its first, "
                  f"{closing / np.median(edges):.0f} times its usual point spacing")
        mesh = _triangulate_outline(outline, bone)
        return AreaCut(mesh, True, reason, [Notice(
            "area-fallback", f"{label}: {reason}; the outline itself was triangulated as the area instead"
            + _thinned_note(outline))])
    try:
        mesh, notices = _cut(bone, outline, label)
        return AreaCut(mesh, notices=notices)
    except _CutFailed as exc:
        # Not expected for a closed ring on a bone (there is no known case);
        # kept so that a surprise still gives an area and says so.
        reason = str(exc)
        mesh = _triangulate_outline(outline, bone)
        return AreaCut(mesh, True, reason, [Notice(
            "area-fallback", f"{label}: could not cut the area out of the bone ({reason}); "
            "the outline itself was triangulated as the area instead")])


def cached_cut_out_area(bone: pv.PolyData | None, outline: np.ndarray, label: str = "outline",
                        cache: EngineCache | RunCache | None = None) -> AreaCut:
    """:func:`cut_out_area`, kept in ``cache`` (its ``cut`` store) by the content of bone and outline.

    The label is part of the key because it is part of the notices. The
    patch handed out is a copy, so a caller who edits it does not change
    what the next run is given.
    """
    if cache is None:
        return cut_out_area(bone, outline, label)
    key = (cache.mesh_key(bone), array_key(np.asarray(outline, dtype=float)), label)
    kept = cache.get("cut", key, lambda: cut_out_area(bone, outline, label))
    return replace(kept, mesh=kept.mesh.copy(deep=True), notices=list(kept.notices))


def _morton_order(centroids: np.ndarray) -> np.ndarray:
    """Order points along a Z-order curve over their bounding box."""
    lo = centroids.min(0)
    return zorder((centroids - lo) / np.maximum(centroids.max(0) - lo, 1e-30))


def _stratified_map(area: pv.PolyData, count: int, cache: EngineCache | RunCache | None = None):
    """Triangle corners in Z-order and their cumulative areas, kept in ``cache`` per area and density.

    The arrays are read-only: they are shared by every run that hits. The key is the area's
    content and ``count``, which decide everything else, so a hit reads nothing of the mesh
    (live mode asks at every run).
    """
    if cache is None:
        return _map_for(area, count)
    return cache.get("map", (cache.mesh_key(area), int(count)), lambda: _map_for(area, count))


def _map_for(area: pv.PolyData, count: int):
    mesh = area if area.is_all_triangles else area.triangulate()
    levels = 0
    a = triangle_areas(*surface_arrays(mesh))
    if a.size == 0 or a.sum() <= 0:
        raise InputError("the attachment area has no surface")
    # Each linear subdivision quarters the triangles; stop once none holds more than ~2 strata.
    while levels < 4 and a.max() / 4 ** levels > 2.0 * a.sum() / count:
        levels += 1
    return _build_map(mesh, levels)


def _build_map(mesh: pv.PolyData, levels: int):
    if levels:
        mesh = mesh.subdivide(levels, "linear")
    points, faces = surface_arrays(mesh)
    corners = points[faces]
    order = _morton_order(corners.mean(axis=1))
    corners = corners[order]
    cum = np.cumsum(triangle_areas(points, faces)[order])
    corners.flags.writeable = cum.flags.writeable = False
    return corners, cum


def sample_attachment_points(area: pv.PolyData, count: int, rng: np.random.Generator,
                             cache: EngineCache | RunCache | None = None) -> np.ndarray:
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
    return random_in_triangles(corners[chosen], rng)
