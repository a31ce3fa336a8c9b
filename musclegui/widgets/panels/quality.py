"""The Quality panel: the figures a user checks before trusting a result (``Decomposition.quality``)."""

from __future__ import annotations

import math

from PySide6.QtCore import Qt
from PySide6.QtGui import QBrush, QColor
from PySide6.QtWidgets import QAbstractItemView, QHeaderView, QLabel, QTableWidget, QTableWidgetItem, QVBoxLayout, \
    QWidget

#: The view's colour for what cannot be trusted (fibres outside, areas far): the same for a figure here.
FLAG_COLOUR = "#ff00ff"
#: Below this share of ends inside their own ring (per side) or of fibre points inside the muscle,
#: the figure is flagged: issue 7's acceptance level for the samples.
SHARE_FLAG = 0.99

#: Figure-value pairs side by side in a row: the log dock is short.
PAIRS_PER_ROW = 2


def _share(value) -> str:
    return "–" if value is None or not math.isfinite(value) else f"{100 * value:.1f} %"


def _length(value, unit: str) -> str:
    return "–" if value is None or not math.isfinite(value) else f"{value:.3g} {unit}"


def quality_rows(quality, unit: str = "mm") -> list[tuple[str, str, bool, str]]:
    """(figure, value, flagged, explanation) of each row the panel shows.

    Parameters
    ----------
    quality : musclegui.core.quality.Quality
    unit : str
        The muscle's length unit ("mm", or "m" for a muscle in metres).

    Returns
    -------
    list of (str, str, bool, str)
        The figure's name, its value as shown, whether it falls short (a share under
        :data:`SHARE_FLAG`, any crossing pair or bend over the threshold), and its tooltip.
    """
    q = quality
    rows = [
        ("Fibre points inside the muscle", f"{_share(q.inside_fraction)} of {q.points_checked}",
         math.isfinite(q.inside_fraction) and q.inside_fraction < SHARE_FLAG,
         "Share of the points looked at (vertices and segment middles, over each fibre's inner 90 %) that lie "
         "inside the muscle or within 0.5 mm of its surface"),
    ]
    for side in ("START", "END"):
        share = q.ends_in_ring.get(side)
        rows.append((f"{side} ends inside their outline", _share(share) if share is not None else "– (no outline)",
                     share is not None and share < SHARE_FLAG,
                     f"Share of the fibres' {side} ends that lie inside the outline of their own area"))
    rows += [
        ("Spacing in the belly (least / median)",
         f"{_length(q.spacing_min, unit)} / {_length(q.spacing_median, unit)}", False,
         "Distance from each fibre's midpoint to the nearest other fibre's"),
        ("Crossing pairs of neighbours", str(q.crossing_pairs), q.crossing_pairs > 0,
         "Fibres next to each other in the volume's grid that pass through each other"),
        ("Coverage (95 % of the volume within)", _length(q.coverage_p95, unit), False,
         "95th percentile of the distance from points spread through the muscle to the nearest fibre"),
        ("Fibre length (least / median / most)",
         f"{_length(q.length_min, unit)} / {_length(q.length_median, unit)} / {_length(q.length_max, unit)}", False,
         "Lengths of the fibres, their runs to the bones included"),
        ("Largest bend at an attachment", "–" if not math.isfinite(q.bend_max) else f"{q.bend_max:.1f}°", False,
         "Largest angle between a fibre's last segment and its run to the bone"),
        ("Fibres over the bend threshold", str(q.bends_over_threshold), q.bends_over_threshold > 0,
         "Fibres whose bend at either end is over the bend threshold after shortening"),
        ("Largest turn inside a fibre", "–" if not math.isfinite(q.inner_bend_max) else f"{q.inner_bend_max:.1f}°",
         False, "Largest angle between two consecutive segments inside a fibre"),
        ("Turn, 95th percentile", "–" if not math.isfinite(q.turn_p95) else f"{q.turn_p95:.1f}°", False,
         "95th percentile of the turn between successive segments of every fibre resampled to 20 equal segments"),
        ("Fascicle points inside the muscle",
         f"{_share(q.fascicle_inside_fraction)} ({q.tendon_fibres} with a tendon run)",
         math.isfinite(q.fascicle_inside_fraction) and q.fascicle_inside_fraction < SHARE_FLAG,
         "Share of the points on the fascicles (every point but the tendon runs, which leave the muscle where it "
         "ends and run straight to the bone) that lie inside the muscle or within 0.5 mm of its surface"),
    ]
    for label, entry in sorted(q.area_fibres.items()):
        asked = entry.get("asked")
        off = asked is not None and abs(entry["share"] - asked) > 0.03
        rows.append((f"Fibres on {label}",
                     f"{entry['fibres']} ({_share(entry['share'])}"
                     + (f", asked {_share(asked)})" if asked is not None else ")"), off,
                     f"Fibres attached to {label} and their share of the side; the share asked for is the area's "
                     "share of its side's surface, or the one set in case.json (none where the side is matched "
                     "freely, e.g. split into heads)"))
    return rows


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
