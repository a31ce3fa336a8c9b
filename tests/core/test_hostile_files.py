"""Files that used to crash, hang or lie (issue 8.1, 8.2, 8.10), rebuilt and opened.

The crash cases run the command line or a loader in a subprocess, so that a
crash fails the test instead of killing pytest.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import struct
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import pyvista as pv

from musclegui.core.errors import InputError
from musclegui.core.io.mesh_files import READER, load_mesh, load_polyline, polyline_polydata, write_polydata

ROOT = Path(__file__).resolve().parents[2]
BOX = ROOT / "resources" / "samples" / "box"
GUIDE = np.column_stack([np.linspace(5, 35, 11), np.full(11, 10.0), np.full(11, 10.0)])


def _env() -> dict:
    return dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))


def snapshot(folder: Path) -> dict:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir()) if p.is_file()}


def poke_first_cell(path: Path, keyword: bytes, value: int = 0x00FF0003) -> None:
    """Set the first int32 after ``keyword``'s line (the first cell's size) to ``value``."""
    data = bytearray(path.read_bytes())
    at = data.index(b"\n", data.index(keyword)) + 1
    data[at:at + 4] = struct.pack(">i", value)
    path.write_bytes(bytes(data))


def truncated_ply(path: Path) -> None:
    path.write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
                     b"property float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\n"
                     b"end_header\n\x00\x00")


def huge_vtp(path: Path) -> None:
    pv.Sphere(theta_resolution=8, phi_resolution=6).save(path)
    text = path.read_bytes()
    path.write_bytes(re.sub(rb'NumberOfPoints="\d+"', b'NumberOfPoints="99999999999"', text, count=1))


def run_cli(case: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "musclegui.cli", str(case), "-o", str(case.parent / "out.vtk")],
                          capture_output=True, text=True, timeout=60, env=_env(), cwd=case.parent)


def assert_one_clean_line(run: subprocess.CompletedProcess, path: Path, *words: str) -> str:
    assert run.returncode == 1, (run.returncode, run.stderr[-2000:])  # not a signal (negative) nor 0
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1, run.stderr[-2000:]
    assert "Traceback" not in run.stderr and run.stdout == ""
    assert f"{path}: " in lines[0]
    for word in words:
        assert word in lines[0], lines[0]
    return lines[0]


@pytest.fixture
def case(tmp_path) -> Path:
    folder = tmp_path / "case"
    shutil.copytree(BOX, folder)
    return folder


# --------------------------------------------------------------------------- 8.1: crashes, through the CLI

@pytest.mark.parametrize("name, keyword", [("m0.vtk", b"POLYGONS"), ("ab0.vtk", b"POLYGONS"),
                                           ("f0.vtk", b"LINES"), ("ao0.vtk", b"LINES")])
def test_corrupt_cell_size_is_one_line_not_a_segfault(case, name, keyword):
    poke_first_cell(case / name, keyword)
    before = snapshot(case)
    run = run_cli(case)
    line = assert_one_clean_line(run, case / name, "corrupt", "16711683")
    assert "says it has 16711683" in line
    assert snapshot(case) == before
    assert not (case.parent / "out.vtk").exists()


def test_truncated_binary_ply_is_one_line_not_a_segfault(case):
    (case / "m0.vtk").unlink()
    truncated_ply(case / "m0.ply")
    before = snapshot(case)
    run = run_cli(case)
    assert_one_clean_line(run, case / "m0.ply", "file ends early", "3 vertex rows")
    assert snapshot(case) == before


def test_vtp_declaring_99999999999_points_is_one_line_not_an_abort(case):
    (case / "ab0.vtk").unlink()
    huge_vtp(case / "ab0.vtp")
    before = snapshot(case)
    run = run_cli(case)
    assert_one_clean_line(run, case / "ab0.vtp", "99999999999", "TB")
    assert snapshot(case) == before


# --------------------------------------------------------------------------- 8.1: what the header checks cannot see

CHILD = textwrap.dedent("""
    import sys
    from musclegui.core.errors import InputError
    from musclegui.core.io.safe_read import IsolatedReader
    from musclegui.core.io import mesh_files
    mesh_files.READER = IsolatedReader()  # a fresh child, counted
    try:
        mesh_files.load_mesh(sys.argv[1])
    except InputError as exc:
        print(exc, file=sys.stderr)
        print(mesh_files.READER.starts)
        raise SystemExit(1)
    print("loaded")
""")


def test_a_crash_the_checks_miss_is_still_a_clean_error(tmp_path, monkeypatch):
    """With the header checks switched off, VTK does segfault; the child process turns that into one line."""
    path = tmp_path / "m0.vtk"
    write_polydata(path, pv.Sphere(theta_resolution=8, phi_resolution=6))
    poke_first_cell(path, b"POLYGONS")
    code = "import musclegui.core.io.mesh_files as m; m.check_declared = lambda path: None\n" + CHILD
    run = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True, timeout=60,
                         env=_env())
    assert run.returncode == 1, run.stderr[-2000:]
    assert run.stderr.strip() == f"{path}: cannot read this mesh file: VTK crashed while reading it (SIGSEGV); " \
                                 f"the file is corrupt"


def test_reader_restarts_after_a_crash(tmp_path):
    """The next file after a crash reads normally (a new child)."""
    bad = tmp_path / "bad.vtk"
    write_polydata(bad, pv.Sphere(theta_resolution=8, phi_resolution=6))
    poke_first_cell(bad, b"POLYGONS")
    from musclegui.core.io.safe_read import IsolatedReader, ReadFailed
    with IsolatedReader() as reader:
        with pytest.raises(ReadFailed, match="SIGSEGV"):
            reader.read(bad)
        good = reader.read(BOX / "m0.vtk")
        assert reader.starts == 2
    assert good.kind == "vtkPolyData" and good.messages == ""
    assert len(good.points) == load_mesh(BOX / "m0.vtk").n_points


def test_a_hanging_read_times_out(tmp_path):
    """A read that never finishes (VTK opens a FIFO nobody writes to) is stopped and the file called corrupt."""
    from musclegui.core.io.safe_read import IsolatedReader, ReadFailed
    fifo = tmp_path / "hang.vtk"
    os.mkfifo(fifo)
    with IsolatedReader() as reader:
        reader.read(BOX / "f0.vtk")  # warm: the timeout below is for the read, not for starting Python
        with pytest.raises(ReadFailed, match="did not finish reading it within 2 s"):
            reader.read(fifo, timeout=2.0)
        assert reader.read(BOX / "f0.vtk").kind == "vtkPolyData"  # a new child reads the next file
        assert reader.starts == 2


def test_a_reading_child_that_cannot_start_is_one_line_naming_the_file(monkeypatch):
    """No process to spare (EAGAIN) when the child is to start: the file's error says so; the next read starts it."""
    from musclegui.core.io import mesh_files, safe_read

    popen = safe_read.subprocess.Popen

    def no_process(*args, **kwargs):
        raise BlockingIOError(11, "Resource temporarily unavailable")

    reader = safe_read.IsolatedReader()
    monkeypatch.setattr(mesh_files, "READER", reader)
    monkeypatch.setattr(safe_read.subprocess, "Popen", no_process)
    try:
        with pytest.raises(InputError) as err:
            load_mesh(BOX / "m0.vtk")
        assert err.value.path == BOX / "m0.vtk"
        assert "the process that reads files could not be started (Resource temporarily unavailable)" \
            in str(err.value) and "\n" not in str(err.value)
        monkeypatch.setattr(safe_read.subprocess, "Popen", popen)
        assert load_mesh(BOX / "m0.vtk").n_points > 0
    finally:
        reader.close()


# --------------------------------------------------------------------------- 8.10: VTK said it could not read it

def _guide(tmp_path: Path) -> tuple[Path, bytes]:
    path = tmp_path / "f0.vtk"
    write_polydata(path, polyline_polydata(GUIDE))
    return path, path.read_bytes()


@pytest.mark.parametrize("percent", [95, 75])
def test_truncated_guide_is_corrupt_not_bare_points(tmp_path, percent):
    path, full = _guide(tmp_path)
    path.write_bytes(full[:len(full) * percent // 100])
    early = r"the file ends early: (POINTS|LINES) declares .* but the file holds only .* of it \(\d+%\)"
    with pytest.raises(InputError, match=early) as err:
        load_polyline(path)
    assert err.value.path == path
    assert "\n" not in str(err.value)


def test_truncated_outline_is_corrupt(tmp_path):
    path, full = _guide(tmp_path)
    path.write_bytes(full[:len(full) * 95 // 100])
    with pytest.raises(InputError, match="ends early"):
        load_polyline(path, ring=True)


def test_fewer_points_declared_than_the_line_uses(tmp_path):
    path = tmp_path / "f0.vtk"
    polyline_polydata(GUIDE).save(path, binary=False)
    text = path.read_text().replace("POINTS 11 ", "POINTS 3 ")
    path.write_text(text)
    with pytest.raises(InputError) as err:
        load_polyline(path)
    assert err.value.path == path
    assert "POINTS 3 but 33 coordinates follow (11 points)" in err.value.message
    assert "a line refers to point 10 but the file has 3 points" in err.value.message


def test_fewer_points_binary(tmp_path):
    """The same lie in a binary file: the point block is read as 3 points, the line then points past them."""
    path, full = _guide(tmp_path)
    head = full.index(b"POINTS 11 double\n")
    body = full[head + len(b"POINTS 11 double\n"):]
    path.write_bytes(full[:head] + b"POINTS 3 double\n" + body[:3 * 24] + body[11 * 24:])
    with pytest.raises(InputError, match="a line refers to point 10 but the file has 3 points"):
        load_polyline(path)


def test_vtk_warning_alone_is_corrupt(tmp_path):
    """A VTK warning (not only an error) on reading means the file is damaged, with VTK's words."""
    path = tmp_path / "f0.vtk"
    path.write_text("# vtk DataFile Version 4.2\nx\nASCII\nDATASET POLYDATA\nPOINTS 2 float\n0 0 0 1 1 1\n"
                    "LINES 1 3\n2 0 1\nPOINT_DATA 2\nSCALARS s float 1\nLOOKUP_TABLE default\n0\n")
    with pytest.raises(InputError, match="corrupt") as err:
        load_polyline(path)
    assert "VTK reported" in err.value.message


def test_good_files_still_load_everywhere(tmp_path):
    """The checks reject nothing valid: each format, ASCII and binary, meshes and lines."""
    sphere = pv.Sphere(theta_resolution=10, phi_resolution=7)
    for name in ("a.vtk", "b.vtp", "c.stl", "d.ply", "e.obj"):
        sphere.save(tmp_path / name)
        assert load_mesh(tmp_path / name).n_cells == sphere.n_cells
    sphere.save(tmp_path / "ascii.vtk", binary=False)
    sphere.save(tmp_path / "ascii.ply", binary=False)
    sphere.save(tmp_path / "ascii.stl", binary=False)
    for name in ("ascii.vtk", "ascii.ply", "ascii.stl"):
        assert load_mesh(tmp_path / name).n_cells == sphere.n_cells
    line = polyline_polydata(GUIDE)
    for name, binary in (("l.vtk", True), ("la.vtk", False), ("l.vtp", True)):
        line.save(tmp_path / name, binary=binary)
        assert np.allclose(load_polyline(tmp_path / name), GUIDE)
    mixed = pv.PolyData(np.eye(4) [:, :3] * 10, faces=[3, 0, 1, 2, 4, 0, 1, 2, 3])
    write_polydata(tmp_path / "mixed.vtk", mixed)
    assert load_mesh(tmp_path / "mixed.vtk").n_cells == 2


# --------------------------------------------------------------------------- 8.2: threads

THREADS = textwrap.dedent("""
    import sys, threading
    import numpy as np
    from musclegui.core.errors import InputError
    from musclegui.core.io.mesh_files import load_mesh, load_polyline
    good_mesh, good_line, bad_mesh, bad_line, n_points, n_cells = sys.argv[1:7]
    expected_line = np.load(sys.argv[7])
    failures = []

    def work(k):
        for i in range(12):
            try:
                if (i + k) % 4 == 0:
                    m = load_mesh(good_mesh)
                    assert (m.n_points, m.n_cells) == (int(n_points), int(n_cells)), (m.n_points, m.n_cells)
                elif (i + k) % 4 == 1:
                    assert np.array_equal(load_polyline(good_line), expected_line)
                else:
                    path = bad_mesh if (i + k) % 4 == 2 else bad_line
                    try:
                        (load_mesh if path == bad_mesh else load_polyline)(path)
                    except InputError as exc:
                        assert str(exc.path) == path and "corrupt" in exc.message, exc
                    else:
                        raise AssertionError(f"{path} loaded")
            except Exception as exc:
                failures.append(f"{type(exc).__name__}: {exc}")

    threads = [threading.Thread(target=work, args=(k,)) for k in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    print(len(failures))
    print("\\n".join(failures[:5]))
""")


def test_threads_loading_good_and_corrupt_files_at_once(tmp_path):
    good_mesh = BOX / "m0.vtk"
    good_line = BOX / "f0.vtk"
    bad_mesh = tmp_path / "bad_m0.vtk"
    shutil.copy(good_mesh, bad_mesh)
    poke_first_cell(bad_mesh, b"POLYGONS")
    bad_line = tmp_path / "bad_f0.vtk"
    full = good_line.read_bytes()
    bad_line.write_bytes(full[:len(full) * 3 // 4])
    mesh = load_mesh(good_mesh)
    np.save(tmp_path / "line.npy", load_polyline(good_line))
    for _ in range(3):
        run = subprocess.run([sys.executable, "-c", THREADS, str(good_mesh), str(good_line), str(bad_mesh),
                              str(bad_line), str(mesh.n_points), str(mesh.n_cells), str(tmp_path / "line.npy")],
                             capture_output=True, text=True, timeout=60, env=_env())
        assert run.returncode == 0, (run.returncode, run.stderr[-2000:])
        assert run.stdout.splitlines()[0] == "0", run.stdout
        assert run.stderr == ""  # no VTK text on the terminal either


def test_quiet_vtk_is_thread_safe_and_restores_the_window():
    """Threads that capture VTK's output at once each get a window back and the original is restored."""
    import threading

    import vtk

    from musclegui.core.io.mesh_files import _quiet_vtk, _vtk_reason
    original = vtk.vtkOutputWindow.GetInstance()
    reasons, errors = [], []

    def work():
        try:
            for _ in range(50):
                with _quiet_vtk() as window:
                    vtk.vtkOutputWindow.GetInstance().DisplayErrorText("ERROR: In x.cxx, line 1\nvtkX (0x1): boom\n")
                reasons.append(_vtk_reason(window))
        except Exception as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=work) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    assert reasons == ["boom"] * 200
    assert vtk.vtkOutputWindow.GetInstance() is original or \
        vtk.vtkOutputWindow.GetInstance().GetClassName() == original.GetClassName()


def test_reader_can_be_closed_and_reused():
    READER.close()
    assert load_mesh(BOX / "m0.vtk").n_cells > 0


def test_a_child_that_cannot_start_does_not_blame_the_file():
    """Too little memory to import VTK: the message says the reader failed, with Python's reason."""
    from musclegui.core.io.safe_read import IsolatedReader, ReadFailed
    with IsolatedReader(memory_limit=50_000_000) as reader:
        with pytest.raises(ReadFailed) as err:
            reader.read(BOX / "m0.vtk")
    assert err.value.reason.startswith("the reader process failed (exit status 1: ")
    assert "corrupt" not in err.value.reason


def test_an_interrupted_read_does_not_leave_half_an_answer(tmp_path):
    """Ctrl-C while the answer is on its way: the next read gets its own answer, not the rest of the last one."""
    import threading

    from musclegui.core.io.safe_read import IsolatedReader
    big = tmp_path / "big.vtk"
    write_polydata(big, pv.Sphere(theta_resolution=300, phi_resolution=300))
    with IsolatedReader() as reader:
        reader.read(BOX / "f0.vtk")
        timer = threading.Timer(0.05, lambda: __import__("_thread").interrupt_main())
        timer.start()
        try:
            with pytest.raises(KeyboardInterrupt):
                while True:  # until the interrupt lands inside a read
                    reader.read(big)
        finally:
            timer.cancel()
        raw = reader.read(BOX / "f0.vtk")
    assert raw.kind == "vtkPolyData" and len(raw.points) == len(load_polyline(BOX / "f0.vtk"))
