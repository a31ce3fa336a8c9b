"""Line attachments (ours, not the thesis's): muscles that insert along a bony line.

Many muscles insert along a line, not over a patch: the linea aspera, the
gluteal tuberosity, a crest. Cut as a ring, a line of landmarks gives a
jagged band wider than the line, and the matching bunches the fibres where
the line is nearest. Here a line attachment is

* a **band** of a given width on the bone along the line
  (:func:`cut_band`): every bone point within half the width of the line,
  cut exactly at that distance, on the face of the bone the line lies on;
* reached **in order**: the fibres' ends are spread along the line's whole
  length in the order they come across the muscle, and across the band by
  their order the other way (:func:`line_targets`), so they do not cross.

An outline is a line when it says so (an open Slicer Curve, ``"line": true``
in ``case.json``) or when it is far thinner than long
(:func:`looks_like_line`, with the notice ``outline-is-line``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyvista as pv

from musclegui.core.mesh.closest import cell_locator, closest_points
from musclegui.core.errors import InputError
from musclegui.core.mesh.meshdata import face_normals, faces_of, signed_volume
from musclegui.core.mesh.planefit import principal_axes
from musclegui.core.mesh.polyline import arc_length, point_at

__all__ = ["LINE_RATIO", "LineBand", "looks_like_line", "line_path", "cut_band", "line_targets",
           "cached_band", "is_line", "line_attachment", "cut_attachment"]

#: An outline whose points spread less than this fraction of their length across is a line.
LINE_RATIO = 0.1
#: Samples of the line per band width, for the distance that cuts the band.
_SAMPLES_PER_WIDTH = 20
#: The band's triangles are refined to this fraction of its width before the cut.
_REFINE = 0.25
#: Ends are put at most this fraction of the half-width off the line (they stay inside the band).
_ACROSS_USE = 0.8


@dataclass
class LineBand:
    """A line attachment's band and the line it follows.

    Attributes
    ----------
    mesh : pyvista.PolyData
        The band: triangles of the bone within ``width / 2`` of the line.
    path : (k, 3) ndarray
        The line, on the bone, densely sampled, in the order given.
    arc : (k,) ndarray
        Arc length along ``path``.
    normal : (k, 3) ndarray
        The bone's outward normal at each path point.
    width : float
    """

    mesh: pv.PolyData
    path: np.ndarray
    arc: np.ndarray
    normal: np.ndarray
    width: float

    @property
    def length(self) -> float:
        return float(self.arc[-1])


def extents(points: np.ndarray) -> tuple[float, float]:
    """Length and width of a point set: its spread along its first and second principal axes."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(pts) < 2:
        return 0.0, 0.0
    centre, axes = principal_axes(pts)
    local = (pts - centre) @ axes[:2].T
    spread = np.ptp(local, axis=0)
    return float(spread[0]), float(spread[1])


def looks_like_line(outline: np.ndarray, ratio: float = LINE_RATIO) -> bool:
    """Whether an outline is far thinner than long: its width under ``ratio`` times its length.

    The width and length are the spread of its points across and along
    their principal axes (:func:`extents`), so a ring drawn round a thin
    crest and a row of landmarks along it both count.
    """
    length, width = extents(outline)
    return length > 0 and width < ratio * length


def line_path(outline: np.ndarray, ordered: bool) -> np.ndarray:
    """The line an outline stands for, as an ordered polyline.

    Parameters
    ----------
    outline : (k, 3) array
    ordered : bool
        The points are given along the line (an open curve the user drew):
        kept in that order. Otherwise they are sorted along the main axis;
        a ring drawn round the line (points that go out along one side and
        back along the other) is averaged into its middle line.
    """
    pts = np.asarray(outline, dtype=float).reshape(-1, 3)
    if ordered or len(pts) < 3:
        return pts
    centre, axes = principal_axes(pts)
    along = (pts - centre) @ axes[0]
    order = np.argsort(along, kind="stable")
    k = len(pts)
    across = (pts - centre) @ axes[1]
    # Points along the line, in any order (landmarks): they spread across less than they lie apart
    # along it, and sorting them gives the line. A ring drawn round the line has points on both of
    # its sides, nearer each other along it than across: those are averaged instead.
    spacing = float(np.median(np.diff(np.sort(along)))) if k > 1 else 0.0
    if np.ptp(across) <= spacing:
        return pts[order]
    # A ring round the line: average the points in bins along it.
    bins = max(2, k // 2)
    edges = np.linspace(along.min(), along.max(), bins + 1)
    which = np.clip(np.searchsorted(edges, along, side="right") - 1, 0, bins - 1)
    counts = np.bincount(which, minlength=bins)
    sums = np.stack([np.bincount(which, weights=pts[:, j], minlength=bins) for j in range(3)], axis=1)
    return sums[counts > 0] / counts[counts > 0, None]


def cut_band(bone: pv.PolyData, path: np.ndarray, width: float, label: str = "line") -> LineBand:
    """The band of ``bone`` within ``width / 2`` of the line ``path``.

    The line is laid onto the bone and sampled densely; the bone's
    triangles near it, on the face it lies on, are refined and clipped at
    zero of (distance to the line - width / 2) with ``vtkClipPolyData``, so
    the band's edges run at the set distance, with round ends.

    Raises
    ------
    InputError
        When the line has no length or no bone triangle lies near it.
    """
    from musclegui.core.method.cut import _clip_below_zero, _refine_near  # the ring cut's own refinement and clip

    tri = bone if bone.is_all_triangles else bone.triangulate()
    points, faces = np.asarray(tri.points, dtype=float), faces_of(tri)
    locator = cell_locator(tri)
    path = np.asarray(path, dtype=float).reshape(-1, 3)
    snapped, _, _ = closest_points(locator, path)
    arc = arc_length(snapped)
    if len(snapped) < 2 or arc[-1] <= 0:
        raise InputError("the line attachment has no length: its points coincide", label)
    step = width / _SAMPLES_PER_WIDTH
    dense = point_at(snapped, np.linspace(0.0, arc[-1], max(2, int(np.ceil(arc[-1] / step)) + 1)), arc)
    dense, cells, _ = closest_points(locator, dense)
    # The bone's outward normal at each line point (the bone is closed and repaired: outward when its
    # volume is positive).
    outward = face_normals(points, faces) * (1.0 if signed_volume(points, faces) >= 0 else -1.0)
    corners = points[faces]
    line_normal = outward[cells]
    from scipy.spatial import cKDTree  # here: the window imports this module (is_line) and needs no scipy

    tree = cKDTree(dense)
    half = 0.5 * width
    centre = corners.mean(axis=1)
    radius = np.linalg.norm(corners - centre[:, None], axis=2).max(axis=1)
    dist, near = tree.query(centre)
    # The face the line lies on: a thin crest's far face is within the width too.
    facing = np.einsum("ij,ij->i", outward, line_normal[near]) > 0.2
    keep = (dist < radius + half) & facing
    if not keep.any():
        raise InputError(f"no part of the bone lies within {half:.3g} of the line attachment", label)
    soup = _refine_near(corners[keep], tree, _REFINE * width, half)
    d, _ = tree.query(soup.reshape(-1, 3))
    band = _clip_below_zero(soup, d - half).clean()
    if band.n_cells == 0:
        raise InputError(f"no part of the bone lies within {half:.3g} of the line attachment", label)
    dense_arc = arc_length(dense)
    return LineBand(band.triangulate(), dense, dense_arc, line_normal, float(width))


def cached_band(bone: pv.PolyData, path: np.ndarray, width: float, label: str, cache=None) -> LineBand:
    """:func:`cut_band`, kept in ``cache`` (its ``cut`` store) by the content of bone, line and width."""
    if cache is None:
        return cut_band(bone, path, width, label)
    from musclegui.core.cache import array_key

    key = ("band", cache.mesh_key(bone), array_key(np.asarray(path, dtype=float)), float(width), label)
    kept = cache.get("cut", key, lambda: cut_band(bone, path, width, label))
    return LineBand(kept.mesh.copy(deep=True), kept.path, kept.arc, kept.normal, kept.width)


def _spread(values: np.ndarray) -> np.ndarray:
    """Values mapped onto [0, 1] by their least and greatest (0.5 when they are all equal)."""
    lo, hi = values.min(), values.max()
    if hi - lo <= 1e-12 * max(abs(hi), abs(lo), 1.0):
        return np.full(len(values), 0.5)
    return (values - lo) / (hi - lo)


def line_targets(p1: np.ndarray, band: LineBand, locator=None) -> np.ndarray:
    """Attachment points on a line band for fibre ends ``p1``, spread along it in order.

    Each end's place along the line is its position along the line's chord
    among all the ends, stretched over the line's whole length; its place
    across the band is its position across the line among the ends,
    stretched over :data:`_ACROSS_USE` of the half-width on either side. So
    the ends keep the order they come in, along and across, cover the whole
    line and do not cross. The point is then laid onto the band.

    Parameters
    ----------
    p1 : (F, 3) array
        The fibre ends attached to this line.
    band : LineBand
    locator : vtkAbstractCellLocator, optional
        Of ``band.mesh``.

    Returns
    -------
    (F, 3) ndarray
    """
    p1 = np.asarray(p1, dtype=float).reshape(-1, 3)
    if not len(p1):
        return np.empty((0, 3))
    chord = band.path[-1] - band.path[0]
    chord /= max(float(np.linalg.norm(chord)), 1e-300)
    s = _spread(p1 @ chord) * band.length
    at = point_at(np.column_stack([band.path, band.normal]), s, band.arc)
    base, normal = at[:, :3], at[:, 3:]
    tangent = np.gradient(band.path, axis=0)
    tangent = point_at(tangent, s, band.arc)
    across = np.cross(normal, tangent)
    across /= np.maximum(np.linalg.norm(across, axis=1, keepdims=True), 1e-300)
    w = (_spread(np.einsum("ij,ij->i", p1 - base, across)) * 2.0 - 1.0) * _ACROSS_USE * 0.5 * band.width
    targets = base + w[:, None] * across
    locator = locator if locator is not None else cell_locator(band.mesh)
    return closest_points(locator, targets)[0]


def is_line(outline, bone, line: bool | None) -> bool:
    """Whether an area is attached along a line: it says so (``line``), or its outline is far thinner than long.

    An area needs an outline of at least 2 points and a bone to be a line.
    """
    if outline is None or bone is None or len(outline) < 2:
        return False
    if line is not None:
        return bool(line)
    return looks_like_line(outline)


def line_attachment(bone: pv.PolyData, outline: np.ndarray, label: str, line: bool | None, width: float,
                    unit: str = "mm", cache=None) -> tuple[LineBand, str | None]:
    """The band of a line attachment, and the ``outline-is-line`` notice's text when its shape decided it.

    Raises
    ------
    InputError
        Naming the area (``label``) when no band can be cut.
    """
    band = cached_band(bone, line_path(outline, ordered=line is True), width, label, cache)
    note = None
    if line is None:
        length, across = extents(outline)
        note = (f"{label}: its outline is {length:.3g} {unit} long and {across:.2g} {unit} across, under a "
                f"tenth of its length, so it is taken as a line attachment: the fibres end along a {width:.3g} "
                f"{unit} band on the bone, spread over its length in order. To cut it as a ring instead, set "
                f"\"line\": false for this area in the case's case.json (in the application: the area's "
                f"context menu, Line attachment)")
    return band, note


def cut_attachment(bone: pv.PolyData | None, outline: np.ndarray, label: str, line: bool | None, width: float):
    """The area of an outline, as the engine will use it: a line's band, or the ring cut out of the bone.

    For the application's cut, which shows the area before any run: the
    same rule as :func:`musclegui.core.decompose`'s stage 1.

    Returns
    -------
    musclegui.core.method.areas.AreaCut
    """
    from musclegui.core.method.areas import AreaCut, cut_out_area
    from musclegui.core.errors import Notice

    if is_line(outline, bone, line):
        band, note = line_attachment(bone, outline, label, line, width)
        return AreaCut(band.mesh, notices=[Notice("outline-is-line", note)] if note else [])
    return cut_out_area(bone, outline, label=label)
