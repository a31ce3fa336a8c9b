"""The Splits panel: every split between two heads the last run found, one row each; a click focuses it."""

from __future__ import annotations

from PySide6.QtCore import Qt, Signal
from PySide6.QtWidgets import QAbstractItemView, QHeaderView, QTableWidget, QTableWidgetItem, QVBoxLayout, QWidget, \
    QLabel

COLUMNS = ("Slice", "Guide gap", "t_a", "t_b")


class SplitsPanel(QWidget):
    """A read-only table of :class:`~musclegui.core.model.Split` rows.

    Signals
    -------
    splitActivated(int)
        Index (into ``Decomposition.splits``) of the split the user clicked.
    """

    splitActivated = Signal(int)

    def __init__(self, parent=None):
        super().__init__(parent)
        layout = QVBoxLayout(self)
        layout.setContentsMargins(2, 2, 2, 2)
        self.summary = QLabel("No result yet.")
        layout.addWidget(self.summary)
        self.table = QTableWidget(0, len(COLUMNS))
        self.table.setHorizontalHeaderLabels(COLUMNS)
        self.table.setEditTriggers(QAbstractItemView.NoEditTriggers)
        self.table.setSelectionBehavior(QAbstractItemView.SelectRows)
        self.table.setSelectionMode(QAbstractItemView.SingleSelection)
        self.table.verticalHeader().setVisible(False)
        self.table.horizontalHeader().setSectionResizeMode(QHeaderView.Stretch)
        self.table.setToolTip("Splits between two heads: the fibre slice, the gap between guides g and g+1, "
                              "and where the split's edges lie on the slice (t_a, t_b). Click one to look at it.")
        self.table.cellClicked.connect(lambda r, _c: self.splitActivated.emit(r))
        self.table.cellActivated.connect(lambda r, _c: self.splitActivated.emit(r))
        layout.addWidget(self.table)

    def set_result(self, dec) -> None:
        """List the splits of a result (None clears)."""
        splits = list(dec.splits) if dec is not None else []
        self.table.setRowCount(len(splits))
        for r, s in enumerate(splits):
            gap = f"{s.gap}–{s.gap + 1}"
            for c, text in enumerate((str(s.slice), gap, f"{s.t_a:.3f}", f"{s.t_b:.3f}")):
                cell = QTableWidgetItem(text)
                cell.setTextAlignment(Qt.AlignCenter)
                self.table.setItem(r, c, cell)
        if dec is None:
            self.summary.setText("No result yet.")
        else:
            self.summary.setText(f"{len(splits)} split{'s' if len(splits) != 1 else ''} in the last result."
                                 if splits else "The last result has no splits.")
