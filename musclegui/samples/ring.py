"""Half of a ring muscle (thesis fig. 7.3): a half torus cut at its tendons."""

from __future__ import annotations

import numpy as np

from .case import SampleArea, SampleCase
from .geometry import SurfaceLocator, bone_box, flatten_beyond, implicit_surface, rounded_box_2d, smooth_intersection
from .outlines import contact_patches, hull_outline

#: Ring radius to the middle of the cross-section, radial half width, half height (mm).
RADIUS, HALF_WIDTH, HALF_HEIGHT = 50.0, 11.0, 8.0
_OVERSHOOT = 0.8


def make_half_ring_case(segments: int = 12, guides: int = 5) -> SampleCase:
    """Half a ring muscle lying in the XY plane, top surface facing +z.

    A circular muscle (a torus with a rounded-rectangle section 22 mm wide
    and 16 mm high around a 50 mm radius) cut in two along y=0, where its
    tendons are. This half (y >= 0) runs from its START cut at x=+50 round to
    its END cut at x=-50; each cut face lies on a block bone. The top is the
    +z face, so the slice normals, which point straight down through the
    thickness, cannot meet another part of the ring. Guides follow the arc
    at fixed radii, outermost first.
    """

    def field(X, Y, Z):
        r = np.hypot(X, Y)
        f = rounded_box_2d(r - RADIUS, Z - HALF_HEIGHT, HALF_WIDTH, HALF_HEIGHT, 4.0)
        return smooth_intersection(f, -Y - _OVERSHOOT, 1.0)

    ext = RADIUS + HALF_WIDTH
    muscle = implicit_surface(field, (-ext, ext, 0.0, ext, 0.0, 2 * HALF_HEIGHT), 1.2, target_triangles=14000)
    # Both cut faces lie in the plane y=0.
    muscle = flatten_beyond(muscle, (0.0, 0.0, 0.0), (0.0, -1.0, 0.0))

    inset = 6.0 / RADIUS
    theta = np.linspace(inset, np.pi - inset, segments + 1)
    radii = RADIUS + 0.75 * HALF_WIDTH * np.linspace(1.0, -1.0, guides)
    loc = SurfaceLocator(muscle)
    guide_list = []
    for r in radii:
        above = np.column_stack([r * np.cos(theta), r * np.sin(theta), np.full_like(theta, 40.0)])
        guide_list.append(loc.drop(above, (0.0, 0.0, -1.0)))

    areas = []
    for sign, label in ((1, "START"), (-1, "END")):
        x0, x1 = sorted((sign * (RADIUS - HALF_WIDTH - 8), sign * (RADIUS + HALF_WIDTH + 8)))
        bone = bone_box((x0, x1, -12.0, 0.0, -8.0, 2 * HALF_HEIGHT + 8))
        patch = contact_patches(muscle, bone, tol=0.05)[0]
        areas.append(SampleArea(bone, hull_outline(bone, patch, 2.0, 24, normal=(0, 1, 0)),
                                note=f"{label}: cut face at x={sign * RADIUS:+.0f} on the y=0 face of a block "
                                     "bone (the ring's tendon)"))
    return SampleCase(
        name="half_ring",
        description=("Half of a ring muscle (thesis fig. 7.3): a half torus of radius 50 mm with a 22 x 16 mm "
                     "rounded section in the XY plane, cut at y=0 where its tendons are; the top is the +z face. "
                     f"{guides} guides of {segments} segments along the arc."),
        muscle=muscle, guides=guide_list, start=[areas[0]], end=[areas[1]],
        # Just off x=0, where the middle slice's vertices lie.
        belly_plane=(np.array([-0.37, RADIUS, HALF_HEIGHT]), np.array([-1.0, 0.0, 0.0])),
        top_direction=np.array([0.0, 0.0, 1.0]),
        extra={"ring_radius": RADIUS, "note": "thesis used parabolic-runout splines here; Catmull-Rom "
                                              "gives tauter fibres that may cut under the round section"},
    )
