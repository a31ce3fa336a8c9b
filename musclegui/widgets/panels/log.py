"""The bottom panel: a log of what happened and a clickable list of warnings."""

from __future__ import annotations

import time

from PySide6.QtCore import Qt, Signal
from PySide6.QtGui import QBrush, QColor
from PySide6.QtWidgets import QListView, QListWidget, QListWidgetItem, QPlainTextEdit, QTabWidget


class LogPanel(QTabWidget):
    """Log text and warnings.

    Signals
    -------
    warningActivated(object)
        The payload given with :meth:`set_warnings` for the clicked warning.
    """

    warningActivated = Signal(object)

    def __init__(self, parent=None):
        super().__init__(parent)
        self.text = QPlainTextEdit()
        self.text.setReadOnly(True)
        self.text.setMaximumBlockCount(5000)
        self.warnings = QListWidget()
        self.warnings.setToolTip("Click a warning to focus the camera on what it is about")
        # A trust notice runs to a few hundred characters (the fibres it names): wrapped to the panel's
        # width it is read whole, where one line a warning hid most of it beyond a sideways scroll.
        self.warnings.setWordWrap(True)
        self.warnings.setResizeMode(QListView.Adjust)
        self.warnings.setHorizontalScrollBarPolicy(Qt.ScrollBarAlwaysOff)
        self.warnings.itemClicked.connect(lambda row: self.warningActivated.emit(row.data(Qt.UserRole)))
        self.warnings.itemActivated.connect(lambda row: self.warningActivated.emit(row.data(Qt.UserRole)))
        self.addTab(self.text, "Log")
        self.addTab(self.warnings, "Warnings")
        self._sections: dict[str, list] = {}

    def log(self, message: str, level: str = "info") -> None:
        prefix = {"info": "", "warning": "WARNING: ", "error": "ERROR: "}.get(level, "")
        self.text.appendPlainText(f"{time.strftime('%H:%M:%S')}  {prefix}{message}")
        # appendPlainText only follows the end while the bar is already there (and not at all
        # while the tab is hidden); the newest line is what the user wants to read.
        bar = self.text.verticalScrollBar()
        bar.setValue(bar.maximum())

    def set_warnings(self, section: str, entries: list[tuple[str, object]]) -> None:
        """Replace one section (e.g. ``"guides"`` or ``"result"``) of the list with (text, payload) pairs."""
        self._sections[section] = entries
        self.warnings.clear()
        total = 0
        for name, rows in self._sections.items():
            for text, payload in rows:
                row = QListWidgetItem(text)
                row.setData(Qt.UserRole, payload)
                row.setForeground(QBrush(QColor("#e0a040" if name == "guides" else "#e06060")))
                self.warnings.addItem(row)
                total += 1
        self.set_count(self.warnings, "Warnings", total)

    def set_count(self, page, name: str, count: int) -> None:
        """Title a tab ``name`` and, when there is something in it, its count: "Warnings (3)"."""
        self.setTabText(self.indexOf(page), f"{name} ({count})" if count else name)
