"""Interactive tools: state machines fed with display-coordinate mouse events."""

from .points import PointTool

__all__ = ["PointTool"]
