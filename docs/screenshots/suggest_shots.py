"""Drawn against suggested guide fibres, side by side, and the quality figures of both (README, issue 10).

Usage::

    python docs/screenshots/suggest_shots.py [SAMPLES_DIR]

For the two_head and iliacus samples it decomposes the case with its drawn
guides and again with as many suggested guides (as many segments each,
:func:`musclegui.core.method.suggest.suggest_guides`, both with seed 0), writes
``docs/screenshots/suggest_<sample>.png`` (left: drawn, right: suggested, the
same camera) and prints the Markdown table of ``Decomposition.quality`` that
the README shows. Renders off screen with pyvista (EGL or an X server; under
``xvfb-run`` when neither is at hand).
"""

from __future__ import annotations

import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pyvista as pv

from musclegui.core import Parameters, decompose, load_case
from musclegui.core.model import Side
from musclegui.core.method.suggest import suggest_guides

HERE = Path(__file__).resolve().parent
SAMPLES = HERE.parents[1] / "resources" / "samples"

#: Per sample: the direction the camera looks from (from the muscle's centre), its up, the zoom, the image height.
CAMERAS = {
    "two_head": ((-0.25, -0.55, 1.0), (0.0, 0.0, 1.0), 1.0, 820),
    "iliacus": ((0.15, -1.0, 0.1), (0.0, 0.0, 1.0), 1.2, 1100),
}
GUIDE_COLOURS = [(0.10, 0.75, 0.95), (0.95, 0.75, 0.10), (0.60, 0.40, 0.95), (0.10, 0.90, 0.60),
                 (0.95, 0.40, 0.70), (0.55, 0.85, 0.20)]
#: Fibres by START area (head): light colours, apart from the muscle's red and the guides' palette.
FIBRE_COLOURS = [(1.0, 0.85, 0.75), (0.70, 0.80, 1.0), (0.80, 1.0, 0.80)]


def decompositions(folder: Path):
    """The case, its drawn-guide result, the suggested guides and their result, and the suggestion's time (s)."""
    case = load_case(folder)
    drawn = decompose(case, Parameters(seed=0))
    t = time.perf_counter()
    guides = suggest_guides(case, count=len(case.guides), segments=len(case.guides[0]) - 1)
    took = time.perf_counter() - t
    suggested = decompose(replace(case, guides=guides, guide_paths=[]), Parameters(seed=0))
    return case, drawn, guides, suggested, took


def _panel(plotter, case, guides, result, title):
    diagonal = float(np.linalg.norm(np.ptp(np.asarray(case.muscle.points), axis=0)))
    for a in case.areas:
        if a.bone is not None:
            plotter.add_mesh(a.bone, color=(0.92, 0.89, 0.80), opacity=0.3, smooth_shading=True)
    plotter.add_mesh(case.muscle, color=(0.85, 0.45, 0.42), opacity=0.18, smooth_shading=True)
    for k, patch in enumerate(result.area_meshes):
        side = case.areas[k].side if k < len(case.areas) else Side.START
        # See-through: a START patch lies right under the fibres' first points.
        plotter.add_mesh(patch, color=(0.20, 0.85, 0.30) if side is Side.START else (0.95, 0.55, 0.15),
                         opacity=0.35)
    fibres = result.to_polydata()
    starts = np.asarray(fibres.cell_data["start_area"])
    for i, area in enumerate(np.unique(starts)):
        part = fibres.extract_cells(np.flatnonzero(starts == area))
        plotter.add_mesh(part, color=FIBRE_COLOURS[i % len(FIBRE_COLOURS)], line_width=1.2)
    for i, g in enumerate(guides):
        colour = GUIDE_COLOURS[i % len(GUIDE_COLOURS)]
        # Tubes a little above the surface's own fibres, so the guides are never hidden by the top layer.
        plotter.add_mesh(pv.lines_from_points(g).tube(radius=0.0035 * diagonal), color=colour, smooth_shading=True)
        plotter.add_mesh(pv.PolyData(g), color=colour, point_size=9, render_points_as_spheres=True)
    plotter.add_text(title, position="lower_left", font_size=12, color="white")


def render(name: str, case, drawn, guides, suggested, out: Path) -> Path:
    view, up, zoom, height = CAMERAS[name]
    plotter = pv.Plotter(shape=(1, 2), off_screen=True, window_size=(1800, height), border=False)
    plotter.set_background((0.16, 0.17, 0.20), top=(0.32, 0.34, 0.40))
    _panel(plotter, case, case.guides, drawn, f"{name}: {len(case.guides)} drawn guides, {drawn.n_fibres} fibres")
    plotter.subplot(0, 1)
    _panel(plotter, case, guides, suggested,
           f"{name}: {len(guides)} suggested guides, {suggested.n_fibres} fibres")
    plotter.link_views()
    centre = np.asarray(case.muscle.center)
    direction = np.asarray(view, dtype=float) / np.linalg.norm(view)
    plotter.camera_position = [tuple(centre + direction), tuple(centre), up]
    # Framed on the muscle, not the bones (the iliacus's pelvis and femur would make it small).
    plotter.renderer.ResetCamera(case.muscle.bounds)
    plotter.camera.zoom(zoom)
    plotter.screenshot(str(out))
    plotter.close()
    return out


def _heads(case, result) -> str:
    starts = case.areas_on(Side.START)
    if len(starts) < 2:
        return "–"
    counts = np.bincount(result.start_area_global, minlength=len(case.areas))[starts]
    return " / ".join(f"{100 * c / result.n_fibres:.0f} %" for c in counts)


def table(rows) -> str:
    """The README table: one row per sample and kind of guides."""
    out = ["| sample | guides | fibres | inside | ends in ring START / END | belly spacing min / median (mm) "
           "| crossing pairs | coverage p95 (mm) | bends over threshold (max) | fibres per START head |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    for name, kind, case, result in rows:
        q = result.quality
        ring = " / ".join("–" if q.ends_in_ring.get(s) is None else f"{100 * q.ends_in_ring[s]:.1f} %"
                          for s in ("START", "END"))
        out.append(f"| {name} | {kind} | {result.n_fibres} | {100 * q.inside_fraction:.1f} % | {ring} | "
                   f"{q.spacing_min:.2f} / {q.spacing_median:.2f} | {q.crossing_pairs} | {q.coverage_p95:.2f} | "
                   f"{q.bends_over_threshold} ({q.bend_max:.0f}°) | {_heads(case, result)} |")
    return "\n".join(out)


def main() -> None:
    samples = Path(sys.argv[1]) if len(sys.argv) > 1 else SAMPLES
    rows = []
    for name in CAMERAS:
        case, drawn, guides, suggested, took = decompositions(samples / name)
        out = render(name, case, drawn, guides, suggested, HERE / f"suggest_{name}.png")
        print(f"{out}: suggestion of {len(guides)} guides took {1e3 * took:.0f} ms", file=sys.stderr)
        rows += [(name, f"{len(case.guides)} drawn", case, drawn), (name, f"{len(guides)} suggested", case, suggested)]
    print(table(rows))


if __name__ == "__main__":
    main()
