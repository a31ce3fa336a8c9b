"""Generate the sample case folders.

Usage::

    python -m musclegui.samples.generate OUTDIR [--only NAME ...]

Every sample is deterministic: rebuilding gives the same files. The box
builder :func:`make_box_case` is public so that benchmarks can make boxes of
other sizes::

    from musclegui.samples.generate import make_box_case, write_case
    write_case("/tmp/box35k", make_box_case(triangles=35000, guides=10, segments=20))
"""

from __future__ import annotations

import argparse
import importlib
import sys
import time
from pathlib import Path
from typing import Callable

from .box import make_box_case
from .case import SampleArea, SampleCase, expected_fibres, write_case
from .validate import check_case

__all__ = ["SAMPLES", "build", "make_box_case", "write_case", "SampleCase", "SampleArea",
           "expected_fibres", "main"]

#: Sample name -> "module:function" building it (imported on demand).
SAMPLES: dict[str, str] = {
    "box": "musclegui.samples.box:make_box_case",
    "bipennate": "musclegui.samples.pennate:make_bipennate_case",
    "two_head": "musclegui.samples.heads:make_two_head_case",
    "four_head": "musclegui.samples.heads:make_four_head_case",
    "half_ring": "musclegui.samples.ring:make_half_ring_case",
    "pennate": "musclegui.samples.pennate:make_pennate_case",
    "iliacus": "musclegui.samples.iliacus:make_iliacus_case",
    "two_origin": "musclegui.samples.origins:make_two_origin_case",
    "fan": "musclegui.samples.fan:make_fan_case",
}

#: Samples whose areas are patches given as they are (:class:`.aponeuroses.PatchCase`), for the harmonic method.
PATCH_SAMPLES: dict[str, str] = {
    "unipennate": "musclegui.samples.aponeuroses:make_unipennate_case",
    "bipennate_sheet": "musclegui.samples.aponeuroses:make_bipennate_sheet_case",
}


def builder(name: str) -> Callable[..., SampleCase]:
    """The function that builds sample ``name``."""
    try:
        target = {**SAMPLES, **PATCH_SAMPLES}[name]
    except KeyError:
        raise ValueError(f"unknown sample {name!r}; known: {', '.join([*SAMPLES, *PATCH_SAMPLES])}") from None
    module, func = target.split(":")
    return getattr(importlib.import_module(module), func)


def build(name: str) -> SampleCase:
    """Build sample ``name`` with its default settings and check it."""
    case = builder(name)()
    check_case(case)
    return case


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m musclegui.samples.generate",
                                     description="Regenerate the sample case folders.")
    parser.add_argument("outdir", type=Path, help="folder that receives one sub-folder per sample")
    parser.add_argument("--only", nargs="+", metavar="NAME", choices=[*SAMPLES, *PATCH_SAMPLES],
                        help="build only these samples")
    args = parser.parse_args(argv)
    for name in args.only or [*SAMPLES, *PATCH_SAMPLES]:
        t0 = time.perf_counter()
        if name in PATCH_SAMPLES:
            patched = builder(name)()
            patched.check()
            folder = patched.write(args.outdir / name)
            print(f"{name:10s} {patched.muscle.n_cells:6d} triangles, no guides, {len(patched.start)}+"
                  f"{len(patched.end)} patch areas -> {folder}  ({time.perf_counter() - t0:.1f} s)")
            continue
        case = build(name)
        folder = write_case(args.outdir / name, case)
        post = getattr(importlib.import_module(SAMPLES[name].split(":")[0]), "after_write", None)
        if post is not None:
            post(folder)
        meta = case.metadata()
        print(f"{name:10s} {meta['triangles']:6d} triangles, {meta['n_guides']} guides x "
              f"{meta['guide_vertices']} vertices, {meta['n_start_areas']}+{meta['n_end_areas']} areas "
              f"-> {folder}  ({time.perf_counter() - t0:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
