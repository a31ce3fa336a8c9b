"""Standard anatomical views, as in 3D Slicer's 3D view (the A/P/L/R/S/I buttons).

"Anterior" means *looking from* the anterior side: the camera stands in
front of the body and looks towards posterior, with superior up. The two
horizontal views (superior, inferior) keep anterior up, as Slicer does.

Directions depend on the case's coordinate system. LPS (the default of
DICOM, ITK and our legacy .vtk files): +x Left, +y Posterior, +z Superior.
RAS (Slicer's world): +x Right, +y Anterior, +z Superior.
"""

from __future__ import annotations

import numpy as np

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
