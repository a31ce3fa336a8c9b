"""A one-line label that shortens a text too long for it at a word, with an ellipsis, and keeps the whole as its tooltip."""

from __future__ import annotations

from PySide6.QtWidgets import QLabel, QSizePolicy

ELLIPSIS = " …"


class ElidedLabel(QLabel):
    """A QLabel for the status bar's hints: a hint too long for the room left is cut after a whole word.

    Qt's own eliding cuts inside a word ("right-click or Del"); a hint read
    in passing should end on a word. :meth:`text` gives the whole text, as
    set; :meth:`shown` the one on screen.
    """

    def __init__(self, text: str = "", parent=None):
        super().__init__(parent)
        self._full = ""
        # The layout may give it less than its text's width: it shortens the text, never the other widgets.
        self.setSizePolicy(QSizePolicy.Ignored, QSizePolicy.Preferred)
        self.setMinimumWidth(40)
        self.setText(text)

    def setText(self, text: str) -> None:  # noqa: N802 (Qt API)
        self._full = str(text)
        self._fit()

    def text(self) -> str:
        return self._full

    def shown(self) -> str:
        """The text on screen (the whole text, or its words that fit and an ellipsis)."""
        return super().text()

    def resizeEvent(self, event):  # noqa: N802 (Qt API)
        super().resizeEvent(event)
        self._fit()

    def _fit(self) -> None:
        full = self._full
        room = self.contentsRect().width()
        metrics = self.fontMetrics()
        if room <= 0 or metrics.horizontalAdvance(full) <= room:
            shown = full
        else:
            words = full.split(" ")
            # The longest run of whole words that fits with the ellipsis (a bisection over the word count).
            lo, hi = 0, len(words)
            while lo < hi:
                mid = (lo + hi + 1) // 2
                if metrics.horizontalAdvance(" ".join(words[:mid]).rstrip(",;:") + ELLIPSIS) <= room:
                    lo = mid
                else:
                    hi = mid - 1
            shown = (" ".join(words[:lo]).rstrip(",;:") + ELLIPSIS) if lo else ELLIPSIS.strip()
        self.setToolTip(full if shown != full else "")
        if super().text() != shown:
            super().setText(shown)
