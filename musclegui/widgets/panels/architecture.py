"""The Architecture tab: fascicle length and pennation histograms of the result, and its PCSA (issue 23)."""

from __future__ import annotations

from PySide6.QtCore import QTimer, Signal
from PySide6.QtWidgets import QHBoxLayout, QLabel, QPushButton, QVBoxLayout, QWidget

#: A result that comes while the tab is shown is drawn this long after the last one (live mode's
#: results come faster than a plot is drawn while a point is dragged).
REDRAW_DELAY_MS = 300


class ArchitecturePanel(QWidget):
    """Histograms of the shown result's architecture figures, drawn when the tab is looked at.

    Signals
    -------
    colourRequested(str)
        "Pennation" or "Fascicle length": colour the fibres by it (Inspect's *Colour by*).
    """

    colourRequested = Signal(str)

    def __init__(self, parent=None):
        super().__init__(parent)
        layout = QVBoxLayout(self)
        layout.setContentsMargins(2, 2, 2, 2)
        row = QHBoxLayout()
        self.summary = QLabel("No result yet.")
        self.summary.setWordWrap(True)
        row.addWidget(self.summary, 1)
        for name in ("Pennation", "Fascicle length"):
            button = QPushButton(f"Colour by {name.lower()}")
            button.setToolTip(f"Colour the fibres by {name.lower()} (Inspect → Colour by)")
            button.clicked.connect(lambda _=False, n=name: self.colourRequested.emit(n))
            row.addWidget(button)
        layout.addLayout(row)
        self._layout = layout
        self.canvas = None      # made on the first drawing: matplotlib is imported only then
        self._result = None
        self._drawn = None
        self._timer = QTimer(self)
        self._timer.setSingleShot(True)
        self._timer.timeout.connect(self._draw)

    def set_result(self, dec) -> None:
        """Show ``dec`` (None clears); drawn at once if the tab is shown and nothing is pending, else later."""
        self._result = dec
        if dec is None:
            self._timer.stop()
            self.summary.setText("No result yet.")
            if self.canvas is not None:
                self.canvas.figure.clear()
                self.canvas.draw_idle()
            self._drawn = None
            return
        if self.isVisible():
            self._timer.start(0 if self._drawn is None else REDRAW_DELAY_MS)

    def showEvent(self, event) -> None:
        super().showEvent(event)
        if self._result is not None and self._drawn is not self._result:
            self._timer.start(0)

    def _draw(self) -> None:
        dec = self._result
        if dec is None or dec is self._drawn:
            return
        from musclegui.core.analysis.architecture import architecture

        try:
            arch = architecture(dec, dec.checked_case)
        except (ValueError, AttributeError) as exc:
            self.summary.setText(f"No architecture figures for this result: {exc}")
            self._drawn = dec
            return
        self.summary.setText(
            f"{dec.n_fibres} fibres: fascicle length median {_median(arch.fascicle_length):.1f} mm, "
            f"pennation median {_median(arch.pennation):.1f}°; volume {arch.volume:,.0f} mm³, "
            f"PCSA {arch.pcsa:,.0f} mm² ({arch.pcsa_pennation:,.0f} with cos pennation)")
        canvas = self._canvas()
        if canvas is not None:
            from musclegui.core.analysis.architecture_plots import draw_architecture

            draw_architecture(canvas.figure, arch, summary=False)
            canvas.draw_idle()
        self._drawn = dec

    def _canvas(self):
        if self.canvas is None:
            try:
                from matplotlib.backends.backend_qtagg import FigureCanvasQTAgg
                from matplotlib.figure import Figure
            except ImportError:
                self.summary.setText(self.summary.text() + " (the histograms need matplotlib)")
                return None
            self.canvas = FigureCanvasQTAgg(Figure(figsize=(6.0, 2.4), dpi=90, layout="constrained"))
            # Below this the axes' labels crowd out the bars; the log dock can be made taller.
            self.canvas.setMinimumHeight(170)
            self._layout.addWidget(self.canvas, 1)
        return self.canvas


def _median(values) -> float:
    import numpy as np

    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    return float(np.median(v)) if len(v) else float("nan")
