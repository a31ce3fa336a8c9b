"""Run a batch of jobs on a Dask cluster: a LocalCluster of processes, or a running scheduler."""

from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from ..core.parameters import Parameters
from ..status_line import StatusLine
from .jobs import make_jobs
from .task import describe_error, make_row, run_job

PROG = "musclegui-batch"


@dataclass
class BatchResult:
    """What :func:`run` did: one row per job (see :func:`~musclegui.batch.task.run_job`), in job order."""

    rows: list[dict] = field(default_factory=list)
    seconds: float = 0.0

    @property
    def failed(self) -> list[dict]:
        return [r for r in self.rows if r["status"] == "failed"]

    @property
    def ok(self) -> bool:
        return not self.failed


#: Characters of the terminal's progress bar.
BAR_WIDTH = 24


class Progress(StatusLine):
    """Cases done, failed and left with an ETA, as one line on ``stream`` (rewritten in place on a terminal)."""

    def __init__(self, stream=None, enabled: bool = True, every: float = 5.0):
        super().__init__(sys.stderr if stream is None else stream, enabled, width=100)
        self.every = every  # seconds between lines when the stream is not a terminal (a log file)
        self.last = -float("inf")

    def __call__(self, done: int, failed: int, left: int, eta: float | None) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if not self.tty and left and now - self.last < self.every:
            return
        self.last = now
        when = "--" if eta is None else _clock(eta)
        text = f"{done} done, {failed} failed, {left} left, ETA {when}"
        if self.tty:
            # A bar on a terminal; a log file gets the plain line, one every few seconds.
            total = max(done + failed + left, 1)
            full = int(round(BAR_WIDTH * (done + failed) / total))
            text = f"[{'#' * full}{'.' * (BAR_WIDTH - full)}] {100 * (done + failed) // total:3d}% {text}"
        self.show(f"{PROG}: {text}")


def _clock(seconds: float) -> str:
    seconds = int(round(seconds))
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


def _eta(started: float, finished: int, left: int) -> float | None:
    # Skipped cases cost nothing and would make the estimate hopeful: callers count only the work done.
    if not finished or not left:
        return None if left else 0.0
    return (time.monotonic() - started) / finished * left


def local_client(workers: int | None = None, dashboard: str | None = None):
    """A client of a new LocalCluster of ``workers`` single-threaded processes on 127.0.0.1.

    No dashboard unless ``dashboard`` gives its address (``"127.0.0.1:0"``:
    any free port; it needs bokeh).

    One thread per process: the engine is numpy/VTK code that holds the GIL
    for long stretches, so processes, not threads, run cases side by side.
    """
    import warnings

    from distributed import Client, LocalCluster

    import signal
    import threading

    # The worker processes start now. A Ctrl-C in the terminal reaches the whole process group: the
    # workers are started with SIGINT ignored (Python keeps an inherited SIG_IGN), so only this process
    # hears it and closes the cluster, instead of every worker printing its traceback; and they log
    # nothing short of critical (a case's failure is its row; cancelled tasks and lost heartbeats
    # while the cluster closes are no news to a user).
    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    saved = os.environ.get(_WORKER_LOG)
    os.environ[_WORKER_LOG] = "critical"
    try:
        with warnings.catch_warnings():
            # Without a dashboard the scheduler still serves its health page, on 8787 or, when another
            # cluster has that port, on a random one: a warning that asks nothing of the user.
            warnings.filterwarnings("ignore", message="Port .* is already in use", category=UserWarning)
            cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1, processes=True,
                                   host="127.0.0.1", dashboard_address=dashboard)
    finally:
        if main:
            signal.signal(signal.SIGINT, previous)
        if saved is None:
            os.environ.pop(_WORKER_LOG, None)
        else:
            os.environ[_WORKER_LOG] = saved
    return Client(cluster)


#: The environment variable (dask's config) that sets the workers' log level.
_WORKER_LOG = "DASK_LOGGING__DISTRIBUTED"


def dashboard_link(client) -> str | None:
    """The address of the cluster's dashboard, when its scheduler serves one (None otherwise)."""
    try:
        services = client.scheduler_info().get("services", {})
    except (OSError, AttributeError, KeyError):
        return None
    return client.dashboard_link if "dashboard" in services else None


def run(cases, params: Parameters | dict | None = None, client=None, *, sweep: dict | None = None,
        force: bool = False, auto_guides: int | None = None, case_timeout: float | None = None,
        workers: int | None = None,
        summary: str | Path | None = None, progress: Callable[[int, int, int, float | None], None] | None = None
        ) -> BatchResult:
    """Decompose every case folder (with every point of ``sweep``) on Dask.

    Parameters
    ----------
    cases : iterable of str or Path
        Case folders. Every worker must see them at the same paths (a
        shared filesystem on a cluster).
    params : Parameters or dict, optional
        The parameters (thesis defaults when None).
    client : distributed.Client, optional
        Where to run. None starts a LocalCluster of ``workers`` processes
        for this call and closes it afterwards.
    sweep : dict of str to list, optional
        ``{"SS": [5, 10], "VS": [5]}``: the grid run for every case, each
        grid point written to ``CASE/sweep/SS5_VS5/output.vtk``.
    force : bool
        Redo cases whose output is up to date.
    auto_guides : int, optional
        Decompose cases without guides with this many suggested guides.
    case_timeout : float, optional
        Seconds a case's decomposition may take before it is failed as timed out and the batch goes
        on; by default 20 times its estimated run and at least 120 s; 0: no limit.
    workers : int, optional
        Worker processes of the LocalCluster (default: the number of cores).
    summary : str or Path, optional
        Write the rows as CSV there, and a plot beside it (``.png``).
    progress : callable, optional
        ``progress(done, failed, left, eta_seconds)`` after each finished job.

    Returns
    -------
    BatchResult
        One row per job; a broken case is a ``"failed"`` row with its
        one-line error, never an exception.
    """
    from distributed import as_completed

    if isinstance(params, dict):
        params = Parameters.from_dict(params)
    jobs = make_jobs(cases, params or Parameters(), sweep, force=force, auto_guides=auto_guides,
                     timeout=case_timeout)
    own = client is None
    if own:
        client = local_client(workers)
    started = time.monotonic()
    rows: list[dict | None] = [None] * len(jobs)
    try:
        # pure=False: the same job sent twice (a --force re-run) must run again, not come from memory.
        futures = {client.submit(run_job, job, pure=False): i
                   for i, job in enumerate(jobs)}
        done = failed = worked = 0
        for future in as_completed(futures):
            i = futures[future]
            try:
                row = future.result()
            except Exception as exc:  # noqa: BLE001 - a worker that died (KilledWorker) fails its case only
                row = make_row(jobs[i], "failed", error=f"the worker running this case stopped: {describe_error(exc)}")
            rows[i] = row
            failed += row["status"] == "failed"
            done += row["status"] != "failed"
            worked += row["status"] != "skipped"
            left = len(jobs) - done - failed
            if progress is not None:
                progress(done, failed, left, _eta(started, worked, left))
    finally:
        if own:
            cluster = client.cluster
            client.close()
            cluster.close()
    result = BatchResult(rows=[r for r in rows if r is not None], seconds=time.monotonic() - started)
    if summary is not None:
        from .summary import write_summary

        write_summary(result.rows, summary)
    return result
