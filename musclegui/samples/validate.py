"""Checks a generated sample must pass before it is written."""

from __future__ import annotations

import numpy as np

from .case import SampleCase
from .geometry import SurfaceLocator, check_closed_manifold


def lateral_signs(guides: list[np.ndarray], normals_of) -> np.ndarray:
    """Sign of ``(outward normal x fibre direction) . (next guide - this guide)`` per slice and gap.

    ``normals_of(points)`` gives the outward surface normal at points. All
    signs positive means the guides are ordered across the surface in the
    samples' convention.
    """
    g = np.stack(guides)                      # (n, m+1, 3)
    tangent = np.gradient(g, axis=1)
    side = g[1:] - g[:-1]                     # (n-1, m+1, 3)
    # Normals at the guide vertices themselves: a point midway between two
    # guides may hang over the gap between two heads.
    at = normals_of(g.reshape(-1, 3)).reshape(g.shape)
    nrm = at[1:] + at[:-1]
    t = 0.5 * (tangent[1:] + tangent[:-1])
    return np.sign(np.einsum("gjk,gjk->gj", np.cross(nrm, t), side))


def check_case(case: SampleCase, tol: float = 1e-9) -> dict:
    """Raise ``RuntimeError`` when a sample breaks the case-folder rules.

    Checks the muscle and bones are closed, manifold, outward single shells;
    the guides share one vertex count of at least 5, lie on the muscle, face
    ``top_direction`` and are ordered across; outline points lie on their bones.
    """
    report = {"muscle": check_closed_manifold(case.muscle, f"{case.name} muscle")}
    for side, items in (("start", case.start), ("end", case.end)):
        for i, a in enumerate(items):
            check_closed_manifold(a.bone, f"{case.name} {side} bone {i}")
            _, _, d = SurfaceLocator(a.bone).closest(a.outline)
            if d.max() > tol:
                raise RuntimeError(f"{case.name}: {side} outline {i} is {d.max():.3g} mm off its bone")
            if len(a.outline) < 6:
                raise RuntimeError(f"{case.name}: {side} outline {i} has fewer than 6 points")
    counts = {len(g) for g in case.guides}
    if len(counts) != 1 or min(counts) < 5:
        raise RuntimeError(f"{case.name}: guide vertex counts {sorted(counts)} (need one count >= 5)")
    loc = SurfaceLocator(case.muscle)
    allpts = np.concatenate(case.guides)
    _, cells, d = loc.closest(allpts)
    if d.max() > tol:
        raise RuntimeError(f"{case.name}: a guide vertex is {d.max():.3g} mm off the muscle")
    if case.top_direction is not None:
        facing = loc.cell_normals[cells] @ np.asarray(case.top_direction, dtype=float)
        if facing.min() <= 0:
            raise RuntimeError(f"{case.name}: a guide vertex is not on the top surface (facing {facing.min():.3f})")

    def normals_of(p):
        _, c, _ = loc.closest(p)
        return loc.cell_normals[c]

    signs = lateral_signs(case.guides, normals_of)
    if not np.all(signs > 0):
        raise RuntimeError(f"{case.name}: guides are not ordered across the surface "
                           f"({int(np.sum(signs <= 0))} slice gaps go the wrong way)")
    report["guides"] = {"n": len(case.guides), "vertices": int(min(counts))}
    return report
