"""Pennate samples: a sharply pennate slab and a bipennate (feather-like) muscle.

Both are implicit shapes meshed by marching cubes (see :mod:`.geometry`),
with the top surface facing +z and guides dropped onto it from above.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import PchipInterpolator

from ..core.angles import to_degrees, to_radians
from .case import SampleArea, SampleCase
from .geometry import (SurfaceLocator, bone_box, flatten_beyond, implicit_surface, oriented_box,
                       rounded_box_2d, smooth_intersection)
from .outlines import contact_patches, hull_outline

_OVERSHOOT = 0.8


def _drop_guides(muscle, plans, z_above: float):
    loc = SurfaceLocator(muscle)
    return [loc.drop(np.column_stack([p, np.full(len(p), z_above)]), (0.0, 0.0, -1.0)) for p in plans]


# --------------------------------------------------------------------------
# pennate
# --------------------------------------------------------------------------

#: Pennate slab: top length, half width, height (mm) and the END face's angle to the top.
P_LENGTH, P_HALF_WIDTH, P_HEIGHT = 110.0, 18.0, 18.0
P_ANGLE = to_radians(28.0)


def make_pennate_case(segments: int = 10, guides: int = 5) -> SampleCase:
    """Sharply pennate muscle: fibres meet an oblique END bone at 28 degrees (thesis fig. 5.14).

    The muscle is a slab 36 mm wide and 18 mm thick whose START face (x=0)
    is square to the fibres and whose END face is cut obliquely: the top is
    110 mm long, the bottom only 76 mm, and the END bone is a plate lying
    along that oblique face. The guides run along the top to x=98. The
    method stacks the layers straight below the top fibres, so every layer
    ends on the last slice, within 6.4 mm of the top and the upper third of
    the oblique face, while the attachment points cover the whole face: deep
    fibres must turn back by far more than 80 degrees to reach most of them.
    That is the case the bend check and the depth-dependent shortening are
    for: shortening pulls the deep fibres' ends back down the face. The top
    fibres, which are never shortened, keep enough points ahead of them on
    the face (the guides stop 12 mm short of the tip for that).
    """
    tan = np.tan(P_ANGLE)
    x_bottom = P_LENGTH - P_HEIGHT / tan          # where the oblique face meets the bottom
    face_dir = np.array([np.cos(P_ANGLE), 0.0, np.sin(P_ANGLE)])
    out_n = np.array([np.sin(P_ANGLE), 0.0, -np.cos(P_ANGLE)])   # outward normal of the END face
    face_pt = np.array([x_bottom, 0.0, 0.0])

    def field(X, Y, Z):
        f = rounded_box_2d(Y, Z - P_HEIGHT / 2, P_HALF_WIDTH, P_HEIGHT / 2, 4.0)
        f = smooth_intersection(f, -X - _OVERSHOOT, 1.0)
        plane = (X - face_pt[0]) * out_n[0] + (Z - face_pt[2]) * out_n[2]
        return smooth_intersection(f, plane - _OVERSHOOT, 1.0)

    muscle = implicit_surface(field, (0.0, P_LENGTH, -P_HALF_WIDTH, P_HALF_WIDTH, 0.0, P_HEIGHT), 1.2,
                              target_triangles=12000)
    muscle = flatten_beyond(muscle, (0.0, 0.0, 0.0), (-1.0, 0.0, 0.0))
    muscle = flatten_beyond(muscle, face_pt, out_n)

    x_end = P_LENGTH - 12.0
    xs = np.linspace(5.0, x_end, segments + 1)
    ys = np.linspace(-0.75, 0.75, guides) * P_HALF_WIDTH
    guide_list = _drop_guides(muscle, [np.column_stack([xs, np.full_like(xs, y)]) for y in ys], P_HEIGHT + 20)

    start_bone = bone_box((-12.0, 0.0, -30.0, 30.0, -10.0, 28.0))
    face_len = P_HEIGHT / np.sin(P_ANGLE)
    # The plate's frame: along the face, across (y), and into the bone (-outward normal).
    end_bone = oriented_box(face_pt, np.array([face_dir, [0.0, 1.0, 0.0], -out_n]),
                            (-12.0, face_len + 10.0, -28.0, 28.0, -8.0, 0.0), spacing=2.5)
    patch_s = contact_patches(muscle, start_bone, tol=0.05)[0]
    patch_e = contact_patches(muscle, end_bone, tol=0.05)[0]
    start = [SampleArea(start_bone, hull_outline(start_bone, patch_s, 2.0, 24, normal=(1, 0, 0)),
                        note="START: the square x=0 face on a block bone")]
    end = [SampleArea(end_bone, hull_outline(end_bone, patch_e, 2.0, 28, normal=out_n),
                      note=f"END: the oblique face ({to_degrees(P_ANGLE):.0f} deg to the fibres) on a plate "
                           "bone/aponeurosis lying along it")]
    return SampleCase(
        name="pennate",
        description=("Sharply pennate slab, 36 x 18 mm, top 110 mm and bottom 76 mm long: the END face is "
                     "oblique (28 deg) and lies on a plate bone, so deep fibres approach their attachment at "
                     "a sharp angle and the bend check with depth-dependent shortening has to act "
                     f"(thesis fig. 5.14). {guides} guides of {segments} segments on the top face."),
        muscle=muscle, guides=guide_list, start=start, end=end,
        belly_plane=(np.array([40.0, 0.0, P_HEIGHT / 2]), np.array([1.0, 0.0, 0.0])),
        top_direction=np.array([0.0, 0.0, 1.0]),
        extra={"pennation_angle_deg": float(to_degrees(P_ANGLE)),
               "top_length": P_LENGTH, "bottom_length": float(x_bottom),
               "guide_end_thickness": float((P_LENGTH - x_end) * tan),
               "expect_shortening": True},
    )


# --------------------------------------------------------------------------
# bipennate
# --------------------------------------------------------------------------

#: Plan half width and height (mm) of the bipennate muscle along x.
_B_XS = (0.0, 25.0, 50.0, 75.0, 92.0, 102.0)
_B_HALF_WIDTH = (28.0, 30.0, 26.0, 18.0, 11.0, 6.0)
_B_HEIGHT = (14.0, 19.0, 20.0, 17.0, 12.0, 8.0)
_B_TIP = 100.0          # distal end of the vanes
_SLOT_X = 33.0          # where the tendon's slot starts
_PLATE_X = 35.0         # where the tendon plate starts (2 mm short of the slot's end: no contact there)
_HALF_T = 2.0           # half thickness of the central tendon (and of the slot)


def make_bipennate_case(segments: int = 12) -> SampleCase:
    """Bipennate muscle: two vanes whose fibres converge obliquely onto a central tendon.

    A spindle 60 mm wide at its widest, 100 mm long, has a 4 mm slot down
    its midline from x=33 to its tip, and a tendon plate (the END "bone")
    sits in the slot and runs on distally. The fibres of the left vane run
    from the START face obliquely to the tendon's left face, those of the
    right vane to its right face: a feather seen from above. Both sets are
    one fibre field for the method: guides 0-2 on the left vane, 3-5 on the
    right (the split over the slot falls in guide gap 2), START area on the
    x=0 face, END areas on the two faces of the tendon.
    """
    wf = PchipInterpolator(_B_XS, _B_HALF_WIDTH)
    hf = PchipInterpolator(_B_XS, _B_HEIGHT)

    def field(X, Y, Z):
        xc = np.clip(X, _B_XS[0], _B_XS[-1])
        W, H = wf(xc), hf(xc)
        f = rounded_box_2d(Y, Z - H / 2, W, H / 2, 4.0)
        f = smooth_intersection(f, -X - _OVERSHOOT, 1.0)
        f = smooth_intersection(f, X - _B_TIP, 8.0)
        slot = np.maximum(_SLOT_X - X, np.abs(Y) - _HALF_T)
        return smooth_intersection(f, -slot, 1.0)

    zmax = max(_B_HEIGHT)
    muscle = implicit_surface(field, (0.0, _B_TIP, -max(_B_HALF_WIDTH), max(_B_HALF_WIDTH), 0.0, zmax), 1.0,
                              target_triangles=16000)
    muscle = flatten_beyond(muscle, (0.0, 0.0, 0.0), (-1.0, 0.0, 0.0))

    # Guides: straight in plan from the START face to 2.5 mm off the tendon;
    # the outer guides reach the tendon furthest distally, as in a feather.
    starts = (-0.85, -0.55, -0.27)
    ends = (92.0, 68.0, 44.0)
    wall = _HALF_T + 2.5
    plans = []
    for side in (-1, 1):
        for a, e in (zip(starts, ends) if side < 0 else zip(starts[::-1], ends[::-1])):
            x0 = 6.0
            y0 = side * -a * float(wf(x0))
            xs = np.linspace(x0, e, segments + 1)
            ys = y0 + (side * wall - y0) * (xs - x0) / (e - x0)
            plans.append(np.column_stack([xs, ys]))
    guides = _drop_guides(muscle, plans, zmax + 20)

    start_bone = bone_box((-12.0, 0.0, -38.0, 38.0, -8.0, 26.0))
    tendon = bone_box((_PLATE_X, 140.0, -_HALF_T, _HALF_T, -5.0, 25.0), spacing=2.0)
    patch = contact_patches(muscle, start_bone, tol=0.05)[0]
    start = [SampleArea(start_bone, hull_outline(start_bone, patch, 2.0, 28, normal=(1, 0, 0)),
                        note="START: the x=0 face of both vanes on a block bone")]
    end = []
    # The slot walls approach the tendon's faces to within a few tenths of a
    # millimetre (smoothing rounds their edges): take what lies within 0.6 mm.
    patches = contact_patches(muscle, tendon, tol=0.6)[:2]
    for name, sign in (("left", -1), ("right", 1)):
        p = min(patches, key=lambda q: abs(q[:, 1].mean() - sign * _HALF_T))
        end.append(SampleArea(tendon, hull_outline(tendon, p, 1.5, 28, normal=(0, 1, 0)),
                              note=f"END: the {name} face of the central tendon, where the {name} vane's "
                                   "fibres insert", head=f"{name} vane"))
    return SampleCase(
        name="bipennate",
        description=("Bipennate (feather-like) muscle, 100 mm long and 60 mm wide: two vanes on either side "
                     "of a central tendon plate sitting in a midline slot; their fibres converge obliquely onto "
                     "the tendon's two faces (two END areas), starting from one START face. 6 guides: 3 per vane."),
        muscle=muscle, guides=guides, start=start, end=end,
        belly_plane=(np.array([25.0, 0.0, float(hf(25.0)) / 2]), np.array([1.0, 0.0, 0.0])),
        top_direction=np.array([0.0, 0.0, 1.0]),
        heads={"left vane": [0, 1, 2], "right vane": [3, 4, 5]},
        split_gaps=[2],
        extra={"tendon": {"x": [_PLATE_X, 140.0], "half_thickness": _HALF_T, "slot_start_x": _SLOT_X},
               "split_note": "the slot splits the muscle distally: splits are expected in guide gap 2 "
                             "on the last slices only"},
    )
