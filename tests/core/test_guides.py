"""The checks on guide fibres (core/checks/guides.py), each on guides made to break one rule."""

from __future__ import annotations

import numpy as np
import pytest
import pyvista as pv

from musclegui.core.checks import guides as g
from musclegui.core import Parameters, decompose
from musclegui.core.errors import InputError
from musclegui.core.checks.validate import check_case

from .conftest import box_muscle_case, small_case


def straight(n=4, k=9, width=20.0, length=40.0):
    xs = np.linspace(1, length - 1, k)
    return [np.column_stack([xs, np.full(k, y), np.full(k, 10.0)]) for y in np.linspace(2, width - 2, n)]


def codes(problems):
    return sorted({p.code for p in problems})


def test_good_guides_have_no_problem():
    case = small_case(n_guides=4)
    assert g.guide_problems(case.guides, case.muscle) == []
    assert g.count_problems(case.guides) == [] and g.on_top_problems(case.guides) == []
    assert g.outside_box_problems(case.guides, case.muscle.bounds) == []
    starts = [a.outline.mean(axis=0) for a in case.areas if a.side.name == "START"]
    ends = [a.outline.mean(axis=0) for a in case.areas if a.side.name == "END"]
    assert g.reversed_problem(case.guides, starts, ends) is None


def test_counts_and_repeats():
    guides = straight(3)
    guides[0] = np.repeat(guides[0][:1], 4, axis=0)       # 4 copies of one point
    guides[2] = np.insert(guides[2], [3, 3, 6], guides[2][[2, 2, 5]], axis=0)  # 3 repeats
    found = g.count_problems(guides)
    assert [(p.code, p.guide, p.fatal) for p in found] == [("too-few", 0, True), ("repeats", 2, False)]
    assert found[1].points == (3, 4, 8)
    assert np.array_equal(g.drop_repeats(guides[2]), straight(3)[2])
    assert g.count_problems(guides[:1])[0].code == "too-few-guides"
    # A ring's closing repeat counts only with ring=True.
    square = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 0]], float)
    assert len(g.drop_repeats(square)) == 5 and len(g.drop_repeats(square, ring=True)) == 4


def test_guides_on_top_of_each_other_and_crossing():
    guides = straight(4)
    guides[2] = guides[1].copy()
    found = g.on_top_problems(guides)
    assert [(p.guide, p.other, p.fatal) for p in found] == [(2, 1, True)]
    crossing = straight(3)
    crossing[1] = crossing[1].copy()
    crossing[1][4, 1] = crossing[0][4, 1]        # guide 1 touches guide 0 at its middle vertex
    found = g.crossing_problems(crossing)
    assert {(p.guide, p.other) for p in found} == {(0, 1), (1, 0)}
    assert all(4 in p.points for p in found)


def test_vertex_counts_direction_and_order():
    guides = straight(5)
    guides[3] = guides[3][::2]
    found = g.vertex_count_problems(guides)
    assert [(p.guide, p.code) for p in found] == [(3, "vertex-count")] and "most have 9" in found[0].message
    back = straight(5)
    back[1] = back[1][::-1].copy()
    assert [(p.guide, p.code) for p in g.direction_problems(back)] == [(1, "direction")]
    shuffled = straight(5)
    shuffled[2], shuffled[3] = shuffled[3], shuffled[2]
    assert [p.guide for p in g.order_problems(shuffled)] == [3]  # the one step backwards ends at position 3
    assert g.order_problems(straight(5)) == []


def test_outside_box_and_off_surface():
    case = small_case()
    moved = [x.copy() for x in case.guides]
    moved[1] = moved[1] + [0.0, 0.0, 50.0]       # far above the muscle
    found = g.outside_box_problems(moved, case.muscle.bounds)
    assert [(p.guide, len(p.points)) for p in found] == [(1, 9)]
    lifted = [x.copy() for x in case.guides]
    lifted[2][3, 2] += 2.0
    off = g.off_surface_problems(lifted, case.muscle)
    assert [(p.guide, p.points) for p in off] == [(2, (3,))] and "up to 2" in off[0].message


def test_reversed_relative_to_the_areas():
    case = small_case()
    starts = [case.areas[0].outline.mean(axis=0)]
    ends = [case.areas[1].outline.mean(axis=0)]
    backwards = [x[::-1] for x in case.guides]
    found = g.reversed_problem(backwards, starts, ends)
    assert found is not None and found.code == "reversed" and found.guide is None and not found.fatal
    assert g.reversed_problem(case.guides, starts, ends) is None
    assert g.reversed_problem(backwards, [], ends) is None  # no START area: nothing to tell


def test_the_engine_and_the_gui_apply_the_same_checks():
    from musclegui.logic.problems import guide_problems

    case = small_case()
    case.guides[2] = case.guides[1].copy()
    with pytest.raises(InputError, match="guide fibres 1 and 2 lie on top of each other") as err:
        check_case(case)
    assert err.value.guide == 2
    assert {p.code for p in guide_problems(case.guides, case.muscle)} == {"crossing", "on-top"}
    # Reversed guides: the engine turns them round, the GUI marks every guide.
    case = box_muscle_case(level=12)
    starts = [case.areas[0].outline.mean(axis=0)]
    ends = [case.areas[1].outline.mean(axis=0)]
    backwards = [x[::-1].copy() for x in case.guides]
    marks = [p for p in guide_problems(backwards, case.muscle, start_centres=starts, end_centres=ends)
             if p.code == "reversed"]
    assert sorted(p.guide for p in marks) == list(range(len(backwards)))
    assert marks[0].message.startswith("The guides start at the END areas")
    case.guides = backwards
    result = decompose(case, Parameters(seed=1))
    assert any(n.code == "guides-reversed" and "start at the END areas" in n.message for n in result.notices)


def test_checks_do_not_change_their_input():
    guides = straight(4)
    guides[1] = np.repeat(guides[1], 2, axis=0)
    before = [x.copy() for x in guides]
    muscle = pv.Box(bounds=(0, 40, 0, 20, 0, 10), level=2).triangulate()
    g.guide_problems(guides, muscle, start_centres=[[0, 10, 5]], end_centres=[[40, 10, 5]])
    g.on_top_problems(guides)
    g.outside_box_problems(guides, muscle.bounds)
    assert all(np.array_equal(a, b) for a, b in zip(guides, before))
