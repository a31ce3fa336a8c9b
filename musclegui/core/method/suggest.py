"""Suggested guide fibres: a harmonic field between the attachment areas, traced over the top surface.

Drawing the guides is the user's main labour. The Laplacian-field methods of
the muscle-modelling literature (Choi & Blemker 2013; Handsfield et al. 2017)
take fibre directions from a harmonic field that is 0 on the origin and 1 on
the insertion. We solve that field on the muscle's surface and use it only to
*seed* the thesis's method: its level sets run across the muscle, so points
spread evenly across the top part of every level set, joined from level to
level, give guides that run START→END, in order across the surface. The
person then edits them like drawn guides.

How the pieces are chosen (see docs/decisions.md, "Suggested guides"):

* **Field.** Cotangent Laplacian of the surface (weights clamped at zero so
  the discrete maximum principle holds on obtuse triangles), Dirichlet 0 on
  the muscle vertices that meet a START area and 1 on those that meet an END
  area, one sparse LU solve (``scipy.sparse.linalg.splu``, symmetric mode;
  :mod:`musclegui.core.mesh.laplacian`).
* **Where the muscle meets an area.** The vertices closest to the area's patch
  (the cut area, or the outline when no patch is at hand): within
  ``max(1 mm, 2 % of the muscle's size)`` of the closest one. A real insertion
  often sits a few millimetres off the muscle, where its tendon runs; taking
  the closest band still anchors the field there.
* **Top face.** ``top`` is the outward normal of the face to draw on (the
  direction towards the viewer). Without it, the broad faces are the two
  senses of the dominant direction of the area-weighted normal scatter matrix
  ``sum a n nᵀ`` (its largest eigenvector: the two broad faces of a flat
  muscle both contribute to it, the narrow sides and ends little). Guides are
  traced on both; the face whose guides stay over deep muscle along more of
  its length wins, then the one whose guides the method fills better in a
  quick trial decomposition, then the face farther from the bones (the deep
  face of a muscle lies on bone).
* **Heads.** On the level where the top part splits into the most pieces, each
  piece is a head; guides are shared among the heads in proportion to their
  widths (largest remainders). On every other level each head is found again
  by its position across the muscle, and heads that have merged share their
  piece in proportion to those widths, so guides never jump from head to head.
"""

from __future__ import annotations

import numpy as np
import pyvista as pv
from musclegui.core import vtk_classes as vtk
from scipy.spatial import cKDTree

from musclegui.core.mesh.closest import cell_locator, closest_points
from musclegui.core.errors import InputError
from musclegui.core.mesh.geometry import MeshQuery
from musclegui.core.mesh.laplacian import harmonic_field
from musclegui.core.mesh.meshdata import faces_of, triangle_areas
from musclegui.core.model import MuscleCase, Side
from musclegui.core.mesh.polyline import arc_length, point_at, resample

#: Fraction of the field's range on the top face left out at each end.
LEVEL_INSET = 0.04
#: Fraction of each head's width left free at its two edges.
WIDTH_MARGIN = 0.1
#: ... and at an edge it shares with another head: the muscle thins towards the cleft between two
#: heads, and a guide on that slope puts the split's edge next to it (``split-at-guide``).
INNER_MARGIN = 0.25
#: A level-set point belongs to the top face when its normal's cosine to ``top`` exceeds this.
TOP_COSINE = 0.5
#: Pieces of a level set shorter than this fraction of the longest piece on that level are ignored.
MIN_PIECE = 0.1
#: Dips of the top face shorter than this fraction of the level set's loop are bridged.
DIP_FRACTION = 0.1
#: Each contact band keeps its part within this fraction of the muscle's length from the band's far end.
FAR_END = 0.1
#: The second broad face replaces the first only when its trial puts this larger a fraction of points inside.
TRIAL_MARGIN = 0.005
#: Contact vertices whose normal's cosine to ``top`` is below this lie on the deep face.
DEEP_COSINE = -0.5
#: Guides end where the muscle below them is thinner than this many mm ...
MIN_DEPTH = 2.0
#: ... or than this fraction of the median depth below the guides.
DEPTH_FRACTION = 0.2


def _area_points(area) -> np.ndarray:
    """Points standing for an attachment area: its outline and the disc it bounds, or its cut patch.

    The outline the user clicked comes first, so a suggestion does not change
    once a run has cached the cut area beside it.
    """
    if area.outline is not None and len(area.outline):
        ring = np.asarray(area.outline, dtype=float)
        centre = ring.mean(axis=0)
        t = np.linspace(0.0, 1.0, 5)[:, None, None]
        return (centre + t * (ring - centre)).reshape(-1, 3)
    if area.area is not None and area.area.n_points:
        patch = area.area
        faces = faces_of(patch)
        pts = np.asarray(patch.points, dtype=float)
        return np.concatenate([pts, pts[faces].mean(axis=1)]) if len(faces) else pts
    raise InputError(f"{area.label} has neither an outline nor a cut area, so guides cannot be suggested")


def _contact_vertices(points: np.ndarray, area_pts: np.ndarray, band: float) -> np.ndarray:
    d, _ = cKDTree(area_pts).query(points)
    return np.flatnonzero(d <= d.min() + band)


def _anchors(points: np.ndarray, up: np.ndarray, zero: np.ndarray,
             one: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where the field is held at 0 and 1: the contact bands, less the deep face.

    The deep face of a muscle lies on bone, so a broad origin such as the
    iliac fossa meets the muscle along much of it. Held at 0 there, the field
    stays nearly flat over half the muscle and its level sets follow the
    contact's rim instead of running across. A band that lies mostly on the
    deep face (cosine of its normals to ``top`` below ``DEEP_COSINE``) is
    therefore held only at its far end along the muscle, within ``FAR_END`` of
    the muscle's length from its extreme (where the top-surface fibres of
    such a muscle start: the iliac crest). Other bands lose only their deep
    vertices: a tendon plate inside the muscle (bipennate) meets it
    sideways along its whole length, and its fibres insert all along it.

    Parameters
    ----------
    points : (N, 3) ndarray
    up : (N,) ndarray
        Cosine of every vertex normal to the top direction.
    zero, one : int ndarray
        Contact vertices of the START and of the END areas.
    """
    t = points @ _unit(points[one].mean(axis=0) - points[zero].mean(axis=0))
    reach = FAR_END * float(np.ptp(t))

    def anchor(ids: np.ndarray, sign: float) -> np.ndarray:
        shallow = ids[up[ids] >= DEEP_COSINE]
        if 2 * len(shallow) >= len(ids):
            return shallow
        far = sign * t[ids] >= (sign * t[ids]).max() - reach
        return ids[far]

    return anchor(zero, -1.0), anchor(one, 1.0)


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v)
    return v / n if n > 0 else v


def _dominant_normal(points: np.ndarray, faces: np.ndarray) -> np.ndarray:
    a, b, c = points[faces[:, 0]], points[faces[:, 1]], points[faces[:, 2]]
    n = np.cross(b - a, c - a)  # length = twice the area: area-weighted
    norm = np.linalg.norm(n, axis=1)
    unit = n / np.maximum(norm, 1e-300)[:, None]
    scatter = (unit * norm[:, None]).T @ unit
    return np.linalg.eigh(scatter)[1][:, -1]


def _choose_top(case: MuscleCase, points, faces, vertex_normals) -> np.ndarray:
    d = _dominant_normal(points, faces)
    bones = [np.asarray(a.bone.points, dtype=float) for a in case.areas if a.bone is not None and a.bone.n_points]
    if bones:
        tree = cKDTree(np.concatenate(bones))
        cos = vertex_normals @ d
        up, down = cos > 0.7, cos < -0.7
        if up.any() and down.any():
            far_up = tree.query(points[up])[0].mean()
            far_down = tree.query(points[down])[0].mean()
            return d if far_up >= far_down else -d
    # No bones to tell the deep face: a fixed convention keeps the choice deterministic.
    return d if d[np.argmax(np.abs(d))] > 0 else -d


def _level_pieces(muscle: pv.PolyData, levels: np.ndarray, top: np.ndarray,
                  width_axis: np.ndarray) -> list[list[np.ndarray]]:
    """Per level, the pieces of its level set that lie on the top face, each ordered along ``width_axis``.

    One contour filter and one stripper for all levels: per level they cost
    several times more in VTK's pipeline overhead than in the work itself.
    """
    contour = vtk.vtkContourFilter()
    contour.SetInputData(muscle)
    contour.SetInputArrayToProcess(0, 0, 0, vtk.vtkDataObject.FIELD_ASSOCIATION_POINTS, "u")
    contour.ComputeScalarsOn()
    for k, level in enumerate(levels):
        contour.SetValue(k, level)
    stripper = vtk.vtkStripper()
    stripper.SetInputConnection(contour.GetOutputPort())
    stripper.JoinContiguousSegmentsOn()
    stripper.Update()
    out = pv.wrap(stripper.GetOutput())
    per_level: list[list[np.ndarray]] = [[] for _ in levels]
    if out.n_points == 0:
        return per_level
    pts = np.asarray(out.points, dtype=float)
    nrm = np.asarray(out.point_data["Normals"], dtype=float)
    nrm /= np.maximum(np.linalg.norm(nrm, axis=1), 1e-300)[:, None]
    value = np.asarray(out.point_data["u"], dtype=float)
    lines = np.asarray(out.lines)
    k = 0
    while k < len(lines):
        m = lines[k]
        ids = lines[k + 1:k + 1 + m]
        k += 1 + m
        piece = _line_piece(pts, nrm, ids, top, width_axis)
        if piece is not None:
            per_level[int(np.argmin(np.abs(levels - value[ids[0]])))].append(piece)
    return [_keep_pieces(pieces, width_axis) for pieces in per_level]


def _line_piece(pts, nrm, ids, top, width_axis) -> np.ndarray | None:
    """The top part of one level-set line, as (k, 6) points and normals, or None."""
    closed = len(ids) > 2 and ids[0] == ids[-1]
    if closed:
        ids = ids[:-1]
    on_top = nrm[ids] @ top > TOP_COSINE
    if not on_top.any():
        return None
    if closed and on_top.all():
        # A loop lying wholly on the top (a cap): open it at its first point across the width.
        run = np.roll(ids, -int(np.argmin(pts[ids] @ width_axis)))
    else:
        if closed:
            # Start the cycle at a point off the top so that no run wraps around.
            off = int(np.flatnonzero(~on_top)[0])
            ids, on_top = np.roll(ids, -off), np.roll(on_top, -off)
        run = _top_run(pts[ids], on_top, ids)
        if run is None:
            return None
    p = np.hstack([pts[run], nrm[run]])
    if p[-1, :3] @ width_axis < p[0, :3] @ width_axis:
        p = p[::-1]
    return p


def _keep_pieces(pieces: list[np.ndarray], width_axis: np.ndarray) -> list[np.ndarray]:
    """Drop slivers (shorter than ``MIN_PIECE`` of the longest) and order the rest across."""
    if not pieces:
        return []
    lengths = np.array([arc_length(p)[-1] for p in pieces])
    keep = lengths >= MIN_PIECE * lengths.max()
    pieces = [p for p, k in zip(pieces, keep) if k]
    pieces.sort(key=lambda p: float(p[:, :3].mean(axis=0) @ width_axis))
    return pieces


def _top_run(points: np.ndarray, on_top: np.ndarray, ids: np.ndarray) -> np.ndarray | None:
    """The top part of one level-set loop: its longest run on the top, across short dips.

    One piece per loop: a real muscle's top face has bumps and folds where the
    normal dips below the threshold for a few millimetres; taken as pieces of
    their own they would pass for heads. Heads are separate loops.
    """
    edges = np.diff(np.concatenate([[0], on_top.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    if not len(starts):
        return None
    arc = arc_length(points)
    perimeter = arc[-1] + np.linalg.norm(points[-1] - points[0])
    merged = [[starts[0], stops[0]]]
    for a, b in zip(starts[1:], stops[1:]):
        if arc[a] - arc[merged[-1][1] - 1] < DIP_FRACTION * perimeter:
            merged[-1][1] = b
        else:
            merged.append([a, b])
    lengths = [arc[b - 1] - arc[a] for a, b in merged]
    a, b = merged[int(np.argmax(lengths))]
    return ids[a:b] if b - a >= 2 else None


def _apportion(count: int, widths: np.ndarray) -> np.ndarray:
    """Largest-remainder shares of ``count`` guides, at least one per head when there are enough."""
    k = len(widths)
    if count < k:
        # Too few guides for every head: the widest heads get one each.
        share = np.zeros(k, dtype=int)
        share[np.argsort(-widths, kind="stable")[:count]] = 1
        return share
    share = np.ones(k, dtype=int)
    rest = count - k
    quota = rest * widths / widths.sum()
    share += np.floor(quota).astype(int)
    left = rest - int(np.floor(quota).sum())
    share[np.argsort(-(quota - np.floor(quota)), kind="stable")[:left]] += 1
    return share


def _positions(share: int, low: float = WIDTH_MARGIN, high: float = WIDTH_MARGIN) -> np.ndarray:
    """Where a head's ``share`` guides go across it, as fractions of its width, ``low``/``high`` kept free."""
    if share == 1:
        return np.array([0.5 + 0.5 * (low - high)])
    return low + (1 - low - high) * np.arange(share) / (share - 1)


def _place(pieces: list, centres: np.ndarray, share: np.ndarray, width_axis: np.ndarray) -> list[np.ndarray]:
    """Guide vertices on every level: each head's guides spread over its part of the top.

    Parameters
    ----------
    pieces : list of list of (k, 6) ndarray
        Per level, the top pieces ordered across (points and normals).
    centres : (H,) ndarray
        Position across (along ``width_axis``) of each head on the level that defined them.
    share : (H,) int ndarray
        Guides per head.

    Returns
    -------
    list of (sum(share), 6) ndarray
        One row per level that has a top piece.

    Notes
    -----
    A head is found on every level as the piece across from its centre. Where
    two heads share a piece (above or below the level where they merge) the
    piece is divided where the gap between them lay on the nearest level on
    which they were apart (at the same fraction of the level's width), so
    each head's guides stay on its own side and no guide jumps from one head
    to the other.
    """
    levels = [lp for lp in pieces if lp]
    n_heads = len(centres)
    owners, spans = [], []
    for lp in levels:
        lo = np.array([(p[:, :3] @ width_axis).min() for p in lp])
        hi = np.array([(p[:, :3] @ width_axis).max() for p in lp])
        off = np.maximum(lo[None] - centres[:, None], 0) + np.maximum(centres[:, None] - hi[None], 0)
        owners.append(np.argmin(off, axis=1))
        spans.append((lo, hi))
    # Where the gap between heads k and k+1 lies, on the levels where they are apart: as a fraction
    # of the level's whole width, since a belly can be far narrower than its heads are apart.
    extent = np.array([(lo.min(), hi.max()) for lo, hi in spans])
    fraction = np.full((len(levels), max(n_heads - 1, 0)), np.nan)
    for i, (owner, (lo, hi)) in enumerate(zip(owners, spans)):
        for k in range(n_heads - 1):
            a, b = owner[k], owner[k + 1]
            if a != b:
                fraction[i, k] = (0.5 * (hi[a] + lo[b]) - extent[i, 0]) / max(np.ptp(extent[i]), 1e-300)
    idx = np.arange(len(levels))
    for k in range(n_heads - 1):
        ok = np.isfinite(fraction[:, k])
        if ok.any():
            nearest = idx[ok][np.abs(idx[:, None] - idx[ok][None]).argmin(axis=1)]
            fraction[:, k] = fraction[nearest, k]
        else:
            fraction[:, k] = (k + 1) / n_heads
    bounds = extent[:, :1] + fraction * np.ptp(extent, axis=1)[:, None]
    rows = []
    for i, lp in enumerate(levels):
        row = []
        for j, p in enumerate(lp):
            mine = np.flatnonzero(owners[i] == j)
            if not len(mine):
                continue
            arc = arc_length(p)
            across = np.maximum.accumulate(p[:, :3] @ width_axis)
            inner = np.interp(bounds[i, mine[:-1]], across, arc) if len(mine) > 1 else np.empty(0)
            cuts = np.maximum.accumulate(np.concatenate([[0.0], inner, [arc[-1]]]))
            for h, a, b in zip(mine, cuts[:-1], cuts[1:]):
                low = INNER_MARGIN if h > 0 else WIDTH_MARGIN
                high = INNER_MARGIN if h < n_heads - 1 else WIDTH_MARGIN
                row.append(point_at(p, a + (b - a) * _positions(int(share[h]), low, high), arc))
        rows.append(np.concatenate(row))
    return rows


def _snap(muscle: pv.PolyData, points: np.ndarray) -> np.ndarray:
    # A few dozen points per call: VTK's closest-point query has no batch form.
    return closest_points(cell_locator(muscle), points)[0]


def _deep_enough(paths: np.ndarray, query: MeshQuery, mm: float, case: MuscleCase) -> tuple[np.ndarray, float]:
    """Keep the longest run of levels where the muscle is deep enough below every guide.

    Real muscles end in thin tendinous sheets; a guide vertex over one gives a
    slice thinner than the method's minimum depth, which the method rightly
    refuses. The drawn iliacus guides stop at 86 % of its length for the same
    reason.

    Returns
    -------
    paths : (n, k', 6) ndarray
    kept : float
        Fraction of the levels kept.
    """
    n, k, _ = paths.shape
    pts, nrm = paths[..., :3].reshape(-1, 3), paths[..., 3:].reshape(-1, 3)
    nrm = nrm / np.maximum(np.linalg.norm(nrm, axis=1), 1e-300)[:, None]
    depth = query.depths(pts, -nrm).reshape(n, k)
    need = max(MIN_DEPTH * mm, DEPTH_FRACTION * float(np.median(depth)))
    good = (depth >= need).all(axis=0)
    edges = np.diff(np.concatenate([[0], good.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    if not len(starts) or (stops - starts).max() < max(2, k // 4):
        raise InputError(f"the muscle is thinner than {need:.3g} below the suggested guides over most of its "
                         "length; draw the guides by hand", case.muscle_path)
    best = int(np.argmax(stops - starts))
    return paths[:, starts[best]:stops[best]], (stops[best] - starts[best]) / k


def _levels(u: np.ndarray, points: np.ndarray, faces: np.ndarray, on_top: np.ndarray, count: int) -> np.ndarray:
    """Field values whose level sets split the top face into bands of equal area.

    A harmonic field is far from linear along a muscle whose attachments
    differ in size: next to a broad origin it stays near 0 over much of the
    muscle (on the iliacus, u < 0.04 over half its length). Levels at equal
    steps of u would crowd the guides' vertices at one end; area quantiles
    space them about evenly along the muscle whatever the field's profile.
    """
    tri_area = triangle_areas(points, faces)
    vertex_area = np.bincount(faces.ravel(), weights=np.repeat(tri_area / 3.0, 3), minlength=len(points))
    values, weights = u[on_top], vertex_area[on_top]
    order = np.argsort(values, kind="stable")
    cum = np.cumsum(weights[order])
    cum = (cum - 0.5 * weights[order]) / cum[-1]
    wanted = LEVEL_INSET + (1 - 2 * LEVEL_INSET) * np.linspace(0.0, 1.0, count)
    levels = np.interp(wanted, cum, values[order])
    # Equal values would give the same level set twice; keep the levels strictly increasing.
    return np.maximum.accumulate(levels + 1e-12 * np.arange(count))


def suggest_guides(case: MuscleCase, count: int = 5, segments: int = 10,
                   top: np.ndarray | None = None) -> list[np.ndarray]:
    """Suggest guide fibres from a harmonic field between the START and END areas.

    Parameters
    ----------
    case : MuscleCase
        Needs the muscle and at least one area on each side (outline or cut
        patch); its guides are ignored. The case is not modified.
    count : int
        Number of guides (at least 2).
    segments : int
        Segments per guide: each guide has ``segments + 1`` vertices.
    top : (3,) array_like, optional
        Outward normal of the face to draw on, i.e. the direction towards a
        viewer looking at it. By default the muscle's broad face away from
        the bones (module docstring).

    Returns
    -------
    list of (segments + 1, 3) ndarray
        In order across the surface (stepping from one guide to the next moves
        along ``top × (END − START)``), each from START to END, every vertex on
        the muscle's surface. The same input gives the same guides.

    Raises
    ------
    InputError
        No muscle, no area on a side, or no top face between the areas.
    """
    count, segments = int(count), int(segments)
    if count < 2:
        raise InputError(f"at least 2 guides are needed; {count} were asked for")
    if segments < 1:
        raise InputError(f"a guide needs at least 1 segment; {segments} were asked for")
    if case.muscle is None or case.muscle.n_points == 0:
        raise InputError("there is no muscle to suggest guides on", case.muscle_path)
    starts, ends = case.areas_on(Side.START), case.areas_on(Side.END)
    for side, ids in ((Side.START, starts), (Side.END, ends)):
        if not ids:
            raise InputError(f"guides cannot be suggested without an area on the {side.name} side", case.folder)

    tri = faces_of(case.muscle)
    surface = pv.PolyData(np.asarray(case.muscle.points, dtype=float),
                          faces=np.column_stack([np.full(len(tri), 3), tri]).ravel())
    surface = surface.compute_normals(cell_normals=False, point_normals=True, consistent_normals=True,
                                      auto_orient_normals=True, split_vertices=False)
    start_pts = np.concatenate([_area_points(case.areas[i]) for i in starts])
    end_pts = np.concatenate([_area_points(case.areas[i]) for i in ends])
    if top is not None:
        top = np.asarray(top, dtype=float).reshape(3)
        if not np.isfinite(top).all() or np.linalg.norm(top) == 0:
            raise InputError(f"the top direction {top.tolist()} is not a direction")
        paths = _trace(case, surface, start_pts, end_pts, top / np.linalg.norm(top), count, segments, {})[0]
    else:
        # Both broad faces are candidates. Keep the one whose guides run deep over more of the muscle;
        # where both do, the one the method fills better in a quick trial. On a tie (a box) the face
        # away from the bones wins; it is tried first.
        first = _choose_top(case, np.asarray(surface.points, dtype=float), faces_of(surface),
                            np.asarray(surface.point_data["Normals"], dtype=float))
        tried, fields = [], {}
        for candidate in (first, -first):
            try:
                tried.append(_trace(case, surface, start_pts, end_pts, candidate, count, segments, fields))
            except InputError as exc:
                tried.append(exc)
        good = [t for t in tried if not isinstance(t, InputError)]
        if not good:
            raise tried[0]
        best_kept = max(t[1] for t in good)
        close = [t[0] for t in good if t[1] >= best_kept - 0.05]
        if len(close) > 1:
            # One cache for both trials: the areas are cut, the case checked and the muscle's locator
            # built once (half of the second trial's time otherwise).
            from musclegui.core.cache import EngineCache

            cache = EngineCache()
            scores = [_trial_score(case, _finish(surface, c, segments), _mm(surface), cache) for c in close]
            # A trial at low density is noisy by a few fibre points: only a clear win overturns the first face.
            if scores[1] > scores[0] + TRIAL_MARGIN:
                close = close[1:]
        paths = close[0]
    return _finish(surface, paths, segments)


def _mm(surface: pv.PolyData) -> float:
    """One millimetre in the muscle's units: a muscle under 2 units across is taken to be in metres."""
    return 1.0 if float(np.linalg.norm(np.ptp(np.asarray(surface.points), axis=0))) >= 2.0 else 1e-3


def _finish(surface: pv.PolyData, paths: np.ndarray, segments: int) -> list[np.ndarray]:
    """Guides of ``segments + 1`` vertices by arc length, laid exactly onto the surface."""
    guides = [resample(path[:, :3], segments + 1) for path in paths]
    snapped = _snap(surface, np.concatenate(guides)).reshape(len(paths), segments + 1, 3)
    return [np.ascontiguousarray(g) for g in snapped]


def _trial_score(case: MuscleCase, guides: list[np.ndarray], mm: float, cache=None) -> float:
    """How well the method does with these guides: the fraction of inner fibre points inside the muscle.

    Both broad faces of a flat muscle usually give guides that work; where they
    differ (the bipennate's two faces around its tendon slot: 98 % against
    99.5 % of points inside), a quick decomposition at a low interpolation
    density tells them apart better than any rule about the shape. A face whose
    guides the method refuses scores -1.
    """
    from dataclasses import replace

    from musclegui.core.method.pipeline import decompose  # the pipeline does not import this module; no cycle at load time
    from musclegui.core.parameters import Parameters

    trial = replace(case, guides=list(guides), guide_paths=[], notices=[])
    try:
        result = decompose(trial, Parameters(interpolation_subdivision=2), cache=cache)
    except InputError:
        return -1.0
    inner = [f[1:-1] for f in result.fibres if len(f) > 2]
    if not inner:
        return -1.0
    # Every third point is plenty: the faces differ by whole fibres. The 0.5 mm tolerance keeps the
    # top layer, which lies on the surface, from counting as half outside.
    points = np.concatenate(inner)[::3]
    return float((MeshQuery(case.muscle).signed_distance(points) < 0.5 * mm).mean())


def _trace(case: MuscleCase, surface: pv.PolyData, start_pts: np.ndarray, end_pts: np.ndarray,
           top: np.ndarray, count: int, segments: int, fields: dict) -> tuple[np.ndarray, float]:
    """Guide paths over the face that ``top`` looks at, and the fraction of the levels they keep."""
    surface = surface.copy(deep=False)
    points = np.asarray(surface.points, dtype=float)
    faces = faces_of(surface)
    normals = np.asarray(surface.point_data["Normals"], dtype=float)
    diagonal = float(np.linalg.norm(np.ptp(points, axis=0)))
    mm = _mm(surface)
    band = max(mm, 0.02 * diagonal)
    zero = _contact_vertices(points, start_pts, band)
    one = _contact_vertices(points, end_pts, band)
    zero, one = _anchors(points, normals @ top, zero, one)
    one = np.setdiff1d(one, zero)
    if not len(one):
        raise InputError("the START and END areas touch the same part of the muscle; guides cannot be suggested")
    key = (zero.tobytes(), one.tobytes())
    if key not in fields:  # both faces usually share their anchors: one solve serves both
        fields[key] = harmonic_field(points, faces, zero, one)
    surface.point_data["u"] = u = fields[key]

    along = end_pts.mean(axis=0) - start_pts.mean(axis=0)
    width_axis = np.cross(top, along)
    if np.linalg.norm(width_axis) < 1e-12 * max(np.linalg.norm(along), 1e-300):
        raise InputError("the top direction points from the START to the END areas; give one across the muscle")
    width_axis /= np.linalg.norm(width_axis)

    on_top = normals @ top > TOP_COSINE
    if on_top.sum() < 3:
        raise InputError("no part of the muscle faces the top direction; guides cannot be suggested",
                         case.muscle_path)
    levels = _levels(u, points, faces, on_top, max(4 * segments, 40))
    pieces = _level_pieces(surface, levels, top, width_axis)
    if sum(1 for p in pieces if p) < 2:
        raise InputError("the muscle's top face does not reach from the START to the END areas",
                         case.muscle_path)

    # Heads: the pieces of the level that has the most of them (the middle such level).
    most = max(len(p) for p in pieces)
    ref = [k for k, p in enumerate(pieces) if len(p) == most]
    ref_pieces = pieces[ref[len(ref) // 2]][:count]
    widths = np.array([arc_length(p)[-1] for p in ref_pieces])
    centres = np.array([p[:, :3].mean(axis=0) @ width_axis for p in ref_pieces])
    share = _apportion(count, widths)
    heads = np.flatnonzero(share)
    paths = np.stack(_place(pieces, centres[heads], share[heads], width_axis), axis=1)  # (count, levels, 6)
    return _deep_enough(paths, MeshQuery(surface), mm, case)
