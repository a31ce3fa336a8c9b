"""The Quality panel: the figures a user checks before trusting a result (``Decomposition.quality``)."""

from __future__ import annotations

from PySide6.QtCore import Qt
from PySide6.QtGui import QBrush, QColor
from PySide6.QtWidgets import QAbstractItemView, QHeaderView, QLabel, QTableWidget, QTableWidgetItem, QVBoxLayout, \
    QWidget

from musclegui.core.checks.quality_rows import quality_rows

#: The view's colour for what cannot be trusted (fibres outside, areas far): the same for a figure here.
FLAG_COLOUR = "#ff00ff"
#: Figure-value pairs side by side in a row: the log dock is short.
PAIRS_PER_ROW = 2


class QualityPanel(QWidget):
    """A read-only table of a result's quality figures, flagged in the view's trust colour where they fall short."""

    def __init__(self, parent=None):
        super().__init__(parent)
        layout = QVBoxLayout(self)
        layout.setContentsMargins(2, 2, 2, 2)
        self.summary = QLabel("No result yet.")
        self.summary.setWordWrap(True)
        layout.addWidget(self.summary)
        self.table = QTableWidget(0, 2 * PAIRS_PER_ROW)
        self.table.setEditTriggers(QAbstractItemView.NoEditTriggers)
        self.table.setSelectionMode(QAbstractItemView.NoSelection)
        self.table.verticalHeader().setVisible(False)
        self.table.horizontalHeader().setVisible(False)
        self.table.verticalHeader().setDefaultSectionSize(self.fontMetrics().height() + 6)
        header = self.table.horizontalHeader()
        for c in range(2 * PAIRS_PER_ROW):
            header.setSectionResizeMode(c, QHeaderView.Stretch if c % 2 == 0 else QHeaderView.ResizeToContents)
        layout.addWidget(self.table)
        self._flagged = 0
        self._stale = False
        self._shown = None

    def set_result(self, dec, stale: bool = False) -> None:
        """Show the figures of a result.

        Parameters
        ----------
        dec : Decomposition or None
            None, or a result without figures (a project saved before they were kept), clears the table.
        stale : bool
            The result's fibres are out of date (the summary says so).
        """
        quality = getattr(dec, "quality", None) if dec is not None else None
        self._shown = dec
        self._stale = bool(stale)
        if quality is None:
            self.table.setRowCount(0)
            self._flagged = 0
            self.summary.setText("No result yet." if dec is None else "This result has no quality figures.")
            return
        metres = any(getattr(n, "code", "") == "units-metres" for n in dec.notices)
        rows = quality_rows(quality, "m" if metres else "mm")
        self.table.clearContents()
        self.table.setRowCount(-(-len(rows) // PAIRS_PER_ROW))
        flag = QBrush(QColor(FLAG_COLOUR))
        for k, (name, value, flagged, tip) in enumerate(rows):
            r, pair = divmod(k, PAIRS_PER_ROW)
            for c, text in enumerate((name, value)):
                cell = QTableWidgetItem(text)
                cell.setToolTip(tip)
                if c == 1:
                    cell.setTextAlignment(Qt.AlignRight | Qt.AlignVCenter)
                if flagged:
                    cell.setForeground(flag)
                self.table.setItem(r, 2 * pair + c, cell)
        self._flagged = sum(1 for row in rows if row[2])
        self._say()

    def value(self, figure: str) -> str | None:
        """The text shown for a figure (its name as in :func:`quality_rows`), or None when not shown."""
        for r in range(self.table.rowCount()):
            for c in range(0, self.table.columnCount(), 2):
                name = self.table.item(r, c)
                if name is not None and name.text() == figure:
                    return self.table.item(r, c + 1).text()
        return None

    def set_stale(self, stale: bool) -> None:
        """The figures are those of fibres that are now out of date (or no longer)."""
        self._stale = bool(stale)
        if self._shown is not None and getattr(self._shown, "quality", None) is not None:
            self._say()

    @property
    def flagged(self) -> int:
        """How many figures fall short (shown in :data:`FLAG_COLOUR`)."""
        return self._flagged

    def _say(self) -> None:
        n = len(self._shown.fibres)
        text = f"{n} fibres; {self._flagged} figure{'s' if self._flagged != 1 else ''} to look at" \
            if self._flagged else f"{n} fibres; every figure within its limits"
        if self._stale:
            text += " (these fibres are out of date: press F5)"
        self.summary.setText(text + ".")
