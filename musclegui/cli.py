"""``musclegui-decompose DIR [IS SS VS [PT]]``: the thesis's command line.

It reads the case folder DIR, decomposes the muscle and writes
``DIR/output.vtk`` (or ``-o PATH``), appends a row to ``DIR/Times.csv`` and
caches the areas it cut as ``aa#.vtk``/``ba#.vtk`` for the next run. It
never overwrites an input file.

``--directions`` writes the fibre direction field for FE models (a ``.vti``
grid, or the cells of ``--mesh IN.vtu``) and ``--tubes`` the fibres as closed
tubes; both are checked before the run and written with the fibres.

Exit codes: 0 success, 1 bad input (one line naming the file), 2 bad usage,
130 interrupted (Ctrl-C), 143 terminated (SIGTERM).

Every output path (``-o``, ``--report``, Times.csv, the area caches) is
checked before the decomposition starts, and the result files are written to
temporaries and renamed into place together only when all of them were
written, so a failure leaves no half-done run. A symbolic link at any output
path is refused: it may point at an input.
"""

from __future__ import annotations

import math
import os
import signal
import sys
import time
import warnings
from pathlib import Path

from .status_line import StatusLine

PROG = "musclegui-decompose"
EXIT_OK, EXIT_INPUT, EXIT_USAGE, EXIT_INTERRUPTED, EXIT_TERMINATED = 0, 1, 2, 130, 143
#: Bytes per output point in a fibre file (float64 coordinates and the cell
#: arrays; measured 24.4 B on the samples), for the free-space check.
_FILE_BYTES_PER_POINT = 26


class UsageError(Exception):
    """A wrong command line (exit code 2)."""


def usage_parser(**kwargs):
    """An ``argparse.ArgumentParser(**kwargs)`` that raises :class:`UsageError` instead of exiting.

    argparse prints the usage and exits; the command lines want one line and
    a return code.
    """
    # argparse is imported here, not at the top: until main() has installed
    # its signal handlers, a Ctrl-C gives Python's own traceback, so the
    # module must import in as few milliseconds as possible.
    import argparse

    class _Parser(argparse.ArgumentParser):
        def error(self, message):
            raise UsageError(message)

    return _Parser(**kwargs)


def _parser():
    from .core.parameters import FIBRE_METHODS, HARMONIC_BOUNDARIES, METHODS

    p = usage_parser(
        prog=PROG,
        usage="%(prog)s DIR [IS SS VS [PT]] [--method M] [--fibres thesis|harmonic [--boundary flux|potential]] "
              "[--muscle SEG [--segment NAME]] [--seed N] [--no-offset] [--no-flip] [--force-flip] "
              "[--split-gaps G[,G...]] [--auto-guides N [--guide-segments K]] [-o PATH] [--report PATH.json] "
              "[--directions OUT.vti|OUT.vtu [--grid-step MM] [--mesh IN.vtu]] [--tubes OUT.stl|.obj|.ply "
              "[--tube-radius MM]] [--febio OUT.feb [--febio-mat-axis]] [--abaqus OUT.inp] [--architecture OUT.csv] "
              "[--plots OUT.png] [-q]",
        description="Decompose a muscle surface into volume-filling fibres (Cholt 2013). DIR is a case folder "
                    "holding m0.vtk (muscle), f0.vtk, f1.vtk, ... (guide fibres), ab#/ao#.vtk and bb#/bo#.vtk "
                    "(bones and outlines of the START and END attachment areas) and optionally aa#/ba#.vtk "
                    "(areas cut by an earlier run). Guides and outlines may be 3D Slicer markups "
                    "(f#.mrk.json, ao#/bo#.mrk.json). Input is LPS unless tagged SPACE=RAS; output is LPS.",
        epilog="IS, SS, VS: interpolation, surface and volume subdivision (whole numbers >= 1; defaults 10 5 5). "
               "PT: pennation threshold in radians, in (0, pi] (default 4*pi/9). Exit codes: 0 done, "
               "1 bad input, 2 bad usage, 130 interrupted.")
    p.add_argument("dir", metavar="DIR", nargs="?", help="case folder (after -- when it starts with -)")
    p.add_argument("numbers", metavar="IS SS VS [PT]", nargs="*", default=[],
                   help="interpolation, surface and volume subdivision, and the pennation threshold")
    p.add_argument("--method", choices=METHODS, default="catmull-rom", help="spline used everywhere "
                   "(default catmull-rom)")
    p.add_argument("--fibres", choices=FIBRE_METHODS, default="thesis", help="how the fibres are made: thesis "
                   "(default: along the guides) or harmonic (streamlines of a potential flow from the START to "
                   "the END areas; no guides needed, areas may be aponeuroses on or inside the muscle)")
    p.add_argument("--boundary", choices=HARMONIC_BOUNDARIES, default="flux", help="the harmonic field's condition "
                   "at the areas: flux (default; fascicles may meet an aponeurosis at a slant) or potential "
                   "(START at 1, END at 0; fascicles meet the areas at right angles)")
    p.add_argument("--muscle", metavar="SEG", type=Path, help="take the muscle from a label map (.seg.nrrd, "
                   ".nrrd, .nii, .nii.gz) instead of DIR/m0.vtk; --segment names the segment")
    p.add_argument("--segment", metavar="NAME", help="the segment of --muscle that is the muscle: its name in a "
                   ".seg.nrrd, or its label value")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0); the same seed gives the "
                   "same fibres")
    p.add_argument("--no-offset", action="store_true", help="do not shift inner-layer fibres at random")
    p.add_argument("--split-gaps", metavar="G[,G...]", help="look for splits between heads only in these "
                   "guide gaps (gap g lies between f<g>.vtk and f<g+1>.vtk); default: every gap")
    p.add_argument("--auto-guides", metavar="N", help="decompose with N suggested guide fibres instead of "
                   "f#.vtk (which may be missing); the suggestions are written to DIR/suggested/f#.vtk")
    p.add_argument("--guide-segments", metavar="K", default="10", help="segments of each suggested guide "
                   "(default 10)")
    p.add_argument("--no-flip", action="store_true", help="do not test and flip the normals' direction")
    p.add_argument("--thesis-runs", action="store_true", help="join fibres to their bones by the thesis's "
                   "straight, smoothed runs (no routing inside the muscle, no tendon runs)")
    p.add_argument("--shares", choices=("auto", "area", "free"), default="auto", help="how a side with several "
                   "areas shares its fibres: auto (by surface, or case.json's shares, unless the run splits "
                   "into heads; default), area (always), free (the thesis's matching)")
    p.add_argument("--force-flip", action="store_true", help="always flip the normals")
    p.add_argument("-o", "--output", metavar="PATH", type=Path, help="fibre file, .vtk (legacy 4.2) or .vtp "
                   "(default DIR/output.vtk)")
    p.add_argument("--report", metavar="PATH.json", type=Path, help="also write counts, parameters, warnings "
                   "and timings as JSON")
    p.add_argument("--directions", metavar="OUT", type=Path, help="also write the fibre direction field for FE "
                   "models: .vti (a grid over the muscle with fibre_direction and inside arrays) or .vtu (the "
                   "cells of --mesh with a fibre_direction cell array)")
    p.add_argument("--grid-step", metavar="MM", type=float, help="grid spacing of a .vti --directions in mm "
                   "(default 1)")
    p.add_argument("--mesh", metavar="IN.vtu", type=Path, help="volume mesh (.vtu, a legacy .vtk grid, Gmsh .msh or "
                   "Abaqus .inp; the last two need meshio) whose cells a .vtu "
                   "--directions gets")
    p.add_argument("--febio", metavar="OUT.feb", type=Path, help="also write a FEBio 4 model of --mesh with each "
                   "element's fibre direction (ElementData fiber), its distance to the nearest fibre and an "
                   "extrapolated flag")
    p.add_argument("--febio-mat-axis", action="store_true", help="also write the material axes (fibre and a "
                   "direction across it) in the --febio file")
    p.add_argument("--abaqus", metavar="OUT.inp", type=Path, help="also write an Abaqus input file of --mesh whose "
                   "orientation has each element's fibre as its first axis (*DISTRIBUTION, *ORIENTATION)")
    p.add_argument("--tubes", metavar="OUT", type=Path, help="also write the fibres as closed tubes, .stl, .obj "
                   "or .ply")
    p.add_argument("--tube-radius", metavar="MM", type=float, help="tube radius in mm (default 0.25)")
    p.add_argument("--architecture", metavar="OUT.csv", type=Path, help="also write each fibre's fascicle length, "
                   "tendon length, pennation and curvature as CSV (the muscle's volume and PCSA are in --report)")
    p.add_argument("--plots", metavar="OUT.png", type=Path, help="also draw the histograms of fascicle length and "
                   "pennation, with the muscle's volume and PCSA, as a PNG (needs matplotlib)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress, warnings or summary")
    return p


def _parse(argv: list[str]):
    """Parse the command line; everything after ``--`` is DIR and the numbers.

    argparse's intermixed parsing (options between the numbers) does not
    honour ``--``, so the tail after it is taken as positionals here.
    """
    head, tail = argv, []
    if "--" in argv:
        i = argv.index("--")
        head, tail = argv[:i], argv[i + 1:]
    args = _parser().parse_intermixed_args(head)
    positionals = ([args.dir] if args.dir is not None else []) + list(args.numbers) + tail
    if not positionals:
        raise UsageError("the following arguments are required: DIR")
    args.dir, args.numbers = positionals[0], positionals[1:]
    return args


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
        items = [g.strip() for g in args.split_gaps.split(",")]
        # An empty item ("1,,3" or ",,,") is a typo, not "no gaps".
        if not all(item.isdigit() for item in items):
            raise UsageError(f"--split-gaps takes guide-gap numbers such as 2 or 1,3; got {args.split_gaps!r}")
        gaps = tuple(int(g) for g in items)
    try:
        return Parameters(method=args.method, seed=args.seed, offset_fibers=not args.no_offset,
                          flip_normals=not args.no_flip, force_flip_normals=args.force_flip,
                          split_gaps=gaps, tendon_runs=not args.thesis_runs, area_shares=args.shares,
                          fibre_method=getattr(args, "fibres", "thesis"),
                          harmonic_boundary=getattr(args, "boundary", "flux"), **values)
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def _check_gaps(params, n_guides: int, text: str | None) -> None:
    """Refuse --split-gaps that name gaps the case does not have."""
    if not params.split_gaps:
        return
    last = n_guides - 2
    wrong = [g for g in params.split_gaps if g > last]
    if wrong:
        have = f"gaps 0 to {last}" if last > 0 else "only gap 0" if last == 0 else "no gaps"
        raise UsageError(f"--split-gaps {text}: the case has {n_guides} guide fibres, so {have} "
                         f"(gap g lies between f<g> and f<g+1>); {wrong[0]} is not one of them")


def _same(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve()
    except OSError:
        return False


def _check_targets(folder: Path, output: Path, report: Path | None, inputs: list[Path]) -> None:
    """Refuse to write over an input file, or two outputs onto one file."""
    from .core.io.case_folder import is_layout_name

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


#: The largest --tube-radius (mm): far past any fibre; a typo like 1e300 gave an STL of non-finite points.
MAX_TUBE_RADIUS_MM = 100.0
#: Default --grid-step and --tube-radius, in mm.
GRID_STEP_MM, TUBE_RADIUS_MM = 1.0, 0.25


def _check_extras(args, folder: Path, output: Path, inputs: list[Path]) -> None:
    """Usage checks of --directions/--grid-step/--mesh/--tubes/--tube-radius (one line each)."""
    from .core.analysis.fibre_field import DIRECTION_EXTENSIONS, TUBE_EXTENSIONS
    from .core.io.case_folder import is_layout_name

    d, t = args.directions, args.tubes
    if d is not None and d.suffix.lower() not in DIRECTION_EXTENSIONS:
        raise UsageError(f"--directions {d}: the direction field must end in .vti (grid) or .vtu (with --mesh)")
    vtu = d is not None and d.suffix.lower() == ".vtu"
    if vtu and args.mesh is None:
        raise UsageError(f"--directions {d}: a .vtu direction field needs the volume mesh, --mesh IN.vtu")
    solver = [(flag, target, ext) for flag, target, ext in (("--febio", args.febio, ".feb"),
                                                           ("--abaqus", args.abaqus, ".inp")) if target is not None]
    for flag, target, ext in solver:
        if args.mesh is None:
            raise UsageError(f"{flag} {target}: the solver's file is written for a volume mesh, --mesh IN.vtu")
        if target.suffix.lower() != ext:
            raise UsageError(f"{flag} {target}: the name must end in {ext}")
    if args.febio_mat_axis and args.febio is None:
        raise UsageError("--febio-mat-axis is used only with --febio OUT.feb")
    if args.mesh is not None and not vtu and not solver:
        raise UsageError("--mesh is used only with a .vtu --directions, --febio or --abaqus")
    if args.grid_step is not None:
        if d is None or vtu:
            raise UsageError("--grid-step is used only with a .vti --directions")
        if not math.isfinite(args.grid_step) or args.grid_step <= 0:
            raise UsageError(f"--grid-step {args.grid_step}: must be a positive number of mm")
    if args.architecture is not None and args.architecture.suffix.lower() != ".csv":
        raise UsageError(f"--architecture {args.architecture}: the architecture table must end in .csv")
    if args.plots is not None and args.plots.suffix.lower() != ".png":
        raise UsageError(f"--plots {args.plots}: the plots are a PNG picture; the name must end in .png")
    if t is not None and t.suffix.lower() not in TUBE_EXTENSIONS:
        raise UsageError(f"--tubes {t}: the tube file must end in .stl, .obj or .ply")
    if args.tube_radius is not None:
        if t is None:
            raise UsageError("--tube-radius is used only with --tubes")
        if not math.isfinite(args.tube_radius) or not 0 < args.tube_radius <= MAX_TUBE_RADIUS_MM:
            raise UsageError(f"--tube-radius {args.tube_radius}: must be a positive number of mm, at most "
                             f"{MAX_TUBE_RADIUS_MM:g} (a fibre's tube, not a muscle's)")
    others = [("-o", output), ("--report", args.report), ("--mesh", args.mesh)]
    for what, target in (("--directions", d), ("--tubes", t), ("--architecture", args.architecture),
                         ("--plots", args.plots), ("--febio", args.febio), ("--abaqus", args.abaqus)):
        if target is None:
            continue
        if any(_same(target, q) for q in inputs) or (_same(target.parent, folder) and is_layout_name(target)):
            raise UsageError(f"{what} {target}: that is an input file of the case; it is never overwritten")
        for other, path in others:
            if path is not None and _same(target, path):
                raise UsageError(f"{what} and {other} name the same file")
        others.append((what, target))


def _writable(target: Path, what: str, append: bool = False) -> None:
    """Raise InputError (one line naming ``target``) unless the run can write it.

    Run before the decomposition, so that an output problem costs the user
    seconds, not the whole run. Permissions are probed, not read off the
    mode bits, except for an existing file's own write bits, which are
    honoured even for root: a read-only result is the user's way of saying
    "keep this".
    """
    import tempfile

    from .core.errors import InputError

    label = f"{what} {target}" if what else str(target)
    if target.is_symlink():
        raise InputError(f"{label}: is a symbolic link; musclegui never writes through or over a link in case "
                         "it points at an input (remove it, or give the real path)")
    if target.exists():
        if target.is_dir():
            raise InputError(f"{label}: is a folder, not a file")
        if not target.is_file():
            raise InputError(f"{label}: is not a regular file")
        if not target.stat().st_mode & 0o222 or not os.access(target, os.W_OK):
            raise InputError(f"{label}: the file is read-only; it is not overwritten")
        links = target.stat().st_nlink
        if append and links > 1:
            # A hard link (cp -al, ln): appending would write into every file it is linked to.
            raise InputError(f"{label}: the file has {links} hard links, so appending to it would write into "
                             "the other linked files too (a copy made with cp -al, or ln); it is not appended "
                             "to: replace it by a copy of its own (cp FILE FILE.new && mv FILE.new FILE)")
    parent = target.parent
    while not parent.exists():
        if parent.is_symlink():
            raise InputError(f"{label}: {parent} is a broken symbolic link")
        parent = parent.parent
    if not parent.is_dir():
        raise InputError(f"{label}: {parent} is a file, not a folder")
    if target.parent.exists():
        if append and target.exists():
            return
        # mkstemp in the folder is the only test that also holds for root and for
        # read-only mounts; the probe is deleted at once.
        try:
            fd, probe = tempfile.mkstemp(prefix=".musclegui-probe-", dir=parent)
        except OSError as exc:
            raise InputError(f"{label}: cannot write in {parent} ({exc.strerror or exc})") from None
        os.close(fd)
        os.unlink(probe)
    elif not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"{label}: cannot create files in {parent} (permission denied)")


def _not_a_project(target: Path) -> None:
    """Refuse a --report that would overwrite the application's project file (it would lose the project)."""
    from .core.errors import InputError
    from .logic.project import FORMAT

    from .core.io.guarded import read_json

    # A project file is small; anything large, unreadable or not JSON is no project of ours.
    try:
        data = read_json(target, "--report", max_bytes=1 << 20)
    except (OSError, InputError):
        return
    if isinstance(data, dict) and data.get("format") == FORMAT:
        raise InputError(f"--report {target}: is a musclegui project file; a report written over it would lose "
                         "the project (give the report another name)")


def _check_tubes(target: Path, points: int) -> None:
    """Refuse --tubes before the run when the tubes of ``points`` fibre points cannot fit in memory."""
    from .core.checks import budget
    from .core.errors import InputError
    from .core.analysis.fibre_field import tube_bytes

    need, room = tube_bytes(points), budget.available_memory()
    if room and need > budget.USABLE_FRACTION * room:
        raise InputError(f"--tubes {target}: the tubes of {points:,} fibre points need about {need / 2**30:.1f} GB "
                         f"of memory, and {room / 2**30:.1f} GB is available; leave out --tubes or lower IS, SS "
                         "or VS")


def _check_space(output: Path, points: int) -> None:
    """Refuse a fibre file that cannot fit on its disk (a full disk found at the end loses the run)."""
    from .core.errors import InputError

    parent = output.parent
    while not parent.exists():
        parent = parent.parent
    try:
        st = os.statvfs(parent)
    except (OSError, AttributeError):
        return
    free = st.f_bavail * st.f_frsize
    need = points * _FILE_BYTES_PER_POINT
    if need > free:
        raise InputError(f"-o {output}: the fibre file needs about {need / 2**20:.3g} MB and only "
                         f"{free / 2**20:.3g} MB is free on that disk")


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
    from .core.errors import InputError
    from .core.io.segmentation import load_segmentation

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


def _suggest(case, folder: Path, count: int, segments: int):
    """The case with suggested guides in place of its own, and their files (DIR/suggested/f#.vtk), not yet written."""
    from dataclasses import replace

    from .core.errors import Notice
    from .core.method.suggest import suggest_guides

    guides = suggest_guides(case, count=count, segments=segments)
    where = folder / "suggested"
    paths = [where / f"f{i}.vtk" for i in range(count)]
    replaced = f" in place of the folder's {len(case.guides)}" if case.guides else ""
    notice = Notice("guides-suggested", f"decomposed with {count} suggested guide fibres{replaced}; they are "
                                        f"in {where}")
    return replace(case, guides=guides, guide_paths=paths, notices=[*case.notices, notice])


def _write_suggestions(case) -> None:
    """Write the suggested guides to their files; remove older suggestions of more guides (ours)."""
    from .core.io.mesh_files import polyline_polydata, write_polydata

    where = case.guide_paths[0].parent
    where.mkdir(exist_ok=True)
    for guide, path in zip(case.guides, case.guide_paths):
        write_polydata(path, polyline_polydata(guide), space=case.space or "LPS")
    for stale in where.glob("f*.vtk"):
        if stale.stem[1:].isdigit() and int(stale.stem[1:]) >= len(case.guides):
            stale.unlink()


def signal_outcome(number: int) -> tuple[str, int]:
    """What a program of musclegui says and returns when Ctrl-C (SIGINT) or SIGTERM ends it."""
    if number == signal.SIGINT:
        return "interrupted", EXIT_INTERRUPTED
    return "terminated", EXIT_TERMINATED


class _Signals:
    """Ctrl-C and SIGTERM end the program at once: one line, exit 130 or 143.

    Installed first thing by :func:`main` when it owns the process. The
    handler runs between two Python bytecodes (a SIGINT inside VTK's C++
    code only sets a flag there), writes its line with ``os.write``, deletes
    this process's temporaries in the output folders and leaves with
    ``os._exit``. No exception unwinds through half-built objects, no
    ``__del__`` or atexit hook runs, and nothing is left for interpreter
    teardown, where a KeyboardInterrupt used to give tracebacks and VTK's
    destructors segfaults.
    """

    def __init__(self):
        self.folders: set[Path] = set()
        #: ``remove_own_temps`` of core.io.atomic, set once it is imported (no
        #: temporaries can exist before). The handler itself imports nothing:
        #: an import inside a signal handler that interrupted an import
        #: finds half-initialised modules.
        self.cleanup = None
        self.progress = None
        for number in (signal.SIGINT, signal.SIGTERM):
            signal.signal(number, self._handle)

    def _handle(self, number, frame):
        if self.cleanup is not None:
            for folder in self.folders:
                self.cleanup(folder)
        lead = "\n" if self.progress is not None and self.progress.open else ""
        word, status = signal_outcome(number)
        with _suppress_os_error():
            os.write(2, f"{lead}{PROG}: {word}\n".encode())
        os._exit(status)

    @staticmethod
    def release() -> None:
        """Ignore both signals from now on: the run is over and only the exit is left."""
        for number in (signal.SIGINT, signal.SIGTERM):
            signal.signal(number, signal.SIG_IGN)


class _suppress_os_error:
    # contextlib.suppress, without importing contextlib inside the signal handler.
    def __enter__(self):
        return self

    def __exit__(self, kind, value, tb):
        return kind is not None and issubclass(kind, OSError)


def _area_targets(folder: Path, case) -> list[tuple[int, Path]]:
    """The area caches this run may write: areas cut from a bone whose aa#/ba# file is not there yet,
    or is a cache of ours cut from another outline or bone (its content key differs)."""
    from .core.io.case_folder import cut_source_key, read_source_key

    out = []
    for i, area in enumerate(case.areas):
        target = folder / f"{area.side.prefix}a{area.index}.vtk"
        if area.area_path is not None:
            continue
        if not os.path.lexists(target):
            out.append((i, target))
        elif not target.is_symlink() and read_source_key(target) not in (None, cut_source_key(area)):
            out.append((i, target))   # our own stale cache: replaced (a file without a key may be the user's)
    return out


def _run(argv, signals: _Signals | None) -> int:
    from .core.io.safe_read import READER

    # The reading child's start (~0.14 s, a Python with VTK's readers) overlaps the imports below.
    READER.start()
    # The engine is imported before any memory is measured: the budget's room under `ulimit -v`
    # is what is left after its libraries, as when the engine checks again.
    from .core.checks import budget
    from .core.method.pipeline import decompose
    from .core.errors import Notice
    from .core.io.atomic import WriteBatch, finish_interrupted_commits, remove_own_temps, remove_stale_temps
    from .core.analysis.reports import append_times_csv, write_report_json
    from .core.io.case_folder import cut_area_header, load_case
    from .core.io.mesh_files import write_fibres, write_polydata
    from .core.cache import EngineCache
    from .core.checks.validate import check_case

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
        from .core.analysis.fibre_field import check_overlap, load_volume_mesh

        fe_mesh = load_volume_mesh(args.mesh)  # before the run: a bad mesh costs seconds
        check_overlap(fe_mesh, case.muscle, args.mesh)   # a mesh in metres, RAS or shifted: refused, said why
        if args.febio is not None or args.abaqus is not None:
            from .core.analysis.fe_export import check_elements

            check_elements(fe_mesh, args.mesh)
    if args.directions is not None and fe_mesh is None:
        from .core.errors import InputError
        from .core.analysis.fibre_field import MAX_GRID_POINTS, grid_points

        n = grid_points(case.muscle.bounds, args.grid_step or GRID_STEP_MM)
        if n > MAX_GRID_POINTS:
            raise InputError(f"--directions {args.directions}: a grid step of {args.grid_step or GRID_STEP_MM} mm "
                             f"gives {n:,} grid points over the muscle; choose a larger --grid-step")
    if auto is not None:
        # The size check before the suggestion, which alone takes minutes for a thousand guides:
        # a run too large is refused, a slow one announced, before anything slow starts.
        from .core.parameters import ParameterError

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
    _writable(output, "-o")
    if args.report is not None:
        _writable(args.report, "--report")
        _not_a_project(args.report)
    _writable(times, "", append=True)
    for _, target in areas_out:
        _writable(target, "")
    if auto is not None:
        for target in case.guide_paths:
            _writable(target, "--auto-guides")
    if args.directions is not None:
        _writable(args.directions, "--directions")
    if args.tubes is not None:
        _writable(args.tubes, "--tubes")
    if args.architecture is not None:
        _writable(args.architecture, "--architecture")
    if args.plots is not None:
        _writable(args.plots, "--plots")
    for flag, target in (("--febio", args.febio), ("--abaqus", args.abaqus)):
        if target is not None:
            _writable(target, flag)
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
            from .core.checks.quality_rows import short_figures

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


def _write_extras(args, result, fe_mesh, space: str, batch) -> None:
    """The extra output files (--directions, --febio, --abaqus, --tubes, --architecture, --plots), into the run's write batch."""
    from .core.analysis import fibre_field
    from .core.io.mesh_files import write_polydata

    mesh_field = fibre_field.direction_mesh(result, fe_mesh) if fe_mesh is not None else None
    if args.directions is not None:
        data = mesh_field if mesh_field is not None else fibre_field.direction_grid(result,
                                                                                    args.grid_step or GRID_STEP_MM)
        fibre_field.write_directions(args.directions, data, space=space, batch=batch)
    if args.febio is not None or args.abaqus is not None:
        from .core.analysis.fe_export import write_abaqus, write_febio

        if args.febio is not None:
            write_febio(args.febio, mesh_field, mat_axis=args.febio_mat_axis, batch=batch)
        if args.abaqus is not None:
            write_abaqus(args.abaqus, mesh_field, batch=batch)
    if args.tubes is not None:
        tubes = fibre_field.fibre_tubes(result, args.tube_radius or TUBE_RADIUS_MM)
        write_polydata(args.tubes, tubes, space=space, batch=batch)
    if args.architecture is None and args.plots is None:
        return
    from .core.analysis.architecture import CSV_COLUMNS, architecture, architecture_rows

    case = result.checked_case
    arch = architecture(result, case)    # once, for the table and the plots
    if args.architecture is not None:
        import csv
        from io import StringIO

        from .core.io.atomic import atomic_write

        text = StringIO()
        writer = csv.writer(text, lineterminator="\n")
        writer.writerow(CSV_COLUMNS)
        writer.writerows(architecture_rows(result, arch))
        with atomic_write(args.architecture, batch) as tmp:
            tmp.write_text(text.getvalue())
    if args.plots is not None:
        from .core.analysis.architecture_plots import write_architecture_plot

        name = case.folder.name if case is not None and case.folder is not None else ""
        write_architecture_plot(args.plots, arch, name, batch)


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
        from .allocator import keep_freed_memory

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
    from .core.errors import CancelledError, InputError
    from .core.parameters import ParameterError

    try:
        # numpy's overflow warnings on a damaged file's garbage coordinates say
        # nothing a user can act on; the checks report the file itself.
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            return _run(argv, signals)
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


if __name__ == "__main__":
    main()
