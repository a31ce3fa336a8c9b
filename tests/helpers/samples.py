"""The bundled samples decomposed once per test session, and the geometric checks every sample must pass."""

from __future__ import annotations

import json
import os
from functools import lru_cache
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from musclegui.core import Parameters, decompose, load_case
from musclegui.core.mesh.geometry import MeshQuery
from musclegui.core.model import Side

ROOT = Path(os.environ.get("MUSCLEGUI_SAMPLES", Path(__file__).resolve().parents[2] / "resources" / "samples"))
SAMPLES = ["box", "bipennate", "two_head", "four_head", "half_ring", "pennate", "iliacus", "two_origin", "fan"]


@lru_cache(maxsize=None)
def run(name: str, seed: int = 0):
    folder = ROOT / name
    assert (folder / "m0.vtk").exists(), f"sample {name} is missing from {ROOT}"
    case = load_case(folder)
    meta = json.loads((folder / "sample.json").read_text())
    return case, meta, decompose(case, Parameters(seed=seed))


def inner(fibre: np.ndarray, keep: float = 0.9) -> np.ndarray:
    cut = int(round(len(fibre) * (1 - keep) / 2))
    return fibre[cut:len(fibre) - cut]


def fascicles(result) -> list[np.ndarray]:
    """Each fibre without the points of the tendon runs the engine built (``tendon_ends``, ``in_muscle``)."""
    out = []
    for f, m, built in zip(result.fibres, result.in_muscle, result.tendon_ends):
        half = np.arange(len(f)) >= len(f) // 2
        out.append(f[m | ~np.where(half, built[1], built[0])])
    return out


def plane_crossings(fibres, origin, normal):
    """First crossing of every fibre with a plane (NaN where a fibre does not cross it)."""
    out = np.full((len(fibres), 3), np.nan)
    for k, f in enumerate(fibres):
        s = (f - origin) @ normal
        idx = np.flatnonzero(np.sign(s[:-1]) * np.sign(s[1:]) <= 0)
        if len(idx):
            i = idx[0]
            w = s[i] / (s[i] - s[i + 1]) if s[i] != s[i + 1] else 0.0
            out[k] = f[i] + w * (f[i + 1] - f[i])
    return out


def assert_inside(muscle, fibres, name: str, need: float = 0.99) -> MeshQuery:
    """At least ``need`` of the fibres' inner points lie inside the muscle (0.5 mm slack); returns its query."""
    q = MeshQuery(muscle)
    inside = q.signed_distance(np.concatenate([inner(f) for f in fibres])) < 0.5
    assert inside.mean() >= need, f"{name}: only {inside.mean():.2%} of the fibre points are inside"
    return q


def assert_ends_on_own_areas(case, result, name: str) -> None:
    """Every fibre starts on a START area and ends on an END area, on the area's surface."""
    for attr, end, side in (("start_area_global", 0, Side.START), ("end_area_global", -1, Side.END)):
        areas = getattr(result, attr)
        assert all(case.areas[a].side is side for a in areas)
        patches = {a: MeshQuery(result.area_meshes[a]) for a in np.unique(areas)}
        for k, f in enumerate(result.fibres):
            d = abs(patches[areas[k]].signed_distance(f[end][None])[0])
            assert d < 1e-5 * patches[areas[k]].diagonal + 1e-9, f"{name}: fibre {k}'s {side.name} end is {d} off its area"


def assert_belly_spacing(meta, result, name: str) -> None:
    """Nine fibres in ten cross the sample's belly plane, and no two closer than 0.15 of the median spacing."""
    plane = meta["belly_plane"]
    pts = plane_crossings(result.fibres, np.array(plane["origin"]), np.array(plane["normal"]))
    pts = pts[np.isfinite(pts[:, 0])]
    assert len(pts) >= 0.9 * result.n_fibres
    nn = cKDTree(pts).query(pts, k=2)[0][:, 1]
    assert nn.min() >= 0.15 * np.median(nn), f"{name}: two fibres {nn.min():.3g} apart, median spacing {np.median(nn):.3g}"


def assert_bends_within_or_reported(result) -> None:
    """Every fibre bending more than the threshold at an end is flagged and named in a bend-exceeds notice."""
    threshold = result.params.pennation_threshold
    bad = np.flatnonzero((result.start_angle > threshold) | (result.end_angle > threshold))
    assert np.array_equal(bad, result.exceeding)
    if len(bad):
        reported = [n for n in result.notices if n.code == "bend-exceeds"]
        assert reported and set(bad.tolist()) <= set(reported[0].fibres)
