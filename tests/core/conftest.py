"""Hand-made cases shared by the core tests (no display needed)."""

from __future__ import annotations

import numpy as np
import pytest
import pyvista as pv

from musclegui.core.model import AttachmentArea, MuscleCase, Side

BOX = (100.0, 30.0, 20.0)


def ring(centre, radius_a, radius_b, axis, count=24):
    """An ellipse of points around ``centre`` in the plane normal to ``axis`` (0=x, 1=y, 2=z)."""
    th = np.linspace(0, 2 * np.pi, count, endpoint=False)
    pts = np.tile(np.asarray(centre, dtype=float), (count, 1))
    a, b = [k for k in range(3) if k != axis]
    pts[:, a] += radius_a * np.cos(th)
    pts[:, b] += radius_b * np.sin(th)
    return pts


def box_muscle_case(level: int = 20, n_guides: int = 5, vertices: int = 11, reverse: bool = False) -> MuscleCase:
    """A box muscle 100 x 30 x 20 mm with plate bones at both ends and guides on its top face.

    Guides run along x from 5 to 95 mm, inset from the side faces; their
    vertices lie exactly on the top face (z = 20), several on mesh edges.
    """
    length, width, height = BOX
    muscle = pv.Box(bounds=(0, length, 0, width, 0, height), level=level).triangulate().clean()
    ys = np.linspace(0.15 * width, 0.85 * width, n_guides)
    if reverse:
        ys = ys[::-1]
    xs = np.linspace(0.05 * length, 0.95 * length, vertices)
    guides = [np.column_stack([xs, np.full(vertices, y), np.full(vertices, height)]) for y in ys]
    bone_a = pv.Box(bounds=(-10, 0, -10, width + 10, -10, height + 10), level=12).triangulate().clean()
    bone_b = pv.Box(bounds=(length, length + 10, -10, width + 10, -10, height + 10), level=12).triangulate().clean()
    centre = (0.0, width / 2, height / 2)
    areas = [AttachmentArea(Side.START, 0, bone_a, ring(centre, 0.45 * width, 0.45 * height, 0)),
             AttachmentArea(Side.END, 0, bone_b, ring((length, width / 2, height / 2), 0.45 * width, 0.45 * height, 0))]
    return MuscleCase(muscle, guides, areas)


def small_case(n_guides: int = 3, n_points: int = 9, scale: float = 1.0) -> MuscleCase:
    """A coarse 40 x 20 x 10 box muscle (times ``scale``), guides on top, plate bones at both ends.

    Small and quick: for the I/O, validation and command-line tests.
    """
    muscle = pv.Box(bounds=(0, 40, 0, 20, 0, 10), level=2).triangulate().clean()
    muscle.points *= scale
    xs = np.linspace(1, 39, n_points)
    guides = [scale * np.column_stack([xs, np.full(n_points, y), np.full(n_points, 10.0)])
              for y in np.linspace(2, 18, n_guides)]
    t = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    areas = []
    for side, x in ((Side.START, -0.5), (Side.END, 40.5)):
        bone = pv.Plane(center=(x, 10, 5), direction=(1, 0, 0), i_size=30, j_size=40,
                        i_resolution=15, j_resolution=20).triangulate()
        bone.points *= scale
        outline = scale * np.column_stack([np.full(12, x), 10 + 6 * np.cos(t), 5 + 3 * np.sin(t)])
        areas.append(AttachmentArea(side=side, index=0, bone=bone, outline=outline, name=f"{side.name} 0"))
    return MuscleCase(muscle=muscle, guides=guides, areas=areas)


@pytest.fixture
def box_case() -> MuscleCase:
    return box_muscle_case()
