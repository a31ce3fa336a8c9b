"""Multi-headed samples: several heads at the START side merging into one belly.

The muscle is an implicit shape, meshed by marching cubes: each head is an
oblique bar of rounded-rectangle cross-section running from the START plane
(x=0) towards the midline, the belly a bar of varying cross-section ending
on the END plane (x=L), all joined by a filleted (smooth) union and cut flat
at both ends where the bones are and at the bottom (z=0); the top faces +z.
Between the heads there is empty space from the START plane to where they
merge, so rays cast down from a point between two heads miss the muscle:
that is what the method's split detection looks for.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyvista as pv
from scipy.interpolate import PchipInterpolator

from .case import SampleArea, SampleCase
from .geometry import (SurfaceLocator, bone_box, flatten_beyond, implicit_surface, rounded_box_2d, smooth_intersection,
                       smooth_union, smoothstep)
from .outlines import contact_patches, hull_outline


#: How far (mm) the implicit shape reaches past each bone plane before the
#: end is flattened onto it.
_OVERSHOOT = 0.8
#: Fillet (mm) of the union of the heads and the belly.
FILLET = 10.0


@dataclass(frozen=True)
class Head:
    """One head: an oblique bar from ``(0, y0)`` to ``(x_merge, y1)`` in plan.

    ``guides`` are the lateral positions of this head's guides at the START
    end, as fractions of the half width (-1 = the head's edge towards -y).
    """

    name: str
    y0: float
    y1: float
    half_width: float
    half_height: float
    guides: tuple[float, ...]
    bone: int = 0


@dataclass(frozen=True)
class Belly:
    """The common belly: half width and half height as piecewise-linear functions of x."""

    x_start: float
    length: float
    xs: tuple[float, ...]
    half_widths: tuple[float, ...]
    half_heights: tuple[float, ...]

    def width(self, x):
        # Monotone cubic: smooth sides without overshoot between control points.
        return PchipInterpolator(self.xs, self.half_widths, extrapolate=True)(np.clip(x, self.xs[0], self.xs[-1]))

    def height(self, x):
        return PchipInterpolator(self.xs, self.half_heights, extrapolate=True)(np.clip(x, self.xs[0], self.xs[-1]))


def _head_field(h: Head, x_merge: float, X, Y, Z, radius: float):
    p0 = np.array([-15.0, h.y0 - (h.y1 - h.y0) * 15.0 / x_merge])
    p1 = np.array([x_merge, h.y1])
    d = (p1 - p0) / np.linalg.norm(p1 - p0)
    u = (X - p0[0]) * d[0] + (Y - p0[1]) * d[1]
    v = -(X - p0[0]) * d[1] + (Y - p0[1]) * d[0]
    f = rounded_box_2d(v, Z - h.half_height, h.half_width, h.half_height, radius)
    # The distal end is rounded off; it lies buried in the belly.
    return smooth_intersection(f, u - np.linalg.norm(p1 - p0), 6.0)


def _field(heads, belly: Belly, x_merge: float, fillet: float):
    def f(X, Y, Z):
        W, H = belly.width(X), belly.height(X)
        fb = rounded_box_2d(Y, Z - H, W, H, 5.0)
        fb = smooth_intersection(fb, belly.x_start - X, 12.0)
        total = fb
        for h in heads:
            total = smooth_union(total, _head_field(h, x_merge, X, Y, Z, 4.0), fillet)
        # A flat bottom: the union's fillets would otherwise bulge below z=0.
        total = smooth_intersection(total, -Z, 1.0)
        # Reach a little past the bone planes; flatten_beyond cuts the ends flat.
        total = smooth_intersection(total, -X - _OVERSHOOT, 1.0)
        return smooth_intersection(total, X - belly.length - _OVERSHOOT, 1.0)
    return f


def _guide_plan(heads, belly: Belly, x_merge: float, xs: np.ndarray, blend, spread: float):
    """Plan-view (x, y) of every guide: on its head near START, spread over the belly near END."""
    starts = []
    for h in heads:
        yc = h.y0 + (h.y1 - h.y0) * xs / x_merge
        cos = x_merge / np.hypot(x_merge, h.y1 - h.y0)
        for frac in h.guides:
            starts.append(yc + frac * h.half_width / cos)
    n = len(starts)
    s = smoothstep(xs, *blend)
    plans = []
    for i, y_head in enumerate(starts):
        y_belly = belly.width(xs) * spread * (-1.0 + 2.0 * i / (n - 1))
        plans.append(np.column_stack([xs, (1 - s) * y_head + s * y_belly]))
    return plans


def _gap_box(a: Head, b: Head, x_merge: float, x_end: float, zmax: float) -> list[float]:
    """Box of empty space between heads ``a`` (at lower y) and ``b`` over ``0 < x < x_end``.

    The y range is the part of the gap free at every x in the range, less
    2 mm on each side for the rounded edges and fillets.
    """
    xs = np.linspace(2.0, x_end, 50)
    def edge(h, sign):
        yc = h.y0 + (h.y1 - h.y0) * xs / x_merge
        cos = x_merge / np.hypot(x_merge, h.y1 - h.y0)
        return yc + sign * h.half_width / cos
    lo, hi = edge(a, +1).max() + 2.0, edge(b, -1).min() - 2.0
    if hi - lo < 2.0:
        raise RuntimeError(f"gap between {a.name} and {b.name} is too narrow up to x={x_end}")
    return [2.0, float(x_end), float(lo), float(hi), -5.0, float(zmax + 5.0)]


def _check_empty(muscle, boxes, step: float = 0.5) -> None:
    """Raise if any part of the muscle lies in one of the gap boxes."""
    pts = np.asarray(muscle.points)
    for b in boxes:
        inside = np.all((pts >= b[0::2]) & (pts <= b[1::2]), axis=1)
        if inside.any():
            raise RuntimeError(f"muscle vertices inside gap box {b}")
        g = np.stack(np.meshgrid(*[np.arange(b[2 * k], b[2 * k + 1] + 1e-9, step) for k in range(3)],
                                 indexing="ij"), -1).reshape(-1, 3)
        probe = pv.PolyData(g).compute_implicit_distance(muscle)["implicit_distance"]
        if np.min(probe) <= 0:
            raise RuntimeError(f"gap box {b} holds points inside the muscle")


def _multi_head_case(name, description, heads, belly, x_merge, start_bones, end_bone, blend,
                     spacing, segments, gap_x, spread=0.75, triangles=14000, fillet=FILLET):
    field = _field(heads, belly, x_merge, fillet=fillet)
    ymax = max(max(abs(h.y0) + h.half_width for h in heads), max(belly.half_widths)) + 2
    zmax = max(max(2 * h.half_height for h in heads), 2 * max(belly.half_heights)) + 2
    muscle = implicit_surface(field, (0.0, belly.length, -ymax, ymax, -2.0, zmax), spacing,
                              target_triangles=triangles)
    muscle = flatten_beyond(muscle, (0.0, 0.0, 0.0), (-1.0, 0.0, 0.0))
    muscle = flatten_beyond(muscle, (belly.length, 0.0, 0.0), (1.0, 0.0, 0.0))

    inset = 6.0
    xs = np.linspace(inset, belly.length - inset, segments + 1)
    loc = SurfaceLocator(muscle)
    guides = []
    for plan in _guide_plan(heads, belly, x_merge, xs, blend, spread):
        above = np.column_stack([plan, np.full(len(plan), zmax + 10.0)])
        guides.append(loc.drop(above, (0.0, 0.0, -1.0)))

    # START areas: the heads' end faces on their bones, one ring per head.
    start = []
    for hi, h in enumerate(heads):
        bone = start_bones[h.bone]
        patches = contact_patches(muscle, bone, tol=0.05)
        patch = min(patches, key=lambda p: abs(p[:, 1].mean() - h.y0))
        start.append(SampleArea(bone, hull_outline(bone, patch, margin=2.0, n=24, normal=(1, 0, 0)),
                                note=f"START of head '{h.name}': its x=0 end face on START bone {h.bone}, "
                                     "ring 2 mm outside the contact", head=h.name))
    patch = contact_patches(muscle, end_bone, tol=0.05)[0]
    end = [SampleArea(end_bone, hull_outline(end_bone, patch, margin=2.0, n=28, normal=(1, 0, 0)),
                      note="END: the belly's x=L end face on the END bone, ring 2 mm outside the contact",
                      head="belly")]

    gap_boxes = [_gap_box(a, b, x_merge, gap_x, zmax) for a, b in zip(heads[:-1], heads[1:])]
    _check_empty(muscle, gap_boxes)

    head_guides, k = {}, 0
    for h in heads:
        head_guides[h.name] = list(range(k, k + len(h.guides)))
        k += len(h.guides)
    split_gaps = [head_guides[h.name][-1] for h in heads[:-1]]
    # Off the slices' x positions, so that no fibre vertex lies exactly on it.
    x_belly = 0.5 * (x_merge + belly.length) + 0.37
    return SampleCase(
        name=name, description=description, muscle=muscle, guides=guides, start=start, end=end,
        belly_plane=(np.array([x_belly, 0.0, float(belly.height(x_belly))]), np.array([1.0, 0.0, 0.0])),
        top_direction=np.array([0.0, 0.0, 1.0]),
        heads=head_guides, split_gaps=split_gaps,
        extra={"gap_boxes": gap_boxes,
               "gap_boxes_note": "axis-aligned boxes [xmin, xmax, ymin, ymax, zmin, zmax] of empty space "
                                 "between neighbouring heads; no fibre may pass through them",
               "merge_x": x_merge, "length": belly.length},
    )


def make_two_head_case(segments: int = 12) -> SampleCase:
    """Y-shaped two-headed muscle: two heads on one START bone, one belly on the END bone.

    Heads 18 mm wide and 14 mm thick start 22 mm apart at x=0 and converge;
    the open gap between them closes at about x=42, and the filleted union
    merges them into the belly, which is up to 34 mm wide and 22 mm thick
    and ends at x=150. Six guides: 0-2 on the left (-y) head, 3-5 on the right, so the
    split falls in guide gap 2.
    """
    heads = (Head("left", -20.0, -5.0, 9.0, 7.0, (-0.55, 0.0, 0.55)),
             Head("right", 20.0, 5.0, 9.0, 7.0, (-0.55, 0.0, 0.55)))
    belly = Belly(x_start=50.0, length=150.0, xs=(50, 70, 100, 130, 150),
                  half_widths=(15, 16.5, 17, 15, 12), half_heights=(9, 10.5, 11, 10, 8))
    start_bone = bone_box((-12.0, 0.0, -40.0, 40.0, -10.0, 26.0))
    end_bone = bone_box((150.0, 162.0, -26.0, 26.0, -10.0, 30.0))
    return _multi_head_case(
        "two_head",
        "Y-shaped two-headed muscle, 150 mm long: two heads (on one START bone, one area each) "
        "separated by an open gap 22 mm wide at the START that closes at x~42, merging into one belly "
        "that ends on one END area. 6 guides: 3 per head.",
        heads, belly, x_merge=80.0, start_bones=[start_bone], end_bone=end_bone,
        blend=(35.0, 100.0), spacing=1.25, segments=segments,
        gap_x=30.0)


def make_four_head_case(segments: int = 12) -> SampleCase:
    """Four heads (two per START bone) merging into one belly (thesis fig. 7.2).

    The outer heads carry one guide each and the inner heads two, so that,
    as in the thesis, the outer heads end up with fewer fibres (split
    segments are halved equally). Splits fall in guide gaps 0, 2 and 4.
    """
    heads = (Head("outer_left", -48.0, -15.0, 8.0, 6.0, (0.0,), bone=0),
             Head("inner_left", -16.0, -5.0, 8.0, 6.0, (-0.5, 0.5), bone=0),
             Head("inner_right", 16.0, 5.0, 8.0, 6.0, (-0.5, 0.5), bone=1),
             Head("outer_right", 48.0, 15.0, 8.0, 6.0, (0.0,), bone=1))
    belly = Belly(x_start=62.0, length=170.0, xs=(62, 85, 120, 150, 170),
                  half_widths=(21, 23, 21, 17, 14), half_heights=(8, 10, 11, 10, 8))
    bones = [bone_box((-12.0, 0.0, -66.0, -2.0, -10.0, 22.0)),
             bone_box((-12.0, 0.0, 2.0, 66.0, -10.0, 22.0))]
    end_bone = bone_box((170.0, 182.0, -26.0, 26.0, -10.0, 30.0))
    return _multi_head_case(
        "four_head",
        "Four-headed muscle, 170 mm long (thesis fig. 7.2): four heads on two START bones (two areas "
        "per bone), 16 mm apart at the START, their gaps closing at x~45, merging into one belly on one "
        "END area. 6 guides: 1, 2, 2, 1 on the heads from -y to +y, "
        "so the outer heads get fewer fibres.",
        heads, belly, x_merge=95.0, start_bones=bones, end_bone=end_bone,
        blend=(45.0, 115.0), spacing=1.3, segments=segments, spread=0.8,
        gap_x=20.0, triangles=16000)
