"""Hostile bones: attachment areas that the edge-path cut got wrong or refused.

Each case is the box sample (:func:`musclegui.samples.box.make_box_case`) with
one of its areas replaced:

``sliver_cylinder``
    START bone: a capped cylinder meshed with one segment along its height,
    so its side is made of slivers longer than the ring.
``coarse_plate``
    START bone: a CAD-like block of 12 triangles, each longer than the ring.
``holed_bone``
    START bone: the block with a hole in its face, inside the area.
``out_of_order``
    END outline: the ring's points shuffled, as in a landmark list.
``far_face``
    END outline: on the face of the END block away from the muscle (the
    trust checks flag it as ``area-far``; the cut itself is fine).

Build them with :func:`make_hostile_bone_case`; :func:`sliver_cylinder` and
the other area builders give the bare :class:`SampleArea` for cut tests.
"""

from __future__ import annotations

import numpy as np
import pyvista as pv

from musclegui.core.mesh.meshdata import faces_of

from .box import HEIGHT, LENGTH, WIDTH, make_box_case
from .case import SampleArea, SampleCase
from .geometry import bone_box, grid_box, make_polydata, orient_outward
from .outlines import hull_outline

#: The START block of the box sample and the muscle face it touches (x = 0).
START_BLOCK = (-12.0, 0.0, -32.0, 32.0, -12.0, 32.0)
#: Ring margin around the muscle's end face (mm), as in the box sample.
MARGIN = 2.0
RING_POINTS = 28
CYLINDER_RADIUS = 30.0
#: Segments round the cylinder: 48 gives side slivers 64 mm long and 3.9 mm wide.
CYLINDER_RESOLUTION = 48
HOLE_RADIUS = 5.0
SHUFFLE_SEED = 3

CASES = ("sliver_cylinder", "coarse_plate", "holed_bone", "out_of_order", "far_face")


def _face_corners(x: float) -> np.ndarray:
    y, z = WIDTH / 2, HEIGHT
    return np.array([[x, -y, 0.0], [x, y, 0.0], [x, y, z], [x, -y, z]])


def _ring_on(bone: pv.PolyData, x: float = 0.0) -> np.ndarray:
    return hull_outline(bone, _face_corners(x), margin=MARGIN, n=RING_POINTS, normal=(1.0, 0.0, 0.0))


def sliver_cylinder() -> SampleArea:
    """A capped cylinder along y touching the x = 0 face, one segment along its height."""
    cyl = pv.Cylinder(center=(-CYLINDER_RADIUS, 0.0, HEIGHT / 2), direction=(0.0, 1.0, 0.0),
                      radius=CYLINDER_RADIUS, height=64.0, resolution=CYLINDER_RESOLUTION, capping=True)
    cyl = cyl.triangulate().clean()
    bone = orient_outward(make_polydata(np.asarray(cyl.points, dtype=float), faces_of(cyl)))
    return SampleArea(bone, _ring_on(bone),
                      note="START: capped cylinder with one segment along its height; its side slivers "
                           "(64 x 3.9 mm) are longer than the ring (44 x 24 mm)")


def coarse_plate() -> SampleArea:
    """The START block meshed with two triangles a face (each longer than the ring)."""
    bone = grid_box(START_BLOCK, (1, 1, 1))
    return SampleArea(bone, _ring_on(bone),
                      note="START: CAD-like block of 12 triangles, each longer than the ring")


def holed_bone() -> SampleArea:
    """The START block with a round hole in the face the muscle touches, inside the ring."""
    block = bone_box(START_BLOCK)
    tri = faces_of(block)
    pts = np.asarray(block.points, dtype=float)
    centre = pts[tri].mean(axis=1)
    hole = (np.abs(centre[:, 0]) < 1e-9) & (np.linalg.norm(centre[:, 1:] - [0.0, HEIGHT / 2], axis=1) < HOLE_RADIUS)
    bone = make_polydata(pts, tri[~hole]).clean()
    return SampleArea(bone, _ring_on(block),
                      note=f"START: block bone with a hole of radius {HOLE_RADIUS} mm inside the area")


def out_of_order(area: SampleArea) -> SampleArea:
    """``area`` with its ring's points shuffled."""
    order = np.random.default_rng(SHUFFLE_SEED).permutation(len(area.outline))
    return SampleArea(area.bone, area.outline[order], note=area.note + "; ring points shuffled")


def far_face(area: SampleArea) -> SampleArea:
    """``area`` with its ring moved to the face of the END block away from the muscle."""
    x_far = float(np.asarray(area.bone.points)[:, 0].max())
    ring = hull_outline(area.bone, _face_corners(x_far), margin=MARGIN, n=RING_POINTS, normal=(1.0, 0.0, 0.0))
    return SampleArea(area.bone, ring, note="END: ring on the block's far face, "
                                            f"{x_far - LENGTH:.0f} mm beyond the muscle")


def make_hostile_bone_case(kind: str, triangles: int = 3000) -> SampleCase:
    """The box sample with the hostile area ``kind`` (one of :data:`CASES`)."""
    if kind not in CASES:
        raise ValueError(f"unknown hostile bone case {kind!r}; choose from {', '.join(CASES)}")
    case = make_box_case(triangles=triangles, name=f"hostile_{kind}")
    if kind == "sliver_cylinder":
        case.start = [sliver_cylinder()]
    elif kind == "coarse_plate":
        case.start = [coarse_plate()]
    elif kind == "holed_bone":
        case.start = [holed_bone()]
    elif kind == "out_of_order":
        case.end = [out_of_order(case.end[0])]
    else:
        case.end = [far_face(case.end[0])]
    case.description = f"Box sample with a hostile attachment area: {(case.start + case.end)[0 if kind in CASES[:3] else 1].note}"
    return case
