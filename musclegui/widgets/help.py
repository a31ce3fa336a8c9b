"""The mouse-and-keys help (F1)."""

from __future__ import annotations

from PySide6.QtCore import Qt
from PySide6.QtWidgets import QMessageBox

HELP_TEXT = """\
View: left-drag rotates, right-drag or wheel zooms, middle-drag pans, Ctrl+R resets the orientation and fits everything.

Guide fibre (G): left-click points on the muscle from START to END. Only the muscle
can be picked; a click that rotates the camera places nothing. Enter or a
double-click finishes.

Outline (A for START, Shift+A for END): pick a bone in the Data tree, then click a
ring of points on it. Enter, a double-click or a click on the first point closes
the ring and cuts the area out.

Line attachment (L for START, Shift+L for END): click points along a bony line (a
crest, the linea aspera); Enter or a double-click finishes. Its fibres end on a band
along the line, in order. Right-click an area in the Data tree to make it a line or a
ring, or to set its share of the side's fibres.

Suggest guides (Ctrl+Shift+G, Tools menu or toolbar): replaces the guide fibres with
as many as the spin box next to it says, following the muscle from its START to its
END areas; Ctrl+Z brings the previous guides back.

Editing (select a guide or outline in the Data tree or Guide fibres list): drag a
point to move it along the surface, Ctrl+click inserts a point on the nearest
segment, right-click or Delete removes one. Ctrl+Z / Ctrl+Shift+Z undo and redo.
The Control points dock edits labels and coordinates and locks or hides points.
A click that places nothing says why in the status bar; Escape before the first
point removes the new item, and Escape (wherever the focus is) leaves editing; a
click on a fibre while editing shows its values. Right-click a Data folder to
show, hide or delete all.

Run: F5 runs, Shift+F5 cancels, F6 toggles live re-running after each edit.
Click a fibre to see its values; click a warning to look at what it is about."""

VIEW_HELP = (
    "Standard views (toolbar A P L R S I): 1 looks from anterior, Ctrl+1 from posterior, 3 from the left, "
    "Ctrl+3 from the right, 7 from superior, Ctrl+7 from inferior. Ctrl+R (or R in the view) resets the "
    "orientation to the anterior view and fits everything. Ctrl+P saves the 3D view as a picture, "
    "Ctrl+Shift+C copies it. Escape clears a fibre highlight.")


def unwrap(text: str) -> str:
    """Join hard-wrapped lines into paragraphs, so that a dialog wraps at its own width, not mid-sentence."""
    paragraphs = [" ".join(line.strip() for line in p.splitlines()) for p in text.strip().split("\n\n")]
    return "\n\n".join(p for p in paragraphs if p)


def help_text() -> str:
    return f"{unwrap(HELP_TEXT)}\n\n{VIEW_HELP}"


def show_help(parent) -> QMessageBox:
    """The help, in paragraphs the dialog wraps itself (not modal: the view stays usable)."""
    box = QMessageBox(QMessageBox.Information, "Mouse and keys", help_text(), QMessageBox.Close, parent)
    box.setAttribute(Qt.WA_DeleteOnClose)
    # QMessageBox sizes itself from its text; a fixed width keeps paragraphs readable. Only the
    # text's label: given to every QLabel, the icon's was 560 px wide too and pushed the text
    # out of the box on the right.
    box.setStyleSheet("QLabel#qt_msgbox_label { min-width: 560px; }")
    box.open()
    return box
