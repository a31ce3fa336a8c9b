"""Checking and repairing a case before it is decomposed.

:func:`check_case` is the gate every decomposition passes first: it raises
:class:`~musclegui.core.errors.InputError` for what cannot work and repairs,
with a :class:`~musclegui.core.errors.Notice`, what can. Surfaces are
repaired by :func:`musclegui.core.repair.repair_mesh`, the same function the
case reader in :mod:`musclegui.core.io` and the GUI's import use, so that a
case read from disk and a case built in Python are treated alike.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict

import numpy as np
import pyvista as pv
import vtk
from vtk.util.numpy_support import numpy_to_vtk, vtk_to_numpy

from .errors import InputError, Notice
from .geometry import _LOCK, mesh_key
from .model import AttachmentArea, MuscleCase, Side
# The surface helpers live with the repair; imported here for the callers of this module.
from .repair import _consistent_winding, face_array, repair_mesh, surface_edges  # noqa: F401

#: A muscle whose bounding-box diagonal is below this is probably in metres.
METRES_DIAGONAL = 2.0


# --------------------------------------------------------------------------- surfaces

def repair_surface(mesh: pv.PolyData, what: str = "muscle", *, largest_shell: bool = True,
                   path=None, orient: bool = True, anchor_points=None) -> tuple[pv.PolyData, list[Notice]]:
    """The old name of :func:`musclegui.core.repair.repair_mesh`.

    ``largest_shell=True`` is ``kind="muscle"`` (one shell, small holes
    filled, larger ones refused), ``False`` is ``kind="bone"``. Every
    surface is now wound consistently and outward, so ``orient`` is ignored.
    """
    return repair_mesh(mesh, what, path=path, kind="muscle" if largest_shell else "bone",
                       anchor_points=anchor_points)


# --------------------------------------------------------------------------- polylines

def drop_repeats(points: np.ndarray, ring: bool = False) -> np.ndarray:
    """Remove consecutive duplicate points.

    Parameters
    ----------
    points : (k, 3) array_like
    ring : bool
        Also drop a last point that repeats the first.

    Returns
    -------
    (m, 3) ndarray
        Points closer than 1e-9 of the polyline's size to their predecessor
        are dropped.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(points) < 2:
        return points
    scale = float(np.linalg.norm(np.ptp(points, axis=0))) if np.isfinite(points).all() else 0.0
    tol = 1e-9 * max(scale, 1e-300)
    step = np.linalg.norm(np.diff(points, axis=0), axis=1)
    keep = np.concatenate([[True], step > tol])
    points = points[keep]
    if ring and len(points) > 1 and np.linalg.norm(points[-1] - points[0]) <= tol:
        points = points[:-1]
    return points


def _arc_length(guide: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(guide, axis=0), axis=1))])


def resample_polyline(points: np.ndarray, count: int) -> np.ndarray:
    """Resample a polyline to points evenly spaced by arc length.

    Parameters
    ----------
    points : (k, 3) array_like
        At least 2 points with a non-zero length.
    count : int
        Number of points wanted (at least 2).

    Returns
    -------
    (count, 3) ndarray
        The end points are kept exactly; the others lie on the polyline.
    """
    points = np.asarray(points, dtype=float)
    s = _arc_length(points)
    targets = np.linspace(0.0, s[-1], count)
    out = np.empty((count, 3))
    for axis in range(3):
        out[:, axis] = np.interp(targets, s, points[:, axis])
    out[0], out[-1] = points[0], points[-1]
    return out


def common_guides(guides, min_vertices: int = 5) -> tuple[np.ndarray, list[Notice]]:
    """Stack the guide fibres into one array, resampling them when needed.

    The thesis needs every guide to have the same vertex count, at least 5.
    When they differ (or are fewer), every guide is resampled by arc length
    to the largest count (at least ``min_vertices``), as the group's later
    C++ code does, and a notice says so.

    Parameters
    ----------
    guides : sequence of (k_i, 3) array_like
    min_vertices : int

    Returns
    -------
    stacked : (n, k, 3) ndarray
    notices : list of Notice
        Empty when the guides were used as they are.

    Raises
    ------
    InputError
        If there are no guides, or a guide has fewer than 2 distinct points.
    """
    guides = [np.asarray(g, dtype=float).reshape(-1, 3) for g in guides]
    if not guides:
        raise InputError("there are no guide fibres")
    for i, g in enumerate(guides):
        if len(g) < 2 or _arc_length(g)[-1] <= 0:
            raise InputError(f"guide fibre {i} has fewer than 2 distinct points", guide=i)
    counts = [len(g) for g in guides]
    if len(set(counts)) == 1 and counts[0] >= min_vertices:
        return np.stack(guides), []
    target = max(max(counts), min_vertices)
    stacked = np.stack([resample_polyline(g, target) for g in guides])
    listing = ", ".join(f"guide {i}: {c}" for i, c in enumerate(counts))
    why = "had different vertex counts" if len(set(counts)) > 1 else f"had fewer than {min_vertices} vertices"
    return stacked, [Notice("guides-resampled",
                            f"the guide fibres {why} ({listing}); all were resampled by arc length "
                            f"to {target} vertices")]


# --------------------------------------------------------------------------- distances

def _distances_and_closest(surface: pv.PolyData, points: np.ndarray, need: np.ndarray | None = None):
    """Unsigned distance from each point to a surface, and closest points for some.

    Distances are evaluated in one VTK call; closest points only for the
    points flagged by ``need(dist)`` (usually few), one locator query each.
    """
    implicit = vtk.vtkImplicitPolyDataDistance()
    implicit.SetInput(surface)
    values = vtk.vtkDoubleArray()
    implicit.FunctionValue(numpy_to_vtk(np.ascontiguousarray(points, dtype=float), deep=True), values)
    dist = np.abs(vtk_to_numpy(values).copy())
    closest = np.array(points, dtype=float, copy=True)
    if need is not None:
        locator = vtk.vtkStaticCellLocator()
        locator.SetDataSet(surface)
        locator.BuildLocator()
        cell = vtk.vtkGenericCell()
        cid, sub, d2 = vtk.reference(0), vtk.reference(0), vtk.reference(0.0)
        point = [0.0, 0.0, 0.0]
        for k in np.flatnonzero(need):
            locator.FindClosestPoint(points[k], point, cell, cid, sub, d2)
            closest[k] = point
            dist[k] = float(d2) ** 0.5
    return dist, closest


def _diagonal(points: np.ndarray) -> float:
    return float(np.linalg.norm(np.ptp(np.asarray(points, dtype=float).reshape(-1, 3), axis=0)))


# --------------------------------------------------------------------------- the case

def _finite(points, message: str, path=None, **where) -> None:
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    bad = ~np.isfinite(points).all(axis=1)
    if bad.any():
        raise InputError(f"{message} has {int(bad.sum())} point(s) with NaN or infinite coordinates "
                         f"(first at index {int(np.flatnonzero(bad)[0])})", path, **where)


# Meshes and outlines already checked, with the notices their check gave. The
# GUI's live mode re-runs after every guide edit on the same muscle and bones;
# their topology and distance checks cost milliseconds each time.
_CHECKED: "OrderedDict[tuple, tuple[Notice, ...]]" = OrderedDict()
# Meshes that needed repair, by the original's key: (repaired mesh, notices). Few, as meshes are large.
_REPAIRED: "OrderedDict[tuple, tuple]" = OrderedDict()


def _remember(key: tuple, found: list[Notice]) -> None:
    with _LOCK:
        _CHECKED[key] = tuple(found)
        while len(_CHECKED) > 64:
            _CHECKED.popitem(last=False)


def _recall(key: tuple) -> tuple[Notice, ...] | None:
    with _LOCK:
        return _CHECKED.get(key)


def _check_muscle(case: MuscleCase, notices: list[Notice]) -> None:
    path = case.muscle_path
    if case.muscle is None:
        raise InputError("there is no muscle mesh", path)
    key = ("muscle", mesh_key(case.muscle))
    known = _recall(key)
    if known is not None:
        notices.extend(known)
        return
    with _LOCK:
        repaired = _REPAIRED.get(key)
    if repaired is not None:
        # The same unrepaired mesh again: hand out the repair made last time
        # (and so the same object, whose locator is already cached).
        case.muscle = repaired[0]
        notices.extend(repaired[1])
        return
    original = case.muscle
    start = len(notices)
    _check_muscle_now(case, notices)
    if case.muscle is not original:
        with _LOCK:
            _REPAIRED[key] = (case.muscle, tuple(notices[start:]))
            while len(_REPAIRED) > 4:
                _REPAIRED.popitem(last=False)
    # Remember the (possibly repaired) mesh with what stays true of it, not the repairs.
    _remember(("muscle", mesh_key(case.muscle)),
              [n for n in notices[start:] if n.code in ("muscle-non-manifold", "units-metres")])


def _check_muscle_now(case: MuscleCase, notices: list[Notice]) -> None:
    # The guides say which shell is the muscle when there are several (issue 8.11).
    repaired, found = repair_mesh(case.muscle, "muscle", path=case.muscle_path, kind="muscle",
                                  anchor_points=case.guides)
    case.muscle = repaired
    notices.extend(found)
    diag = _diagonal(repaired.points)
    if diag < METRES_DIAGONAL:
        notices.append(Notice("units-metres",
                              f"the muscle is only {diag:.3g} units across; it is probably in metres, while "
                              f"the method's constants are in millimetres"))


def _check_guides(case: MuscleCase, notices: list[Notice]) -> None:
    n = len(case.guides)
    if n < 2:
        raise InputError(f"at least 2 guide fibres are needed (f0.vtk, f1.vtk, ...); found {n}", case.folder)
    for i, guide in enumerate(case.guides):
        path = case.guide_paths[i] if i < len(case.guide_paths) else None
        g = np.asarray(guide, dtype=float)
        if g.ndim != 2 or g.shape[1] != 3:
            raise InputError(f"guide fibre {i} is not a (k, 3) array of points (shape {g.shape})", path, guide=i)
        _finite(g, f"guide fibre {i}", path, guide=i)
        clean = drop_repeats(g)
        if len(clean) < 2:
            raise InputError(f"guide fibre {i} has fewer than 2 distinct points ({len(g)} given)", path, guide=i)
        if len(clean) != len(g):
            case.guides[i] = clean
            notices.append(Notice("guide-repeats", f"guide fibre {i}: removed {len(g) - len(clean)} repeated "
                                                   f"consecutive points", guide=i))
    # Two guides on top of each other leave their gap without a cross-spline
    # segment (and the slice without a normal): say which, instead of failing later.
    scale = max(_diagonal(np.concatenate([np.asarray(g, dtype=float) for g in case.guides])), 1e-300)
    for i in range(n - 1):
        a = resample_polyline(np.asarray(case.guides[i], dtype=float), 32)
        b = resample_polyline(np.asarray(case.guides[i + 1], dtype=float), 32)
        if np.linalg.norm(a - b, axis=1).max() <= 1e-6 * scale:
            path = case.guide_paths[i + 1] if i + 1 < len(case.guide_paths) else None
            raise InputError(f"guide fibres {i} and {i + 1} lie on top of each other; "
                             "every guide must run on its own path across the surface", path, guide=i + 1)
    # Guides in the wrong frame (RAS vs LPS, mm vs m) end up away from the muscle.
    lo, hi = np.asarray(case.muscle.bounds, dtype=float).reshape(3, 2).T
    margin = 0.1 * float(np.linalg.norm(hi - lo))
    for i, guide in enumerate(case.guides):
        g = np.asarray(guide, dtype=float)
        outside = ((g < lo - margin) | (g > hi + margin)).any(axis=1)
        if outside.any():
            notices.append(Notice("guide-outside-muscle",
                                  f"guide fibre {i} has {int(outside.sum())} of {len(g)} points outside the "
                                  f"muscle's bounding box; is it in the same coordinate frame?", guide=i))


def _area_key(area: AttachmentArea, mm: float) -> tuple:
    outline = b"" if area.outline is None else np.ascontiguousarray(area.outline, dtype=float).tobytes()
    return ("area", area.side, area.index, mm,
            None if area.bone is None else mesh_key(area.bone),
            None if area.area is None else mesh_key(area.area),
            hashlib.blake2b(outline, digest_size=16).hexdigest())


def _check_area(case: MuscleCase, i: int, area: AttachmentArea, mm: float, notices: list[Notice]) -> None:
    key = _area_key(area, mm)
    known = _recall(key)
    if known is not None:
        notices.extend(known)
        return
    start = len(notices)
    before = area.outline
    _check_area_now(case, i, area, mm, notices)
    if area.outline is before:
        _remember(key, notices[start:])
    else:
        # Repaired (snapped): only the repaired outline is known good; the
        # original must be repaired again whenever it comes back.
        _remember(_area_key(area, mm), [])


def _check_area_now(case: MuscleCase, i: int, area: AttachmentArea, mm: float, notices: list[Notice]) -> None:
    label = area.label
    if area.area is not None:
        if area.area.n_points == 0 or area.area.GetNumberOfPolys() + area.area.GetNumberOfStrips() == 0:
            raise InputError(f"the cut area of {label} is empty (no triangles)", area.area_path, area=i)
        _finite(area.area.points, f"the cut area of {label}", area.area_path, area=i)
        return  # the patch is used as it is; outline and bone are not needed
    if area.outline is None:
        raise InputError(f"{label} has neither an outline nor a cut area",
                         area.bone_path or case.folder, area=i)
    if area.bone is None:
        raise InputError(f"the outline of {label} has no bone to lie on (and there is no cut area)",
                         area.outline_path, area=i)
    if area.bone.n_points == 0 or area.bone.GetNumberOfPolys() + area.bone.GetNumberOfStrips() == 0:
        raise InputError(f"the bone of {label} is empty (no triangles)", area.bone_path, area=i)
    _finite(area.bone.points, f"the bone of {label}", area.bone_path, area=i)
    outline = np.asarray(area.outline, dtype=float)
    if outline.ndim != 2 or outline.shape[1] != 3:
        raise InputError(f"the outline of {label} is not a (k, 3) array (shape {outline.shape})",
                         area.outline_path, area=i)
    _finite(outline, f"the outline of {label}", area.outline_path, area=i)
    clean = drop_repeats(outline, ring=True)
    if len(clean) < 3:
        raise InputError(f"the outline of {label} has {len(clean)} distinct points; at least 3 are needed",
                         area.outline_path, area=i)

    limit = max(2.0 * mm, 0.1 * min(_diagonal(clean), 10.0 * _diagonal(area.bone.points)))
    tiny = 1e-6 * max(_diagonal(area.bone.points), 1e-300)
    dist, _ = _distances_and_closest(area.bone, clean)
    far = ~(dist <= limit)  # NaN (overflowing garbage coordinates) counts as far
    if far.any():
        raise InputError(
            f"the outline of {label} is not on its bone: {int(far.sum())} of {len(clean)} points are farther "
            f"than {limit:.3g} from the bone surface (up to {dist.max():.3g})", area.outline_path, area=i)
    off = dist > tiny
    if off.any():
        # Exact closest points only for the few points that move.
        _, snapped = _distances_and_closest(area.bone, clean, need=off)
        moved = np.linalg.norm(snapped - clean, axis=1)
        clean = snapped
        notices.append(Notice("outline-snapped",
                              f"the outline of {label}: snapped {int(off.sum())} of {len(clean)} points onto the "
                              f"bone (moved by up to {moved.max():.3g})", area=i))
    if len(clean) != len(outline) or off.any():
        area.outline = clean


def check_case(case: MuscleCase) -> list[Notice]:
    """Check that a case can be decomposed; repair what can be repaired.

    The case is modified **in place** where it is repaired: ``case.muscle``
    is replaced by a repaired surface (triangulated, duplicate points merged,
    largest shell kept) when it needed that, guides lose repeated consecutive
    points, and an outline's array is replaced by one with its points snapped
    onto the bone. The arrays given are never written into; the attributes
    are re-bound to new ones. A case that needs no repair is left untouched,
    so calling this twice is cheap and the second call reports no repairs.

    The notices are returned, not appended to ``case.notices``.

    Parameters
    ----------
    case : MuscleCase

    Returns
    -------
    list of Notice
        What was repaired or looks doubtful.

    Raises
    ------
    InputError
        For what cannot work, with ``path`` (and ``guide`` or ``area``) set:
        a missing, empty or open muscle; fewer than 2 guide fibres; a guide
        with fewer than 2 distinct points; NaN or infinite coordinates
        anywhere; no area on the START or on the END side; an area with
        neither an outline nor a cut patch, or an outline without a bone; an
        outline with fewer than 3 points; an outline not on its bone (a point
        farther than max(2 mm, 10 % of the outline's bounding-box diagonal)
        from the bone surface).
    """
    notices: list[Notice] = []
    _check_muscle(case, notices)
    _check_guides(case, notices)
    for side in (Side.START, Side.END):
        if not case.areas_on(side):
            p = side.prefix
            raise InputError(f"there is no attachment area on the {side.name} side "
                             f"(files {p}b#.vtk + {p}o#.vtk, or {p}a#.vtk)", case.folder)
    # The 2 mm of the spec means 0.002 for a muscle in metres.
    mm = 1e-3 if any(n.code == "units-metres" for n in notices) else 1.0
    for i, area in enumerate(case.areas):
        _check_area(case, i, area, mm, notices)
    return notices
