"""Repairing triangle surfaces as real exports bring them.

:func:`repair_mesh` is the one repair every surface goes through: the case
reader (:func:`musclegui.core.io.case_folder.load_case`, muscle and bones), the check
before a run (:func:`musclegui.core.checks.validate.check_case`) and the GUI's
import (:func:`musclegui.core.mesh.meshprep.clean_mesh`). It merges coincident
points, drops degenerate and repeated triangles and "fins" (coincident
triangles wound opposite ways), drops small extra shells (keeping the shell
the guide fibres lie on), winds every triangle consistently and outward and,
for a muscle, fills small holes (:mod:`musclegui.core.mesh.holes`). Each repair is one
:class:`~musclegui.core.errors.Notice` with its counts; what cannot be
repaired raises :class:`~musclegui.core.errors.InputError` in one line that
says what and where.

Points are merged by ``vtkCleanPolyData`` (run only when a cheap hash check
finds repeated points); the other steps are numpy/scipy, each saying why
VTK's filter was not used. ``benchmarks/repair.py`` measures both on
BodyParts3D meshes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyvista as pv
from musclegui.core import vtk_classes as vtk
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from musclegui.core.mesh.closest import cell_locator, closest_points
from musclegui.core.errors import InputError, Notice
from musclegui.core.mesh.holes import _fill_holes
from musclegui.core.mesh.meshdata import edge_keys, edge_table, group_keys, surface_edges, triangle_areas  # noqa: F401
from musclegui.core.mesh.meshdata import faces_of as face_array  # noqa: F401  (tests and validate import it from here)

#: Kinds of surface :func:`repair_mesh` knows.
KINDS = ("muscle", "bone")
#: A bone shell smaller than this fraction of the bone's largest shell (by
#: area) is a loose fragment and is dropped, unless an outline lies on it.
TINY_SHELL_FRACTION = 0.01
#: A shell is kept for the muscle when at least this fraction of the guide
#: points lie on it (so one guide point near a stray crumb does not keep it).
ANCHOR_SHARE = 0.1
#: At most this many guide or outline points are located on the shells.
MAX_ANCHORS = 256


# --------------------------------------------------------------------------- small helpers

def _has_repeated_rows(points: np.ndarray) -> bool:
    """Whether two rows may be equal: one sort of a 64-bit hash of each row's bits.

    Most meshes arrive merged, and this is several times cheaper than any
    merge; a hash collision only costs a merge that finds nothing.
    """
    bits = (points + 0.0).view(np.uint64).reshape(-1, 3)  # + 0.0 turns -0.0 into 0.0, equal to it
    with np.errstate(over="ignore"):
        h = (bits[:, 0] * np.uint64(0x9E3779B97F4A7C15)) ^ (bits[:, 1] * np.uint64(0xC2B2AE3D27D4EB4F)) \
            ^ (bits[:, 2] * np.uint64(0x165667B19E3779F9))
    h.sort()
    return bool((h[1:] == h[:-1]).any())


def _merge_points(points: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, int, int]:
    """Merge exactly coincident points with vtkCleanPolyData (tolerance 0: vtkMergePoints).

    It also drops the triangles that collapse and the points no triangle
    uses, and keeps the triangles' order; the counts are taken around it.

    Returns
    -------
    points, faces : the merged surface
    merged : int
        Used points that were copies of another.
    collapsed : int
        Triangles dropped because two of their corners became one.
    """
    used = np.zeros(len(points), dtype=bool)
    used[faces.ravel()] = True
    mesh = pv.PolyData(points, faces=np.column_stack([np.full(len(faces), 3), faces]).ravel())
    clean = vtk.vtkCleanPolyData()
    clean.SetTolerance(0.0)
    clean.PointMergingOn()
    clean.ConvertPolysToLinesOff()
    clean.ConvertLinesToPointsOff()
    clean.ConvertStripsToPolysOff()
    clean.SetOutputPointsPrecision(vtk.vtkAlgorithm.DOUBLE_PRECISION)
    clean.SetInputData(mesh)
    clean.Update()
    out = pv.wrap(clean.GetOutput())
    new_faces = face_array(out)
    return (np.asarray(out.points, dtype=float), new_faces, int(used.sum()) - out.n_points,
            len(faces) - len(new_faces))


def _consistent_winding(faces: np.ndarray) -> tuple[np.ndarray, int]:
    """Wind every triangle the same way as its neighbours (per connected shell).

    Two triangles agree when they run along their shared edge in opposite
    directions. The thickness rays take entry and exit from each triangle's
    winding, so one turned triangle is enough to spoil a sample.

    Hand-written instead of vtkPolyDataNormals (ConsistencyOn,
    AutoOrientNormalsOn). That filter is about 20 % faster on 83k triangles
    with a tenth of them turned (benchmarks/repair.py), but this runs only
    when the edge check has found a wrong winding, and it does what the
    filter does not: it keeps each shell's majority winding (so a mostly good
    mesh changes as little as possible), says how many triangles it turned,
    and leaves a non-orientable shell alone instead of half-turning it. The
    outward test is then the signed volume of each closed shell, which holds
    for any shape, where the filter's auto-orientation looks at one extreme
    point per region. One sparse connected-components pass over a "double
    cover" of the triangles does it.

    Returns
    -------
    faces : (T, 3) ndarray
    flipped : int
        Number of triangles turned.
    """
    t = len(faces)
    if t == 0:
        return faces, 0
    edges, key = edge_keys(faces, int(faces.max()) + 1)
    owner = np.tile(np.arange(t), 3)
    forward = edges[:, 0] < edges[:, 1]
    order = np.argsort(key, kind="stable")
    key, owner, forward = key[order], owner[order], forward[order]
    pair = np.flatnonzero(key[1:] == key[:-1])
    a, b = owner[pair], owner[pair + 1]
    # Same direction along the shared edge means opposite windings.
    differ = forward[pair] == forward[pair + 1]
    # The "double cover": triangle v as it is (v) and turned (v + t). Agreeing
    # neighbours join copies of the same kind, disagreeing ones opposite kinds;
    # then the copies connected to a shell's first triangle as-is say which
    # triangles to turn, all in one vectorised components pass.
    rows = np.concatenate([a, a + t])
    cols = np.concatenate([np.where(differ, b + t, b), np.where(differ, b, b + t)])
    cover = coo_matrix((np.ones(len(rows), dtype=np.int8), (rows, cols)), shape=(2 * t, 2 * t))
    _, label = connected_components(cover, directed=False)
    plain = coo_matrix((np.ones(len(a), dtype=np.int8), (a, b)), shape=(t, t))
    _, shell = connected_components(plain, directed=False)
    root = np.full(shell.max() + 1, t)
    np.minimum.at(root, shell, np.arange(t))
    reference = label[root[shell]]
    flip = label[np.arange(t) + t] == reference
    # A non-orientable shell has both copies in one component: leave it alone.
    flip &= label[np.arange(t)] != reference
    # Keep each shell's majority winding.
    turned = np.bincount(shell, weights=flip, minlength=len(root))
    size = np.bincount(shell, minlength=len(root))
    majority = turned * 2 > size
    orientable = label[np.arange(t)] != label[np.arange(t) + t]
    flip = np.where(majority[shell] & orientable, ~flip, flip)
    if not flip.any():
        return faces, 0
    faces = faces.copy()
    faces[flip] = faces[flip][:, ::-1]
    return faces, int(flip.sum())


def _xyz(p) -> str:
    p = np.asarray(p, dtype=float)
    # Rounding noise (1e-15 for a coordinate that is 0) would only distract.
    p = np.where(np.abs(p) < 1e-9 * max(float(np.abs(p).max()), 1e-300), 0.0, p)
    return "(" + ", ".join(f"{v:.4g}" for v in p) + ")"


def _plural(n: int, word: str, many: str | None = None) -> str:
    return f"{n} {word if n == 1 else (many or word + 's')}"


# --------------------------------------------------------------------------- the steps

def _triangle_groups(faces: np.ndarray, n_points: int) -> tuple[np.ndarray, int]:
    """Label triangles with the same three vertices (in any order) alike."""
    key = np.sort(faces, axis=1)
    if n_points ** 3 < 2 ** 62:
        flat = (key[:, 0] * n_points + key[:, 1]) * n_points + key[:, 2]
        ordered = np.sort(flat)
        if not (ordered[1:] == ordered[:-1]).any():
            return None, len(faces)  # the usual case, a plain sort is cheaper than unique's argsort
        uniq, group, _ = group_keys(flat)
    else:
        uniq, group = np.unique(key, axis=0, return_inverse=True)
    return group.ravel(), len(uniq)


def _drop_repeats_and_fins(faces: np.ndarray, n_points: int) -> tuple[np.ndarray, int, int, int]:
    """Drop repeated triangles and pairs of coincident triangles wound opposite ways.

    Within each set of triangles on the same three vertices, a pair wound
    opposite ways cancels; of what is left, all wound the same way, one is
    kept. A set that cancels entirely is a zero-thickness "fin" standing out
    of the surface, and goes, unless each of its three edges is an edge of
    the remaining surface: then it is a surface triangle stored a second
    time reversed, and one copy stays (the winding pass turns it if needed).

    Returns
    -------
    faces : (T', 3) ndarray
        In their original order.
    repeated : int
        Copies dropped that had the same winding as the one kept.
    fins : int
        Pairs dropped (with both their triangles).
    doubled : (int, int)
        Surface triangles stored both ways, and the copies of them dropped.
    """
    group, n_groups = _triangle_groups(faces, n_points)
    if n_groups == len(faces):
        return faces, 0, 0, (0, 0)
    f0, f1, f2 = faces[:, 0], faces[:, 1], faces[:, 2]
    # A rotation of ascending order has two cyclic ascents; a reversed one has one.
    positive = ((f0 < f1).astype(np.int8) + (f1 < f2) + (f2 < f0)) == 2
    n_pos = np.bincount(group, weights=positive, minlength=n_groups).astype(np.int64)
    n_all = np.bincount(group, minlength=n_groups)
    n_neg = n_all - n_pos
    pairs = np.minimum(n_pos, n_neg)
    net = np.sign(n_pos - n_neg)  # the winding that survives, 0 when all cancel
    candidate = (np.where(positive, 1, -1) == net[group]) | (net[group] == 0)
    idx = np.flatnonzero(candidate)
    # The first candidate of each group: written in reverse, the smallest index is written last.
    # (np.unique(..., return_index=True) does the same ~10x slower on numpy 2.)
    first = np.full(n_groups, -1, dtype=np.int64)
    first[group[idx][::-1]] = idx[::-1]
    groups = np.flatnonzero(first >= 0)
    chosen = first[groups]
    cancelled = net[groups] == 0
    repeated = int(np.maximum(np.abs(n_pos - n_neg) - 1, 0).sum())
    doubled, copies, fins = 0, 0, int(pairs.sum())
    if cancelled.any():
        reps = faces[chosen[cancelled]]
        # Only the kept triangles touching these few need their edges compared.
        mark = np.zeros(n_points, dtype=bool)
        mark[reps.ravel()] = True
        kept = faces[chosen[~cancelled]]
        _, kept_keys = edge_keys(kept[mark[kept].any(axis=1)], n_points)
        _, keys = edge_keys(reps, n_points)
        in_surface = np.isin(keys, kept_keys).reshape(3, -1).all(axis=0)
        surface_groups = groups[cancelled][in_surface]
        doubled = len(surface_groups)
        copies = int(n_all[surface_groups].sum()) - doubled
        fins -= int(pairs[surface_groups].sum())
        drop = np.zeros(len(chosen), dtype=bool)
        drop[np.flatnonzero(cancelled)[~in_surface]] = True
        chosen = chosen[~drop]
    return faces[np.sort(chosen)], repeated, fins, (doubled, copies)


def _shell_labels(faces: np.ndarray, n_points: int) -> tuple[np.ndarray, int]:
    """Connected shell of each triangle (triangles sharing a vertex are connected).

    scipy's connected components on the vertex graph instead of
    vtkPolyDataConnectivityFilter: that filter gives region ids but sizes
    only in triangles, while shells are compared by area; here the labels
    come out in one sparse pass and feed straight into the area sums.
    """
    rows = np.concatenate([faces[:, 0], faces[:, 1]])
    cols = np.concatenate([faces[:, 1], faces[:, 2]])
    graph = coo_matrix((np.ones(len(rows), dtype=np.int8), (rows, cols)), shape=(n_points, n_points))
    _, labels = connected_components(graph, directed=False)
    shells, label = np.unique(labels[faces[:, 0]], return_inverse=True)
    return label.ravel(), len(shells)


def _anchor_cells(points: np.ndarray, faces: np.ndarray, anchors: np.ndarray) -> np.ndarray:
    """Index of the triangle closest to each anchor point (one VTK locator query each)."""
    mesh = pv.PolyData(points, faces=np.column_stack([np.full(len(faces), 3), faces]).ravel())
    # At most MAX_ANCHORS queries, and only when there are several shells.
    return closest_points(cell_locator(mesh), anchors)[1]


def _clean_anchors(anchor_points) -> np.ndarray | None:
    """Finite (k, 3) points from an array or a list of polylines, thinned to MAX_ANCHORS."""
    if anchor_points is None:
        return None
    if isinstance(anchor_points, np.ndarray):
        pieces = [anchor_points]
    else:
        pieces = list(anchor_points)
    parts = []
    for piece in pieces:
        try:
            arr = np.asarray(piece, dtype=float)
        except (TypeError, ValueError):
            continue  # the guide checks name such a guide; here it is just no help
        if arr.ndim >= 1 and arr.size and arr.size % 3 == 0:
            arr = arr.reshape(-1, 3)
            parts.append(arr[np.isfinite(arr).all(axis=1)])
    if not parts:
        return None
    pts = np.concatenate(parts)
    if len(pts) == 0:
        return None
    if len(pts) > MAX_ANCHORS:
        pts = pts[np.linspace(0, len(pts) - 1, MAX_ANCHORS).round().astype(np.int64)]
    return pts


def _choose_shells(points, faces, label, n_shells, kind, anchors):
    """Which shells to keep, and how the choice is described."""
    area = np.bincount(label, weights=triangle_areas(points, faces), minlength=n_shells)
    largest = int(np.argmax(area))
    on = np.zeros(n_shells, dtype=np.int64)
    if anchors is not None:
        np.add.at(on, label[_anchor_cells(points, faces, anchors)], 1)
    if kind == "muscle":
        if on.any():
            keep = on >= max(1, int(np.ceil(ANCHOR_SHARE * len(anchors))))
            keep[int(np.argmax(on))] = True
            how = "the guides lie on"
        else:
            keep = np.zeros(n_shells, dtype=bool)
            keep[largest] = True
            how = None
    else:
        keep = (area >= TINY_SHELL_FRACTION * area[largest]) | (on > 0)
        how = "not tiny"
    return keep, area, largest, how


def _describe_shells(keep, area, largest, how, label, faces, points, kind) -> str:
    dropped = np.flatnonzero(~keep)
    n = len(keep)
    tri = np.bincount(label, minlength=n)
    # Only the dropped shells' centres are named: a few, however many triangles the muscle has.
    sel = ~keep[label]
    a = triangle_areas(points, faces[sel])
    centroid = points[faces[sel]].mean(axis=1)
    centres = np.zeros((n, 3))
    for k in range(3):
        centres[:, k] = np.bincount(label[sel], weights=a * centroid[:, k], minlength=n)
    centres /= np.maximum(np.where(keep, 1.0, area), 1e-300)[:, None]
    share = 100 * area[dropped].sum() / area.sum()
    if kind == "muscle":
        kept = np.flatnonzero(keep)
        is_largest = keep[largest] and (len(kept) == 1) and \
            np.count_nonzero(area >= area[largest] * (1 - 1e-9)) == 1
        if is_largest:
            head = f"kept the largest of {n} separate shells" + (f" (the one {how})" if how else "")
        elif len(kept) == 1:
            # Named by its centre too, when it is not simply the largest.
            on_kept = label == kept[0]
            ka = triangle_areas(points, faces[on_kept])
            centre = (ka @ points[faces[on_kept]].mean(axis=1)) / max(ka.sum(), 1e-300)
            which = f"the shell {how}" if how else "one of the equally large shells (no guides to choose by)"
            head = f"kept {which} ({tri[kept[0]]} triangles around {_xyz(centre)} mm) of {n} separate shells"
        else:
            head = f"kept the {len(kept)} shells {how} of {n} separate shells"
        smaller = "smaller " if is_largest else ""
    else:
        head = f"kept {int(keep.sum())} of {n} separate shells"
        smaller = "tiny "
    text = (f"{head}; dropped {_plural(len(dropped), smaller + 'shell')} with "
            f"{int(tri[dropped].sum())} triangles ({share:.2g}% of the area)")
    biggest = dropped[np.argsort(-area[dropped], kind="stable")][:3]
    listing = ", ".join(f"{tri[s]} triangles around {_xyz(centres[s])} mm" for s in biggest)
    more = f" and {len(dropped) - 3} more" if len(dropped) > 3 else ""
    return f"{text}: {listing}{more}"


# --------------------------------------------------------------------------- the repair

def repair_mesh(mesh: pv.PolyData, what: str = "muscle", *, path=None, kind: str = "muscle",
                anchor_points=None, hole_edges: int = 50, hole_area_fraction: float = 0.01,
                strict: bool = True) -> tuple[pv.PolyData, list[Notice]]:
    """Repair a triangle surface as real exports break it.

    In this order: triangulate (dropping line and vertex cells); merge
    exactly coincident points (STL repeats every corner once per triangle,
    and such copies are bit-identical); drop triangles that collapsed to a
    line or a point; drop repeated triangles and pairs of coincident
    triangles wound opposite ways ("fins"); drop extra shells; wind every
    triangle consistently with its neighbours; fill small holes (muscle
    only); turn closed shells wound inward.

    Parameters
    ----------
    mesh : pyvista.PolyData
        The surface as read. It is never modified.
    what : str
        Name used in the messages ("muscle", "bone of START area 0", ...).
    path : str or Path, optional
        File the mesh came from, for messages.
    kind : {"muscle", "bone"}
        A muscle keeps only the shell the guides lie on (``anchor_points``),
        or its largest shell without guides; its small holes are filled and
        larger ones refused. A bone keeps every shell of at least
        :data:`TINY_SHELL_FRACTION` of its largest shell's area (and any
        shell its outline lies on); its holes are left (the cut deals with
        them).
    anchor_points : (k, 3) array_like or sequence of them, optional
        Points that lie on the shell(s) to keep: the guide fibres for a
        muscle, the outline for a bone. Only used when there are several
        shells; non-finite points are ignored.
    hole_edges : int
        A muscle's hole is filled when its rim has at most this many edges...
    hole_area_fraction : float
        ... and the fill's area is below this fraction of the surface area.
    strict : bool
        Refuse a muscle with a hole too large to fill. ``False`` returns it
        open with a ``muscle-open`` notice instead (the GUI's import).

    Returns
    -------
    mesh : pyvista.PolyData
        The input object itself when nothing had to change, else a new
        triangle-only surface with float64 points (point and cell data dropped).
    notices : list of Notice
        One per repair made, with its counts: ``surface-extra-cells``,
        ``surface-triangulated``, ``surface-merged``, ``surface-degenerate``,
        ``surface-repeated``, ``surface-fins``, ``surface-doubled``, ``surface-shells``,
        ``surface-winding``, ``surface-holes``, ``surface-outward``; and
        ``muscle-non-manifold`` (edges shared by more than two triangles
        that no repair removed) and ``muscle-open`` (non-strict only).

    Raises
    ------
    InputError
        An empty surface, no polygons, NaN or infinite coordinates, no
        triangle with an area, or (``strict``) a muscle hole too large to
        fill, naming its size and where it is.
    """
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, not {kind!r}")
    name = Path(path).name if path is not None else None
    where = f" ({name})" if name else ""
    if mesh is None or mesh.n_points == 0:
        raise InputError(f"the {what} mesh is empty (no points)", path)
    points = np.asarray(mesh.points, dtype=float)
    bad = ~np.isfinite(points).all(axis=1)
    if bad.any():
        raise InputError(f"the {what} mesh has {int(bad.sum())} point(s) with NaN or infinite coordinates", path)
    n_polys = mesh.GetNumberOfPolys() + mesh.GetNumberOfStrips()
    if n_polys == 0:
        raise InputError(f"the {what} mesh has no polygons, so it is not a surface "
                         f"({mesh.GetNumberOfLines()} lines, {mesh.GetNumberOfVerts()} vertices)", path)

    notices: list[Notice] = []

    def note(code: str, text: str) -> None:
        notices.append(Notice(code, f"{what}{where}: {text}"))

    changed = False
    extra = mesh.GetNumberOfLines() + mesh.GetNumberOfVerts()
    if extra:
        changed = True
        note("surface-extra-cells", f"dropped {extra} line and vertex cells that are not part of the surface")
    if not mesh.is_all_triangles or mesh.GetNumberOfStrips():
        changed = True
        note("surface-triangulated", f"split {n_polys} polygons and strips into triangles")
    faces = face_array(mesh)

    collapsed = 0
    if _has_repeated_rows(points):
        points, faces, merged, collapsed = _merge_points(points, faces)
        if merged:
            changed = True
            note("surface-merged", f"merged {merged} duplicate points")
    degenerate = (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 2] == faces[:, 0])
    if degenerate.any() or collapsed:
        changed = True
        note("surface-degenerate", f"removed {int(degenerate.sum()) + collapsed} triangles that collapsed to "
                                   f"a line or point")
        faces = faces[~degenerate]
    if len(faces) == 0:
        raise InputError(f"the {what} mesh has no triangles with an area", path)
    faces, repeated, fins, doubled = _drop_repeats_and_fins(faces, len(points))
    if repeated:
        changed = True
        note("surface-repeated", f"removed {repeated} repeated triangles")
    if fins:
        changed = True
        note("surface-fins", f"removed {_plural(fins, 'pair')} of coincident triangles wound opposite ways "
                             f"({2 * fins} triangles, a zero-thickness fin)")
    if doubled[0]:
        changed = True
        note("surface-doubled", f"removed {_plural(doubled[1], 'copy', 'copies')} of {_plural(doubled[0], 'triangle')} "
                                f"stored both ways round, keeping one copy of each")
    if len(faces) == 0:
        raise InputError(f"the {what} mesh has no triangles left once its coincident pairs are removed", path)

    label, n_shells = _shell_labels(faces, len(points))
    if n_shells > 1:
        keep, area, largest, how = _choose_shells(points, faces, label, n_shells, kind,
                                                  _clean_anchors(anchor_points))
        if not keep.all():
            changed = True
            note("surface-shells", _describe_shells(keep, area, largest, how, label, faces, points, kind))
            sel = keep[label]
            faces = faces[sel]
            remap = np.cumsum(keep) - 1
            label, n_shells = remap[label[sel]], int(keep.sum())

    used = np.zeros(len(points), dtype=bool)
    used[faces.ravel()] = True
    if not used.all():
        changed = True
        faces = (np.cumsum(used) - 1)[faces]
        points = points[used]

    # One sort of the edges serves the winding check, the holes and the non-manifold count.
    table = edge_table(faces, len(points))
    keys, inverse, counts = table
    # Only when some edge is run twice the same way is there anything to turn.
    t = len(faces)
    sides = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    forward = np.bincount(inverse, weights=sides[:, 0] < sides[:, 1], minlength=len(keys))
    if (forward > 1).any() or (counts - forward > 1).any():
        faces, n_flipped = _consistent_winding(faces)
        if n_flipped:
            changed = True
            note("surface-winding", f"turned {n_flipped} triangles wound against their neighbours")
            # A turned triangle lists its sides in another order: the holes need them in this one.
            table = edge_table(faces, len(points))
            keys, inverse, counts = table

    corners = points[faces]
    cross = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    total = 0.5 * float(np.linalg.norm(cross, axis=1).sum())
    if kind == "muscle" and (counts == 1).any():
        points, faces, label, filled, refused = _fill_holes(points, faces, label, hole_edges, hole_area_fraction,
                                                            table, total)
        if filled:
            changed = True
            sizes = sorted((e for e, _ in filled), reverse=True)
            filled_area = sum(a for _, a in filled)
            listing = ", ".join(str(s) for s in sizes[:10]) + (", ..." if len(sizes) > 10 else "")
            note("surface-holes", f"filled {_plural(len(filled), 'hole')} ({listing} edges; "
                                  f"{filled_area:.3g} mm² in all, "
                                  f"{100 * filled_area / (total + filled_area):.2g}% of the surface)")
            table = edge_table(faces, len(points))
            keys, inverse, counts = table
            corners = points[faces]
            cross = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
        if refused:
            open_edges = sum(e for e, _, _ in refused)
            edges_, area_, centre_ = refused[0]
            many = f"; {len(refused)} holes are too large to fill, the largest" if len(refused) > 1 else "; a hole"
            message = (f"the {what} is not closed: it has {open_edges} open boundary edges{many} of {edges_} edges "
                       f"around {_xyz(centre_)} mm encloses about {100 * area_ / (total + area_):.2g}% of its surface "
                       f"(holes of at most {hole_edges} edges and {100 * hole_area_fraction:.3g}% are filled); "
                       f"rays through a hole give wrong thicknesses")
            if strict:
                raise InputError(message, path)
            notices.append(Notice("muscle-open", f"{name}: {message}" if name else message))

    # Wound inward as a whole: turn each closed shell whose enclosed volume is negative. The
    # volume is taken about the mesh's centre: the same sum, far less rounding far from the origin.
    t = len(faces)
    open_side = (counts[inverse] == 1).reshape(3, t).any(axis=0)
    shell_open = np.bincount(label, weights=open_side, minlength=n_shells) > 0
    centre = corners[:, 0].mean(axis=0)
    volume = np.bincount(label, weights=np.einsum("ij,ij->i", corners[:, 0] - centre, cross), minlength=n_shells)
    inward = (volume < 0) & ~shell_open
    if inward.any():
        changed = True
        turn = inward[label]
        faces = faces.copy()
        faces[turn] = faces[turn][:, ::-1]
        note("surface-outward", f"turned {_plural(int(inward.sum()), 'closed shell')} ({int(turn.sum())} "
                                f"triangles) that {'was' if inward.sum() == 1 else 'were'} wound inward")
    over = np.flatnonzero(counts > 2)
    if len(over):
        first = keys[over[0]]
        mid = 0.5 * (points[first // len(points)] + points[first % len(points)])
        note("muscle-non-manifold" if kind == "muscle" else "surface-non-manifold",
             f"{_plural(len(over), 'edge is', 'edges are')} shared by more than two triangles (non-manifold), "
             f"first at {_xyz(mid)} mm; thickness near them may be wrong")
    if not changed:
        return mesh, notices
    cells = np.hstack([np.full((len(faces), 1), 3, dtype=np.int64), faces]).ravel()
    return pv.PolyData(np.ascontiguousarray(points, dtype=float), faces=cells), notices
