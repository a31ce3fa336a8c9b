"""The architecture figures biomechanists publish: fascicle length, pennation, curvature, PCSA (issue 23, part 3).

Measured on a decomposition's output fibres, not taken from their construction:

- a fibre's **fascicle** is its part inside the muscle (the ``in_muscle`` marks,
  :mod:`musclegui.core.method.tendon`); its length is the engine's ``fascicle_length``
  (the segment sum over the marks where the engine made none);
- its **pennation** is the angle between the fascicle's chord (first to last
  fascicle point) and the muscle's **line of action**, the line from the
  centroid of the START attachment points to that of the END ones, folded
  into 0-90 degrees;
  (or the ``line_of_action`` that ``case.json`` gives, the tendons' axis);
- its **angle to the END area** is the angle between the same chord and the
  END area's surface where the fibre ends (the aponeurosis it inserts on,
  for a pennate muscle), in 0-90 degrees;
- its **mean curvature** is the total turning of the fascicle (the sum of the
  angles between successive segments) over its length, in radians per unit
  length: 1/R for an arc of radius R, 0 for a straight fascicle;
- the muscle's **PCSA** is its volume over the mean fascicle length, and the
  pennation-weighted PCSA multiplies that by the mean cosine of the pennation
  (Sacks and Roy's form).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from musclegui.core.angles import to_degrees, to_radians
from musclegui.core.mesh.meshdata import face_normals, signed_volume, surface_arrays
from musclegui.core.model import Decomposition, MuscleCase, Side


@dataclass(frozen=True)
class Architecture:
    """Per-fibre and per-muscle architecture figures of one decomposition.

    Attributes
    ----------
    fascicle_length, tendon_length : (F,) ndarray
        Length inside the muscle; length of the runs outside it (0 without tendon runs).
    pennation : (F,) ndarray
        Degrees between the fascicle's chord and the line of action, in [0, 90].
    curvature : (F,) ndarray
        Mean curvature of the fascicle, radians per unit length.
    line_of_action : (2, 3) ndarray
        The case's line of action, or the START and END centroids of the attachment points.
    area_angle : (F,) ndarray
        Degrees between the fascicle's chord and the surface of the END area
        at the fibre's end (the nearest triangle of its patch), in [0, 90].
    volume : float
        The muscle's volume.
    mean_fascicle_length : float
    pcsa : float
        ``volume / mean_fascicle_length``.
    pcsa_pennation : float
        ``pcsa * mean(cos(pennation))``.
    """

    fascicle_length: np.ndarray
    tendon_length: np.ndarray
    pennation: np.ndarray
    curvature: np.ndarray
    line_of_action: np.ndarray
    volume: float
    mean_fascicle_length: float
    pcsa: float
    pcsa_pennation: float
    area_angle: np.ndarray | None = None

    def summary(self) -> dict:
        """The per-muscle figures and the per-fibre distributions' quartiles, JSON-ready."""
        def quartiles(values):
            v = np.asarray(values, float)
            v = v[np.isfinite(v)]
            if not len(v):
                return {"min": None, "q1": None, "median": None, "q3": None, "max": None}
            q = np.percentile(v, [0, 25, 50, 75, 100])
            return dict(zip(("min", "q1", "median", "q3", "max"), (float(x) for x in q)))

        return {"volume": self.volume, "mean_fascicle_length": self.mean_fascicle_length, "pcsa": self.pcsa,
                "pcsa_pennation": self.pcsa_pennation, "line_of_action": self.line_of_action.tolist(),
                "fascicle_length": quartiles(self.fascicle_length),
                "tendon_length": quartiles(self.tendon_length),
                "pennation_deg": quartiles(self.pennation), "curvature": quartiles(self.curvature),
                "end_area_angle_deg": quartiles(self.area_angle if self.area_angle is not None else [])}


def line_of_action(result: Decomposition, case: MuscleCase) -> np.ndarray:
    """(2, 3): the case's ``line_of_action``, else the centroids of the START and of the END attachment points."""
    if case.line_of_action is not None:
        return np.asarray(case.line_of_action, dtype=float).reshape(2, 3)
    ends = []
    for side in (Side.START, Side.END):
        pts = [np.asarray(result.attachment_points[k], float).reshape(-1, 3)
               for k, a in enumerate(case.areas) if a.side is side and k < len(result.attachment_points)]
        pts = [p for p in pts if len(p)]
        if not pts:
            raise ValueError(f"the decomposition has no {side.name} attachment points: no line of action")
        ends.append(np.concatenate(pts).mean(axis=0))
    if not np.linalg.norm(ends[1] - ends[0]) > 0:
        raise ValueError("the START and END attachment points share their centroid: no line of action")
    return np.array(ends)


def _fascicle_points(result: Decomposition):
    """Flat fascicle points, the fibre of each, and where each fibre's run of them starts."""
    fibres = result.fibres
    marks = result.in_muscle if result.in_muscle is not None else [np.ones(len(f), bool) for f in fibres]
    points = np.concatenate([np.asarray(f, float) for f in fibres])
    keep = np.concatenate([np.asarray(m, bool) for m in marks])
    owner = np.repeat(np.arange(len(fibres)), [len(f) for f in fibres])
    return points[keep], owner[keep]


def architecture(result: Decomposition, case: MuscleCase) -> Architecture:
    """The architecture figures of ``result``, built from ``case`` (its ``checked_case`` when it has one).

    Vectorised over all fibres' points at once (no loop per fibre).
    """
    case = result.checked_case if result.checked_case is not None else case
    n = len(result.fibres)
    pts, owner = _fascicle_points(result)
    same = owner[1:] == owner[:-1]
    seg = np.diff(pts, axis=0)
    seg_len = np.linalg.norm(seg, axis=1)
    inner = np.bincount(owner[1:][same], weights=seg_len[same], minlength=n)
    # The engine's own measure where it made one (core.tendon: each end's boundary segment split at its
    # middle), so the CSV, the report and the exported cell data give one fascicle length.
    fascicle = np.asarray(result.fascicle_length, float) if result.fascicle_length is not None else inner
    tendon = np.asarray(result.tendon_length, float) if result.tendon_length is not None else np.zeros(n)
    # Turning between successive segments of the same fascicle.
    a, b = seg[:-1], seg[1:]
    both = same[:-1] & same[1:]
    norms = seg_len[:-1] * seg_len[1:]
    ok = both & (norms > 0)
    cos = np.einsum("ij,ij->i", a[ok], b[ok]) / norms[ok]
    turn = np.arccos(np.clip(cos, -1.0, 1.0))
    total_turn = np.bincount(owner[1:-1][ok], weights=turn, minlength=n)
    with np.errstate(divide="ignore", invalid="ignore"):
        curvature = np.where(inner > 0, total_turn / inner, np.nan)
    # The chord of each fascicle: its first point to its last.
    starts = np.flatnonzero(np.r_[True, ~same])
    ends = np.r_[starts[1:] - 1, len(owner) - 1]
    chord = np.full((n, 3), np.nan)
    chord[owner[starts]] = pts[ends] - pts[starts]          # a fascicle of one point: a zero chord, NaN below
    line = line_of_action(result, case)
    axis = line[1] - line[0]
    axis = axis / np.linalg.norm(axis)
    with np.errstate(divide="ignore", invalid="ignore"):
        unit = chord / np.linalg.norm(chord, axis=1, keepdims=True)
    pennation = to_degrees(np.arccos(np.clip(np.abs(unit @ axis), 0.0, 1.0)))
    volume = abs(signed_volume(*surface_arrays(case.muscle)))
    area_angle = _end_area_angles(result, unit, pts[ends], owner[starts], n)
    valid = fascicle[fascicle > 0]
    mean_length = float(valid.mean()) if len(valid) else math.nan
    pcsa = volume / mean_length if mean_length and math.isfinite(mean_length) else math.nan
    cos_pen = np.cos(to_radians(pennation[np.isfinite(pennation)]))
    return Architecture(fascicle_length=fascicle, tendon_length=tendon, pennation=pennation, curvature=curvature,
                        line_of_action=line, volume=volume, mean_fascicle_length=mean_length, pcsa=pcsa,
                        pcsa_pennation=pcsa * float(cos_pen.mean()) if len(cos_pen) else math.nan,
                        area_angle=area_angle)


def _end_area_angles(result: Decomposition, unit: np.ndarray, last: np.ndarray, fibre: np.ndarray,
                     n: int) -> np.ndarray:
    """Per fibre, degrees between its chord and its END patch's nearest triangle (NaN without one)."""
    from scipy.spatial import cKDTree

    out = np.full(n, np.nan)
    area_of = result.end_area_global
    if area_of is None or len(area_of) != n or not len(fibre):
        return out
    end_of = np.full(n, -1, dtype=np.int64)
    end_of[fibre] = np.arange(len(fibre))
    for k in np.unique(area_of):
        if k >= len(result.area_meshes) or result.area_meshes[k] is None:
            continue
        pts, faces = surface_arrays(result.area_meshes[k])
        if not len(faces):
            continue
        which = np.flatnonzero((area_of == k) & (end_of >= 0))
        _, tri = cKDTree(pts[faces].mean(axis=1)).query(last[end_of[which]])
        normal = face_normals(pts, faces)[tri]
        out[which] = to_degrees(np.arcsin(np.clip(np.abs(np.einsum("ij,ij->i", unit[which], normal)), 0.0, 1.0)))
    return out


#: Columns of :func:`architecture_rows`, in order.
CSV_COLUMNS = ("fibre", "layer", "group", "fascicle_length", "tendon_length", "pennation_deg", "curvature",
               "end_area_angle_deg")


def architecture_rows(result: Decomposition, arch: Architecture) -> list[tuple]:
    """One row per fibre for a CSV, in :data:`CSV_COLUMNS`' order."""
    from musclegui.core.model import GROUPS

    return [(i, int(result.layer[i]), GROUPS[int(result.group[i])], float(arch.fascicle_length[i]),
             float(arch.tendon_length[i]), float(arch.pennation[i]), float(arch.curvature[i]),
             float(arch.area_angle[i]) if arch.area_angle is not None else math.nan)
            for i in range(len(result.fibres))]
