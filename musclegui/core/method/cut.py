"""Stage 1's cut (thesis 5.2): the attachment area a ring of outline points encloses on a bone.

The thesis cuts along shortest mesh-edge paths between the outline points and
keeps the smaller side. We keep its flood fill (smaller side wins) but cut
along the ring itself: the triangles the ring crosses are refined near it and
clipped at zero of a signed distance to the ring, so the patch boundary follows
the clicked polyline on any mesh, slivers included (see :func:`_cut`). A hole
of the bone inside the area is filled for the cut. The checks on the outline,
the fallback triangulation and the cache are the caller's,
:func:`musclegui.core.method.areas.cut_out_area`; line attachments reuse the
refinement and the clip (:mod:`musclegui.core.method.lines`).
"""

from __future__ import annotations

import numpy as np
import pyvista as pv
from musclegui.core import vtk_classes as vtk
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from musclegui.core.errors import Notice
from musclegui.core.mesh.closest import cell_locator, closest_points
from musclegui.core.mesh.meshdata import edge_keys, edge_table, face_normals, faces_of, surface_arrays, triangle_areas
from musclegui.core.mesh.planefit import principal_axes
from musclegui.core.mesh.holes import boundary_loops, fan_triangles, hole_centres
from musclegui.core.mesh.rings import inside_ring


# The soup near the ring is refined until its edges are at most perimeter / this:
# the clipped boundary then stays within a small fraction of that of the ring at
# the ring's corners (it is exact along straight stretches of the ring).
_RING_DIVISIONS = 60
# At a ring corner turning by t radians the clip rounds the corner off by about
# the triangle size times t: triangles there are refined until that is at most
# this fraction of the size above.
_CORNER_TOLERANCE = 1.0 / 8.0
# The cut first works on the triangles within this many ring-box diagonals of the ring.
_CROP_MARGIN = 0.5
# A soup triangle whose normal is more than ~120 degrees from the bone's normal
# at the ring belongs to another face (a thin plate's far side), not the area.
_FACING_AWAY = -0.5
# Rounds of filling gaps between ring samples that fall in non-neighbouring triangles.
_GAP_ROUNDS = 12


def _soup(tris: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points and faces of a triangle soup given as (T, 3, 3) corners, for :mod:`.meshdata`."""
    return tris.reshape(-1, 3), np.arange(3 * len(tris)).reshape(-1, 3)


def _soup_normals(tris: np.ndarray) -> np.ndarray:
    return face_normals(*_soup(tris))


def _soup_area(tris: np.ndarray) -> float:
    return float(triangle_areas(*_soup(tris)).sum())


def _ring_at(ring: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Points on the closed polyline ``ring`` at parameters ``tau`` (segment index + fraction)."""
    k = len(ring)
    i = np.floor(tau).astype(np.int64) % k
    f = (tau - np.floor(tau))[:, None]
    return ring[i] + f * (ring[(i + 1) % k] - ring[i])


def _shares_edge(fa: np.ndarray, fb: np.ndarray) -> np.ndarray:
    return (fa[:, :, None] == fb[:, None, :]).sum(axis=(1, 2)) >= 2


def _ring_samples(locator, faces: np.ndarray, ring: np.ndarray, step: float):
    """Dense samples of the ring moved onto the bone, and the triangle of each.

    Consecutive samples end up in the same triangle or in two triangles sharing
    an edge (gaps are halved until they do, up to ``_GAP_ROUNDS`` times), so
    the triangles they fall in form a closed strip along the ring whatever the
    triangles' shape: thin slivers cannot be jumped over.
    """
    k = len(ring)
    seg = np.linalg.norm(np.roll(ring, -1, axis=0) - ring, axis=1)
    n = np.maximum(np.ceil(seg / step).astype(np.int64), 1)
    tau = np.repeat(np.arange(k), n) + (np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)) / np.repeat(n, n)
    pos, cells, _ = closest_points(locator, _ring_at(ring, tau))
    for _ in range(_GAP_ROUNDS):
        nxt = np.roll(cells, -1)
        ok = (cells == nxt) | _shares_edge(faces[cells], faces[nxt])
        if ok.all():
            break
        bad = np.flatnonzero(~ok)
        t2 = np.roll(tau, -1)
        t2[-1] += k
        mid = ((tau[bad] + t2[bad]) / 2) % k
        p_mid, c_mid, _ = closest_points(locator, _ring_at(ring, mid))
        tau = np.concatenate([tau, mid])
        order = np.argsort(tau, kind="stable")
        tau, pos, cells = tau[order], np.concatenate([pos, p_mid])[order], np.concatenate([cells, c_mid])[order]
    return pos, cells


def _refine_near(tris: np.ndarray, tree: cKDTree, size: float, gap: float, corners: cKDTree | None = None,
                 corner_size: np.ndarray | None = None, max_rounds: int = 64) -> np.ndarray:
    """Bisect the longest edge of every triangle the ring may cross until it is at most ``size``.

    ``tree`` holds the ring's samples, ``gap`` their spacing: a triangle may
    hold the ring if a sample lies within its radius plus ``gap``.

    Near the ring's ``corners`` the triangles are refined further, to
    ``corner_size`` (one per corner): the signed distance has a kink there
    that linear interpolation over a triangle rounds off by about the
    triangle's size times the turn. Works on a triangle soup, so it need not keep the mesh
    conforming: only the triangles the ring passes near are split, and a
    sliver much longer than the ring costs splits along the ring only.
    Hand-written because VTK's subdivision filters refine whole triangles
    (a sliver 100 times the ring's size would become millions of triangles)
    and take no region.
    """
    done = []
    for _ in range(max_rounds):
        lens = np.linalg.norm(tris[:, [1, 2, 0]] - tris, axis=2)  # edge i runs from vertex i to i+1
        longest = lens.max(axis=1)
        centre = tris.mean(axis=1)
        radius = np.linalg.norm(tris - centre[:, None], axis=2).max(axis=1)
        dist, _ = tree.query(centre)
        split = (longest > size) & (dist < radius + gap)  # the ring may pass through it
        if corners is not None:
            d_corner, which = corners.query(centre)
            split |= (longest > corner_size[which]) & (d_corner < radius + corner_size[which])
        if not split.any():
            break
        done.append(tris[~split])
        t = tris[split]
        roll = (np.argmax(lens[split], axis=1)[:, None] + np.arange(3)) % 3
        t = np.take_along_axis(t, roll[:, :, None], axis=1)  # longest edge is now 0 -> 1
        mid = 0.5 * (t[:, 0] + t[:, 1])
        tris = np.concatenate([np.stack([t[:, 0], mid, t[:, 2]], axis=1), np.stack([mid, t[:, 1], t[:, 2]], axis=1)])
    return np.concatenate(done + [tris])


def _clip_below_zero(tris: np.ndarray, values: np.ndarray) -> pv.PolyData:
    """The part of a triangle soup where the per-vertex ``values`` are negative (vtkClipPolyData)."""
    m = len(tris)
    soup = pv.PolyData(tris.reshape(-1, 3), faces=np.column_stack([np.full(m, 3), np.arange(3 * m).reshape(-1, 3)]).ravel())
    soup.point_data.set_scalars(np.asarray(values, dtype=float), "side")
    clip = vtk.vtkClipPolyData()
    clip.SetInputData(soup)
    clip.SetValue(0.0)
    clip.InsideOutOn()
    clip.Update()
    return pv.wrap(clip.GetOutput())


def _boundary_loops(edges: np.ndarray):
    """Label each boundary edge with the loop (connected chain of edges) it belongs to."""
    used, inv = np.unique(edges.ravel(), return_inverse=True)
    inv = inv.reshape(-1, 2)
    adj = coo_matrix((np.ones(len(inv)), (inv[:, 0], inv[:, 1])), shape=(len(used), len(used)))
    n, lab = connected_components(adj, directed=False)
    return n, lab[inv[:, 0]]


def _signed_distance(samples: np.ndarray, normal: np.ndarray):
    """A function giving, for points near the ring, their signed distance to it in the bone's tangent plane.

    ``samples`` is the ring on the bone (closed polyline), ``normal`` the
    bone's normal at each sample. The distance is to the closest of the two
    ring segments at the nearest sample; its sign comes from that segment's
    side (or from the average of both sides when the closest point is the
    sample itself, the pseudo-normal that makes the sign exact at corners).
    Positive is to the right of the ring seen from outside the bone. The
    normal component is dropped so that a ring lying a little off a curved
    bone still has its zero on the bone.

    Returns
    -------
    signed : callable
        ``signed(points) -> (values, nearest sample index)``.
    tree : scipy.spatial.cKDTree
        The samples' tree.
    """
    m = len(samples)
    nxt = np.roll(samples, -1, axis=0)
    seg_side = np.cross(nxt - samples, 0.5 * (normal + np.roll(normal, -1, axis=0)))
    seg_side /= np.maximum(np.linalg.norm(seg_side, axis=1, keepdims=True), 1e-300)
    vert_side = seg_side + np.roll(seg_side, 1, axis=0)
    vert_side /= np.maximum(np.linalg.norm(vert_side, axis=1, keepdims=True), 1e-300)
    tree = cKDTree(samples)
    # Per segment, once: its vector and its squared length (the same numbers each query computed).
    seg = nxt - samples
    seg_len2 = np.maximum(np.einsum("ij,ij->i", seg, seg), 1e-300)

    def signed(p):
        _, j = tree.query(p)
        nj = normal[j]
        best = np.full(len(p), np.inf)
        value = np.zeros(len(p))
        for s in ((j - 1) % m, j):  # the segments ending and starting at sample j
            a, d = samples[s], seg[s]
            t = np.clip(np.einsum("ij,ij->i", p - a, d) / seg_len2[s], 0.0, 1.0)
            off = p - (a + t[:, None] * d)
            off -= np.einsum("ij,ij->i", off, nj)[:, None] * nj
            dist = np.linalg.norm(off, axis=1)
            # The side: the segment's, or at either end of it the vertex's (its pseudo-normal).
            side = seg_side[s]
            before, after = t <= 0.0, t >= 1.0
            side[before] = vert_side[s[before]]
            side[after] = vert_side[(s[after] + 1) % m]
            sign = np.where(np.einsum("ij,ij->i", off, side) >= 0.0, 1.0, -1.0)
            closer = dist < best
            best = np.where(closer, dist, best)
            value = np.where(closer, sign * dist, value)
        return value, j

    return signed, tree


def _cut(bone: pv.PolyData, outline: np.ndarray, label: str) -> tuple[pv.PolyData, list[Notice]]:
    """Cut the area bounded by ``outline`` out of ``bone``; the patch boundary follows the ring.

    1. The ring is sampled densely on the bone; the triangles it passes
       through, and their neighbours, form a closed strip (the band).
    2. The triangles off the band fall into connected parts; the parts on
       the far side of the band from the rest of the bone (the smaller side,
       as in the thesis) are inside and kept whole.
    3. Holes of the bone inside the area are filled (fan triangles).
    4. The band is refined near the ring and clipped at zero of a signed
       distance to the ring, measured in the bone's tangent plane; the
       triangles that face away from the ring's surface count as outside.

    The inside side of the ring's distance is the side of the kept parts;
    with none (an area within the band), a ring seen counter-clockwise from
    outside the bone encloses its left, and a ring round a bone (its normals
    cancel out) keeps the smaller of its two sides. The work is done on the
    triangles near the ring; only when the inside reaches beyond them (a ring
    round a bone's end) is the whole bone used.
    """
    tri = bone if bone.is_all_triangles else bone.triangulate()
    points = np.asarray(tri.points, dtype=float)
    faces = faces_of(tri)
    if not len(faces):
        raise _CutFailed("the bone has no triangles")
    points, faces, filled = _fill_holes_at_ring(points, faces, outline, label)
    perimeter = float(np.linalg.norm(np.roll(outline, -1, axis=0) - outline, axis=1).sum())
    lo, hi = outline.min(axis=0), outline.max(axis=0)
    margin = _CROP_MARGIN * float(np.linalg.norm(hi - lo)) + 2.0 * perimeter / _RING_DIVISIONS
    # Triangles whose boxes meet the ring's box grown by the margin. Each vertex
    # gets a bit per axis and side it lies beyond; a triangle misses the box
    # when its three vertices share a bit. One byte a vertex: much less memory
    # traffic than gathering the (T, 3, 3) corners.
    beyond = np.zeros(len(points), dtype=np.uint8)
    for axis in range(3):
        beyond |= (points[:, axis] < lo[axis] - margin).astype(np.uint8) << (2 * axis)
        beyond |= (points[:, axis] > hi[axis] + margin).astype(np.uint8) << (2 * axis + 1)
    crop = (beyond[faces[:, 0]] & beyond[faces[:, 1]] & beyond[faces[:, 2]]) == 0
    if crop.any() and not crop.all():
        done = _cut_region(points, faces, crop, outline, perimeter, margin, label)
        if done is not None:
            return done[0], filled + done[1]
    patch, notices = _cut_region(points, faces, np.ones(len(faces), dtype=bool), outline, perimeter, np.inf, label)
    return patch, filled + notices


def _fill_holes_at_ring(points: np.ndarray, faces: np.ndarray, outline: np.ndarray, label: str):
    """Fan-fill the bone's holes that the ring encloses in part, so that the cut clips them like bone.

    A hole wholly inside the area is filled by the cut itself (step 3 of
    :func:`_cut`); one the ring passes over would be left half open there,
    the patch then missing the part of the hole inside the ring, or (filled
    whole) reaching beyond the ring. Holes with a vertex inside the ring (in
    its best-fit plane, near that plane) and all their vertices near the ring
    are filled here, on a copy, before the cut. Hand-written for the same
    reason as step 3: the fill must stay on the bone's side of each edge and
    be clipped with the rest, which vtkFillHolesFilter's output does not tell.

    Returns
    -------
    points, faces : ndarray
        The bone with the fans added (the input arrays when nothing was filled).
    notices : list of Notice
    """
    _, keys = edge_keys(faces, len(points))
    # Closed (every edge twice, the usual bone after the repair on load): nothing to fill, and
    # one sort of the keys is all it costs.
    k = np.sort(keys)
    if len(k) % 2 == 0 and np.array_equal(k[0::2], k[1::2]):
        return points, faces, []
    directed, loop, n_loops, _ = boundary_loops(faces, len(points), edge_table(faces, len(points)))
    if not n_loops:
        return points, faces, []
    centre, axes = principal_axes(outline)  # thin SVD: a full one is n x n (1 GB for 11,000 points)
    size = float(np.linalg.norm(np.ptp(outline, axis=0)))
    normal = axes[2]
    ends = points[directed[:, 0]]
    near_plane = np.abs((ends - centre) @ normal) <= 0.25 * size
    enclosed = inside_ring(ends, outline) & near_plane
    local = np.linalg.norm(ends - centre, axis=1) <= size
    reaches = np.zeros(n_loops, dtype=bool)
    np.logical_or.at(reaches, loop, enclosed)
    whole = np.ones(n_loops, dtype=bool)
    np.logical_and.at(whole, loop, local)
    # Holes wholly inside the ring are left to the cut's own step 3, which says so the same way.
    inside_all = np.ones(n_loops, dtype=bool)
    np.logical_and.at(inside_all, loop, enclosed)
    ids = np.flatnonzero(reaches & whole & ~inside_all)
    if not len(ids):
        return points, faces, []
    hub, count = hole_centres(points, directed, loop, n_loops)
    hub, count = hub[ids], count[ids]
    fans = fan_triangles(len(points), directed, loop, ids)
    new_points = np.vstack([points, hub])
    area = np.bincount(fans[:, 2] - len(points), weights=triangle_areas(new_points, fans), minlength=len(ids))
    notices = []
    for h in range(len(ids)):
        x, y, z = hub[h]
        notices.append(Notice("area-hole-filled",
                              f"{label}: the bone has a hole of {count[h]} edges across the outline around "
                              f"({x:.1f}, {y:.1f}, {z:.1f}); it was filled for the cut "
                              f"({area[h]:.3g} of surface)"))
    return new_points, np.vstack([faces, fans]), notices


def _cut_region(points, faces, crop, outline, perimeter, margin, label):
    """:func:`_cut` on the triangles ``crop``; None when the answer needs the whole bone."""
    partial = not crop.all()
    F = faces[crop]
    nf, npts = len(F), len(points)
    # Vertices on the crop's cut, where the rest of the bone goes on: used by
    # more triangles of the bone than of the crop (bincount: no (T, 3) copy).
    outer = np.zeros(npts, dtype=bool)
    if partial:
        outer = np.bincount(faces.ravel(), minlength=npts) > np.bincount(F.ravel(), minlength=npts)
    region = pv.PolyData(points, faces=np.column_stack([np.full(nf, 3), F]).ravel())
    locator = cell_locator(region)
    ring = closest_points(locator, outline)[0]
    if partial and np.linalg.norm(ring - outline, axis=1).max() > 0.5 * margin:
        return None  # the outline is far from the bone: its closest points may lie outside the crop
    size = perimeter / _RING_DIVISIONS
    edge = float(np.median(np.linalg.norm(points[F[:, 0]] - points[F[:, 1]], axis=1)))
    step = max(min(size, 0.5 * edge), perimeter / 20000.0)
    samples, cells = _ring_samples(locator, F, ring, step)

    # 1. The band: the triangles the ring passes through and their neighbours.
    touched = np.zeros(npts, dtype=bool)
    touched[F[np.unique(cells)]] = True
    band = touched[F].any(axis=1)

    # 2. Parts of the rest, connected through edges off the band.
    e_dir, key = edge_keys(F, npts)
    e = np.sort(e_dir, axis=1)
    owner = np.tile(np.arange(nf), 3)
    order = np.argsort(key, kind="stable")
    key, owner, e, e_dir = key[order], owner[order], e[order], e_dir[order]
    same = key[1:] == key[:-1]
    a, b = owner[:-1][same], owner[1:][same]
    off = ~band[a] & ~band[b]
    n_comp, labels = connected_components(coo_matrix((np.ones(off.sum()), (a[off], b[off])), shape=(nf, nf)),
                                          directed=False)
    mixed = band[a] != band[b]
    touching = np.unique(labels[np.where(band[a], b, a)[mixed]])
    areas = triangle_areas(points, F)
    comp_area = np.bincount(labels, weights=areas, minlength=n_comp)
    reach = np.zeros(n_comp, dtype=bool)
    if partial:
        reach[labels[outer[F].any(axis=1) & ~band]] = True
    if partial and len(touching) >= 2 and reach[touching].all():
        return None  # both sides of the ring go on beyond the crop: decide on the whole bone
    if len(touching) >= 2 and reach[touching].any():
        inside = touching[~reach[touching]]
    elif len(touching) >= 2:
        inside = np.setdiff1d(touching, [touching[np.argmax(comp_area[touching])]])
    else:
        inside = touching[:0]  # the area lies within the band
    kept = np.isin(labels, inside) & ~band

    # 3. Holes of the bone inside the area (all their edges on kept or band triangles).
    notices: list[Notice] = []
    fills = np.empty((0, 3, 3))
    single = np.ones(len(key), dtype=bool)
    single[1:] &= ~same
    single[:-1] &= ~same
    single &= ~outer[e].any(axis=1)
    if single.any():
        n_loops, loop = _boundary_loops(e[single])
        own = owner[single]
        ok_edge = kept[own] | band[own]
        ok_loop = np.bincount(loop, weights=~ok_edge, minlength=n_loops) == 0
        fill = ok_loop[loop]
        if fill.any():
            d = e_dir[single][fill]
            lp = loop[fill]
            centre, count = hole_centres(points, d, lp, n_loops)
            # Reversed edge + loop centre: the fan is wound like the triangles around it.
            fills = np.stack([points[d[:, 1]], points[d[:, 0]], centre[lp]], axis=1)
            fan_area = triangle_areas(*_soup(fills))
            for h in np.flatnonzero(count):
                x, y, z = centre[h]
                notices.append(Notice("area-hole-filled",
                                      f"{label}: the bone has a hole of {count[h]} edges inside the area around "
                                      f"({x:.1f}, {y:.1f}, {z:.1f}); it was filled for the cut "
                                      f"({fan_area[lp == h].sum():.3g} of surface)"))

    # 4. The signed distance to the ring, in the bone's tangent plane at the ring.
    normal = face_normals(points, F[cells])
    signed, tree = _signed_distance(samples, normal)
    inner = np.zeros(npts, dtype=bool)  # vertices between the kept part and the band
    inner[F[kept]] = True
    on_band = np.zeros(npts, dtype=bool)
    on_band[F[band]] = True
    inner &= on_band
    vote = 0.0
    if inner.any():
        vote = float(np.sign(signed(points[inner])[0]).sum())
    if vote == 0.0 and len(touching) < 2:
        # No inside part off the band. A ring seen counter-clockwise from
        # outside the bone encloses its left, if "seen from outside" means
        # something: not for a ring round a bone, whose normals cancel out.
        swept = np.cross(samples, np.roll(samples, -1, axis=0)).sum(axis=0)
        mean_normal = normal.mean(axis=0)
        agree = swept @ mean_normal / max(np.linalg.norm(swept) * np.linalg.norm(mean_normal), 1e-300)
        if np.linalg.norm(mean_normal) > 0.5 and abs(agree) > 0.5:
            vote = -1.0 if agree > 0 else 1.0
        elif partial:
            return None  # decide on the whole bone, where both sides are whole
    elif vote == 0.0:
        vote = 1.0  # the inner vertices sit on the ring itself: any side is the same

    seg = np.roll(ring, -1, axis=0) - ring
    seg /= np.maximum(np.linalg.norm(seg, axis=1, keepdims=True), 1e-300)
    turn = np.arccos(np.clip(np.einsum("ij,ij->i", seg, np.roll(seg, 1, axis=0)), -1.0, 1.0))
    corner_size = size * _CORNER_TOLERANCE / np.maximum(turn, 1e-12)
    sharp = corner_size < size
    soup = _refine_near(np.concatenate([points[F[band]], fills]), tree, size, step,
                        cKDTree(ring[sharp]) if sharp.any() else None, corner_size[sharp])
    # Only the soup triangles the ring may pass through are clipped; the others
    # are wholly on one side, told by their centre.
    centre = soup.mean(axis=1)
    reach = np.linalg.norm(soup - centre[:, None], axis=2).max(axis=1)
    crossing = tree.query(centre)[0] <= reach + step
    far_value, j = signed(centre[~crossing])
    far_facing = np.einsum("ij,ij->i", _soup_normals(soup[~crossing]), normal[j]) >= _FACING_AWAY
    near = soup[crossing]
    flat = near.reshape(-1, 3)
    near_value, j = signed(flat)
    away = np.einsum("ij,ij->i", np.repeat(_soup_normals(near), 3, axis=0), normal[j]) < _FACING_AWAY

    def side(inside_sign: float):
        whole_soup = soup[~crossing][(inside_sign * far_value < 0.0) & far_facing]
        value = inside_sign * near_value
        value[away] = np.abs(value[away]) + perimeter  # another face of the bone, not the area
        rim = _clip_below_zero(near, value) if len(near) else pv.PolyData()
        return whole_soup, rim

    if vote != 0.0:
        whole_soup, rim = side(-np.sign(vote))
    else:  # the smaller side wins, as for the parts off the band
        options = [side(sign) for sign in (1.0, -1.0)]
        whole_soup, rim = min(options,
                              key=lambda o: _soup_area(o[0]) + float(triangle_areas(*surface_arrays(o[1])).sum()))

    whole = F[kept]
    used, inv = np.unique(whole, return_inverse=True)
    n0, n1 = len(used), len(used) + 3 * len(whole_soup)
    rim_faces = faces_of(rim) + n1 if rim.n_cells else np.empty((0, 3), dtype=np.int64)
    all_points = np.vstack([points[used], whole_soup.reshape(-1, 3), np.asarray(rim.points, dtype=float).reshape(-1, 3)])
    all_faces = np.vstack([inv.reshape(-1, 3), np.arange(n0, n1).reshape(-1, 3), rim_faces])
    if not len(all_faces):
        raise _CutFailed("the ring encloses no part of the bone")
    patch = pv.PolyData(all_points, faces=np.column_stack([np.full(len(all_faces), 3), all_faces]).ravel())
    return patch, notices


class _CutFailed(Exception):
    pass
