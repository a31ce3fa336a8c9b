"""Scaling of musclegui-batch: N copies of the box sample on W workers against N x one case / W.

Usage::

    python benchmarks/batch.py [--copies 20] [--workers 2] [--rounds 2]

For each round, back to back (the machine may be shared, so only numbers
measured together are compared):

1. one case: :func:`musclegui.batch.task.run_job` on a fresh copy of the
   box sample (read, check, decompose, write the fibres and the sidecar:
   exactly a batch task's work), median of 3 in this process and of 4 on
   the cluster's workers one at a time;
2. the batch: ``--copies`` fresh copies through :func:`musclegui.batch.run`
   on a LocalCluster of ``--workers`` single-threaded processes, started and
   warmed up (modules imported) before the clock starts;
3. the scheduler's overhead per case: the batch's wall time x workers
   minus the tasks' own times, over the cases; and the round trip of 200
   empty tasks through the same cluster.

Columns: ``local s`` one case in this process, ``worker s`` one case on a
worker (one task at a time), ``batch s`` the copies' wall time, ``ideal s``
copies x worker s / workers, ``ratio`` batch / ideal (target <= 1.3),
``task s`` mean task time inside the batch, ``ovh/case`` the scheduler's
overhead per case in seconds, ``empty ms`` an empty task's round trip.

``--cluster sessions`` runs the workers as ``dask worker`` processes in
sessions of their own (see :func:`session_cluster`); ``local`` uses a
LocalCluster, whose workers share this session's CPU slice.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from musclegui.batch import local_client, make_jobs  # noqa: E402
from musclegui.batch.task import run_job  # noqa: E402
from musclegui.core.parameters import Parameters  # noqa: E402

BOX = ROOT / "resources" / "samples" / "box"


def copies(dest: Path, n: int, tag: str) -> list[Path]:
    out = []
    for i in range(n):
        target = dest / f"{tag}{i:02d}"
        shutil.copytree(BOX, target)
        out.append(target)
    return out


def timed_job(job):
    """run_job with its wall time on the worker (load and write included)."""
    t = time.perf_counter()
    row = run_job(job)
    row["task_seconds"] = time.perf_counter() - t
    return row


def one_case(dest: Path, tag: str, repeat: int = 3) -> float:
    times = []
    for k, case in enumerate(copies(dest, repeat, tag)):
        row = timed_job(make_jobs([case], Parameters())[0])
        assert row["status"] == "done", row["error"]
        times.append(row["task_seconds"])
    return statistics.median(times)


def noop(x):
    return x


def free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def session_cluster(workers: int):
    """``dask scheduler`` and ``workers`` ``dask worker`` processes, each in its own session.

    On Linux with autogroup scheduling (``/proc/sys/kernel/sched_autogroup_enabled``)
    the CPU is shared fairly between sessions, not processes: workers that
    share one session (a LocalCluster's) share one session's slice on a
    loaded machine, while workers in sessions of their own compete like
    separate cores. Returns the address and the processes to stop.
    """
    import os
    import subprocess

    dask = Path(sys.executable).with_name("dask")
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    quiet = dict(stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env, start_new_session=True)
    procs = [subprocess.Popen([str(dask), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], **quiet)]
    procs += [subprocess.Popen([str(dask), "worker", address, "--nthreads", "1", "--no-dashboard", "--no-nanny",
                                "--host", "127.0.0.1"], **quiet) for _ in range(workers)]
    return address, procs


def stop(procs) -> None:
    import os
    import signal
    import subprocess

    for p in reversed(procs):
        if p.poll() is None:
            os.kill(p.pid, signal.SIGTERM)
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.kill(p.pid, signal.SIGKILL)
                p.wait()


def measure(client, tmp: Path, args, name: str) -> None:
    # Warm up: every worker imports the engine once (a cost paid once per worker, not per case).
    client.gather([client.submit(timed_job, job, pure=False)
                   for job in make_jobs(copies(tmp, 2 * args.workers, f"{name}warm"), Parameters())])
    for r in range(args.rounds):
        local = one_case(tmp, f"{name}{r}l")
        # One case at a time on the cluster's workers: the one-case time of a worker.
        seq = [client.submit(timed_job, job, pure=False).result()["task_seconds"]
               for job in make_jobs(copies(tmp, 4, f"{name}{r}s"), Parameters())]
        t1 = statistics.median(seq)
        jobs = make_jobs(copies(tmp, args.copies, f"{name}{r}b"), Parameters())
        t = time.perf_counter()
        rows = client.gather([client.submit(timed_job, job, pure=False) for job in jobs])
        wall = time.perf_counter() - t
        assert all(row["status"] == "done" for row in rows), [row["error"] for row in rows]
        ideal = args.copies * t1 / args.workers
        task = statistics.mean(row["task_seconds"] for row in rows)
        overhead = (wall * args.workers - sum(row["task_seconds"] for row in rows)) / args.copies
        t = time.perf_counter()
        client.gather([client.submit(noop, i, pure=False) for i in range(200)])
        empty = (time.perf_counter() - t) / 200 * 1000
        print(f"{name:>8} {r:>2} {local:>9.2f} {t1:>9.2f} {wall:>8.2f} {ideal:>8.2f} {wall / ideal:>6.2f} "
              f"{task:>7.2f} {overhead:>10.3f} {empty:>9.2f}", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--copies", type=int, default=20)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--cluster", choices=("local", "sessions", "both"), default="both",
                    help="a LocalCluster, dask worker processes in sessions of their own, or both in turn")
    args = ap.parse_args()
    from distributed import Client

    print(f"{'cluster':>8} {'r':>2} {'local s':>9} {'worker s':>9} {'batch s':>8} {'ideal s':>8} {'ratio':>6} "
          f"{'task s':>7} {'ovh/case':>10} {'empty ms':>9}")
    with tempfile.TemporaryDirectory(prefix="musclegui-batch-bench-") as tmp:
        tmp = Path(tmp)
        if args.cluster in ("local", "both"):
            client = local_client(args.workers)
            try:
                measure(client, tmp, args, "local")
            finally:
                cluster = client.cluster
                client.close()
                cluster.close()
        if args.cluster in ("sessions", "both"):
            address, procs = session_cluster(args.workers)
            try:
                with Client(address, timeout="60s") as client:
                    client.wait_for_workers(args.workers, timeout=120)
                    measure(client, tmp, args, "sessions")
            finally:
                stop(procs)


if __name__ == "__main__":
    main()
