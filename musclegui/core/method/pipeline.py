"""The whole method: :func:`decompose` runs stages 1-7 (docs/method.md) on a :class:`MuscleCase`."""

from __future__ import annotations

from dataclasses import replace
from typing import Callable

import numpy as np

from musclegui.core.method.attach import SideAreas, attach
from musclegui.core.cache import EngineCache, RunCache
from musclegui.core.errors import InputError, Notice
from musclegui.core.mesh.geometry import mesh_query
from musclegui.core.checks.guides import off_surface_notice, reversed_problem
from musclegui.core.model import Decomposition, MuscleCase, Side
from musclegui.core.parameters import ParameterError, Parameters, checked_cancel
from musclegui.core.checks.budget import check as check_budget
from musclegui.core.progress import PhaseClock
from musclegui.core.method.run_stages import prepare_areas, units_scale
from musclegui.core.checks.quality import assess
from musclegui.core.method.shares import side_counts
from musclegui.core.method.smooth import assemble
from musclegui.core.method.tendon import tendon_fibres
from musclegui.core.method.surface import slice_normals, top_grid
from musclegui.core.method.thickness import direction_test, lay_on_surface, resolve_splits, sample_thickness
from musclegui.core.checks.validate import check_case, common_guides
from musclegui.core.method.volume import build_volume, fibre_count

#: Phase names, in order, as they appear in ``Decomposition.timings`` and Times.csv.
PHASES = ("areas", "surface", "normals", "sampling", "volume", "attachment", "smoothing", "quality", "total")
_PROGRESS = {"areas": 0.08, "surface": 0.10, "normals": 0.12, "sampling": 0.22, "volume": 0.26,
             "attachment": 0.92, "smoothing": 0.96, "quality": 1.0}

def _area_centres(case: MuscleCase, side: Side) -> np.ndarray:
    centres = []
    for i in case.areas_on(side):
        a = case.areas[i]
        pts = a.outline if a.outline is not None else (a.area.points if a.area is not None else None)
        if pts is not None and len(pts):
            centres.append(np.asarray(pts, dtype=float).mean(axis=0))
    return np.array(centres).reshape(-1, 3)


def decompose(case: MuscleCase, params: Parameters | None = None,
              progress: Callable[[float, str], None] | None = None,
              cancel: Callable[[], bool] | None = None,
              cache: EngineCache | None = None,
              on_fibres: Callable[[Decomposition], None] | None = None) -> Decomposition:
    """Decompose a muscle into fibres.

    Nothing given is changed: the case is checked and repaired as a copy
    (:func:`~musclegui.core.checks.validate.check_case`), kept in
    ``Decomposition.checked_case``.

    Parameters
    ----------
    case : MuscleCase
        Muscle, guide fibres and attachment areas.
    params : Parameters, optional
        Defaults to the thesis's parameters.
    progress : callable, optional
        ``progress(fraction, phase_name)`` from the calling thread: inside the
        long phases (areas, sampling, attachment) with fractions that grow
        within the phase (at most every 0.05 s), and once at the end of each
        phase. Fractions never go down.
    cancel : callable, optional
        Polled between phases and inside every long loop (between the
        areas' cuts, the split bisection, each matching round and the
        auction and pricing inside it, the quality checks);
        returning True raises :class:`~musclegui.core.errors.CancelledError`.
    cache : EngineCache, optional
        Work kept between runs: the muscle's locator, the checks, cut areas and
        attachment-point maps, all keyed by content. Pass the same cache to
        runs that share meshes (the GUI's live mode); None uses a fresh
        private cache for this run, so nothing is shared.
    on_fibres : callable, optional
        Called from the calling thread with the fibres before the trust
        checks (stage 8) run: a :class:`Decomposition` like the one returned
        but without ``quality`` and without the checks' notices, sharing its
        arrays and its ``fibres`` list (which nothing changes afterwards), so
        that a window can draw them while the checks run. The returned
        result is another object; ``returned.fibres is draft.fibres`` tells
        that the two come from one run.

    Returns
    -------
    Decomposition

    Raises
    ------
    InputError
        The case cannot be decomposed; the message names the file, fibre or
        slice at fault.
    CancelledError
        ``cancel()`` returned True.

    Examples
    --------
    >>> from musclegui.core import load_case, decompose, Parameters
    >>> case = load_case("resources/samples/box")
    >>> result = decompose(case, Parameters(seed=1))
    >>> result.n_fibres, result.quality.inside_fraction
    (134, 1.0)
    >>> result.to_polydata().n_cells
    134
    """
    params = Parameters() if params is None else params
    if not isinstance(params, Parameters):
        raise ParameterError("params", f"must be a Parameters, got {type(params).__name__}")
    cancel = checked_cancel(cancel)  # an array's answer would be "ambiguous" deep inside a stage
    harmonic = params.fibre_method == "harmonic"
    if harmonic:
        # Imported for a harmonic run only: a thesis run does not pay for scipy.ndimage and the solver.
        from musclegui.core.method.harmonic.run import HARMONIC_PROGRESS, decompose_harmonic
    clock = PhaseClock(HARMONIC_PROGRESS if harmonic else _PROGRESS, progress, cancel)
    timings, mark, within = clock.timings, clock.mark, clock.within
    cache = RunCache(cache if cache is not None else EngineCache())

    clock.check("start")
    notices: list[Notice] = list(case.notices)
    checked = check_case(case, cache, need_guides=not harmonic)  # cheap on re-runs with the same cache
    case = checked.case  # from here on only the repaired copy is used
    notices += checked.notices
    if harmonic:
        return decompose_harmonic(case, params, clock, cache, checked.muscle_key, notices, on_fibres)
    guides, guide_notices = common_guides(case.guides)
    notices += guide_notices
    check_budget(params, len(guides), guides.shape[1])  # refuse a run that cannot fit before it starts
    turned = reversed_problem(guides, _area_centres(case, Side.START), _area_centres(case, Side.END))
    if turned is not None:
        guides = np.ascontiguousarray(guides[:, ::-1])
        notices.append(Notice("guides-reversed", f"{turned.message}; they were reversed for this run "
                              "(reverse the guide files to silence this)"))
    query = mesh_query(case.muscle, cache, key=checked.muscle_key)
    scale, notices = units_scale(query, params, notices)
    notices += off_surface_notice(query, guides, scale)
    min_depth = params.min_depth * scale
    ss, vs = params.surface_subdivision, params.volume_subdivision
    n_fibres = fibre_count(len(guides), ss, vs)
    seq = np.random.SeedSequence(params.seed)
    rng_direction, rng_volume = (np.random.default_rng(s) for s in seq.spawn(2))
    # Stage 1: areas and attachment points.
    area_meshes, attachment_points, lines, found = prepare_areas(case, params, scale, n_fibres, cache,
                                                                 within("areas"))
    notices += found
    mark("areas")

    # Stages 2-3: the top grid and its slice normals.
    grid = top_grid(guides, ss, params.method)
    mark("surface")
    normals = slice_normals(grid.points)
    mark("normals")

    # Stage 4: direction test, thickness, splits.
    flipped = False
    if params.force_flip_normals:
        normals, flipped = -normals, True
    elif params.flip_normals:
        test = direction_test(query, grid.points, normals, params, rng_direction, min_depth)
        if test.passed_forward == 0 and test.passed_backward == 0:
            notices.append(Notice("direction-inconclusive",
                                  f"none of the {test.tested} direction-test points lay inside the muscle in "
                                  "either direction; the guides may not lie on the muscle's surface"))
        if test.flip:
            normals, flipped = -normals, True
    thickness, entry = sample_thickness(query, grid.points, normals, entries=True)
    try:
        split = resolve_splits(query, grid, normals, thickness, ss, params, min_depth, within("sampling"), entry=entry)
    except InputError as exc:
        if exc.guide is not None and exc.path is None and exc.guide < len(case.guide_paths):
            resampled = any(n.code == "guides-resampled" for n in guide_notices)
            raise InputError(exc.message + (" (slices count the resampled guide's vertices)" if resampled else ""),
                             case.guide_paths[exc.guide], guide=exc.guide, slice=exc.slice) from None
        raise
    notices += split.notices
    if params.snap_top_fibres:
        lay_on_surface(query, grid, normals, thickness, min_depth, entry=entry)
    mark("sampling")

    # Stage 5: the volume.
    # The last fibre of the first half of a split gap must not be pulled towards the other head.
    split_columns = np.unique([s.gap * ss + ss // 2 for s in split.splits]).astype(np.int64)
    vol = build_volume(grid.points, normals, thickness, vs, params.method, params.offset_fibers, rng_volume,
                       split_columns=split_columns)
    mark("volume")

    # Stage 6: attachment, bend check and shortening.
    side_points, asked = {}, {}
    for side in (Side.START, Side.END):
        ids = case.areas_on(side)
        shares, counts = side_counts(case, side, area_meshes, n_fibres, params.area_shares, bool(split.splits))
        if shares is not None:
            asked.update(shares)
        side_points[side] = SideAreas(np.concatenate([attachment_points[i] for i in ids]),
                                      np.concatenate([np.full(len(attachment_points[i]), i) for i in ids]),
                                      counts, {i: lines[i] for i in ids if i in lines})
    att = attach(vol.fibres, vol.depth, side_points, params.pennation_threshold,
                 params.max_shortening, params.max_rounds, within("attachment"))
    notices += att.notices
    mark("attachment")

    # Stage 7: assemble and smooth.
    polylines = assemble(vol.fibres, att.window, att.start.target, att.end.target)
    runs = tendon_fibres(query, polylines, params.interpolation_subdivision, params.method, scale,
                         params.tendon_gap, params.tendon_runs)
    fibres = runs.fibres
    notices += runs.notices
    mark("smoothing")
    # Within-side numbers (ab0 -> 0) for users and files; the global indices stay for the arrays aligned with case.areas.
    number = np.array([a.index for a in case.areas], dtype=np.int64)
    start_global, end_global = att.start.area, att.end.area

    # The command line checks the case itself before calling us; say each thing once.
    notices = list(dict.fromkeys(notices))
    result = Decomposition(
        fibres=fibres, layer=vol.layer, depth=vol.depth, group=vol.group, column=vol.column,
        start_area=number[start_global], end_area=number[end_global],
        start_area_global=start_global, end_area_global=end_global,
        start_angle=att.start.angle, end_angle=att.end.angle,
        start_exceeds=att.exceeds_start, end_exceeds=att.exceeds_end,
        top_grid=grid.points, slice_normals=normals, thickness=thickness, splits=split.splits,
        attachment_points=attachment_points, area_meshes=area_meshes,
        shortening_rounds=att.rounds, normals_flipped=flipped, timings=timings, notices=notices,
        params=params, space=case.space, checked_case=case,
        in_muscle=runs.in_muscle, fascicle_length=runs.fascicle_length, tendon_length=runs.tendon_length,
        tendon_ends=runs.tendon,
        area_shares=asked or None, line_areas=tuple(sorted(lines)))
    if on_fibres is not None:
        on_fibres(replace(result, notices=list(result.notices), timings=dict(timings)))
    # Stage 8 (ours): the figures and notices that say whether the result can be trusted.
    result.quality, trust = assess(case, result, query, scale, within("quality"))
    result.notices += [n for n in trust if n not in result.notices]
    mark("quality")
    timings["total"] = timings["quality"]
    return result
