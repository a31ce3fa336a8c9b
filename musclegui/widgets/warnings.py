"""What a clicked warning, split or fibre is about: looked at in the view, highlighted, selected, explained."""

from __future__ import annotations

import numpy as np

from musclegui.logic.scene import RESULT

from .panels.splits import SplitsPanel


class Warnings:
    """The window's reactions to the Warnings list, the Splits tab and a picked fibre (``window.warnings``)."""

    def __init__(self, window):
        self.w = window
        self.scene, self.viewer = window.scene, window.viewer
        log_panel = window.log_panel
        # A tab beside Log and Warnings: the splits are read with the log that counts them.
        self.splits = SplitsPanel()
        log_panel.addTab(self.splits, "Splits")
        self.splits.splitActivated.connect(self.focus_split)
        log_panel.warningActivated.connect(self.focus_warning)
        log_panel.warningActivated.connect(self.highlight_warning)
        self.viewer.fibrePicked.connect(self.fibre_picked)
        self.scene.itemAdded.connect(self._result_changed)
        self.scene.itemRemoved.connect(self._result_removed)

    def _result_changed(self, item) -> None:
        if item.kind == RESULT:
            self.splits.set_result(item.decomposition)
            count = len(item.decomposition.splits) if item.decomposition is not None else 0
            self.w.log_panel.set_count(self.splits, "Splits", count)

    def _result_removed(self, item) -> None:
        if item.kind == RESULT and self.scene.result is None:
            self.splits.set_result(None)
            self.w.log_panel.set_count(self.splits, "Splits", 0)

    def fibre_picked(self, i: int) -> None:
        res = self.scene.result
        if res is None or not (0 <= i < res.decomposition.n_fibres):
            return
        text = self.w.inspect.show_fibre(res.decomposition, i)
        self.w.inspect_dock.raise_()
        # One short line: the whole text ran under the coordinates and progress bar (the values are in Inspect).
        head, first = (text.replace("<b>", "").replace("</b>", "").split("<br>") + [""])[:2]
        self.w.statusBar().showMessage(f"{head}: {first} (values in Inspect)", 15000)

    def focus_warning(self, payload) -> None:
        """Turn the camera to what a warning is about."""
        if payload is None:
            return
        kind = payload[0]
        res = self.scene.result.decomposition if self.scene.result is not None else None
        if kind == "guide":
            item = self.scene.by_uid(payload[1])
            if item is not None and len(item.points):
                idx = payload[2]
                self.viewer.focus_points(item.points if not idx else item.points[list(idx)])
        elif kind == "fibre" and res is not None:
            self.viewer.focus_points(res.fibres[payload[1]])
            self.fibre_picked(payload[1])
        elif kind == "notice" and res is not None:
            n = payload[1]
            if n.fibres:
                self.viewer.focus_points(np.concatenate([res.fibres[i] for i in n.fibres if i < res.n_fibres]))
            elif n.slice is not None and np.asarray(res.top_grid).ndim == 3 and n.slice < res.top_grid.shape[1]:
                self.viewer.focus_points(res.top_grid[:, n.slice])
            elif n.area is not None and n.area < len(res.area_meshes):
                self.viewer.focus_points(res.area_meshes[n.area].points)
            elif n.guide is not None and n.guide < len(self.scene.guides):
                self.viewer.focus_points(self.scene.guides[n.guide].points)

    def highlight_warning(self, payload) -> None:
        """Show what a clicked warning is about: its fibres highlighted and the others faded, or its guide selected."""
        if not payload:
            return
        kind = payload[0]
        if kind == "fibre":
            self.viewer.highlight_fibres([int(payload[1])], isolate=True)
        elif kind == "notice":
            fibres = [int(i) for i in getattr(payload[1], "fibres", ()) or ()]
            if fibres:
                self.viewer.highlight_fibres(fibres, isolate=True)
        elif kind == "guide":
            item = self.scene.by_uid(payload[1])
            if item is not None:
                self.select_item(item)

    def select_item(self, item) -> None:
        """Select an item in the Data tree and the guide list (which starts editing it, as a click there does)."""
        row = self.w.data_tree.row_for(item)
        if row is not None:
            self.w.data_tree.setCurrentItem(row)
        self.w.guide_list.select(item)

    def focus_split(self, i: int) -> None:
        """Look at split ``i`` of the current result and mark it."""
        res = self.scene.result
        dec = res.decomposition if res is not None else None
        if dec is None or not (0 <= i < len(dec.splits)):
            return
        s = dec.splits[i]
        a, b = np.asarray(s.edge_a, float), np.asarray(s.edge_b, float)
        pts = [p for p in (a, b) if np.isfinite(p).all()]
        grid = np.asarray(dec.top_grid)
        if grid.ndim == 3 and 0 <= s.slice < grid.shape[1]:
            pts.extend(grid[:, s.slice])
        self.viewer.mark_split(a, b)
        if pts:
            self.viewer.focus_points(np.asarray(pts))
        self.w.statusBar().showMessage(
            f"Split {i}: slice {s.slice}, between guides {s.gap} and {s.gap + 1}, "
            f"t_a {s.t_a:.3f}, t_b {s.t_b:.3f}", 10000)
