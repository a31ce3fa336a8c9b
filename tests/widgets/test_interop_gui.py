"""GUI imports from 3D Slicer: markups and segmentations; Save project writes .mrk.json (issue 11)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from musclegui.core import load_case
from musclegui.core.io.mesh_files import load_polyline
from musclegui.core.model import Side
from musclegui.widgets.interop import import_markups, import_segmentation

from tests.helpers.slicer import slicer_markup, write_slicer

BOX = Path(__file__).resolve().parents[2] / "resources" / "samples" / "box"


def import_box_meshes(window) -> None:
    """The box sample's muscle and bones, without guides and outlines."""
    from musclegui.logic.scene import BONE, MUSCLE

    assert window.files.import_mesh(BOX / "m0.vtk", MUSCLE, options={}) is not None
    for name in ("ab0.vtk", "bb0.vtk"):
        assert window.files.import_mesh(BOX / name, BONE, options={}) is not None


def slicer_file(tmp_path, space="RAS") -> Path:
    curves = [slicer_markup("Curve", f"f{i}", load_polyline(BOX / f"f{i}.vtk"), space) for i in range(5)]
    rings = [slicer_markup("ClosedCurve", n, load_polyline(BOX / f"{n}.vtk", ring=True), space) for n in ("ao0", "bo0")]
    for m in curves + rings:
        m.pop("name", None)  # as Slicer 5 writes them: no names
    return write_slicer(tmp_path / "landmarks.mrk.json", curves + [rings[1], rings[0]])


def test_import_markups_adds_guides_and_outlines_in_one_undo_step(window, dialogs, tmp_path, qtbot):
    import_box_meshes(window)
    assert window.scene.guides == [] and window.scene.outlines == []
    items = import_markups(window, slicer_file(tmp_path, "RAS"))
    assert dialogs == [] and len(items) == 7
    scene = window.scene
    assert len(scene.guides) == 5
    for g, i in zip(scene.guides, range(5)):
        assert np.allclose(g.points, load_polyline(BOX / f"f{i}.vtk"))  # RAS converted back to LPS
    # The END ring comes first in the file; each ring goes on the bone it lies on.
    first, second = scene.outlines
    assert first.bone.path.name == "bb0.vtk" and second.bone.path.name == "ab0.vtk"
    assert first.closed and second.closed
    qtbot.waitUntil(lambda: all(o.area is not None and o.area.n_cells > 0 for o in scene.outlines))
    window.undo_stack.undo()
    assert scene.guides == [] and scene.outlines == []
    window.undo_stack.redo()
    assert len(scene.guides) == 5 and len(scene.outlines) == 2


def test_markups_without_bones_or_bad_files_are_reported(window, dialogs, tmp_path):
    bad = tmp_path / "bad.mrk.json"
    bad.write_text("{oops")
    assert import_markups(window, bad) == []
    assert len(dialogs) == 1 and "bad.mrk.json" in dialogs[0][1] and "JSON" in dialogs[0][1]
    # outlines need a bone: without one they are skipped, the guides still come in
    items = import_markups(window, slicer_file(tmp_path))
    assert len(items) == 5 and len(window.scene.outlines) == 0


def test_save_project_writes_markups_beside_the_vtk_files(window, dialogs, tmp_path, box_sample):
    assert window.files.open_case_folder(box_sample)
    out = tmp_path / "project"
    assert window.files.save_project(out)
    names = {p.name for p in out.iterdir()}
    assert {"f0.vtk", "f0.mrk.json", "f4.mrk.json", "ao0.vtk", "ao0.mrk.json", "bo0.mrk.json"} <= names
    doc = json.loads((out / "f2.mrk.json").read_text())
    assert doc["markups"][0]["type"] == "Curve" and doc["markups"][0]["coordinateSystem"] == "LPS"
    # The markups alone are the same case: a Slicer user can edit them and come back.
    for stem in ("f0", "f1", "f2", "f3", "f4", "ao0", "bo0"):
        (out / f"{stem}.vtk").unlink()
    back, orig = load_case(out), load_case(box_sample)
    assert all(np.allclose(a, b) for a, b in zip(back.guides, orig.guides)) and len(back.guides) == 5
    assert [a.side for a in back.areas] == [Side.START, Side.END]


def test_import_segmentation_makes_muscle_and_bones(window, dialogs, tmp_path):
    nrrd = pytest.importorskip("nrrd")
    labels = np.zeros((60, 30, 30), np.uint8)
    labels[10:50, 8:22, 8:22] = 1   # muscle, 20 x 7 x 7 mm at 0.5 mm
    labels[2:8, 5:25, 5:25] = 2     # bone
    labels[52:58, 5:25, 5:25] = 3   # bone
    origin = np.array([100.0, -20.0, 5.0])
    nrrd.write(str(tmp_path / "seg.nrrd"), labels, {"space": "left-posterior-superior",
                                                    "space directions": np.eye(3) * 0.5, "space origin": origin})
    items = import_segmentation(window, tmp_path / "seg.nrrd", muscle=1, bones=[2, 3])
    assert len(items) == 3 and dialogs == []
    muscle = window.scene.muscle.mesh
    assert muscle.volume == pytest.approx(40 * 14 * 14 * 0.125, rel=0.05)
    assert np.allclose(muscle.center, origin + 0.5 * np.array([29.5, 14.5, 14.5]), atol=0.3)
    assert len(window.scene.bones) == 2
    window.undo_stack.undo()
    assert window.scene.muscle is None and window.scene.bones == []
    assert import_segmentation(window, tmp_path / "seg.nrrd", muscle=9, bones=[]) == []
    assert "no label 9" in dialogs[-1][1]


def test_several_markups_files_all_come_in_and_a_dropped_one_too(window, dialogs, tmp_path, qtbot, monkeypatch):
    from PySide6.QtWidgets import QFileDialog

    from musclegui.widgets.interop import import_markups_dialog

    import_box_meshes(window)
    files = [write_slicer(tmp_path / f"f{i}.mrk.json",
                          [slicer_markup("Curve", f"f{i}", load_polyline(BOX / f"f{i}.vtk"), "LPS")]) for i in range(3)]
    monkeypatch.setattr(QFileDialog, "getOpenFileNames", staticmethod(lambda *a, **k: ([str(f) for f in files], "")))
    items = import_markups_dialog(window)
    assert len(items) == 3 and len(window.scene.guides) == 3
    # Dropped onto the window: a markups file is imported, not read as a mesh.
    dropped = write_slicer(tmp_path / "f3.mrk.json", [slicer_markup("Curve", "f3", load_polyline(BOX / "f3.vtk"))])
    window.files.files_dropped([str(dropped)])
    assert len(window.scene.guides) == 4 and dialogs == []


def test_an_open_curve_in_an_outline_file_imports_as_a_line_attachment(window, dialogs, tmp_path, qtbot):
    import_box_meshes(window)
    line = np.column_stack([np.full(11, 100.0), np.linspace(2, 28, 11), np.full(11, 10.0)])
    path = write_slicer(tmp_path / "bo0.mrk.json", [slicer_markup("Curve", "bo0", line, "LPS")])
    items = import_markups(window, path)
    assert len(items) == 1 and items[0].line is True and items[0].side is Side.END and items[0].closed
    qtbot.waitUntil(lambda: items[0].area is not None and window.jobs.pending == 0, timeout=10000)
    assert window.scene.guides == []
