"""How well the --mesh direction field follows the fibres (issue 26): per sample, the angle between each
element's direction and the nearest fibre segment, over the elements within 2 mm of a fibre.

Usage::

    python benchmarks/fe_field.py [NAME ...]

The volume mesh of each sample is VTK's Delaunay tetrahedralisation of the muscle's surface points with
the cells whose centre lies outside the muscle removed (no mesher enters a BSD project: TetGen is AGPL,
Gmsh GPL), so it stands for a user's Gmsh mesh of the same surface.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from musclegui.core import Parameters, decompose, load_case  # noqa: E402
from musclegui.core.analysis.fibre_field import direction_mesh, fibre_segments, surface_tetrahedra  # noqa: E402

NAMES = ("box", "two_head", "four_head", "half_ring", "pennate", "bipennate", "two_origin", "fan", "iliacus")


def field_angles(result, mesh, near_mm: float = 2.0):
    """Angles (degrees) between the mesh field and the nearest fibre segment, and the share of cells near a fibre."""
    field = direction_mesh(result, mesh)
    seg = fibre_segments(result)
    centres = np.asarray(field.cell_centers().points)
    dist, idx = seg.tree.query(centres)
    near = dist <= near_mm
    cos = np.abs(np.einsum("ij,ij->i", field.cell_data["fibre_direction"][near], seg.tangents[idx[near]]))
    return np.degrees(np.arccos(np.clip(cos, 0, 1))), near.mean(), field


def main(argv=None) -> int:
    names = (argv if argv is not None else sys.argv[1:]) or list(NAMES)
    print(f"{'sample':12s} {'cells':>7s} {'near 2mm':>9s} {'median':>7s} {'p95':>7s} {'extrapolated':>12s}")
    for name in names:
        case = load_case(ROOT / "resources" / "samples" / name)
        result = decompose(case, Parameters())
        mesh = surface_tetrahedra(result.checked_case.muscle)
        angles, share, field = field_angles(result, mesh)
        print(f"{name:12s} {mesh.n_cells:7d} {share * 100:8.1f}% {np.median(angles):7.2f} "
              f"{np.percentile(angles, 95):7.2f} {field.cell_data['extrapolated'].mean() * 100:11.1f}%")
    return 0


if __name__ == "__main__":
    sys.exit(main())
