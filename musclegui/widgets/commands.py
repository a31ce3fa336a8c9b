"""The undoable commands live in the Qt-free logic layer; this name stays for the widgets that import it."""

from musclegui.logic.commands import (AddItem, RemoveItem, Rename, ReorderGuides, SetPointAttributes,  # noqa: F401
                                      SetPoints, SetVisible)
