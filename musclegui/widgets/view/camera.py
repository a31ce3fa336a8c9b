"""Where the 3D view's camera stands: the standard anatomical views, as in 3D Slicer's 3D view (the
A/P/L/R/S/I buttons), and the framing of what is visible or of some points.

"Anterior" means *looking from* the anterior side: the camera stands in
front of the body and looks towards posterior, with superior up. The two
horizontal views (superior, inferior) keep anterior up, as Slicer does.

Directions depend on the case's coordinate system. LPS (the default of
DICOM, ITK and our legacy .vtk files): +x Left, +y Posterior, +z Superior.
RAS (Slicer's world): +x Right, +y Anterior, +z Superior.
"""

from __future__ import annotations

import numpy as np

from musclegui.logic.scene import GuideItem, MeshItem, OutlineItem, ResultItem

#: Unit direction of each anatomical direction in LPS coordinates.
_LPS = {
    "left": (1.0, 0.0, 0.0), "right": (-1.0, 0.0, 0.0),
    "posterior": (0.0, 1.0, 0.0), "anterior": (0.0, -1.0, 0.0),
    "superior": (0.0, 0.0, 1.0), "inferior": (0.0, 0.0, -1.0),
}
#: View name -> (side the camera stands on, direction that is up on screen).
VIEWS = {
    "anterior": ("anterior", "superior"),
    "posterior": ("posterior", "superior"),
    "left": ("left", "superior"),
    "right": ("right", "superior"),
    "superior": ("superior", "anterior"),
    "inferior": ("inferior", "anterior"),
}
#: Keys, as Slicer's 3D view (numeric keypad layout): 1 front/back, 3 sides, 7 top/bottom.
VIEW_KEYS = {
    "anterior": "1", "posterior": "Ctrl+1",
    "left": "3", "right": "Ctrl+3",
    "superior": "7", "inferior": "Ctrl+7",
}


def direction(name: str, space: str | None = None) -> np.ndarray:
    """World vector of an anatomical direction (``"left"``, ``"anterior"`` ...) in ``space``."""
    v = np.array(_LPS[name])
    if space is not None and space.upper() == "RAS":
        v[:2] *= -1.0   # RAS = LPS with x and y flipped
    return v


def view_vectors(view: str, space: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(direction from the focal point to the camera, view-up) of a standard view."""
    side, up = VIEWS[view]
    return direction(side, space), direction(up, space)


def look_from(renderer, view: str, space: str | None, bounds) -> None:
    """Place ``renderer``'s camera for a standard view, framing ``bounds`` (xmin, xmax, ...)."""
    to_camera, up = view_vectors(view, space)
    cam = renderer.GetActiveCamera()
    b = np.asarray(bounds, float).reshape(3, 2)
    centre = b.mean(axis=1)
    cam.SetFocalPoint(*centre)
    cam.SetPosition(*(centre + to_camera))
    cam.SetViewUp(*up)
    # VTK's own ResetCamera with explicit bounds keeps the direction and fits the distance.
    from . import vtk_classes as vtk

    vtk.vtkRenderer.ResetCamera(renderer, *b.ravel())


def visible_bounds(renderer) -> np.ndarray | None:
    """The bounds (xmin, xmax, ymin, ...) of everything ``renderer`` shows, or None when it shows nothing."""
    b = np.array(renderer.ComputeVisiblePropBounds(), float)
    if not np.all(np.isfinite(b)) or b[1] < b[0]:
        return None
    return b


def frame_points(renderer, points, least_pad: float) -> bool:
    """Fit ``renderer``'s camera to ``points`` with a quarter of their extent (at least ``least_pad``) around them.

    Returns whether there were points to frame.
    """
    pts = np.asarray(points, float).reshape(-1, 3)
    if not len(pts):
        return False
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = max(float(np.linalg.norm(hi - lo)) * 0.25, least_pad)
    bounds = np.column_stack([lo - pad, hi + pad]).ravel()
    # pyvista's Renderer.ResetCamera ignores bounds; call VTK's own.
    from . import vtk_classes as vtk

    vtk.vtkRenderer.ResetCamera(renderer, *bounds)
    return True


def item_points(item) -> np.ndarray:
    """The points that frame a scene item: its mesh's corners, its points and area, or its fibres (none: empty)."""
    if isinstance(item, MeshItem) and item.mesh is not None:
        return np.array(item.mesh.bounds).reshape(3, 2).T
    if isinstance(item, (GuideItem, OutlineItem)) and len(item.points):
        pts = item.points
        if isinstance(item, OutlineItem) and item.area is not None and item.area.n_points:
            pts = np.vstack([pts, item.area.points])
        return pts
    if isinstance(item, OutlineItem) and item.area is not None:
        return item.area.points
    if isinstance(item, ResultItem) and item.decomposition.fibres:
        return np.concatenate(item.decomposition.fibres)
    return np.empty((0, 3))
