"""The README's picture of where harmonic fibres end: the iliacus's insertion, with either boundary.

Usage (needs a display; under CI or a server, ``xvfb-run -a``)::

    python benchmarks/harmonic_ends_figure.py [OUT.png]

Decomposes ``iliacus`` with the harmonic method at its default count (seed 0)
with the flux boundary (each fibre its own point, spread over the insertion:
decision 218) and with held potentials (each fibre where its streamline
lands, at right angles), and draws, side by side and seen along the
insertion's normal, the END patch and the fibres' last twelve points; fibres
that share an end point with another are red, as the run's
``fibres-share-ends`` notice names them. Default output:
``docs/screenshots/harmonic_ends.png``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pyvista as pv

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from musclegui.core import Parameters, decompose, load_case  # noqa: E402
from musclegui.core.model import Side  # noqa: E402

OWN, SHARED, PATCH = "#2c3e50", "#c0392b", "#f0b070"


def draw(plotter: pv.Plotter, case, boundary: str, title: str) -> None:
    result = decompose(case, Parameters(fibre_method="harmonic", harmonic_boundary=boundary))
    (k,) = case.areas_on(Side.END)
    patch = result.area_meshes[k]
    named = {i for n in result.notices if n.code == "fibres-share-ends" for i in n.fibres}
    plotter.add_mesh(patch, color=PATCH)
    for shared, colour in ((False, OWN), (True, SHARED)):
        picked = [i for i in range(result.n_fibres) if (i in named) == shared]
        if not picked:
            continue
        lines = pv.merge([pv.lines_from_points(result.fibres[i][-12:]) for i in picked])
        # The shared ones drawn over the others, larger: they sit in the thick of the landings.
        plotter.add_mesh(lines, color=colour, line_width=4 if shared else 2)
        plotter.add_points(np.array([result.fibres[i][-1] for i in picked]), color=colour,
                           point_size=18 if shared else 9, render_points_as_spheres=True)
    said = next((n.message.split(":")[0] for n in result.notices if n.code == "fibres-share-ends"),
                "no two fibres start or end on one point")
    plotter.add_text(f"{title}\n{result.n_fibres} fibres; {said}",
                     font_size=10, color="black")
    normal = patch.compute_normals(cell_normals=False, point_normals=True)["Normals"].mean(axis=0)
    normal /= np.linalg.norm(normal)
    plotter.camera.focal_point = patch.center
    plotter.camera.position = np.asarray(patch.center) + 60.0 * normal
    plotter.camera.up = (0.0, 0.0, 1.0)
    plotter.reset_camera()
    plotter.camera.zoom(1.3)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    out = Path(argv[0]) if argv else ROOT / "docs" / "screenshots" / "harmonic_ends.png"
    case = load_case(ROOT / "resources" / "samples" / "iliacus")
    p = pv.Plotter(shape=(1, 2), off_screen=True, window_size=(1600, 800), border=False)
    p.set_background("white")
    p.subplot(0, 0)
    draw(p, case, "flux", "flux boundary: each fibre its own point, spread over the insertion")
    p.subplot(0, 1)
    draw(p, case, "potential", "held potentials: each fibre where its streamline lands")
    out.parent.mkdir(parents=True, exist_ok=True)
    p.screenshot(str(out))
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
