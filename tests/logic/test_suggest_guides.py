"""Suggest guides (issue 10) as the window's action does it, without a window: one undoable replacement."""

from __future__ import annotations

import numpy as np
import pytest

from musclegui.core.mesh.geometry import MeshQuery
from musclegui.core.model import Side
from musclegui.logic import OUTLINE, bundled_resources
from musclegui.logic.commands import SetPoints


def _snapshot(scene):
    return [(g, g.name, g.points.copy()) for g in scene.guides]


def _same(scene, snap) -> bool:
    guides = scene.guides
    return len(guides) == len(snap) and all(
        g is item and g.name == name and np.array_equal(g.points, pts) for g, (item, name, pts) in zip(guides, snap))


def _ring(scene, side):
    return np.concatenate([o.points for o in scene.outlines if o.side is side])


def _assert_on_surface_start_to_end(scene):
    q = MeshQuery(scene.muscle.mesh)
    pts = np.concatenate([g.points for g in scene.guides])
    assert np.abs(q.signed_distance(pts)).max() < 1e-6 * q.diagonal
    starts, ends = _ring(scene, Side.START), _ring(scene, Side.END)
    for g in scene.guides:
        d_start = np.linalg.norm(starts[:, None] - g.points[[0, -1]][None], axis=2).min(axis=0)
        d_end = np.linalg.norm(ends[:, None] - g.points[[0, -1]][None], axis=2).min(axis=0)
        assert d_start[0] < d_start[1] and d_end[1] < d_end[0], f"{g.name} does not run START to END"


def test_suggest_replaces_every_guide_in_one_undo_step(session, box_case):
    session.open_case(box_case)
    before = _snapshot(session.scene)
    assert len(before) == 4
    steps = session.undo.count()
    assert session.suggest_guides(6)
    guides = session.scene.guides
    assert len(guides) == 6 and all(len(g.points) == 11 for g in guides)
    assert not any(g is item for g in guides for item, _, _ in before)
    _assert_on_surface_start_to_end(session.scene)
    # In order across the muscle's width (the box's y), spread over most of it.
    ys = [g.points[:, 1].mean() for g in guides]
    assert np.all(np.diff(ys) > 0) or np.all(np.diff(ys) < 0)
    assert abs(ys[-1] - ys[0]) > 0.5 * 20.0
    assert session.undo.count() == steps + 1
    assert ("status", "Suggested 6 guide fibres, replacing the 4 there before (Ctrl+Z undoes it; edit them like "
            "drawn guides).") in session.messages
    suggested = _snapshot(session.scene)

    session.undo.undo()
    assert _same(session.scene, before)
    session.undo.redo()
    assert _same(session.scene, suggested)
    assert session.modified


def test_a_second_suggestion_after_an_edit_undoes_back_to_the_edit(session, box_case):
    session.open_case(box_case)
    original = _snapshot(session.scene)
    assert session.suggest_guides(5)
    first = _snapshot(session.scene)
    g = session.scene.guides[2]
    moved = g.points.copy()
    moved[5, 1] += 1.5  # across the top face, which it stays on
    session.undo.push(SetPoints(session.scene, g, moved, "Move point"))
    edited = _snapshot(session.scene)
    assert session.suggest_guides(3)
    assert len(session.scene.guides) == 3
    _assert_on_surface_start_to_end(session.scene)
    assert ("status", "Suggested 3 guide fibres, replacing the 5 there before (Ctrl+Z undoes it; edit them like "
            "drawn guides).") in session.messages
    session.undo.undo()
    assert _same(session.scene, edited)
    session.undo.undo()
    assert _same(session.scene, first)
    session.undo.undo()
    assert _same(session.scene, original)


def test_a_case_without_guides_gets_them_and_the_message_says_nothing_was_replaced(session, box_case):
    session.open_case(box_case)
    session.delete_all("guide")
    assert not session.scene.guides
    assert session.suggest_guides(4)
    assert len(session.scene.guides) == 4
    assert ("status", "Suggested 4 guide fibres (Ctrl+Z undoes it; edit them like drawn guides).") \
        in session.messages
    session.undo.undo()
    assert not session.scene.guides


def test_two_head_suggestion_spreads_over_both_heads(session):
    session.open_case(bundled_resources() / "samples" / "two_head")
    assert session.suggest_guides(6)
    _assert_on_surface_start_to_end(session.scene)
    # Each guide starts at the START area nearest to it: both heads' areas get guides.
    starts = [o for o in session.scene.outlines if o.side is Side.START]
    nearest = [int(np.argmin([np.linalg.norm(o.points - g.points[0], axis=1).min() for o in starts]))
               for g in session.scene.guides]
    assert sorted(set(nearest)) == [0, 1], f"START area nearest each guide: {nearest}"


@pytest.mark.parametrize("side", [Side.START, Side.END])
def test_a_missing_area_is_one_warning_and_changes_nothing(session, box_case, side):
    session.open_case(box_case)
    for o in [o for o in session.scene.outlines if o.side is side]:
        session.delete(o)
    before, steps = _snapshot(session.scene), session.undo.count()
    session.messages.clear()
    assert not session.suggest_guides(5)
    assert _same(session.scene, before) and session.undo.count() == steps
    warnings = [text for level, text in session.messages if level == "warning"]
    assert len(warnings) == 1 and f"without a {side.name} area" in warnings[0], session.messages
    assert ("status", warnings[0]) in session.messages


def test_no_muscle_and_a_bad_count_are_refused_in_one_line(session, box_case):
    assert not session.suggest_guides(5)
    assert session.messages[-1] == ("status", "No guides suggested: load or import a muscle before suggesting "
                                    "guide fibres")
    session.open_case(box_case)
    before = _snapshot(session.scene)
    for bad in (1, 0, -3, 41):
        assert not session.suggest_guides(bad)
        assert f"{bad} were asked for" in session.messages[-1][1]
    assert _same(session.scene, before)


def test_an_engine_refusal_is_one_warning(session, box_case):
    session.open_case(box_case)
    start = next(o for o in session.scene.outlines if o.side is Side.START)
    end = next(o for o in session.scene.outlines if o.side is Side.END)
    # The END ring moved onto the START bone, right next to the START ring: both meet the same end of the muscle.
    session.undo.push(SetPoints(session.scene, end, start.points + [0.0, 0.0, 0.01], "Move END ring"))
    end.bone = start.bone
    session.recut(end)
    before, steps = _snapshot(session.scene), session.undo.count()
    session.messages.clear()
    session.suggest_guides(5)
    assert _same(session.scene, before) and session.undo.count() == steps
    warnings = [text for level, text in session.messages if level == "warning"]
    assert len(warnings) == 1 and warnings[0].startswith("No guides suggested: ") \
        and "START and END areas" in warnings[0], session.messages


def test_a_suggestion_that_waited_for_a_new_case_is_dropped(session, box_case):
    session.open_case(box_case)
    queued = []
    session.submit = queued.append  # as while a run holds the window's jobs
    assert session.suggest_guides(5)
    assert len(queued) == 1
    session.open_case(box_case)  # a new case (new muscle item) arrives before the job runs
    before = _snapshot(session.scene)
    job = next(j for j in queued if j.title.startswith("Suggest"))
    job.apply(job.compute())
    assert _same(session.scene, before) and not session.undo.canUndo()
    assert "nothing was changed" in session.messages[-1][1]


def test_an_outline_edit_while_it_waited_drops_it_too(session, box_case):
    session.open_case(box_case)
    queued = []
    session.submit = queued.append
    assert session.suggest_guides(5)
    o = next(o for o in session.scene.outlines if o.side is Side.END)
    session.undo.push(SetPoints(session.scene, o, o.points * [1.0, 0.9, 0.9] + [0.0, 1.0, 0.5], "Shrink ring"))
    before = _snapshot(session.scene)
    job = next(j for j in queued if j.title.startswith("Suggest"))
    job.apply(job.compute())
    assert _same(session.scene, before)
    assert "nothing was changed" in session.messages[-1][1]


def test_live_mode_reruns_after_the_suggestion(session, box_case):
    session.open_case(box_case)
    session.set_live(True)
    asked = []
    session.runRequested.connect(asked.append)
    assert session.suggest_guides(5)
    assert asked, "live mode did not ask for a run after the guides changed"


def test_outlines_are_left_alone(session, box_case):
    session.open_case(box_case)
    rings = {o.uid: o.points.copy() for o in session.scene.outlines}
    areas = {o.uid: o.area for o in session.scene.outlines}
    assert session.suggest_guides(5)
    assert all(np.array_equal(o.points, rings[o.uid]) and o.area is areas[o.uid] for o in session.scene.outlines)
    assert len(session.scene.outlines) == len(rings) and len(session.items_of(OUTLINE)) == len(rings)
