"""Geometry the tests measure with, written independently of the engine: ring tests, segment distances, cases."""

from __future__ import annotations

import numpy as np
import pyvista as pv


def inside_ring(points: np.ndarray, outline: np.ndarray, bone: pv.PolyData) -> np.ndarray:
    """Whether each point (on the bone) lies inside the ring, seen along the bone's normal at the point.

    The ring is projected onto the bone's tangent plane at each point and the
    winding number taken there: exact for planar rings, and honest on curved
    bones as long as the area's normals stay within a quarter turn of each
    other (true of every sample and hostile case).
    """
    cells = bone.find_closest_cell(points)
    nrm = bone.compute_normals(cell_normals=True, point_normals=False, auto_orient_normals=False,
                               consistent_normals=False).cell_data["Normals"][cells]
    helper = np.where(np.abs(nrm[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
    u = np.cross(nrm, helper)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(nrm, u)
    rel = outline[None, :, :] - points[:, None, :]                        # (N, k, 3)
    q = np.stack([np.einsum("nkj,nj->nk", rel, u), np.einsum("nkj,nj->nk", rel, v)], axis=-1)
    r = np.roll(q, -1, axis=1)
    ang = np.arctan2(q[..., 0] * r[..., 1] - q[..., 1] * r[..., 0], (q * r).sum(-1))
    return np.abs(ang.sum(axis=1)) > np.pi


def segment_distances(p0, p1, q0, q1) -> np.ndarray:
    """Minimum distance between every segment p0-p1 and every segment q0-q1 (pairwise, brute force)."""
    d1 = (p1 - p0)[:, None, :]
    d2 = (q1 - q0)[None, :, :]
    r = p0[:, None, :] - q0[None, :, :]
    a = np.einsum("ijk,ijk->ij", d1, d1) + 0 * r[..., 0]
    e = np.einsum("ijk,ijk->ij", d2, d2) + 0 * r[..., 0]
    b = np.einsum("ijk,ijk->ij", d1, d2)
    c = np.einsum("ijk,ijk->ij", d1, r)
    f = np.einsum("ijk,ijk->ij", d2, r)
    denom = a * e - b * b
    s = np.where(denom > 1e-12, np.clip((b * f - c * e) / np.where(denom > 1e-12, denom, 1), 0, 1), 0.0)
    t = np.clip((b * s + f) / e, 0, 1)
    s = np.clip((b * t - c) / a, 0, 1)
    diff = r + s[..., None] * d1 - t[..., None] * d2
    return np.linalg.norm(diff, axis=-1)


def inner_points(fibre: np.ndarray, measured: np.ndarray | None = None, keep: float = 0.9) -> np.ndarray:
    """The points of a fibre's inner ``keep`` of its arc length (of ``measured``'s, NaN rows left out)."""
    measured = fibre if measured is None else measured
    s = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(measured, axis=0), axis=1))])
    s /= s[-1]
    pts = fibre[(s >= (1 - keep) / 2) & (s <= 1 - (1 - keep) / 2)]
    return pts[np.isfinite(pts).all(axis=1)]


def sharp_case():
    """Straight fibres along +x at several depths; the END points sit behind and below them."""
    depth = np.linspace(0, 1, 5)
    x = np.linspace(0, 100, 11)
    fib = np.stack([np.column_stack([x, np.zeros_like(x), np.full_like(x, -20 * d)]) for d in depth])
    start = np.column_stack([np.full(5, -5.0), np.zeros(5), -20 * depth])
    end_pts = np.column_stack([np.full(5, 80.0), np.zeros(5), np.full(5, -40.0)])
    return fib, depth, start, end_pts
