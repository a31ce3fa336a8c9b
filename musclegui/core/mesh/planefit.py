"""The principal axes of a point set, which give its best-fit plane and its main direction."""

from __future__ import annotations

import numpy as np

__all__ = ["principal_axes"]


def principal_axes(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centre and principal axes of a point set (least-squares plane and line).

    Parameters
    ----------
    points : (n, 3) array_like

    Returns
    -------
    centre : (3,) ndarray
        The mean of the points.
    axes : (3, 3) ndarray
        Unit rows ordered by decreasing spread: ``axes[0]`` is the best-fit
        line's direction, ``axes[:2]`` span the best-fit plane and
        ``axes[2]`` is its normal. Signs are those of the SVD; orient them
        against something known before relying on them.
    """
    p = np.asarray(points, dtype=float)
    centre = p.mean(axis=0)
    return centre, np.linalg.svd(p - centre, full_matrices=False)[2]
