"""Live checks of the guide fibres, shown on the fibres while the user draws (no Qt).

These are the input rules of method.md ("Inputs"): guides must not cross,
should share a vertex count, lie on the muscle, be ordered across the
surface and all run from START to END.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyvista as pv


@dataclass(frozen=True)
class Problem:
    """One problem found on the guides.

    Attributes
    ----------
    code : str
        ``crossing``, ``vertex-count``, ``off-surface``, ``order``, ``direction`` or ``too-few``.
    message : str
    guide : int
        Index of the guide concerned.
    points : tuple of int or None
        Point indices concerned; None means the whole guide.
    """

    code: str
    message: str
    guide: int
    points: tuple | None = None


def segment_distances(p: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closest distance between every segment of polyline p and every segment of q.

    Returns
    -------
    dist : (n-1, m-1) ndarray
    s, t : (n-1, m-1) ndarray
        Parameters of the closest points along the segments of p and q.
    """
    p1, d1 = p[:-1, None, :], (p[1:] - p[:-1])[:, None, :]
    p2, d2 = q[None, :-1, :], (q[1:] - q[:-1])[None, :, :]
    r = p1 - p2
    a = np.sum(d1 * d1, -1)
    e = np.sum(d2 * d2, -1)
    f = np.sum(d2 * r, -1)
    c = np.sum(d1 * r, -1)
    b = np.sum(d1 * d2, -1)
    tiny = 1e-30
    a_, e_ = np.maximum(a, tiny), np.maximum(e, tiny)
    denom = a * e - b * b
    s = np.where(denom > 1e-12 * np.maximum(a * e, tiny), np.clip((b * f - c * e) / np.where(denom == 0, 1, denom), 0, 1), 0.0)
    t = (b * s + f) / e_
    s = np.where(t < 0, np.clip(-c / a_, 0, 1), np.where(t > 1, np.clip((b - c) / a_, 0, 1), s))
    t = np.clip(t, 0, 1)
    closest = (p1 + s[..., None] * d1) - (p2 + t[..., None] * d2)
    return np.linalg.norm(closest, axis=-1), s, t


def _midpoint(g: np.ndarray) -> np.ndarray:
    seg = np.linalg.norm(np.diff(g, axis=0), axis=1)
    cum = np.concatenate([[0], np.cumsum(seg)])
    half = cum[-1] / 2
    return np.array([np.interp(half, cum, g[:, k]) for k in range(3)])


def guide_problems(guides: list[np.ndarray], muscle: pv.PolyData | None = None,
                   surface_tolerance: float | None = None) -> list[Problem]:
    """Check the guide fibres; return what is wrong, guide by guide.

    Parameters
    ----------
    guides : list of (k, 3) ndarray
        In their order across the surface.
    muscle : pyvista.PolyData, optional
        When given, points further than ``surface_tolerance`` from it are flagged.
    surface_tolerance : float, optional
        Default: 1e-3 of the muscle's bounding-box diagonal.
    """
    problems: list[Problem] = []
    gs = [np.asarray(g, float).reshape(-1, 3) for g in guides]
    usable = [i for i, g in enumerate(gs) if len(g) >= 2]
    for i, g in enumerate(gs):
        if len(g) < 2:
            problems.append(Problem("too-few", f"Guide {i} has {len(g)} point(s); it needs at least 2.", i, None))

    counts = [len(gs[i]) for i in usable]
    if len(set(counts)) > 1:
        values, freq = np.unique(counts, return_counts=True)
        common = int(values[np.argmax(freq)])
        for i in usable:
            if len(gs[i]) != common:
                problems.append(Problem(
                    "vertex-count", f"Guide {i} has {len(gs[i])} points, most have {common}: "
                    "they will be resampled to a common count.", i, None))

    if muscle is not None and muscle.n_points:
        diag = float(np.linalg.norm(np.ptp(np.asarray(muscle.points), axis=0)))
        tol = surface_tolerance if surface_tolerance is not None else 1e-3 * diag
        for i in usable:
            _, closest = muscle.find_closest_cell(gs[i], return_closest_point=True)
            d = np.linalg.norm(closest - gs[i], axis=1)
            off = np.flatnonzero(d > tol)
            if len(off):
                problems.append(Problem("off-surface", f"Guide {i}: {len(off)} point(s) off the muscle surface "
                                        f"(up to {d.max():.3g}).", i, tuple(int(k) for k in off)))

    if len(usable) >= 2:
        spans = [np.linalg.norm(gs[i][-1] - gs[i][0]) for i in usable]
        scale = float(np.median(spans)) or 1.0
        tol = 1e-3 * scale
        for a_pos, i in enumerate(usable):
            for j in usable[a_pos + 1:]:
                dist, _, _ = segment_distances(gs[i], gs[j])
                hit = np.argwhere(dist < tol)
                if len(hit):
                    si, sj = hit[0]
                    message = f"Guides {i} and {j} cross."
                    problems.append(Problem("crossing", message, i, (int(si), int(si) + 1)))
                    problems.append(Problem("crossing", message, j, (int(sj), int(sj) + 1)))

        dirs = np.array([gs[i][-1] - gs[i][0] for i in usable])
        mean = dirs.sum(axis=0)
        if np.linalg.norm(mean) > 0:
            for k, i in enumerate(usable):
                others = mean - dirs[k]
                if np.dot(dirs[k], others) < 0:
                    problems.append(Problem("direction", f"Guide {i} runs the other way (END to START).", i, None))

    if len(usable) >= 3:
        mids = np.array([_midpoint(gs[i]) for i in usable])
        centred = mids - mids.mean(axis=0)
        axis = np.linalg.svd(centred, full_matrices=False)[2][0]
        pos = centred @ axis
        steps = np.sign(np.diff(pos))
        major = np.sign(steps.sum()) or 1.0
        for k in np.flatnonzero(steps != major):
            # The guide after the wrong step is the one out of place.
            i = usable[k + 1]
            problems.append(Problem("order", f"Guide {i} is out of order across the surface.", i, None))
    return problems
