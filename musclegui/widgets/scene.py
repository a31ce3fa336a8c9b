"""The scene now lives in the Qt-free logic layer; this name stays for the widgets that import it."""

from musclegui.logic.scene import (BONE, DEFAULT_COLOURS, DEFAULT_OPACITY, GUIDE, MUSCLE, OUTLINE,  # noqa: F401
                                   RESULT, GuideItem, MeshItem, OutlineItem, ResultItem, Scene, SceneItem)
