"""Markups files exactly as 3D Slicer 5.6 writes them, for the tests that read them."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

RAS = np.diag([-1.0, -1.0, 1.0])


def slicer_control_point(k: int, name: str, position, status: str = "defined") -> dict:
    """A control point exactly as Slicer 5.6 writes it."""
    cp = {"id": str(k + 1), "label": f"{name}-{k + 1}", "description": "", "associatedNodeID": "vtkMRMLModelNode4",
          "position": [float(v) for v in position] if position is not None else "",
          "orientation": [-1.0, -0.0, -0.0, -0.0, -1.0, -0.0, 0.0, 0.0, 1.0],
          "selected": True, "locked": False, "visibility": True, "positionStatus": status}
    return cp


def slicer_markup(kind: str, name: str, points, space: str = "LPS", units="mm", extra_points=()) -> dict:
    """One markup as Slicer 5.6 writes it, ``points`` given in LPS and stored in ``space``."""
    stored = np.asarray(points, dtype=float) @ (RAS if space == "RAS" else np.eye(3))
    cps = [slicer_control_point(k, name, p) for k, p in enumerate(stored)]
    cps += [slicer_control_point(len(cps) + j, name, p, status) for j, (p, status) in enumerate(extra_points)]
    length = float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())
    return {
        "type": kind, "coordinateSystem": space, "coordinateUnits": units, "locked": False,
        "fixedNumberOfControlPoints": False, "labelFormat": "%N-%d", "lastUsedControlPointNumber": len(cps),
        "controlPoints": cps,
        "measurements": [{"name": "length", "enabled": True, "value": length, "units": "mm",
                          "printFormat": "%-#4.4g%s"},
                         {"name": "curvature mean", "enabled": False, "printFormat": "%5.3f %s"}],
        "display": {"visibility": True, "opacity": 1.0, "color": [0.4, 1.0, 1.0], "selectedColor": [1.0, 0.5, 0.5],
                    "activeColor": [0.4, 1.0, 0.0], "propertiesLabelVisibility": True,
                    "pointLabelsVisibility": False, "textScale": 3.0, "glyphType": "Sphere3D", "glyphScale": 1.0,
                    "glyphSize": 5.0, "useGlyphScale": True, "sliceProjection": False,
                    "sliceProjectionUseFiducialColor": True, "sliceProjectionOutlinedBehindSlicePlane": False,
                    "sliceProjectionColor": [1.0, 1.0, 1.0], "sliceProjectionOpacity": 0.6, "lineThickness": 0.2,
                    "lineColorFadingStart": 1.0, "lineColorFadingEnd": 10.0, "lineColorFadingSaturation": 1.0,
                    "lineColorFadingHueOffset": 0.0, "handlesInteractive": False, "translationHandleVisibility": True,
                    "rotationHandleVisibility": True, "scaleHandleVisibility": True, "interactionHandleScale": 3.0,
                    "snapMode": "toVisibleSurface"},
    }


def write_slicer(path: Path, markups: list[dict]) -> Path:
    doc = {"@schema": "https://raw.githubusercontent.com/slicer/slicer/master/Modules/Loadable/Markups/Resources/"
                      "Schema/markups-schema-v1.0.3.json#", "markups": markups}
    path.write_text(json.dumps(doc, indent=4))
    return path
