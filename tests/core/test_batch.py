"""Batch decomposition on Dask (musclegui.batch): isolation, resume, sweeps, summary, a real scheduler.

The clusters bind to 127.0.0.1 and have no dashboard. One LocalCluster of
two single-threaded processes is shared by the module's tests; the
``--scheduler`` test starts its own ``dask scheduler`` and ``dask worker``
processes and stops them by their process IDs.
"""

from __future__ import annotations

import csv
import hashlib
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import pyvista as pv

distributed = pytest.importorskip("distributed")

from musclegui.batch import run  # noqa: E402
from musclegui.batch.cli import main  # noqa: E402
from musclegui.batch.jobs import make_jobs  # noqa: E402
from musclegui.batch.summary import table  # noqa: E402
from musclegui.batch.task import NO_SUGGEST, flatten_quality, run_job, sidecar_path  # noqa: E402
from musclegui.core.parameters import Parameters  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
SAMPLES = ROOT / "resources" / "samples"
GOOD = ("box", "two_head", "half_ring", "pennate")


@pytest.fixture(scope="module")
def client():
    from distributed import Client, LocalCluster

    cluster = LocalCluster(host="127.0.0.1", n_workers=2, threads_per_worker=1, processes=True,
                           dashboard_address=None)
    c = Client(cluster)
    try:
        yield c
    finally:
        c.close()
        cluster.close()


def expected(name: str) -> int:
    return json.loads((SAMPLES / name / "sample.json").read_text())["expected_fibres_default"]


def copy_sample(name: str, dest: Path) -> Path:
    target = dest / name
    shutil.copytree(SAMPLES / name, target)
    return target


def broken_case(dest: Path) -> Path:
    """A folder whose muscle is not a mesh file at all; its guides and bones are fine."""
    target = dest / "broken"
    shutil.copytree(SAMPLES / "box", target)
    (target / "m0.vtk").write_text("this is not a VTK file\n")
    return target


@pytest.fixture
def cohort(tmp_path) -> list[Path]:
    return [copy_sample(n, tmp_path) for n in GOOD] + [broken_case(tmp_path)]


def digest(folder: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir()) if p.is_file()}


def read_summary(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def check_fibres(output: Path, case: Path, count: int) -> None:
    """The file holds ``count`` polylines of 3 or more points, inside the muscle's box (5 % slack: ends on bone)."""
    poly = pv.read(output)
    assert poly.n_cells == count
    assert poly.n_lines == count
    lines = poly.lines
    sizes, k = [], 0
    while k < len(lines):  # legacy cell layout [n, i0..in-1, n, ...]; a few hundred cells
        sizes.append(lines[k])
        k += lines[k] + 1
    assert len(sizes) == count and min(sizes) >= 3
    muscle = pv.read(case / "m0.vtk")
    lo, hi = np.array(muscle.bounds[::2]), np.array(muscle.bounds[1::2])
    slack = 0.05 * np.linalg.norm(hi - lo)
    assert np.all(poly.points >= lo - slack) and np.all(poly.points <= hi + slack)


def check_cohort(cohort: list[Path], summary: Path) -> None:
    """4 valid outputs, a broken case with no output, and a summary of 5 rows saying so."""
    for case in cohort[:4]:
        check_fibres(case / "output.vtk", case, expected(case.name))
        side = json.loads(sidecar_path(case / "output.vtk").read_text())
        assert side["fibres"] == expected(case.name)
        assert side["parameters"] == json.loads(json.dumps(Parameters().to_dict()))
    assert not (cohort[4] / "output.vtk").exists()
    rows = read_summary(summary)
    assert [Path(r["case"]).name for r in rows] == [*GOOD, "broken"]
    by = {Path(r["case"]).name: r for r in rows}
    for name in GOOD:
        assert by[name]["status"] in ("done", "skipped")
        assert int(by[name]["fibres"]) == expected(name)
        assert float(by[name]["seconds"]) > 0
        assert by[name]["error"] == ""
    bad = by["broken"]
    assert bad["status"] == "failed" and bad["fibres"] == ""
    assert "m0.vtk" in bad["error"] and "corrupt" in bad["error"]
    assert "\n" not in bad["error"] and "Traceback" not in bad["error"]


def test_cohort_with_a_broken_case_on_a_local_cluster(client, cohort, tmp_path):
    before = digest(cohort[0])
    calls = []
    summary = tmp_path / "summary.csv"
    result = run(cohort, None, client, summary=summary, progress=lambda *a: calls.append(a))
    assert not result.ok and len(result.failed) == 1
    check_cohort(cohort, summary)
    # Inputs untouched; the case folder only gained the output and its sidecar.
    after = digest(cohort[0])
    assert {k: after[k] for k in before} == before
    assert set(after) - set(before) == {"output.vtk", "output.batch.json"}
    # One progress call per case; the last one says 4 done, 1 failed, none left.
    assert len(calls) == 5 and calls[-1][:3] == (4, 1, 0)
    assert [c[0] + c[1] + c[2] for c in calls] == [5] * 5
    png = tmp_path / "summary.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_resume_skips_edit_redoes_force_redoes(client, tmp_path):
    cases = [copy_sample("box", tmp_path), copy_sample("pennate", tmp_path)]
    first = run(cases, None, client)
    assert [r["status"] for r in first.rows] == ["done", "done"]
    outputs = [c / "output.vtk" for c in cases]
    stamp = [(o.stat().st_mtime_ns, sidecar_path(o).read_bytes()) for o in outputs]

    again = run(cases, None, client)
    assert [r["status"] for r in again.rows] == ["skipped", "skipped"]
    assert [r["fibres"] for r in again.rows] == [expected("box"), expected("pennate")]
    assert [(o.stat().st_mtime_ns, sidecar_path(o).read_bytes()) for o in outputs] == stamp

    # Other parameters are another run: redone, not skipped.
    other = run(cases[:1], Parameters(surface_subdivision=2), client)
    assert other.rows[0]["status"] == "done" and other.rows[0]["fibres"] == (2 * 4 + 1) * 6 + 2 * 4
    stamp[0] = (outputs[0].stat().st_mtime_ns, sidecar_path(outputs[0]).read_bytes())
    # An edited input (a guide moved by 1 mm) makes its case stale; the other stays skipped.
    guide = pv.read(cases[1] / "f0.vtk")
    guide.points[:, 1] += 1.0
    time.sleep(0.01)  # not a timed test: the edit must get a later mtime than the output on coarse clocks
    guide.save(cases[1] / "f0.vtk")
    edited = run(cases, Parameters(surface_subdivision=2), client)
    assert [r["status"] for r in edited.rows] == ["skipped", "done"]

    forced = run(cases, Parameters(surface_subdivision=2), client, force=True)
    assert [r["status"] for r in forced.rows] == ["done", "done"]
    assert outputs[0].stat().st_mtime_ns > stamp[0][0]


def test_a_damaged_sidecar_or_output_is_redone(client, tmp_path):
    case = copy_sample("box", tmp_path)
    run([case], None, client)
    sidecar_path(case / "output.vtk").write_text("{not json")
    assert run([case], None, client).rows[0]["status"] == "done"
    (case / "output.vtk").unlink()
    row = run([case], None, client).rows[0]
    assert row["status"] == "done"
    check_fibres(case / "output.vtk", case, expected("box"))


def test_sweep_writes_the_grid_in_subfolders(client, tmp_path):
    case = copy_sample("box", tmp_path)
    before = digest(case)
    summary = tmp_path / "sweep.csv"
    result = run([case], None, client, sweep={"SS": [2, 4], "VS": [2, 3]}, summary=summary)
    assert result.ok
    n = json.loads((case / "sample.json").read_text())["n_guides"]
    for ss in (2, 4):
        for vs in (2, 3):
            out = case / "sweep" / f"SS{ss}_VS{vs}" / "output.vtk"
            check_fibres(out, case, (ss * (n - 1) + 1) * (vs + 1) + 2 * (vs - 1))
            side = json.loads(sidecar_path(out).read_text())
            assert (side["parameters"]["surface_subdivision"], side["parameters"]["volume_subdivision"]) == (ss, vs)
    assert digest(case) == before  # nothing written into the case folder itself, let alone over an input
    rows = read_summary(summary)
    assert [(r["SS"], r["VS"]) for r in rows] == [("2", "2"), ("2", "3"), ("4", "2"), ("4", "3")]
    assert {json.loads(r["parameters"])["surface_subdivision"] for r in rows} == {2, 4}
    assert (tmp_path / "sweep.png").read_bytes()[:4] == b"\x89PNG"


# --------------------------------------------------------------------------- without a cluster

def test_no_guides_without_suggestions_is_a_clear_failed_row(tmp_path, monkeypatch):
    case = copy_sample("box", tmp_path)
    for f in case.glob("f*.vtk"):
        f.unlink()
    monkeypatch.setitem(sys.modules, "musclegui.core.method.suggest", None)  # the import fails, as before the merge
    job = make_jobs([case], Parameters(), auto_guides=5)[0]
    row = run_job(job)
    assert row["status"] == "failed" and row["error"] == NO_SUGGEST
    # Without --auto-guides the engine's own message says what is missing.
    row = run_job(make_jobs([case], Parameters())[0])
    assert row["status"] == "failed" and "guide" in row["error"] and "\n" not in row["error"]
    assert not (case / "output.vtk").exists()


def test_auto_guides_leave_a_case_with_guides_and_its_resume_alone(tmp_path):
    case = copy_sample("box", tmp_path)
    first = run_job(make_jobs([case], Parameters())[0])
    assert first["status"] == "done" and first["fibres"] == expected("box")
    # Without the suggest module too: a case with guides never asks for suggestions.
    again = run_job(make_jobs([case], Parameters(), auto_guides=5)[0])
    assert again["status"] == "skipped" and again["fibres"] == expected("box")


def test_auto_guides_decompose_a_case_without_guides(tmp_path):
    pytest.importorskip("musclegui.core.method.suggest")
    case = copy_sample("box", tmp_path)
    for f in case.glob("f*.vtk"):
        f.unlink()
    row = run_job(make_jobs([case], Parameters(), auto_guides=4)[0])
    assert row["status"] == "done", row["error"]
    check_fibres(case / "output.vtk", case, (5 * 3 + 1) * 6 + 2 * 4)


def test_a_case_over_its_time_limit_fails_alone_and_writes_nothing(tmp_path):
    from musclegui.batch.task import MIN_TIMEOUT, case_timeout

    slow, fine = copy_sample("box", tmp_path / "a"), copy_sample("box", tmp_path / "b")
    job = make_jobs([slow], Parameters(), timeout=1e-9)[0]
    row = run_job(job)
    assert row["status"] == "failed" and row["error"].startswith("timed out after 0 s (--case-timeout)")
    assert not (slow / "output.vtk").exists() and not sidecar_path(slow / "output.vtk").exists()
    assert run_job(make_jobs([fine], Parameters())[0])["status"] == "done"
    # The default follows the size estimate, never below MIN_TIMEOUT; 0 is no limit.
    assert case_timeout(make_jobs([fine], Parameters())[0], Parameters(), 5, 11) == MIN_TIMEOUT
    big = Parameters(surface_subdivision=40, volume_subdivision=40)
    assert case_timeout(make_jobs([fine], big)[0], big, 30, 50) > MIN_TIMEOUT
    assert case_timeout(make_jobs([fine], Parameters(), timeout=0)[0], Parameters(), 5, 11) is None


def test_a_run_killed_between_the_two_renames_is_redone_not_taken_as_up_to_date(tmp_path, monkeypatch):
    from musclegui.core.io import atomic as mio

    case = copy_sample("box", tmp_path)
    assert run_job(make_jobs([case], Parameters())[0])["status"] == "done"     # params A: 134 fibres
    real = os.replace
    calls = []

    def dies_after_the_output(src, dst):
        calls.append(dst)
        if Path(dst).name.endswith(".batch.json"):
            raise KeyboardInterrupt   # the worker is killed between the renames
        return real(src, dst)

    monkeypatch.setattr(mio.os, "replace", dies_after_the_output)
    with pytest.raises(KeyboardInterrupt):
        run_job(make_jobs([case], Parameters(surface_subdivision=3))[0])       # params B
    monkeypatch.setattr(mio.os, "replace", real)
    assert Path(calls[0]).name == "output.vtk"
    again = run_job(make_jobs([case], Parameters())[0])                          # params A once more
    assert again["status"] == "done", "an output of other parameters must not count as up to date"
    check_fibres(case / "output.vtk", case, expected("box"))


def test_quality_of_any_shape_becomes_columns():
    from dataclasses import dataclass

    @dataclass
    class Q:
        inside_fraction: float
        ends_in_ring: dict
        lengths: np.ndarray
        pair: tuple

    q = Q(np.float64(0.98), {"START": 1.0, "END": None}, np.arange(1.0, 11.0), (1, 2))
    flat = flatten_quality(q)
    assert flat == {"inside_fraction": 0.98, "ends_in_ring.START": 1.0, "ends_in_ring.END": None,
                    "lengths.min": 1.0, "lengths.median": 5.5, "lengths.max": 10.0, "pair.0": 1, "pair.1": 2}
    assert flatten_quality(None) == {}
    assert flatten_quality({"a": {"b": float("nan")}}) == {"a.b": None}
    job = make_jobs(["c"], Parameters())[0]
    rows = [{"case": "c", "output": "o", "swept": {}, "parameters": job.params, "status": "done", "error": "",
             "fibres": 3, "seconds": 1.0, "quality": flat},
            {"case": "d", "output": "o", "swept": {}, "parameters": job.params, "status": "failed", "error": "x",
             "fibres": None, "seconds": None, "quality": {}}]
    columns, records = table(rows)
    assert "quality.ends_in_ring.START" in columns and records[1]["quality.ends_in_ring.START"] is None


@pytest.mark.parametrize("argv, message", [
    ([], "CASE_DIR"),
    (["X", "--sweep", "SS=0"], "surface_subdivision"),
    (["X", "--sweep", "QQ=1,2"], "QQ is not a parameter"),
    (["X", "--sweep", "SS=1,,2"], "empty value"),
    (["X", "--sweep", "SS=2", "surface_subdivision=3"], "twice"),
    (["X", "10", "5"], "IS SS VS"),
    (["X", "10", "0", "5"], "SS must be a whole number"),
    (["X", "--workers", "0"], "--workers"),
    (["X", "--summary", "out.txt"], ".csv"),
    (["X", "--case-timeout", "-1"], "--case-timeout"),
    (["X", "--case-timeout", "nan"], "--case-timeout"),
])
def test_bad_usage_exits_2_before_any_cluster(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err and err.startswith("musclegui-batch: error:")


def test_a_read_only_summary_is_refused_before_any_work(tmp_path, capsys):
    case = copy_sample("box", tmp_path)
    summary = tmp_path / "runs.csv"
    summary.write_text("kept\n")
    summary.chmod(0o444)
    assert main([str(case), "--summary", str(summary)]) == 2
    err = capsys.readouterr().err
    assert "runs.csv" in err and "read-only" in err
    assert summary.read_text() == "kept\n" and not (case / "output.vtk").exists()


def test_params_file_errors_and_both_forms(tmp_path, capsys):
    bad = tmp_path / "p.json"
    bad.write_text(json.dumps({"surface_subdivison": 3}))
    assert main(["X", "--params", str(bad)]) == 2
    assert "surface_subdivison is not a parameter" in capsys.readouterr().err
    bad.write_text("{")
    assert main(["X", "--params", str(bad)]) == 2
    assert "not valid JSON" in capsys.readouterr().err
    bad.write_text(json.dumps({"surface_subdivision": 3}))
    assert main(["X", "10", "5", "5", "--params", str(bad)]) == 2
    assert "not both" in capsys.readouterr().err


# --------------------------------------------------------------------------- a real scheduler

def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        os.kill(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait(timeout=20)


def test_cohort_through_a_running_scheduler(cohort, tmp_path, capsys):
    dask = Path(sys.executable).with_name("dask")
    if not dask.exists():
        pytest.skip("the dask command is not installed next to this Python")
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    log = open(tmp_path / "dask.log", "wb")
    procs = []
    try:
        procs.append(subprocess.Popen([str(dask), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                                       "--no-dashboard"], env=env, stdout=log, stderr=log))
        for _ in range(2):
            # --no-nanny: the PID we hold is the worker itself, so stopping it leaves nothing behind.
            procs.append(subprocess.Popen([str(dask), "worker", address, "--nthreads", "1", "--no-dashboard",
                                           "--no-nanny", "--host", "127.0.0.1"], env=env, stdout=log, stderr=log))
        from distributed import Client

        with Client(address, timeout="60s") as c:
            c.wait_for_workers(2, timeout=120)
        summary = tmp_path / "summary.csv"
        code = main([*map(str, cohort), "--scheduler", address, "--summary", str(summary)])
        assert code == 1
        check_cohort(cohort, summary)
        out, err = capsys.readouterr()
        lines = err.splitlines()
        # The last progress line, then one line per failed case with the engine's message.
        assert "musclegui-batch: 4 done, 1 failed, 0 left, ETA 0:00" in lines
        failed = [line for line in lines if line.startswith("musclegui-batch: failed:")]
        assert len(failed) == 1 and "broken" in failed[0] and "m0.vtk" in failed[0]
        assert out.startswith("4 done, 0 up to date, 1 failed")
        # A second run through the same scheduler does no work.
        stamp = [(c / "output.vtk").stat().st_mtime_ns for c in cohort[:4]]
        assert main([*map(str, cohort), "--scheduler", address, "-q"]) == 1
        assert [(c / "output.vtk").stat().st_mtime_ns for c in cohort[:4]] == stamp
        # Every live process is still ours to stop (nothing crashed), and stopping them works.
        assert all(p.poll() is None for p in procs)
    finally:
        for p in reversed(procs):
            stop(p)
        log.close()
    assert all(p.returncode is not None for p in procs)


def test_an_unreachable_scheduler_is_one_line_exit_2(tmp_path, capsys):
    case = copy_sample("box", tmp_path)
    address = f"tcp://127.0.0.1:{free_port()}"  # nothing listens there
    assert main([str(case), "--scheduler", address]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and address in err and "cannot connect" in err
    assert not (case / "output.vtk").exists()


def test_jobs_are_absolute_unique_and_sweep_folders_distinct(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    jobs = make_jobs(["a", "./a", "b/"], Parameters(), {"SS": [2, 3], "PT": [0.5, 1]})
    assert len(jobs) == 2 * 4
    assert {j.case for j in jobs} == {str(tmp_path / "a"), str(tmp_path / "b")}
    outputs = [j.output for j in jobs]
    assert len(set(outputs)) == len(outputs)
    assert str(tmp_path / "a" / "sweep" / "SS2_PT0.5" / "output.vtk") in outputs
    assert {j.params["pennation_threshold"] for j in jobs} == {0.5, 1.0}
