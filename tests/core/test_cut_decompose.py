"""The whole method ends its fibres inside the clicked rings: bundled samples and hostile bones.

"Inside" is measured independently of the cut: the ring is projected onto
the bone's tangent plane at each fibre end and its winding number taken
there (:func:`tests.core.test_cut.inside_ring`).
"""

from __future__ import annotations

import os
from functools import lru_cache
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree
import pytest

from musclegui.core import Parameters, decompose, load_case
from musclegui.core.model import Side
from musclegui.samples import write_case
from musclegui.samples.box import make_box_case
from musclegui.samples.hostile_bones import CASES, make_hostile_bone_case

from tests.helpers.geometry import inside_ring

ROOT = Path(os.environ.get("MUSCLEGUI_SAMPLES", Path(__file__).resolve().parents[2] / "resources" / "samples"))
SAMPLES = ["box", "bipennate", "two_head", "four_head", "half_ring", "pennate", "iliacus", "two_origin", "fan"]


def ends_inside(case, result, rings=None) -> dict:
    """Fraction of fibre ends inside their own area's ring, per side.

    ``rings`` maps an area index to the ring the user meant, when it is not
    the one in the case (a shuffled ring's own order means nothing).
    """
    out = {}
    for side, attr, end in ((Side.START, "start_area_global", 0), (Side.END, "end_area_global", -1)):
        ids = getattr(result, attr)
        ok = []
        for k in np.unique(ids):
            area = case.areas[k]
            ring = (rings or {}).get(k, area.outline)
            pts = np.array([f[end] for f, i in zip(result.fibres, ids) if i == k])
            if k in result.line_areas:
                # A line attachment: its ends lie within half the band's width of the line.
                width = area.band_width if area.band_width is not None else result.params.line_band_width
                dense = np.concatenate([np.linspace(a, b, 200) for a, b in zip(ring[:-1], ring[1:])])
                ok.append(cKDTree(dense).query(pts)[0] <= 0.5 * width + 0.05)
                continue
            ok.append(inside_ring(pts, ring, area.bone))
        out[side] = float(np.concatenate(ok).mean())
    return out


@lru_cache(maxsize=None)
def hostile(kind: str, folder: str):
    sample = make_hostile_bone_case(kind)
    write_case(folder, sample)
    case = load_case(folder)
    return sample, case, decompose(case, Parameters(seed=0))


@pytest.fixture(scope="module")
def hostile_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("hostile_bones")


@pytest.mark.parametrize("kind", CASES)
def test_fibres_end_inside_the_clicked_rings_on_hostile_bones(kind, hostile_dir):
    sample, case, result = hostile(kind, str(hostile_dir / kind))
    rings = {}
    if kind == "out_of_order":  # the ring meant is the box's own, in order
        end = case.areas_on(Side.END)[0]
        rings[end] = make_box_case(triangles=3000).end[0].outline
    frac = ends_inside(case, result, rings)
    for side, f in frac.items():
        assert f >= 0.99, f"{kind}: only {f:.1%} of the {side.name} ends lie inside the ring"
    assert not [n for n in result.notices if n.code == "area-fallback"]


def test_hostile_bones_say_what_was_done(hostile_dir):
    _, _, holed = hostile("holed_bone", str(hostile_dir / "holed_bone"))
    filled = [n for n in holed.notices if n.code == "area-hole-filled"]
    assert len(filled) == 1 and "ao0.vtk" in filled[0].message and filled[0].area is not None
    _, _, shuffled = hostile("out_of_order", str(hostile_dir / "out_of_order"))
    reordered = [n for n in shuffled.notices if n.code == "outline-reordered"]
    assert len(reordered) == 1 and "bo0.vtk" in reordered[0].message
    for kind in ("sliver_cylinder", "coarse_plate"):
        _, _, result = hostile(kind, str(hostile_dir / kind))
        assert not [n for n in result.notices if n.code.startswith(("area-", "outline-"))], kind
    # The outline on the far face of its bone is cut as clicked, and the trust check says it is misplaced.
    _, case, result = hostile("far_face", str(hostile_dir / "far_face"))
    far = [n for n in result.notices if n.code.startswith(("area-", "outline-"))]
    assert [n.code for n in far] == ["area-far"] and case.areas[far[0].area].outline_path.name in far[0].message


def test_hostile_runs_are_reproducible(hostile_dir):
    sample, case, first = hostile("sliver_cylinder", str(hostile_dir / "sliver_cylinder"))
    again = decompose(load_case(hostile_dir / "sliver_cylinder"), Parameters(seed=0))
    assert all(np.array_equal(a, b) for a, b in zip(first.fibres, again.fibres))


@pytest.mark.parametrize("name", SAMPLES)
def test_fibres_end_inside_the_clicked_rings_on_every_sample(name):
    folder = ROOT / name
    case = load_case(folder)
    result = decompose(case, Parameters(seed=0))
    for side, f in ends_inside(case, result).items():
        assert f >= 0.99, f"{name}: only {f:.1%} of the {side.name} ends lie inside the ring"
    assert not [n for n in result.notices if n.code == "area-fallback"]
