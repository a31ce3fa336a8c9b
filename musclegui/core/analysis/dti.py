"""Check a decomposition against DTI tractography of the same muscle (issue 23, part 4).

A user with diffusion-tensor tracts of a muscle (a ``.vtk`` or ``.vtp`` of
polylines, in the muscle's frame, e.g. from DSI Studio or 3D Slicer's
SlicerDMRI exported as a fibre bundle) compares them with the fibres:

- at every tract point inside the muscle, the angle between the tract's
  direction there (central differences along the tract) and the fibres'
  direction at that point (:func:`musclegui.core.analysis.fibre_field.direction_field`),
  folded into 0-90 degrees, since a tract has no START or END;
- its median and 95th percentile, and the shares of points within 10, 20 and
  30 degrees;
- the tracts' lengths inside the muscle beside the fibres' fascicle lengths.

Tractography has its own errors (noise, partial-volume, early stops), so this
is agreement, not truth: Bolsterlee et al. (2018) report DTI fascicles
confirmed by dissection within a few degrees on average.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from musclegui.core.angles import to_degrees
from musclegui.core.errors import InputError
from musclegui.core.analysis.fibre_field import direction_field, fibre_segments
from musclegui.core.mesh.geometry import MeshQuery
from musclegui.core.mesh.polyline import polylines_of

__all__ = ["TractComparison", "read_tracts", "compare_tracts", "WITHIN_DEG"]

#: The agreement thresholds whose shares are reported (degrees).
WITHIN_DEG = (10.0, 20.0, 30.0)


@dataclass(frozen=True)
class TractComparison:
    """How well the fibres follow the tracts.

    Attributes
    ----------
    angles : (n,) ndarray
        Degrees between tract and fibres at each tract point inside the muscle, in [0, 90].
    tract_lengths : (t,) ndarray
        Each tract's length inside the muscle (its segments with both ends inside).
    fascicle_lengths : (F,) ndarray
        The fibres' fascicle lengths.
    tracts, points : int
        Tracts read, and tract points inside the muscle that were compared.
    """

    angles: np.ndarray
    tract_lengths: np.ndarray
    fascicle_lengths: np.ndarray
    tracts: int
    points: int

    @property
    def median(self) -> float:
        return float(np.median(self.angles)) if len(self.angles) else float("nan")

    @property
    def p95(self) -> float:
        return float(np.percentile(self.angles, 95)) if len(self.angles) else float("nan")

    def within(self, degrees: float) -> float:
        """Share of the compared points whose angle is at most ``degrees``."""
        return float(np.mean(self.angles <= degrees)) if len(self.angles) else float("nan")

    def summary(self) -> dict:
        """JSON-ready figures."""
        def quartiles(v):
            v = np.asarray(v, float)
            return [float(x) for x in np.percentile(v, [0, 25, 50, 75, 100])] if len(v) else None

        return {"tracts": self.tracts, "points_compared": self.points, "median_deg": self.median,
                "p95_deg": self.p95, **{f"within_{d:g}_deg": self.within(d) for d in WITHIN_DEG},
                "tract_length_quartiles": quartiles(self.tract_lengths),
                "fascicle_length_quartiles": quartiles(self.fascicle_lengths)}


def read_tracts(path: str | Path) -> list[np.ndarray]:
    """The polylines of a tract file (``.vtk`` or ``.vtp``), read through the guarded reader.

    Raises
    ------
    InputError
        Naming the file: unreadable, damaged, or without a polyline of two points.
    """
    from musclegui.core.io.mesh_files import read_polydata

    path = Path(path)
    tracts = [t for t in polylines_of(read_polydata(path, "DTI tract file")) if len(t) >= 2]
    if not tracts:
        raise InputError("holds no polyline of two or more points (DTI tracts are line cells)", path)
    return tracts


def _tangents(tracts: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """All tract points and their unit tangents (central differences, one-sided at the ends)."""
    points = np.concatenate(tracts)
    sizes = np.array([len(t) for t in tracts])
    last = np.cumsum(sizes) - 1
    first = last - sizes + 1
    nxt = np.minimum(np.arange(len(points)) + 1, len(points) - 1)
    prv = np.maximum(np.arange(len(points)) - 1, 0)
    nxt[last] = last
    prv[first] = first
    d = points[nxt] - points[prv]
    norm = np.linalg.norm(d, axis=1)
    return points, d / np.maximum(norm, 1e-300)[:, None]


def compare_tracts(result, tracts: list[np.ndarray], muscle) -> TractComparison:
    """Compare a decomposition's fibres with DTI tracts inside ``muscle`` (see the module's description).

    Parameters
    ----------
    result : Decomposition
    tracts : list of (k, 3) ndarray
        Polylines in the muscle's frame (:func:`read_tracts`).
    muscle : pyvista.PolyData
        Closed surface; only tract points inside it are compared.

    Raises
    ------
    InputError
        When no tract point lies inside the muscle (tracts in another frame, or of another muscle).
    """
    tracts = [np.asarray(t, dtype=float).reshape(-1, 3) for t in tracts if len(t) >= 2]
    if not tracts:
        raise InputError("there are no tracts of two or more points to compare with")
    points, tangents = _tangents(tracts)
    inside = MeshQuery(muscle).contains(points)
    if not inside.any():
        raise InputError(f"none of the {len(points)} tract points lies inside the muscle: are the tracts in the "
                         "muscle's frame (LPS, mm)?")
    fibre_dir = direction_field(result, points[inside], segments=fibre_segments(result))
    cos = np.abs(np.einsum("ij,ij->i", fibre_dir, tangents[inside]))
    angles = to_degrees(np.arccos(np.clip(cos, 0.0, 1.0)))
    sizes = np.array([len(t) for t in tracts])
    owner = np.repeat(np.arange(len(tracts)), sizes)
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    both = inside[:-1] & inside[1:] & (owner[:-1] == owner[1:])
    lengths = np.bincount(owner[:-1][both], weights=seg[both], minlength=len(tracts))
    fascicles = np.asarray(result.fascicle_length if result.fascicle_length is not None else
                           [np.linalg.norm(np.diff(f, axis=0), axis=1).sum() for f in result.fibres], float)
    return TractComparison(angles, lengths, fascicles, len(tracts), int(inside.sum()))
