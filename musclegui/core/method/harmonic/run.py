"""A run of the harmonic method (``Parameters.fibre_method = "harmonic"``): areas, field, streamlines, checks.

:func:`musclegui.core.decompose` hands over to :func:`decompose_harmonic`
once the case is checked. The run's phases keep the thesis's names, so that
Times.csv, the progress bar and the reports read the same for both methods:
``areas`` (stage 1, shared), ``volume`` (voxelising and solving the field),
``attachment`` (tracing), ``smoothing`` (assembling the fibres) and
``quality`` (stage 8, shared); ``surface``, ``normals`` and ``sampling`` take
no time.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.spatial import cKDTree

from musclegui.core.method.areas import sample_attachment_points
from musclegui.core.method.attach import bend_angles
from musclegui.core.errors import InputError, Notice
from musclegui.core.mesh.geometry import mesh_query
from musclegui.core.method.harmonic.ends import bend_tails, spread_ends
from musclegui.core.method.harmonic.field import auto_step, end_points, solve_field, trace_streamlines
from musclegui.core.mesh.meshdata import signed_volume, surface_arrays
from musclegui.core.model import INNER, Decomposition, MuscleCase, Side
from musclegui.core.parameters import Parameters
from musclegui.core.progress import PhaseClock
from musclegui.core.checks.quality import assess
from musclegui.core.method.run_stages import prepare_areas, units_scale
from musclegui.core.method.shares import asked_shares, split_counts
from musclegui.core.method.volume import fibre_count

__all__ = ["HARMONIC_PROGRESS", "decompose_harmonic", "MAX_VOXELS", "FIBRES_WITHOUT_GUIDES"]

#: Each phase's end on the progress bar.
HARMONIC_PROGRESS = {"areas": 0.06, "surface": 0.06, "normals": 0.06, "sampling": 0.06, "volume": 0.62,
                     "attachment": 0.9, "smoothing": 0.92, "quality": 1.0}
#: Most voxels inside the muscle a grid step may give (about 1.5 GB of solver and field arrays).
MAX_VOXELS = 3_000_000
#: Fibres traced when the case has no guides to count them from.
FIBRES_WITHOUT_GUIDES = 300


def _fibre_total(case: MuscleCase, params: Parameters) -> int:
    if params.harmonic_fibres > 0:
        return params.harmonic_fibres
    if len(case.guides) >= 2:
        return fibre_count(len(case.guides), params.surface_subdivision, params.volume_subdivision)
    return FIBRES_WITHOUT_GUIDES


def _shares(case: MuscleCase, side: Side, area_meshes) -> dict[int, float]:
    """Each area's share of its side (by surface, or case.json's share); one area takes all."""
    ids = case.areas_on(side)
    asked = asked_shares(case, side, area_meshes, "area", False)
    return asked if asked is not None else {ids[0]: 1.0}


def _grid_step(case: MuscleCase, params: Parameters, scale: float) -> float:
    volume = abs(signed_volume(*surface_arrays(case.muscle)))
    step = params.harmonic_step * scale if params.harmonic_step > 0 else auto_step(case.muscle, volume)
    voxels = volume / step ** 3
    if voxels > MAX_VOXELS:
        raise InputError(f"harmonic_step {params.harmonic_step:g} would put about {voxels:,.0f} voxels inside the "
                         f"muscle (at most {MAX_VOXELS:,}); choose at least {(volume / MAX_VOXELS) ** (1 / 3):.3g} "
                         "or 0 to let the run choose", case.muscle_path)
    return step


def _off_muscle(points: np.ndarray, inside_centres: cKDTree, step: float) -> np.ndarray:
    """Whether each point lies more than a voxel from every voxel centre inside the muscle."""
    dist, _ = inside_centres.query(points)
    return dist > 1.5 * step


def decompose_harmonic(case: MuscleCase, params: Parameters, clock: PhaseClock, cache, muscle_key: tuple,
                       notices: list[Notice], on_fibres=None) -> Decomposition:
    """The harmonic method on a checked case (see :mod:`musclegui.core.method.harmonic.field`).

    Parameters
    ----------
    case : MuscleCase
        The checked and repaired copy (:func:`~musclegui.core.checks.validate.check_case`).
    params : Parameters
    clock : PhaseClock
        With :data:`HARMONIC_PROGRESS`; the run's times and cancel poll.
    cache : RunCache
    muscle_key : tuple
        The muscle's content key, for its query.
    notices : list of Notice
        What loading and checking found; the run's own are added to a copy.
    on_fibres : callable, optional
        As for :func:`~musclegui.core.decompose`.

    Returns
    -------
    Decomposition
        Every fibre runs from its seed on a START area to its end on an END
        area. ``layer``, ``depth`` and ``column`` mean nothing here (0, 0
        and -1), ``group`` is "inner", and the top grid, normals, thickness
        and splits are empty.
    """
    notices = list(notices)
    query = mesh_query(case.muscle, cache, key=muscle_key)
    scale, notices = units_scale(query, params, notices)
    total = _fibre_total(case, params)
    step = _grid_step(case, params, scale)
    area_meshes, attachment_points, lines, found = prepare_areas(case, params, scale, total, cache,
                                                                 clock.within("areas"))
    notices += found
    for phase in ("areas", "surface", "normals", "sampling"):
        clock.mark(phase)

    starts, ends = case.areas_on(Side.START), case.areas_on(Side.END)
    in_shares, out_shares = _shares(case, Side.START, area_meshes), _shares(case, Side.END, area_meshes)
    # The field depends on the geometry, the step, the boundary and the shares, never on the seed: a
    # re-run with a new seed, or live mode's next run, takes it from the cache (the "field" store).
    key = ("harmonic", muscle_key, tuple(cache.mesh_key(area_meshes[i]) for i in starts),
           tuple(cache.mesh_key(area_meshes[i]) for i in ends), float(step), params.harmonic_boundary,
           tuple(float(in_shares[i]) for i in starts), tuple(float(out_shares[i]) for i in ends))

    def solve():
        try:
            return solve_field(case.muscle, [area_meshes[i] for i in starts], [area_meshes[i] for i in ends], step,
                               [in_shares[i] for i in starts], [out_shares[i] for i in ends],
                               params.harmonic_boundary, progress=clock.within("volume"))
        except InputError as exc:
            raise InputError(exc.message, exc.path or case.muscle_path) from exc

    field = cache.get("field", key, solve)
    clock.mark("volume")

    # Seeds: the START areas' fibres in proportion to their shares, each area's spread over it afresh.
    counts = split_counts({i: in_shares[i] for i in starts}, total)
    seed_rngs = dict(zip(starts, (np.random.default_rng(s) for s in np.random.SeedSequence(
        [params.seed, 3]).spawn(len(starts)))))
    seeds, seed_area = [], []
    for i in starts:
        if counts[i]:
            seeds.append(sample_attachment_points(area_meshes[i], counts[i], seed_rngs[i], cache))
            seed_area.append(np.full(counts[i], i))
    seeds = np.concatenate(seeds) if seeds else np.empty((0, 3))
    seed_area = np.concatenate(seed_area) if seed_area else np.empty(0, dtype=np.int64)
    centres = cKDTree(field.origin + field.step * np.argwhere(field.inside))
    far = _off_muscle(seeds, centres, step)
    starts_at = seeds.copy()
    if far.any():
        # A seed on a bone off the muscle: the path starts inside, at the nearest voxel of its own area,
        # half a voxel towards the seed, and the straight run from the seed to there is its tendon.
        for i in np.unique(seed_area[far]):
            own = cKDTree(field.origin + field.step * np.argwhere(field.source == starts.index(int(i))))
            pick = np.flatnonzero(far & (seed_area == i))
            _, near = own.query(seeds[pick])
            c = own.data[near]
            towards = seeds[pick] - c
            towards /= np.maximum(np.linalg.norm(towards, axis=1), 1e-300)[:, None]
            starts_at[pick] = c + 0.4 * step * towards
    lines_of = trace_streamlines(field, starts_at, progress=clock.within("attachment"))
    clock.mark("attachment")

    reached = lines_of.reached
    end_meshes = [area_meshes[j] for j in ends]
    landing = end_points(field, lines_of.paths, lines_of.end_area, end_meshes)
    if params.harmonic_boundary == "flux":
        # Each fibre its own point on its END area (ends.py): converging streamlines landed on shared points.
        end_rngs = [np.random.default_rng(s) for s in np.random.SeedSequence([params.seed, 4]).spawn(len(ends))]
        ends_at = spread_ends(lines_of.paths, landing, lines_of.end_area, end_meshes, end_rngs, cache,
                              clock.within("smoothing"))
        paths = bend_tails(lines_of.paths, landing, ends_at, step)
    else:  # held potentials keep their landings, at right angles to the area (ends.py)
        ends_at, paths = landing, lines_of.paths
    end_far = np.zeros(len(seeds), dtype=bool)
    end_far[reached] = _off_muscle(ends_at[reached], centres, step)
    fibres, marks, tendon_ends = [], [], []
    for k in np.flatnonzero(reached):
        path = paths[k]
        head = [seeds[k]] if far[k] else []
        pts = np.vstack([*head, starts_at[k], path[1:], ends_at[k]])
        keep = np.concatenate([[True], np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9 * step])
        pts = pts[keep]
        fibres.append(pts)
        mark = np.ones(len(pts), dtype=bool)
        if far[k]:
            mark[0] = False
        if end_far[k]:
            mark[-1] = False
        marks.append(mark)
        tendon_ends.append((bool(far[k]), bool(end_far[k])))
    lost = np.flatnonzero(~reached)
    if len(lost):
        by_area = np.bincount(seed_area[lost], minlength=len(case.areas))
        where = ", ".join(f"{by_area[i]} from {case.areas[i].label}" for i in np.flatnonzero(by_area))
        notices.append(Notice("streamlines-lost", f"{len(lost)} of {len(seeds)} streamlines did not reach an END "
                              f"area and were left out ({where}): the flow there runs into a pocket of the "
                              "muscle away from the END areas, or along a wall"))
    n = len(fibres)
    end_area = np.array([ends[int(a)] for a in lines_of.end_area[reached]], dtype=np.int64)
    start_area = seed_area[reached].astype(np.int64)
    lengths = [np.linalg.norm(np.diff(f, axis=0), axis=1) for f in fibres]
    fascicle = np.array([seg[m[1:] & m[:-1]].sum() for seg, m in zip(lengths, marks)])
    tendon = np.array([seg.sum() for seg in lengths]) - fascicle
    # The bend where each fibre meets its attachment point, as stage 6 measures it (a fibre of two points: 0).
    first = np.array([f[:3] if len(f) > 2 else np.repeat(f[:1], 3, 0) for f in fibres]).reshape(-1, 3, 3)
    last = np.array([f[-3:] if len(f) > 2 else np.repeat(f[-1:], 3, 0) for f in fibres]).reshape(-1, 3, 3)
    start_angle = bend_angles(first[:, 1], first[:, 2], first[:, 0])
    end_angle = bend_angles(last[:, 1], last[:, 0], last[:, 2])
    clock.mark("smoothing")

    points_per_area = [np.empty((0, 3)) for _ in case.areas]
    for i in starts:
        points_per_area[i] = seeds[seed_area == i]
    for j in ends:
        points_per_area[j] = ends_at[reached][end_area == j]
    number = np.array([a.index for a in case.areas], dtype=np.int64)
    shares = {**in_shares, **out_shares} if (len(starts) > 1 or len(ends) > 1) else None
    result = Decomposition(
        fibres=fibres, layer=np.zeros(n, dtype=np.int64), depth=np.zeros(n), group=np.full(n, INNER),
        column=np.full(n, -1, dtype=np.int64),
        start_area=number[start_area] if n else np.empty(0, np.int64),
        end_area=number[end_area] if n else np.empty(0, np.int64),
        start_area_global=start_area, end_area_global=end_area,
        start_angle=start_angle, end_angle=end_angle,
        start_exceeds=start_angle > params.pennation_threshold, end_exceeds=end_angle > params.pennation_threshold,
        top_grid=np.empty((0, 0, 3)), slice_normals=np.empty((0, 3)), thickness=np.empty((0, 0)), splits=[],
        attachment_points=points_per_area, area_meshes=area_meshes, shortening_rounds=0, normals_flipped=False,
        timings=clock.timings, notices=list(dict.fromkeys(notices)), params=params, space=case.space,
        checked_case=case, in_muscle=marks, fascicle_length=fascicle, tendon_length=tendon,
        tendon_ends=np.array(tendon_ends, dtype=bool).reshape(n, 2), area_shares=shares,
        line_areas=tuple(sorted(lines)))
    if on_fibres is not None:
        on_fibres(replace(result, notices=list(result.notices), timings=dict(clock.timings)))
    result.quality, trust = assess(case, result, query, scale, clock.within("quality"))
    result.notices += [t for t in trust if t not in result.notices]
    clock.mark("quality")
    clock.timings["total"] = clock.timings["quality"]
    return result

