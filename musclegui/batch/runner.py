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


class Progress(StatusLine):
    """Cases done, failed and left with an ETA, as one line on ``stream`` (rewritten in place on a terminal)."""

    def __init__(self, stream=None, enabled: bool = True, every: float = 5.0):
        super().__init__(sys.stderr if stream is None else stream, enabled, width=72)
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
        self.show(f"{PROG}: {done} done, {failed} failed, {left} left, ETA {when}")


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


def local_client(workers: int | None = None):
    """A client of a new LocalCluster of ``workers`` single-threaded processes on 127.0.0.1, no dashboard.

    One thread per process: the engine is numpy/VTK code that holds the GIL
    for long stretches, so processes, not threads, run cases side by side.
    """
    import warnings

    from distributed import Client, LocalCluster

    with warnings.catch_warnings():
        # Without a dashboard the scheduler still serves its health page, on 8787 or, when another
        # cluster has that port, on a random one: a warning that asks nothing of the user.
        warnings.filterwarnings("ignore", message="Port .* is already in use", category=UserWarning)
        cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address=None)
    return Client(cluster)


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
