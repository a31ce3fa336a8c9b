"""The application logic, without Qt: the scene model, undo, projects, autosave and the session.

The widgets (``musclegui.widgets``) show it and ask the user; tests drive it
directly (tests/logic). Nothing here imports Qt (checked by
tests/logic/test_no_qt.py).
"""

from .scene import BONE, GUIDE, MUSCLE, OUTLINE, RESULT, GuideItem, MeshItem, OutlineItem, ResultItem, Scene
from .files import bundled_resources, is_protected
from .jobs import Job, run_job_now
from .session import EDIT_DELAY_MS, Session
from .undo import Command, UndoStack

__all__ = ["BONE", "GUIDE", "MUSCLE", "OUTLINE", "RESULT", "GuideItem", "MeshItem", "OutlineItem", "ResultItem",
           "Scene", "EDIT_DELAY_MS", "Job", "Session", "bundled_resources", "is_protected", "run_job_now",
           "Command", "UndoStack"]
