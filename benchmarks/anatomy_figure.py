"""The README's picture of the anatomy samples: fascicles and tendon runs in two colours.

Usage (needs a display; under CI or a server, ``xvfb-run -a``)::

    python benchmarks/anatomy_figure.py [OUT.png]

Decomposes ``two_origin`` (two origins sharing 80/20, the smaller 6 mm off
the muscle, a line insertion on a cylinder) and ``fan`` (its insertion 5 mm
beyond its tip) at the thesis defaults and draws, side by side, the muscle
(translucent), the bones, the cut areas, the fascicles (blue) and the tendon
runs (orange), from the ``in_muscle`` point array the engine writes.
Default output: ``docs/screenshots/anatomy.png``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pyvista as pv

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from musclegui.core import Parameters, decompose, load_case  # noqa: E402

FASCICLE, TENDON = "#3070d0", "#ff8c1a"


def _parts(result):
    """The fibres split at their in_muscle marks: (fascicle pieces, tendon pieces) as line sets."""
    fascicle, tendon = [], []
    for f, m in zip(result.fibres, result.in_muscle):
        # Pieces of one mark, each sharing its end point with the next so that no gap shows.
        cuts = np.flatnonzero(np.diff(m.astype(int))) + 1
        starts = np.concatenate([[0], cuts])
        stops = np.concatenate([cuts + 1, [len(f)]])
        for a, b in zip(starts, np.minimum(stops, len(f))):
            (fascicle if m[a] else tendon).append(f[a:b])
    def lines(pieces):
        pieces = [p for p in pieces if len(p) >= 2]
        return pv.merge([pv.lines_from_points(p) for p in pieces]) if pieces else None
    return lines(fascicle), lines(tendon)


def draw(plotter, name: str, title: str) -> None:
    case = load_case(ROOT / "resources" / "samples" / name)
    result = decompose(case, Parameters(seed=0))
    plotter.add_mesh(result.checked_case.muscle, color="#d8b0a0", opacity=0.18)
    for area in case.areas:
        if area.bone is not None:
            plotter.add_mesh(area.bone, color="#eeeeee", opacity=0.3)
    for k, mesh in enumerate(result.area_meshes):
        plotter.add_mesh(mesh, color="#30c050" if case.areas[k].side.name == "START" else "#e05030")
    fascicle, tendon = _parts(result)
    if fascicle is not None:
        plotter.add_mesh(fascicle, color=FASCICLE, line_width=2)
    if tendon is not None:
        plotter.add_mesh(tendon, color=TENDON, line_width=4)
    q = result.quality
    shares = ", ".join(f"{k} {v['fibres']}" for k, v in q.area_fibres.items() if k.startswith("START"))
    plotter.add_text(f"{title}\n{result.n_fibres} fibres, {q.tendon_fibres} with tendon runs; START: {shares}\n"
                     f"inside {100 * q.inside_fraction:.1f} %, fascicles {100 * q.fascicle_inside_fraction:.1f} %, "
                     f"turn p95 {q.turn_p95:.0f}°", font_size=9, color="black")
    plotter.view_isometric()
    plotter.camera.zoom(1.3)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    out = Path(argv[0]) if argv else ROOT / "docs" / "screenshots" / "anatomy.png"
    p = pv.Plotter(shape=(1, 2), off_screen=True, window_size=(1600, 700))
    p.set_background("white")
    p.subplot(0, 0)
    draw(p, "two_origin", "two_origin: origins 80/20 (the small one 6 mm off), line insertion")
    p.add_text("fascicle", position=(20, 44), color=FASCICLE, font_size=12)
    p.add_text("tendon run", position=(20, 14), color=TENDON, font_size=12)
    p.subplot(0, 1)
    draw(p, "fan", "fan: insertion 5 mm beyond the tip")
    out.parent.mkdir(parents=True, exist_ok=True)
    p.screenshot(str(out))
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
