"""Kept so that ``from musclegui.widgets.viewer import Viewer`` goes on working; the view lives in :mod:`.view`."""

from .view import COLOUR_BY, ResultOptions, Viewer  # noqa: F401
