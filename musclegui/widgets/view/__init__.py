"""The 3D view, in three parts: actors (what is drawn), interaction (mouse and keys), camera (standard views)."""

from .actors import COLOUR_BY, ResultOptions
from .labels import area_label
from .viewer import Viewer

__all__ = ["COLOUR_BY", "ResultOptions", "Viewer", "area_label"]
