"""Holes of a triangle surface: its open edges grouped into holes, and fans that close them.

The surface repair fills a muscle's small holes with them
(:func:`_fill_holes`, called by :func:`musclegui.core.mesh.repair.repair_mesh`)
and stage 1's cut fills the holes of a bone inside an attachment area
(:mod:`musclegui.core.method.cut`). Each fan triangle runs its rim edge the
other way round from the triangle across it, so a filled surface stays wound
consistently.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components


def boundary_loops(faces: np.ndarray, n_points: int, table):
    """The open edges, directed as their triangle runs them, grouped into holes.

    Returns
    -------
    directed : (B, 2) ndarray
    hole : (B,) int ndarray
        Hole of each edge (edges sharing a vertex are one hole).
    n_holes : int
    owner : (B,) int ndarray
        Triangle each open edge belongs to.
    """
    _, inverse, counts = table
    open_ = np.flatnonzero(counts[inverse] == 1)
    if len(open_) == 0:
        return np.empty((0, 2), dtype=np.int64), np.empty(0, dtype=np.int64), 0, open_
    t = len(faces)
    side = open_ // t
    owner = open_ % t
    directed = np.column_stack([faces[owner, side], faces[owner, (side + 1) % 3]])
    used, local = np.unique(directed.ravel(), return_inverse=True)
    local = local.reshape(-1, 2)
    m = len(used)
    graph = coo_matrix((np.ones(len(local), dtype=np.int8), (local[:, 0], local[:, 1])), shape=(m, m))
    n_holes, vertex_hole = connected_components(graph, directed=False)
    return directed, vertex_hole[local[:, 0]], n_holes, owner


def hole_centres(points: np.ndarray, directed: np.ndarray, hole: np.ndarray, n_holes: int):
    """Each hole's rim edge count and the mean of its rim's points (the hub of its fan).

    Parameters
    ----------
    points : (N, 3) ndarray
    directed, hole : ndarray
        Open edges and the hole of each (:func:`boundary_loops`).
    n_holes : int

    Returns
    -------
    centre : (n_holes, 3) ndarray
        The origin for a hole without edges.
    size : (n_holes,) int ndarray
        Rim edges of each hole.
    """
    size = np.bincount(hole, minlength=n_holes)
    start = points[directed[:, 0]]
    centre = np.column_stack([np.bincount(hole, weights=start[:, k], minlength=n_holes) for k in range(3)])
    return centre / np.maximum(size, 1)[:, None], size


def fan_triangles(n_points: int, directed: np.ndarray, hole: np.ndarray, holes: np.ndarray) -> np.ndarray:
    """Fans closing the chosen holes, each to a new point (its hub) numbered from ``n_points`` on.

    Parameters
    ----------
    n_points : int
        Points of the surface; hub ``k`` of ``holes`` is point ``n_points + k``.
    directed, hole : ndarray
        Open edges as their triangle runs them and the hole of each (:func:`boundary_loops`).
    holes : (H,) int ndarray
        The holes to close.

    Returns
    -------
    (F, 3) int ndarray
        One triangle per rim edge of a chosen hole, the edge run the other way round, so each
        fan triangle is wound like the triangle across its edge.
    """
    index = np.full(int(hole.max()) + 1 if len(hole) else 0, -1)
    index[holes] = n_points + np.arange(len(holes))
    sel = index[hole] >= 0
    return np.column_stack([directed[sel, 1], directed[sel, 0], index[hole[sel]]])


def _fill_holes(points, faces, label, hole_edges, hole_area_fraction, table, total):
    """Fan-fill the small holes of a surface.

    Hand-written instead of vtkFillHolesFilter: that filter picks holes by
    the radius of a bounding sphere only (not by edge count and area), says
    nothing about what it filled, and (VTK 9) winds its new triangles
    against their neighbours. The holes are needed here anyway, for the
    decision and for the message that names a hole too large to fill.
    Each hole gets a fan of triangles to its centroid (a new point), a
    three-edge hole one triangle; every new triangle runs its rim edge
    opposite to the triangle already there, so the winding stays consistent.

    ``table`` is :func:`~musclegui.core.mesh.meshdata.edge_table` of ``faces``; ``total`` their area.

    Returns
    -------
    points, faces, label : arrays with the fills appended
    filled : list of (edges, area) per filled hole
    refused : list of (edges, area, centre) per hole left open, largest first
    """
    directed, hole, n_holes, owner = boundary_loops(faces, len(points), table)
    if n_holes == 0:
        return points, faces, label, [], []
    centre, size = hole_centres(points, directed, hole, n_holes)
    a, b = directed[:, 0], directed[:, 1]
    fan_area = np.bincount(hole, weights=0.5 * np.linalg.norm(
        np.cross(points[a] - centre[hole], points[b] - centre[hole]), axis=1), minlength=n_holes)
    small = (size <= hole_edges) & (fan_area < hole_area_fraction * total)
    refused = [(int(size[h]), float(fan_area[h]), centre[h]) for h in np.flatnonzero(~small)]
    refused.sort(key=lambda r: -r[0])
    if not small.any():
        return points, faces, label, [], refused
    new_faces, new_label = [], []
    # Three-edge holes: one triangle over the rim, reversed.
    three = small & (size == 3)
    sel = three[hole]
    if sel.any():
        order = np.argsort(hole[sel], kind="stable")
        rim = directed[sel][order].reshape(-1, 3, 2)
        # A rim a->b, b->c, c->a: three distinct starts that are also the three ends.
        starts, ends = np.sort(rim[:, :, 0], axis=1), np.sort(rim[:, :, 1], axis=1)
        cycle = (starts == ends).all(axis=1) & (starts[:, 0] != starts[:, 1]) & (starts[:, 1] != starts[:, 2])
        # (b, a, c) runs b->a, a->c, c->b: each rim edge the other way round.
        a3, b3 = rim[cycle, 0, 0], rim[cycle, 0, 1]
        c3 = rim[cycle, :, 0].sum(axis=1) - a3 - b3
        new_faces.append(np.column_stack([b3, a3, c3]))
        new_label.append(label[owner[sel][order][::3][cycle]])
        # Anything else (rims run inconsistently) gets a fan, which needs no order.
        three[np.flatnonzero(three)[~cycle]] = False
    fan = small & ~three
    sel = fan[hole]
    if sel.any():
        holes = np.flatnonzero(fan)
        new_faces.append(fan_triangles(len(points), directed, hole, holes))
        points = np.concatenate([points, centre[holes]])
        new_label.append(label[owner[sel]])
    faces = np.concatenate([faces] + new_faces)
    label = np.concatenate([label] + new_label)
    filled = [(int(size[h]), float(fan_area[h])) for h in np.flatnonzero(small)]
    return points, faces, label, filled, refused
