"""The engine on the anatomy samples: two origins sharing 80/20 with a line insertion, and a fan whose insertion lies off the muscle."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from musclegui.core import Parameters, decompose, load_case
from musclegui.core.mesh.geometry import MeshQuery
from musclegui.core.mesh.polyline import resample

SAMPLES = Path(__file__).resolve().parents[2] / "resources" / "samples"


@pytest.fixture(scope="module")
def two_origin():
    case = load_case(SAMPLES / "two_origin")
    meta = json.loads((SAMPLES / "two_origin" / "sample.json").read_text())
    return case, meta, decompose(case, Parameters(seed=0))


@pytest.fixture(scope="module")
def fan():
    case = load_case(SAMPLES / "fan")
    return case, decompose(case, Parameters(seed=0))


def test_each_origin_gets_its_share(two_origin):
    case, meta, result = two_origin
    counts = np.bincount(result.start_area, minlength=2)
    shares = counts / counts.sum()
    for k, want in meta["origin_shares"].items():
        assert abs(shares[int(k)] - want) <= 0.03, (k, shares)
        figure = result.quality.area_fibres[f"START {k}"]
        assert figure["fibres"] == counts[int(k)] and figure["asked"] == pytest.approx(want, abs=0.01)
    # The thesis's free matching misses the share (here by giving the far origin more).
    free = decompose(case, Parameters(seed=0, area_shares="free"))
    free_share = np.count_nonzero(free.start_area == 1) / free.n_fibres
    assert abs(free_share - meta["origin_shares"]["1"]) > abs(shares[1] - meta["origin_shares"]["1"]) + 0.02


def test_the_far_origin_is_reached_by_tendon_runs_that_really_are_outside(two_origin):
    case, meta, result = two_origin
    query = MeshQuery(result.checked_case.muscle)
    far = np.flatnonzero(result.start_area == 1)
    assert np.median(result.tendon_length[far]) >= 0.8 * meta["small_origin_gap_mm"]
    pts = np.concatenate([result.fibres[i][~result.in_muscle[i]] for i in far])
    assert len(pts) and not query.contains(pts).any()


def test_the_line_insertion_is_covered_in_order(two_origin):
    case, meta, result = two_origin
    line = np.asarray(meta["line_attachments"][0]["points"], dtype=float)
    half = 0.5 * meta["line_attachments"][0]["band_width_mm"]
    assert any(n.code == "outline-is-line" for n in result.notices)
    dense = resample(line, 4000)
    ends = np.array([f[-1] for f in result.fibres])
    d, nearest = cKDTree(dense).query(ends)
    assert np.mean(d <= half + 0.05) >= 0.95
    # Spread over at least 80 % of the line's length.
    assert (nearest.max() - nearest.min()) / (len(dense) - 1) >= 0.8
    assert result.quality.ends_in_ring["END"] >= 0.95
    assert result.quality.crossing_pairs == 0
    # In order: across the top layer, the ends follow the guides' order along the line.
    top = np.flatnonzero((result.layer == 0) & (result.column >= 0))
    along = nearest[top[np.argsort(result.column[top])]]
    assert np.all(np.diff(along) >= 0) or np.all(np.diff(along) <= 0)


def test_the_fan_stays_inside_until_its_insertion(fan):
    case, result = fan
    q = result.quality
    assert q.inside_fraction >= 0.95
    assert q.fascicle_inside_fraction >= 0.95
    assert q.turn_p95 <= 30.0
    assert q.ends_in_ring == {"START": 1.0, "END": 1.0}
    # The insertion lies 5 mm beyond the tip: every END run is a tendon of about that length or more.
    query = MeshQuery(result.checked_case.muscle)
    assert q.tendon_fibres == result.n_fibres
    tails = np.concatenate([f[~m] for f, m in zip(result.fibres, result.in_muscle)])
    assert not query.contains(tails).any()
    assert np.percentile(result.tendon_length, 10) >= 4.0
