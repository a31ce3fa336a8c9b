"""Parametric interpolation splines through polylines (thesis 6.1; docs/method.md "Splines").

Every stage that interpolates (the cross-splines over the guide fibres, the
lengthwise smoothing of the final fibres) calls :func:`fit` and then samples
the returned :class:`PiecewiseCubic`. All five methods of the thesis are
parametric: x, y and z are interpolated separately over one shared parameter
``t``, and every segment is stored as a cubic in its local parameter
``u = (t - t_i) / (t_{i+1} - t_i)`` in ``[0, 1]``.

The methods are written by hand, vectorised over any batch of polylines,
because scipy has no runout end conditions, no constrained (Kruger) spline and
no centripetal Catmull-Rom, and its ``CubicSpline`` fits one curve at a time.
The three C2 variants share one batched Thomas sweep: the parabolic and cubic
runout end conditions only change the first and last rows of the tridiagonal
system once the end unknowns are eliminated.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from musclegui.core.parameters import METHODS

__all__ = ["METHODS", "PiecewiseCubic", "fit"]

#: Smallest knot spacing, relative to the curve's total parameter length. A
#: zero chord (coincident consecutive points) would otherwise divide by zero;
#: 1e-9 keeps the knots strictly increasing far above rounding.
_MIN_SPACING = 1e-9


@dataclass(frozen=True)
class PiecewiseCubic:
    """A batch of parametric piecewise-cubic curves in 3D.

    Parameters
    ----------
    knots : numpy.ndarray
        ``(..., n)`` parameter value at each input vertex, strictly increasing
        along the last axis.
    coeffs : numpy.ndarray
        ``(..., n-1, 4, 3)``; segment ``s`` is
        ``P(u) = c0 + c1*u + c2*u**2 + c3*u**3`` with ``u`` in ``[0, 1]``.
        ``c0`` is the segment's first input vertex exactly.
    """

    knots: np.ndarray
    coeffs: np.ndarray

    def __post_init__(self):
        knots, coeffs = self.knots, self.coeffs
        if (
            coeffs.ndim < 3
            or coeffs.shape[-2:] != (4, 3)
            or knots.shape[:-1] != coeffs.shape[:-3]
            or knots.shape[-1] != coeffs.shape[-3] + 1
        ):
            raise ValueError(
                f"knots (..., n) and coeffs (..., n-1, 4, 3) do not match: {knots.shape} and {coeffs.shape}"
            )

    @property
    def n_segments(self) -> int:
        """Number of cubic segments per curve (input vertices minus one)."""
        return self.coeffs.shape[-3]

    @property
    def batch_shape(self) -> tuple:
        """Leading shape of the batch of curves (``()`` for a single curve)."""
        return self.knots.shape[:-1]

    def evaluate(self, seg, u) -> np.ndarray:
        """Evaluate at local parameters.

        Parameters
        ----------
        seg : array_like of int
            Segment index, shape ``batch_shape + (k,)`` or broadcastable to it.
        u : array_like of float
            Local parameter in ``[0, 1]`` (not clamped), same broadcasting rule.

        Returns
        -------
        numpy.ndarray
            ``batch_shape + (k, 3)``.
        """
        seg = np.asarray(seg)
        u = np.asarray(u, dtype=float)
        if seg.size and not np.issubdtype(seg.dtype, np.integer):
            raise ValueError(f"seg must be integers, got dtype {seg.dtype}")
        shape = np.broadcast_shapes(self.batch_shape + (1,), seg.shape, u.shape)
        if len(shape) != len(self.batch_shape) + 1:
            raise ValueError(
                f"seg {seg.shape} and u {u.shape} must broadcast to batch shape {self.batch_shape} + (k,)"
            )
        seg = np.broadcast_to(seg, shape)
        u = np.broadcast_to(u, shape)
        if seg.size and (seg.min() < 0 or seg.max() >= self.n_segments):
            raise ValueError(f"segment index out of range [0, {self.n_segments - 1}]")
        c = np.take_along_axis(self.coeffs, seg[..., None, None], axis=-3)  # (..., k, 4, 3)
        uu = u[..., None]
        return ((c[..., 3, :] * uu + c[..., 2, :]) * uu + c[..., 1, :]) * uu + c[..., 0, :]

    def evaluate_param(self, t) -> np.ndarray:
        """Evaluate at global parameter values (knot units).

        Parameters
        ----------
        t : array_like of float
            Shape ``batch_shape + (k,)`` or broadcastable to it; clamped to
            ``[knots[..., 0], knots[..., -1]]``.

        Returns
        -------
        numpy.ndarray
            ``batch_shape + (k, 3)``.
        """
        knots = self.knots
        t = np.asarray(t, dtype=float)
        shape = np.broadcast_shapes(self.batch_shape + (1,), t.shape)
        if len(shape) != len(self.batch_shape) + 1:
            raise ValueError(f"t {t.shape} must broadcast to batch shape {self.batch_shape} + (k,)")
        t = np.clip(np.broadcast_to(t, shape), knots[..., :1], knots[..., -1:])
        n = knots.shape[-1]
        k = shape[-1]
        flat_k = knots.reshape(-1, n)
        flat_t = t.reshape(-1, k)
        rows = flat_k.shape[0]
        if n == 2 or rows == 0 or k == 0:
            seg = np.zeros(flat_t.shape, dtype=np.intp)
        else:
            # One global searchsorted instead of one per row: normalise each row
            # to [0, 1] and shift row r by 2r so the rows stay apart and sorted.
            # t and knots go through identical arithmetic, so a t exactly on a
            # knot still lands on it.
            start = flat_k[:, :1]
            span = flat_k[:, -1:] - start
            offset = 2.0 * np.arange(rows, dtype=float)[:, None]
            inner = ((flat_k[:, 1:-1] - start) / span + offset).ravel()
            found = np.searchsorted(inner, ((flat_t - start) / span + offset).ravel(), side="right")
            seg = found.reshape(rows, k) - (n - 2) * np.arange(rows)[:, None]
            np.clip(seg, 0, n - 2, out=seg)
        t0 = np.take_along_axis(flat_k, seg, axis=-1)
        t1 = np.take_along_axis(flat_k, seg + 1, axis=-1)
        u = np.clip((flat_t - t0) / (t1 - t0), 0.0, 1.0)
        return self.evaluate(seg.reshape(shape), u.reshape(shape))

    def subdivide(self, k: int) -> np.ndarray:
        """Sample every segment at ``u = i/k``, ``i = 0..k-1``, plus the last vertex.

        Parameters
        ----------
        k : int
            New segments per input segment (k-1 new points inside each); 1
            returns the input vertices.

        Returns
        -------
        numpy.ndarray
            ``(..., (n-1)*k + 1, 3)``. The input vertices come out exactly,
            except the very last one, which is evaluated at ``u = 1`` and so
            matches only to rounding.
        """
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
            raise ValueError(f"k must be a whole number of at least 1, got {k!r}")
        n_seg = self.n_segments
        u = np.arange(k, dtype=float) / k
        powers = np.stack([np.ones_like(u), u, u * u, u * u * u], axis=-1)  # (k, 4)
        # One BLAS product instead of a batch of tiny (k, 4) @ (4, 3) ones:
        # the block matrix maps a segment's 12 coefficients (j, c) straight
        # to its k samples (i, c). Its zeros add exactly, so the samples at
        # u = 0 are the stored vertices bit for bit.
        block = np.einsum("ij,cd->jcid", powers, np.eye(3)).reshape(12, 3 * k)
        coeffs = self.coeffs.reshape(-1, n_seg, 12)
        rows = coeffs.shape[0]
        out = np.empty((rows, n_seg * k + 1, 3))
        # The reshape below is always a view (the slice's last two axes are
        # contiguous together), so matmul writes straight into ``out``.
        np.matmul(coeffs, block, out=out[:, :-1, :].reshape(rows, n_seg, 3 * k))
        out[:, -1, :] = self.coeffs[..., -1, :, :].sum(axis=-2).reshape(rows, 3)
        return out.reshape(self.batch_shape + (n_seg * k + 1, 3))


def fit(points, method: str = "catmull-rom") -> PiecewiseCubic:
    """Fit an interpolating parametric spline through each polyline of a batch.

    Parameters
    ----------
    points : array_like
        ``(..., n, 3)`` with ``n >= 2``; any leading batch shape, all rows
        sharing ``n``.
    method : str
        One of :data:`METHODS`:

        ``"catmull-rom"``
            Centripetal Catmull-Rom (knot spacing = sqrt of chord), the
            Barry-Goldman pyramid in closed form; mirrored phantom vertices at
            the ends. C1.
        ``"natural"``
            Chordal C2 cubic spline with s'' = 0 at both ends.
        ``"parabolic-runout"``
            Chordal C2 with s''_0 = s''_1 and s''_{n-1} = s''_{n-2}.
        ``"cubic-runout"``
            Chordal C2 with s''_0 = 2 s''_1 - s''_2 at both ends (parabolic
            runout when n = 3).
        ``"constrained"``
            Kruger's constrained cubic spline: chordal, C1, harmonic-mean
            tangents, never overshoots between two consecutive vertices.

        With ``n = 2`` every method gives the straight segment.

    Returns
    -------
    PiecewiseCubic
        knots ``(..., n)`` starting at 0, coeffs ``(..., n-1, 4, 3)``.

    Raises
    ------
    ValueError
        On an unknown method, a wrong shape, fewer than 2 vertices or
        non-finite coordinates.
    """
    if method not in METHODS:
        raise ValueError(f"unknown spline method {method!r}; valid methods are {', '.join(METHODS)}")
    points = np.asarray(points, dtype=float)
    if points.ndim < 2 or points.shape[-1] != 3:
        raise ValueError(f"points must have shape (..., n, 3), got {points.shape}")
    if points.shape[-2] < 2:
        raise ValueError(f"a spline needs at least 2 vertices per curve, got {points.shape[-2]}")
    if not np.isfinite(points).all():
        raise ValueError("points contain NaN or infinite coordinates")

    batch = points.shape[:-2]
    n = points.shape[-2]
    # Work in a (n, 3, rows) layout: every elementwise operation below then
    # runs over long contiguous rows instead of numpy's slow inner loops of
    # length 3, which made the whole fit about twice as slow.
    x = np.ascontiguousarray(points.reshape(-1, n, 3).transpose(1, 2, 0))
    delta = x[1:] - x[:-1]  # (n-1, 3, rows)
    chord = np.sqrt(delta[:, 0] * delta[:, 0] + delta[:, 1] * delta[:, 1] + delta[:, 2] * delta[:, 2])
    spacing = _floor_spacing(np.sqrt(chord) if method == "catmull-rom" else chord)  # (n-1, rows)

    if method == "catmull-rom":
        coeffs = _hermite(x, delta, spacing, _catmull_rom_tangents(x, delta, spacing))
    elif method == "constrained":
        coeffs = _hermite(x, delta, spacing, _constrained_tangents(delta, spacing))
    else:
        coeffs = _c2_coeffs(x, delta, spacing, method)

    rows = x.shape[-1]
    knots = np.zeros((rows, n))
    np.cumsum(spacing.T, axis=-1, out=knots[:, 1:])
    coeffs = np.ascontiguousarray(coeffs.transpose(3, 0, 1, 2))
    return PiecewiseCubic(knots=knots.reshape(batch + (n,)), coeffs=coeffs.reshape(batch + (n - 1, 4, 3)))


# The helpers below use the internal layout: vertices (n, 3, rows), knot
# spacings (n-1, rows), coefficients (n-1, 4, 3, rows).


def _floor_spacing(spacing: np.ndarray) -> np.ndarray:
    """Raise zero or tiny knot spacings to a small fraction of the row's total.

    A row whose points all coincide has no length to be relative to; it gets
    unit spacing (the curve is then the constant point anyway).
    """
    total = spacing.sum(axis=0)
    floor = np.where(total > 0, _MIN_SPACING * total, 1.0)
    return np.maximum(spacing, floor)


def _hermite(x, delta, h, tangents) -> np.ndarray:
    """Local-u cubic coefficients from end points and d/dt tangents at each vertex.

    ``tangents`` is ``(n, 3, rows)`` in global parameter units; multiplying by
    the segment's spacing turns them into d/du.
    """
    hh = h[:, None, :]
    m0 = tangents[:-1] * hh
    m1 = tangents[1:] * hh
    coeffs = np.empty((delta.shape[0], 4) + delta.shape[1:])
    coeffs[:, 0] = x[:-1]
    coeffs[:, 1] = m0
    coeffs[:, 2] = 3.0 * delta - 2.0 * m0 - m1
    coeffs[:, 3] = m0 + m1 - 2.0 * delta
    return coeffs


def _catmull_rom_tangents(x, delta, h) -> np.ndarray:
    """d/dt at each vertex of the non-uniform Catmull-Rom (Barry-Goldman) curve.

    Expanding the Barry-Goldman pyramid over P_{i-1}, P_i, P_{i+1} (knot
    spacings h_l, h_r) and differentiating at t_i gives
    ``(P_i - P_{i-1})/h_l - (P_{i+1} - P_{i-1})/(h_l + h_r) + (P_{i+1} - P_i)/h_r``.
    The pyramid is a cubic in t that interpolates P_i and P_{i+1}, so the
    Hermite cubic with these end tangents *is* the pyramid, exactly. Because
    the tangent at P_i depends only on its two neighbours, adjacent segments
    share it and the curve is C1.

    The phantom vertices P_{-1} = 2P_0 - P_1 and P_n = 2P_{n-1} - P_{n-2} sit
    one chord away, so their centripetal spacing equals the end segment's; the
    tangent formula then collapses to the end segment's slope.
    """
    slope = delta / h[:, None, :]
    tangents = np.empty(x.shape)
    tangents[0] = slope[0]
    tangents[-1] = slope[-1]
    tangents[1:-1] = slope[:-1] + slope[1:] - (x[2:] - x[:-2]) / (h[:-1] + h[1:])[:, None, :]
    return tangents


def _constrained_tangents(delta, h) -> np.ndarray:
    """Kruger's (2001) constrained-spline tangents, per coordinate, d/dt.

    Inner tangents are the harmonic mean of the two neighbouring slopes,
    ``2 / (1/d_{i-1} + 1/d_i)``, and 0 where the slopes differ in sign or one
    is 0 (so a local extremum gets a flat tangent). The harmonic mean is at
    most twice the smaller slope, which keeps every segment monotone.
    """
    slope = delta / h[:, None, :]
    tangents = np.empty((slope.shape[0] + 1,) + slope.shape[1:])
    if slope.shape[0] == 1:
        tangents[:] = slope
        return tangents
    left = slope[:-1]
    right = slope[1:]
    product = left * right
    same = product > 0
    inner = tangents[1:-1]
    np.divide(2.0 * product, np.where(same, left + right, 1.0), out=inner)
    inner[~same] = 0.0
    tangents[0] = 1.5 * slope[0] - 0.5 * inner[0]
    tangents[-1] = 1.5 * slope[-1] - 0.5 * inner[-1]
    return tangents


def _c2_coeffs(x, delta, h, method: str) -> np.ndarray:
    """Local-u coefficients of the chordal C2 cubic splines.

    Solves for the second derivatives M_i = s''(t_i). Inner rows are the usual
    ``h_{i-1} M_{i-1} + 2(h_{i-1} + h_i) M_i + h_i M_{i+1} = 6 (d_i - d_{i-1})``;
    the end conditions are substituted into the first and last inner rows,
    which keeps the system tridiagonal and strictly diagonally dominant (so
    Thomas needs no pivoting) for every positive spacing.
    """
    n = x.shape[0]
    second = np.zeros(x.shape)  # M, (n, 3, rows)
    if n > 2:
        slope = delta / h[:, None, :]
        sub = h[:-1].copy()
        diag = 2.0 * (h[:-1] + h[1:])
        sup = h[1:].copy()
        rhs = 6.0 * (slope[1:] - slope[:-1])
        if method == "cubic-runout" and n == 3:
            # Both cubic-runout conditions reduce to M0 - 2M1 + M2 = 0 and
            # leave the system singular; the parabolic runout satisfies it.
            method = "parabolic-runout"
        if method == "parabolic-runout":
            # M0 = M1 and M_{n-1} = M_{n-2}.
            diag[0] += h[0]
            diag[-1] += h[-1]
        elif method == "cubic-runout":
            # M0 = 2M1 - M2 and M_{n-1} = 2M_{n-2} - M_{n-3}.
            diag[0] += 2.0 * h[0]
            sup[0] -= h[0]
            diag[-1] += 2.0 * h[-1]
            sub[-1] -= h[-1]
        _thomas(sub, diag, sup, rhs, out=second[1:-1])
        if method == "parabolic-runout":
            second[0] = second[1]
            second[-1] = second[-2]
        elif method == "cubic-runout":
            second[0] = 2.0 * second[1] - second[2]
            second[-1] = 2.0 * second[-2] - second[-3]
    h2 = (h * h)[:, None, :]
    coeffs = np.empty((n - 1, 4) + x.shape[1:])
    coeffs[:, 0] = x[:-1]
    coeffs[:, 2] = 0.5 * h2 * second[:-1]
    coeffs[:, 3] = h2 * (second[1:] - second[:-1]) / 6.0
    coeffs[:, 1] = delta - coeffs[:, 2] - coeffs[:, 3]
    return coeffs


def _thomas(sub, diag, sup, rhs, out) -> None:
    """Solve a batch of tridiagonal systems; the loop runs over rows, not the batch.

    Parameters
    ----------
    sub, diag, sup : numpy.ndarray
        ``(m, rows)``; ``sub[0]`` and ``sup[-1]`` are ignored.
    rhs : numpy.ndarray
        ``(m, 3, rows)``; the three coordinates share the matrix. Overwritten.
    out : numpy.ndarray
        ``(m, 3, rows)``, receives the solution.
    """
    m = diag.shape[0]
    sup_prime = np.empty(diag.shape)
    pivot = diag[0]
    sup_prime[0] = sup[0] / pivot
    rhs[0] /= pivot
    for i in range(1, m):
        pivot = diag[i] - sub[i] * sup_prime[i - 1]
        sup_prime[i] = sup[i] / pivot
        rhs[i] -= sub[i] * rhs[i - 1]
        rhs[i] /= pivot
    out[m - 1] = rhs[m - 1]
    for i in range(m - 2, -1, -1):
        np.subtract(rhs[i], sup_prime[i] * out[i + 1], out=out[i])
