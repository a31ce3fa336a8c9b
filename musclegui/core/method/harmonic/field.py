"""The harmonic fibre field: fascicles as streamlines of a potential flow through the muscle (issue 23).

A second method beside the thesis's. It needs no guides, and it can
represent what the thesis cannot: fascicles that run between aponeuroses
(patches of the muscle's own surface, or a sheet inside it) instead of from
one bone to the other along the whole muscle. Written here from the method's
description (docs/method.md, "The harmonic method"); the pieces that
libraries do are theirs: the voxeliser is VTK's stencil
(:mod:`musclegui.core.mesh.voxels`), the solver scipy's conjugate gradients, the
interpolation ``scipy.ndimage.map_coordinates``, the extension of the field
past the wall ``scipy.ndimage.distance_transform_edt``.

The muscle is voxelised on a regular grid (the voxel centres inside it are
the unknowns). The voxels within reach of an attachment area take part in
its boundary condition:

- ``"flux"`` (the default, as in a potential flow between an inflow and an
  outflow): every START area puts in, and every END area takes out, a flux
  in proportion to its share of its side, spread evenly over its voxels;
  the rest of the wall lets nothing through. The flow may then meet an
  aponeurosis at a slant, as fascicles do.
- ``"potential"``: the START voxels are held at 1 and the END voxels at 0
  (a Laplace problem with Dirichlet ends). Its streamlines leave and meet
  every area at right angles, whatever the muscle's shape.

The finite-volume Laplacian over the voxels' shared faces is solved with
conjugate gradients (Jacobi preconditioned). Fibres are the streamlines of
``-grad(potential)``, traced from seeds spread over the START areas (area
weighted and stratified, as the thesis spreads its attachment points)
until they reach an END area's voxels; each ends on the closest point of
that area.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyvista as pv
from scipy import ndimage, sparse
from scipy.sparse.csgraph import connected_components
from scipy.sparse import linalg as sparse_linalg
from scipy.spatial import cKDTree

from musclegui.core.errors import InputError
from musclegui.core.mesh.closest import cell_locator, closest_points
from musclegui.core.mesh.meshdata import face_normals, random_in_triangles, surface_arrays, triangle_areas
from musclegui.core.progress import Progress, polling
from musclegui.core.mesh.voxels import inside_voxels

__all__ = ["BOUNDARIES", "HarmonicField", "auto_step", "area_samples", "solve_field", "trace_streamlines",
           "TARGET_VOXELS"]

#: The boundary conditions :func:`solve_field` knows.
BOUNDARIES = ("flux", "potential")
#: Voxels inside the muscle that the automatic grid step aims at: about 1 s of solving and tracing.
TARGET_VOXELS = 60_000
#: An area takes the voxels within this many steps of it (beyond its nearest voxel, when it lies off the muscle).
AREA_REACH = 1.5
#: Tracing step, in voxels.
TRACE_STEP = 0.5
#: Relative residual the solver stops at.
SOLVER_TOLERANCE = 1e-7


@dataclass(frozen=True)
class HarmonicField:
    """The solved field on its grid.

    Attributes
    ----------
    origin : (3,) ndarray
        Position of voxel (0, 0, 0)'s centre.
    step : float
        Voxel size.
    inside : (nx, ny, nz) bool ndarray
        Voxel centres inside the muscle.
    potential : (nx, ny, nz) ndarray
        The solved potential inside; outside, the value of the nearest inside voxel.
    flow : (nx, ny, nz, 3) ndarray
        ``-grad(potential)`` per voxel (outside: the nearest inside voxel's),
        the direction fibres run in.
    source, sink : (nx, ny, nz) int ndarray
        Per voxel, the index (into the areas given) of the START or END area
        it belongs to, or -1.
    iterations : int
        Conjugate-gradient iterations the solve took.
    end_trees, end_normals : tuple
        Per END area: a k-d tree of points spread over it, and each point's
        unit normal (see :func:`area_samples`), to end the fibres on it.
    """

    origin: np.ndarray
    step: float
    inside: np.ndarray
    potential: np.ndarray
    flow: np.ndarray
    source: np.ndarray
    sink: np.ndarray
    iterations: int
    end_trees: tuple = ()
    end_normals: tuple = ()

    def to_voxel(self, points: np.ndarray) -> np.ndarray:
        """Continuous voxel coordinates of points (voxel centres at whole numbers)."""
        return (np.asarray(points, dtype=float) - self.origin) / self.step

    def flow_at(self, u: np.ndarray) -> np.ndarray:
        """The flow interpolated (trilinearly) at continuous voxel coordinates ``u`` (n, 3), shape (n, 3)."""
        return np.column_stack([ndimage.map_coordinates(self.flow[..., c], u.T, order=1, mode="nearest")
                                for c in range(3)])


def auto_step(muscle: pv.PolyData, volume: float, target: int = TARGET_VOXELS) -> float:
    """The grid step that puts about ``target`` voxel centres inside a muscle of this volume."""
    if not volume > 0:
        raise InputError("the muscle encloses no volume, so it cannot be voxelised for the harmonic method")
    return float((volume / target) ** (1.0 / 3.0))


def area_samples(mesh: pv.PolyData, spacing: float, rng: np.random.Generator,
                 limit: int = 400_000) -> tuple[np.ndarray, np.ndarray]:
    """Points spread over a patch about ``spacing`` apart, and the unit normal of the triangle each lies on.

    Used to measure distances to the patch with a k-d tree: the nearest
    sample is within about ``spacing`` of the nearest point of the patch.
    """
    pts, faces = surface_arrays(mesh)
    if not len(faces):
        return pts, np.zeros_like(pts)
    corners = pts[faces]                                              # (T, 3, 3)
    per = np.ceil(triangle_areas(pts, faces) / max(spacing, 1e-12) ** 2).astype(np.int64)
    scale = min(1.0, limit / max(int(per.sum()), 1))
    per = np.maximum(1, np.floor(per * scale).astype(np.int64))
    which = np.repeat(np.arange(len(faces)), per)
    return random_in_triangles(corners[which], rng), face_normals(pts, faces)[which]


def _grid(muscle: pv.PolyData, step: float):
    lo = np.asarray(muscle.bounds, dtype=float)[0::2]
    hi = np.asarray(muscle.bounds, dtype=float)[1::2]
    origin = lo - 1.5 * step
    dims = np.ceil((hi - lo) / step).astype(np.int64) + 4
    return origin, dims, inside_voxels(muscle, origin, dims, step)


def _area_voxels(inside: np.ndarray, centres: np.ndarray, trees: list[cKDTree], step: float) -> np.ndarray:
    """Per inside voxel, the index of the area it belongs to (-1 for none); nearest area wins."""
    best = np.full(len(centres), np.inf)
    owner = np.full(len(centres), -1, dtype=np.int64)
    for k, tree in enumerate(trees):
        dist, _ = tree.query(centres, distance_upper_bound=np.inf)
        reach = max(AREA_REACH * step, float(dist.min()) + AREA_REACH * step)
        take = (dist <= reach) & (dist < best)
        best[take] = dist[take]
        owner[take] = k
    return owner


def _laplacian(inside: np.ndarray):
    """The voxels' graph Laplacian (one unit conductance per shared face), inside voxels in C order."""
    number = np.full(inside.shape, -1, dtype=np.int64)
    number[inside] = np.arange(int(inside.sum()))
    rows, cols = [], []
    for axis in range(3):
        a = [slice(None)] * 3
        b = [slice(None)] * 3
        a[axis], b[axis] = slice(None, -1), slice(1, None)
        both = inside[tuple(a)] & inside[tuple(b)]
        rows.append(number[tuple(a)][both])
        cols.append(number[tuple(b)][both])
    i, j = np.concatenate(rows), np.concatenate(cols)
    n = int(inside.sum())
    adjacency = sparse.coo_matrix((np.ones(len(i)), (i, j)), shape=(n, n)).tocsr()
    adjacency = adjacency + adjacency.T
    degree = np.asarray(adjacency.sum(axis=1)).ravel()
    return (sparse.diags(degree) - adjacency).tocsr()


def _cg(matrix, rhs, progress: Progress):
    """Conjugate gradients with a Jacobi preconditioner; reports and polls cancel every iteration."""
    diagonal = matrix.diagonal()
    inverse = sparse.diags(1.0 / np.where(diagonal > 0, diagonal, 1.0))
    count = [0]
    # Jacobi-preconditioned CG on a grid Laplacian takes about as many iterations as the grid is
    # wide times a few: the bar moves by that guess and waits at 95 % for a slower solve.
    expected = 8.0 * matrix.shape[0] ** (1 / 3)

    def each(_):
        count[0] += 1
        progress(min(0.95, count[0] / expected))

    limit = max(2000, int(40 * expected))
    x, info = sparse_linalg.cg(matrix, rhs, rtol=SOLVER_TOLERANCE, maxiter=limit, M=inverse, callback=each)
    if info > 0:
        raise InputError(f"the harmonic field did not converge in {limit} iterations (residual above "
                         f"{SOLVER_TOLERANCE:g}); a coarser grid step may help")
    return x, count[0]


def _gradient(potential: np.ndarray, inside: np.ndarray, step: float) -> np.ndarray:
    """-grad(potential) at inside voxels: central differences, one-sided at the wall, 0 where neither side is inside."""
    flow = np.zeros(potential.shape + (3,))
    for axis in range(3):
        p = np.moveaxis(potential, axis, 0)
        m = np.moveaxis(inside, axis, 0)
        fwd = np.zeros_like(p)
        bwd = np.zeros_like(p)
        has_f = np.zeros_like(m)
        has_b = np.zeros_like(m)
        fwd[:-1] = p[1:] - p[:-1]
        has_f[:-1] = m[1:] & m[:-1]
        bwd[1:] = p[1:] - p[:-1]
        has_b[1:] = m[1:] & m[:-1]
        g = np.where(has_f & has_b, 0.5 * (fwd + bwd), np.where(has_f, fwd, np.where(has_b, bwd, 0.0)))
        flow[..., axis] = -np.moveaxis(g, 0, axis) / step
    flow[~inside] = 0.0
    return flow


def solve_field(muscle: pv.PolyData, starts: list[pv.PolyData], ends: list[pv.PolyData], step: float,
                start_flux: np.ndarray | None = None, end_flux: np.ndarray | None = None,
                boundary: str = "flux", rng: np.random.Generator | None = None,
                progress: Progress | None = None) -> HarmonicField:
    """Voxelise the muscle, mark the areas' voxels and solve the potential.

    Parameters
    ----------
    muscle : pyvista.PolyData
        Closed triangle surface.
    starts, ends : list of pyvista.PolyData
        The START and END area patches (on a bone near the muscle, on the
        muscle's surface, or a sheet inside it).
    step : float
        Voxel size.
    start_flux, end_flux : (len(starts),), (len(ends),) array_like, optional
        Each area's share of its side's flux (``"flux"`` only); even shares by default.
    boundary : str
        ``"flux"`` or ``"potential"`` (see the module's description).
    rng : numpy.random.Generator, optional
        For the points spread over the areas to measure distances with; a
        fixed one by default, so that the field depends on the geometry only.
    progress : Progress, optional
        Moved, and cancel polled, at every iteration of the solver.

    Returns
    -------
    HarmonicField

    Raises
    ------
    InputError
        Too few voxels, an area that takes no voxel, or a solve that fails to converge.
    """
    if boundary not in BOUNDARIES:
        raise InputError(f"unknown boundary condition {boundary!r}; choose one of {', '.join(BOUNDARIES)}")
    rng = rng if rng is not None else np.random.default_rng(0)
    progress = polling(progress)
    origin, dims, inside = _grid(muscle, step)
    n = int(inside.sum())
    if n < 8:
        raise InputError(f"the muscle holds only {n} voxels of {step:.3g} at this grid step; choose a smaller one")
    centres = origin + step * np.argwhere(inside)   # C order of the mask: the order of inside[inside]
    samples = [area_samples(m, step / 3.0, rng) for m in (*starts, *ends)]
    trees = [cKDTree(p) for p, _ in samples]
    owner = _area_voxels(inside, centres, trees, step)
    n_start = len(starts)
    source = np.full(inside.shape, -1, dtype=np.int64)
    sink = np.full(inside.shape, -1, dtype=np.int64)
    source[inside] = np.where((owner >= 0) & (owner < n_start), owner, -1)
    sink[inside] = np.where(owner >= n_start, owner - n_start, -1)
    for side, masks, count in (("START", source, len(starts)), ("END", sink, len(ends))):
        found = np.bincount(masks[masks >= 0], minlength=count)
        empty = np.flatnonzero(found == 0)
        if len(empty):
            raise InputError(f"{side} area {int(empty[0])} takes no voxel of the muscle (another area lies nearer "
                             f"everywhere); at a grid step of {step:.3g} it is too small or lies on another area")
    laplacian = _laplacian(inside)
    src, snk = source[inside], sink[inside]
    # A thin part of the muscle may fall apart into pieces at this step. Only the pieces that hold a
    # START and an END area carry a flow; the others are left out (no flow: a seed there is lost).
    _, piece = connected_components(laplacian, directed=False)
    has_in = np.bincount(piece[src >= 0], minlength=piece.max() + 1) > 0
    has_out = np.bincount(piece[snk >= 0], minlength=piece.max() + 1) > 0
    live = (has_in & has_out)[piece]
    if not live.any():
        raise InputError(f"at a grid step of {step:.3g} no connected part of the muscle's voxels holds both a START "
                         "and an END area; choose a smaller harmonic_step")
    if not live.all():
        inside = inside.copy()
        inside[inside] = live
        source[~inside], sink[~inside] = -1, -1
        laplacian = _laplacian(inside)
        piece, src, snk = piece[live], src[live], snk[live]
        n = int(inside.sum())
    if boundary == "flux":
        shares_in = np.full(len(starts), 1.0 / len(starts)) if start_flux is None else np.asarray(start_flux, float)
        shares_out = np.full(len(ends), 1.0 / len(ends)) if end_flux is None else np.asarray(end_flux, float)
        shares_in, shares_out = shares_in / shares_in.sum(), shares_out / shares_out.sum()
        rhs = np.zeros(n)
        cnt_in = np.bincount(src[src >= 0], minlength=len(starts))
        cnt_out = np.bincount(snk[snk >= 0], minlength=len(ends))
        rhs[src >= 0] = (shares_in / cnt_in)[src[src >= 0]]
        rhs[snk >= 0] = -(shares_out / cnt_out)[snk[snk >= 0]]
        # Each piece must give out what it takes in, or the problem has no solution.
        put, taken = (np.bincount(piece, weights=np.where(rhs > 0, rhs, 0.0)),
                      np.bincount(piece, weights=np.where(rhs < 0, -rhs, 0.0)))
        rhs = np.where(rhs < 0, rhs * (put / np.maximum(taken, 1e-300))[piece], rhs)
        # Each shell of voxels that holds no area is a separate, sourceless pool: its potential is
        # left at 0 by the solver's start, and its flow is zero, which the tracing treats as a dead end.
        x, iterations = _cg(laplacian, rhs, progress)
        x -= x[snk >= 0].mean()
    else:
        fixed = (src >= 0) | (snk >= 0)
        value = np.where(src >= 0, 1.0, 0.0)
        free = np.flatnonzero(~fixed)
        x = value.copy()
        if len(free):
            a = laplacian[free][:, free]
            b = -laplacian[free][:, np.flatnonzero(fixed)] @ value[fixed]
            x[free], iterations = _cg(a.tocsr(), b, progress)
        else:
            iterations = 0
    potential = np.zeros(inside.shape)
    potential[inside] = x
    flow = _gradient(potential, inside, step)
    if boundary == "potential":
        # The held voxels all share their area's potential, so they have no flow of their own: they take
        # the flow of the nearest free voxel, the way out of (or into) the area.
        free = inside & (source < 0) & (sink < 0)
        if free.any():
            held = inside & ~free
            nearest_free = ndimage.distance_transform_edt(~free, return_distances=False, return_indices=True)
            flow[held] = flow[tuple(nearest_free)][held]
    # Outside the muscle, the nearest inside voxel's flow turned half towards that voxel: a path that
    # the interpolation next to a curved wall lets drift out is taken back in, and the zero of a
    # voxel beyond the wall is never mixed in.
    nearest = ndimage.distance_transform_edt(~inside, return_distances=False, return_indices=True)
    back = (nearest - np.indices(inside.shape)).astype(float)           # (3, nx, ny, nz), voxels
    back = np.moveaxis(back, 0, -1)
    flow = flow[tuple(nearest)]
    out = ~inside
    length = np.linalg.norm(back[out], axis=1)
    flow[out] += np.linalg.norm(flow[out], axis=1)[:, None] * back[out] / np.maximum(length, 1e-300)[:, None]
    potential = potential[tuple(nearest)]
    return HarmonicField(origin, float(step), inside, potential, flow, source, sink, int(iterations),
                         tuple(trees[n_start:]), tuple(nrm for _, nrm in samples[n_start:]))


@dataclass(frozen=True)
class Streamlines:
    """Traced paths, one per seed.

    Attributes
    ----------
    paths : list of (k, 3) ndarray
        From the seed to the first point in an END area's voxels.
    reached : (n,) bool ndarray
        Whether the path reached an END area (the others stopped where the flow vanished, or ran too long).
    end_area : (n,) int ndarray
        The END area (index into the ``ends`` given to :func:`solve_field`) reached, -1 for none.
    """

    paths: list[np.ndarray]
    reached: np.ndarray
    end_area: np.ndarray


def trace_streamlines(field: HarmonicField, seeds: np.ndarray, keep_every: int = 2,
                      progress: Progress | None = None) -> Streamlines:
    """Trace the flow from every seed at once (midpoint steps of :data:`TRACE_STEP` voxels) into an END area.

    Every seed advances in one numpy step per iteration; a seed stops when
    the voxel nearest to it belongs to an END area (reached), when the flow
    there vanishes (a dead end), or after a path as long as three times the
    grid's diagonal. ``progress`` is told the share of seeds done (and polls cancel) every 16 steps.
    """
    progress = polling(progress)
    seeds = np.asarray(seeds, dtype=float).reshape(-1, 3)
    n = len(seeds)
    shape = np.array(field.inside.shape)
    limit = int(3 * np.linalg.norm(shape) / TRACE_STEP) + 10
    pos = field.to_voxel(seeds)
    active = np.ones(n, dtype=bool)
    reached = np.zeros(n, dtype=bool)
    end_area = np.full(n, -1, dtype=np.int64)
    history = [pos.copy()]
    alive_at = [active.copy()]
    typical = np.median(np.linalg.norm(field.flow[field.inside], axis=1))
    floor = 1e-6 * max(typical, 1e-300)

    def direction(u):
        v = field.flow_at(u)
        norm = np.linalg.norm(v, axis=1)
        return v / np.maximum(norm, 1e-300)[:, None], norm

    for it in range(limit):
        if not active.any():
            break
        if it % 16 == 0:
            progress(1.0 - active.mean())
        idx = np.flatnonzero(active)
        u = pos[idx]
        d1, s1 = direction(u)
        d2, s2 = direction(u + 0.5 * TRACE_STEP * d1)
        dead = (s1 < floor) | (s2 < floor)
        u = u + TRACE_STEP * d2
        pos[idx] = u
        cell = np.clip(np.rint(u).astype(np.int64), 0, shape - 1)
        at = field.sink[cell[:, 0], cell[:, 1], cell[:, 2]]
        hit = (at >= 0) & field.inside[cell[:, 0], cell[:, 1], cell[:, 2]]
        reached[idx[hit]] = True
        end_area[idx[hit]] = at[hit]
        active[idx[hit | dead]] = False
        history.append(pos.copy())
        kept = active.copy()
        kept[idx[hit]] = True            # the step that entered the END area is the path's last
        alive_at.append(kept)
    steps = np.array(history)                            # (S, n, 3)
    alive = np.array(alive_at)                           # (S, n)
    paths = []
    for k in range(n):
        # A seed's own steps: every one while it was active, and the one that took it into the END area.
        last = int(np.flatnonzero(alive[:, k]).max()) if alive[:, k].any() else 0
        sel = np.arange(0, last + 1)
        keep = np.unique(np.concatenate([sel[::keep_every], [last]]))
        paths.append(field.origin + field.step * steps[keep, k])
    return Streamlines(paths, reached, end_area)


def end_points(field: HarmonicField, paths: list[np.ndarray], end_area: np.ndarray,
               end_meshes: list[pv.PolyData]) -> np.ndarray:
    """Where each path that reached an END area ends on it: the path's last step carried on to the area.

    The tracing stops where a path enters the area's voxels, up to
    :data:`AREA_REACH` steps short of the area; the rest of the way is
    straight on, to the area's tangent plane (at most three times the
    distance to it, for a path that runs nearly along the area), and then
    onto the closest point of the area's patch.

    Parameters
    ----------
    field : HarmonicField
    paths : list of (k, 3) ndarray
        :class:`Streamlines`' paths.
    end_area : (n,) int ndarray
        The END area each path reached (an index into ``end_meshes``), -1 for none.
    end_meshes : list of pyvista.PolyData
        The END areas' cut patches, in the order given to :func:`solve_field`.

    Returns
    -------
    (n, 3) ndarray
        NaN for the paths with ``end_area`` -1.
    """
    out = np.full((len(paths), 3), np.nan)
    if not len(paths):
        return out
    last = np.array([p[-1] for p in paths])
    before = np.array([p[-2] if len(p) > 1 else p[-1] for p in paths])
    heading = last - before
    heading /= np.maximum(np.linalg.norm(heading, axis=1), 1e-300)[:, None]
    for k, (tree, normals) in enumerate(zip(field.end_trees, field.end_normals)):
        idx = np.flatnonzero(end_area == k)
        if not len(idx):
            continue
        dist, near = tree.query(last[idx])
        facing = np.abs(np.einsum("ij,ij->i", heading[idx], normals[near]))
        run = np.minimum(dist / np.maximum(facing, 1e-3), 3.0 * dist)
        # Onto the patch itself, not onto the nearest of the points spread over it (a third of a voxel
        # apart), where paths that converge towards the area ended on one shared point (see ends.py).
        # One locator query a fibre, as the thesis's ends cost one each.
        out[idx] = closest_points(cell_locator(end_meshes[k]), last[idx] + heading[idx] * run[:, None])[0]
    return out
