"""GUI imports from 3D Slicer: markups (.mrk.json) and segmentations (label maps).

Kept out of main_window.py so that the window only wires two menu actions
to these functions; every import is one undo step.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
from PySide6.QtCore import Qt
from PySide6.QtWidgets import (QComboBox, QDialog, QDialogButtonBox, QFileDialog, QFormLayout, QLabel,
                               QListWidget, QListWidgetItem)

from musclegui.core.errors import MuscleGuiError
from musclegui.core.model import Side

from musclegui.logic.commands import AddItem
from musclegui.logic.scene import BONE, GUIDE, MUSCLE, OUTLINE, GuideItem, MeshItem, OutlineItem

MARKUPS_FILTER = "Slicer markups (*.mrk.json);;All files (*)"
SEGMENTATION_FILTER = "Label maps (*.seg.nrrd *.nrrd *.nii *.nii.gz);;All files (*)"
START_COLOUR, END_COLOUR = (0.20, 0.85, 0.30), (0.95, 0.55, 0.15)


def _nearest_bone(bones: list[MeshItem], ring: np.ndarray) -> MeshItem | None:
    """The bone whose surface lies closest to the ring (mean distance of its points)."""
    from scipy.spatial import cKDTree

    best, best_d = None, np.inf
    for bone in bones:
        d = cKDTree(np.asarray(bone.mesh.points)).query(ring)[0].mean()
        if d < best_d:
            best, best_d = bone, d
    return best


def _side_of(path: Path, name: str, taken_start: bool) -> Side:
    """bo#/END/insertion names are END, ao#/START/origin names START; otherwise START first, then END."""
    from musclegui.core.io.markups import markups_stem

    words = f"{markups_stem(path)} {name}".lower()
    if words.startswith("bo") or "end" in words or "insertion" in words:
        return Side.END
    if words.startswith("ao") or "start" in words or "origin" in words:
        return Side.START
    return Side.END if taken_start else Side.START


def import_markups(window, path) -> list:
    """Add the Curves of a ``.mrk.json`` as guides and its ClosedCurves as outlines (one undo step).

    An outline goes on the bone nearest to it and is cut at once. Returns
    the new items; an unreadable file is reported and adds nothing.
    """
    from musclegui.core.io.markups import OPEN_TYPES, RING_TYPES, read_markups, units_notice_text

    path = Path(path)
    try:
        markups = read_markups(path)
    except (MuscleGuiError, OSError, ValueError) as exc:
        window.error("Cannot import markups", str(exc))
        return []
    scene = window.scene
    items, skipped = [], []
    taken_start = any(o.side is Side.START for o in scene.outlines)
    from musclegui.core.io.markups import markups_stem

    # An open curve in an outline's file (ao#/bo#.mrk.json) is a line attachment, as load_case reads it.
    outline_file = re.match(r"^[ab]o(0|[1-9][0-9]*)$", markups_stem(path)) is not None
    for m in markups:
        label = m.name or f"{path.name} {m.index + 1}"
        line = m.type in OPEN_TYPES and len(m.points) >= 2 and outline_file
        if m.type in OPEN_TYPES and len(m.points) >= 2 and not line:
            items.append(GuideItem(kind=GUIDE, name=label, colour=scene.next_guide_colour(), points=m.points,
                                   path=path))
        elif line or (m.type in RING_TYPES and len(m.points) >= 3):
            what = "line attachment" if line else "outline"
            bone = _nearest_bone(scene.bones, m.points)
            if bone is None:
                skipped.append(f"{label}: no bone to put the {what} on (import the bones first)")
                continue
            side = _side_of(path, m.name, taken_start)
            taken_start = taken_start or side is Side.START
            items.append(OutlineItem(kind=OUTLINE, name=label, side=side, bone=bone, points=m.points,
                                     closed=True, line=True if line else None,
                                     colour=START_COLOUR if side is Side.START else END_COLOUR))
        else:
            skipped.append(f"{label}: a {m.type or 'typeless'} markup with {len(m.points)} placed points "
                           f"is neither a guide (Curve) nor an outline (ClosedCurve)")
    if items:
        window.editing.stop_tool()
        window.undo_stack.beginMacro(f"Import {path.name}")
        for item in items:
            window.undo_stack.push(AddItem(window.scene, item, f"Import {item.name}"))
        window.undo_stack.endMacro()
        for item in items:
            if isinstance(item, OutlineItem):
                window.session.recut(item)
    guides = sum(isinstance(i, GuideItem) for i in items)
    window.log(f"Imported {path.name}: {guides} guides, {len(items) - guides} outlines"
               + (f" (converted from {markups[0].space})" if markups and markups[0].space != "LPS" else "") + ".")
    for line in skipped:
        window.log(f"  skipped {line}", "warning")
    for note in dict.fromkeys(units_notice_text(m, path) for m in markups):
        if note is not None:
            window.log(f"  {note}", "warning")
    if not items:
        window.error("Nothing imported", f"{path}: no Curve or ClosedCurve markup to import"
                     + ("".join(f"\n{s}" for s in skipped)))
    return items


class SegmentationDialog(QDialog):
    """Choose which label is the muscle and which are bones."""

    def __init__(self, path: Path, labels: list, parent=None):
        super().__init__(parent)
        self.setWindowTitle(f"Import segmentation {path.name}")
        form = QFormLayout(self)
        form.addRow(QLabel(f"{len(labels)} labels in {path.name}."))
        self.muscle = QComboBox()
        self.muscle.addItem("(none)", None)
        for label in labels:
            self.muscle.addItem(str(label), label)
        if labels:
            self.muscle.setCurrentIndex(1)
        form.addRow("Muscle:", self.muscle)
        self.bones = QListWidget()
        for label in labels:
            entry = QListWidgetItem(str(label))
            entry.setData(Qt.UserRole, label)
            entry.setFlags(entry.flags() | Qt.ItemIsUserCheckable)
            entry.setCheckState(Qt.Checked if label != labels[0] else Qt.Unchecked)
            self.bones.addItem(entry)
        form.addRow("Bones:", self.bones)
        buttons = QDialogButtonBox(QDialogButtonBox.Ok | QDialogButtonBox.Cancel)
        buttons.accepted.connect(self.accept)
        buttons.rejected.connect(self.reject)
        form.addRow(buttons)

    def choice(self) -> tuple:
        bones = [self.bones.item(k).data(Qt.UserRole) for k in range(self.bones.count())
                 if self.bones.item(k).checkState() == Qt.Checked]
        muscle = self.muscle.currentData()
        return muscle, [b for b in bones if b != muscle]


def import_segmentation(window, path, muscle=None, bones=None) -> list:
    """Build surfaces from a label map and add the chosen labels as the muscle and bones (one undo step).

    ``muscle``/``bones`` choose the labels (keys of
    :func:`musclegui.core.load_segmentation`); when both are None a dialog asks.
    """
    from musclegui.core.io.segmentation import load_segmentation

    path = Path(path)
    try:
        surfaces = load_segmentation(path)
    except (MuscleGuiError, OSError, ValueError, MemoryError) as exc:
        window.error("Cannot import segmentation", str(exc))
        return []
    labels = list(surfaces)
    from musclegui.core.io.segmentation import repeated_names

    for name in repeated_names(labels):
        window.log(f"{path.name}: two segments are named {name.rsplit(' (', 1)[0]!r}; the later one is "
                   f"listed as {name!r}", "warning")
    if muscle is None and bones is None:
        dialog = SegmentationDialog(path, labels, window)
        if dialog.exec() != QDialog.Accepted:
            return []
        muscle, bones = dialog.choice()
    unknown = [x for x in [muscle, *(bones or [])] if x is not None and x not in surfaces]
    if unknown:
        window.error("Cannot import segmentation", f"{path}: no label {', '.join(map(str, unknown))} "
                                                   f"(labels: {', '.join(map(str, labels))})")
        return []
    stem = path.name.split(".")[0]
    items = []
    if muscle is not None:
        items.append(MeshItem(kind=MUSCLE, name=f"{stem} {muscle}", mesh=surfaces[muscle], path=path))
    items += [MeshItem(kind=BONE, name=f"{stem} {b}", mesh=surfaces[b], path=path) for b in bones or []]
    if not items:
        return []
    window.editing.stop_tool()
    window.undo_stack.beginMacro(f"Import {path.name}")
    for item in items:
        window.undo_stack.push(AddItem(window.scene, item, f"Import {item.name}"))
    window.undo_stack.endMacro()
    window.log(f"Imported {path.name}: " + "; ".join(f"{i.kind} {i.name} ({i.mesh.n_cells} triangles)"
                                                      for i in items) + ".")
    if muscle is not None:
        window.viewer.reset_camera()
    return items


def import_markups_dialog(window) -> list:
    """Import every markups file the user selects (each in one undo step), in the order chosen."""
    paths, _ = QFileDialog.getOpenFileNames(window, "Import Slicer markups",
                                            str(window.settings.value("last_dir", "")), MARKUPS_FILTER)
    return import_markups_files(window, paths)


def import_markups_files(window, paths) -> list:
    """:func:`import_markups` for several files; the new items of all of them."""
    items = []
    for path in paths:
        items += import_markups(window, path)
    return items


def import_segmentation_dialog(window) -> list:
    path, _ = QFileDialog.getOpenFileName(window, "Import segmentation", str(window.settings.value("last_dir", "")),
                                          SEGMENTATION_FILTER)
    return import_segmentation(window, path) if path else []
