"""The session's live policy while a guide point is dragged: ask for a run ahead, and give its input."""

from __future__ import annotations

import numpy as np

from musclegui.core.cache import case_key
from musclegui.logic.commands import SetPoints
from musclegui.logic.session import DRAG_PAUSE_MS


def _drag(session, item, dy):
    pts = item.points.copy()
    pts[len(pts) // 2, 1] += dy
    session.scene.preview_points(item, pts)      # what the point tool does at each move
    return pts


def test_a_dragged_guide_asks_for_a_run_ahead_in_live_mode_only(session, box_case):
    session.open_case(box_case)
    asked = []
    session.aheadRequested.connect(asked.append)
    guide = session.scene.guides[1]
    _drag(session, guide, 0.3)
    assert asked == [] and session.ahead_input() is None      # live mode is off
    session.set_live(True)
    _drag(session, guide, 0.6)
    assert asked == [DRAG_PAUSE_MS]
    session.set_live(False)
    _drag(session, guide, 0.9)
    assert asked == [DRAG_PAUSE_MS]


def test_an_outline_drag_asks_for_nothing(session, box_case):
    session.open_case(box_case)
    session.set_live(True)
    asked = []
    session.aheadRequested.connect(asked.append)
    outline = session.scene.outlines[0]
    _drag(session, outline, 0.2)
    assert asked == []


def test_the_run_ahead_input_is_the_released_input_when_released_where_it_rested(session, box_case):
    session.open_case(box_case)
    session.set_live(True)
    guide = session.scene.guides[1]
    before = guide.points.copy()
    rested = _drag(session, guide, 0.5)
    ahead = case_key(*session.ahead_input())
    assert np.allclose(session.ahead_input()[0].guides[1], rested)
    session.undo.push(SetPoints(session.scene, guide, rested, "Move point", old_points=before))
    assert case_key(*session.make_input()) == ahead
    session.undo.undo()                                         # another input: another key
    assert case_key(*session.make_input()) != ahead
