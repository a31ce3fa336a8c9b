"""The window's point editing: the guide and outline tools, Escape, deletes, and the guides' live checks."""

from __future__ import annotations

from PySide6.QtWidgets import QInputDialog

from musclegui.core.model import Side
from musclegui.logic.scene import BONE, MUSCLE, GuideItem, MeshItem, OutlineItem

from .panels.guides import resample_on_surface
from .tools.points import PointTool


class Editing:
    """Which item the point tools edit, and what the status bar says about it (``window.editing``)."""

    def __init__(self, window):
        self.w = window
        self.scene, self.session, self.viewer = window.scene, window.session, window.viewer
        #: The guides' problems found by the last :meth:`check_guides`.
        self.guide_problems = []
        self.guide_tool = PointTool(self.scene, window.undo_stack, self.viewer.pick_surface,
                                    self.viewer.world_to_display, ring=False, on_finished=self._tool_finished,
                                    on_miss=self._explain_miss)
        self.outline_tool = PointTool(self.scene, window.undo_stack, self.viewer.pick_surface,
                                      self.viewer.world_to_display, ring=True, on_finished=self._tool_finished,
                                      on_miss=self._explain_miss)
        self.scene.itemRemoved.connect(self._on_item_removed)

    @property
    def hint(self):
        return self.w.tool_label

    def current_tool(self):
        return self.viewer.tool if self.viewer.tool is not None and self.viewer.tool.active else None

    # ------------------------------------------------------------ start
    def new_guide(self) -> GuideItem | None:
        self.stop_tool()
        ok, item = self.w.attempt("No muscle", self.session.new_guide)
        if not ok:
            return None
        self.guide_tool.start(item, placing=True)
        self.viewer.set_tool(self.guide_tool, self.scene.muscle)
        self.w.point_table.show_item(item)
        self.hint.setText("Guide tool: click points on the muscle from START to END; "
                          "Enter or double-click finishes, Escape on no point removes the guide.")
        return item

    def _bone_for_outline(self, side: Side) -> MeshItem | None:
        """The surface to outline on: the bone (or the muscle) selected in the Data tree, or the only bone.

        The muscle itself takes an outline when it is selected, or when there
        is no bone: an aponeurosis on the muscle's surface, for the harmonic
        method. Asks when there are several bones and none is selected.
        """
        tree = self.w.data_tree
        selected = tree.scene_item(tree.currentItem())
        if isinstance(selected, MeshItem) and selected.kind in (BONE, MUSCLE):
            return selected
        if isinstance(selected, OutlineItem) and selected.bone is not None:
            return selected.bone
        bones = self.scene.bones
        if len(bones) <= 1:
            return bones[0] if bones else self.scene.muscle
        names = [f"{i}: {b.name}" for i, b in enumerate(bones)]
        choice, ok = QInputDialog.getItem(self.w, f"New {side.name} outline", "Outline on which bone?",
                                          names, 0, False)
        return bones[names.index(choice)] if ok else False

    def new_outline(self, bone: MeshItem | None = None, side: Side = Side.START,
                    line: bool = False) -> OutlineItem | None:
        if bone is None:
            bone = self._bone_for_outline(side)
            if bone is False:
                return None  # the user cancelled the choice of bone
        self.stop_tool()
        ok, item = self.w.attempt("No bone", self.session.new_outline, bone, side, line)
        if not ok:
            return None
        self.outline_tool.start(item, placing=True)
        self.viewer.set_tool(self.outline_tool, bone)
        self.w.point_table.show_item(item)
        if line:
            self.hint.setText(f"Line attachment tool ({side.name}) on {bone.name}: click points along the "
                              "bony line; Enter or double-click finishes.")
        else:
            self.hint.setText(f"Outline tool ({side.name}) on {bone.name}: click a ring of points; "
                              "Enter, double-click or a click on the first point closes it.")
        return item

    def edit_points(self, item, placing: bool = False) -> None:
        """Make an existing guide or outline the target of the point tool (drag/insert/delete)."""
        if isinstance(item, GuideItem) and self.scene.muscle is not None:
            tool, surface = self.guide_tool, self.scene.muscle
        elif isinstance(item, OutlineItem) and item.bone is not None:
            tool, surface = self.outline_tool, item.bone
        else:
            return
        if tool.item is not item:
            self.stop_tool()
        tool.start(item, placing=placing)
        self.viewer.set_tool(tool, surface)
        self.w.point_table.show_item(item)
        self.hint.setText(f"Editing {item.name}: drag points, Ctrl+click inserts, right-click or Delete removes.")

    def tree_selected(self, item) -> None:
        if isinstance(item, (GuideItem, OutlineItem)):
            self.w.point_table.show_item(item)
            tool = self.current_tool()
            if tool is not None and tool.placing:
                return
            self.edit_points(item)

    # ------------------------------------------------------------- stop
    def finish_tool(self) -> None:
        tool = self.current_tool()
        if tool is not None:
            tool.finish()

    def escape(self) -> None:
        """Escape, wherever the focus is: stop placing points, else clear a fibre highlight, else leave editing."""
        tool = self.current_tool()
        if tool is not None and tool.placing:
            tool.key("escape")
            self.viewer.sync_selection()
        elif self.viewer.clear_highlight():
            return
        elif tool is not None:
            name = tool.item.name if tool.item is not None else "the item"
            self.stop_tool()
            self.w.statusBar().showMessage(f"Left editing {name}: a click on a fibre shows its values.", 5000)

    def stop_tool(self) -> None:
        for tool in (self.guide_tool, self.outline_tool):
            if tool.item is not None:
                tool.stop()
        self.viewer.set_tool(None, None)
        self.hint.setText("")

    def _stop_tools_on(self, test) -> None:
        for tool in (self.guide_tool, self.outline_tool):
            if tool.item is not None and test(tool.item):
                tool.stop()
                self.viewer.set_tool(None, None)

    def _tool_finished(self, item) -> None:
        if item in self.scene and len(item.points):
            self.hint.setText(f"{item.name} finished. Drag points to edit, Ctrl+click inserts, "
                              "right-click or Delete removes.")
        self.session.finished_placing(item)

    def _explain_miss(self, tool, x, y) -> None:
        """A click placed nothing: find out what it hit instead and say so in the status bar."""
        target = self.viewer.tool_surface
        item = tool.item
        what = "guide points go on the muscle" if isinstance(item, GuideItem) else \
            f"{item.name}'s points go on {target.name if target is not None else 'its bone'}"
        if target is not None and not target.visible:
            self.session.report_miss(f"Nothing placed: {target.name} is hidden; show it to place points.")
            return
        hit = next((other for other in self.scene.items
                    if isinstance(other, MeshItem) and other is not target and other.visible
                    and self.viewer.pick_surface(x, y, items=[other]) is not None), None)
        if hit is None:
            self.session.report_miss(f"Nothing placed: the click hit the background; {what}.")
        else:
            kind = "the muscle" if hit.kind == MUSCLE else f"the bone {hit.name}"
            self.session.report_miss(f"Nothing placed: the click hit {kind}; {what}"
                                     + (" (hide the muscle to reach the bone)." if hit.kind == MUSCLE else "."))

    def _on_item_removed(self, item) -> None:
        if self.viewer.tool is not None and self.viewer.tool.item is item:
            self.viewer.tool.stop()
            self.viewer.set_tool(None, None)
        if self.w.point_table.item is item:
            self.w.point_table.show_item(None)

    # ------------------------------------------------------------ edits
    def delete_item(self, item) -> None:
        self._stop_tools_on(lambda edited: edited is item)
        self.session.delete(item)

    def folder_action(self, kind: str, action: str) -> None:
        """A Data-tree folder's menu: ``show``, ``hide`` or ``delete`` every item in it (one undo step)."""
        if action == "delete":
            self._stop_tools_on(lambda edited: edited.kind == kind)
            n = self.session.delete_all(kind)
        else:
            n = self.session.set_visible_all(kind, action == "show")
        self.w.statusBar().showMessage(f"{action.capitalize()}: {n} item{'s' if n != 1 else ''}.", 5000)

    def resample_guides(self, count: int) -> None:
        muscle = self.scene.muscle.mesh if self.scene.muscle is not None else None
        guides = [g for g in self.scene.guides if len(g.points) >= 2]
        if not guides:
            return
        self.session.set_many_points({g: resample_on_surface(g.points, count, muscle) for g in guides},
                                     f"Resample guide fibres to {count} points")
        self.w.log(f"Resampled {len(guides)} guide fibres to {count} points each.")

    def suggest_guides(self, count: int | None = None) -> bool:
        """Replace the guides with ``count`` (default: the toolbar's spin box) suggested ones, one undo step.

        Runs as one of the window's jobs, in the engine process (it waits while a
        decomposition runs). Errors are one line in the status bar and the log, never a dialog.
        """
        self.stop_tool()
        # Cuts still queued deliver their areas first, so the suggestion sees them (as a run does).
        self.w.jobs.wait()
        return self.session.suggest_guides(self.w.suggest_count.value() if count is None else int(count))

    # ----------------------------------------------------------- checks
    def check_guides(self):
        """Recompute the guides' live problems (:meth:`Session.check_guides`) and mark them in the view."""
        probs, marks, entries = self.session.check_guides()
        self.viewer.show_problems(marks)
        self.w.log_panel.set_warnings("guides", entries)
        self.guide_problems = probs
        return probs
