"""Stage 5 (thesis 5.6; docs/method.md): fibre layers through the depth, their offsets, and side fibres."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from musclegui.core.method import splines
from musclegui.core.model import BOTTOM, INNER, LEFT, RIGHT, TOP


@dataclass
class Volume:
    """Fibres through the muscle's volume, before attachment.

    Attributes
    ----------
    fibres : (F, M, 3) ndarray
        Every fibre has one vertex per slice.
    depth : (F,) ndarray
        Depth fraction l in [0, 1] (0 = top, 1 = bottom), offsets included.
    layer : (F,) int ndarray
    group : (F,) int ndarray
        Index into :data:`musclegui.core.model.GROUPS`.
    column : (F,) int ndarray
        Top-grid fibre each fibre was built from (-1 for side fibres).
    """

    fibres: np.ndarray
    depth: np.ndarray
    layer: np.ndarray
    group: np.ndarray
    column: np.ndarray


def fibre_count(n_guides: int, ss: int, vs: int) -> int:
    """Number of output fibres: (SS*(n-1)+1)*(VS+1) layer fibres plus VS-1 side fibres per side.

    This is the count of the same group's later C++ code; for 5 guides at
    SS = VS = 5 it gives 134.
    """
    return (ss * (n_guides - 1) + 1) * (vs + 1) + 2 * (vs - 1)


def _layer(top, normals, thickness, frac, shift, pull):
    """One layer: every fibre at depth ``frac + shift`` of the thickness, then pulled sideways."""
    g = top + normals[None, :, :] * ((frac + shift)[:, None] * thickness)[..., None]
    if pull is not None and len(g) > 1:
        towards = np.zeros_like(g)
        towards[:-1] = g[1:] - g[:-1]  # the last fibre has no neighbour to move towards
        g = g + towards * pull[:, None, None]
    return g


def _side_fibres(top, bottom, vs, method, left):
    idx = [1, 0] if left else [-2, -1]
    quad = np.stack([top[idx[0]], top[idx[1]], bottom[idx[1]], bottom[idx[0]]], axis=1)  # (M, 4, 3)
    curve = splines.fit(quad, method)
    m = quad.shape[0]
    u = np.arange(1, vs) / vs
    seg = np.ones((m, len(u)), dtype=np.int64)
    pts = curve.evaluate(seg, np.broadcast_to(u, (m, len(u))))  # (M, VS-1, 3)
    return np.transpose(pts, (1, 0, 2))


def _crowded(layers: np.ndarray, sides: np.ndarray, edge_cols: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """Mark inner-layer fibres that come closer than ``limit`` to a neighbour.

    Only index neighbours can collide: a fibre moves at most one spacing
    towards its right-hand neighbour and half a layer step up or down, so
    fibres two columns or two layers apart stay apart.

    Parameters
    ----------
    layers : (V, N, B, 3) array
        Layer fibres at the belly slices.
    sides : (S, B, 3) array
        Side fibres at the belly slices.
    edge_cols : (E,) int array
        Columns the side fibres can come near.
    limit : (B,) array

    Returns
    -------
    (V, N) bool ndarray
        The fibre to redraw of every crowded pair.
    """
    v, n = layers.shape[:2]
    bad = np.zeros((v, n), dtype=bool)

    def close(a, b):
        return (np.linalg.norm(a - b, axis=-1) < limit).any(axis=-1)

    if n > 1:
        # Fibre i is pulled towards fibre i+1, so it is i that must be redrawn.
        bad[:, :-1] |= close(layers[:, 1:], layers[:, :-1])
    if v > 1:
        for di in (-1, 0, 1):
            lo, hi = max(0, -di), n - max(0, di)
            pair = close(layers[1:, lo:hi], layers[:-1, lo + di:hi + di])
            bad[1:-1, lo:hi] |= pair[:-1]
            # Next to the bottom layer (which stays fixed) the shallower fibre moves.
            bad[-2, lo + di:hi + di] |= pair[-1]
    if len(sides):
        near = close(layers[:, edge_cols][:, :, None], sides[None, None])  # (V, E, S)
        bad[:, edge_cols] |= near.any(axis=-1)
    return bad


def build_volume(top: np.ndarray, normals: np.ndarray, thickness: np.ndarray, vs: int, method: str,
                 offset: bool, rng: np.random.Generator, max_redraws: int = 30,
                 split_columns: np.ndarray | None = None) -> Volume:
    """Build the layers G_v = F + n * v/VS * d, the random offsets and the side fibres.

    With ``offset`` every inner-layer fibre gets one vertical shift in
    [-step/2, step/2) of its depth and moves a random fraction in [0, 1) of
    the way towards its neighbour on the same layer (thesis 5.6.1). Purely
    random draws sometimes put two fibres of neighbouring layers almost on
    top of each other; we redraw the offsets of such a fibre (seeded, so the
    result stays reproducible) until no two fibres in the belly are closer
    than a quarter of the nominal fibre spacing.

    Parameters
    ----------
    top : (N, M, 3) array
        Top-surface fibres.
    normals : (M, 3) array
        Slice normals, into the muscle.
    thickness : (N, M) array
    vs : int
        VolumeSubdivision.
    method : str
        Spline method for the side fibres.
    offset : bool
        DoOffsetFibers.
    rng : numpy.random.Generator
    max_redraws : int
        Rounds of offset redraws for too-close fibres.
    split_columns : array of int, optional
        Top fibres whose right-hand neighbour lies across a split between
        heads. They are not pulled sideways: the pull would carry them into
        the gap.

    Returns
    -------
    Volume
    """
    n, m, _ = top.shape
    step = 1.0 / vs
    fracs = np.arange(vs + 1) * step
    inner = np.arange(1, vs)
    shift = np.zeros((vs + 1, n))
    pull = np.zeros((vs + 1, n))
    no_pull = np.zeros(n, dtype=bool)
    if split_columns is not None and len(split_columns):
        no_pull[np.asarray(split_columns, dtype=np.int64)] = True
    if offset and len(inner):
        shift[inner] = rng.uniform(-0.5 * step, 0.5 * step, size=(len(inner), n))
        pull[inner] = rng.random((len(inner), n))
        pull[:, no_pull] = 0.0
    layers = np.stack([_layer(top, normals, thickness, fracs[v], shift[v], pull[v] if offset else None)
                       for v in range(vs + 1)])  # (VS+1, N, M, 3)
    if vs > 1:
        left = _side_fibres(top, layers[-1], vs, method, left=True)
        right = _side_fibres(top, layers[-1], vs, method, left=False)
    else:
        left = right = np.empty((0, m, 3))

    if offset and len(inner):
        # Belly slices and the nominal spacing there, from the unshifted layout.
        belly = np.arange(m)[int(0.25 * (m - 1)):int(np.ceil(0.75 * (m - 1))) + 1]
        across = np.linalg.norm(np.diff(top[:, belly], axis=0), axis=-1)
        through = thickness[:, belly] * step
        nominal = np.median(through, axis=0)
        if n > 1:
            nominal = np.minimum(np.median(across, axis=0), nominal)
        limit = 0.25 * nominal  # (B,)
        sides = np.concatenate([left, right])[:, belly]
        edge_cols = np.array(sorted({0, min(1, n - 1), max(n - 2, 0), n - 1}))
        for _ in range(max_redraws):
            bad = _crowded(layers[:, :, belly], sides, edge_cols, limit)
            bad[0] = bad[-1] = False  # top and bottom layers stay as they are
            if not bad.any():
                break
            v, i = np.nonzero(bad)
            shift[v, i] = rng.uniform(-0.5 * step, 0.5 * step, size=len(v))
            pull[v, i] = np.where(no_pull[i], 0.0, rng.random(len(v)))
            for lv in np.unique(v):
                layers[lv] = _layer(top, normals, thickness, fracs[lv], shift[lv], pull[lv])

    fibres = np.concatenate([layers.reshape(-1, m, 3), left, right])
    layer_idx = np.concatenate([np.repeat(np.arange(vs + 1), n), np.arange(1, vs), np.arange(1, vs)])
    # A pulled fibre takes on part of its neighbour's shift too.
    own = fracs[:, None] + shift
    mixed = own.copy()
    if offset and n > 1:
        mixed[:, :-1] = (1 - pull[:, :-1]) * own[:, :-1] + pull[:, :-1] * own[:, 1:]
    depth = np.concatenate([mixed.ravel(), np.arange(1, vs) * step, np.arange(1, vs) * step])
    group = np.full(len(fibres), INNER)
    group[:n] = TOP
    group[vs * n:(vs + 1) * n] = BOTTOM
    group[(vs + 1) * n:(vs + 1) * n + vs - 1] = LEFT
    group[(vs + 1) * n + vs - 1:] = RIGHT
    column = np.concatenate([np.tile(np.arange(n), vs + 1), np.full(2 * (vs - 1), -1)])
    return Volume(fibres, np.clip(depth, 0.0, 1.0), layer_idx.astype(np.int64), group, column.astype(np.int64))
