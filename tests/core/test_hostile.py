"""The reproducers of issue 8 (items 3, 5-9, 12) against the command line and the API.

Each one must end in a clean one-line error or a correct run: no signal
death, no traceback, inputs unchanged, within 60 s and 2 GB. The runs that
could crash go through a subprocess (the CLI under RLIMIT_AS = 2 GB and a
timeout), so that a crash fails the test instead of killing pytest.
"""

from __future__ import annotations

import errno
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from musclegui.cli import run as cli
from musclegui.core.checks import budget
from musclegui.core.analysis import reports
from musclegui.core.io import atomic
from musclegui.core.io.case_folder import save_case
from musclegui.core.parameters import ParameterError, Parameters
from musclegui.core.method.pipeline import decompose

from .conftest import small_case

from tests.helpers.hostile import (ERROR, PROG, SAMPLES, TIMEOUT, _env, _limits, digest, one_line,
                                   run_cli, spawn, temporaries)


@pytest.fixture
def case_dir(tmp_path) -> Path:
    folder = tmp_path / "case"
    save_case(small_case(), folder)
    return folder


@pytest.fixture
def iliacus(tmp_path) -> Path:
    folder = tmp_path / "iliacus"
    shutil.copytree(SAMPLES / "iliacus", folder)
    return folder


# --------------------------------------------------------------------------- 5: sizes

@pytest.mark.parametrize("numbers, name", [
    (["10", "5", "1000000"], "volume_subdivision (VS) = 1000000"),
    (["10", "10000", "5"], "surface_subdivision (SS) = 10000"),
    (["99999999999999999999", "5", "5"], "interpolation_subdivision (IS) = 99999999999999999999"),
    (["10", "1" + "0" * 400, "5"], "surface_subdivision (SS) = ~1e+400"),     # past the largest float
])
def test_too_large_parameters_are_refused_before_any_work(case_dir, numbers, name):
    before = digest(case_dir)
    run = run_cli(case_dir, *numbers)
    assert run.returncode == 2
    line = one_line(run.stderr)  # no progress line: refused before the first phase
    assert line.startswith(ERROR + name + " is too large") and "of memory" in line and "available" in line
    assert digest(case_dir) == before


def test_a_run_the_budget_accepts_fits_in_the_same_limit(case_dir):
    # 9,219 fibres, the volume stage's biggest array: about 0.9 GB measured.
    run = run_cli(case_dir, "3", "5", "300", "-q")
    assert run.returncode == 0, run.stderr
    assert run.stderr == ""


def test_estimate_follows_the_fibre_count_and_grows_with_each_subdivision():
    p = Parameters()
    e = budget.estimate(p, 5, 11)
    assert e.fibres == 134  # fibre_count(5, 5, 5), as the engine makes
    assert e.points == 134 * (14 * 10 + 1)
    for name in budget.SHORT_NAMES:
        bigger = budget.estimate(p.replace(**{name: 40}), 5, 11)
        assert bigger.bytes > e.bytes and bigger.points > e.points
    huge = budget.estimate(p.replace(interpolation_subdivision=10**20), 5, 11)
    assert huge.points == 134 * (14 * 10**20 + 1)  # exact: Python integers, no int64 overflow


def test_check_names_the_culprit_and_passes_what_fits():
    p = Parameters(volume_subdivision=2000)
    with pytest.raises(ParameterError, match=r"^volume_subdivision \(VS\) = 2000 is too large") as info:
        budget.check(p, 5, 11, available=2**30)
    assert info.value.parameter == "volume_subdivision"
    assert budget.check(Parameters(), 5, 11, available=2**30).fibres == 134


def test_slow_run_is_announced_once(case_dir, capsys, monkeypatch):
    monkeypatch.setattr(budget, "SLOW_SECONDS", 0.0)
    assert cli.main([str(case_dir), "2", "2", "1"]) == 0
    err = capsys.readouterr().err
    assert sum("may take about" in line for line in err.splitlines()) == 1
    assert cli.main([str(case_dir), "2", "2", "1", "-q"]) == 0
    assert capsys.readouterr().err == ""


def test_available_memory_obeys_the_address_space_limit():
    code = ("import resource; from musclegui.core.checks.budget import available_memory as a; "
            "print(a() < 2 * 2**30)")
    run = subprocess.run([sys.executable, "-c", code], env=_env(), capture_output=True, text=True,
                         preexec_fn=_limits, timeout=TIMEOUT)
    assert run.stdout.strip() == "True", run.stderr


# --------------------------------------------------------------------------- 5, 12: parameter types

@pytest.mark.parametrize("field, value", [
    ("surface_subdivision", float("nan")), ("surface_subdivision", float("inf")), ("volume_subdivision", 2.5),
    ("interpolation_subdivision", "10"), ("interpolation_subdivision", None), ("seed", 1.0), ("seed", True),
    ("max_rounds", [3]), ("bisection_steps", 10**6), ("offset_fibers", "no"), ("offset_fibers", 1),
    ("flip_normals", None), ("snap_top_fibres", "False"), ("method", None), ("method", 3),
    ("pennation_threshold", float("nan")), ("pennation_threshold", "1"), ("min_depth", float("inf")),
    ("max_shortening", None), ("split_depth_fraction", True), ("split_gaps", "12"), ("split_gaps", 3),
    ("split_gaps", [1.5]), ("split_gaps", [-1]),
])
def test_parameters_refuse_wrong_values_with_our_error(field, value):
    with pytest.raises(ParameterError) as info:
        Parameters(**{field: value})
    assert str(info.value).startswith(field + " ") and info.value.parameter == field


def test_parameters_normalise_what_they_accept():
    p = Parameters(surface_subdivision=np.int64(4), offset_fibers=np.bool_(False), min_depth=np.float32(0.5),
                   split_gaps=[2, 0, 2])
    assert type(p.surface_subdivision) is int and p.offset_fibers is False and type(p.min_depth) is float
    assert p.split_gaps == (0, 2) and p == Parameters.from_dict(p.to_dict())
    with pytest.raises(ParameterError, match="^parameters must be a mapping"):
        Parameters.from_dict([("seed", 1)])


def test_decompose_refuses_wrong_params_and_a_cancel_that_answers_an_array():
    case = small_case()
    with pytest.raises(ParameterError, match="^params must be a Parameters, got dict"):
        decompose(case, {"seed": 1})
    with pytest.raises(ParameterError, match="^cancel must return True or False, got ndarray"):
        decompose(case, Parameters(), cancel=lambda: np.array([False, True]))
    with pytest.raises(ParameterError, match="^cancel must be a function"):
        decompose(case, Parameters(), cancel=True)


# --------------------------------------------------------------------------- 3, 9: signals

def _startup() -> float:
    """How long the interpreter takes before the first line of musclegui runs (site, .pth files).

    A Ctrl-C then is Python's own; the delays below count from there.
    """
    started = time.monotonic()
    subprocess.run([sys.executable, "-c", "import musclegui.cli.run"], env=_env(), check=True, timeout=TIMEOUT)
    return time.monotonic() - started


@pytest.mark.parametrize("delay", [0.05, 0.15, 0.3, 0.5, 0.8, 1.1, 1.5])
def test_ctrl_c_at_any_moment_is_one_line_and_130(iliacus, delay):
    before = digest(iliacus)
    startup = _startup()
    proc = spawn(iliacus, "10", "20", "20", "-q")
    time.sleep(startup + delay)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=TIMEOUT)
    assert proc.returncode >= 0, f"killed by signal {-proc.returncode}"
    if proc.returncode == 0:  # finished before the signal: a correct run
        assert err == ""
    else:
        assert proc.returncode == 130 and err.splitlines() == [f"{PROG}: interrupted"], err
        assert digest(iliacus) == before
    assert temporaries(iliacus) == []


def _signal_when_writing(proc: subprocess.Popen, folder: Path, number: int) -> bool:
    deadline = time.monotonic() + TIMEOUT
    while time.monotonic() < deadline and proc.poll() is None:
        if temporaries(folder):
            proc.send_signal(number)
            return True
        time.sleep(0.002)
    return False


@pytest.mark.parametrize("number, code, word", [(signal.SIGTERM, 143, "terminated"),
                                                (signal.SIGINT, 130, "interrupted")])
def test_signal_while_writing_leaves_no_temporary(case_dir, tmp_path, number, code, word):
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    before = digest(case_dir)
    # About 1.4 million points: the fibre file takes a noticeable time to write.
    proc = spawn(case_dir, "300", "20", "5", "-q", "-o", out_dir / "fibres.vtk")
    caught = _signal_when_writing(proc, out_dir, number)
    out, err = proc.communicate(timeout=TIMEOUT)
    assert caught, f"the run ended before writing: {err}"
    assert proc.returncode == code and err.splitlines() == [f"{PROG}: {word}"], err
    assert temporaries(out_dir, case_dir) == [] and not (out_dir / "fibres.vtk").exists()
    assert digest(case_dir) == before  # no Times.csv row, no area cache: the run did not finish


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_stale_temporaries_are_removed_at_the_next_run(case_dir):
    old = time.time() - 3600
    dead = case_dir / f".output.partial-{_dead_pid()}-abcd1234.vtk"
    alive = case_dir / f".output.partial-{os.getpid()}-abcd1234.vtk"
    fresh = case_dir / f".aa0.partial-{_dead_pid()}-zz99zz99.vtk"
    legacy = case_dir / ".output-7z71iqk9.vtk"
    users = case_dir / ".notes-7z71iqk9.txt"
    for p in (dead, alive, fresh, legacy, users):
        p.write_text("x")
    for p in (dead, alive, legacy, users):
        os.utime(p, (old, old))
    run = run_cli(case_dir, "2", "2", "1", "-q")
    assert run.returncode == 0, run.stderr
    assert not dead.exists() and not legacy.exists()
    assert alive.exists() and fresh.exists() and users.exists()


# --------------------------------------------------------------------------- 6: links

@pytest.mark.parametrize("name, target", [("Times.csv", "f0.vtk"), ("output.vtk", "m0.vtk"),
                                          ("Times.csv", "missing.csv")])
def test_a_link_in_the_case_folder_is_never_written_through(case_dir, name, target):
    (case_dir / name).symlink_to(case_dir / target)
    before = digest(case_dir)
    run = run_cli(case_dir, "2", "2", "1")
    assert run.returncode in (1, 2)
    line = one_line(run.stderr)
    assert line.startswith(ERROR) and str(case_dir / name) in line
    assert digest(case_dir) == before and not (case_dir / "missing.csv").exists()


def test_times_csv_append_refuses_a_link_itself(case_dir):
    link = case_dir / "Times.csv"
    link.symlink_to(case_dir / "f0.vtk")
    before = (case_dir / "f0.vtk").read_bytes()
    with pytest.raises(OSError) as info:
        reports.append_times_csv(link, {"total": 1.0})
    assert info.value.errno == errno.ELOOP and info.value.filename == str(link)
    assert (case_dir / "f0.vtk").read_bytes() == before


# --------------------------------------------------------------------------- 7: outputs checked first

def _file(path: Path, mode: int | None = None) -> Path:
    path.write_text("keep me")
    if mode is not None:
        path.chmod(mode)
    return path


@pytest.mark.parametrize("setup, option, named", [
    (lambda d, t: _file(t / "blocker"), lambda d, t: ["-o", t / "blocker" / "out.vtk"], "blocker/out.vtk"),
    (lambda d, t: _file(t / "old.vtk", 0o444), lambda d, t: ["-o", t / "old.vtk"], "old.vtk"),
    (lambda d, t: _file(t / "blocker"), lambda d, t: ["--report", t / "blocker" / "r.json"], "r.json"),
    (lambda d, t: _file(t / "r.json", 0o444), lambda d, t: ["--report", t / "r.json"], "r.json"),
    (lambda d, t: (d / "Times.csv").mkdir(), lambda d, t: [], "Times.csv"),
    (lambda d, t: _file(d / "Times.csv", 0o444), lambda d, t: [], "Times.csv"),
    (lambda d, t: (t / "dir.vtk").mkdir(), lambda d, t: ["-o", t / "dir.vtk"], "dir.vtk"),
])
def test_output_problems_are_found_before_the_run(case_dir, tmp_path, setup, option, named):
    setup(case_dir, tmp_path)
    before, around = digest(case_dir), digest(tmp_path)
    run = run_cli(case_dir, "2", "2", "1", *option(case_dir, tmp_path))  # not -q: a progress line would show
    assert run.returncode in (1, 2)
    line = one_line(run.stderr)
    assert line.startswith(ERROR) and named in line and ".partial-" not in line
    assert digest(case_dir) == before and digest(tmp_path) == around


@pytest.mark.skipif(os.geteuid() != 0 or not shutil.which("mount"), reason="needs root to mount a file system")
def test_read_only_folder(case_dir, tmp_path):
    mnt = tmp_path / "ro"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=64k", "tmpfs", str(mnt)]).returncode:
        pytest.skip("mount failed")
    try:
        run = run_cli(case_dir, "2", "2", "1", "-o", mnt / "out.vtk")
        assert run.returncode == 1
        assert f"-o {mnt / 'out.vtk'}: cannot write in {mnt}" in one_line(run.stderr)
    finally:
        subprocess.run(["umount", str(mnt)], check=True)


def test_a_failing_report_leaves_no_half_done_run(case_dir, tmp_path, capsys, monkeypatch):
    def failing(path, *args, **kwargs):
        raise OSError(errno.EIO, "Input/output error", str(path))

    monkeypatch.setattr(reports, "write_report_json", failing)
    before = digest(case_dir)
    assert cli.main([str(case_dir), "2", "2", "1", "-q", "--report", str(tmp_path / "r.json")]) == 1
    err = capsys.readouterr().err
    assert one_line(err) == f"{ERROR}{tmp_path / 'r.json'}: Input/output error"
    assert digest(case_dir) == before  # no output.vtk, no Times.csv row, no area cache


# --------------------------------------------------------------------------- 8: disk full

def test_disk_full_in_times_csv_puts_the_file_back(case_dir, tmp_path, capsys, monkeypatch):
    real_write = os.write

    def full(fd, data):
        if fd > 2:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real_write(fd, data)

    monkeypatch.setattr(atomic.os, "write", full)
    before = digest(case_dir)
    assert cli.main([str(case_dir), "2", "2", "1", "-q", "-o", str(tmp_path / "o.vtk")]) == 1
    line = one_line(capsys.readouterr().err)
    assert line == f"{ERROR}{case_dir / 'Times.csv'}: No space left on device"
    assert digest(case_dir) == before and not (tmp_path / "o.vtk").exists()  # no 0-byte Times.csv
    # An existing Times.csv keeps exactly its old rows.
    (case_dir / "Times.csv").write_text("areas,total\n1.000,2.000\n")
    with pytest.raises(OSError) as info:
        reports.append_times_csv(case_dir / "Times.csv", {"areas": 1.0, "total": 3.0})
    assert info.value.errno == errno.ENOSPC and info.value.filename == str(case_dir / "Times.csv")
    assert (case_dir / "Times.csv").read_text() == "areas,total\n1.000,2.000\n"


@pytest.mark.skipif(os.geteuid() != 0 or not shutil.which("mount"), reason="needs root to mount a tmpfs")
@pytest.mark.parametrize("suffix", [".vtk", ".vtp"])
def test_disk_full_on_a_real_file_system(case_dir, tmp_path, suffix):
    mnt = tmp_path / "tiny"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mnt)]).returncode:
        pytest.skip("mount failed")
    try:
        target = mnt / f"out{suffix}"
        before = digest(case_dir)
        # 1. The free-space check refuses before the run.
        run = run_cli(case_dir, "10", "8", "8", "-o", target)
        assert run.returncode == 1
        assert one_line(run.stderr).startswith(f"{ERROR}-o {target}: the fibre file needs about")
        # 2. With that check off, the writer itself meets the full disk: one line, no VTK log.
        code = ("import sys; from musclegui.cli import run as cli; cli._check_space = lambda *a: None; "
                f"sys.exit(cli.main([{str(case_dir)!r}, '10', '8', '8', '-q', '-o', {str(target)!r}]))")
        proc = subprocess.run([sys.executable, "-c", code], env=_env(), capture_output=True, text=True,
                              preexec_fn=_limits, timeout=TIMEOUT)
        assert proc.returncode == 1
        assert one_line(proc.stderr) == f"{ERROR}{target}: No space left on device"
        assert list(mnt.iterdir()) == [] and digest(case_dir) == before
    finally:
        subprocess.run(["umount", str(mnt)], check=True)


# --------------------------------------------------------------------------- 12: small things

def test_double_dash_protects_a_folder_starting_with_a_dash(tmp_path, capsys, monkeypatch):
    save_case(small_case(), tmp_path / "-case")
    monkeypatch.chdir(tmp_path)
    assert cli.main(["-q", "--", "-case", "2", "2", "1"]) == 0
    assert (tmp_path / "-case" / "output.vtk").exists()
    assert cli.main(["-q", "-case"]) == 2
    assert "unrecognized arguments: -case" in one_line(capsys.readouterr().err)


@pytest.mark.parametrize("gaps, message", [
    ("99", "--split-gaps 99: the case has 3 guide fibres, so gaps 0 to 1"),
    ("2", "--split-gaps 2: the case has 3 guide fibres"),
    (",,,", "--split-gaps takes guide-gap numbers"),
    ("1,,0", "--split-gaps takes guide-gap numbers"),
    ("-1", "--split-gaps takes guide-gap numbers"),
])
def test_split_gaps_out_of_range_or_empty(case_dir, capsys, gaps, message):
    before = digest(case_dir)
    assert cli.main([str(case_dir), f"--split-gaps={gaps}"]) == 2
    assert one_line(capsys.readouterr().err).startswith(ERROR + message)
    assert digest(case_dir) == before


def test_atomic_write_names_the_target_never_the_temporary(tmp_path):
    target = tmp_path / "sub" / "x.txt"
    with pytest.raises(OSError) as info:
        with atomic.atomic_write(target) as tmp:
            assert tmp.parent == target.parent and ".partial-" in tmp.name
            raise OSError(errno.ENOSPC, "No space left on device", str(tmp))
    assert info.value.filename == str(target)
    assert list(target.parent.iterdir()) == []
    with atomic.WriteBatch() as batch:
        with atomic.atomic_write(target, batch) as tmp:
            tmp.write_text("new")
        assert not target.exists()  # renamed only by the batch
    assert target.read_text() == "new" and temporaries(target.parent) == []
