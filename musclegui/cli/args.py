"""The command line of ``musclegui-decompose``: its parser (the usage text), the numbers and the usage checks.

A wrong command line is a :class:`UsageError`: one line and exit code 2. argparse and the engine's
modules are imported inside the functions: this module is on the start-up path (issue 25).
"""

from __future__ import annotations

import math
from pathlib import Path

PROG = "musclegui-decompose"
EXIT_OK, EXIT_INPUT, EXIT_USAGE, EXIT_INTERRUPTED, EXIT_TERMINATED = 0, 1, 2, 130, 143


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
    from ..core.parameters import FIBRE_METHODS, HARMONIC_BOUNDARIES, METHODS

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
    from ..core.parameters import Parameters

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
    from ..core.io.case_folder import is_layout_name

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
    from ..core.analysis.fibre_field import DIRECTION_EXTENSIONS, TUBE_EXTENSIONS
    from ..core.io.case_folder import is_layout_name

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

