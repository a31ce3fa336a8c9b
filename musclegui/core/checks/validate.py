"""Checking and repairing a case before it is decomposed.

:func:`check_case` is the gate every decomposition passes first: it raises
:class:`~musclegui.core.errors.InputError` for what cannot work and repairs,
with a :class:`~musclegui.core.errors.Notice`, what can. Surfaces are
repaired by :func:`musclegui.core.mesh.repair.repair_mesh`, the same function the
case reader in :mod:`musclegui.core.io.case_folder` and the GUI's import use, so that a
case read from disk and a case built in Python are treated alike.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import pyvista as pv

from musclegui.core.cache import EngineCache, RunCache, array_key, mesh_key
from musclegui.core.mesh.closest import cell_locator, closest_points, surface_distances
from musclegui.core.errors import InputError, Notice
from musclegui.core.checks.guides import count_problems, drop_repeats, on_top_problems, outside_box_problems
from musclegui.core.model import AttachmentArea, MuscleCase, Side
# The surface helpers live with the repair; imported here for the callers of this module.
from musclegui.core.mesh.polyline import arc_length
from musclegui.core.mesh.polyline import resample as resample_polyline  # noqa: F401  (tests import it from here)
from musclegui.core.mesh.repair import _consistent_winding, face_array, repair_mesh, surface_edges  # noqa: F401

#: A muscle whose bounding-box diagonal is below this is probably in metres.
METRES_DIAGONAL = 2.0


def metres_scale(diagonal: float) -> float:
    """The method's millimetres in the muscle's units: 1e-3 for a muscle this small (metres), else 1."""
    return 1e-3 if diagonal < METRES_DIAGONAL else 1.0


# --------------------------------------------------------------------------- surfaces

def repair_surface(mesh: pv.PolyData, what: str = "muscle", *, largest_shell: bool = True,
                   path=None, orient: bool = True, anchor_points=None) -> tuple[pv.PolyData, list[Notice]]:
    """The old name of :func:`musclegui.core.mesh.repair.repair_mesh`.

    ``largest_shell=True`` is ``kind="muscle"`` (one shell, small holes
    filled, larger ones refused), ``False`` is ``kind="bone"``. Every
    surface is now wound consistently and outward, so ``orient`` is ignored.
    """
    return repair_mesh(mesh, what, path=path, kind="muscle" if largest_shell else "bone",
                       anchor_points=anchor_points)


# --------------------------------------------------------------------------- polylines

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
        if len(g) < 2 or arc_length(g)[-1] <= 0:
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

    Distances from :func:`~musclegui.core.mesh.closest.surface_distances`;
    closest points only for the points flagged by ``need`` (usually few),
    one query each of the locator the distances used, when they used one.
    """
    locator = cell_locator(surface) if need is not None else None
    dist = surface_distances(surface, points, locator)
    closest = np.array(points, dtype=float, copy=True)
    if need is not None:
        k = np.flatnonzero(need)
        closest[k], _, dist[k] = closest_points(locator, np.asarray(points, dtype=float)[k])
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


def _check_muscle(case: MuscleCase, notices: list[Notice], cache: EngineCache | RunCache) -> tuple:
    """Check (and repair) ``case.muscle``, rebinding it on ``case``, a working copy.

    Returns the content key of the checked muscle, for the locator look-up.
    """
    if case.muscle is None:
        raise InputError("there is no muscle mesh", case.muscle_path)
    key = cache.mesh_key(case.muscle)

    def check():
        work = replace(case)  # _check_muscle_now rebinds .muscle: only on this throwaway copy
        found: list[Notice] = []
        _check_muscle_now(work, found, repair=key not in case.repaired)
        repaired = work.muscle if work.muscle is not case.muscle else None
        return repaired, (key if repaired is None else mesh_key(repaired)), tuple(found)

    # The GUI's live mode re-runs after every guide edit on the same muscle;
    # repairing and checking a real muscle costs far more than hashing it.
    repaired, checked_key, found = cache.get("check", ("muscle", case.muscle_path, key), check)
    if any(n.code == "surface-shells" for n in found):
        # Several shells: which one is the muscle depends on where the guides lie, so the
        # guides are part of the key (live mode then re-checks only such muscles on guide edits).
        guides_key = tuple(array_key(np.asarray(g, dtype=float)) for g in case.guides)
        repaired, checked_key, found = cache.get("check", ("muscle", case.muscle_path, key, guides_key), check)
    notices.extend(found)
    if repaired is not None:
        case.muscle = repaired.copy(deep=True)  # the cache's copy stays as it was made
    return checked_key


def _check_muscle_now(case: MuscleCase, notices: list[Notice], repair: bool = True) -> None:
    if repair:
        # The guides say which shell is the muscle when there are several (issue 8.11).
        repaired, found = repair_mesh(case.muscle, "muscle", path=case.muscle_path, kind="muscle",
                                      anchor_points=case.guides)
        case.muscle = repaired
        notices.extend(found)
    diag = _diagonal(case.muscle.points)
    if diag < METRES_DIAGONAL:
        notices.append(Notice("units-metres",
                              f"the muscle is only {diag:.3g} units across; it is probably in metres, while "
                              f"the method's constants are in millimetres"))


def _check_guides(case: MuscleCase, notices: list[Notice]) -> None:
    """Refuse guides that cannot work, drop repeated points (rebinding ``case.guides[i]``), note doubts."""
    paths = case.guide_paths

    def path_of(i):
        return paths[i] if i is not None and i < len(paths) else None

    if len(case.guides) < 2:
        raise InputError(f"at least 2 guide fibres are needed (f0.vtk, f1.vtk, ...); found {len(case.guides)} "
                         "(the harmonic fibre method needs none: --fibres harmonic, or Fibre method in the parameters)",
                         case.folder)
    for i, guide in enumerate(case.guides):
        g = np.asarray(guide, dtype=float)
        if g.ndim != 2 or g.shape[1] != 3:
            raise InputError(f"guide fibre {i} is not a (k, 3) array of points (shape {g.shape})", path_of(i),
                             guide=i)
        _finite(g, f"guide fibre {i}", path_of(i), guide=i)
    for p in count_problems(case.guides):
        if p.fatal:
            raise InputError(p.message, path_of(p.guide) if p.guide is not None else case.folder, guide=p.guide)
        if p.code == "repeats":
            case.guides[p.guide] = drop_repeats(case.guides[p.guide])
            notices.append(Notice("guide-repeats", f"guide fibre {p.guide}: removed {len(p.points)} repeated "
                                                   "consecutive points", guide=p.guide))
    # Two guides on top of each other leave their gap without a cross-spline
    # segment (and the slice without a normal): say which, instead of failing later.
    for p in on_top_problems(case.guides):
        raise InputError(p.message, path_of(p.guide), guide=p.guide)
    # Guides in the wrong frame (RAS vs LPS, mm vs m) end up away from the muscle.
    for p in outside_box_problems(case.guides, case.muscle.bounds):
        notices.append(Notice("guide-outside-muscle", p.message, guide=p.guide))


def _check_area(case: MuscleCase, i: int, area: AttachmentArea, mm: float, notices: list[Notice],
                cache: EngineCache | RunCache) -> None:
    """Check ``area`` (an entry of ``case.areas``, a working copy), rebinding its outline when snapped."""
    # The label and index are part of the notices, so part of the key.
    key = ("area", i, area.label, area.side, mm, cache.mesh_key(area.bone), cache.mesh_key(area.area),
           None if area.outline is None else array_key(np.asarray(area.outline, dtype=float)))

    def check():
        work = replace(area)  # _check_area_now rebinds .outline: only on this throwaway copy
        found: list[Notice] = []
        _check_area_now(case, i, work, mm, found)
        return (work.outline if work.outline is not area.outline else None), tuple(found)

    outline, found = cache.get("check", key, check)
    notices.extend(found)
    if outline is not None:
        area.outline = outline.copy()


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


@dataclass
class CheckedCase:
    """What :func:`check_case` gives back: the case to decompose, and what was found.

    Attributes
    ----------
    case : MuscleCase
        A new case, never the one given. Members that needed no repair are
        the caller's own objects (shared, not copied); repaired ones are new:
        the repaired muscle, guides without repeated points, outlines snapped
        onto their bones. ``case.notices`` is a copy of the given list.
    notices : list of Notice
        What was repaired or looks doubtful (not added to ``case.notices``).
    muscle_key : tuple
        :func:`~musclegui.core.cache.mesh_key` of ``case.muscle``, so that the
        locator can be looked up without hashing the muscle again.
    """

    case: MuscleCase
    notices: list[Notice] = field(default_factory=list)
    muscle_key: tuple = ()


def _working_copy(case: MuscleCase) -> MuscleCase:
    """A new case whose lists are new and whose areas are new objects, sharing every array and mesh."""
    return replace(case, guides=list(case.guides), areas=[replace(a) for a in case.areas],
                   guide_paths=list(case.guide_paths), notices=list(case.notices))


def check_case(case: MuscleCase, cache: EngineCache | RunCache | None = None, *,
               need_guides: bool = True) -> CheckedCase:
    """Check that a case can be decomposed; repair a copy where it can be repaired.

    The case given is not changed, nor any array or mesh in it: repairs go
    into the returned :attr:`CheckedCase.case`. Repairs are: a repaired
    muscle (triangulated, duplicate points merged, largest shell kept,
    consistently wound) when it needed that; guides without repeated
    consecutive points; outlines with their points snapped onto the bone.
    Checking the returned case again finds nothing more to repair.

    Parameters
    ----------
    case : MuscleCase
    cache : EngineCache, optional
        Keeps the checks of muscles and areas (its ``check`` store) by content,
        so a re-run on the same meshes does not repair or measure them again.
        Without one, everything is checked afresh.
    need_guides : bool
        False for a method that makes its fibres without guides (the
        harmonic field): the guides are then neither needed nor checked.

    Returns
    -------
    CheckedCase

    Raises
    ------
    InputError
        For what cannot work, with ``path`` (and ``guide`` or ``area``) set:
        a missing, empty or open muscle; fewer than 2 guide fibres; a guide
        with fewer than 2 distinct points; two guides on top of each other;
        NaN or infinite coordinates anywhere; no area on the START or on the
        END side; an area with neither an outline nor a cut patch, or an
        outline without a bone; an outline with fewer than 3 points; an
        outline not on its bone (a point farther than max(2 mm, 10 % of the
        outline's bounding-box diagonal) from the bone surface).
    """
    cache = cache if cache is not None else EngineCache()
    work = _working_copy(case)
    notices: list[Notice] = []
    muscle_key = _check_muscle(work, notices, cache)
    if need_guides:
        _check_guides(work, notices)
    for side in (Side.START, Side.END):
        if not work.areas_on(side):
            p = side.prefix
            raise InputError(f"there is no attachment area on the {side.name} side "
                             f"(files {p}b#.vtk + {p}o#.vtk, or {p}a#.vtk)", work.folder)
    # The 2 mm of the spec means 0.002 for a muscle in metres.
    mm = 1e-3 if any(n.code == "units-metres" for n in notices) else 1.0
    for i, area in enumerate(work.areas):
        _check_area(work, i, area, mm, notices, cache)
    return CheckedCase(work, notices, muscle_key)
