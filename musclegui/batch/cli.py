"""``musclegui-batch CASE_DIR... [IS SS VS [PT]] [options]``: many cases, or a parameter sweep, on Dask.

Exit codes: 0 every case done (or up to date), 1 a case failed (its row in
the summary says why), 2 bad usage, 130 interrupted.
"""

from __future__ import annotations

import math
import re
import sys
from contextlib import contextmanager
from pathlib import Path

from ..cli.args import UsageError, usage_parser

PROG = "musclegui-batch"
EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED, EXIT_TERMINATED = 0, 1, 2, 130, 143
_NUMBER = re.compile(r"^[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?$")


def _parser():
    from ..core.parameters import METHODS

    p = usage_parser(
        prog=PROG,
        usage="%(prog)s CASE_DIR... [IS SS VS [PT]] [--params FILE.json] [--sweep NAME=V,V... ...] "
              "[--workers N | --scheduler ADDRESS] [--summary OUT.csv] [--force] [--auto-guides N] [-q]",
        description="Decompose every case folder on Dask: a LocalCluster of processes on this machine, or a "
                    "running distributed scheduler. Each case writes CASE/output.vtk (a sweep: "
                    "CASE/sweep/SS5_VS10/output.vtk) and output.batch.json (its parameters and a hash of its "
                    "inputs); a case whose output is up to date is skipped. A broken case is a failed row, the "
                    "others go on.",
        epilog="IS SS VS [PT] as in musclegui-decompose (a case folder whose name is a number: write ./5). "
               "Exit codes: 0 all done, 1 some case failed, 2 bad usage, 130 interrupted.")
    p.add_argument("items", metavar="CASE_DIR", nargs="*", help="case folders, then optionally IS SS VS [PT]")
    p.add_argument("--params", metavar="FILE.json", type=Path, help="parameters as JSON (Parameters fields, or "
                   "a --report file's \"parameters\"); instead of IS SS VS")
    p.add_argument("--method", choices=METHODS, help="spline used everywhere (default catmull-rom)")
    p.add_argument("--seed", type=int, help="random seed (default 0)")
    p.add_argument("--sweep", metavar="NAME=V,V...", nargs="+", default=[], help="run the grid of these values "
                   "for every case, e.g. SS=5,10,20 VS=5,10 (IS, SS, VS, PT or any parameter name)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="N", help="worker processes of the local cluster "
                       "(default: the number of cores)")
    where.add_argument("--scheduler", metavar="ADDRESS", help="use a running scheduler, e.g. tcp://host:8786")
    p.add_argument("--dashboard", action="store_true", help="serve the local cluster's Dask dashboard on a free "
                   "port of 127.0.0.1 and print its address (needs bokeh); a --scheduler's own dashboard is "
                   "printed when it has one")
    p.add_argument("--summary", metavar="OUT.csv", type=Path, help="one row per case and parameter set, and a "
                   "plot of the figures beside it (OUT.png)")
    p.add_argument("--force", action="store_true", help="redo cases whose output is up to date")
    p.add_argument("--auto-guides", metavar="N", type=int, help="decompose a case without guides with N "
                   "suggested guides")
    p.add_argument("--case-timeout", metavar="SECONDS", type=float, help="fail a case whose decomposition runs "
                   "longer, and go on (default: 20 times the case's estimated run, at least 120 s; 0: no limit)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress line or summary line")
    return p


def _split_items(args) -> tuple[list[str], list[str]]:
    """Case folders, and the trailing numbers IS SS VS [PT]; a ``--sweep`` item without ``=`` is a folder."""
    items = list(args.items)
    sweep = []
    for s in args.sweep:
        (sweep if "=" in s else items).append(s)
    args.sweep = sweep
    numbers = []
    while items and _NUMBER.match(items[-1]) and len(numbers) < 4:
        numbers.insert(0, items.pop())
    return items, numbers


def _parameters(args, numbers: list[str]):
    from types import SimpleNamespace

    from ..cli import args as single
    from ..core.parameters import ParameterError
    from .jobs import parameters_from_json

    if args.params is not None and numbers:
        raise UsageError("give --params FILE.json or IS SS VS, not both")
    if args.params is not None:
        from ..core.errors import InputError
        from ..core.io.guarded import read_json

        try:
            data = read_json(args.params, "--params")
        except OSError as exc:
            raise UsageError(f"--params {args.params}: {exc.strerror or exc}") from None
        except InputError as exc:
            raise UsageError(str(exc)) from None
        try:
            params = parameters_from_json(data)
        except ParameterError as exc:
            raise UsageError(f"--params {args.params}: {exc}") from None
    else:
        # The thesis command line's own rules and messages for IS SS VS [PT].
        ns = SimpleNamespace(numbers=numbers, method="catmull-rom", seed=0, no_offset=False, no_flip=False,
                             force_flip=False, split_gaps=None, thesis_runs=False, shares="auto")
        params = single._parameters(ns)
    changes = {k: v for k, v in (("method", args.method), ("seed", args.seed)) if v is not None}
    try:
        return params.replace(**changes) if changes else params
    except ParameterError as exc:
        raise UsageError(str(exc)) from None


def _run(argv: list[str]) -> int:
    from ..core.parameters import ParameterError
    from .jobs import grid_points, parse_sweep

    args = _parser().parse_intermixed_args(argv)
    cases, numbers = _split_items(args)
    if not cases:
        raise UsageError("give at least one CASE_DIR")
    if args.case_timeout is not None and not (math.isfinite(args.case_timeout) and args.case_timeout >= 0):
        raise UsageError(f"--case-timeout must be a number of seconds >= 0 (0: no limit), got {args.case_timeout}")
    params = _parameters(args, numbers)
    try:
        grid = parse_sweep(args.sweep)
        grid_points(params, grid)  # every grid point's values checked before anything starts
    except ParameterError as exc:
        raise UsageError(f"--sweep: {exc}") from None
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers must be a whole number >= 1, got {args.workers}")
    if args.auto_guides is not None and args.auto_guides < 2:
        raise UsageError(f"--auto-guides needs at least 2 guides, got {args.auto_guides}")
    if args.summary is not None:
        if args.summary.is_dir() or args.summary.suffix.lower() != ".csv":
            raise UsageError(f"--summary {args.summary}: give a file name ending in .csv")
        from ..cli.checks import check_writable
        from ..core.errors import InputError

        try:
            # Checked now: finding it unwritable after the whole batch would cost the summary.
            check_writable(args.summary, "--summary")
            check_writable(args.summary.with_suffix(".png"), "--summary")
        except InputError as exc:
            raise UsageError(str(exc)) from None

    import logging

    # distributed logs routine events as warnings (a worker process killed when the local
    # cluster closes after VTK's slow teardown); a case's problems are its row, not a log line.
    with _distributed_logs(logging.ERROR):
        return _execute(args, cases, params, grid)


@contextmanager
def _distributed_logs(level: int):
    """distributed's log at ``level`` inside the block; as it was after (main(argv) may run inside another program)."""
    import logging

    log = logging.getLogger("distributed")
    before = log.level
    log.setLevel(level)
    try:
        yield
    finally:
        log.setLevel(before)


def _execute(args, cases, params, grid) -> int:
    from .jobs import sweep_label
    from .runner import Progress, dashboard_link, local_client, run

    if args.scheduler is not None:
        from distributed import Client

        try:
            client = Client(args.scheduler, timeout="10s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise UsageError(f"--scheduler {args.scheduler}: cannot connect ({' '.join(str(exc).split())})") \
                from None
    else:
        if args.dashboard:
            import importlib.util

            if importlib.util.find_spec("bokeh") is None:
                raise UsageError("--dashboard needs the bokeh package (pip install 'bokeh>=3.1')")
        client = local_client(args.workers, dashboard="127.0.0.1:0" if args.dashboard else None)
    # The local cluster without --dashboard serves only a health page under that name.
    link = dashboard_link(client) if args.dashboard or args.scheduler is not None else None
    if link is not None and not args.quiet:
        print(f"{PROG}: dashboard at {link}", file=sys.stderr)
    progress = Progress(sys.stderr, enabled=not args.quiet)
    try:
        result = run(cases, params, client, sweep=grid, force=args.force, auto_guides=args.auto_guides,
                     case_timeout=args.case_timeout,
                     summary=args.summary, progress=progress)
    finally:
        progress.close()
        cluster = None if args.scheduler is not None else client.cluster
        # Closing after a Ctrl-C cuts connections mid-message: distributed logs each as an error, with a
        # traceback. The batch's own errors are its rows; nothing of the closing is news.
        import logging

        with _distributed_logs(logging.CRITICAL):
            client.close()
            if cluster is not None:
                cluster.close()
    for row in result.failed:
        tag = sweep_label(row["swept"])
        print(f"{PROG}: failed: {row['case']}{f' [{tag}]' if tag else ''}: {row['error']}", file=sys.stderr)
    if not args.quiet:
        n = {s: sum(r["status"] == s for r in result.rows) for s in ("done", "skipped", "failed")}
        print(f"{n['done']} done, {n['skipped']} up to date, {n['failed']} failed in {result.seconds:.1f} s"
              + (f"; summary in {args.summary}" if args.summary is not None else ""))
    return EXIT_OK if result.ok else EXIT_FAILED


class _Terminated(BaseException):
    """SIGTERM, raised where the batch is, so that its cluster is closed on the way out.

    A BaseException, as KeyboardInterrupt is: the runner fails a case on any ``Exception`` that
    waiting for it raises, and a SIGTERM that came during that wait must not become the case's row.
    """


def _terminate(number, frame):
    raise _Terminated()


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code (the console script exits with it).

    Ctrl-C and SIGTERM unwind through the run as exceptions (not the console script's immediate
    exit, musclegui._start): the cluster is closed on the way out, so its workers stop and no
    semaphore is left for Python's resource tracker to warn about. The handlers before are put back.
    """
    import signal
    import threading

    argv = sys.argv[1:] if argv is None else argv
    if any(a in ("-h", "--help") for a in argv):
        _parser().print_help()
        return EXIT_OK
    owned = threading.current_thread() is threading.main_thread()
    before = {n: signal.getsignal(n) for n in (signal.SIGINT, signal.SIGTERM)} if owned else {}
    if owned:
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, _terminate)
    try:
        return _main(argv)
    finally:
        for number, handler in before.items():
            signal.signal(number, handler)


def _main(argv: list[str]) -> int:
    try:
        return _run(argv)
    except UsageError as exc:
        print(f"{PROG}: error: {' '.join(str(exc).split())} (see {PROG} --help)", file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:
        # The summary could not be written (the cases' own files fail as rows).
        print(f"{PROG}: error: {exc.filename}: {exc.strerror}" if exc.filename else f"{PROG}: error: {exc}",
              file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except _Terminated:
        print(f"{PROG}: terminated", file=sys.stderr)
        return EXIT_TERMINATED


if __name__ == "__main__":
    sys.exit(main())
