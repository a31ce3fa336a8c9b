"""The Inspect panel: colouring, layer switches, intermediate products, picked-fibre values."""

from __future__ import annotations

import numpy as np
from PySide6.QtCore import Qt, Signal
from PySide6.QtWidgets import (QCheckBox, QComboBox, QFormLayout, QGroupBox, QLabel, QListWidget,
                               QListWidgetItem, QVBoxLayout, QWidget)

from musclegui.core.angles import to_degrees
from musclegui.core.model import GROUPS

from ..view import COLOUR_BY, area_label
from musclegui.core.model import Side


class InspectPanel(QWidget):
    """Controls how the result is drawn.

    Signals
    -------
    optionsChanged(dict)
        Keyword arguments for :meth:`Viewer.set_result_options`.
    """

    optionsChanged = Signal(dict)

    def __init__(self, parent=None):
        super().__init__(parent)
        layout = QVBoxLayout(self)
        form = QFormLayout()
        self.colour_by = QComboBox()
        self.colour_by.addItems(list(COLOUR_BY))
        self.colour_by.setToolTip("Cell value the fibres are coloured by (a scalar bar shows the scale)")
        self.colour_by.currentTextChanged.connect(lambda t: self.optionsChanged.emit({"colour_by": t}))
        form.addRow("Colour by", self.colour_by)
        layout.addLayout(form)

        box = QGroupBox("Show layers")
        bl = QVBoxLayout(box)
        self.top = QCheckBox("Top (layer 0)")
        self.bottom = QCheckBox("Bottom")
        self.sides = QCheckBox("Sides (left and right)")
        for cb, key in ((self.top, "show_top"), (self.bottom, "show_bottom"), (self.sides, "show_sides")):
            cb.setChecked(True)
            cb.toggled.connect(lambda v, k=key: self.optionsChanged.emit({k: v}))
            bl.addWidget(cb)
        bl.addWidget(QLabel("Inner layers:"))
        self.inner = QListWidget()
        self.inner.setMaximumHeight(110)
        self.inner.setToolTip("Tick the inner layers to show")
        self.inner.itemChanged.connect(self._inner_changed)
        bl.addWidget(self.inner)
        layout.addWidget(box)

        box2 = QGroupBox("Intermediate products")
        bl2 = QVBoxLayout(box2)
        self.switches = {}
        for key, text, default, tip in (
                ("show_top_grid", "Top-surface grid", False, "Fibres and slices of the top surface (stage 2)"),
                ("show_normals", "Slice normals × thickness", False,
                 "Each top vertex's slice normal, drawn as long as the thickness found below it (thesis fig. 5.7)"),
                ("show_attachment_points", "Attachment points", False, "Points sampled on every attachment area"),
                ("show_splits", "Split segments", True, "Where the top surface was split between two heads"),
                ("highlight_exceeding", "Highlight bends over threshold", True,
                 "Fibres whose bend at either end is over the bend threshold, in red")):
            cb = QCheckBox(text)
            cb.setChecked(default)
            cb.setToolTip(tip)
            cb.toggled.connect(lambda v, k=key: self.optionsChanged.emit({k: v}))
            bl2.addWidget(cb)
            self.switches[key] = cb
        layout.addWidget(box2)

        self.picked = QLabel("Click a fibre to see its values.")
        self.picked.setWordWrap(True)
        self.picked.setTextInteractionFlags(Qt.TextSelectableByMouse)
        layout.addWidget(self.picked)
        layout.addStretch(1)

    def set_result(self, dec) -> None:
        """Fill the inner-layer list from a result (keeps the user's ticks when layers stay)."""
        if dec is None:
            self.inner.clear()
            return
        inner = sorted(set(int(l) for l, g in zip(dec.layer, dec.group) if g == GROUPS.index("inner")))
        had = {self.inner.item(i).data(Qt.UserRole): self.inner.item(i).checkState()
               for i in range(self.inner.count())}
        self.inner.blockSignals(True)
        self.inner.clear()
        for l in inner:
            row = QListWidgetItem(f"Layer {l}")
            row.setData(Qt.UserRole, l)
            row.setFlags(Qt.ItemIsEnabled | Qt.ItemIsUserCheckable)
            row.setCheckState(had.get(l, Qt.Checked))
            self.inner.addItem(row)
        self.inner.blockSignals(False)
        self._inner_changed()

    def set_inner_layers(self, layers) -> None:
        """Tick exactly these inner layers."""
        self.inner.blockSignals(True)
        for i in range(self.inner.count()):
            row = self.inner.item(i)
            row.setCheckState(Qt.Checked if row.data(Qt.UserRole) in layers else Qt.Unchecked)
        self.inner.blockSignals(False)
        self._inner_changed()

    def _inner_changed(self, *_):
        layers = {self.inner.item(i).data(Qt.UserRole) for i in range(self.inner.count())
                  if self.inner.item(i).checkState() == Qt.Checked}
        self.optionsChanged.emit({"layers": layers})

    def show_fibre(self, dec, i: int) -> str:
        """Show the values of fibre i; returns the text."""
        f = dec.fibres[i]
        length = float(np.linalg.norm(np.diff(f, axis=0), axis=1).sum())
        text = (f"<b>Fibre {i}</b><br>group {GROUPS[int(dec.group[i])]}, layer {int(dec.layer[i])}, "
                f"depth {float(dec.depth[i]):.2f}<br>"
                f"starts on {area_label(Side.START, dec.start_area[i])}, "
                f"ends on {area_label(Side.END, dec.end_area[i])}<br>"
                f"bend at start {to_degrees(dec.start_angle[i]):.1f}°"
                f"{' (over threshold)' if dec.start_exceeds[i] else ''}, "
                f"at end {to_degrees(dec.end_angle[i]):.1f}°{' (over threshold)' if dec.end_exceeds[i] else ''}<br>"
                f"{len(f)} points, length {length:.2f}")
        self.picked.setText(text)
        return text
