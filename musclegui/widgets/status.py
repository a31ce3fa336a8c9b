"""The window's status bar: the tool hint, the out-of-date label, the hover readout, progress and Cancel."""

from __future__ import annotations

import numpy as np
from PySide6.QtCore import Qt
from PySide6.QtWidgets import QLabel, QProgressBar, QPushButton, QSizePolicy

from musclegui.core.io.coords import points_from_lps

from .panels.elided_label import ElidedLabel


def build_status(window) -> None:
    """Add the status bar's widgets to ``window`` (``tool_label``, ``stale_label``, ``coords``,
    ``progress``, ``cancel_button``) and follow the view's hover with the readout."""
    sb = window.statusBar()
    window.coords = QLabel("")
    window.coords.setMinimumWidth(260)
    window.coords.setAlignment(Qt.AlignRight | Qt.AlignVCenter)
    window.coords.setContentsMargins(12, 0, 6, 0)
    # Long tool hints are cut at the status bar's room (at a word) instead of pushing into the readout.
    window.tool_label = ElidedLabel("")
    window.tool_label.setSizePolicy(QSizePolicy.Ignored, QSizePolicy.Preferred)
    window.tool_label.setMinimumWidth(0)
    window.stale_label = QLabel("")
    window.stale_label.setStyleSheet("color: #e0a040")
    bar = window.progress = QProgressBar()
    bar.setRange(0, 1000)
    bar.setMinimumWidth(260)
    bar.setMaximumWidth(360)
    bar.setFormat("idle")
    bar.setTextVisible(True)
    window.cancel_button = QPushButton("Cancel")
    window.cancel_button.setEnabled(False)
    window.cancel_button.clicked.connect(lambda: window.runs.cancel_run())
    sb.addWidget(window.tool_label, 1)
    for widget in (window.stale_label, window.coords, bar, window.cancel_button):
        sb.addPermanentWidget(widget)

    def show_hover(p):
        if p is None:
            window.coords.setText("")
            return
        space = window.point_table.space   # the readout speaks the table's system
        q = points_from_lps(np.asarray(p, float)[None], space)[0]
        window.coords.setText(f"{space} x {q[0]:.2f}  y {q[1]:.2f}  z {q[2]:.2f}")

    window.viewer.hovered.connect(show_hover)
