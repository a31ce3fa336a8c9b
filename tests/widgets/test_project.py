"""Open, import, save, autosave, bad files, parameters and the command line."""

from __future__ import annotations

import math

import numpy as np
import pytest
import pyvista as pv
from PySide6.QtGui import QImage
from PySide6.QtWidgets import QMessageBox

from .conftest import surface_distance
from musclegui.core import Parameters, load_case
from musclegui.widgets.panels.parameters import field_docs
from musclegui.logic.scene import BONE, MUSCLE


def test_corrupt_files_give_a_dialog_and_the_window_stays_usable(window, dialogs, tmp_path, box_case):
    bad = tmp_path / "broken.vtk"
    bad.write_bytes(b"# vtk DataFile Version 4.2\ngarbage\x00\x01\x02 not a mesh\n")
    assert window.files.import_mesh(bad, MUSCLE, options={}) is None
    assert len(dialogs) == 1 and "broken.vtk" in dialogs[0][1]
    assert window.scene.muscle is None

    empty = tmp_path / "empty.stl"
    empty.write_text("")
    assert window.files.import_mesh(empty, BONE, options={}) is None
    assert len(dialogs) == 2 and "empty.stl" in dialogs[1][1]

    case = tmp_path / "badcase"
    case.mkdir()
    for f in box_case.iterdir():
        (case / f.name).write_bytes(f.read_bytes())
    (case / "m0.vtk").write_bytes(b"\x00\xff nonsense")
    assert not window.files.open_case_folder(case)
    assert len(dialogs) == 3 and "m0.vtk" in dialogs[2][1]

    # Still usable: a good case opens afterwards.
    assert window.files.open_case_folder(box_case)
    assert window.scene.muscle is not None and len(window.scene.guides) == 4


def test_import_cleans_the_mesh_and_says_what_changed(window, tmp_path):
    mesh = pv.Sphere(theta_resolution=80, phi_resolution=80).merge(
        pv.Sphere(radius=0.1, center=(3, 0, 0)), merge_points=False)
    path = tmp_path / "messy.ply"
    mesh.save(path)
    item = window.files.import_mesh(path, MUSCLE, options={"keep_largest": True, "merge": True,
                                                     "target_triangles": 2000})
    assert item is not None and window.scene.muscle is item
    assert item.mesh.n_cells <= 2400
    assert np.ptp(item.mesh.points[:, 0]) < 1.5  # the small far sphere was dropped
    log = window.log_panel.text.toPlainText()
    assert "largest of 2 separate shells" in log and "Decimated" in log


def test_save_project_round_trip(window, box_case, tmp_path):
    assert window.files.open_case_folder(box_case)
    g = window.scene.guides[1]
    window.session.rename(g, "lateral")
    window.scene.set_style(g, colour=(1.0, 0.0, 0.5), opacity=0.5)
    window.parameters.editors["surface_subdivision"].setValue(7)
    window.parameters.editors["pennation_threshold"].setValue(70.0)
    out = tmp_path / "proj"
    assert window.files.save_project(out)
    assert (out / "project.json").exists() and (out / "m0.vtk").exists()
    assert not [p for p in out.iterdir() if p.name.startswith(".")], "temporary files left behind"

    case = load_case(out)  # what the command line reads
    assert len(case.guides) == 4 and len(case.areas) == 2
    assert np.allclose(case.guides[1], g.points)
    from musclegui.cli.run import main as cli_main
    assert cli_main([str(out), "-q"]) == 0
    assert pv.read(out / "output.vtk").n_cells > 0

    window.scene.clear()
    assert window.files.open_case_folder(out)
    g2 = window.scene.guides[1]
    assert g2.name == "lateral" and np.allclose(g2.colour, (1.0, 0.0, 0.5)) and g2.opacity == 0.5
    p = window.parameters.parameters()
    assert p.surface_subdivision == 7 and p.pennation_threshold == pytest.approx(math.radians(70))


def _crash(window):
    """What a killed process leaves: its autosave folder, with a lock nobody holds any more."""
    import os

    saver = window.session.autosaver
    os.close(saver._lock_fd)
    saver._lock_fd = None
    window.session.autosaver = None  # so that closing this window cannot tidy up after the "crash"


def test_autosave_is_per_instance_and_only_a_dead_ones_is_offered(qtbot, box_case, tmp_path):
    from PySide6.QtCore import QSettings

    from musclegui.widgets.main_window import MainWindow

    base = tmp_path / "appdata"
    windows = []
    for name in ("a", "b"):
        w = MainWindow(settings=QSettings(str(tmp_path / f"{name}.ini"), QSettings.IniFormat), autosave_base=base)
        w.confirm_close = False
        qtbot.addWidget(w)
        windows.append(w)
    a, b = windows
    assert a.files.open_case_folder(box_case) and b.files.open_case_folder(box_case)
    a.editing.resample_guides(9)
    b.editing.resample_guides(7)
    fa, fb = a.autosave(), b.autosave()
    qtbot.waitUntil(lambda: a.jobs.pending == 0 and b.jobs.pending == 0, timeout=30000)
    assert fa != fb and (fa / "project.json").exists() and (fb / "project.json").exists()
    # Both are running: neither is offered the other's work.
    assert not a.files.offer_recovery(ask=False) and not b.files.offer_recovery(ask=False)
    # The first to close deletes only its own folder.
    b.close()
    assert not fb.exists() and fa.exists()

    _crash(a)
    c = MainWindow(settings=QSettings(str(tmp_path / "c.ini"), QSettings.IniFormat), autosave_base=base)
    c.confirm_close = False
    qtbot.addWidget(c)
    assert c.files.offer_recovery(ask=False)
    assert all(len(g.points) == 9 for g in c.scene.guides)
    assert c.isWindowModified() or c.session.modified, "recovered work is unsaved until saved"
    c.close()
    assert not fa.exists(), "the recovered autosave goes once the work is safe again"
    a.close()


def test_guide_list_reorder_reverse_resample_with_undo(window, box_case):
    assert window.files.open_case_folder(box_case)
    guides = list(window.scene.guides)
    muscle = window.scene.muscle.mesh
    window.session.move_guide(guides[0], +1)
    assert window.scene.guides[:2] == [guides[1], guides[0]]
    window.session.reverse_guide(guides[2])
    assert np.allclose(guides[2].points[0], load_case(box_case).guides[2][-1])
    window.editing.resample_guides(12)
    assert all(len(g.points) == 12 for g in window.scene.guides)
    assert surface_distance(muscle, np.concatenate([g.points for g in guides])).max() < 1e-6
    for _ in range(3):
        window.undo_stack.undo()
    assert window.scene.guides == guides
    original = load_case(box_case).guides
    assert all(np.allclose(g.points, o) for g, o in zip(guides, original))


def test_live_problem_markers(window, box_case):
    assert window.files.open_case_folder(box_case)
    assert window.editing.check_guides() == []
    g0, g1 = window.scene.guides[:2]
    pts = g1.points.copy()
    pts[3] = g0.points[3]          # g1 touches g0: they cross
    pts = np.vstack([pts, pts[-1] + [0.5, 0, 0]])  # and g1 now has another vertex count
    window.scene.set_points(g1, pts)
    codes = {p.code for p in window.editing.check_guides()}
    assert {"crossing", "vertex-count"} <= codes
    assert g1.uid in window.viewer._problems and "problems" in window.viewer.actors[g1.uid]
    lifted = g0.points.copy()
    lifted[2, 2] += 3.0            # off the surface
    window.scene.set_points(g0, lifted)
    probs = window.editing.check_guides()
    off = [p for p in probs if p.code == "off-surface"]
    assert off and off[0].points == (2,)
    assert window.log_panel.warnings.count() == len({p.message for p in probs})


def test_parameters_panel_tooltips_and_defaults(window):
    panel = window.parameters
    docs = field_docs()
    for name, editor in panel.editors.items():
        assert editor.toolTip().strip(), name
        assert docs[name].split()[0] in editor.toolTip()
    panel.editors["volume_subdivision"].setValue(9)
    panel.editors["method"].setCurrentText("natural")
    panel.editors["offset_fibers"].setChecked(False)
    assert panel.parameters() != Parameters()
    panel.defaults_button.click()
    assert panel.parameters() == Parameters()


def test_command_line_screenshot(qapp, box_case, tmp_path):
    from musclegui.app import main

    out = tmp_path / "shot.png"
    assert main([str(box_case), "--decompose", "--screenshot", str(out), "--size", "900x650"]) == 0
    img = QImage(str(out))
    assert (img.width(), img.height()) == (900, 650)
    # Not a blank picture: many distinct colours where the 3D view is.
    ptr = img.convertToFormat(QImage.Format_RGB888)
    arr = np.frombuffer(ptr.constBits(), np.uint8).reshape(650, ptr.bytesPerLine())[:, :900 * 3]
    assert len(np.unique(arr.reshape(-1, 3), axis=0)) > 200


def test_command_line_screenshot_of_a_corrupt_case_fails_on_stderr(qapp, box_case, tmp_path, capsys, monkeypatch):
    """Nobody is at the window in --screenshot mode: an error must not wait in a modal dialog."""
    import shutil

    from musclegui.app import main

    def no_dialog(*a, **k):
        raise AssertionError("a modal dialog was opened in --screenshot mode")

    monkeypatch.setattr(QMessageBox, "critical", no_dialog)
    monkeypatch.setattr(QMessageBox, "warning", no_dialog)
    broken = tmp_path / "broken"
    shutil.copytree(box_case, broken)
    (broken / "m0.vtk").write_bytes(b"# vtk DataFile Version 4.2\nbroken\nASCII\nDATASET POLYDATA\nPOINTS 3 float\n0 0 0 1 0 0 0 1 0\nPOLYGONS 1 4\n3 0 1 77\n")
    assert main([str(broken), "--screenshot", str(tmp_path / "shot.png")]) == 1
    err = capsys.readouterr().err
    assert "m0.vtk" in err and "corrupt" in err


def test_import_dialog_offers_cleaning_and_reports_changes(window, tmp_path, monkeypatch):
    from musclegui.widgets import files as mw

    mesh = pv.Sphere(theta_resolution=200, phi_resolution=200).merge(
        pv.Sphere(radius=0.1, center=(3, 0, 0)), merge_points=False)
    path = tmp_path / "big.stl"
    mesh.save(path)
    seen = {}

    def fake_exec(dialog):
        seen["decimate"] = dialog.decimate.isChecked()
        seen["target"] = dialog.target.value()
        dialog.target.setValue(5000)
        dialog.decimate.setChecked(True)
        return mw.QDialog.Accepted

    shown = []
    monkeypatch.setattr(mw.ImportDialog, "exec", fake_exec)
    monkeypatch.setattr(QMessageBox, "information", lambda parent, title, text: shown.append(text))
    item = window.files.import_mesh(path, BONE)
    assert mesh.n_cells > 40000 and seen == {"decimate": True, "target": 20000}  # heavy: decimation offered
    assert item is not None and item.mesh.n_cells <= 6000
    assert shown and "Decimated" in shown[0] and "largest of 2 separate shells" in shown[0]
