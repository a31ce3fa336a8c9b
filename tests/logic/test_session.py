"""The application logic driven without a window: open, edit, cut, save, reload, export, autosave, live policy."""

from __future__ import annotations

import json
import os
import stat

import numpy as np
import pytest

from musclegui.core.errors import InputError
from musclegui.core.model import Side
from musclegui.logic import GUIDE, OUTLINE, bundled_resources
from musclegui.logic.commands import SetPoints


def _fake_result(session):
    """A real decomposition of the open case (the engine, no shortcut)."""
    from musclegui.core.method.pipeline import decompose

    case, params = session.make_input()
    return decompose(case, params)


def test_open_edit_and_modified_tracking(session, box_case):
    changes = []
    session.modifiedChanged.connect(changes.append)
    session.open_case(box_case)
    assert len(session.scene.guides) == 4 and not session.modified
    g = session.scene.guides[0]
    session.undo.push(SetPoints(session.scene, g, g.points[::-1], "reverse"))
    assert session.modified and changes == [True]
    session.undo.undo()
    assert not session.modified and changes == [True, False]
    # A parameter change alone is an unsaved change (quitting must ask).
    session.set_params(session.params.replace(surface_subdivision=7)
                       if hasattr(session.params, "replace") else _with(session.params, surface_subdivision=7))
    assert session.modified


def _with(params, **kw):
    import dataclasses
    return dataclasses.replace(params, **kw)


def test_save_into_a_new_folder_writes_0644_and_reloads_the_result(session, box_case, tmp_path):
    session.open_case(box_case)
    session.set_params(_with(session.params, surface_subdivision=3, volume_subdivision=3))
    dec = _fake_result(session)
    session.set_result(dec)
    out = tmp_path / "not" / "yet" / "there"
    written = session.save_project(out)
    assert out.is_dir() and not session.modified
    mask = os.umask(0o022)
    os.umask(mask)
    expected = 0o666 & ~mask
    modes = {p.name: stat.S_IMODE(p.stat().st_mode) for p in written}
    assert modes["project.json"] == expected, modes
    assert len(set(modes.values())) == 1, f"every file gets the same mode: {modes}"

    from musclegui.logic import Session

    other = Session()
    other.open_case(out)
    res = other.scene.result
    assert res is not None and res.from_file and not res.stale
    back = res.decomposition
    assert back.n_fibres == dec.n_fibres
    assert np.array_equal(back.layer, dec.layer) and np.array_equal(back.end_area, dec.end_area)
    assert np.allclose(np.concatenate(back.fibres), np.concatenate(dec.fibres), atol=1e-5)
    assert np.allclose(back.start_angle, dec.start_angle, atol=1e-5)
    assert other.params.surface_subdivision == 3
    # The trust figures come back with the fibres (the Quality list shows them as after the run).
    assert back.quality is not None and back.quality.to_dict() == dec.quality.to_dict()


def test_a_damaged_quality_block_loses_the_figures_not_the_project(session, box_case, tmp_path):
    session.open_case(box_case)
    session.set_params(_with(session.params, surface_subdivision=3, volume_subdivision=3))
    dec = _fake_result(session)
    session.set_result(dec)
    out = tmp_path / "project"
    session.save_project(out)
    data = json.loads((out / "project.json").read_text())
    data["result"]["quality"]["crossing_pairs"] = "many"
    (out / "project.json").write_text(json.dumps(data))

    from musclegui.logic import Session

    other = Session()
    other.open_case(out)
    back = other.scene.result.decomposition
    assert back.n_fibres == dec.n_fibres and back.quality is None


def test_stale_result_is_marked_and_survives_a_save(session, box_case, tmp_path):
    session.open_case(box_case)
    session.set_params(_with(session.params, surface_subdivision=3, volume_subdivision=3))
    session.set_result(_fake_result(session))
    assert not session.scene.result.stale
    seen = []
    session.scene.itemChanged.connect(lambda item, what: seen.append(what))
    g = session.scene.guides[1]
    session.undo.push(SetPoints(session.scene, g, g.points + [0, 0.1, 0], "nudge"))
    assert session.scene.result.stale and "stale" in seen
    session.save_project(tmp_path / "p")
    data = json.loads((tmp_path / "p" / "project.json").read_text())
    assert data["result"]["stale"] is True
    from musclegui.logic import Session

    other = Session()
    other.open_case(tmp_path / "p")
    assert other.scene.result.stale
    # A fresh result is current again.
    session.set_result(_fake_result(session))
    assert not session.scene.result.stale


def test_live_mode_requests_runs_instead_of_going_stale(session, box_case):
    session.open_case(box_case)
    session.set_result(_fake_result(session))
    asked = []
    session.runRequested.connect(asked.append)
    session.set_live(True)
    g = session.scene.guides[0]
    session.undo.push(SetPoints(session.scene, g, g.points + [0, 0.1, 0], "nudge"))
    session.set_params(_with(session.params, pennation_threshold=1.0))
    assert asked == [None, 0, None]  # toggle: debounce; edit: no delay; parameter: debounce
    assert not session.scene.result.stale


def test_never_writes_into_the_bundled_resources(session, box_case):
    session.open_case(box_case)
    target = bundled_resources() / "samples" / "box_copy"
    with pytest.raises(InputError, match="bundled resources"):
        session.save_project(target)
    assert not target.exists()
    # Dialogs start in the user's documents when the open case is a bundled sample.
    session.open_case(bundled_resources() / "samples" / "box")
    assert session.default_folder("/home/someone/Documents") == __import__("pathlib").Path(
        "/home/someone/Documents")
    assert session.default_export_name() == "box_fibres.vtk"


def test_empty_items_are_removed_and_ignored_ones_say_so(session, box_case):
    session.open_case(box_case)
    n_guides, n_outlines = len(session.scene.guides), len(session.scene.outlines)
    g = session.new_guide()
    session.finished_placing(g)  # G then Escape without a click
    assert len(session.scene.guides) == n_guides and not session.undo.canUndo() and not session.undo.canRedo()
    assert any("removed" in m for lvl, m in session.messages if lvl == "status")

    bone = session.scene.bones[0]
    o = session.new_outline(bone, Side.START)
    session.finished_placing(o)
    assert len(session.scene.outlines) == n_outlines

    o = session.new_outline(bone, Side.END)
    session.undo.push(SetPoints(session.scene, o, bone.mesh.points[:2], "two points"))
    session.finished_placing(o)
    assert o in session.scene and any("needs 3" in m for _, m in session.messages)
    session.messages.clear()
    session.make_input()
    assert any(o.name in m and "ignores" in m for lvl, m in session.messages if lvl == "warning")


def test_recut_job_drops_a_result_made_obsolete_by_a_newer_edit(session, box_case):
    session.open_case(box_case)
    jobs = []
    session.submit = jobs.append  # hold the jobs, as a busy worker would
    bone = session.scene.bones[0]
    o = session.new_outline(bone, Side.START)
    top = bone.mesh.points[np.argsort(-bone.mesh.points[:, 2])[:40]]
    ring = top[[0, 5, 10, 15]]
    session.undo.push(SetPoints(session.scene, o, ring, "ring", closed=True))
    session.undo.push(SetPoints(session.scene, o, ring[:3], "smaller ring", closed=True))
    assert len(jobs) == 2
    from musclegui.logic.jobs import run_job_now

    run_job_now(jobs[0])  # the first (obsolete) cut arrives last of all: ignored
    assert o.area is None
    run_job_now(jobs[1])
    assert o.area is not None or o.reason


def test_folder_actions_are_one_undo_step(session, box_case):
    session.open_case(box_case)
    guides = list(session.scene.guides)
    assert session.set_visible_all(GUIDE, False) == len(guides)
    assert not any(g.visible for g in guides)
    session.undo.undo()
    assert all(g.visible for g in guides)
    assert session.delete_all(OUTLINE) == 2 and not session.scene.outlines
    session.undo.undo()
    assert len(session.scene.outlines) == 2
    session.undo.redo()
    assert not session.scene.outlines


def test_point_attributes_follow_inserts_and_are_saved(session, box_case, tmp_path):
    session.open_case(box_case)
    g = session.scene.guides[0]
    session.scene.set_point_attributes(g, labels=[f"p{i}" for i in range(len(g.points))],
                                       locked=np.arange(len(g.points)) == 1)
    new = np.insert(g.points, 1, g.points[0] * 0.5 + g.points[1] * 0.5, axis=0)
    session.undo.push(SetPoints(session.scene, g, new, "insert"))
    assert g.point_labels[:3] == ["p0", "", "p1"] and g.point_locked[2] and not g.point_locked[1]
    session.undo.undo()
    assert g.point_labels[:2] == ["p0", "p1"] and g.point_locked[1]
    session.save_project(tmp_path / "p")
    from musclegui.logic import Session

    other = Session()
    other.open_case(tmp_path / "p")
    g2 = other.scene.guides[0]
    assert g2.point_labels[:2] == ["p0", "p1"] and g2.point_locked[1] and g2.is_locked(1)


def test_autosave_per_instance(tmp_path, box_case):
    from musclegui.logic import Session
    from musclegui.logic.autosave import Autosaver

    base = tmp_path / "appdata"
    a, b = Session(base), Session(base)
    for s in (a, b):
        s.open_case(box_case)
        s.set_params(_with(s.params, surface_subdivision=6))
    fa, fb = a.autosave(), b.autosave()
    assert fa != fb and (fa / "project.json").exists() and (fb / "project.json").exists()
    assert a.crashed_autosaves() == [] and b.crashed_autosaves() == []
    assert a.autosave() is None, "nothing changed since the last autosave"
    b.close()
    assert fa.exists() and not fb.exists()
    # a dies without closing: its lock is released by the system, its folder stays.
    os.close(a.autosaver._lock_fd)
    a.autosaver._lock_fd = None
    c = Session(base)
    found = c.crashed_autosaves()
    assert [i["folder"] for i in found] == [fa]
    c.recover(found[0])
    assert c.modified and c.params.surface_subdivision == 6
    c.close()
    assert not fa.exists()
    assert isinstance(Autosaver(base).crashed(), list)


def test_open_errors_name_the_file(session, tmp_path):
    with pytest.raises(InputError, match="nowhere"):
        session.open_path(tmp_path / "nowhere")
    bad = tmp_path / "broken.vtk"
    bad.write_bytes(b"garbage")
    with pytest.raises(Exception, match="broken.vtk"):
        session.import_mesh(bad, "muscle", options={})
    assert session.scene.muscle is None


def _two_head():
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "resources" / "samples" / "two_head"
    if not (path / "m0.vtk").exists():
        pytest.skip("the two_head sample is not bundled")
    return path


def test_a_reloaded_result_has_its_splits_top_grid_and_notices(session, tmp_path):
    """Reopening a project saved with its result shows what a fresh run showed (splits, grid, warnings)."""
    session.open_case(_two_head())
    dec = _fake_result(session)
    assert dec.splits and dec.top_grid.size and dec.notices, "the two_head sample splits and has trust notices"
    session.set_result(dec)
    session.save_project(tmp_path / "p")
    from musclegui.logic import Session

    other = Session()
    other.open_case(tmp_path / "p")
    back = other.scene.result.decomposition
    assert [(s.slice, s.gap) for s in back.splits] == [(s.slice, s.gap) for s in dec.splits]
    assert np.allclose([(s.t0, s.t1, s.t_a, s.t_b) for s in back.splits], [(s.t0, s.t1, s.t_a, s.t_b) for s in dec.splits])
    assert np.allclose([s.edge_a for s in back.splits], [s.edge_a for s in dec.splits])
    assert np.allclose([s.edge_b for s in back.splits], [s.edge_b for s in dec.splits])
    assert back.top_grid.shape == dec.top_grid.shape and np.allclose(back.top_grid, dec.top_grid)
    assert np.allclose(back.slice_normals, dec.slice_normals) and np.allclose(back.thickness, dec.thickness)
    assert [len(p) for p in back.attachment_points] == [len(p) for p in dec.attachment_points]
    assert np.allclose(np.concatenate(back.attachment_points), np.concatenate(dec.attachment_points))
    assert back.shortening_rounds == dec.shortening_rounds
    assert [(n.code, n.fibres) for n in back.notices] == [(n.code, tuple(n.fibres)) for n in dec.notices]
    assert [t for t, _ in other.result_warnings(back)] == [t for t, _ in session.result_warnings(dec)]
    other.close()


def test_a_damaged_or_missing_intermediates_file(session, tmp_path):
    """A damaged file is refused naming it (the case still opens); a project from before it existed loads."""
    session.open_case(_two_head())
    session.set_result(_fake_result(session))
    session.save_project(tmp_path / "p")
    npz = tmp_path / "p" / "results" / "intermediates.npz"
    good = npz.read_bytes()
    npz.write_bytes(good[: len(good) // 2])
    from musclegui.logic import Session

    other = Session()
    notes = []
    other.logged.connect(lambda text, level: notes.append(text))
    other.open_case(tmp_path / "p")
    assert other.scene.result is None and other.scene.muscle is not None
    assert any("intermediates.npz" in t and "not loaded" in t for t in notes), notes
    other.close()

    # Written before intermediates were kept: no entry in project.json, no file. The fibres still load.
    npz.unlink()
    data = json.loads((tmp_path / "p" / "project.json").read_text())
    del data["result"]["intermediates"], data["result"]["notices"]
    (tmp_path / "p" / "project.json").write_text(json.dumps(data))
    old = Session()
    old.open_case(tmp_path / "p")
    back = old.scene.result.decomposition
    assert back.n_fibres > 0 and back.splits == [] and back.top_grid.size == 0
    old.close()


def test_the_engine_gets_one_copy_of_an_unchanged_mesh_and_a_new_one_after_any_edit_in_place(session, box_case):
    session.open_case(box_case)
    first, _ = session.make_input()
    again, _ = session.make_input()
    assert again.muscle is first.muscle                   # its caches hit run after run
    assert again.muscle is not session.scene.muscle.mesh  # a copy: the worker's own
    # The scene's muscle edited in place through numpy (VTK is not told): a new copy, as edited.
    points = np.asarray(session.scene.muscle.mesh.points)
    points[0, 2] -= 0.25
    edited, _ = session.make_input()
    assert edited.muscle is not first.muscle
    assert np.array_equal(edited.muscle.points, session.scene.muscle.mesh.points)
    # The copy itself edited (say, a result's checked case changed by a script): the next run
    # gets a new copy of the scene's muscle, not the damaged one.
    np.asarray(edited.muscle.points)[:] += 100.0
    mended, _ = session.make_input()
    assert mended.muscle is not edited.muscle
    assert np.array_equal(mended.muscle.points, session.scene.muscle.mesh.points)
    # A bone the same way (the START area's bone).
    bone = session.scene.outlines[0].bone.mesh
    before = session.make_input()[0].areas[0].bone
    np.asarray(bone.points)[0, 0] += 1e-9
    after = session.make_input()[0].areas[0].bone
    assert after is not before and np.array_equal(after.points, bone.points)


@pytest.mark.parametrize("damage, field", [({"bones": 5}, "bones"), ({"areas": [1, 2]}, "areas[0]"),
                                           ({"guides": 5}, "guides"),
                                           ({"areas": [{"side": ["x"], "name": 3}]}, "areas[0].name")])
def test_a_damaged_project_opens_without_its_damaged_part_and_leaves_the_other_folder(session, box_case, tmp_path,
                                                                                        damage, field):
    """Issue 28: open damaged project B over project A, then save: A must not be overwritten with B.

    Issue 24: B's damaged part is dropped alone and named; the rest of B opens, and a save goes to B.
    """
    import shutil

    session.open_case(box_case)
    a = tmp_path / "A"
    session.save_project(a)
    session.open_case(a)
    before = {p.name: p.read_bytes() for p in a.iterdir() if p.is_file() and p.name != "project.json"}
    b = tmp_path / "B"
    shutil.copytree(a, b)
    last = f"f{len(session.scene.guides) - 1}"
    guides_b = len(session.scene.guides) - 1             # B has one guide less than A
    for suffix in (".vtk", ".mrk.json"):
        (b / f"{last}{suffix}").unlink(missing_ok=True)
    data = json.loads((b / "project.json").read_text())
    data.update(damage)
    (b / "project.json").write_text(json.dumps(data))
    session.messages.clear()
    session.open_case(b)
    warned = [text for level, text in session.messages if level == "warning"]
    assert any(f"project.json: {field}" in t for t in warned), warned
    assert session.project_folder == b and len(session.scene.guides) == guides_b
    session.save_project(session.project_folder)
    # A is as it was; B has B's guides.
    assert {p.name: p.read_bytes() for p in a.iterdir() if p.is_file() and p.name != "project.json"} == before
    assert len(list(b.glob("f*.vtk"))) == guides_b


@pytest.mark.parametrize("kind", ["parent", "absolute", "through results", "not a name"])
def test_a_project_naming_a_file_outside_its_folder_does_not_open_it(session, box_case, tmp_path, kind):
    """Issue 28: a project.json whose result names a file outside the project (here a valid fibre file)."""
    import shutil

    session.open_case(box_case)
    session.set_result(_fake_result(session))
    folder = tmp_path / "p"
    session.save_project(folder)
    data = json.loads((folder / "project.json").read_text())
    outside = tmp_path / "outside.vtp"
    shutil.copy(folder / data["result"]["fibres"], outside)      # would load, were it opened
    data["result"]["fibres"] = {"parent": "../outside.vtp", "absolute": str(outside),
                                "through results": "results/../../outside.vtp", "not a name": 5}[kind]
    (folder / "project.json").write_text(json.dumps(data))
    from musclegui.logic import Session

    other = Session()
    other.open_case(folder)               # the case opens; its result is not read from outside
    assert other.scene.result is None
    assert len(other.scene.guides) == len(session.scene.guides)


def test_a_fifo_named_as_the_saved_fibres_does_not_hang(session, box_case, tmp_path):
    session.open_case(box_case)
    session.set_result(_fake_result(session))
    folder = tmp_path / "p"
    session.save_project(folder)
    data = json.loads((folder / "project.json").read_text())
    os.mkfifo(folder / "pipe.vtp")
    data["result"]["fibres"] = "pipe.vtp"
    (folder / "project.json").write_text(json.dumps(data))
    from musclegui.logic import Session

    other = Session()
    other.open_case(folder)
    assert other.scene.result is None
