"""A fan-shaped muscle lying in a concave bone (iliacus-like), curved along its length.

The START bone is a bowl: a 6 mm thick piece of a spherical shell of inner
radius R = 160 mm around a centre C above it. The muscle lies on the bowl's
concave (inner) face and is described in coordinates that follow the sphere:
``s``, arc length (at radius R) along a great circle in the x-z plane;
``w``, arc length across it; ``t``, depth in from the sphere towards C. It is
a fan in (s, w), 90 mm wide at the START and 18 mm at the END 150 mm on,
12-17 mm thick, with a rounded-rectangle cross-section. Its bottom lies on
the sphere up to about s = 90 and then lifts off (7 mm by the END), as the
iliacus leaves the fossa. Following the sphere (150 mm of arc at R = 160 mm
is 54 degrees), its top turns towards C by about 37 degrees between its
first and last guide segments (less than the arc: the top rises as the
muscle thickens at the START and falls as it thins at the END): a chord
from its middle to its END runs outside it, above its top (concave) face.

* START: the bowl, a ring 2 mm outside where the muscle's broad part lies on it.
* END: a block whose face lies 5 mm beyond the muscle's flat END tip (the
  tip is cut by the sphere's radial plane); the END ring on it is 1.5 mm
  outside the tip's outline, so the whole area lies 5.0-5.3 mm off the muscle.
"""

from __future__ import annotations

import numpy as np
import pyvista as pv
from scipy.interpolate import PchipInterpolator

from musclegui.core.angles import to_degrees
from musclegui.core.method.areas import cut_out_area
from musclegui.core.mesh.meshdata import faces_of

from .case import SampleArea, SampleCase
from .geometry import (SurfaceLocator, flatten_beyond, implicit_surface, make_polydata, oriented_box,
                       rounded_box_2d, smooth_intersection, smoothstep, thick_sheet)
from .outlines import contact_patches, hull_outline

#: Sphere radius (mm) of the bowl's concave face, and the bowl's thickness.
RADIUS, BOWL_THICKNESS = 160.0, 6.0
#: The sphere's centre: the bowl's lowest inner point is the origin.
CENTRE = np.array([0.0, 0.0, RADIUS])
#: Muscle length (arc length along the bowl, mm).
LENGTH = 150.0
#: Half width across and thickness (mm) along s (monotone cubic between).
_SS = (0.0, 30.0, 70.0, 110.0, LENGTH)
_HALF_WIDTH = (45.0, 45.0, 32.0, 16.0, 9.0)
_THICKNESS = (12.0, 14.0, 17.0, 15.0, 12.0)
#: Lift of the bottom off the sphere: 0 up to LIFT_FROM, LIFT at the END.
LIFT_FROM, LIFT = 80.0, 7.0
#: How far (mm) the shape reaches past the sphere and the END plane before it is pressed onto them.
_OVERSHOOT = 0.8
#: Gap (mm) between the END tip and the END block's face; the END ring's margin around the tip.
END_GAP, END_MARGIN = 5.0, 1.5
#: The bowl's extent in (s, w), mm: beyond the muscle's contact by 10 mm or more.
BOWL_S, BOWL_W = (-16.0, 108.0), 58.0


def _width(s):
    return PchipInterpolator(_SS, _HALF_WIDTH)(np.clip(s, _SS[0], _SS[-1]))


def _thickness(s):
    return PchipInterpolator(_SS, _THICKNESS)(np.clip(s, _SS[0], _SS[-1]))


def _lift(s):
    return LIFT * smoothstep(s, LIFT_FROM, LENGTH - 10.0)


def sphere_coords(p):
    """(s, w, t) of points (..., 3): along, across (arc lengths at RADIUS) and depth in from the sphere."""
    d = np.asarray(p, dtype=np.float64) - CENTRE
    r = np.linalg.norm(d, axis=-1)
    alpha = np.arctan2(d[..., 0], -d[..., 2])
    beta = np.arctan2(d[..., 1], np.hypot(d[..., 0], d[..., 2]))
    return RADIUS * alpha, RADIUS * beta, RADIUS - r


def sphere_point(s, w, t):
    """Inverse of :func:`sphere_coords`."""
    a, b = np.asarray(s) / RADIUS, np.asarray(w) / RADIUS
    r = RADIUS - np.asarray(t)
    return CENTRE + r[..., None] * np.stack([np.cos(b) * np.sin(a), np.sin(b), -np.cos(b) * np.cos(a)], axis=-1)


def _field(X, Y, Z):
    s, w, t = sphere_coords(np.stack([X, Y, Z], axis=-1))
    W, T, lift = _width(s), _thickness(s), _lift(s)
    # The bottom reaches _OVERSHOOT past the sphere (pressed onto it
    # afterwards) where the muscle lies on the bowl; where it has lifted off
    # by more than that, the bottom is the lifted one.
    bottom = lift - _OVERSHOOT
    top = lift + T
    f = rounded_box_2d(w, t - 0.5 * (bottom + top), W, 0.5 * (top - bottom), 4.0)
    # The START edge is a shallow arc in plan (the lateral parts start later), rounded off.
    f = smooth_intersection(f, 6.0 * (w / 45.0) ** 2 - s, 6.0)
    return smooth_intersection(f, s - LENGTH - _OVERSHOOT, 1.0)


def _onto_sphere(muscle):
    """Move vertices beyond the bowl's sphere radially back onto it (the bowl is below them)."""
    p = np.array(muscle.points, dtype=np.float64)
    d = p - CENTRE
    r = np.linalg.norm(d, axis=1)
    out = r > RADIUS
    p[out] = CENTRE + d[out] * (RADIUS / r[out])[:, None]
    return make_polydata(p, faces_of(muscle))


def _bowl(step: float = 4.0):
    """The START bone: a piece of spherical shell over BOWL_S x (-BOWL_W, BOWL_W), inner face at RADIUS."""
    ns = int(np.ceil((BOWL_S[1] - BOWL_S[0]) / step))
    nw = int(np.ceil(2 * BOWL_W / step))
    S, W = np.meshgrid(np.linspace(*BOWL_S, ns + 1), np.linspace(-BOWL_W, BOWL_W, nw + 1), indexing="ij")
    return thick_sheet(sphere_point(S, W, np.zeros_like(S)), sphere_point(S, W, np.full_like(S, -BOWL_THICKNESS)))


def _bowl_outline(bowl, patch, margin, n):
    """A convex ring ``margin`` mm outside the contact patch, drawn in the bowl's (s, w) chart.

    :func:`.outlines.hull_outline` draws its ring in one plane, which on a
    bowl this curved would pass under the concave face at the sides and land
    on the convex one; in the (s, w) chart (arc lengths on the sphere, so
    about mm) the ring is drawn flat, and then put back onto the sphere and
    the bowl's facets.
    """
    s, w, _ = sphere_coords(patch)
    chart = np.column_stack([s, w, np.zeros_like(s)])
    flat = pv.Plane(center=(0.5 * (s.min() + s.max()), 0.0, 0.0), direction=(0, 0, 1),
                    i_size=4 * (np.ptp(s) + 10), j_size=4 * (np.ptp(w) + 10), i_resolution=1, j_resolution=1)
    ring = hull_outline(flat.triangulate(), chart, margin=margin, n=n, normal=(0, 0, 1))
    return SurfaceLocator(bowl).project(sphere_point(ring[:, 0], ring[:, 1], np.zeros(len(ring))))


def _end_frame():
    """Unit normal of the END plane (out of the tip) and the frame of the END block."""
    a = LENGTH / RADIUS
    n = np.array([np.cos(a), 0.0, np.sin(a)])
    return n, np.array([n, [0.0, 1.0, 0.0], [-np.sin(a), 0.0, np.cos(a)]])


def _guides(muscle, n_guides, segments, spread):
    """Guides on the top face: at fixed fractions of the width, found by rays from C outwards.

    A ray from the centre out through (s, w) meets the top face (the one
    facing C) first; the hit is snapped onto the triangles.
    """
    loc = SurfaceLocator(muscle)
    ss = np.linspace(8.0, LENGTH - 6.0, segments + 1)
    out = []
    for f in np.linspace(-spread, spread, n_guides):
        pts = []
        for s in ss:
            target = sphere_point(s, f * _width(s), 0.0)
            hit, _ = loc.first_hit(CENTRE, target - CENTRE, 2 * RADIUS)
            if hit is None:
                raise RuntimeError(f"fan: no top surface at s={s:.1f}")
            pts.append(hit)
        out.append(loc.project(np.array(pts)))
    return out


def _turn_degrees(guide):
    """Angle (degrees) between a guide's first and last segment."""
    a, b = guide[1] - guide[0], guide[-1] - guide[-2]
    return float(to_degrees(np.arccos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1.0, 1.0))))


def make_fan_case(segments: int = 14, guides: int = 6) -> SampleCase:
    """Build the fan sample: broad START in a bowl, narrow END 5 mm short of a block.

    Parameters
    ----------
    segments : int
        Segments per guide (at least 12: the muscle is curved, and the
        method's top and bottom layers lie on the surface only at the guide
        stations).
    guides : int
        Number of guides, spread over 76 % of the width.

    Returns
    -------
    SampleCase
    """
    s_box = sphere_point(np.array([0.0, 0.0, LENGTH, LENGTH]), np.zeros(4), np.array([0.0, 30.0, 0.0, 30.0]))
    lo = np.minimum(s_box.min(axis=0), [0.0, 0.0, 0.0]) - 2.0
    hi = s_box.max(axis=0) + 2.0
    ymax = max(_HALF_WIDTH) + 2.0
    muscle = implicit_surface(_field, (lo[0], hi[0], -ymax, ymax, lo[2] - 1.0, hi[2]), 1.3,
                              target_triangles=11500)
    muscle = _onto_sphere(muscle)
    n_end, frame = _end_frame()
    muscle = flatten_beyond(muscle, CENTRE, n_end)

    bowl = _bowl()
    patch = contact_patches(muscle, bowl, tol=0.05)[0]
    patch_s = sphere_coords(patch)[0]
    ring0 = _bowl_outline(bowl, patch, margin=2.0, n=36)

    # The END tip: the flat face on the radial plane, its centre, and the block 5 mm beyond it.
    mp = np.asarray(muscle.points)
    tip = mp[np.abs((mp - CENTRE) @ n_end) < 1e-9]
    centre = 0.5 * (tip.min(axis=0) + tip.max(axis=0))
    block = oriented_box(centre + END_GAP * n_end, frame, (0.0, 14.0, -20.0, 20.0, -14.0, 14.0), spacing=2.0)
    ring1 = hull_outline(block, tip, margin=END_MARGIN, n=24, normal=n_end)
    loc = SurfaceLocator(muscle)
    end_patch = cut_out_area(block, ring1).mesh
    _, _, d_ring = loc.closest(ring1)
    _, _, d_patch = loc.closest(np.asarray(end_patch.points, dtype=np.float64))
    gap_min = float(min(d_ring.min(), d_patch.min()))
    gap_max = float(max(d_ring.max(), d_patch.max()))

    guide_list = _guides(muscle, guides, segments, 0.76)
    turn = _turn_degrees(guide_list[guides // 2])
    # Past where the START area ends under the muscle (it lies on the bowl to about 93 mm): fibres
    # that start beyond a belly plane nearer the START would not cross it.
    s_belly = 0.7 * LENGTH + 0.37
    mid_t = float(_lift(s_belly) + 0.5 * _thickness(s_belly))
    return SampleCase(
        name="fan",
        description=("Fan-shaped muscle (iliacus-like) lying in a concave bowl (6 mm thick piece of a sphere of "
                     f"radius {RADIUS:.0f} mm): 90 mm wide at its START, 18 mm at its END {LENGTH:.0f} mm on, 12-17 mm "
                     f"thick, its midline turning by {turn:.0f} deg with the bowl; the END tip stops {END_GAP:.0f} mm "
                     f"short of a block. {guides} guides of {segments} segments on the top (concave) face."),
        muscle=muscle, guides=guide_list,
        start=[SampleArea(bowl, ring0, note="START: the bowl's concave face under the muscle's broad part, ring "
                                            "2 mm outside the contact")],
        end=[SampleArea(block, ring1, note=f"END: a block face {END_GAP:.0f} mm beyond the muscle's flat END tip, "
                                           f"ring {END_MARGIN} mm outside the tip's outline")],
        belly_plane=(sphere_point(np.array(s_belly), np.array(0.0), np.array(mid_t)),
                     np.array([np.cos(s_belly / RADIUS), 0.0, np.sin(s_belly / RADIUS)])),
        # The top faces C; halfway along, that direction is within 23 deg of every top normal's plane.
        top_direction=np.array([-np.sin(0.5 * LENGTH / RADIUS), 0.0, np.cos(0.5 * LENGTH / RADIUS)]),
        extra={"insertion_gap_mm": round(gap_min, 3), "insertion_gap_max_mm": round(gap_max, 3),
               "midline_turn_deg": round(turn, 2),
               "bowl": {"centre": CENTRE.tolist(), "radius": RADIUS, "thickness": BOWL_THICKNESS},
               "contact_s_max": round(float(patch_s.max()), 2),
               "length": LENGTH},
    )
