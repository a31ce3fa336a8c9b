"""Arrays of a triangle surface: its faces, triangle areas and normals, and its edges.

Every module that needs a surface as numpy arrays takes them from here, so
there is one way to get the (T, 3) faces of a mesh and one way to list and
count its edges.
"""

from __future__ import annotations

import numpy as np
import pyvista as pv

__all__ = ["faces_of", "surface_arrays", "triangle_areas", "face_normals", "edge_keys", "group_keys", "edge_table",
           "surface_edges"]


def faces_of(mesh: pv.PolyData) -> np.ndarray:
    """The vertex indices of the triangles of a surface.

    Parameters
    ----------
    mesh : pyvista.PolyData
        Polygons and strips are triangulated first; lines and vertices are
        ignored. The mesh is not modified.

    Returns
    -------
    (T, 3) int64 ndarray
    """
    if mesh.n_cells == 0:
        return np.empty((0, 3), dtype=np.int64)
    if mesh.GetNumberOfLines() or mesh.GetNumberOfVerts() or not mesh.is_all_triangles:
        surf = pv.PolyData()
        surf.SetPoints(mesh.GetPoints())
        surf.SetPolys(mesh.GetPolys())
        surf.SetStrips(mesh.GetStrips())
        mesh = surf.triangulate() if surf.n_cells else surf
    if mesh.n_cells == 0:
        return np.empty((0, 3), dtype=np.int64)
    return np.asarray(mesh.faces).reshape(-1, 4)[:, 1:].astype(np.int64)


def surface_arrays(mesh: pv.PolyData) -> tuple[np.ndarray, np.ndarray]:
    """The points (as float64) and the triangles of a surface.

    Parameters
    ----------
    mesh : pyvista.PolyData

    Returns
    -------
    points : (N, 3) float64 ndarray
        A copy only when the mesh stores another type (float32 files).
    faces : (T, 3) int64 ndarray
        As :func:`faces_of` gives them.
    """
    return np.asarray(mesh.points, dtype=float), faces_of(mesh)


def _cross(points: np.ndarray, faces: np.ndarray) -> np.ndarray:
    a = points[faces[:, 0]]
    return np.cross(points[faces[:, 1]] - a, points[faces[:, 2]] - a)


def triangle_areas(points: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area of each triangle.

    Parameters
    ----------
    points : (N, 3) ndarray
    faces : (T, 3) int ndarray

    Returns
    -------
    (T,) ndarray
    """
    return 0.5 * np.linalg.norm(_cross(points, faces), axis=1)


def signed_volume(points: np.ndarray, faces: np.ndarray) -> float:
    """Volume enclosed by a closed triangle surface, positive when its triangles wind outward.

    Parameters
    ----------
    points : (N, 3) ndarray
    faces : (T, 3) int ndarray
    """
    return float(np.einsum("ij,ij->", points[faces[:, 0]], _cross(points, faces)) / 6.0)


def face_normals(points: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unit normal of each triangle, by its winding (right-hand rule).

    Parameters
    ----------
    points : (N, 3) ndarray
    faces : (T, 3) int ndarray

    Returns
    -------
    (T, 3) ndarray
        A degenerate triangle gets a zero vector, never NaN.
    """
    n = _cross(points, faces)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)


def edge_keys(faces: np.ndarray, n_points: int) -> tuple[np.ndarray, np.ndarray]:
    """The directed edges of every triangle and one integer key per undirected edge.

    Parameters
    ----------
    faces : (T, 3) int ndarray
    n_points : int
        More than the largest vertex index.

    Returns
    -------
    edges : (3T, 2) int ndarray
        ``a->b`` of every triangle, then every ``b->c``, then every ``c->a``.
    keys : (3T,) int64 ndarray
        ``min * n_points + max`` of each edge: equal for the two sides of a
        shared edge. One int64 per edge is far faster to sort than rows.
    """
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    lo, hi = np.minimum(edges[:, 0], edges[:, 1]), np.maximum(edges[:, 0], edges[:, 1])
    return edges, lo.astype(np.int64) * n_points + hi


def group_keys(keys: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``np.unique(keys, return_inverse=True, return_counts=True)`` for int64 keys.

    One argsort; numpy 2's np.unique takes a hash-table path here that is
    several times slower on 100k-triangle meshes (benchmarks/meshdata.py).

    Parameters
    ----------
    keys : (K,) int64 ndarray

    Returns
    -------
    unique : (U,) int64 ndarray
        Sorted distinct keys.
    inverse : (K,) int64 ndarray
        Index into ``unique`` of each key.
    counts : (U,) int ndarray
    """
    order = np.argsort(keys)
    ordered = keys[order]
    new = np.empty(len(keys), dtype=bool)
    new[:1] = True
    np.not_equal(ordered[1:], ordered[:-1], out=new[1:])
    inverse = np.empty(len(keys), dtype=np.int64)
    inverse[order] = np.cumsum(new) - 1
    starts = np.flatnonzero(new)
    counts = np.diff(np.append(starts, len(keys)))
    return ordered[starts], inverse, counts


def edge_table(faces: np.ndarray, n_points: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every undirected edge once, with how many triangles use it, in one sort.

    Parameters
    ----------
    faces : (T, 3) int ndarray
    n_points : int
        More than the largest vertex index.

    Returns
    -------
    keys : (E,) int64 ndarray
        ``lo * n_points + hi`` per edge.
    inverse : (3T,) int ndarray
        Edge of each triangle side, sides ordered as :func:`edge_keys` gives them.
    counts : (E,) int ndarray
    """
    _, key = edge_keys(faces, n_points)
    return group_keys(key)


def surface_edges(faces: np.ndarray) -> tuple[int, int]:
    """Count the open and the non-manifold edges of a triangle surface.

    Parameters
    ----------
    faces : (T, 3) int ndarray

    Returns
    -------
    boundary : int
        Edges used by exactly one triangle (the rims of holes).
    non_manifold : int
        Edges shared by more than two triangles.
    """
    if len(faces) == 0:
        return 0, 0
    _, key = edge_keys(faces, int(faces.max()) + 1)
    # Counts only: np.unique's own path is faster here than group_keys (benchmarks/meshdata.py).
    _, counts = np.unique(key, return_counts=True)
    return int(np.count_nonzero(counts == 1)), int(np.count_nonzero(counts > 2))


def random_in_triangles(corners: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One uniformly random point in each triangle of ``corners`` (T, 3, 3).

    Two uniform numbers per point (all of the first, then all of the second, from ``rng``) and the
    square-root map onto barycentric coordinates, which is uniform over the triangle's area.
    """
    r1, r2 = rng.random(len(corners)), rng.random(len(corners))
    s = np.sqrt(r1)
    w = np.column_stack([1 - s, s * (1 - r2), s * r2])
    return np.einsum("ki,kij->kj", w, corners)
