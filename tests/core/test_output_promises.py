"""Issue 28's remaining rows: a full disk under --directions, an outline of 11,000 points, --auto-guides 1000."""

from __future__ import annotations

import os
import resource
import signal
import subprocess
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from musclegui.cli import run as cli
from musclegui.core.checks import budget
from musclegui.core.io.case_folder import save_case
from musclegui.core.mesh.rings import inside_ring

from .conftest import small_case
from tests.helpers.hostile import ERROR, TIMEOUT, _env, digest, one_line, temporaries

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def case_dir(tmp_path) -> Path:
    folder = tmp_path / "case"
    save_case(small_case(), folder)
    return folder


def _dense_inside(points, ring):
    """The crossing-number test on all (point, edge) pairs at once, as it was written before the chunks."""
    centre = ring.mean(axis=0)
    vt = np.linalg.svd(ring - centre)[2]
    uv, q = (ring - centre) @ vt[:2].T, (points - centre) @ vt[:2].T
    a, b = uv, np.roll(uv, -1, axis=0)
    ya, yb, y = a[None, :, 1], b[None, :, 1], q[:, None, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        x = a[None, :, 0] + (y - ya) * (b[None, :, 0] - a[None, :, 0]) / (yb - ya)
    return (np.count_nonzero(((ya > y) != (yb > y)) & (q[:, None, 0] < x), axis=1) % 2) == 1


def _star(n):
    """A wavy closed ring of n points in a tilted plane (not convex: inside is not a distance test)."""
    t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    r = 10.0 + 3.0 * np.sin(7 * t)
    flat = np.column_stack([r * np.cos(t), r * np.sin(t), np.zeros(n)])
    tilt = np.array([[1.0, 0.0, 0.0], [0.0, 0.8, -0.6], [0.0, 0.6, 0.8]])
    return flat @ tilt.T + [5.0, -2.0, 30.0]


def test_the_ring_test_answers_as_the_dense_one_in_chunks(monkeypatch):
    from musclegui.core.mesh import rings

    ring = _star(400)
    rng = np.random.default_rng(0)
    points = rng.uniform(-14, 14, (3000, 3)) @ np.array([[1.0, 0.0, 0.0], [0.0, 0.8, -0.6], [0.0, 0.6, 0.8]]).T
    points += [5.0, -2.0, 30.0]
    expected = _dense_inside(points, ring)
    assert 0.2 < expected.mean() < 0.8
    monkeypatch.setattr(rings, "CROSSING_CHUNK", 4000)       # ten points a chunk
    assert np.array_equal(inside_ring(points, ring), expected)


def test_an_outline_of_11000_points_is_tested_in_bounded_memory():
    ring = _star(11_000)
    points = ring[::5] * 0.9 + 0.1 * ring.mean(axis=0)          # 2,200 points just inside
    tracemalloc.start()
    try:
        inside = inside_ring(points, ring)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert inside.all()
    # The dense test held 2,200 x 11,000 pairs in several arrays (~1 GB), and a full SVD an
    # 11,000 x 11,000 matrix (~1 GB): the chunks keep it under 150 MB.
    assert peak < 150 * 2**20, f"peak {peak / 2**20:.0f} MB"


def _fsize_limit(limit):
    def apply():
        # Past the limit a write fails with EFBIG instead of the process dying of SIGXFSZ.
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return apply


def test_a_direction_field_that_does_not_fit_is_one_line_and_nothing_is_written(case_dir, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    target = out / "field.vti"
    before = digest(case_dir)
    # The direction grid at 0.5 mm is far larger than the 150 kB a file may have; the fibres fit.
    code = (f"import sys; from musclegui.cli import run as cli; sys.exit(cli.main([{str(case_dir)!r}, '2', '2', '1', '-q', "
            f"'-o', {str(out / 'o.vtk')!r}, '--directions', {str(target)!r}, '--grid-step', '0.5']))")
    proc = subprocess.run([sys.executable, "-c", code], env=_env(), capture_output=True, text=True,
                          preexec_fn=_fsize_limit(150_000), timeout=TIMEOUT)
    assert proc.returncode == 1, proc.stderr
    line = one_line(proc.stderr)
    assert line.startswith(f"{ERROR}{target}: "), line
    assert list(out.iterdir()) == [], "no 0-byte field, no fibres without their field"
    assert digest(case_dir) == before, "no Times.csv row for a run whose outputs were not written"
    assert temporaries(out, case_dir) == []


def test_auto_guides_announces_a_slow_run_before_the_suggestion_starts(case_dir, capsys, monkeypatch):
    order = []
    real = budget.slow_message
    monkeypatch.setattr(budget, "slow_message", lambda *a: order.append("announced") or real(*a))

    def suggest(*args, **kwargs):
        order.append("suggesting")
        raise KeyboardInterrupt  # the user stops it: what matters is what was said before

    monkeypatch.setattr(cli, "_suggest", suggest)
    with pytest.raises(KeyboardInterrupt):
        cli._run([str(case_dir), "--auto-guides", "1000"], None)
    assert order == ["announced", "suggesting"]
    err = capsys.readouterr().err
    assert "--auto-guides 1000: IS SS VS = 10 5 5 make" in err


def test_auto_guides_too_many_for_memory_is_refused_before_the_suggestion(case_dir, capsys, monkeypatch):
    monkeypatch.setattr(cli, "_suggest", lambda *a, **k: pytest.fail("the suggestion started"))
    monkeypatch.setattr(budget, "available_memory", lambda: 2**30)
    before = digest(case_dir)
    assert cli.main([str(case_dir), "--auto-guides", "200000"]) == 2
    line = one_line(capsys.readouterr().err)
    assert line.startswith(f"{ERROR}--auto-guides 200000: ") and "is too large" in line
    assert digest(case_dir) == before


def test_guides_under_the_surface_are_named_and_the_figures_that_fall_short_are_warned(tmp_path, capsys):
    import dataclasses
    import shutil

    from musclegui.core.io.case_folder import load_case

    folder = tmp_path / "sunk"
    shutil.copytree(ROOT / "resources" / "samples" / "box", folder)
    case = load_case(folder)
    normals = case.muscle.compute_normals(cell_normals=False, auto_orient_normals=True).point_data["Normals"]
    sunk = [g - 3.0 * normals[[case.muscle.find_closest_point(p) for p in g]] for g in case.guides]
    save_case(dataclasses.replace(case, guides=sunk), folder, overwrite=True)
    assert cli.main([str(folder), "-o", str(tmp_path / "out.vtk")]) == 0
    lines = capsys.readouterr().err.splitlines()
    named = [ln for ln in lines if "[guides-off-surface]" in ln]
    assert named and "guide 0 up to 3 mm under the surface" in named[0]
    short = [ln for ln in lines if "quality figures that fall short" in ln]
    assert len(short) == 1 and "Crossing pairs of neighbours" in short[0], lines


def test_a_run_whose_figures_all_hold_says_nothing_about_quality(tmp_path, capsys):
    import shutil

    folder = tmp_path / "box"
    shutil.copytree(ROOT / "resources" / "samples" / "box", folder)
    assert cli.main([str(folder), "-o", str(tmp_path / "out.vtk")]) == 0
    assert "quality figures" not in capsys.readouterr().err


@pytest.mark.parametrize("step", ["1e-300", "5e-324"])
def test_a_grid_step_so_small_it_overflows_is_one_line(case_dir, tmp_path, capsys, step):
    assert cli.main([str(case_dir), "-q", "-o", str(tmp_path / "o.vtk"), "--directions", str(tmp_path / "d.vti"),
                     "--grid-step", step]) == 1
    line = one_line(capsys.readouterr().err)
    assert line.startswith(f"{ERROR}--directions ") and "choose a larger --grid-step" in line
    assert not (tmp_path / "o.vtk").exists()


def _outputs(folder: Path, out: Path, report: Path) -> dict:
    """What each output says about the run that made it: the fibres' geometry, the report's parameters."""
    import hashlib
    import json

    import pyvista as pv

    fibres = None
    if out.exists():
        poly = pv.read(out)
        fibres = (poly.n_cells, hashlib.sha256(np.asarray(poly.points).tobytes()).hexdigest())
    made = None
    if report.exists():
        doc = json.loads(report.read_text())
        made = (doc["parameters"]["surface_subdivision"], doc["parameters"]["volume_subdivision"],
                doc["counts"]["fibres"])
    return {"output": fibres, "report": made}


def _times_rows(folder: Path) -> int:
    path = folder / "Times.csv"
    return sum(1 for line in path.read_text().splitlines()[1:] if line.strip()) if path.exists() else 0


@pytest.mark.parametrize("renames_before_kill", [-1, 0, 1])
def test_a_run_killed_at_any_rename_of_its_commit_ends_with_all_the_new_outputs(tmp_path, renames_before_kill):
    import shutil

    from musclegui.core.io.atomic import finish_interrupted_commits

    def run(folder, numbers, kill_after=None):
        out, report = folder.parent / f"{folder.name}-o.vtk", folder.parent / f"{folder.name}-r.json"
        hook = "" if kill_after is None else (
            "import os\nfrom musclegui.core.io import atomic\nreal, n = os.replace, [0]\n"
            + ("atomic.WriteBatch.prepare = lambda self: os._exit(9)\n" if kill_after < 0 else "") +
            "def replace(a, b):\n"
            f"    if n[0] == {kill_after}:\n        os._exit(9)\n"
            "    n[0] += 1\n    return real(a, b)\n"
            "atomic.os.replace = replace\n")
        code = hook + (f"import sys\nfrom musclegui.cli import run as cli\nsys.exit(cli.main([{str(folder)!r}, *{numbers!r}, "
                       f"'-q', '-o', {str(out)!r}, '--report', {str(report)!r}]))\n")
        proc = subprocess.run([sys.executable, "-c", code], env=_env(), capture_output=True, text=True,
                              timeout=TIMEOUT)
        return proc, out, report

    reference = tmp_path / "reference"
    shutil.copytree(ROOT / "resources" / "samples" / "box", reference)
    for p in reference.glob("[ab]a[0-9].vtk"):
        p.unlink()
    assert run(reference, ["10", "5", "5"])[0].returncode == 0
    assert run(reference, ["10", "4", "3"])[0].returncode == 0          # the new run, uninterrupted
    new = _outputs(reference, *run(reference, ["10", "4", "3"])[1:])

    folder = tmp_path / "case"
    shutil.copytree(ROOT / "resources" / "samples" / "box", folder)
    for p in folder.glob("[ab]a[0-9].vtk"):
        p.unlink()
    first, out, report = run(folder, ["10", "5", "5"])
    assert first.returncode == 0
    old = _outputs(folder, out, report)
    rows = _times_rows(folder)
    killed, _, _ = run(folder, ["10", "4", "3"], kill_after=renames_before_kill)
    assert killed.returncode == 9
    assert _outputs(folder, out, report) != new              # the kill did stop the commit
    for f in (folder, out.parent):                           # what the next run does first, in its folders
        finish_interrupted_commits(f)
    after = _outputs(folder, out, report)
    if renames_before_kill < 0:
        # Killed before the journal: the old outputs, and no Times.csv row for a run that never landed.
        assert after == old and _times_rows(folder) == rows
    else:
        assert after == new and after != old, "all the new outputs"
        assert _times_rows(folder) == rows + 1               # and the run's one Times.csv row
    assert not list(folder.glob(".musclegui-commit-*")) and not list(out.parent.glob(".musclegui-commit-*"))
    if renames_before_kill >= 0:
        assert temporaries(folder, out.parent) == []       # (a kill before the journal leaves its temporaries
        # to remove_stale_temps, which takes them once they are old)


def test_a_planted_journal_moves_nothing_but_a_dead_writers_own_temporaries(tmp_path):
    import json

    from musclegui.core.io.atomic import finish_interrupted_commits

    victim = tmp_path / "precious.txt"
    victim.write_text("keep me")
    ours = tmp_path / ".out.partial-999999-abcdefgh.vtk"      # a dead writer's temporary of out.vtk
    ours.write_text("new")
    other = tmp_path / ".out.partial-123-abcdefgh.vtk"       # another writer's
    other.write_text("not this journal's")
    journal = tmp_path / ".musclegui-commit-999999-zzzzzzzz.json"
    journal.write_text(json.dumps({"renames": [str(victim), "/etc/passwd", str(other), str(ours)]}))
    assert finish_interrupted_commits(tmp_path) == [tmp_path / "out.vtk"]
    assert (tmp_path / "out.vtk").read_text() == "new" and victim.read_text() == "keep me"
    assert other.exists() and not journal.exists()
    # A journal of a process still running (this one) is left alone.
    live = tmp_path / f".musclegui-commit-{os.getpid()}-yyyyyyyy.json"
    live.write_text(json.dumps({"renames": []}))
    assert finish_interrupted_commits(tmp_path) == [] and live.exists()


def test_tubes_that_cannot_fit_in_memory_are_refused_before_the_run(case_dir, tmp_path, capsys, monkeypatch):
    from musclegui.core.checks import budget
    from musclegui.core.analysis import fibre_field
    from musclegui.core.method import pipeline

    monkeypatch.setattr(budget, "available_memory", lambda: 4 * 2**30)
    monkeypatch.setattr(pipeline, "decompose", lambda *a, **k: pytest.fail("the run started"))
    before = digest(case_dir)
    # 10 20 20 on the small case: about 109,000 fibre points; at 5,500 bytes a point their tubes need 0.6 GB,
    # which fits in 4 GB; at 50 times that, 30 GB, they do not.
    assert fibre_field.tube_bytes(109_000) < 0.8 * 4 * 2**30
    monkeypatch.setattr(fibre_field, "TUBE_BYTES_PER_POINT", 50 * fibre_field.TUBE_BYTES_PER_POINT)
    assert cli.main([str(case_dir), "10", "20", "20", "-o", str(tmp_path / "o.vtk"),
                     "--tubes", str(tmp_path / "t.stl")]) == 1
    line = one_line(capsys.readouterr().err)
    assert line.startswith(f"{ERROR}--tubes {tmp_path / 't.stl'}: the tubes of ") and "GB is available" in line
    assert digest(case_dir) == before and not (tmp_path / "t.stl").exists()


def test_tubes_that_fit_are_written(case_dir, tmp_path):
    assert cli.main([str(case_dir), "2", "2", "1", "-q", "-o", str(tmp_path / "o.vtk"),
                     "--tubes", str(tmp_path / "t.stl")]) == 0
    assert (tmp_path / "t.stl").stat().st_size > 0
