"""Arc length along polylines, points at a given arc length, and resampling at equal spacing.

One implementation for guides, outlines, suggested guides and fibres, so
that every stage measures a polyline the same way.
"""

from __future__ import annotations

import numpy as np

__all__ = ["arc_length", "point_at", "resample", "polylines_of"]


def arc_length(points: np.ndarray) -> np.ndarray:
    """Cumulative arc length at every vertex, 0 at the first.

    Parameters
    ----------
    points : (k, d) or (F, k, d) ndarray
        One polyline, or F polylines of k vertices each. Only the first three
        columns are measured (further columns, e.g. a parameter, ride along).

    Returns
    -------
    (k,) or (F, k) ndarray
    """
    p = np.asarray(points, dtype=float)
    seg = np.linalg.norm(np.diff(p[..., :3], axis=-2), axis=-1)
    return np.concatenate([np.zeros(seg.shape[:-1] + (1,)), np.cumsum(seg, axis=-1)], axis=-1)


def point_at(points: np.ndarray, s, arc: np.ndarray | None = None) -> np.ndarray:
    """Points of one polyline at arc lengths ``s`` (linear between vertices).

    Parameters
    ----------
    points : (k, d) ndarray
        Every column is interpolated.
    s : float or (n,) array_like
        Arc lengths from the first vertex; values beyond the ends give the ends.
    arc : (k,) ndarray, optional
        :func:`arc_length` of ``points`` when the caller has it already.

    Returns
    -------
    (n, d) ndarray
    """
    p = np.asarray(points, dtype=float)
    arc = arc_length(p) if arc is None else arc
    s = np.atleast_1d(np.asarray(s, dtype=float))
    return np.column_stack([np.interp(s, arc, p[:, k]) for k in range(p.shape[1])])


def resample(points: np.ndarray, count: int, closed: bool = False) -> np.ndarray:
    """``count`` points at equal arc length along a polyline.

    Parameters
    ----------
    points : (k, d) array_like
        At least 2 points. Only the first three columns are measured.
    count : int
        Number of points wanted (at least 2 for an open polyline).
    closed : bool
        Treat ``points`` as a ring (the first point not repeated at the end):
        the result starts at the first point and does not repeat it.

    Returns
    -------
    (count, d) ndarray
        The new points lie on the old chords. An open polyline keeps its end
        points exactly; one of zero length gives its point ``count`` times.
    """
    p = np.asarray(points, dtype=float)
    if closed:
        p = np.vstack([p, p[:1]])
    arc = arc_length(p)
    out = point_at(p, np.linspace(0.0, arc[-1], count, endpoint=not closed), arc)
    out[0] = p[0]
    if not closed:
        out[-1] = p[-1]
    return out


def polylines_of(poly) -> list[np.ndarray]:
    """The points of each line cell of a PolyData, in cell order (float64 copies).

    Taken from VTK's offsets and connectivity arrays in one split, with no
    loop over the cells; a PolyData without lines gives [].
    """
    from vtkmodules.util.numpy_support import vtk_to_numpy

    cells = poly.GetLines()
    if cells is None or cells.GetNumberOfCells() == 0:
        return []
    offsets = vtk_to_numpy(cells.GetOffsetsArray()).astype(np.int64)
    connectivity = vtk_to_numpy(cells.GetConnectivityArray()).astype(np.int64)
    points = np.asarray(poly.points, dtype=float)[connectivity]
    return np.split(points, offsets[1:-1])
