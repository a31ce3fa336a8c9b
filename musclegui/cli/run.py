"""The run of ``musclegui-decompose``: :func:`main`, the checks in order, the decomposition, the writes.

The engine (numpy, VTK, pyvista) is imported inside :func:`_run`, after the reading child has been
started (issue 25); everything this module imports at its top is light.
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
import warnings
from pathlib import Path

from .. import collector
from ..status_line import StatusLine
from .args import (EXIT_INPUT, EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE, GRID_STEP_MM, PROG, UsageError,
                   _check_extras, _check_gaps, _check_targets, _parameters, _parse, _parser, _whole)
from .checks import _area_targets, _check_space, _check_tubes, _not_a_project, check_writable
from .outputs import _suggest, _write_extras, _write_suggestions
from .signals import _Signals, _suppress_os_error


class _Progress(StatusLine):
    """One progress line on stderr, rewritten in place on a terminal (in a log, one line per phase)."""

    def __init__(self, stream, enabled: bool):
        super().__init__(stream, enabled, width=60)
        self.phase = None

    def __call__(self, fraction: float, phase: str) -> None:
        if not self.enabled:
            return
        if self.tty or phase != self.phase:
            self.show(f"{PROG}: [{100 * fraction:3.0f}%] {phase}")
        self.phase = phase



def _error(message: str) -> None:
    print(f"{PROG}: error: {' '.join(str(message).split())}", file=sys.stderr)



def _segment_muscle(args):
    """(path, surface) of ``--muscle SEG --segment NAME``, or None without --muscle."""
    if args.muscle is None:
        if args.segment is not None:
            raise UsageError("--segment is used only with --muscle SEG")
        return None
    from ..core.errors import InputError
    from ..core.io.segmentation import load_segmentation

    surfaces = load_segmentation(args.muscle)
    labels = list(surfaces)
    if args.segment is None:
        if len(labels) != 1:
            raise InputError(f"holds {len(labels)} segments ({', '.join(map(str, labels))}): say which is the "
                             "muscle with --segment NAME", args.muscle)
        return args.muscle, surfaces[labels[0]]
    wanted = args.segment
    by_text = {str(k): k for k in labels}
    if wanted not in by_text:
        raise InputError(f"has no segment {wanted!r} (it has {', '.join(map(str, labels))})", args.muscle)
    return args.muscle, surfaces[by_text[wanted]]



def _input_paths(case) -> list[Path]:
    paths = [case.muscle_path, *case.guide_paths]
    for area in case.areas:
        paths += [area.bone_path, area.outline_path, area.area_path]
    return [p for p in paths if p is not None]



def _run(argv, signals: _Signals | None, start: contextlib.ExitStack | None = None) -> int:
    from ..core.io.safe_read import READER

    # The reading child's start (a Python with VTK's readers) overlaps the imports below.
    READER.start()
    # The engine is imported before any memory is measured: the budget's room under `ulimit -v`
    # is what is left after its libraries, as when the engine checks again.
    from ..core.checks import budget
    from ..core.method.pipeline import decompose
    from ..core.errors import Notice
    from ..core.io.atomic import WriteBatch, finish_interrupted_commits, remove_own_temps, remove_stale_temps
    from ..core.analysis.reports import append_times_csv, write_report_json
    from ..core.io.case_folder import cut_area_header, load_case
    from ..core.io.mesh_files import write_fibres, write_polydata
    from ..core.cache import EngineCache
    from ..core.checks.validate import check_case

    if start is not None:
        start.close()  # the imports are done: the collector runs again, over what the run makes

    args = _parse(argv)
    params = _parameters(args)
    folder = Path(args.dir)
    output = args.output if args.output is not None else folder / "output.vtk"
    times = folder / "Times.csv"
    _check_targets(folder, output, args.report, [])
    _check_extras(args, folder, output, [])

    auto = None
    if args.auto_guides is not None:
        auto = _whole("--auto-guides", args.auto_guides), _whole("--guide-segments", args.guide_segments)
        if auto[0] < 2:
            raise UsageError(f"--auto-guides needs at least 2 guides, got {auto[0]}")
    case = load_case(folder, muscle=_segment_muscle(args))
    _check_targets(folder, output, args.report, _input_paths(case))
    _check_extras(args, folder, output, _input_paths(case))
    fe_mesh = None
    if args.mesh is not None:
        from ..core.analysis.fibre_field import check_overlap, load_volume_mesh

        fe_mesh = load_volume_mesh(args.mesh)  # before the run: a bad mesh costs seconds
        check_overlap(fe_mesh, case.muscle, args.mesh)   # a mesh in metres, RAS or shifted: refused, said why
        if args.febio is not None or args.abaqus is not None:
            from ..core.analysis.fe_export import check_elements

            check_elements(fe_mesh, args.mesh)
    if args.directions is not None and fe_mesh is None:
        from ..core.errors import InputError
        from ..core.analysis.fibre_field import MAX_GRID_POINTS, grid_points

        n = grid_points(case.muscle.bounds, args.grid_step or GRID_STEP_MM)
        if n > MAX_GRID_POINTS:
            raise InputError(f"--directions {args.directions}: a grid step of {args.grid_step or GRID_STEP_MM} mm "
                             f"gives {n:,} grid points over the muscle; choose a larger --grid-step")
    if auto is not None:
        # The size check before the suggestion, which alone takes minutes for a thousand guides:
        # a run too large is refused, a slow one announced, before anything slow starts.
        from ..core.parameters import ParameterError

        try:
            early = budget.check(params, auto[0], auto[1] + 1)
        except ParameterError as exc:
            raise ParameterError("--auto-guides", f"{auto[0]}: with it, {exc}") from None
        if early.seconds > budget.SLOW_SECONDS and not args.quiet:
            print(f"{PROG}: warning: --auto-guides {auto[0]}: {budget.slow_message(params, early)}",
                  file=sys.stderr)
        case = _suggest(case, folder, *auto)
    _check_gaps(params, len(case.guides), args.split_gaps)
    # The size of the run, from the parameters and the guides alone: refuse
    # what cannot fit before anything slow happens.
    n_vertices = max((len(g) for g in case.guides), default=0)
    estimate = budget.check(params, len(case.guides), n_vertices)
    # Every output path, before the decomposition: a problem found after it costs the whole run.
    areas_out = _area_targets(folder, case)
    check_writable(output, "-o")
    if args.report is not None:
        check_writable(args.report, "--report")
        _not_a_project(args.report)
    check_writable(times, "", append=True)
    for _, target in areas_out:
        check_writable(target, "")
    if auto is not None:
        for target in case.guide_paths:
            check_writable(target, "--auto-guides")
    if args.directions is not None:
        check_writable(args.directions, "--directions")
    if args.tubes is not None:
        check_writable(args.tubes, "--tubes")
    if args.architecture is not None:
        check_writable(args.architecture, "--architecture")
    if args.plots is not None:
        check_writable(args.plots, "--plots")
    for flag, target in (("--febio", args.febio), ("--abaqus", args.abaqus)):
        if target is not None:
            check_writable(target, flag)
    _check_space(output, estimate.points)
    if args.tubes is not None:
        _check_tubes(args.tubes, estimate.points)
    extras = (args.report, args.directions, args.tubes, args.architecture, args.plots, args.febio, args.abaqus)
    folders = {folder, output.parent} | {q.parent for q in extras if q is not None}
    if signals is not None:
        signals.folders, signals.cleanup = folders, remove_own_temps
    stems = (output.stem, "Times", *(t.stem for _, t in areas_out),
             *(q.stem for q in extras if q is not None))
    for f in folders:
        finish_interrupted_commits(f)  # a run killed mid-commit: its outputs land whole, before any cleaning
        remove_stale_temps(f, stems)
    if auto is not None:
        _write_suggestions(case)  # before the run: worth editing even if this run fails
    # Fail on bad input before the engine starts; decompose() checks again, cheaply.
    cache = EngineCache()
    case.notices.extend(check_case(case, cache, need_guides=params.fibre_method != "harmonic").notices)
    if estimate.seconds > budget.SLOW_SECONDS and not args.quiet and auto is None:
        print(f"{PROG}: warning: {budget.slow_message(params, estimate)}", file=sys.stderr)

    progress = _Progress(sys.stderr, not args.quiet)
    if signals is not None:
        signals.progress = progress
    started = time.perf_counter()
    try:
        result = decompose(case, params, progress=progress, cache=cache)
    finally:
        progress.close()
    space = case.space or "LPS"

    # Write every result file to a temporary first, then add the Times.csv row
    # (taken back if it fails), then rename them all into place: a full disk or
    # a failing --report leaves the folder as it was.
    cached = []
    with WriteBatch() as batch:
        write_fibres(result, output, space=space, batch=batch)
        for i, target in areas_out:
            mesh = result.area_meshes[i] if i < len(result.area_meshes) else None
            if mesh is None or mesh.n_cells == 0:
                continue
            write_polydata(target, mesh, space=space, batch=batch, header=cut_area_header(case.areas[i]))
            cached.append(target.name)
        if args.report is not None:
            write_report_json(args.report, result, case, batch=batch)
        _write_extras(args, result, fe_mesh, space, batch)
        # From the journal on, a kill ends with every new file in place (the next run finishes the
        # renames); the Times.csv row comes after it, so a row never stands for outputs that never landed.
        batch.prepare()
        append_times_csv(times, result.timings)
    for i, area in enumerate(case.areas):
        target = folder / f"{area.side.prefix}a{area.index}.vtk"
        if area.area_path is None and all(t != target for _, t in areas_out):
            # never overwrite: it may be the user's
            result.notices.append(Notice("area-cache-kept", f"{target.name} exists and was not overwritten",
                                         area=i))

    if not args.quiet:
        seen = set()
        for notice in list(case.notices) + list(result.notices):
            if notice not in seen:
                seen.add(notice)
                print(f"{PROG}: warning: {' '.join(str(notice).split())}", file=sys.stderr)
        if result.quality is not None:
            from ..core.checks.quality_rows import short_figures

            short = short_figures(result.quality)
            if short:
                # The figures the GUI's Quality tab flags: a run can end well and still not be trusted.
                print(f"{PROG}: warning: quality figures that fall short: {'; '.join(short)}"
                      f"{'' if args.report is not None else ' (--report has every figure)'}", file=sys.stderr)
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
        Arguments without the program name. Without them (the console
        script, ``python -m musclegui.cli``) main owns the process: it
        installs the Ctrl-C/SIGTERM handlers first thing and ends the
        process with ``os._exit`` after flushing, so that no signal can land
        in interpreter teardown. With them (tests, other programs) it only
        returns the code.

    Returns
    -------
    int
        The exit code: 0 done, 1 bad input, 2 bad usage, 130 interrupted,
        143 terminated.
    """
    signals = _Signals() if argv is None else None
    if argv is None:
        from ..allocator import keep_freed_memory

        keep_freed_memory()  # this process is ours: see musclegui.allocator
    code = _main(sys.argv[1:] if argv is None else argv, signals)
    if signals is None:
        return code
    signals.release()
    with _suppress_os_error():
        sys.stdout.flush()
        sys.stderr.flush()
    os._exit(code)



def _main(argv: list[str], signals: _Signals | None) -> int:
    if "--" not in argv and any(a in ("-h", "--help") for a in argv) or (
            "--" in argv and any(a in ("-h", "--help") for a in argv[:argv.index("--")])):
        _parser().print_help()
        return EXIT_OK
    start = contextlib.ExitStack()
    if signals is not None:
        # A process of our own imports its libraries with the cyclic collector held, until
        # _run has the engine (musclegui.collector).
        start.enter_context(collector.held(freeze=True))
    from ..core.errors import CancelledError, InputError
    from ..core.parameters import ParameterError

    try:
        # numpy's overflow warnings on a damaged file's garbage coordinates say
        # nothing a user can act on; the checks report the file itself.
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            return _run(argv, signals, start)
    except UsageError as exc:
        _error(f"{exc} (see {PROG} --help)")
        return EXIT_USAGE
    except ParameterError as exc:
        # A parameter too large for this case (core.budget) or of the wrong kind.
        _error(exc)
        return EXIT_USAGE
    except InputError as exc:
        _error(exc)
        return EXIT_INPUT
    except MemoryError:
        _error("out of memory; lower IS, SS or VS")
        return EXIT_INPUT
    except ValueError as exc:
        # Bad input the checks did not foresee, raised inside the engine.
        _error(exc)
        return EXIT_INPUT
    except OSError as exc:
        # A file we could not read or write; the message names the user's path, never a temporary.
        _error(f"{exc.filename}: {exc.strerror}" if exc.filename else exc)
        return EXIT_INPUT
    except CancelledError as exc:
        _error(exc)
        return EXIT_INTERRUPTED
    except KeyboardInterrupt:
        # Only in-process (main(argv)): the console script's handler exits before this.
        print(f"{PROG}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        start.close()  # an import that failed: the collector runs again all the same

