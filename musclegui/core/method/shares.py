"""How a side with several attachment areas shares its fibres out (ours, not the thesis's).

The thesis pools the attachment points of all areas of a side and lets the
matching choose. Its cost (distance times bend) favours the nearest area, so
an origin that lies a few millimetres off the muscle, as real exports put
them, starves: on a two-origin muscle with a 19 % second origin 1-5 % of
the fibres ended there. Here each area gets a count of fibres fixed before
the matching: in proportion to its surface by default, or to the share
asked for in ``case.json`` (``AttachmentArea.share``). The matching then
decides only *which* fibres go where (:func:`musclegui.core.method.attach.match_side`).

Where the run found splits between heads and nobody asked for shares, the
heads already say which fibres belong to which area, and the thesis's free
matching is kept (``Parameters.area_shares = "auto"``; docs/decisions.md).
"""

from __future__ import annotations

import numpy as np

from musclegui.core.mesh.meshdata import surface_arrays, triangle_areas
from musclegui.core.model import MuscleCase, Side

__all__ = ["asked_shares", "side_counts", "split_counts", "surface_area"]


def surface_area(mesh) -> float:
    """Total triangle area of a patch (0 for an empty one)."""
    if mesh is None or mesh.n_cells == 0:
        return 0.0
    return float(triangle_areas(*surface_arrays(mesh if mesh.is_all_triangles else mesh.triangulate())).sum())


def asked_shares(case: MuscleCase, side: Side, area_meshes: list, mode: str, has_splits: bool) -> dict | None:
    """The share of the side's fibres each of its areas is to take, or None for the free matching.

    Parameters
    ----------
    case : MuscleCase
    side : Side
    area_meshes : list of pyvista.PolyData
        The cut patch of every area, aligned with ``case.areas``.
    mode : str
        ``Parameters.area_shares``: ``"auto"``, ``"area"`` or ``"free"``.
    has_splits : bool
        Whether the run found splits between heads.

    Returns
    -------
    dict of int to float or None
        ``case.areas`` index to share (they add up to 1). Areas with a share
        in ``case.json`` keep it; the others split what is left in
        proportion to their surface. None for a side with one area, in
        ``"free"`` mode, or in ``"auto"`` mode when the run found splits and
        no share was asked.
    """
    ids = case.areas_on(side)
    if len(ids) < 2 or mode == "free":
        return None
    explicit = {i: float(case.areas[i].share) for i in ids if case.areas[i].share is not None}
    if mode == "auto" and not explicit and has_splits:
        return None
    rest = [i for i in ids if i not in explicit]
    left = max(0.0, 1.0 - sum(explicit.values()))
    surfaces = np.array([surface_area(area_meshes[i]) for i in rest])
    shares = dict(explicit)
    if rest:
        weights = surfaces / surfaces.sum() if surfaces.sum() > 0 else np.full(len(rest), 1.0 / len(rest))
        shares.update({i: left * float(w) for i, w in zip(rest, weights)})
    total = sum(shares.values())
    if total <= 0:
        return {i: 1.0 / len(ids) for i in ids}
    return {i: shares[i] / total for i in ids}


def split_counts(shares: dict, n: int) -> dict:
    """Whole fibre counts adding up to ``n``, nearest to ``n`` times each share (largest remainders).

    Returns
    -------
    dict of int to int
    """
    keys = list(shares)
    raw = np.array([shares[k] for k in keys], dtype=float) * n
    counts = np.floor(raw).astype(np.int64)
    order = np.argsort(-(raw - counts), kind="stable")
    counts[order[: n - int(counts.sum())]] += 1
    return {k: int(c) for k, c in zip(keys, counts)}


def side_counts(case: MuscleCase, side: Side, area_meshes: list, n: int, mode: str, has_splits: bool):
    """:func:`asked_shares` and the fibre counts they give for ``n`` fibres (None, None for free matching)."""
    shares = asked_shares(case, side, area_meshes, mode, has_splits)
    if shares is None:
        return None, None
    return shares, split_counts(shares, n)
