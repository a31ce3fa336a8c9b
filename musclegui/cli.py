"""``musclegui-decompose DIR [IS SS VS [PT]]``: the thesis's command line.

It reads the case folder DIR, decomposes the muscle and writes
``DIR/output.vtk`` (or ``-o PATH``), appends a row to ``DIR/Times.csv`` and
caches the areas it cut as ``aa#.vtk``/``ba#.vtk`` for the next run. It
never overwrites an input file.

Exit codes: 0 success, 1 bad input (one line naming the file), 2 bad usage,
130 interrupted.
"""

from __future__ import annotations

import argparse
import math
import sys
import warnings
import time
from pathlib import Path

PROG = "musclegui-decompose"
EXIT_OK, EXIT_INPUT, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130


class UsageError(Exception):
    """A wrong command line (exit code 2)."""


class _Parser(argparse.ArgumentParser):
    # argparse prints the usage and exits; we want one line and a return code.
    def error(self, message):
        raise UsageError(message)


def _parser() -> argparse.ArgumentParser:
    from .core.parameters import METHODS

    p = _Parser(
        prog=PROG,
        usage="%(prog)s DIR [IS SS VS [PT]] [--method M] [--seed N] [--no-offset] [--no-flip] [--force-flip] "
              "[--split-gaps G[,G...]] [-o PATH] [--report PATH.json] [-q]",
        description="Decompose a muscle surface into volume-filling fibres (Cholt 2013). DIR is a case folder "
                    "holding m0.vtk (muscle), f0.vtk, f1.vtk, ... (guide fibres), ab#/ao#.vtk and bb#/bo#.vtk "
                    "(bones and outlines of the START and END attachment areas) and optionally aa#/ba#.vtk "
                    "(areas cut by an earlier run).",
        epilog="IS, SS, VS: interpolation, surface and volume subdivision (whole numbers >= 1; defaults 10 5 5). "
               "PT: pennation threshold in radians, in (0, pi] (default 4*pi/9). Exit codes: 0 done, "
               "1 bad input, 2 bad usage, 130 interrupted.")
    p.add_argument("dir", metavar="DIR", help="case folder")
    p.add_argument("numbers", metavar="IS SS VS [PT]", nargs="*", default=[],
                   help="interpolation, surface and volume subdivision, and the pennation threshold")
    p.add_argument("--method", choices=METHODS, default="catmull-rom", help="spline used everywhere "
                   "(default catmull-rom)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0); the same seed gives the "
                   "same fibres")
    p.add_argument("--no-offset", action="store_true", help="do not shift inner-layer fibres at random")
    p.add_argument("--split-gaps", metavar="G[,G...]", help="look for splits between heads only in these "
                   "guide gaps (gap g lies between f<g>.vtk and f<g+1>.vtk); default: every gap")
    p.add_argument("--no-flip", action="store_true", help="do not test and flip the normals' direction")
    p.add_argument("--force-flip", action="store_true", help="always flip the normals")
    p.add_argument("-o", "--output", metavar="PATH", type=Path, help="fibre file, .vtk (legacy 4.2) or .vtp "
                   "(default DIR/output.vtk)")
    p.add_argument("--report", metavar="PATH.json", type=Path, help="also write counts, parameters, warnings "
                   "and timings as JSON")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress, warnings or summary")
    return p


def _whole(name: str, text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise UsageError(f"{name} must be a whole number >= 1, got {text!r}") from None
    if value < 1:
        raise UsageError(f"{name} must be a whole number >= 1, got {value}")
    return value


def _parameters(args):
    from .core.parameters import Parameters

    values = {}
    n = len(args.numbers)
    if n not in (0, 3, 4):
        raise UsageError(f"give IS SS VS (and optionally PT) together, or none of them; got {n} number"
                         f"{'s' if n != 1 else ''} after DIR")
    if n >= 3:
        values["interpolation_subdivision"] = _whole("IS", args.numbers[0])
        values["surface_subdivision"] = _whole("SS", args.numbers[1])
        values["volume_subdivision"] = _whole("VS", args.numbers[2])
    if n == 4:
        text = args.numbers[3]
        try:
            pt = float(text)
        except ValueError:
            raise UsageError(f"PT must be an angle in radians in (0, pi], got {text!r}") from None
        if not (0 < pt <= math.pi):
            raise UsageError(f"PT must be an angle in radians in (0, pi] (pi = {math.pi:.6f}), got {text}")
        values["pennation_threshold"] = pt
    if args.no_flip and args.force_flip:
        raise UsageError("--no-flip and --force-flip contradict each other")
    gaps = None
    if args.split_gaps is not None:
        try:
            gaps = tuple(int(g) for g in args.split_gaps.split(",") if g.strip())
        except ValueError:
            raise UsageError(f"--split-gaps takes guide-gap numbers such as 2 or 1,3; got {args.split_gaps!r}") from None
    try:
        return Parameters(method=args.method, seed=args.seed, offset_fibers=not args.no_offset,
                          flip_normals=not args.no_flip, force_flip_normals=args.force_flip,
                          split_gaps=gaps, **values)
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def _same(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve()
    except OSError:
        return False


def _check_targets(folder: Path, output: Path, report: Path | None, inputs: list[Path]) -> None:
    """Refuse to write over an input file, or two outputs onto one file."""
    from .core.io import is_layout_name

    times = folder / "Times.csv"
    for what, target in (("-o", output), ("--report", report)):
        if target is None:
            continue
        if any(_same(target, q) for q in inputs) or (_same(target.parent, folder) and is_layout_name(target)):
            raise UsageError(f"{what} {target}: that is an input file of the case; it is never overwritten")
        if _same(target, times):
            raise UsageError(f"{what} {target}: that is the run's Times.csv")
        if target.exists() and target.is_dir():
            raise UsageError(f"{what} {target}: that is a folder")
    if report is not None and _same(output, report):
        raise UsageError("-o and --report name the same file")
    if output.suffix.lower() not in (".vtk", ".vtp"):
        raise UsageError(f"-o {output}: the fibre file must end in .vtk or .vtp")


class _Progress:
    """One progress line on stderr, rewritten in place on a terminal."""

    def __init__(self, stream, enabled: bool):
        self.stream = stream
        self.enabled = enabled
        self.tty = enabled and hasattr(stream, "isatty") and stream.isatty()
        self.phase = None
        self.open = False

    def __call__(self, fraction: float, phase: str) -> None:
        if not self.enabled:
            return
        text = f"{PROG}: [{100 * fraction:3.0f}%] {phase}"
        if self.tty:
            self.stream.write("\r" + text.ljust(60))
            self.open = True
        elif phase != self.phase:
            self.stream.write(text + "\n")
        self.phase = phase
        self.stream.flush()

    def close(self) -> None:
        if self.open:
            self.stream.write("\n")
            self.stream.flush()
            self.open = False


def _error(message: str) -> None:
    print(f"{PROG}: error: {' '.join(str(message).split())}", file=sys.stderr)


def _input_paths(case) -> list[Path]:
    paths = [case.muscle_path, *case.guide_paths]
    for area in case.areas:
        paths += [area.bone_path, area.outline_path, area.area_path]
    return [p for p in paths if p is not None]


def _run(argv) -> int:
    from .core.errors import Notice
    from .core.io import append_times_csv, load_case, write_fibres, write_polydata, write_report_json
    from .core.cache import EngineCache
    from .core.validate import check_case

    args = _parser().parse_intermixed_args(argv)
    params = _parameters(args)
    folder = Path(args.dir)
    output = args.output if args.output is not None else folder / "output.vtk"
    _check_targets(folder, output, args.report, [])

    case = load_case(folder)
    _check_targets(folder, output, args.report, _input_paths(case))
    # Fail on bad input before the engine starts; decompose() checks again, from the same cache.
    cache = EngineCache()
    case.notices.extend(check_case(case, cache).notices)

    from .core.pipeline import decompose

    progress = _Progress(sys.stderr, not args.quiet)
    started = time.perf_counter()
    try:
        result = decompose(case, params, progress=progress, cache=cache)
    finally:
        progress.close()
    space = case.space or "LPS"
    write_fibres(result, output, space=space)
    append_times_csv(folder / "Times.csv", result.timings)

    cached = []
    for i, area in enumerate(case.areas):
        mesh = result.area_meshes[i] if i < len(result.area_meshes) else None
        if area.area_path is not None or mesh is None or mesh.n_cells == 0:
            continue
        target = folder / f"{area.side.prefix}a{area.index}.vtk"
        if target.exists():  # never overwrite: it may be the user's
            result.notices.append(Notice("area-cache-kept", f"{target.name} exists and was not overwritten",
                                         area=i))
            continue
        write_polydata(target, mesh, space=space)
        cached.append(target.name)
    if args.report is not None:
        write_report_json(args.report, result, case)

    if not args.quiet:
        seen = set()
        for notice in list(case.notices) + list(result.notices):
            if notice not in seen:
                seen.add(notice)
                print(f"{PROG}: warning: {' '.join(str(notice).split())}", file=sys.stderr)
        elapsed = time.perf_counter() - started
        line = f"{result.n_fibres} fibres written to {output} in {elapsed:.2f} s"
        if cached:
            line += f"; cut areas cached as {', '.join(cached)}"
        print(line)
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    """Run the command line.

    Parameters
    ----------
    argv : list of str, optional
        Arguments without the program name; defaults to ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit code: 0 done, 1 bad input, 2 bad usage, 130 interrupted.
    """
    if argv is None:
        argv = sys.argv[1:]
    if any(a in ("-h", "--help") for a in argv):
        _parser().print_help()
        return EXIT_OK
    from .core.errors import CancelledError, InputError

    try:
        # numpy's overflow warnings on a damaged file's garbage coordinates say
        # nothing a user can act on; the checks report the file itself.
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            return _run(argv)
    except UsageError as exc:
        _error(f"{exc} (see {PROG} --help)")
        return EXIT_USAGE
    except InputError as exc:
        _error(exc)
        return EXIT_INPUT
    except ValueError as exc:
        # Bad input the checks did not foresee, raised inside the engine.
        _error(exc)
        return EXIT_INPUT
    except OSError as exc:
        # A file we could not read or write.
        _error(f"{exc.filename}: {exc.strerror}" if exc.filename else exc)
        return EXIT_INPUT
    except CancelledError as exc:
        _error(exc)
        return EXIT_INTERRUPTED
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    raise SystemExit(main())
