"""Undo and redo after a run: the result is out of date exactly while the guides or the parameters differ
from those it was run with."""

from __future__ import annotations

from .conftest import open_from_above, run_and_settle


def test_undo_back_to_the_state_that_was_run_is_not_out_of_date(window, box_case, qtbot):
    open_from_above(window, box_case)
    window.act_live.setChecked(False)
    run_and_settle(window, qtbot)
    guide = window.scene.guides[1]
    moved = guide.points.copy()
    moved[3, 1] += 1.0
    from musclegui.logic.commands import SetPoints

    window.undo_stack.push(SetPoints(window.scene, guide, moved, "move"))
    assert window.scene.result.stale
    window.undo_stack.undo()
    assert not window.scene.result.stale
    window.undo_stack.redo()
    assert window.scene.result.stale
    window.parameters.editors["surface_subdivision"].setValue(4)
    window.undo_stack.undo()
    assert window.scene.result.stale                      # the parameter still differs from the run's
    window.parameters.editors["surface_subdivision"].setValue(5)
    assert not window.scene.result.stale
