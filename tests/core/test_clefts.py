"""Where two heads merge, the top grid spans the cleft between them in the air.

The thesis marks a top vertex as over a gap only when the muscle below it is
thinner than the minimum depth. Over the cleft where two heads merge, the
normal line of such a vertex meets the muscle only several millimetres
below it, and then finds plenty of depth: the vertex floats, the fibres of
that column kink down into the muscle and out again. Such vertices count as
over a gap too (``thickness.FLOATING_SHARE``), so the split moves them onto
the heads' inner edges as it does on the slices before.
"""

from __future__ import annotations

import numpy as np
import pytest

from musclegui.core.mesh.geometry import MeshQuery
from musclegui.core.checks.quality import OUTSIDE_TOLERANCE

from tests.helpers.geometry import inner_points
from tests.helpers.samples import run


def turning_angles(fibre: np.ndarray) -> np.ndarray:
    """Turning angle (degrees) at every interior point of a polyline, measured independently of the engine."""
    a, b = np.diff(fibre, axis=0)[:-1], np.diff(fibre, axis=0)[1:]
    cos = np.einsum("ij,ij->i", a, b) / np.maximum(np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1), 1e-300)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


@pytest.mark.parametrize("name", ["two_head", "four_head"])
def test_no_top_vertex_floats_over_a_cleft(name):
    case, _, result = run(name)
    q = MeshQuery(case.muscle)
    grid = result.top_grid                                   # (columns, slices, 3)
    over_split = np.zeros(grid.shape[:2], dtype=bool)
    ss = result.params.surface_subdivision
    for s in result.splits:
        over_split[s.gap * ss + 1:(s.gap + 1) * ss, s.slice] = True
    off = q.signed_distance(grid.reshape(-1, 3)).reshape(grid.shape[:2])
    # Every top vertex lies on the muscle's surface (within the tolerance) or over a split.
    floating = (off > OUTSIDE_TOLERANCE) & ~over_split
    assert not floating.any(), f"{name}: top vertices {np.argwhere(floating).tolist()} float up to {off.max():.2f} mm"


def test_the_fibres_over_the_two_heads_cleft_stay_in_and_do_not_kink():
    case, _, result = run("two_head")
    q = MeshQuery(case.muscle)
    # Before: the columns over the cleft left the muscle by 2.6 mm and turned by 58.8 degrees inside it.
    worst = max(q.signed_distance(inner_points(f)).max() for f in result.fibres)
    assert worst < 2 * OUTSIDE_TOLERANCE
    kink = max(turning_angles(inner_points(np.asarray(f))).max() for f in result.fibres)
    assert kink < 40.0
    # The cleft's slice is split like the ones before it, between the same guides.
    assert {s.gap for s in result.splits} == {2}
    assert sorted(s.slice for s in result.splits) == [0, 1, 2, 3]
