"""The thesis's speed model: a subdivided box muscle between two block bones."""

from __future__ import annotations

import numpy as np

from .case import SampleArea, SampleCase
from .geometry import SurfaceLocator, bone_box, box_counts_for, grid_box
from .outlines import contact_patches, hull_outline

#: Muscle size (mm): length along +x (START at x=0, END at x=LENGTH), width along y, height along z.
LENGTH, WIDTH, HEIGHT = 120.0, 40.0, 20.0
#: Outer guides sit this fraction of the width in from the side edges, so
#: that the side fibres, which bulge outwards a little, stay inside.
GUIDE_INSET = 0.125
#: Guides stop this fraction of the length short of each bone, so the last
#: fibre segment points at the bone rather than lying in its plane.
END_INSET = 0.05


def make_box_case(triangles: int = 15000, guides: int = 5, segments: int = 10,
                  name: str = "box") -> SampleCase:
    """Build the box sample in memory.

    Parameters
    ----------
    triangles : int
        Target triangle count of the muscle; the face grids are chosen to
        come as close as whole cells allow (well within 10 % from 1,000 up).
    guides : int
        Number of guide fibres (at least 2), spread evenly across the top face.
    segments : int
        Segments per guide fibre (at least 4: the method needs 5 vertices).
    name : str
        Sample name written into the metadata.

    Returns
    -------
    SampleCase
        Muscle ``[0, 120] x [-20, 20] x [0, 20]`` mm, START bone block on the
        x=0 face, END block on the x=120 face, guides on the z=20 face.
    """
    if guides < 2:
        raise ValueError("the box needs at least 2 guides")
    if segments < 4:
        raise ValueError("guides need at least 4 segments (5 vertices)")
    size = (LENGTH, WIDTH, HEIGHT)
    bounds = (0.0, LENGTH, -WIDTH / 2, WIDTH / 2, 0.0, HEIGHT)
    muscle = grid_box(bounds, box_counts_for(size, triangles))

    margin_y = GUIDE_INSET * WIDTH
    ys = np.linspace(-WIDTH / 2 + margin_y, WIDTH / 2 - margin_y, guides)
    xs = np.linspace(END_INSET * LENGTH, (1 - END_INSET) * LENGTH, segments + 1)
    loc = SurfaceLocator(muscle)
    guide_list = [loc.project(np.column_stack([xs, np.full_like(xs, y), np.full_like(xs, HEIGHT)]))
                  for y in ys]

    start_bone = bone_box((-12.0, 0.0, -32.0, 32.0, -12.0, 32.0))
    end_bone = bone_box((LENGTH, LENGTH + 12.0, -32.0, 32.0, -12.0, 32.0))
    areas = []
    for bone, normal in ((start_bone, (1.0, 0.0, 0.0)), (end_bone, (1.0, 0.0, 0.0))):
        patch = contact_patches(muscle, bone, tol=1e-3)[0]
        areas.append(SampleArea(bone, hull_outline(bone, patch, margin=2.0, n=28, normal=normal),
                                note="end face of the box on the flat face of a block bone, ring 2 mm outside it"))
    areas[0].note = "START: x=0 face of the box on the block bone's flat face, ring 2 mm outside the contact"
    areas[1].note = "END: x=120 face of the box on the block bone's flat face, ring 2 mm outside the contact"
    return SampleCase(
        name=name,
        description=("Subdivided box muscle 120 x 40 x 20 mm between two block bones: the thesis's speed "
                     f"model (B.1-B.6). {guides} guides of {segments} segments on the top (z=20) face."),
        muscle=muscle,
        guides=guide_list,
        start=[areas[0]],
        end=[areas[1]],
        # A little off the middle: the middle slice's vertices would lie exactly on it.
        belly_plane=(np.array([LENGTH / 2 + 0.37, 0.0, HEIGHT / 2]), np.array([1.0, 0.0, 0.0])),
        top_direction=np.array([0.0, 0.0, 1.0]),
        extra={"parameters": {"triangles": triangles, "guides": guides, "segments": segments},
               "thickness": HEIGHT},
    )
