"""One way to name an attachment area everywhere in the GUI: the side plus the number within that side.

The engine numbers the areas of each side from 0 (``AttachmentArea.index``,
the ``#`` of ``ao#.vtk`` / ``bo#.vtk``); ``Decomposition.start_area`` holds a
START number and ``end_area`` an END number in that same numbering. Every
label the GUI shows (fibre info, legends, warnings) goes through
:func:`area_label` so that "END 0" in the tree is "END 0" in the legend.
"""

from __future__ import annotations

from musclegui.core.model import Side


def area_label(side: Side | str, index: int) -> str:
    """``"START 0"``, ``"END 1"``: the label of area ``index`` within ``side``."""
    side = Side(side) if not isinstance(side, Side) else side
    return f"{side.name} {int(index)}"


#: Which side each per-fibre area array belongs to.
AREA_ARRAY_SIDE = {"start_area": Side.START, "end_area": Side.END}
