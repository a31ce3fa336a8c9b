"""Cleaning of imported surface meshes (no Qt).

Real meshes (e.g. BodyParts3D) come with duplicate points, loose fragments
and far more triangles than the method needs. :func:`clean_mesh` fixes the
usual problems and reports, in words, what it changed, so that the GUI can
show it to the user before the mesh is used.
"""

from __future__ import annotations

import pyvista as pv

from musclegui.core.errors import InputError
from musclegui.core.mesh.repair import repair_mesh


def _describe(poly: pv.PolyData) -> str:
    return f"{poly.n_points} points, {poly.n_cells} triangles"


def clean_mesh(poly: pv.PolyData, keep_largest: bool = True, merge: bool = True,
               target_triangles: int | None = None, kind: str | None = None,
               anchor_points=None) -> tuple[pv.PolyData, list[str]]:
    """Clean a surface mesh for use as a muscle or bone.

    Parameters
    ----------
    poly : pyvista.PolyData
        The mesh as read from the file. It is not modified.
    keep_largest : bool
        Repair it as a muscle: keep only one shell (the one ``anchor_points``
        lie on, else the largest) and fill its small holes. Otherwise it is
        repaired as a bone (tiny fragments dropped, holes left).
    merge : bool
        Repair at all (:func:`musclegui.core.mesh.repair.repair_mesh`: merge
        coincident points, drop degenerate, repeated and fin triangles, wind
        outward). ``False`` with ``keep_largest=False`` only triangulates.
    target_triangles : int or None
        Decimate down to about this many triangles. ``None`` or a number not
        below the current count leaves the resolution alone.
    kind : {"muscle", "bone"}, optional
        Overrides what ``keep_largest`` implies.
    anchor_points : (k, 3) array_like or list of them, optional
        Points on the shell to keep (guides for a muscle, an outline for a bone).

    Returns
    -------
    mesh : pyvista.PolyData
        The cleaned, triangulated mesh.
    changes : list of str
        One human-readable line per change made (empty when nothing changed).

    Raises
    ------
    InputError
        If the mesh has no surface cells.
    """
    changes: list[str] = []
    mesh = pv.PolyData(poly).copy()
    if mesh.n_cells == 0 or mesh.n_points == 0:
        raise InputError("the mesh has no surface cells")

    if merge or keep_largest:
        # The same repairs load_case applies, so an imported mesh and a loaded one agree. A hole
        # too large to fill is a line in the changes, not a refusal: the run refuses it later.
        kind = kind or ("muscle" if keep_largest else "bone")
        mesh, notices = repair_mesh(mesh, "mesh", kind=kind, anchor_points=anchor_points, strict=False)
        changes += [n.message[0].upper() + n.message[1:] + "." for n in notices]
    elif not mesh.is_all_triangles:
        before = mesh.n_cells
        mesh = mesh.triangulate()
        changes.append(f"Triangulated {before} polygons into {mesh.n_cells} triangles.")

    if target_triangles is not None and 4 <= target_triangles < mesh.n_cells:
        before = mesh.n_cells
        reduction = 1.0 - target_triangles / before
        # decimate_pro keeps the topology (no holes are punched), which a closed muscle needs.
        decimated = mesh.decimate_pro(reduction, preserve_topology=True, boundary_vertex_deletion=False)
        if decimated.n_cells > 1.2 * target_triangles:
            # decimate_pro can stall with preserved topology; quadric decimation gets closer.
            decimated = mesh.decimate(reduction)
        decimated = decimated.clean(lines_to_points=False, polys_to_lines=False, strips_to_polys=False)
        changes.append(f"Decimated {before} -> {decimated.n_cells} triangles (target {target_triangles}).")
        mesh = decimated

    if "Normals" in mesh.point_data:
        # Stale after decimation; the viewer computes its own.
        del mesh.point_data["Normals"]
    if changes:
        changes.append(f"Result: {_describe(mesh)}.")
    return mesh, changes
