"""Each interpolation method's defining property, checked numerically."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from musclegui.core.parameters import METHODS
from musclegui.core.method.splines import PiecewiseCubic, fit

C2_METHODS = ("natural", "parabolic-runout", "cubic-runout")


def random_polylines(shape, seed=0):
    """Wiggly random-walk polylines of shape ``shape + (3,)``."""
    rng = np.random.default_rng(seed)
    return rng.normal(size=shape + (3,)).cumsum(axis=-2)


def spacing(spline):
    return np.diff(spline.knots, axis=-1)[..., None]  # (..., n-1, 1)


def d1_start(spline):
    """d/dt at the start of every segment, (..., n-1, 3)."""
    return spline.coeffs[..., 1, :] / spacing(spline)


def d1_end(spline):
    c = spline.coeffs
    return (c[..., 1, :] + 2 * c[..., 2, :] + 3 * c[..., 3, :]) / spacing(spline)


def d2_start(spline):
    return 2 * spline.coeffs[..., 2, :] / spacing(spline) ** 2


def d2_end(spline):
    c = spline.coeffs
    return (2 * c[..., 2, :] + 6 * c[..., 3, :]) / spacing(spline) ** 2


def chords(points):
    return np.linalg.norm(np.diff(points, axis=-2), axis=-1)


# --- reference implementations, deliberately slow and written independently ---


def barry_goldman(p, t, x):
    """The Barry-Goldman pyramid for the segment p[1]..p[2] at parameter x."""

    def lerp(a, b, ta, tb):
        return ((tb - x) * a + (x - ta) * b) / (tb - ta)

    a1 = lerp(p[0], p[1], t[0], t[1])
    a2 = lerp(p[1], p[2], t[1], t[2])
    a3 = lerp(p[2], p[3], t[2], t[3])
    b1 = lerp(a1, a2, t[0], t[2])
    b2 = lerp(a2, a3, t[1], t[3])
    return lerp(b1, b2, t[1], t[2])


def catmull_rom_reference(points, alpha, samples):
    """Pyramid-evaluated CR with mirrored phantom ends; (n-1, len(samples), 3)."""
    ext = np.vstack([2 * points[0] - points[1], points, 2 * points[-1] - points[-2]])
    t = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(ext, axis=0), axis=1) ** alpha)])
    out = []
    for s in range(len(points) - 1):
        tt = t[s : s + 4]
        out.append([barry_goldman(ext[s : s + 4], tt, tt[1] + u * (tt[2] - tt[1])) for u in samples])
    return np.array(out)


def c2_reference(points, method):
    """Second derivatives at the knots from the full (n x n) system, one coordinate at a time."""
    n = len(points)
    h = chords(points)
    a = np.zeros((n, n))
    for i in range(1, n - 1):
        a[i, i - 1 : i + 2] = h[i - 1], 2 * (h[i - 1] + h[i]), h[i]
    if method == "natural":
        a[0, 0] = a[-1, -1] = 1
    elif method == "parabolic-runout":
        a[0, :2] = 1, -1
        a[-1, -2:] = -1, 1
    else:
        a[0, :3] = 1, -2, 1
        a[-1, -3:] = 1, -2, 1
    slope = np.diff(points, axis=0) / h[:, None]
    rhs = np.zeros((n, 3))
    rhs[1:-1] = 6 * (slope[1:] - slope[:-1])
    return np.linalg.solve(a, rhs)


def polyline_self_intersections(q):
    """Number of crossings between non-adjacent segments of a 2D polyline."""

    def cross(u, v):
        return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]

    a, b = q[:-1, None], q[1:, None]
    c, d = q[None, :-1], q[None, 1:]
    crosses = (cross(b - a, c - a) * cross(b - a, d - a) < 0) & (cross(d - c, a - c) * cross(d - c, b - c) < 0)
    i, j = np.indices(crosses.shape)
    return int(np.count_nonzero(crosses & (j > i + 1)))


# --- properties every method shares ---


@pytest.mark.parametrize("method", METHODS)
def test_every_method_interpolates_the_vertices(method):
    points = random_polylines((4, 9))
    spline = fit(points, method)
    segs = np.arange(8)
    np.testing.assert_allclose(spline.evaluate(segs, np.zeros(8)), points[:, :-1], atol=1e-12)
    np.testing.assert_allclose(spline.evaluate(segs, np.ones(8)), points[:, 1:], atol=1e-12)
    np.testing.assert_array_equal(spline.subdivide(1)[:, :-1], points[:, :-1])
    np.testing.assert_allclose(spline.subdivide(1), points, atol=1e-12)


@pytest.mark.parametrize("method", METHODS)
def test_knots_are_chordal_or_centripetal(method):
    points = random_polylines((3, 7), seed=1)
    spline = fit(points, method)
    expected = np.sqrt(chords(points)) if method == "catmull-rom" else chords(points)
    np.testing.assert_array_equal(spline.knots[:, 0], 0.0)
    np.testing.assert_allclose(np.diff(spline.knots, axis=-1), expected, rtol=1e-12)


@pytest.mark.parametrize("method", METHODS)
def test_every_method_is_c1_at_inner_knots(method):
    points = random_polylines((5, 8), seed=2)
    spline = fit(points, method)
    np.testing.assert_allclose(d1_end(spline)[:, :-1], d1_start(spline)[:, 1:], rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("method", METHODS)
def test_evenly_spaced_collinear_points_give_the_straight_line(method):
    direction = np.array([0.3, -1.2, 2.0])
    points = np.array([1.0, 2.0, 3.0]) + np.arange(6)[:, None] * direction
    dense = fit(points, method).subdivide(7)
    expected = points[0] + np.linspace(0, 5, 5 * 7 + 1)[:, None] * direction
    np.testing.assert_allclose(dense, expected, atol=1e-12)


@pytest.mark.parametrize("method", METHODS)
def test_unevenly_spaced_collinear_points_stay_on_the_line(method):
    direction = np.array([1.0, 2.0, -2.0]) / 3.0
    along = np.array([0.0, 0.1, 2.0, 2.5, 7.0])
    points = np.array([4.0, 0.0, 1.0]) + along[:, None] * direction
    dense = fit(points, method).subdivide(20)
    offset = dense - points[0]
    off_line = offset - (offset @ direction)[:, None] * direction
    np.testing.assert_allclose(off_line, 0.0, atol=1e-12)
    if method != "catmull-rom":
        # Chordal knots are arc length along a line, so x(t) is exactly linear.
        spline = fit(points, method)
        t = np.linspace(0, spline.knots[-1], 31)
        np.testing.assert_allclose(spline.evaluate_param(t), points[0] + t[:, None] * direction, atol=1e-12)


# --- the C2 cubic splines ---


@pytest.mark.parametrize("method", C2_METHODS)
def test_c2_splines_are_c2_at_inner_knots(method):
    points = random_polylines((4, 9), seed=3)
    spline = fit(points, method)
    np.testing.assert_allclose(d2_end(spline)[:, :-1], d2_start(spline)[:, 1:], rtol=1e-8, atol=1e-8)


@pytest.mark.parametrize("method", C2_METHODS)
@pytest.mark.parametrize("n", [4, 5, 11])
def test_c2_splines_match_the_full_linear_system(method, n):
    points = random_polylines((n,), seed=n)
    spline = fit(points, method)
    second = c2_reference(points, method)
    np.testing.assert_allclose(d2_start(spline), second[:-1], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(d2_end(spline)[-1], second[-1], rtol=1e-9, atol=1e-9)


def test_natural_spline_matches_scipy_and_has_flat_ends():
    points = random_polylines((9,), seed=4)
    spline = fit(points, "natural")
    np.testing.assert_allclose(d2_start(spline)[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(d2_end(spline)[-1], 0.0, atol=1e-9)
    t = np.linspace(0, spline.knots[-1], 200)
    reference = CubicSpline(spline.knots, points, bc_type="natural")(t)
    np.testing.assert_allclose(spline.evaluate_param(t), reference, atol=1e-10)


def test_parabolic_runout_ends_are_parabolas():
    points = random_polylines((3, 8), seed=5)
    spline = fit(points, "parabolic-runout")
    scale = np.abs(spline.coeffs).max()
    np.testing.assert_allclose(spline.coeffs[:, [0, -1], 3, :], 0.0, atol=1e-12 * scale)
    second = d2_start(spline)
    np.testing.assert_allclose(second[:, 0], second[:, 1], rtol=1e-9)
    np.testing.assert_allclose(d2_end(spline)[:, -1], second[:, -1], rtol=1e-9)
    # ... and inside they are genuine cubics, so the test above is not vacuous.
    assert np.abs(spline.coeffs[:, 1:-1, 3, :]).max() > 1e-3


def test_cubic_runout_extrapolates_the_second_derivative_linearly():
    points = random_polylines((3, 8), seed=6)
    spline = fit(points, "cubic-runout")
    m = np.concatenate([d2_start(spline), d2_end(spline)[:, -1:]], axis=1)  # s'' at every knot
    np.testing.assert_allclose(m[:, 0], 2 * m[:, 1] - m[:, 2], rtol=1e-8, atol=1e-8)
    np.testing.assert_allclose(m[:, -1], 2 * m[:, -2] - m[:, -3], rtol=1e-8, atol=1e-8)
    assert np.abs(m[:, 0] - m[:, 1]).max() > 1e-3  # not the parabolic runout


def test_cubic_runout_with_three_points_falls_back_to_parabolic():
    points = random_polylines((2, 3), seed=7)
    cubic = fit(points, "cubic-runout")
    np.testing.assert_allclose(cubic.coeffs, fit(points, "parabolic-runout").coeffs, atol=1e-12)
    assert np.isfinite(cubic.coeffs).all()


# --- the constrained (Kruger) spline ---


def test_constrained_tangents_follow_kruger():
    points = random_polylines((6,), seed=8)
    spline = fit(points, "constrained")
    h = chords(points)[:, None]
    slope = np.diff(points, axis=0) / h
    tangent = np.concatenate([d1_start(spline), d1_end(spline)[-1:]])
    left, right = slope[:-1], slope[1:]
    expected = np.where(left * right > 0, 2 / (1 / left + 1 / right), 0.0)
    np.testing.assert_allclose(tangent[1:-1], expected, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(tangent[0], 1.5 * slope[0] - tangent[1] / 2, rtol=1e-10)
    np.testing.assert_allclose(tangent[-1], 1.5 * slope[-1] - tangent[-2] / 2, rtol=1e-10)


def test_constrained_tangent_is_zero_at_a_local_extremum():
    points = np.array([[0, 0, 0], [1, 2, 0.5], [2, 3, 1.0], [3, 1, 1.5], [4, 0.5, 1.0]], float)
    spline = fit(points, "constrained")
    tangent = np.concatenate([d1_start(spline), d1_end(spline)[-1:]])
    assert tangent[2, 1] == 0.0  # y peaks at vertex 2
    assert tangent[3, 2] == 0.0  # z peaks at vertex 3
    assert tangent[1, 1] > 0 and tangent[3, 1] < 0


def test_constrained_never_overshoots_between_consecutive_vertices():
    points = random_polylines((20, 10), seed=9)
    dense = fit(points, "constrained").subdivide(50)[:, :-1].reshape(20, 9, 50, 3)
    low = np.minimum(points[:, :-1], points[:, 1:])[:, :, None]
    high = np.maximum(points[:, :-1], points[:, 1:])[:, :, None]
    assert (dense >= low - 1e-12).all() and (dense <= high + 1e-12).all()
    # The natural spline on the same data does overshoot, so the check bites.
    natural = fit(points, "natural").subdivide(50)[:, :-1].reshape(20, 9, 50, 3)
    assert (natural < low - 1e-3).any()


def test_constrained_is_monotone_on_monotone_data():
    x = np.array([0.0, 0.1, 0.15, 2.0, 2.1, 5.0, 5.05])
    points = np.stack([x, x**2, np.sqrt(x)], axis=-1)
    dense = fit(points, "constrained").subdivide(40)
    assert (np.diff(dense, axis=0) >= -1e-12).all()


# --- centripetal Catmull-Rom ---


def test_catmull_rom_equals_the_barry_goldman_pyramid():
    points = random_polylines((7,), seed=10)
    samples = np.array([0.0, 0.13, 0.5, 0.77, 1.0])
    reference = catmull_rom_reference(points, 0.5, samples)  # includes the phantom end segments
    spline = fit(points, "catmull-rom")
    segs = np.repeat(np.arange(6), len(samples))
    got = spline.evaluate(segs, np.tile(samples, 6)).reshape(6, len(samples), 3)
    np.testing.assert_allclose(got, reference, atol=1e-11)


def test_catmull_rom_inner_tangent_is_the_pyramids_derivative():
    points = random_polylines((5,), seed=11)
    spline = fit(points, "catmull-rom")
    t = spline.knots
    eps = 1e-6
    tangent = np.concatenate([d1_start(spline), d1_end(spline)[-1:]])
    for i in (1, 2, 3):
        # The pyramids of the segments after vertex i (points i-1..i+2) and
        # before it (points i-2..i+1), differentiated at t_i (central
        # difference: each pyramid is one cubic polynomial in t).
        for first in (i - 1, i - 2):
            if first < 0 or first + 4 > len(points):
                continue
            p, tt = points[first : first + 4], t[first : first + 4]
            derivative = (barry_goldman(p, tt, t[i] + eps) - barry_goldman(p, tt, t[i] - eps)) / (2 * eps)
            np.testing.assert_allclose(tangent[i], derivative, rtol=1e-6, atol=1e-7)


def test_catmull_rom_ends_use_mirrored_phantom_vertices():
    points = random_polylines((2, 6), seed=12)
    spline = fit(points, "catmull-rom")
    h = np.diff(spline.knots, axis=-1)
    # The mirrored neighbour makes the end tangent the end chord over its knot spacing.
    np.testing.assert_allclose(d1_start(spline)[:, 0], (points[:, 1] - points[:, 0]) / h[:, :1], rtol=1e-10)
    np.testing.assert_allclose(d1_end(spline)[:, -1], (points[:, -1] - points[:, -2]) / h[:, -1:], rtol=1e-10)


def test_catmull_rom_has_no_loop_where_uniform_catmull_rom_loops():
    points = np.array([[0, 0, 0], [1, 1, 0], [1.1, 1, 0], [2.1, 0, 0]], float)
    samples = np.linspace(0, 1, 400)
    uniform = catmull_rom_reference(points, 0.0, samples)[1]
    assert polyline_self_intersections(uniform[:, :2]) > 0  # the configuration provokes a loop
    spline = fit(points, "catmull-rom")
    curve = spline.evaluate(np.ones(400, int), samples)
    assert polyline_self_intersections(curve[:, :2]) == 0
    c = spline.coeffs[1]
    velocity = c[1] + 2 * c[2] * samples[:, None] + 3 * c[3] * samples[:, None] ** 2
    assert np.linalg.norm(velocity, axis=1).min() > 0.1 * np.linalg.norm(points[2] - points[1])


# --- shapes, batches and evaluation ---


@pytest.mark.parametrize("method", METHODS)
def test_batch_equals_fitting_each_row_alone(method):
    points = random_polylines((2, 3, 6), seed=13)
    batch = fit(points, method)
    assert batch.knots.shape == (2, 3, 6) and batch.coeffs.shape == (2, 3, 5, 4, 3)
    assert batch.n_segments == 5
    for i in range(2):
        for j in range(3):
            alone = fit(points[i, j], method)
            np.testing.assert_allclose(batch.knots[i, j], alone.knots, rtol=1e-14)
            np.testing.assert_allclose(batch.coeffs[i, j], alone.coeffs, rtol=1e-12, atol=1e-13)


def test_shapes_of_single_and_empty_batches():
    single = fit(random_polylines((5,)))
    assert single.knots.shape == (5,) and single.coeffs.shape == (4, 4, 3)
    assert single.subdivide(3).shape == (13, 3)
    assert single.evaluate([0, 3], [0.5, 0.5]).shape == (2, 3)
    empty = fit(np.zeros((0, 5, 3)), "natural")
    assert empty.coeffs.shape == (0, 4, 4, 3)
    assert empty.subdivide(4).shape == (0, 17, 3)
    assert empty.evaluate_param(np.zeros((0, 2))).shape == (0, 2, 3)


@pytest.mark.parametrize("method", METHODS)
def test_subdivide_samples_evenly_in_the_local_parameter(method):
    points = random_polylines((3, 5), seed=14)
    spline = fit(points, method)
    dense = spline.subdivide(4)
    assert dense.shape == (3, 17, 3)
    segs = np.repeat(np.arange(4), 4)
    u = np.tile(np.arange(4) / 4, 4)
    np.testing.assert_allclose(dense[:, :-1], spline.evaluate(segs, u), atol=1e-12)
    np.testing.assert_array_equal(dense[:, ::4][:, :-1], points[:, :-1])
    np.testing.assert_allclose(dense[:, -1], points[:, -1], atol=1e-12)


@pytest.mark.parametrize("method", METHODS)
def test_evaluate_param_agrees_with_evaluate(method):
    points = random_polylines((4, 7), seed=15)
    spline = fit(points, method)
    rng = np.random.default_rng(0)
    seg = rng.integers(0, 6, size=(4, 25))
    u = rng.random((4, 25))
    u[:, :3] = 0.0  # exactly on a knot
    t0 = np.take_along_axis(spline.knots, seg, axis=-1)
    t1 = np.take_along_axis(spline.knots, seg + 1, axis=-1)
    t = t0 + u * (t1 - t0)
    np.testing.assert_allclose(spline.evaluate_param(t), spline.evaluate(seg, u), atol=1e-10)


def test_evaluate_param_clamps_to_the_ends():
    points = random_polylines((2, 4), seed=16)
    spline = fit(points)
    t = np.array([[-5.0, 1e9], [-1e-3, 1e3]])
    got = spline.evaluate_param(t)
    np.testing.assert_allclose(got[:, 0], points[:, 0], atol=1e-12)
    np.testing.assert_allclose(got[:, 1], points[:, -1], atol=1e-12)


def test_evaluate_broadcasts_shared_samples_over_the_batch():
    points = random_polylines((3, 4), seed=17)
    spline = fit(points)
    shared = spline.evaluate(np.array([0, 2]), np.array([0.25, 0.75]))
    explicit = spline.evaluate(np.tile([0, 2], (3, 1)), np.tile([0.25, 0.75], (3, 1)))
    assert shared.shape == (3, 2, 3)
    np.testing.assert_array_equal(shared, explicit)
    np.testing.assert_allclose(spline.evaluate_param(np.array([0.0])), points[:, :1], atol=1e-12)


# --- degenerate input ---


@pytest.mark.parametrize("method", METHODS)
def test_two_points_give_the_straight_segment(method):
    points = np.array([[[1.0, 2.0, 3.0], [4.0, 0.0, -1.0]], [[0.0, 0.0, 0.0], [0.0, 0.0, 2.0]]])
    spline = fit(points, method)
    u = np.linspace(0, 1, 9)
    expected = points[:, :1] + u[:, None] * (points[:, 1:] - points[:, :1])
    np.testing.assert_allclose(spline.evaluate(np.zeros(9, int), u), expected, atol=1e-12)


@pytest.mark.parametrize("method", METHODS)
def test_three_points_are_fitted(method):
    points = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 0.0], [2.0, 0.0, 1.0]])
    spline = fit(points, method)
    np.testing.assert_allclose(spline.subdivide(1), points, atol=1e-12)
    np.testing.assert_allclose(d1_end(spline)[0], d1_start(spline)[1], atol=1e-12)
    assert np.abs(spline.coeffs[:, 2:]).max() > 0.01  # curved, not the polyline


@pytest.mark.parametrize("method", METHODS)
def test_coincident_points_stay_finite_and_interpolated(method):
    points = np.array(
        [
            [[0, 0, 0], [0, 0, 0], [1, 0, 0], [1, 1, 0], [1, 1, 0], [2, 1, 1]],
            [[0, 0, 0], [1, 0, 0], [1, 1, 0], [2, 2, 0], [3, 2, 1], [3, 2, 1]],
            [[5, 5, 5]] * 6,
        ],
        float,
    )
    spline = fit(points, method)
    assert np.isfinite(spline.coeffs).all() and np.isfinite(spline.knots).all()
    assert (np.diff(spline.knots, axis=-1) > 0).all()
    dense = spline.subdivide(8)
    assert np.isfinite(dense).all()
    np.testing.assert_allclose(dense[:, ::8], points, atol=1e-9)
    np.testing.assert_allclose(dense[2], 5.0, atol=1e-12)
    # A zero chord must not blow the curve up.
    extent = np.abs(points).max()
    assert np.abs(dense).max() < 3 * extent


def test_nearly_coincident_points_stay_bounded():
    points = np.array([[0, 0, 0], [1, 0, 0], [1 + 1e-13, 1e-13, 0], [2, 1, 0], [3, 1, 0]], float)
    for method in METHODS:
        dense = fit(points, method).subdivide(10)
        assert np.isfinite(dense).all()
        assert np.abs(dense).max() < 4, method


# --- bad input ---


@pytest.mark.parametrize(
    "points, message",
    [
        (np.zeros((1, 3)), "at least 2 vertices"),
        (np.zeros((4, 0, 3)), "at least 2 vertices"),
        (np.zeros((5, 2)), r"\(\.\.\., n, 3\)"),
        (np.zeros(3), r"\(\.\.\., n, 3\)"),
        (np.array([[0, 0, 0], [1, np.nan, 0]]), "NaN or infinite"),
        (np.array([[0, 0, 0], [1, np.inf, 0]]), "NaN or infinite"),
    ],
)
def test_bad_points_are_rejected(points, message):
    with pytest.raises(ValueError, match=message):
        fit(points)


def test_unknown_method_lists_the_valid_ones():
    with pytest.raises(ValueError, match="bezier") as info:
        fit(np.zeros((3, 3)), "bezier")
    for name in METHODS:
        assert name in str(info.value)


def test_bad_evaluation_arguments_are_rejected():
    spline = fit(random_polylines((2, 4)))
    with pytest.raises(ValueError, match="at least 1"):
        spline.subdivide(0)
    with pytest.raises(ValueError, match="out of range"):
        spline.evaluate([[3], [0]], [[0.5], [0.5]])
    with pytest.raises(ValueError, match="out of range"):
        spline.evaluate([-1], [0.5])
    with pytest.raises(ValueError, match="do not match"):
        PiecewiseCubic(knots=np.zeros(4), coeffs=np.zeros((4, 4, 3)))
