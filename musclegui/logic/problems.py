"""Live checks of the guide fibres, shown on the fibres while the user draws (no Qt).

The checks themselves are the engine's (:mod:`musclegui.core.checks.guides`, the
input rules of docs/method.md "Inputs"); this module only words them for the
Warnings list, one sentence each.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyvista as pv

from musclegui.core.checks import guides as checks


@dataclass(frozen=True)
class Problem:
    """One problem found on the guides.

    Attributes
    ----------
    code : str
        A :class:`~musclegui.core.checks.guides.GuideProblem` code: ``crossing``,
        ``vertex-count``, ``off-surface``, ``order``, ``direction``, ``too-few``,
        ``repeats``, ``on-top`` or ``reversed``.
    message : str
        A sentence for the Warnings list.
    guide : int
        Index of the guide concerned.
    points : tuple of int or None
        Point indices concerned; None means the whole guide.
    """

    code: str
    message: str
    guide: int
    points: tuple | None = None


def _sentence(text: str) -> str:
    text = text.replace("guide fibres", "guides").replace("guide fibre", "guide")
    return text[:1].upper() + text[1:] + "."


def guide_problems(guides: list[np.ndarray], muscle: pv.PolyData | None = None,
                   surface_tolerance: float | None = None,
                   start_centres=None, end_centres=None) -> list[Problem]:
    """Check the guide fibres; return what is wrong, guide by guide.

    Parameters
    ----------
    guides : list of (k, 3) ndarray
        In their order across the surface.
    muscle : pyvista.PolyData, optional
        When given, points further than ``surface_tolerance`` from it are flagged.
    surface_tolerance : float, optional
        Default: 1e-3 of the muscle's bounding-box diagonal.
    start_centres, end_centres : (a, 3) array_like, optional
        Centres of the START and END areas: when both are given, guides that
        all run from the END areas to the START areas are flagged (on every guide).
    """
    found = checks.guide_problems(guides, muscle, surface_tolerance, start_centres, end_centres)
    out = []
    for p in found:
        if p.guide is None:  # about all guides: mark each
            out += [Problem(p.code, _sentence(p.message), i, None) for i in range(len(guides))]
        else:
            out.append(Problem(p.code, _sentence(p.message), p.guide, p.points))
    return out
