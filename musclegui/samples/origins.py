"""A muscle with two origins and a line insertion: one broad belly, two START areas, an edge on a shaft.

The muscle is an implicit shape meshed by marching cubes (see :mod:`.geometry`):
a flat, broad slab along +x with a flat bottom (z=0) and its top facing +z,
thick at the START (x=0) and thinning towards the END to an edge 3.5 mm
thick that lies along a cylindrical bone (a shaft whose axis runs across
the muscle, tilted 10 degrees out of the muscle's plane).

* START 0: most of the START end face lies flat on a block bone (ring 2 mm
  outside the contact, as in the other samples).
* START 1: the lateral (+y) part of the START end stops 2.5 mm short of that
  plane and does not reach a bone at all; a second block sits behind it with
  its face 6.5 mm back, and the area on it is 20 % of the two origins' total.
  The fibres of that lateral part are the natural ones to go there.
* END: the thin edge is pressed onto the shaft (vertices that reach into it
  are moved out onto it), and the END "outline" is an open polyline of 11
  landmarks along the middle of that edge on the shaft: a line insertion.
  The shaft's tilt makes that line a shallow curve, not a straight line.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import PchipInterpolator

from musclegui.core.angles import to_radians
from musclegui.core.method.areas import cut_out_area
from musclegui.core.mesh.meshdata import faces_of
from musclegui.core.mesh.polyline import resample

from .case import SampleArea, SampleCase
from .geometry import (SurfaceLocator, bone_box, bone_cylinder, flatten_beyond, implicit_surface, make_polydata,
                       rounded_box_2d, smooth_intersection, smoothstep)
from .outlines import contact_patches, hull_outline

#: Length at the midline (mm): the edge touches the shaft at x=LENGTH, y=0.
LENGTH = 130.0
#: Plan half width and half thickness (mm) along x (monotone cubic between).
_XS = (0.0, 30.0, 60.0, 100.0, LENGTH)
_HALF_WIDTH = (34.0, 37.0, 38.0, 37.0, 36.0)
_HALF_HEIGHT = (7.0, 8.0, 7.5, 4.0, 1.75)
#: How far (mm) the shape reaches into the START plane and the shaft before it is pressed onto them.
_OVERSHOOT = 0.8

#: The lateral part (y > Y_STEP + 2) ends this far (mm) short of the START plane.
Y_STEP, LATERAL_SETBACK = 14.0, 2.5
#: How far (mm) behind the lateral part's end face the second origin's bone face lies.
SMALL_ORIGIN_GAP = 6.5
#: START bone 0 ends at y = Y_STEP + 3 (room for the ring 2 mm outside the
#: contact); bone 1 starts 2 mm beyond it.
BONE0_Y, BONE1_Y = Y_STEP + 3.0, Y_STEP + 5.0
#: Share of the two origins' area that the small one gets.
SMALL_SHARE = 0.2

#: Shaft radius (mm) and tilt of its axis out of the muscle's plane (degrees).
SHAFT_RADIUS, SHAFT_TILT = 10.0, 10.0
#: Landmarks of the line insertion: how many, and their y range (mm).
LINE_POINTS, LINE_Y = 11, 30.0
#: Half width (mm) of the band along the line that the insertion covers.
LINE_BAND = 3.0


def _width(x):
    return PchipInterpolator(_XS, _HALF_WIDTH)(np.clip(x, _XS[0], _XS[-1]))


def _height(x):
    return PchipInterpolator(_XS, _HALF_HEIGHT)(np.clip(x, _XS[0], _XS[-1]))


def _shaft():
    """Centre and unit axis of the shaft: through (LENGTH + R, 0, edge middle), tilted about x."""
    t = to_radians(SHAFT_TILT)
    return (np.array([LENGTH + SHAFT_RADIUS, 0.0, _HALF_HEIGHT[-1]]),
            np.array([0.0, np.cos(t), np.sin(t)]))


def _axis_distance(p, centre, axis):
    """Distance of points (..., 3) to the shaft's axis, and the foot of each on it."""
    d = p - centre
    foot = centre + (d @ axis)[..., None] * axis
    return np.linalg.norm(p - foot, axis=-1), foot


def _field(X, Y, Z):
    centre, axis = _shaft()
    W, H = _width(X), _height(X)
    f = rounded_box_2d(Y, Z - H, W, H, 4.0)
    # START end: at x = -overshoot (pressed onto x=0 afterwards) except the
    # lateral part, which stops LATERAL_SETBACK short of the plane.
    start = -_OVERSHOOT + (LATERAL_SETBACK + _OVERSHOOT) * smoothstep(Y, Y_STEP - 2.0, Y_STEP + 2.0)
    f = smooth_intersection(f, start - X, 1.0)
    # END: the slab runs on into the shaft and is cut by it.
    f = smooth_intersection(f, X - (LENGTH + 5.0), 1.0)
    p = np.stack([X, Y, Z], axis=-1)
    r, _ = _axis_distance(p, centre, axis)
    return smooth_intersection(f, (SHAFT_RADIUS - _OVERSHOOT) - r, 1.0)


def _onto_shaft(muscle):
    """Move the vertices that reach into the shaft radially out onto its (exact) cylinder.

    The analogue of :func:`.geometry.flatten_beyond` for the END: the part
    inside is a thin layer over the cylinder, so moving it out folds nothing.
    """
    centre, axis = _shaft()
    p = np.array(muscle.points, dtype=np.float64)
    r, foot = _axis_distance(p, centre, axis)
    inside = r < SHAFT_RADIUS
    p[inside] = foot[inside] + (p[inside] - foot[inside]) * (SHAFT_RADIUS / r[inside])[:, None]
    return make_polydata(p, faces_of(muscle))


def _rounded_rect(y_lo, y_hi, z_lo, z_hi, x, radius, n):
    """A rounded rectangle in the plane x = const, ``n`` points at equal arc length."""
    yc, zc = 0.5 * (y_lo + y_hi), 0.5 * (z_lo + z_hi)
    hy, hz = 0.5 * (y_hi - y_lo) - radius, 0.5 * (z_hi - z_lo) - radius
    # A circle of ``radius`` split into quadrants pushed out to the corners;
    # the jumps between quadrants are the straight sides.
    ang = np.linspace(0.0, 2 * np.pi, 400, endpoint=False)
    c, s = np.cos(ang), np.sin(ang)
    dense = np.column_stack([np.full_like(ang, x), yc + np.sign(c) * hy + radius * c,
                             zc + np.sign(s) * hz + radius * s])
    return resample(dense, n, closed=True)


def _polygon_area(ring):
    """Area of a planar ring lying in a plane x = const (shoelace in y, z)."""
    y, z = ring[:, 1], ring[:, 2]
    return 0.5 * abs(y @ np.roll(z, -1) - z @ np.roll(y, -1))


def _small_outline(bone, target_area, x, n=24):
    """The small origin's ring on its block's face: fixed in y, its height chosen to enclose ``target_area``.

    The face is flat, so the area the ring encloses on it is the polygon's
    area; bisection on the height finds the ring deterministically.
    """
    y_lo, y_hi = BONE1_Y + 1.5, _HALF_WIDTH[0] + 1.0
    zc = _HALF_HEIGHT[0]
    lo, hi = 4.0, 30.0
    for _ in range(60):
        h = 0.5 * (lo + hi)
        if _polygon_area(_rounded_rect(y_lo, y_hi, zc - h, zc + h, x, 4.0, n)) < target_area:
            lo = h
        else:
            hi = h
    return SurfaceLocator(bone).project(_rounded_rect(y_lo, y_hi, zc - h, zc + h, x, 4.0, n))


def _line_landmarks(shaft):
    """The line insertion: LINE_POINTS points on the shaft along the middle of the muscle's edge.

    Each lies where the plane z = (edge middle) meets the shaft on its -x
    side, at evenly spaced y, snapped onto the shaft's facets.
    """
    centre, axis = _shaft()
    ys = np.linspace(-LINE_Y, LINE_Y, LINE_POINTS)
    # Distance to the tilted axis of (x, y, zc) is sqrt((x - xc)^2 + (y sin t)^2).
    s = ys * np.sin(to_radians(SHAFT_TILT))
    xs = centre[0] - np.sqrt(SHAFT_RADIUS ** 2 - s ** 2)
    pts = np.column_stack([xs, ys, np.full_like(ys, centre[2])])
    return SurfaceLocator(shaft).project(pts)


def make_two_origin_case(segments: int = 12, guides: int = 6) -> SampleCase:
    """Build the two-origin sample: one belly, two START areas (80/20), a line insertion on a shaft.

    Parameters
    ----------
    segments : int
        Segments per guide (at least 10).
    guides : int
        Number of guides, spread over 78 % of the width.

    Returns
    -------
    SampleCase
        Muscle about 68-76 mm wide, 16 mm thick at most and 130 mm long at
        the midline; START bone 0 under most of the x=0 face, START bone 1
        behind the lateral part, END shaft across the thin edge.
    """
    zmax = 2 * max(_HALF_HEIGHT) + 2
    ymax = max(_HALF_WIDTH) + 2
    muscle = implicit_surface(_field, (-1.0, LENGTH + 4.0, -ymax, ymax, -1.0, zmax), 1.2,
                              target_triangles=11500)
    muscle = flatten_beyond(muscle, (0.0, 0.0, 0.0), (-1.0, 0.0, 0.0))
    muscle = _onto_shaft(muscle)

    centre, axis = _shaft()
    shaft = bone_cylinder(centre, axis, SHAFT_RADIUS, 110.0, around=60, along=30)
    bone0 = bone_box((-12.0, 0.0, -48.0, BONE0_Y, -10.0, 24.0))
    x1 = LATERAL_SETBACK - SMALL_ORIGIN_GAP
    bone1 = bone_box((x1 - 12.0, x1, BONE1_Y, 48.0, -10.0, 24.0))

    patch = contact_patches(muscle, bone0, tol=0.05)[0]
    ring0 = hull_outline(bone0, patch, margin=2.0, n=28, normal=(1, 0, 0))
    if ring0[:, 1].max() > BONE0_Y - 0.5 or np.abs(ring0[:, 0]).max() > 1e-9:
        raise RuntimeError("two_origin: the large origin's ring leaves its bone's face")
    area0 = cut_out_area(bone0, ring0).area
    ring1 = _small_outline(bone1, area0 * SMALL_SHARE / (1.0 - SMALL_SHARE), x1)
    area1 = cut_out_area(bone1, ring1).area
    gap = _min_gap(muscle, bone1, ring1)

    line = _line_landmarks(shaft)
    line_length = float(np.linalg.norm(np.diff(line, axis=0), axis=1).sum())

    xs = np.linspace(5.0, LENGTH - 6.0, segments + 1)
    loc = SurfaceLocator(muscle)
    guide_list = []
    for f in np.linspace(-0.78, 0.78, guides):
        above = np.column_stack([xs, f * _width(xs), np.full_like(xs, zmax + 10.0)])
        guide_list.append(loc.drop(above, (0.0, 0.0, -1.0)))

    total = area0 + area1
    start = [SampleArea(bone0, ring0, note="START 0 (large origin): the x=0 end face of all but the lateral part "
                                           "on a block bone, ring 2 mm outside the contact"),
             SampleArea(bone1, ring1, note=f"START 1 (small origin, {area1 / total:.0%} of the origins' area): "
                                           f"on a separate block {gap:.1f} mm behind the lateral (+y) part's end, "
                                           "which touches no bone")]
    end = [SampleArea(shaft, line, note=f"END: line insertion, an OPEN polyline of {LINE_POINTS} landmarks on the "
                                        "shaft along the muscle's thin edge (not a ring)")]
    return SampleCase(
        name="two_origin",
        description=("Broad flat muscle, 130 mm long and about 72 mm wide, one belly with two origins: most of "
                     "its START face on one block (80 % of the origin area) and a small area (20 %) on a second "
                     f"block {gap:.1f} mm behind its lateral part; it thins to a 3.5 mm edge inserting along a "
                     f"line on a cylindrical shaft (radius {SHAFT_RADIUS:.0f} mm, axis across the muscle). "
                     f"{guides} guides of {segments} segments on the top face."),
        muscle=muscle, guides=guide_list, start=start, end=end,
        belly_plane=(np.array([60.37, 0.0, float(_height(60.37))]), np.array([1.0, 0.0, 0.0])),
        top_direction=np.array([0.0, 0.0, 1.0]),
        extra={"line_attachments": [{"side": "end", "index": 0, "points": line.tolist(),
                                     "length_mm": round(line_length, 3), "band_width_mm": LINE_BAND}],
               "origin_shares": {"0": round(area0 / total, 3), "1": round(area1 / total, 3)},
               "origin_areas_mm2": {"0": round(area0, 2), "1": round(area1, 2)},
               "small_origin_gap_mm": round(gap, 3),
               "shaft": {"centre": centre.tolist(), "axis": axis.tolist(), "radius": SHAFT_RADIUS},
               "length": LENGTH},
    )


def _min_gap(muscle, bone, ring):
    """Smallest distance (mm) from the ring and the area it encloses on ``bone`` to the muscle."""
    cut = cut_out_area(bone, ring).mesh
    loc = SurfaceLocator(muscle)
    _, _, d_ring = loc.closest(ring)
    _, _, d_patch = loc.closest(np.asarray(cut.points, dtype=np.float64))
    return float(min(d_ring.min(), d_patch.min()))
