"""Anatomy the thesis does not cover: tendon runs, line attachments, area shares, ends on the cut area.

Every test asserts geometry (points inside or outside the muscle, ends on
their band, counts per area, order along a line) on small hand-made cases.
"""

from __future__ import annotations

import json
import os

import numpy as np
import pytest
import pyvista as pv

from musclegui.core import Parameters, decompose, load_case
from musclegui.core.method.attach import SideAreas, match_side
from musclegui.core.io.case_settings import read_case_settings
from musclegui.core.errors import InputError
from musclegui.core.mesh.geometry import MeshQuery
from musclegui.core.io.case_folder import save_case
from musclegui.core.method.lines import cut_band, line_path, line_targets, looks_like_line
from musclegui.core.model import AttachmentArea, Side
from musclegui.core.mesh.rings import inside_ring
from musclegui.core.method.shares import split_counts
from musclegui.core.method.tendon import _last_exit, mark_tendons, route_inside

from .conftest import BOX, box_muscle_case, ring


def _outside_by(query: MeshQuery, points: np.ndarray) -> np.ndarray:
    """Distance outside the muscle (0 inside)."""
    inside = query.contains(points)
    d = query.distance(points)
    return np.where(inside, 0.0, d)


# --------------------------------------------------------------------------- tendon runs

def _gap_case(gap: float = 5.0):
    """The box case with its END bone and outline moved ``gap`` mm off the muscle's END face."""
    case = box_muscle_case()
    end = case.areas[1]
    end.bone = end.bone.translate((gap, 0, 0), inplace=False)
    end.outline = end.outline + np.array([gap, 0, 0])
    return case


def test_tendon_runs_leave_the_muscle_only_where_it_ends():
    case = _gap_case(5.0)
    result = decompose(case, Parameters(seed=3))
    query = MeshQuery(result.checked_case.muscle)
    assert result.tendon_length is not None and result.in_muscle is not None
    # Every fibre reaches a bone 5 mm off the END face: each has a tendon of about 5 mm there.
    assert np.all(result.tendon_length > 4.0) and np.all(result.tendon_length < 8.0)
    pts = np.concatenate(result.fibres)
    marks = np.concatenate(result.in_muscle)
    out = _outside_by(query, pts)
    # Marked tendon: really outside. Marked fascicle: inside (or on the surface).
    assert (~marks).sum() > 0
    assert out[~marks].min() > 0.0
    assert np.mean(out[marks] <= 0.5) >= 0.99
    # The tendon is the END's stretch: its points lie beyond the END face, towards the bone.
    assert pts[~marks][:, 0].min() >= BOX[0] - 1e-6
    # The fascicle and tendon lengths add up to the fibre's length.
    lengths = np.array([np.linalg.norm(np.diff(f, axis=0), axis=1).sum() for f in result.fibres])
    np.testing.assert_allclose(result.fascicle_length + result.tendon_length, lengths, rtol=1e-9)
    poly = result.to_polydata()
    assert set(np.unique(poly.point_data["in_muscle"])) == {0, 1}
    assert np.allclose(poly.cell_data["tendon_length"], result.tendon_length)
    q = result.quality
    assert q.tendon_fibres == result.n_fibres
    assert q.fascicle_inside_fraction >= 0.99


def test_tendon_runs_are_straight_and_the_thesis_option_smooths_them():
    case = _gap_case(5.0)
    ours = decompose(case, Parameters(seed=3))
    thesis = decompose(case, Parameters(seed=3, tendon_runs=False))
    # Same ends either way: the option changes the run, not the matching.
    np.testing.assert_allclose([f[-1] for f in ours.fibres], [f[-1] for f in thesis.fibres])
    for fibre, marks in zip(ours.fibres, ours.in_muscle):
        tail = fibre[~marks]
        if len(tail) >= 3:
            d = np.diff(tail, axis=0)
            d /= np.linalg.norm(d, axis=1, keepdims=True)
            assert np.all(np.einsum("ij,ij->i", d[1:], d[:-1]) > 1 - 1e-9)  # one straight line
    # The thesis's runs are part of the smoothed curve; ours end the spline where the muscle ends.
    assert not all(a.shape == b.shape and np.allclose(a, b) for a, b in zip(ours.fibres, thesis.fibres))


def test_samples_without_a_gap_keep_their_fibres_without_tendon_runs():
    """A case whose bones touch the muscle: the tendon option changes nothing."""
    case = box_muscle_case()
    a = decompose(case, Parameters(seed=1))
    b = decompose(case, Parameters(seed=1, tendon_runs=False))
    assert all(np.array_equal(x, y) for x, y in zip(a.fibres, b.fibres))


def _torus():
    return pv.ParametricTorus(ringradius=20.0, crosssectionradius=6.0, u_res=90, v_res=30, w_res=2) \
        .triangulate().clean()


def test_a_run_across_a_concave_face_is_routed_inside():
    query = MeshQuery(_torus())
    angles = np.radians([0.0, 130.0])
    # Both points inside the tube; the chord between them crosses the torus's hole.
    p = np.array([[20 * np.cos(angles[0]), 20 * np.sin(angles[0]), 0.0]])
    e = np.array([[20 * np.cos(angles[1]), 20 * np.sin(angles[1]), 0.0]])
    chord = p + np.linspace(0, 1, 30)[:, None] * (e - p)
    assert (~query.contains(chord)).any()
    exit_, dips = _last_exit(query, p, e, 0.5)
    assert dips[0] and not np.isfinite(exit_[0])  # it dips out and ends inside
    run = route_inside(query, p, e, margin=1.0, count=40, rounds=40)[0]
    assert query.contains(run[1:-1]).all()
    # Smooth: no turn between successive segments above 20 degrees.
    d = np.diff(run, axis=0)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    assert np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", d[1:], d[:-1]), -1, 1))).max() < 20.0


def test_marks_follow_the_geometry_not_the_construction():
    query = MeshQuery(box_muscle_case().muscle)
    inside_line = np.column_stack([np.linspace(10, 90, 50), np.full(50, 15.0), np.full(50, 10.0)])
    both_out = np.column_stack([np.linspace(-8, 108, 59), np.full(59, 15.0), np.full(59, 10.0)])
    in_muscle, fascicle, tendon = mark_tendons(query, [inside_line, both_out], 0.5)
    assert in_muscle[0].all() and tendon[0] == 0.0
    x = both_out[:, 0]
    expected = (x >= -0.5) & (x <= 100.5)
    assert np.array_equal(in_muscle[1], expected | (np.abs(x - np.clip(x, 0, 100)) <= 0.5))
    assert 13.5 < tendon[1] < 18.0  # 8 mm at each end, counted to the middle of the crossing segments


# --------------------------------------------------------------------------- shares

def test_split_counts_add_up_and_follow_the_shares():
    assert split_counts({0: 0.8, 1: 0.2}, 134) == {0: 107, 1: 27}
    counts = split_counts({0: 1 / 3, 1: 1 / 3, 2: 1 / 3}, 100)
    assert sum(counts.values()) == 100 and max(counts.values()) - min(counts.values()) <= 1


def test_match_side_gives_each_area_its_count_and_the_nearest_ends_take_the_far_area():
    rng = np.random.default_rng(0)
    f = 100
    p1 = np.column_stack([np.zeros(f), np.linspace(0, 50, f), np.zeros(f)])
    p2 = p1 + np.array([1.0, 0, 0])
    near = np.column_stack([np.full(f, -2.0), rng.uniform(0, 50, f), rng.uniform(-2, 2, f)])
    far = np.column_stack([np.full(f, -8.0), rng.uniform(45, 60, f), rng.uniform(-2, 2, f)])
    spec = SideAreas(np.concatenate([near, far]), np.repeat([0, 1], f), counts={0: 80, 1: 20})
    res = match_side(p1, p2, spec)
    assert np.bincount(res.area, minlength=2).tolist() == [80, 20]
    # The far area lies past y = 45: the ends that take it lie on its side.
    assert p1[res.area == 1, 1].mean() > p1[res.area == 0, 1].mean() + 10.0
    # Free matching (the thesis) starves it: the cost favours the near area.
    free = match_side(p1, p2, SideAreas(spec.points, spec.area))
    assert np.count_nonzero(free.area == 1) < 20


def test_shares_from_case_json_and_by_area(tmp_path):
    case = box_muscle_case()
    width = BOX[1]
    # A second START area: a small plate 6 mm off the muscle's START face, beside its lower half.
    small = pv.Box(bounds=(-16, -6, 0, width, -4, 8), level=6).triangulate().clean()
    outline = ring((-6.0, width / 2, 2.0), 0.3 * width, 4.0, 0)
    case.areas.insert(1, AttachmentArea(Side.START, 1, small, outline))
    by_area = decompose(case, Parameters(seed=2))
    counts = by_area.quality.area_fibres
    big_share = counts["START 0"]["asked"]
    assert 0.5 < big_share < 0.95
    got = counts["START 1"]["share"]
    assert abs(got - counts["START 1"]["asked"]) <= 0.03
    # Its fibres reach it by tendon runs (6 mm off the muscle).
    tendon_start = by_area.tendon_length[by_area.start_area_global == 1]
    assert np.median(tendon_start) > 4.0
    free = decompose(case, Parameters(seed=2, area_shares="free"))
    assert free.quality.area_fibres["START 1"]["asked"] is None
    # case.json: asked shares are honoured, and survive a save and a load.
    case.areas[0].share, case.areas[1].share = 0.6, 0.4
    save_case(case, tmp_path / "c")
    assert json.loads((tmp_path / "c" / "case.json").read_text())["areas"]["ao1"] == {"share": 0.4}
    loaded = load_case(tmp_path / "c")
    assert [a.share for a in loaded.areas if a.side is Side.START] == [0.6, 0.4]
    asked = decompose(loaded, Parameters(seed=2)).quality.area_fibres
    assert abs(asked["START 1"]["share"] - 0.4) <= 0.01 and asked["START 1"]["asked"] == pytest.approx(0.4)


# --------------------------------------------------------------------------- line attachments

def _cylinder(radius=10.0, length=120.0):
    cyl = pv.Cylinder(center=(0, 0, 0), direction=(0, 1, 0), radius=radius, height=length,
                      resolution=96, capping=True).triangulate().clean()
    return cyl.subdivide(2, "linear").clean()


def _line_on(cyl_radius=10.0, n=11, span=80.0):
    y = np.linspace(-span / 2, span / 2, n)
    return np.column_stack([np.full(n, -cyl_radius), y, np.zeros(n)])


def test_line_shape_rule():
    line = _line_on()
    assert looks_like_line(line)
    assert not looks_like_line(ring((0, 0, 0), 10, 8, 0))
    # A thin ring drawn round the line: a line too, whose middle line comes back.
    t = np.linspace(0, 2 * np.pi, 30, endpoint=False)
    thin = np.column_stack([np.zeros(30), 40 * np.cos(t), 1.5 * np.sin(t)])
    assert looks_like_line(thin)
    middle = line_path(thin, ordered=False)
    assert np.abs(middle[:, 2]).max() < 1.0 and np.ptp(middle[:, 1]) > 60
    shuffled = line[np.random.default_rng(1).permutation(len(line))]
    got = line_path(shuffled, ordered=False)[:, 1]
    assert np.array_equal(got, np.sort(line[:, 1])) or np.array_equal(got, np.sort(line[:, 1])[::-1])


def test_band_is_the_width_asked_for_along_the_line():
    cyl = _cylinder()
    line = _line_on()
    band = cut_band(cyl, line, 3.0)
    pts = np.asarray(band.mesh.points)
    # Every band point within half the width of the line (on the cylinder), on the line's face.
    seg = np.linspace(line[0], line[-1], 2000)
    from scipy.spatial import cKDTree
    d, _ = cKDTree(seg).query(pts)
    assert d.max() <= 1.5 + 0.05
    assert pts[:, 0].max() < -8.0
    area = band.mesh.area
    expected = 3.0 * 80.0 + np.pi * 1.5 ** 2
    assert abs(area - expected) / expected < 0.05


def test_line_targets_keep_the_order_and_cover_the_line():
    cyl = _cylinder()
    line = _line_on()
    band = cut_band(cyl, line, 3.0)
    rng = np.random.default_rng(4)
    y = rng.permutation(np.linspace(-30, 30, 60))
    p1 = np.column_stack([np.full(60, -20.0), y, rng.uniform(-4, 4, 60)])
    t = line_targets(p1, band)
    order = np.argsort(y)
    assert np.all(np.diff(t[order, 1]) > 0)  # in order along the line
    assert np.ptp(t[:, 1]) >= 0.8 * 80.0    # over at least 80 % of its length
    from scipy.spatial import cKDTree
    d, _ = cKDTree(np.linspace(line[0], line[-1], 2000)).query(t)
    assert d.max() <= 1.5 + 1e-6            # inside the band


def test_a_line_insertion_end_to_end():
    """The box's END on a cylinder, given as 11 landmarks along the contact line."""
    case = box_muscle_case()
    length, width, height = BOX
    radius = 12.0
    cyl = pv.Cylinder(center=(length + radius, width / 2, height / 2), direction=(0, 1, 0), radius=radius,
                      height=width + 30, resolution=120).triangulate().clean().subdivide(1, "linear").clean()
    n = 11
    landmarks = np.column_stack([np.full(n, length), np.linspace(1.0, width - 1.0, n), np.full(n, height / 2)])
    case.areas[1] = AttachmentArea(Side.END, 0, cyl, landmarks)
    result = decompose(case, Parameters(seed=5))
    assert any(n.code == "outline-is-line" for n in result.notices)
    assert result.line_areas == (1,)
    ends = np.array([f[-1] for f in result.fibres])
    from scipy.spatial import cKDTree
    d, _ = cKDTree(np.linspace(landmarks[0], landmarks[-1], 3000)).query(ends)
    assert np.mean(d <= 1.5 + 1e-6) >= 0.95       # within the 3 mm band
    assert np.ptp(ends[:, 1]) >= 0.8 * (width - 2.0)  # spread over its length
    assert result.quality.ends_in_ring["END"] == 1.0
    assert result.quality.crossing_pairs == 0
    # In order: the top layer's fibres, across the muscle, reach the line in the same order.
    top = np.flatnonzero((result.layer == 0) & (result.column >= 0))
    by_column = top[np.argsort(result.column[top])]
    assert np.all(np.diff(ends[by_column, 1]) > 0) or np.all(np.diff(ends[by_column, 1]) < 0)
    # Said otherwise in case.json, it is cut as a ring (and then fails: the points enclose no area).
    case.areas[1].line = False
    with pytest.raises(InputError):
        decompose(case, Parameters(seed=5))


# --------------------------------------------------------------------------- ends on the cut area

def test_ends_in_ring_agree_with_the_cut_when_the_outline_is_out_of_order():
    """An END outline on a curved bone, its 9 points listed out of ring order."""
    case = box_muscle_case()
    length, width, height = BOX
    radius = 40.0
    cyl = pv.Cylinder(center=(length + radius - 0.5, width / 2, height / 2), direction=(0, 1, 0), radius=radius,
                      height=width + 40, resolution=180).triangulate().clean().subdivide(1, "linear").clean()
    th = np.linspace(0, 2 * np.pi, 9, endpoint=False)
    # Round the contact on the cylinder: angle about its axis and height along it.
    ang = np.pi + 0.3 * np.sin(th)
    ys = width / 2 + 14.0 * np.cos(th)
    ring_pts = np.column_stack([length + radius - 0.5 + radius * np.cos(ang), ys, height / 2 + radius * np.sin(ang)])
    shuffled = ring_pts[[0, 4, 2, 7, 1, 5, 8, 3, 6]]
    case.areas[1] = AttachmentArea(Side.END, 0, cyl, shuffled)
    result = decompose(case, Parameters(seed=7))
    ends = np.array([f[-1] for f in result.fibres])
    assert result.quality.ends_in_ring["END"] == 1.0
    # An independent test on the bone's surface: unroll the cylinder and test the ring in order.
    def unrolled(p):
        a = np.arctan2(p[:, 2] - height / 2, p[:, 0] - (length + radius - 0.5))
        return np.column_stack([np.zeros(len(p)), radius * np.mod(a, 2 * np.pi), p[:, 1]])
    in_order = unrolled(ring_pts)
    assert inside_ring(unrolled(ends), in_order).mean() >= 0.99
    # The old figure, on the outline as given and its best-fit plane, said otherwise.
    assert inside_ring(ends, shuffled).mean() < 0.9


# --------------------------------------------------------------------------- case.json

def _settings(tmp_path, text):
    (tmp_path / "case.json").write_text(text)
    return read_case_settings(tmp_path)


def test_case_json_is_checked_field_by_field(tmp_path):
    assert _settings(tmp_path, '{"areas": {"ao1": {"share": 0.2}, "bo0": {"line": true, "band_width": 4}}}') == \
        {("a", 1): {"share": 0.2}, ("b", 0): {"line": True, "band_width": 4.0}}
    for text, field in [('{"areas": {"ao0": {"share": "x"}}}', "areas.ao0.share"),
                        ('{"areas": {"ao0": {"share": -1}}}', "areas.ao0.share"),
                        ('{"areas": {"bo0": {"line": 1}}}', "areas.bo0.line"),
                        ('{"areas": {"bo0": {"band_width": 0}}}', "areas.bo0.band_width"),
                        ('{"areas": {"bo0": {"colour": 1}}}', "colour"),
                        ('{"areas": {"xo0": {}}}', "xo0"),
                        ('{"areas": [1, 2]}', "areas"),
                        ('{"bones": 5}', "bones"),
                        ('{"areas": {"ao0": {"share": 1e999}}}', "areas.ao0.share"),
                        ("[" * 5000 + "]" * 5000, "nested"),
                        ("{not json", "JSON")]:
        with pytest.raises(InputError) as err:
            _settings(tmp_path, text)
        assert "case.json" in str(err.value) and field in str(err.value), text[:40]


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
def test_case_json_that_is_a_fifo_is_refused_without_hanging(tmp_path):
    os.mkfifo(tmp_path / "case.json")
    with pytest.raises(InputError, match="not a regular file"):
        read_case_settings(tmp_path)


def test_an_open_slicer_curve_as_an_outline_is_a_line(tmp_path):
    from musclegui.core.io.markups import markup_dict, write_markups

    case = box_muscle_case()
    save_case(case, tmp_path / "c")
    (tmp_path / "c" / "bo0.vtk").unlink()
    line = np.column_stack([np.full(11, 100.0), np.linspace(2, 28, 11), np.full(11, 10.0)])
    write_markups(tmp_path / "c" / "bo0.mrk.json", [markup_dict(line, "Curve", "bo0")])
    loaded = load_case(tmp_path / "c")
    end = [a for a in loaded.areas if a.side is Side.END][0]
    assert end.line is True and len(end.outline) == 11
    np.testing.assert_allclose(end.outline, line)


@pytest.mark.parametrize("depth", [1.0, 3.0])
def test_guides_under_the_surface_are_named_with_how_deep(depth):
    """Issue 28: guides 1-3 mm under the surface ran with no word (3 mm: none at all)."""
    case = box_muscle_case()
    case.guides[1] = case.guides[1] - [0.0, 0.0, depth]
    case.guides[3] = case.guides[3] - [0.0, 0.0, 0.2]          # within the tolerance: not named
    result = decompose(case, Parameters(seed=0))
    off = [n for n in result.notices if n.code == "guides-off-surface"]
    assert len(off) == 1 and off[0].guide == 1
    assert f"guide 1 up to {depth:.2g} mm under the surface" in off[0].message
    assert "guide 3" not in off[0].message


def test_guides_on_the_surface_get_no_such_notice():
    result = decompose(box_muscle_case(), Parameters(seed=0))
    assert not [n for n in result.notices if n.code == "guides-off-surface"]
