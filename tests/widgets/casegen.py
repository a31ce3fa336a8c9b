"""A tiny box case made with pyvista, for widget tests that must not wait for the samples."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyvista as pv

from musclegui.core.io.mesh_files import write_polydata

LENGTH, WIDTH, HEIGHT = 40.0, 20.0, 10.0


def box_mesh(bounds, level=6) -> pv.PolyData:
    return pv.Box(bounds=bounds, level=level, quads=False).triangulate().clean()


def ring(centre_y: float, centre_z: float, x: float, ry=6.0, rz=3.0, n=8) -> np.ndarray:
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.column_stack([np.full(n, x), centre_y + ry * np.cos(a), centre_z + rz * np.sin(a)])


def guide_points(n_guides=4, n_points=7) -> list[np.ndarray]:
    ys = np.linspace(3.0, WIDTH - 3.0, n_guides)
    xs = np.linspace(1.0, LENGTH - 1.0, n_points)
    return [np.column_stack([xs, np.full(n_points, y), np.full(n_points, HEIGHT)]) for y in ys]


def write_box_case(folder: Path, n_guides=4, n_points=7) -> Path:
    """Muscle box 40x20x10 with guides on its top, one bone plate at each end with an outline."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    write_polydata(folder / "m0.vtk", box_mesh((0, LENGTH, 0, WIDTH, 0, HEIGHT), level=8))
    for i, g in enumerate(guide_points(n_guides, n_points)):
        write_polydata(folder / f"f{i}.vtk", pv.lines_from_points(g))
    start_bone = box_mesh((-8, 0, -5, WIDTH + 5, -5, HEIGHT + 5), level=10)
    end_bone = box_mesh((LENGTH, LENGTH + 8, -5, WIDTH + 5, -5, HEIGHT + 5), level=10)
    write_polydata(folder / "ab0.vtk", start_bone)
    write_polydata(folder / "bb0.vtk", end_bone)
    write_polydata(folder / "ao0.vtk", pv.lines_from_points(ring(WIDTH / 2, HEIGHT / 2, 0.0)))
    write_polydata(folder / "bo0.vtk", pv.lines_from_points(ring(WIDTH / 2, HEIGHT / 2, LENGTH)))
    return folder
