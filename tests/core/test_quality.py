"""The trust checks at the end of every run: area-far, fibres-outside and the quality figures."""

from __future__ import annotations

import copy
import json
import re

import numpy as np
import pytest

from musclegui.core import Parameters, decompose
from musclegui.core.mesh.geometry import MeshQuery
from musclegui.core.analysis.reports import report_dict, write_report_json
from musclegui.core.model import AttachmentArea, MuscleCase, Side
from musclegui.core.checks.fibre_measures import (crossing_pairs, distance_to_fibres, interior_sample, merging_pairs,
                                                  points_at)
from musclegui.core.checks.quality import OUTSIDE_TOLERANCE, assess
from musclegui.samples.box import make_box_case as make_box_sample

from .conftest import box_muscle_case
from tests.helpers.samples import ROOT, SAMPLES, run
from tests.helpers.geometry import inner_points


def sample_case(sample) -> MuscleCase:
    """A MuscleCase from a generated sample, in memory."""
    areas = [AttachmentArea(side, k, a.bone, np.asarray(a.outline, float))
             for side, group in ((Side.START, sample.start), (Side.END, sample.end)) for k, a in enumerate(group)]
    return MuscleCase(sample.muscle, [np.asarray(g, float) for g in sample.guides], areas)


def codes(result, code):
    return [n for n in result.notices if n.code == code]


def fascicle_points(fibre: np.ndarray, in_muscle: np.ndarray, tendon_ends: np.ndarray) -> np.ndarray:
    """The fibre with the points of its built tendon runs blanked out (NaN rows)."""
    built = np.where(np.arange(len(fibre)) >= len(fibre) // 2, tendon_ends[1], tendon_ends[0])
    return np.where((in_muscle | ~built)[:, None], fibre, np.nan)


# ----------------------------------------------------------------------------- area-far

def test_area_far_fires_for_an_outline_10_mm_off_a_20_mm_thick_muscle():
    case = box_muscle_case()                       # 20 mm thick, START plate 10 mm thick behind x = 0
    case.areas[0].outline = case.areas[0].outline + [-10.0, 0.0, 0.0]   # onto the plate's far face
    result = decompose(case, Parameters(seed=1))
    far = codes(result, "area-far")
    assert len(far) == 1 and far[0].area == 0
    assert "START area 0" in far[0].message and "10 mm" in far[0].message
    # The misplaced area makes fibres run outside the muscle to reach it, and that is said too: as
    # tendon runs from where the muscle ends, or, with the thesis's runs, as fibres leaving it.
    assert codes(result, "tendon-runs") and not codes(result, "fibres-outside")
    assert codes(decompose(case, Parameters(seed=1, tendon_runs=False)), "fibres-outside")


def test_area_far_fires_for_the_box_samples_outline_on_its_bones_far_face():
    sample = make_box_sample(triangles=4000)
    case = sample_case(sample)
    end = case.areas[1]
    end.outline = end.outline.copy()
    end.outline[:, 0] = end.bone.bounds[1]       # the END block's far face, 12 mm beyond the muscle
    result = decompose(case, Parameters(seed=0))
    far = codes(result, "area-far")
    assert [n.area for n in far] == [1] and "END area 0" in far[0].message


def test_an_outline_dipping_into_the_muscle_does_not_count():
    case = box_muscle_case()
    # Half the ring pushed 3 mm into the muscle, the rest on the plate: the inside half is ignored,
    # the rest lies on the surface.
    ring = case.areas[0].outline.copy()
    ring[::2, 0] += 3.0
    case.areas[0].outline = ring
    quality, notices = assess(case, decompose(case, Parameters(seed=1)), MeshQuery(case.muscle))
    assert not [n for n in notices if n.code == "area-far"]


def test_area_far_tolerance_is_a_parameter_scaled_for_metres():
    case = box_muscle_case()
    start = case.areas[0]
    start.bone = start.bone.translate((-4.0, 0.0, 0.0), inplace=False)      # a 4 mm gap to the muscle
    start.outline = start.outline + [-4.0, 0.0, 0.0]
    assert not codes(decompose(case, Parameters(seed=1)), "area-far")           # 4 mm < 5 mm
    assert codes(decompose(case, Parameters(seed=1, area_far_tolerance=3.0)), "area-far")
    with pytest.raises(ValueError, match="area_far_tolerance"):
        Parameters(area_far_tolerance=0.0)
    # The same case in metres: the tolerance scales with the units.
    metres = box_muscle_case()
    metres.muscle = metres.muscle.scale(1e-3, inplace=False)
    metres.guides = [g * 1e-3 for g in metres.guides]
    for area, shift in zip(metres.areas, (-12.0, 0.0)):
        area.bone = area.bone.translate((shift, 0.0, 0.0), inplace=False).scale(1e-3, inplace=False)
        area.outline = (area.outline + [shift, 0.0, 0.0]) * 1e-3
    far = codes(decompose(metres, Parameters(seed=1)), "area-far")
    assert [n.area for n in far] == [0] and " m " in far[0].message


@pytest.mark.parametrize("name", SAMPLES)
def test_no_bundled_sample_has_a_far_area(name):
    case, meta, result = run(name)
    # two_origin and fan put an area off the muscle on purpose (its tendon runs reach it): exactly that one is told.
    meant = {1} if "small_origin_gap_mm" in meta else ({1} if "insertion_gap_mm" in meta else set())
    assert {n.area for n in codes(result, "area-far")} == meant, codes(result, "area-far")
    # The margin behind the default: every outline point outside the muscle lies within half the tolerance.
    q = MeshQuery(case.muscle)
    for k, area in enumerate(case.areas):
        if k in meant:
            continue
        d = q.signed_distance(area.outline)
        assert d.max() < 0.5 * result.params.area_far_tolerance, (area.label, d.max())


# ----------------------------------------------------------------------------- fibres-outside

def test_fibres_outside_fires_when_the_end_area_is_far_outside():
    case = box_muscle_case()
    end = case.areas[1]
    # Move the END bone and its outline 15 mm away from the muscle: fibres must bridge the gap.
    end.bone = end.bone.translate((15.0, 0.0, 0.0), inplace=False)
    end.outline = end.outline + [15.0, 0.0, 0.0]
    # They bridge it by tendon runs, said in a notice; with the thesis's runs, fibres leave the muscle.
    assert len(codes(decompose(case, Parameters(seed=1)), "tendon-runs")) == 1
    result = decompose(case, Parameters(seed=1, tendon_runs=False))
    out = codes(result, "fibres-outside")
    assert len(out) == 1
    q = MeshQuery(case.muscle)
    named = out[0].fibres
    assert len(named) >= 0.5 * result.n_fibres
    for i in named[:20]:
        assert q.signed_distance(inner_points(result.fibres[i])).max() > OUTSIDE_TOLERANCE
    assert result.quality.inside_fraction < 0.99


@pytest.mark.parametrize("name", SAMPLES)
def test_fibres_outside_names_only_fibres_that_really_leave(name):
    case, _, result = run(name)
    q = MeshQuery(case.muscle)
    for notice in codes(result, "fibres-outside"):
        for i in notice.fibres:
            d = q.signed_distance(inner_points(result.fibres[i]))
            assert d.max() > OUTSIDE_TOLERANCE, f"{name}: fibre {i} is named but stays within the tolerance"


@pytest.mark.parametrize("name", SAMPLES)
def test_fibres_outside_misses_no_fibre_that_clearly_leaves(name):
    # The converse: measured densely (every point of the inner 90 %), each fibre that leaves by
    # twice the tolerance is named, and the notice's largest distance is close to the truth. (The
    # check looks at every vertex, since over a cleft the top grid's own vertices may lie outside,
    # and at every point of the straight runs to the bones; between those it looks at segment
    # middles, so a fibre leaving by a little more than the tolerance may go unnamed.)
    case, _, result = run(name)
    q = MeshQuery(case.muscle)
    # Tendon runs (marked on the fibre) leave the muscle where it ends, by design.
    kept = [fascicle_points(f, m, t) for f, m, t in zip(result.fibres, result.in_muscle, result.tendon_ends)]
    worst = np.array([q.signed_distance(inner_points(k, f)).max() for k, f in zip(kept, result.fibres)])
    named = {i for n in codes(result, "fibres-outside") for i in n.fibres}
    clearly = set(np.flatnonzero(worst > 2 * OUTSIDE_TOLERANCE).tolist())
    assert clearly <= named, f"{name}: fibres {sorted(clearly - named)[:10]} leave by up to {worst.max():.2f} mm, unnamed"
    if worst.max() > 2 * OUTSIDE_TOLERANCE:
        told = float(re.search(r"by up to ([0-9.]+)", codes(result, "fibres-outside")[0].message).group(1))
        assert told >= 0.8 * worst.max(), f"{name}: the notice says {told} mm, the fibres leave by {worst.max():.2f}"


@pytest.mark.parametrize("name", ["box", "pennate", "half_ring"])
def test_fibres_outside_is_silent_where_every_fibre_stays_in(name):
    case, _, result = run(name)
    q = MeshQuery(case.muscle)
    worst = max(q.signed_distance(inner_points(f)).max() for f in result.fibres)
    assert worst <= OUTSIDE_TOLERANCE
    assert not codes(result, "fibres-outside")


# ----------------------------------------------------------------------------- the figures

def convex_contains(points: np.ndarray, ring: np.ndarray) -> np.ndarray:
    """Inside a convex planar ring: on the inner side of every edge (an independent test)."""
    centre = ring.mean(axis=0)
    normal = np.cross(ring, np.roll(ring, -1, axis=0)).sum(axis=0)     # Newell's normal: fine with collinear runs
    edge = np.roll(ring, -1, axis=0) - ring
    side = np.einsum("ij,ij->i", np.cross(edge, centre - ring), np.broadcast_to(normal, edge.shape))
    rel = points[:, None, :] - ring[None]
    s = np.einsum("pij,ij->pi", np.cross(edge[None], rel), np.broadcast_to(normal, edge.shape))
    return np.all(s * side[None] >= 0, axis=1)


def closest_approach(a: np.ndarray, b: np.ndarray) -> float:
    """Smallest distance between the inner 90 % of two fibres, densely resampled (brute force)."""
    from musclegui.core.checks.fibre_measures import points_at
    fr = np.linspace(0.05, 0.95, 1500)
    pa, pb = points_at([a, b], fr)
    return float(np.linalg.norm(pa[:, None] - pb[None], axis=-1).min())


def test_quality_figures_on_the_box_sample():
    case, meta, result = run("box")
    quality = result.quality
    assert quality.inside_fraction >= 0.99
    assert quality.points_checked >= 10 * result.n_fibres
    # Crossings are rare, and every pair counted really passes through the other's place (the offsets
    # of the inner layers can swap two neighbours near an end): they come far closer than the spacing.
    found = crossing_pairs(result.fibres, result.layer, result.column)
    assert quality.crossing_pairs == len(found) <= 2
    for i, j in found:
        assert closest_approach(result.fibres[i], result.fibres[j]) < 0.5 * quality.spacing_median
    # Every fibre spans the box from the START bone (x = 0) to the END bone (x = 120).
    assert 120.0 <= quality.length_min <= quality.length_median <= quality.length_max < 140.0
    # The fibres fill the box: 134 fibres in 40 x 20 mm leave no interior point far from a fibre.
    assert 0 < quality.coverage_p95 < 4.0
    assert 0 < quality.spacing_min <= quality.spacing_median < 4.0
    assert quality.bends_over_threshold == len(result.exceeding) == 0
    assert quality.bend_max == pytest.approx(np.degrees(max(result.start_angle.max(), result.end_angle.max())))
    # Ends in their ring: the box's rings are convex and planar, so an edge-by-edge test checks the figure.
    for side, end, areas in (("START", 0, result.start_area_global), ("END", -1, result.end_area_global)):
        tips = np.array([f[end] for f in result.fibres])
        expected = np.mean([convex_contains(tips[k:k + 1], case.areas[a].outline)[0] for k, a in enumerate(areas)])
        assert quality.ends_in_ring[side] == pytest.approx(expected)


@pytest.mark.parametrize("name", SAMPLES)
def test_every_sample_ends_inside_its_rings_with_no_fallback(name):
    _, _, result = run(name)
    assert min(result.quality.ends_in_ring.values()) >= 0.99, result.quality.ends_in_ring
    assert not [n for n in result.notices if "fallback" in n.code or "could not cut" in n.message]


def test_a_hand_made_crossing_is_counted():
    _, _, result = run("box")
    before = {tuple(p) for p in crossing_pairs(result.fibres, result.layer, result.column)}
    # Two neighbours in the middle layer swap their second halves: an X through the belly.
    a = int(np.flatnonzero((result.layer == 2) & (result.column == 7))[0])
    b = int(np.flatnonzero((result.layer == 2) & (result.column == 8))[0])
    fibres = [f.copy() for f in result.fibres]
    fa, fb = fibres[a], fibres[b]
    n = len(fa)
    w = np.clip((np.arange(n) - 0.6 * n) / (0.2 * n), 0, 1)[:, None]      # blend from one to the other
    fibres[a], fibres[b] = (1 - w) * fa + w * fb, (1 - w) * fb + w * fa
    found = crossing_pairs(fibres, result.layer, result.column)
    assert {tuple(p) for p in found} - before == {(a, b)}
    assert (a, b) not in before


def test_coverage_grows_when_fibres_are_missing():
    case, _, result = run("box")
    q = MeshQuery(case.muscle)
    rng = np.random.default_rng(3)
    sample = interior_sample(q, 2000, 2000, rng)
    assert q.contains(sample).all()
    # Uniform in volume: the sample's mean is the box's centre, its spread that of a uniform box.
    assert np.allclose(sample.mean(axis=0), [60, 0, 10], atol=[3, 1.5, 0.8])
    assert np.std(sample[:, 2]) == pytest.approx(20 / np.sqrt(12), rel=0.1)
    pts = np.concatenate(result.fibres)
    fid = np.repeat(np.arange(result.n_fibres), [len(f) for f in result.fibres])
    full = np.percentile(distance_to_fibres(sample, pts, fid), 95)
    top = result.layer[fid] == 0
    only_top = np.percentile(distance_to_fibres(sample, pts[top], fid[top]), 95)
    assert full < 4.0 and only_top > 10.0   # the top layer alone leaves the bottom half uncovered


def test_report_json_has_the_quality_block_and_the_notices(tmp_path):
    case = box_muscle_case()
    case.areas[0].outline = case.areas[0].outline + [-10.0, 0.0, 0.0]
    result = decompose(case, Parameters(seed=1))
    path = write_report_json(tmp_path / "report.json", result, case)
    data = json.loads(path.read_text())            # strict JSON: no NaN slipped in
    assert data == json.loads(json.dumps(report_dict(result, case)))
    q = data["quality"]
    assert set(q) >= {"inside_fraction", "ends_in_ring", "spacing_min", "spacing_median", "crossing_pairs",
                      "coverage_p95", "length_min", "length_median", "length_max", "bend_max",
                      "bends_over_threshold"}
    assert set(q["ends_in_ring"]) == {"START", "END"}
    assert {"area-far", "tendon-runs"} <= {n["code"] for n in data["notices"]}
    assert {"fascicle_inside_fraction", "turn_p95", "tendon_fibres", "area_fibres"} <= set(q)


def test_second_run_gives_the_same_figures():
    case = box_muscle_case()
    a = decompose(case, Parameters(seed=4)).quality.to_dict()
    b = decompose(case, Parameters(seed=4)).quality.to_dict()
    assert a == b


@pytest.mark.parametrize("fibre", [0, -1])
def test_a_short_bulge_one_smoothed_segment_long_is_reported(fibre):
    # The inside test looks at one point per smoothed segment (its middle): a fibre that leaves
    # the muscle over a single segment, between two vertices, must still be named.
    case = box_muscle_case()
    result = decompose(case, Parameters(seed=2))
    assert not codes(result, "fibres-outside")
    fibres = [f.copy() for f in result.fibres]
    f = fibres[fibre]
    is_ = result.params.interpolation_subdivision
    # A bump one segment long, its peak off the segment's middle (the point the check looks at),
    # 3 mm above the top face, whatever the fibre's depth.
    start = (len(f) // 2 // is_) * is_ + is_ // 4
    part = slice(start, start + is_ + 1)
    bump = np.clip(2.0 * np.sin(np.linspace(0.0, np.pi, is_ + 1)), 0.0, 1.0)   # out over 2/3 of the segment
    f[part, 2] += bump * (case.muscle.bounds[5] + 3.0 - f[part, 2])
    bulged = copy.copy(result)
    bulged.fibres = fibres
    quality, notices = assess(case, bulged, MeshQuery(case.muscle))
    out = [n for n in notices if n.code == "fibres-outside"]
    index = fibre % len(fibres)
    assert len(out) == 1 and out[0].fibres == (index,)
    # Its exact worst distance, measured independently, is what makes it leave.
    assert MeshQuery(case.muscle).signed_distance(f[part]).max() > 2.5
    assert quality.inside_fraction < 1.0
    # The untouched run says nothing, with the same checks on the same query.
    _, clean = assess(case, result, MeshQuery(case.muscle))
    assert not [n for n in clean if n.code == "fibres-outside"]


def _parallel_grid(n: int = 5, spacing: float = 1.0, length: float = 20.0, points: int = 41) -> list[np.ndarray]:
    z = np.linspace(0.0, length, points)
    return [np.column_stack([np.full_like(z, i * spacing), np.full_like(z, j * spacing), z])
            for i in range(n) for j in range(n)]


def _beside(fibre: np.ndarray, offset: np.ndarray) -> np.ndarray:
    return fibre + np.column_stack([offset, np.zeros_like(offset), np.zeros_like(offset)])


def test_a_fibre_that_joins_another_and_runs_with_it_is_named_with_it():
    fibres = _parallel_grid()
    z = fibres[12][:, 2] / 20.0
    # Starts half way to the next fibre, joins fibre 12 by a third of the way and stays 0.02 off it.
    joiner = _beside(fibres[12], 0.02 + 0.48 * np.clip(1.0 - 3.0 * z, 0.0, None))
    assert merging_pairs(fibres + [joiner]).tolist() == [[12, 25]]


def test_a_fibre_close_to_another_over_less_than_half_its_length_does_not_merge():
    fibres = _parallel_grid()
    z = fibres[12][:, 2] / 20.0
    # Within 0.02 of fibre 12 from 35 % to 75 % of the way (44 % of the inner 90 %), half a spacing off elsewhere.
    visitor = _beside(fibres[12], np.where((z >= 0.35) & (z <= 0.75), 0.02, 0.5))
    assert merging_pairs(fibres + [visitor]).tolist() == []
    assert merging_pairs(fibres[:2]).shape == (0, 2)   # two fibres have no spacing to compare with


def test_a_run_whose_fibres_merge_says_so_and_names_them(tmp_path):
    case, _, result = run("box")
    doubled = copy.copy(result)
    joiner = _beside(result.fibres[7], np.full(len(result.fibres[7]), 0.01))
    n = result.n_fibres
    # Every per-fibre figure of the result gets fibre 7's again, for the copy that runs 0.01 mm beside it.
    for name, value in vars(result).items():
        if isinstance(value, np.ndarray) and value.ndim and len(value) == n:
            setattr(doubled, name, np.concatenate([value, value[7:8]]))
        elif isinstance(value, list) and len(value) == n:
            setattr(doubled, name, value + [value[7]])
    doubled.fibres = list(result.fibres) + [joiner]
    quality, notices = assess(case, doubled, MeshQuery(case.muscle))
    assert quality.merging_pairs == 1
    merge = [n for n in notices if n.code == "fibres-merge"]
    assert len(merge) == 1 and set(merge[0].fibres) == {7, result.n_fibres}
    assert f"fibres 7 & {result.n_fibres}" in merge[0].message
    assert result.quality.merging_pairs == 0


def test_fibres_that_start_or_end_on_one_point_are_named():
    case, _, result = run("box")
    quality, notices = assess(case, result, MeshQuery(case.muscle))
    assert not [n for n in notices if n.code == "fibres-share-ends"]
    shared = copy.copy(result)
    shared.fibres = list(result.fibres)
    shared.fibres[9] = np.vstack([shared.fibres[9][:-1], result.fibres[4][-1:]])   # fibre 9 ends on fibre 4's end
    _, notices = assess(case, shared, MeshQuery(case.muscle))
    (notice,) = [n for n in notices if n.code == "fibres-share-ends"]
    assert notice.fibres == (4, 9) and "fibres 4 & 9" in notice.message and "held-potential" not in notice.message


@pytest.mark.parametrize("name", SAMPLES)
def test_no_two_fibres_of_a_sample_run_as_one(name):
    _, _, result = run(name)
    assert result.quality.merging_pairs == 0 and not codes(result, "fibres-merge")


def test_fibres_merge_names_the_harmonic_streamlines_that_run_together_and_only_those():
    from musclegui.core import load_case

    result = decompose(load_case(ROOT / "four_head"), Parameters(seed=0, fibre_method="harmonic", harmonic_fibres=80))
    # Measured independently of the check: each pair's mean distance over the inner 90 %, against the belly spacing.
    at = points_at(result.fibres, np.linspace(0.05, 0.95, 19))
    belly = at[:, 9]
    spacing = np.median(np.sort(np.linalg.norm(belly[:, None] - belly[None], axis=2), axis=1)[:, 1])
    a, b = np.triu_indices(result.n_fibres, k=1)
    apart = np.linalg.norm(at[a] - at[b], axis=2).mean(axis=1)
    named = {i for n in codes(result, "fibres-merge") for i in n.fibres}
    for i in named:   # each named fibre runs with another
        mine = (a == i) | (b == i)
        assert apart[mine].min() < 0.25 * spacing, f"fibre {i} is named but keeps {apart[mine].min():.3g} away"
    # four_head's two converging pairs keep 10-11 % of the belly spacing apart on average (the next pair 31 %).
    together = apart < 0.15 * spacing
    assert together.sum() == 2
    assert set(a[together]) | set(b[together]) <= named, "a pair of fibres running as one is not named"
    assert result.quality.merging_pairs == sum(len(n.fibres) for n in codes(result, "fibres-merge")) // 2

