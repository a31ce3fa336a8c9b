"""Fibre direction fields for finite-element models, and fibre tubes for renderers.

FE tools (FEBio, Abaqus, opendihu) want one fibre direction per element or
per grid point, not polylines. :func:`direction_field` interpolates the unit
tangents of the nearby fibre segments at any points; the grid and mesh
helpers put that field on a ``.vti`` image clipped to the muscle or on the
cells of a user's volume mesh.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyvista as pv
from scipy.spatial import cKDTree

from musclegui.core.checks.validate import metres_scale
from musclegui.core.errors import InputError
from musclegui.core.mesh.geometry import MeshQuery
from musclegui.core.mesh.voxels import inside_voxels

#: Fibre segments averaged at each query point, weighted by the inverse square of their distance
#: (Shepard's usual power). Eight at the inverse distance averaged across diverging fibres: the
#: iliacus' elements within 2 mm of a fibre were 12.8° off the nearest one at the 95th percentile;
#: six at the inverse square, 8.7° (benchmarks/fe_field.py, docs/performance.md).
NEIGHBOURS = 6
#: Power of the inverse-distance weights.
WEIGHT_POWER = 2


@dataclass(frozen=True)
class FibreSegments:
    """Midpoints and unit tangents of every fibre segment, oriented START -> END.

    Attributes
    ----------
    midpoints : (s, 3) ndarray
    tangents : (s, 3) ndarray
        Unit vectors.
    tree : scipy.spatial.cKDTree
        Over ``midpoints``.
    """

    midpoints: np.ndarray
    tangents: np.ndarray
    tree: cKDTree


def fibre_segments(fibres) -> FibreSegments:
    """The segments of a decomposition's fibres (or of a list of (k, 3) polylines).

    Each fibre is oriented START -> END first, so that neighbouring tangents
    never cancel when averaged. A Decomposition's fibres already run START ->
    END (its contract). A plain list of polylines has no START: each is
    flipped when its chord points against the first fibre's chord, which
    orients any muscle whose fibres' chords fan out by less than 90 degrees.

    Raises
    ------
    InputError
        When there are no fibres with two distinct points.
    """
    oriented = hasattr(fibres, "fibres")
    lines = [np.asarray(f, dtype=float).reshape(-1, 3) for f in getattr(fibres, "fibres", fibres)]
    lines = [f for f in lines if len(f) >= 2]
    if not lines:
        raise InputError("no fibres to take directions from")
    if not oriented:
        chords = np.array([f[-1] - f[0] for f in lines])
        lines = [f[::-1] if c @ chords[0] < 0 else f for f, c in zip(lines, chords)]
    points = np.concatenate(lines)
    sizes = np.array([len(f) for f in lines])
    # Segment i joins point i and i + 1 unless i is the last point of a fibre.
    last = np.cumsum(sizes) - 1
    keep = np.ones(len(points) - 1, dtype=bool)
    keep[last[:-1]] = False
    a, b = points[:-1][keep], points[1:][keep]
    d = b - a
    length = np.linalg.norm(d, axis=1)
    ok = length > 0
    if not ok.any():
        raise InputError("the fibres have no segments of non-zero length")
    mid = 0.5 * (a[ok] + b[ok])
    return FibreSegments(midpoints=mid, tangents=d[ok] / length[ok, None], tree=cKDTree(mid))


def direction_field(result, points, neighbours: int = NEIGHBOURS,
                    segments: FibreSegments | None = None) -> np.ndarray:
    """Unit fibre directions at arbitrary points, interpolated from the nearby fibres.

    Parameters
    ----------
    result : Decomposition or sequence of (k, 3) array_like
        The fibres.
    points : (n, 3) array_like
        Where to evaluate (normally inside the muscle; outside, the nearest
        fibres still answer).
    neighbours : int
        How many nearest fibre segments are averaged, weighted by the
        inverse square of their distance.
    segments : FibreSegments, optional
        Reuse segments built once by :func:`fibre_segments`.

    Returns
    -------
    (n, 3) ndarray
        Unit vectors, pointing from the START towards the END attachment.
    """
    seg = segments if segments is not None else fibre_segments(result)
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(points) == 0:
        return np.zeros((0, 3))
    k = int(max(1, min(neighbours, len(seg.midpoints))))
    dist, idx = seg.tree.query(points, k=k)
    dist, idx = dist.reshape(len(points), k), idx.reshape(len(points), k)
    weight = 1.0 / np.maximum(dist, 1e-9) ** WEIGHT_POWER
    summed = np.einsum("nk,nkj->nj", weight, seg.tangents[idx])
    norm = np.linalg.norm(summed, axis=1)
    # Opposite neighbours can cancel only where fibres fold back on themselves; the nearest one then decides.
    flat = norm < 1e-9
    summed[flat] = seg.tangents[idx[flat, 0]]
    norm[flat] = 1.0
    return summed / norm[:, None]


def _muscle(result, muscle):
    if muscle is not None:
        return muscle
    case = getattr(result, "checked_case", None)
    if case is None:
        raise InputError("no muscle surface to clip the grid to (pass muscle=)")
    return case.muscle


def direction_grid(result, step: float, muscle: pv.PolyData | None = None) -> pv.ImageData:
    """A regular grid over the muscle with ``fibre_direction`` and ``inside`` point arrays.

    Parameters
    ----------
    result : Decomposition
    step : float
        Grid spacing in millimetres.
    muscle : pyvista.PolyData, optional
        Closed surface to clip to; the decomposition's checked muscle by default.

    Returns
    -------
    pyvista.ImageData
        ``inside`` is 1 for grid points inside the muscle, else 0; their
        ``fibre_direction`` is a unit vector, (0, 0, 0) outside.

    Raises
    ------
    InputError
        For a step that is not a positive number or gives over 50 million
        points.
    """
    if not np.isfinite(step) or step <= 0:
        raise InputError(f"the grid step must be a positive number of millimetres, not {step}")
    surface = _muscle(result, muscle)
    lo, hi = np.array(surface.bounds[::2]), np.array(surface.bounds[1::2])
    dims = np.floor((hi - lo) / step).astype(int) + 1
    if np.prod(dims.astype(float)) > 5e7:
        raise InputError(f"a grid step of {step} mm gives {int(np.prod(dims.astype(float))):,} points over the "
                         f"muscle; choose a larger step")
    # Centred on the muscle so that both ends are equally covered.
    origin = lo + 0.5 * ((hi - lo) - (dims - 1) * step)
    grid = pv.ImageData(dimensions=dims, spacing=(step,) * 3, origin=origin)
    inside = inside_voxels(surface, origin, dims, step).ravel(order="F")
    field = np.zeros((grid.n_points, 3))
    field[inside] = direction_field(result, grid.points[inside])
    grid.point_data["fibre_direction"] = field
    grid.point_data["inside"] = inside.astype(np.uint8)
    return grid


def direction_mesh(result, mesh: pv.DataSet) -> pv.UnstructuredGrid:
    """A copy of a volume mesh with a unit ``fibre_direction`` per cell, taken at the cell centroids.

    Each cell also gets ``fibre_distance``, from its centre to the midpoint of
    the nearest fibre segment, and ``extrapolated`` (1 where the centre lies
    outside the muscle or more than :data:`EXTRAPOLATED_MM` from any fibre:
    its direction is that of fibres elsewhere).

    Parameters
    ----------
    result : Decomposition
    mesh : pyvista.DataSet
        For example a tetrahedral ``.vtu`` from Gmsh; left unchanged.

    Raises
    ------
    InputError
        When the mesh has no cells.
    """
    if mesh.n_cells == 0:
        raise InputError("the volume mesh has no cells")
    out = mesh.cast_to_unstructured_grid() if not isinstance(mesh, pv.UnstructuredGrid) else mesh.copy(deep=True)
    centres = np.asarray(out.cell_centers().points)
    segments = fibre_segments(result)
    out.cell_data["fibre_direction"] = direction_field(result, centres, segments=segments)
    distance, _ = segments.tree.query(centres)
    out.cell_data["fibre_distance"] = distance
    case = getattr(result, "checked_case", None)
    outside = ~MeshQuery(case.muscle).contains(centres) if case is not None else np.zeros(len(centres), bool)
    out.cell_data["extrapolated"] = (outside | (distance > EXTRAPOLATED_MM * _scale(case))).astype(np.uint8)
    return out


#: A cell whose centre lies farther than this (mm; scaled for metres) from every fibre segment, or outside
#: the muscle, has its direction extrapolated from the fibres near it (``extrapolated`` is 1).
EXTRAPOLATED_MM = 2.0
#: Fewest cell centres of a --mesh that must lie inside the muscle; below it the mesh is refused.
MIN_OVERLAP = 0.5
#: A --mesh larger or smaller than the muscle by more than this factor is refused (units).
SIZE_FACTOR = 5.0


def _scale(case) -> float:
    if case is None:
        return 1.0
    lo, hi = np.array(case.muscle.bounds[::2]), np.array(case.muscle.bounds[1::2])
    return metres_scale(float(np.linalg.norm(hi - lo)))


def _inside_share(query: MeshQuery, points: np.ndarray) -> float:
    return float(query.contains(points).mean()) if len(points) else 0.0


def check_overlap(mesh: pv.DataSet, muscle: pv.PolyData, path=None) -> float:
    """Refuse a volume mesh that does not lie on the muscle, naming the likely cause.

    The mesh's size must be within a factor :data:`SIZE_FACTOR` of the
    muscle's (a mesh in metres against a muscle in millimetres is 1000 times
    smaller), and at least :data:`MIN_OVERLAP` of its cell centres must lie
    inside the muscle. When they do not, the mesh is tried with x and y
    negated (RAS against LPS); else it is taken to be offset, and the message
    gives the offset between the two centres.

    Returns
    -------
    float
        The share of cell centres inside the muscle.

    Raises
    ------
    InputError
        Naming ``path``, what is wrong and the likely cause.
    """
    centres = np.asarray(mesh.cell_centers().points, dtype=float)
    if len(centres) > 20_000:    # a sample tells as well, and a big mesh is not cast through twice
        centres = centres[np.linspace(0, len(centres) - 1, 20_000).astype(np.int64)]
    m_lo, m_hi = np.array(muscle.bounds[::2]), np.array(muscle.bounds[1::2])
    size = np.linalg.norm(np.ptp(centres, axis=0)) / max(np.linalg.norm(m_hi - m_lo), 1e-300)
    if not 1.0 / SIZE_FACTOR <= size <= SIZE_FACTOR:
        hint = ("metres against the muscle's millimetres?" if size < 1.0 / SIZE_FACTOR
                else "millimetres against the muscle's metres?")
        raise InputError(f"the volume mesh is {size:.3g} times the muscle's size: {hint}", path)
    query = MeshQuery(muscle)
    share = _inside_share(query, centres)
    if share >= MIN_OVERLAP:
        return share
    if _inside_share(query, centres * [-1.0, -1.0, 1.0]) >= MIN_OVERLAP:
        cause = "the mesh looks mirrored: RAS against LPS (with x and y negated it fits)"
    else:
        shift = 0.5 * (m_lo + m_hi) - centres.mean(axis=0)
        cause = (f"its centre lies {np.linalg.norm(shift):.1f} from the muscle's "
                 f"({', '.join(f'{v:.1f}' for v in shift)}): an offset between the frames, or another muscle")
    raise InputError(f"only {share:.0%} of the volume mesh's cells lie inside the muscle (at least "
                     f"{MIN_OVERLAP:.0%} must): {cause}", path)


#: Peak memory of :func:`fibre_tubes` per fibre point at 8 sides (measured on box at 10 20 20: 210,419 points,
#: 1.1 GB): the tube filter, the triangulation and the merge each hold a copy.
TUBE_BYTES_PER_POINT = 5500


def tube_bytes(points: int, sides: int = 8) -> float:
    """About how much memory :func:`fibre_tubes` needs for fibres of ``points`` points in all."""
    return float(points) * TUBE_BYTES_PER_POINT * sides / 8


def fibre_tubes(result, radius: float, sides: int = 8) -> pv.PolyData:
    """The fibres as closed triangulated tubes (for renderers and 3D printing).

    Parameters
    ----------
    result : Decomposition or pyvista.PolyData of polylines
    radius : float
        Tube radius in millimetres.
    sides : int
        Facets around each tube.

    Returns
    -------
    pyvista.PolyData
        Triangles only, capped at both ends and merged, so each tube is a
        closed manifold; cell array ``fibre`` says which fibre each triangle
        belongs to.
    """
    if not np.isfinite(radius) or radius <= 0:
        raise InputError(f"the tube radius must be a positive number of millimetres, not {radius}")
    lines = result.to_polydata() if hasattr(result, "to_polydata") else result
    if lines.n_cells == 0:
        raise InputError("no fibres to make tubes of")
    tubes = lines.tube(radius=radius, n_sides=sides, capping=True)
    # The caps come with their own copies of the ring points: merged, each tube is watertight.
    return tubes.triangulate().clean()


#: Extensions :func:`write_directions` writes.
DIRECTION_EXTENSIONS = (".vti", ".vtu")
#: Extensions :func:`musclegui.core.io.mesh_files.write_polydata` writes tubes as.
TUBE_EXTENSIONS = (".stl", ".obj", ".ply")
#: Most grid points a ``.vti`` direction field may have.
MAX_GRID_POINTS = 5e7


def grid_points(bounds, step: float) -> int:
    """How many points :func:`direction_grid` makes over ``bounds`` at ``step`` (checked before a run)."""
    lo, hi = np.array(bounds[::2], dtype=float), np.array(bounds[1::2], dtype=float)
    with np.errstate(over="ignore", divide="ignore"):
        count = float(np.prod(np.floor((hi - lo) / step) + 1))
    # A tiny step (1e-300) overflows to infinity: more points than any limit, said as a number.
    return int(count) if np.isfinite(count) else 2**63


def surface_tetrahedra(surface: pv.PolyData) -> pv.UnstructuredGrid:
    """A quick tetrahedral mesh of a closed surface: VTK's Delaunay of its points, cells outside it removed.

    A stand-in for a mesher's output (benchmarks and tests; no mesher with a
    permissive licence ships here): its elements are of uneven quality, fine
    for sampling a field, not for an FE analysis.
    """
    tets = pv.PolyData(np.asarray(surface.points, dtype=float)).delaunay_3d()
    inside = MeshQuery(surface).contains(np.asarray(tets.cell_centers().points))
    return tets.extract_cells(np.flatnonzero(inside))


def load_volume_mesh(path) -> pv.UnstructuredGrid:
    """Read a volume mesh (``.vtu``, or a legacy ``.vtk`` unstructured grid) for :func:`direction_mesh`.

    It goes through the guarded reader (:func:`musclegui.core.io.mesh_files.read_unstructured_grid`):
    VTK reads it in a child process and its cells are checked before anything uses them.

    Raises
    ------
    InputError
        Naming the file: missing, not a regular file, corrupt, or without 3-D cells.
    """
    from musclegui.core.io.mesh_files import VOLUME_CELLS, read_unstructured_grid

    mesh = read_unstructured_grid(path)
    if not np.isin(np.asarray(mesh.celltypes), list(VOLUME_CELLS)).any():
        raise InputError("the volume mesh has no 3-D cells (tetrahedra, hexahedra, wedges, pyramids)", path)
    return mesh


def write_directions(path, data: pv.DataSet, space: str = "LPS", batch=None):
    """Write a direction grid (``.vti``) or mesh (``.vtu``) atomically, tagged with ``space``.

    The tag is a one-value string field array ``SPACE``, as in a ``.vtp``; an
    LPS ``.vtu`` has none (meshio cannot read a string array, and untagged means LPS). It
    goes through :func:`musclegui.core.io.mesh_files.write_polydata`'s writer, so a full
    disk is one ``OSError`` naming the file (``errno.ENOSPC``), never a 0-byte file.
    """
    from pathlib import Path

    from musclegui.core.io.mesh_files import write_polydata

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in DIRECTION_EXTENSIONS:
        raise ValueError(f"{path}: a direction field is written as .vti or .vtu, not {suffix or 'no extension'}")
    # A .vtu is for FE tools, and meshio stops at a string array ("Illegal data type 'String'"): an LPS mesh
    # goes untagged, which 3D Slicer and musclegui read as LPS; only a RAS one keeps the tag.
    tag = None if suffix == ".vtu" and space == "LPS" else space
    return write_polydata(path, data, space=tag, batch=batch)
