"""The engine process: runs and calls answered in order, meshes sent once, cancel heard mid-run, a crash survived."""

from __future__ import annotations

import functools
import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest

from musclegui.core import Parameters, decompose, load_case
from musclegui.logic.engine_process import EngineProcess, throttled

SAMPLES = Path(__file__).resolve().parents[2] / "resources" / "samples"


def _until_ended(proc, rid, timeout=120):
    """Every message of run ``rid`` up to its 'ended', opened as the GUI thread would."""
    got, deadline = [], time.monotonic() + timeout
    while time.monotonic() < deadline:
        for m in proc.take(block=True, timeout=1.0):
            got.append((m.kind, proc.open(m) if m.kind in ("progress", "draft", "done", "failed", "died") else None))
            if m.kind in ("ended", "died"):
                return got
    raise AssertionError(f"run {rid} did not end within {timeout} s: {[k for k, _ in got]}")


@pytest.fixture(scope="module")
def two_head():
    return load_case(SAMPLES / "two_head")


@pytest.fixture
def proc():
    p = EngineProcess()
    yield p
    p.close()


def test_a_run_in_the_child_gives_the_fibres_of_a_run_here_and_sends_each_mesh_once(proc, two_head):
    here = decompose(two_head, Parameters())
    proc.run(1, two_head, Parameters())
    first = _until_ended(proc, 1)
    kinds = [k for k, _ in first]
    assert kinds[0] == "progress" and kinds[-2:] == ["done", "ended"] and "draft" in kinds
    draft = next(v for k, v in first if k == "draft")
    result = first[-2][1]
    assert len(result.fibres) == len(here.fibres) == 164
    assert all(np.array_equal(a, b) for a, b in zip(result.fibres, here.fibres))
    assert result.fibres is draft.fibres, "the result refers to the draft's fibres: the frame drawn ahead is adopted"
    assert result.checked_case.muscle is two_head.muscle, "an input mesh comes back as the caller's own object"
    sent = proc.bytes_sent
    proc.run(2, two_head, Parameters(seed=1))
    again = _until_ended(proc, 2)[-2][1]
    assert proc.bytes_sent - sent < 20_000, "the second run sent the meshes by key"
    assert len(again.fibres) == 164


def test_a_mesh_edited_in_place_between_runs_is_sent_again(proc, two_head):
    case = load_case(SAMPLES / "two_head")
    proc.run(1, case, Parameters())
    before = _until_ended(proc, 1)[-2][1]
    points = np.asarray(case.muscle.points)
    centre = points.mean(axis=0)
    points[:] = centre + 1.08 * (points - centre)   # through a numpy view: VTK is not told
    sent = proc.bytes_sent
    proc.run(2, case, Parameters())
    after = _until_ended(proc, 2)[-2][1]
    assert proc.bytes_sent - sent > 100_000, "the edited muscle went again"
    here = decompose(case, Parameters())
    assert not np.array_equal(after.thickness, before.thickness)
    assert all(np.array_equal(a, b) for a, b in zip(after.fibres, here.fibres)), "the child used the edited muscle"


def test_a_cancel_is_heard_while_the_engine_computes(two_head):
    proc = EngineProcess(engine="tests.logic.child_engines:spin_until_cancelled")
    try:
        proc.run(1, two_head, Parameters())
        time.sleep(0.3)                          # the child is deep in its computation
        asked = time.monotonic()
        proc.cancel(1)
        got = _until_ended(proc, 1, timeout=30)
        assert [k for k, _ in got] == ["cancelled", "ended"]
        assert time.monotonic() - asked < 10, "heard mid-computation (the engine spins for 60 s otherwise)"
    finally:
        proc.close()


@pytest.mark.parametrize("after_reports", [1, 2, 3])
def test_a_cancelled_real_run_ends_cancelled_with_no_result(proc, two_head, after_reports):
    params = Parameters(surface_subdivision=20, volume_subdivision=20)   # a run of about a second
    proc.run(1, two_head, params)
    seen = 0
    kinds = []
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and "ended" not in kinds:
        for m in proc.take(block=True, timeout=1.0):
            kinds.append(m.kind)
            if m.kind == "progress":
                seen += 1
                if seen == after_reports:
                    proc.cancel(1)
    assert kinds[-2:] == ["cancelled", "ended"] and "done" not in kinds


def test_calls_are_answered_in_order_in_the_child_and_a_failure_carries_its_exception(proc):
    ok = proc.call(os.getpid)
    bad = proc.call(functools.partial(int, "not a number"))
    got = []
    deadline = time.monotonic() + 60
    while len(got) < 2 and time.monotonic() < deadline:
        got += proc.take(kinds=("call-done", "call-failed"), block=True, timeout=1.0)
    assert [(m.kind, m.ident) for m in got] == [("call-done", ok), ("call-failed", bad)]
    assert proc.open(got[0]).value != os.getpid()
    error = proc.open(got[1])
    assert isinstance(error, ValueError) and "not a number" in str(error)


def test_a_child_that_dies_is_reported_and_the_next_run_starts_a_new_one(two_head):
    proc = EngineProcess(engine="tests.logic.child_engines:die")
    try:
        proc.run(1, two_head, Parameters())
        got = _until_ended(proc, 1, timeout=60)
        assert got[-1][0] == "died" and "exited with code 7" in got[-1][1]
        proc.engine = "musclegui.core.method.pipeline:decompose"
        proc.run(2, two_head, Parameters())
        assert _until_ended(proc, 2)[-2][0] == "done" and proc.starts == 2
    finally:
        proc.close()


def test_a_killed_child_is_reported_by_its_signal(proc, two_head):
    proc.call(os.getpid)
    pid = None
    while pid is None:
        for m in proc.take(kinds=("call-done",), block=True, timeout=30):
            pid = proc.open(m).value
    os.kill(pid, signal.SIGKILL)
    died = proc.take(kinds=("died",), block=True, timeout=30)
    assert died and "killed by signal 9" in proc.open(died[0])


def test_progress_passes_the_first_report_at_once_then_at_most_one_per_interval():
    now = [0.0]
    shown = []
    cancelled = [False]
    report = throttled(lambda f, p: shown.append((now[0], f)), lambda: cancelled[0], interval=0.1,
                       clock=lambda: now[0])
    for k in range(60):                        # a report every 10 ms for 0.6 s
        now[0] = 0.01 * k
        report(k / 60, "phase")
    times = np.array([t for t, _ in shown])
    assert times[0] == 0.0 and len(shown) == 6
    assert np.diff(times).min() >= 0.1 - 1e-9 and np.diff(times).max() <= 0.11 + 1e-9
    cancelled[0] = True
    now[0] = 10.0
    report(1.0, "late")
    assert len(shown) == 6, "a cancelled run reports nothing more"



def test_a_wake_up_whose_receiver_is_gone_is_dropped_and_the_answers_still_arrive():
    import threading

    def gone():
        raise RuntimeError("Signal source has been deleted")   # what a deleted QObject's signal says

    errors = []
    hook, threading.excepthook = threading.excepthook, errors.append
    proc = EngineProcess(on_message=gone)
    try:
        first, second = proc.call(os.getpid), proc.call(os.getpid)
        got = []
        deadline = time.monotonic() + 60
        while len(got) < 2 and time.monotonic() < deadline:
            got += proc.take(kinds=("call-done",), block=True, timeout=1.0)
        assert [m.ident for m in got] == [first, second]
        assert errors == [] and proc.on_message is None
    finally:
        threading.excepthook = hook
        proc.close()
