"""The command line: bad input case by case, and a full run."""

from __future__ import annotations

import csv
import hashlib
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import pyvista as pv

from musclegui.cli.run import main
from musclegui.core.io.mesh_files import polyline_polydata, write_polydata
from musclegui.core.io.case_folder import save_case

from .conftest import small_case

ERROR = "musclegui-decompose: error: "


box_case = small_case


@pytest.fixture
def case_dir(tmp_path) -> Path:
    folder = tmp_path / "case"
    save_case(box_case(), folder)
    return folder


def snapshot(folder: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir()) if p.is_file()}


def one_error_line(capsys) -> str:
    out = capsys.readouterr()
    lines = out.err.splitlines()
    assert len(lines) == 1, out.err
    assert lines[0].startswith(ERROR) and "Traceback" not in out.err
    return lines[0][len(ERROR):]


# --------------------------------------------------------------------------- bad input, case by case

def test_missing_dir(tmp_path, capsys):
    assert main([str(tmp_path / "nowhere")]) == 1
    assert one_error_line(capsys) == f"{tmp_path / 'nowhere'}: case folder not found"


def test_missing_muscle(case_dir, capsys):
    (case_dir / "m0.vtk").unlink()
    before = snapshot(case_dir)
    assert main([str(case_dir)]) == 1
    assert one_error_line(capsys).startswith(f"{case_dir / 'm0.vtk'}: muscle file not found")
    assert snapshot(case_dir) == before


def test_corrupt_muscle(case_dir, capsys):
    (case_dir / "m0.vtk").write_bytes(np.random.default_rng(7).integers(0, 256, 5000, dtype=np.uint8).tobytes())
    before = snapshot(case_dir)
    assert main([str(case_dir)]) == 1
    line = one_error_line(capsys)
    assert line.startswith(f"{case_dir / 'm0.vtk'}: ") and "corrupt" in line
    assert snapshot(case_dir) == before


def test_empty_muscle(case_dir, capsys):
    (case_dir / "m0.vtk").write_text("# vtk DataFile Version 4.2\nempty\nASCII\nDATASET POLYDATA\nPOINTS 0 float\n")
    before = snapshot(case_dir)
    assert main([str(case_dir)]) == 1
    line = one_error_line(capsys)
    assert line.startswith(f"{case_dir / 'm0.vtk'}: ") and "empty" in line
    assert snapshot(case_dir) == before


def test_open_muscle(case_dir, capsys):
    box = pv.read(case_dir / "m0.vtk")
    top = np.isclose(box.cell_centers().points[:, 2], 10)
    write_polydata(case_dir / "m0.vtk", box.extract_cells(np.flatnonzero(~top)).extract_surface(algorithm=None))
    before = snapshot(case_dir)
    assert main([str(case_dir)]) == 1
    line = one_error_line(capsys)
    assert line.startswith(f"{case_dir / 'm0.vtk'}: the muscle is not closed: it has 12 open boundary edges")
    assert snapshot(case_dir) == before


def test_one_guide(case_dir, capsys):
    for name in ("f1.vtk", "f2.vtk"):
        (case_dir / name).unlink()
    before = snapshot(case_dir)
    assert main([str(case_dir)]) == 1
    assert one_error_line(capsys).startswith(f"{case_dir}: at least 2 guide fibres are needed")
    assert snapshot(case_dir) == before


def test_guide_with_one_point(case_dir, capsys):
    write_polydata(case_dir / "f1.vtk", pv.PolyData(np.array([[5.0, 10, 10]])))
    before = snapshot(case_dir)
    assert main([str(case_dir)]) == 1
    assert one_error_line(capsys).startswith(f"{case_dir / 'f1.vtk'}: guide fibre 1 has fewer than 2 distinct")
    assert snapshot(case_dir) == before


def test_nan_in_guide(case_dir, capsys):
    guide = box_case().guides[0].copy()
    guide[3, 2] = np.nan
    write_polydata(case_dir / "f0.vtk", polyline_polydata(guide))
    before = snapshot(case_dir)
    assert main([str(case_dir)]) == 1
    line = one_error_line(capsys)
    assert line.startswith(f"{case_dir / 'f0.vtk'}: ") and "NaN" in line
    assert snapshot(case_dir) == before


def test_outline_off_its_bone(case_dir, capsys):
    outline = box_case().areas[1].outline + [5.0, 0, 0]  # 5 mm off the END plate; the limit is 2 mm
    write_polydata(case_dir / "bo0.vtk", polyline_polydata(outline))
    before = snapshot(case_dir)
    assert main([str(case_dir)]) == 1
    line = one_error_line(capsys)
    assert line.startswith(f"{case_dir / 'bo0.vtk'}: the outline of END area 0 (bo0.vtk) is not on its bone")
    assert snapshot(case_dir) == before


def test_no_end_area(case_dir, capsys):
    for name in ("bb0.vtk", "bo0.vtk"):
        (case_dir / name).unlink()
    before = snapshot(case_dir)
    assert main([str(case_dir)]) == 1
    assert one_error_line(capsys).startswith(f"{case_dir}: there is no attachment area on the END side")
    assert snapshot(case_dir) == before


@pytest.mark.parametrize("numbers, message", [
    (["0", "5", "5"], "IS must be a whole number >= 1, got 0"),
    (["ten", "5", "5"], "IS must be a whole number >= 1, got 'ten'"),
    (["10", "2.5", "5"], "SS must be a whole number >= 1, got '2.5'"),
    (["10", "5"], "give IS SS VS (and optionally PT) together"),
    (["10", "5", "5", "0"], "PT must be an angle in radians in (0, pi]"),
    (["10", "5", "5", "3.2"], "PT must be an angle in radians in (0, pi]"),
    (["10", "5", "5", "-1"], "PT must be an angle in radians in (0, pi]"),
    (["10", "5", "5", "1.5", "7"], "give IS SS VS (and optionally PT) together"),
])
def test_bad_numbers(case_dir, capsys, numbers, message):
    before = snapshot(case_dir)
    assert main([str(case_dir), *numbers]) == 2
    assert one_error_line(capsys).startswith(message)
    assert snapshot(case_dir) == before


def test_pt_pi_is_allowed_by_the_parser(case_dir, capsys, monkeypatch):
    # pi itself is in range: the run gets past the argument checks to loading.
    (case_dir / "m0.vtk").unlink()
    assert main([str(case_dir), "10", "5", "5", "3.141592653589793"]) == 1
    assert "muscle file not found" in one_error_line(capsys)


@pytest.mark.parametrize("target", ["f0.vtk", "m0.vtk", "ao0.vtk", "aa0.vtk", "Times.csv"])
def test_output_onto_an_input_file(case_dir, capsys, target):
    before = snapshot(case_dir)
    option = ["--report", str(case_dir / target)] if target.endswith(".csv") else ["-o", str(case_dir / target)]
    assert main([str(case_dir), *option]) == 2
    line = one_error_line(capsys)
    assert str(case_dir / target) in line
    assert snapshot(case_dir) == before


def test_output_onto_an_input_by_another_path(case_dir, capsys, monkeypatch):
    monkeypatch.chdir(case_dir.parent)
    before = snapshot(case_dir)
    assert main(["case", "-o", "./case/../case/f2.vtk"]) == 2
    assert "never overwritten" in one_error_line(capsys)
    assert snapshot(case_dir) == before


def test_bad_options(case_dir, capsys):
    assert main([str(case_dir), "--method", "linear"]) == 2
    assert "invalid choice: 'linear'" in one_error_line(capsys)
    assert main([str(case_dir), "-o", str(case_dir / "out.obj")]) == 2
    assert "must end in .vtk or .vtp" in one_error_line(capsys)
    assert main([str(case_dir), "--no-flip", "--force-flip"]) == 2
    assert "contradict" in one_error_line(capsys)
    assert main([]) == 2
    assert "DIR" in one_error_line(capsys)


def test_help(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    assert "DIR [IS SS VS [PT]]" in out and "--report" in out


def test_console_script_reports_corrupt_file_in_one_line(case_dir):
    """The installed entry point, in a fresh process: VTK must not print its own errors."""
    script = Path(sys.executable).with_name("musclegui-decompose")
    if not script.exists():
        pytest.skip(f"console script not installed next to {sys.executable}")
    (case_dir / "f0.vtk").write_bytes(b"\x00\x01garbage" * 300)
    before = snapshot(case_dir)
    run = subprocess.run([str(script), str(case_dir)], capture_output=True, text=True, timeout=120)
    assert run.returncode == 1
    assert run.stderr.splitlines() == [run.stderr.strip()] and run.stderr.startswith(ERROR)
    assert f"{case_dir / 'f0.vtk'}: " in run.stderr and "corrupt" in run.stderr
    assert run.stdout == ""
    assert snapshot(case_dir) == before


# --------------------------------------------------------------------------- full runs

def test_full_run_writes_fibres_times_and_cached_areas(case_dir, capsys):
    pytest.importorskip("musclegui.core.method.pipeline", reason="the engine (musclegui.core.method.pipeline) is not there yet")
    inputs = snapshot(case_dir)
    report = case_dir.parent / "run.json"
    assert main([str(case_dir), "3", "2", "2", "--seed", "4", "--report", str(report)]) == 0
    out = capsys.readouterr()
    assert "%]" in out.err and "fibres written to" in out.out

    data = json.loads(report.read_text())
    n = data["counts"]["fibres"]
    assert n > 0 and data["parameters"]["interpolation_subdivision"] == 3
    assert data["parameters"]["surface_subdivision"] == 2 and data["parameters"]["seed"] == 4
    fibres = pv.read(case_dir / "output.vtk")
    assert fibres.n_lines == n
    with open(case_dir / "output.vtk", "rb") as fh:
        assert fh.readline() == b"# vtk DataFile Version 4.2\n" and b"SPACE=LPS" in fh.readline()
    # Both ends of every fibre on its area's plate (x = -0.5 at START, 40.5 at END).
    offsets = np.asarray(fibres.GetLines().GetOffsetsArray())
    assert np.allclose(fibres.points[offsets[:-1], 0], -0.5) and np.allclose(fibres.points[offsets[1:] - 1, 0], 40.5)

    rows = list(csv.reader(open(case_dir / "Times.csv")))
    assert len(rows) == 2 and rows[0][-1] == "total" and all(float(v) >= 0 for v in rows[1])
    # The cut areas are cached next to the inputs, which are untouched.
    after = snapshot(case_dir)
    assert {k: v for k, v in after.items() if k in inputs} == inputs
    assert set(after) - set(inputs) == {"output.vtk", "Times.csv", "aa0.vtk", "ba0.vtk"}
    cached = pv.read(case_dir / "aa0.vtk")
    assert cached.n_cells > 0 and np.allclose(cached.points[:, 0], -0.5)

    # A second run reuses the cache, appends a row and gives the same fibres for the same seed.
    first = fibres.points.copy()
    caches = {k: after[k] for k in ("aa0.vtk", "ba0.vtk")}
    assert main([str(case_dir), "3", "2", "2", "--seed", "4", "-q", "-o", str(case_dir / "again.vtp")]) == 0
    out = capsys.readouterr()
    assert out.err == "" and out.out == ""
    assert len(list(csv.reader(open(case_dir / "Times.csv")))) == 3
    again = pv.read(case_dir / "again.vtp")
    assert again.n_lines == n and np.allclose(again.points, first)
    assert {k: snapshot(case_dir)[k] for k in caches} == caches


def test_full_run_as_subprocess(case_dir):
    pytest.importorskip("musclegui.core.method.pipeline", reason="the engine (musclegui.core.method.pipeline) is not there yet")
    script = Path(sys.executable).with_name("musclegui-decompose")
    if not script.exists():
        pytest.skip(f"console script not installed next to {sys.executable}")
    run = subprocess.run([str(script), str(case_dir), "2", "2", "1", "-q"], capture_output=True, text=True,
                         timeout=300)
    assert run.returncode == 0, run.stderr
    assert run.stderr == "" and (case_dir / "output.vtk").exists()


def test_interrupt_exits_130_without_output(case_dir, capsys, monkeypatch):
    pipeline = pytest.importorskip("musclegui.core.method.pipeline",
                                   reason="the engine (musclegui.core.method.pipeline) is not there yet")

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(pipeline, "decompose", interrupted)
    before = snapshot(case_dir)
    assert main([str(case_dir)]) == 130
    assert capsys.readouterr().err.strip().endswith("interrupted")
    assert snapshot(case_dir) == before


def test_unwritable_output_is_one_line(case_dir, capsys, tmp_path):
    pytest.importorskip("musclegui.core.method.pipeline", reason="the engine (musclegui.core.method.pipeline) is not there yet")
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main([str(case_dir), "2", "2", "1", "-q", "-o", str(blocker / "out.vtk")]) == 1
    assert "file" in one_error_line(capsys)
    assert not (case_dir / "Times.csv").exists()
    shutil.rmtree(case_dir)


def test_split_gaps_option(case_dir, capsys):
    assert main([str(case_dir), "--split-gaps", "0", "-q", "--report", str(case_dir.parent / "r.json")]) == 0
    report = json.loads((case_dir.parent / "r.json").read_text())
    assert report["parameters"]["split_gaps"] in ([0], (0,))
    assert main([str(case_dir), "--split-gaps", "one"]) == 2
    assert "--split-gaps" in one_error_line(capsys)


def test_a_cached_area_cut_from_another_outline_is_cut_again_whatever_its_date(tmp_path):
    """Issue 28: an outline moved 6 mm, its file given an old date (cp -p, rsync -t), the cache newer."""
    import os

    from musclegui.core import load_case
    from musclegui.core.io.mesh_files import load_polyline, polyline_polydata, write_polydata
    from musclegui.core.io.case_folder import read_source_key
    from musclegui.samples.generate import build, write_case

    folder = write_case(tmp_path / "box", build("box"))
    assert main([str(folder), "-q"]) == 0
    cache = folder / "aa0.vtk"
    assert cache.exists() and read_source_key(cache) is not None
    first = load_case(folder)
    assert first.areas[0].area is not None and not [n for n in first.notices if n.code == "area-cache-stale"]
    ring = load_polyline(folder / "ao0.vtk", ring=True)
    moved = ring + [0.0, 6.0, 0.0]                      # along the START face
    write_polydata(folder / "ao0.vtk", polyline_polydata(np.vstack([moved, moved[:1]])))
    old = cache.stat().st_mtime - 3600
    os.utime(folder / "ao0.vtk", (old, old))             # older than the cache, as cp -p leaves it
    case = load_case(folder)
    stale = [n for n in case.notices if n.code == "area-cache-stale"]
    assert stale and "content key" in stale[0].message and case.areas[0].area is None
    assert main([str(folder), "-q"]) == 0
    # The second run cut the moved outline and replaced its own stale cache.
    again = load_case(folder)
    assert not [n for n in again.notices if n.code == "area-cache-stale"]
    patch = np.asarray(again.areas[0].area.points)
    assert abs(patch[:, 1].mean() - ring[:, 1].mean() - 6.0) < 1.0


def test_a_times_csv_hard_linked_to_a_guide_is_never_appended_to(case_dir, capsys):
    """Issue 28: Times.csv hard-linked to a guide file (cp -al, ln): the guide must not grow a CSV row."""
    import os

    guide = case_dir / "f0.vtk"
    os.link(guide, case_dir / "Times.csv")
    before = snapshot(case_dir)
    assert main([str(case_dir), "-q"]) == 1
    line = one_error_line(capsys)
    assert "Times.csv" in line and "hard links" in line
    assert snapshot(case_dir) == before                 # nothing written, the guide as it was


def test_append_times_csv_refuses_a_linked_file_on_its_own(tmp_path):
    import errno
    import os

    from musclegui.core.analysis.reports import append_times_csv

    other = tmp_path / "guide.vtk"
    other.write_bytes(b"# vtk DataFile Version 4.2\n")
    os.link(other, tmp_path / "Times.csv")
    with pytest.raises(OSError) as err:
        append_times_csv(tmp_path / "Times.csv", {"total": 1.0})
    assert err.value.errno == errno.EMLINK and "Times.csv" in str(err.value.filename)
    assert other.read_bytes() == b"# vtk DataFile Version 4.2\n"


def test_a_tube_radius_past_any_fibre_is_refused(case_dir, capsys, tmp_path):
    assert main([str(case_dir), "--tubes", str(tmp_path / "t.stl"), "--tube-radius", "1e300"]) == 2
    assert "--tube-radius" in one_error_line(capsys)
    assert not (tmp_path / "t.stl").exists()


def test_a_report_never_overwrites_a_project(case_dir, capsys):
    """Issue 28: --report DIR/project.json over a project saved by the application."""
    project = case_dir / "project.json"
    project.write_text('{\n  "format": "musclegui-project",\n  "version": 1\n}\n')
    before = snapshot(case_dir)
    assert main([str(case_dir), "--report", str(project), "-q"]) == 1
    assert "project" in one_error_line(capsys)
    assert snapshot(case_dir) == before
