"""Shortening stops when a round no longer brings the bends down, and keeps the best round (issue 7.6)."""

from __future__ import annotations

import numpy as np

import musclegui.core.method.pipeline as pipeline
from musclegui.core import Parameters, decompose
from musclegui.core.method.attach import Attachment, arc_lengths, excess_bend, match, point_at
from musclegui.core.errors import Notice
from musclegui.core.model import Side
from scipy.spatial import cKDTree

from tests.helpers.samples import run


def every_round(fibres, depth, side_points, threshold, max_shortening, max_rounds, cancel=None):
    """The thesis's rule, as the engine had it: shorten until no bend is over, or all rounds are spent; keep the last."""
    lengths = arc_lengths(fibres)
    window = np.column_stack([np.zeros(len(fibres)), lengths[:, -1]])
    keep = 1.0 - max_shortening * np.clip(depth, 0.0, 1.0)
    results, rounds = {}, {}
    for side in (Side.START, Side.END):
        spec = side_points[side]
        points, area = (spec.points, spec.area) if hasattr(spec, "points") else spec
        tree, from_end = cKDTree(points), side is Side.END
        r = 0
        while True:
            p1, p2, _ = point_at(fibres, lengths, window[:, 1 if from_end else 0], from_end)
            res = match(p1, p2, points, area, tree)
            if r >= max_rounds or not (res.angle > threshold).any():
                break
            span = window[:, 1] - window[:, 0]
            if from_end:
                window[:, 1] = window[:, 0] + span * keep
            else:
                window[:, 0] = window[:, 1] - span * keep
            r += 1
        results[side], rounds[side] = res, r
    ex_s, ex_e = results[Side.START].angle > threshold, results[Side.END].angle > threshold
    notices = [Notice("bend-exceeds", "old rule", fibres=tuple(np.flatnonzero(ex_s | ex_e)))] if (ex_s | ex_e).any() else []
    return Attachment(window, results[Side.START], results[Side.END], max(rounds.values()), ex_s, ex_e, notices)


def kept(result) -> np.ndarray:
    """Length of each fibre between its attachment segments: the part of the volume fibre it keeps."""
    step = result.params.interpolation_subdivision
    return np.array([np.linalg.norm(np.diff(f[step:len(f) - step], axis=0), axis=1).sum() for f in result.fibres])


def test_iliacus_keeps_more_length_and_no_more_fibres_over_the_threshold(monkeypatch):
    # Seed 1: on the pelvic side rounds 8 to 10 bring the bends no lower (3, 3, 1, then 7 fibres over).
    # (With seed 0 every round helps until none is over, after 7, and both rules agree.)
    case, _, _ = run("iliacus")
    # The thesis's runs: kept() measures between the straight attachment segments.
    now = decompose(case, Parameters(seed=1, tendon_runs=False))
    monkeypatch.setattr(pipeline, "attach", every_round)
    before = decompose(case, Parameters(seed=1, tendon_runs=False))
    assert before.shortening_rounds == 10 and len(before.exceeding) > 0     # the old rule spends every round
    assert len(now.exceeding) <= len(before.exceeding)
    deep = now.depth > 0.8
    assert kept(now)[deep].sum() > 1.05 * kept(before)[deep].sum()
    assert np.median(kept(now)[deep] / kept(before)[deep]) > 1.05
    # The kept round is the one with the least excess bend on each side, not merely the last one tried.
    threshold = now.params.pennation_threshold
    assert excess_bend(now.start_angle, threshold) <= excess_bend(before.start_angle, threshold)


def test_rounds_that_help_still_shorten():
    _, _, result = run("pennate")
    # The pennate sample's END side needs four rounds to bring 90 fibres under the threshold.
    assert result.shortening_rounds >= 3
    assert len(result.exceeding) == 0


def test_a_side_that_cannot_be_mended_stops_after_two_rounds_without_progress():
    from tests.helpers.geometry import sharp_case
    from musclegui.core.method.attach import attach

    fib, depth, start, end_pts = sharp_case()
    sides = {Side.START: (start, np.zeros(5, dtype=int)), Side.END: (end_pts, np.ones(5, dtype=int))}
    calls = []
    import musclegui.core.method.attach as attach_module
    real = attach_module.match

    def counting(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    attach_module.match = counting
    try:
        res = attach(fib, depth, sides, np.radians(80), 0.1, 50)
    finally:
        attach_module.match = real
    # The top fibre can never be mended: shortening stops long before 50 rounds.
    assert res.exceeds_end[0]
    assert len(calls) < 50
    assert res.tried >= res.rounds
    length = res.window[:, 1] - res.window[:, 0]
    assert np.allclose(length, 100.0 * (1 - 0.1 * depth) ** res.rounds)
