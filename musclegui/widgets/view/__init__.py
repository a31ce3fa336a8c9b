"""The 3D view: the viewer (when to draw), actors (what is drawn), interaction (mouse, keys), screen, camera."""

from .labels import area_label
from .result_actors import COLOUR_BY, ResultOptions
from .viewer import Viewer

__all__ = ["COLOUR_BY", "ResultOptions", "Viewer", "area_label"]
