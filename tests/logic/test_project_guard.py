"""Issue 24's project family: a damaged project folder is one line naming the file, never a hang or a crash."""

from __future__ import annotations

import json
import os
import threading
import zipfile

import numpy as np
import pytest

from musclegui.core.errors import InputError
from musclegui.logic import project as projects


def _saved(session, box_case, tmp_path):
    """A project saved with its result; returns its folder."""
    from musclegui.core import decompose

    session.open_case(box_case)
    case, params = session.make_input()
    session.set_result(decompose(case, params))
    folder = tmp_path / "project"
    session.save_project(folder)
    return folder


def _within(seconds, fn, *args):
    """fn(*args) on a thread; its exception, or AssertionError if it is still running after ``seconds``."""
    out = {}

    def run():
        try:
            fn(*args)
        except BaseException as exc:  # noqa: BLE001 - handed back to the test
            out["exc"] = exc

    t = threading.Thread(target=run, daemon=True)
    t.start()
    t.join(seconds)
    assert not t.is_alive(), f"{fn.__name__} blocked for {seconds} s"
    return out.get("exc")


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="FIFOs are POSIX")
def test_a_fifo_in_place_of_the_project_file_is_refused_at_once(session, box_case, tmp_path):
    folder = _saved(session, box_case, tmp_path)
    (folder / projects.PROJECT_FILE).unlink()
    os.mkfifo(folder / projects.PROJECT_FILE)
    exc = _within(20, session.open_case, folder)
    assert isinstance(exc, InputError) and "not a regular file" in str(exc), exc


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="FIFOs are POSIX")
@pytest.mark.parametrize("name", [projects.FIBRES_FILE, projects.INTERMEDIATES_FILE])
def test_a_fifo_in_place_of_a_result_file_drops_only_the_result(session, box_case, tmp_path, name):
    folder = _saved(session, box_case, tmp_path)
    target = folder / projects.RESULTS_DIR / name
    target.unlink()
    os.mkfifo(target)
    session.messages.clear()
    assert _within(20, session.open_case, folder) is None
    assert session.scene.result is None and len(session.scene.guides) > 0
    warned = [text for level, text in session.messages if level == "warning"]
    assert any("The saved result was not loaded" in t and "not a regular file" in t for t in warned), warned


def test_a_project_file_nested_ten_thousand_deep_is_one_line(session, box_case, tmp_path):
    folder = _saved(session, box_case, tmp_path)
    (folder / projects.PROJECT_FILE).write_text("[" * 10_000 + "]" * 10_000)
    with pytest.raises(InputError, match="nested"):
        projects.read_project_file(folder)


def test_saved_fibres_declaring_a_billion_points_are_an_error_not_a_crash(session, box_case, tmp_path):
    folder = _saved(session, box_case, tmp_path)
    fibres = folder / projects.RESULTS_DIR / "huge.vtk"
    fibres.write_text("# vtk DataFile Version 4.2\nx\nASCII\nDATASET POLYDATA\nPOINTS 1000000000 float\n0 0 0\n")
    data = json.loads((folder / projects.PROJECT_FILE).read_text())
    data["result"]["fibres"] = f"{projects.RESULTS_DIR}/huge.vtk"
    (folder / projects.PROJECT_FILE).write_text(json.dumps(data))
    session.messages.clear()
    session.open_case(folder)                      # the child read it; this process lives on
    assert session.scene.result is None
    warned = [text for level, text in session.messages if level == "warning"]
    assert any(str(fibres) in t and "corrupt" in t for t in warned), warned


def test_intermediates_that_would_inflate_past_the_cap_are_refused_before_inflating(tmp_path, monkeypatch):
    from musclegui.core.io import guarded

    path = tmp_path / "i.npz"
    np.savez_compressed(path, top_grid=np.zeros((200, 200, 3)))
    monkeypatch.setattr(guarded, "MAX_NPZ_BYTES", 100_000)
    with zipfile.ZipFile(path) as z:
        assert sum(i.file_size for i in z.infolist()) > 100_000 > path.stat().st_size
    with pytest.raises(InputError, match="inflate to"):
        projects.read_intermediates(path)
