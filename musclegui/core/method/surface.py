"""Stages 2 and 3 (thesis 5.3, 5.4; docs/method.md): the top-surface fibre grid and its slice normals."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from musclegui.core.method import splines
from musclegui.core.errors import InputError


@dataclass
class TopGrid:
    """The top-surface fibres and the cross-splines they were taken from.

    Attributes
    ----------
    points : (N, M, 3) ndarray
        N = (n-1)*SS + 1 top fibres, M = m+1 slices.
    cross : splines.PiecewiseCubic
        One cross-spline per slice over the n guide vertices: batch shape (M,).
    seg : (M, N) int ndarray
        Cross-spline segment (guide gap) of every grid vertex.
    u : (M, N) float ndarray
        Local parameter of every grid vertex inside its segment.
    guide_column : (n,) int ndarray
        Top-fibre index of each guide fibre (``g * SS``).
    """

    points: np.ndarray
    cross: splines.PiecewiseCubic
    seg: np.ndarray
    u: np.ndarray
    guide_column: np.ndarray

    @property
    def n_fibres(self) -> int:
        return self.points.shape[0]

    def relocate(self, slices: np.ndarray, columns: np.ndarray, u: np.ndarray) -> None:
        """Move grid vertices to new parameters on their own cross-spline segment."""
        self.u[slices, columns] = u
        self.points[columns, slices] = evaluate_cross(self, slices, self.seg[slices, columns], u)


def _horner(c: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Segments with coefficients ``c`` (k, 4, 3) evaluated at local parameters ``u`` (k,)."""
    return c[:, 0] + u[:, None] * (c[:, 1] + u[:, None] * (c[:, 2] + u[:, None] * c[:, 3]))


def evaluate_cross(grid: TopGrid, j, seg: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Points on cross-splines at segments ``seg`` and local parameters ``u``.

    Parameters
    ----------
    grid : TopGrid
    j : int or (k,) int array
        The slice of every point, or one slice for all.
    seg, u : (k,) arrays
        Cross-spline segment (guide gap) and local parameter of every point.

    Returns
    -------
    (k, 3) ndarray
    """
    # A single slice broadcasts against the segments.
    return _horner(grid.cross.coeffs[np.asarray(j), np.asarray(seg)], np.asarray(u, dtype=float))


def top_grid(guides: np.ndarray, ss: int, method: str) -> TopGrid:
    """Build the top-surface fibres between the guide fibres (stage 2).

    For every fibre slice a spline is fitted across the n guide vertices and
    SS-1 new points are placed at evenly spaced parameters strictly inside
    each of its n-1 segments; points with the same (segment, k) form a fibre.

    Parameters
    ----------
    guides : (n, M, 3) array
        Guide fibres with a common vertex count M.
    ss : int
        SurfaceSubdivision: fibres per guide gap.
    method : str
        Spline method.

    Returns
    -------
    TopGrid
    """
    n, m1, _ = guides.shape
    cross = splines.fit(np.transpose(guides, (1, 0, 2)), method)  # batch over slices
    n_top = (n - 1) * ss + 1
    col = np.arange(n_top)
    seg = np.minimum(col // ss, n - 2)
    u = (col - seg * ss) / ss
    seg = np.broadcast_to(seg, (m1, n_top)).copy()
    u = np.broadcast_to(u, (m1, n_top)).copy()
    c = cross.coeffs[np.arange(m1)[:, None], seg]  # (M, N, 4, 3)
    uu = u[..., None]
    pts = c[..., 0, :] + uu * (c[..., 1, :] + uu * (c[..., 2, :] + uu * c[..., 3, :]))
    # Guide vertices are taken as given, not re-evaluated, so they stay exactly on the surface.
    guide_column = np.arange(n) * ss
    pts[:, guide_column] = np.transpose(guides, (1, 0, 2))
    return TopGrid(np.ascontiguousarray(np.transpose(pts, (1, 0, 2))), cross, seg, u, guide_column)


# Neighbour offsets (di, dj) of a grid vertex, in rotational order around it.
_RING = np.array([(-1, -1), (-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1)])


def vertex_normals(points: np.ndarray) -> np.ndarray:
    """Grid-vertex normals from the cross products of consecutive neighbours (thesis 5.4).

    Parameters
    ----------
    points : (N, M, 3) array

    Returns
    -------
    (N, M, 3) ndarray
        Unit normals (zero where a vertex has no two consecutive neighbours).
    """
    n, m, _ = points.shape
    padded = np.full((n + 2, m + 2, 3), np.nan)
    padded[1:-1, 1:-1] = points
    vecs = np.stack([padded[1 + di:n + 1 + di, 1 + dj:m + 1 + dj] for di, dj in _RING], axis=2) - points[:, :, None]
    valid = ~np.isnan(vecs[..., 0])
    vecs = np.nan_to_num(vecs)
    nxt = np.roll(vecs, -1, axis=2)
    pair_ok = valid & np.roll(valid, -1, axis=2)
    cross = np.cross(vecs, nxt) * pair_ok[..., None]
    total = cross.sum(axis=2)
    norm = np.linalg.norm(total, axis=-1, keepdims=True)
    return np.divide(total, norm, out=np.zeros_like(total), where=norm > 0)


def slice_normals(points: np.ndarray) -> np.ndarray:
    """One normal per fibre slice: the normalised mean of its vertex normals.

    Parallel normals along a slice are what keep the layers from crossing on
    convex-concave surfaces (thesis fig. 5.6).

    Parameters
    ----------
    points : (N, M, 3) array

    Returns
    -------
    (M, 3) ndarray
    """
    total = vertex_normals(points).sum(axis=0)
    norm = np.linalg.norm(total, axis=-1, keepdims=True)
    flat = np.flatnonzero(norm[:, 0] <= 1e-12 * max(float(np.abs(points).max()), 1e-300))
    if len(flat):
        raise InputError(f"fibre slice {int(flat[0])} has no usable normal: the guide vertices there "
                         "coincide or lie on one line", slice=int(flat[0]))
    return total / norm
