"""The Decomposition parameters panel: one editor per Parameters field, tooltips from its docstring."""

from __future__ import annotations

import dataclasses
import inspect
import re

from PySide6.QtCore import Signal
from PySide6.QtWidgets import (QCheckBox, QComboBox, QDoubleSpinBox, QFormLayout, QLabel, QLineEdit, QPushButton,
                               QSizePolicy, QSpinBox, QVBoxLayout, QWidget)

from musclegui.core.parameters import FIBRE_METHODS, HARMONIC_BOUNDARIES, METHODS, SHARE_MODES, Parameters
from musclegui.core.angles import to_degrees, to_radians

#: Labels shown in the form (the thesis's names in brackets).
LABELS = {
    "interpolation_subdivision": "Interpolation subdivision (IS)",
    "surface_subdivision": "Surface subdivision (SS)",
    "volume_subdivision": "Volume subdivision (VS)",
    "method": "Interpolation method",
    "offset_fibers": "Offset inner fibres",
    "flip_normals": "Test normal direction",
    "force_flip_normals": "Force flip normals",
    "pennation_threshold": "Bend threshold",
    "min_depth": "Minimum depth (split)",
    "split_depth_fraction": "Split depth fraction",
    "bisection_steps": "Bisection steps",
    "max_shortening": "Max shortening per round",
    "max_rounds": "Max shortening rounds",
    "seed": "Random seed",
    "direction_tests": "Direction test samples",
    "snap_top_fibres": "Lay top fibres on the surface",
    "split_gaps": "Split gaps (empty: all)",
    "tendon_runs": "Tendon runs (stay inside the muscle)",
    "tendon_gap": "Bone gap for a tendon (mm)",
    "line_band_width": "Line attachment band (mm)",
    "area_shares": "Share fibres among a side's areas",
    "fibre_method": "Fibre method",
    "harmonic_boundary": "Harmonic: boundary condition",
    "harmonic_step": "Harmonic: voxel size (mm, 0 auto)",
    "harmonic_fibres": "Harmonic: fibres (0 auto)",
}

#: The choices of each parameter edited with a drop-down list.
CHOICES = {"method": METHODS, "area_shares": SHARE_MODES, "fibre_method": FIBRE_METHODS,
           "harmonic_boundary": HARMONIC_BOUNDARIES}


def field_docs(cls=Parameters) -> dict[str, str]:
    """Parse the numpydoc ``Parameters`` section of a class docstring: name -> description."""
    doc = inspect.getdoc(cls) or ""
    docs: dict[str, str] = {}
    current = None
    for line in doc.splitlines():
        m = re.match(r"^(\w+)\s*:\s*(.*)$", line)
        if m and not line.startswith(" "):
            current = m.group(1)
            docs[current] = ""
            continue
        if current and line.startswith("    "):
            docs[current] = (docs[current] + " " + line.strip()).strip()
        elif current and not line.strip():
            continue
    return docs


def _gaps_text(gaps) -> str:
    return "" if gaps is None else ", ".join(map(str, gaps))


def _parse_gaps(text: str):
    """"2, 4" -> (2, 4); empty -> None (every gap). Anything else raises ValueError for the panel to show."""
    parts = [p for p in text.replace(";", ",").replace(" ", ",").split(",") if p]
    if not parts:
        return None
    try:
        return tuple(int(p) for p in parts)
    except ValueError:
        raise ValueError(f"split gaps must be guide-gap numbers such as 2 or 1, 3; got {text!r}") from None


class ParametersPanel(QWidget):
    """Editors for every decomposition parameter.

    Signals
    -------
    changed(object)
        A valid new :class:`Parameters` after any edit.
    """

    changed = Signal(object)

    def __init__(self, parent=None):
        super().__init__(parent)
        self._params = Parameters()
        self.editors: dict[str, QWidget] = {}
        docs = field_docs()
        layout = QVBoxLayout(self)
        form = QFormLayout()
        # In a narrow dock a label goes above its editor instead of both being clipped.
        form.setRowWrapPolicy(QFormLayout.WrapLongRows)
        form.setFieldGrowthPolicy(QFormLayout.AllNonFixedFieldsGrow)
        layout.addLayout(form)
        # The method first: it decides which of the rest matter.
        for f in sorted(dataclasses.fields(Parameters), key=lambda f: f.name != "fibre_method"):
            editor = self._make_editor(f.name, getattr(self._params, f.name))
            tip = docs.get(f.name, "")
            if f.name == "pennation_threshold":
                tip += " Shown here in degrees."
            editor.setToolTip(tip)
            label = QLabel(LABELS.get(f.name, f.name.replace("_", " ").capitalize()))
            label.setToolTip(tip)
            label.setWordWrap(True)
            editor.setMinimumWidth(80)
            if hasattr(editor, "setMaximumWidth") and not isinstance(editor, QCheckBox):
                editor.setSizePolicy(QSizePolicy.Expanding, QSizePolicy.Fixed)
            form.addRow(label, editor)
            self.editors[f.name] = editor
        self.error = QLabel("")
        self.error.setStyleSheet("color: #e04040")
        self.error.setWordWrap(True)
        layout.addWidget(self.error)
        self.defaults_button = QPushButton("Restore thesis defaults")
        self.defaults_button.setToolTip("Set every parameter back to the value the thesis uses.")
        self.defaults_button.clicked.connect(self.restore_defaults)
        layout.addWidget(self.defaults_button)
        layout.addStretch(1)

    def _make_editor(self, name, value):
        if name == "split_gaps":
            w = QLineEdit(_gaps_text(value))
            w.setPlaceholderText("all gaps (e.g. 2 or 1, 3)")
            w.editingFinished.connect(self._edited)
        elif name in CHOICES:
            w = QComboBox()
            w.addItems(CHOICES[name])
            w.setCurrentText(value)
            w.currentTextChanged.connect(self._edited)
        elif isinstance(value, bool):
            w = QCheckBox()
            w.setChecked(value)
            w.toggled.connect(self._edited)
        elif isinstance(value, int):
            w = QSpinBox()
            # 0 means "choose for me" for the harmonic fibre count; seed and rounds may be 0 too.
            w.setRange(0 if name in ("seed", "max_rounds", "harmonic_fibres") else 1,
                       {"seed": 2_000_000_000, "harmonic_fibres": 100_000}.get(name, 1000))
            w.setValue(value)
            w.valueChanged.connect(self._edited)
        else:
            w = QDoubleSpinBox()
            if name == "pennation_threshold":
                w.setRange(1.0, 180.0)
                w.setDecimals(1)
                w.setSuffix(" °")
                w.setValue(to_degrees(value))
            else:
                w.setDecimals(3)
                # Lengths in mm; the other real parameters are fractions.
                length = name in ("min_depth", "area_far_tolerance", "tendon_gap", "line_band_width", "harmonic_step")
                w.setRange(0.0, 1e6 if length else 1.0)
                w.setSingleStep(0.1 if length else 0.05)
                w.setValue(value)
            w.valueChanged.connect(self._edited)
        return w

    def _read(self) -> dict:
        out = {}
        for name, w in self.editors.items():
            if isinstance(w, QLineEdit):
                out[name] = _parse_gaps(w.text())
            elif isinstance(w, QComboBox):
                out[name] = w.currentText()
            elif isinstance(w, QCheckBox):
                out[name] = w.isChecked()
            elif isinstance(w, QSpinBox):
                out[name] = int(w.value())
            else:
                out[name] = to_radians(w.value()) if name == "pennation_threshold" else float(w.value())
        return out

    def _edited(self, *_):
        try:
            params = Parameters(**self._read())
        except ValueError as exc:
            self.error.setText(str(exc))
            return
        self.error.setText("")
        if params != self._params:
            self._params = params
            self.changed.emit(params)

    def parameters(self) -> Parameters:
        return self._params

    def set_parameters(self, params: Parameters) -> None:
        """Show the given parameters (emits ``changed`` once if they differ)."""
        for name, w in self.editors.items():
            w.blockSignals(True)
            value = getattr(params, name)
            if isinstance(w, QLineEdit):
                w.setText(_gaps_text(value))
            elif isinstance(w, QComboBox):
                w.setCurrentText(value)
            elif isinstance(w, QCheckBox):
                w.setChecked(value)
            elif isinstance(w, QSpinBox):
                w.setValue(int(value))
            else:
                w.setValue(to_degrees(value) if name == "pennation_threshold" else float(value))
            w.blockSignals(False)
        self._edited()

    def restore_defaults(self) -> None:
        self.set_parameters(Parameters())
