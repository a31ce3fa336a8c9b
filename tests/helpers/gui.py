"""What the widget tests do as a user would: make the window active, click a row of a tree."""

from __future__ import annotations

from PySide6.QtCore import Qt
from PySide6.QtTest import QTest
from PySide6.QtWidgets import QApplication


def activate_window(window, qtbot):
    window.activateWindow()
    window.raise_()
    qtbot.waitUntil(lambda: QApplication.activeWindow() is window, timeout=5000)


def click_row(qtbot, tree, row, button=Qt.LeftButton):
    tree.scrollToItem(row)
    rect = tree.visualItemRect(row)
    qtbot.mouseClick(tree.viewport(), button, pos=rect.center())


def shortcut(window, qtbot, key, modifier=Qt.NoModifier):
    """Press a key as the user would, on the 3D view (window shortcuts fire from there)."""
    window.viewer.widget.setFocus()
    QTest.keyClick(window.viewer.widget, key, modifier)
    QApplication.processEvents()
