"""A moved guide point moves the guide's actors in place; anything else about the guide builds them anew."""

from __future__ import annotations

import numpy as np
import pyvista as pv

from .conftest import draws_from, moved_once, settle

NAMES = ("line", "points", "start", "arrows")


def _data(builder, item) -> dict:
    acts = builder.actors[item.uid]
    out = {n: np.asarray(pv.wrap(acts[n].GetMapper().GetInput()).points).copy() for n in NAMES if n in acts}
    out["labels"] = np.asarray(acts["labels"].GetPosition())
    return out


def _same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(a[k].shape == b[k].shape and np.allclose(a[k], b[k]) for k in a)


def test_a_previewed_and_a_released_move_update_the_same_actors_as_a_rebuild_would(window, box_case, qtbot):
    g = moved_once(window, box_case)
    builder, scene = window.viewer.builder, window.scene
    before = dict(builder.actors[g.uid])
    old = _data(builder, g)
    moved = g.points.copy()
    moved[len(moved) // 2] += [0.0, 1.5, 0.4]
    scene.preview_points(g, moved)
    settle(window)
    assert all(builder.actors[g.uid][n] is before[n] for n in (*NAMES, "labels")), "the same actors"
    shown = _data(builder, g)
    assert not _same(shown, old), "they show the new points"
    assert np.allclose(shown["line"], moved) and np.allclose(shown["start"], moved[:1])
    mids = 0.5 * (moved[1:] + moved[:-1])
    assert np.allclose(np.asarray(pv.wrap(builder.actors[g.uid]["arrows"].GetMapper().GetInput()).center),
                       np.asarray(pv.PolyData(mids).center), atol=0.5)
    # What a full build of the same points shows.
    builder.remove(g.uid)
    builder.build(g)
    assert _same(shown, _data(builder, g))
    # Released elsewhere than the preview: moved in place again, and right.
    again = moved.copy()
    again[2] += [0.0, -0.8, 0.0]
    rebuilt = dict(builder.actors[g.uid])
    scene.set_points(g, again)
    settle(window)
    assert builder.actors[g.uid]["line"] is rebuilt["line"]
    assert np.allclose(_data(builder, g)["line"], again)


def test_a_new_colour_or_a_hidden_point_builds_the_guide_anew(window, box_case, qtbot):
    assert window.files.open_case_folder(box_case)
    settle(window)
    builder, scene = window.viewer.builder, window.scene
    g = scene.guides[0]
    line = builder.actors[g.uid]["line"]
    scene.set_style(g, colour=(1.0, 0.0, 1.0))   # restyled in place; the next move builds anew
    moved = g.points + [0, 0.2, 0]
    scene.preview_points(g, moved)
    settle(window)
    new_line = builder.actors[g.uid]["line"]
    assert new_line is not line and np.allclose(new_line.GetProperty().GetColor(), (1.0, 0.0, 1.0))
    hidden = np.ones(len(g.points), bool)
    hidden[3] = False
    scene.set_point_attributes(g, visible=hidden)
    settle(window)
    handles = np.asarray(pv.wrap(builder.actors[g.uid]["points"].GetMapper().GetInput()).points)
    assert len(handles) == len(g.points) - 1
    scene.preview_points(g, g.points + [0, 0.1, 0])   # in place now, still without the hidden one
    settle(window)
    handles = np.asarray(pv.wrap(builder.actors[g.uid]["points"].GetMapper().GetInput()).points)
    assert len(handles) == len(g.points) - 1 and np.allclose(handles, np.delete(g.points, 3, 0))


def test_a_guide_moved_while_frames_are_held_draws_its_new_points(window, box_case, qtbot):
    """The inner mapper takes a moved guide's new line at once, before any frame (decision 152)."""
    g = moved_once(window, box_case)
    builder, scene = window.viewer.builder, window.scene
    line = builder.actors[g.uid]["line"]
    window.viewer.hold(10_000)                           # no frame until released
    moved = g.points + [0, 0.02, 0]
    scene.preview_points(g, moved)
    data = line.GetMapper().GetInputDataObject(0, 0)
    assert draws_from(line, data), "what the next frame draws is the new line"
    assert np.allclose(np.asarray(data.GetPoints().GetData()), moved)
    window.viewer.release()
    settle(window)


def test_each_arrow_is_a_cone_on_its_segment_pointing_from_start_to_end(window, box_case):
    assert window.files.open_case_folder(box_case)
    settle(window)
    builder = window.viewer.builder
    size = builder.scene_size()
    pts = np.array([[0, 0, 0], [3, 0, 0], [3, 4, 0], [3, 4, 0], [-2, 4, 0], [-2, 4, 6]], float)
    arrows = builder.guides._arrows(pts, size)
    cones = np.asarray(arrows.points).reshape(len(pts) - 1, -1, 3)   # apex first, then the base ring
    height, radius = 0.024 * size, 0.008 * size
    for k, cone in enumerate(cones):
        d = pts[k + 1] - pts[k]
        u = d / np.linalg.norm(d) if np.linalg.norm(d) else np.array([1.0, 0, 0])  # a repeated point: along +x
        mid = 0.5 * (pts[k] + pts[k + 1])
        assert np.allclose(cone[0], mid + 0.5 * height * u), k                       # the tip points to END
        ring = cone[1:]
        assert np.allclose(ring.mean(axis=0), mid - 0.5 * height * u), k
        assert np.allclose(np.linalg.norm(ring - ring.mean(axis=0), axis=1), radius), k
        assert np.allclose((ring - ring.mean(axis=0)) @ u, 0.0, atol=1e-9), k       # the base lies across it
    # A segment pointing exactly along -x turns the cone round too.
    back = builder.guides._arrows(np.array([[5.0, 1, 1], [1.0, 1, 1]]), size)
    assert np.allclose(np.asarray(back.points)[0], [3.0 - 0.5 * height, 1, 1])
