"""The actors of the guides and outlines: lines, point handles, arrows, index labels and problem marks.

A guide is drawn as a tube, a handle per point, a white start marker, a
cone on each segment pointing from START to END and a billboard label with
its index; an outline as its ring (or line), handles and its cut-out area.
:class:`GuideActors` builds them on its :class:`~.actors.ActorBuilder`, and
moves a dragged guide's actors in place rather than building them again.
"""

from __future__ import annotations

import numpy as np
import pyvista as pv

from musclegui.logic.scene import GuideItem, OutlineItem
from . import vtk_classes as vtk
from .declutter import CANDIDATES as LABEL_OFFSETS
from .shapes import HANDLE_SIZE, lighter, polyline


class GuideActors:
    """Builds the guides' and outlines' actors into the builder's ``actors``, and marks the guides' problems.

    Parameters
    ----------
    builder : ActorBuilder
        Whose plotter, scene and actor table the actors go into.
    """

    def __init__(self, builder):
        self.builder, self.scene = builder, builder.scene
        #: uid -> point indices with a problem (None marks the whole guide); see set_problems.
        self.problems: dict[int, list[int | None]] = {}
        self._looks: dict[int, tuple] = {}   # a guide's look when its actors were built (_move)
        self._cone = None                    # (scene size, corners, faces, index mask) of a guide's arrow

    def forget(self, uid: int) -> None:
        """Drop what was kept of an item whose actors all went (:meth:`ActorBuilder.remove`)."""
        self._looks.pop(uid, None)

    # ---------------------------------------------------------- guides
    def build_guide(self, item: GuideItem) -> None:
        """Build a guide's actors, or move them to its points when nothing else changed (:meth:`_move`)."""
        if self._move(item):
            return
        self.builder.remove(item.uid)
        pts = item.points
        if not len(pts):
            return
        size = self.builder.scene_size()
        editing = self.builder.edited_item is item
        self.builder.add(item, "line", polyline(pts), color=item.colour, line_width=7 if editing else 4,
                         render_lines_as_tubes=True, pickable=False, opacity=item.opacity)
        self._handles(item, pts)
        # The start is marked white so that the direction reads at a glance,
        # and cones on each segment point from START to END.
        self.builder.add(item, "start", pv.PolyData(pts[:1]), color="white", point_size=HANDLE_SIZE + 5,
                         render_points_as_spheres=True, pickable=False)
        if len(pts) >= 2:
            self.builder.add(item, "arrows", self._arrows(pts, size), color=item.colour, pickable=False)
        self._build_label(item, pts, size)
        self._build_problem_markers(item)
        self._looks[item.uid] = self._look(item, size)

    def _look(self, item: GuideItem, size: float) -> tuple:
        """Everything a guide's actors show except where its points are (see :meth:`_move`)."""
        visible = getattr(item, "point_visible", None)
        return (len(item.points), self.builder.edited_item is item, bool(item.visible), tuple(item.colour),
                float(item.opacity), None if visible is None else tuple(bool(v) for v in visible),
                self.scene.index_in_kind(item) if item in self.scene else 0, size)

    def _move(self, item: GuideItem) -> bool:
        """Move a guide's actors to its points and the scene's size in place; False when they must be built anew.

        A dragged point changes only coordinates, and a new scene size (a bone
        came) only the arrows' and the label's size: new data for the same
        actors costs a fraction of building them (five add_mesh calls), and a
        drag does it at every move and once more on release.
        """
        acts = self.builder.actors.get(item.uid)
        look = self._looks.get(item.uid)
        if not acts or "line" not in acts or len(item.points) < 2 or look is None:
            return False
        pts, size = item.points, self.builder.scene_size()
        new_look = self._look(item, size)
        if look[:-1] != new_look[:-1]:   # a look ends with the size it was built for
            return False
        self._looks[item.uid] = new_look
        self.builder.set_input(acts["line"], polyline(pts))
        if "points" in acts:
            self.builder.set_input(acts["points"], pv.PolyData(self._handle_points(item, pts)))
        self.builder.set_input(acts["start"], pv.PolyData(pts[:1]))
        self.builder.set_input(acts["arrows"], self._arrows(pts, size))
        acts["labels"].SetPosition(*self._label_anchor(pts, size))
        self._build_problem_markers(item)
        return True

    def resize(self) -> None:
        """Give the guides built for another scene size the new one (a mesh came or went).

        A guide's arrows are sized by the whole scene: a case opens with its
        muscle, then its guides, then its bones, so the guides were built for
        the muscle alone and grew at their first edit.
        """
        size = self.builder.scene_size()
        for g in self.scene.guides:
            look = self._looks.get(g.uid)
            if look is not None and look[-1] != size and not self._move(g):
                self.build_guide(g)

    def _arrows(self, pts: np.ndarray, size: float) -> pv.PolyData:
        """Cones on each segment pointing from START to END.

        One cone, made once per scene size, turned onto every segment in
        NumPy: pyvista's glyph filter was slower per guide, and a dragged
        guide's arrows are made at every move and once more on release.
        """
        if self._cone is None or self._cone[0] != size:
            cone = pv.Cone(radius=size * 0.008, height=size * 0.024, resolution=12)   # along +x
            faces = np.asarray(cone.faces)
            index = np.ones(len(faces), bool)
            at = 0
            while at < len(faces):      # each face is its corner count, then the corners
                index[at] = False
                at += faces[at] + 1
            self._cone = (size, np.asarray(cone.points, float), faces, index)
        _, corners, faces, index = self._cone
        d = pts[1:] - pts[:-1]
        length = np.linalg.norm(d, axis=1)
        u = np.where(length[:, None] > 0, d / np.maximum(length, 1e-300)[:, None], [1.0, 0.0, 0.0])
        # The half turn about the bisector of +x and u takes +x onto u: R = 2 b b^T - I.
        b = u + [1.0, 0.0, 0.0]
        norm = np.linalg.norm(b, axis=1)
        back = norm < 1e-9               # u is -x: half a turn about z instead
        b = np.where(back[:, None], [0.0, 0.0, 1.0], b / np.maximum(norm, 1e-300)[:, None])
        rot = 2.0 * b[:, :, None] * b[:, None, :] - np.eye(3)
        placed = np.einsum("tj,nij->nti", corners, rot) + (0.5 * (pts[1:] + pts[:-1]))[:, None, :]
        n = len(d)
        shift = np.repeat(np.arange(n) * len(corners), len(faces)) * np.tile(index, n)
        return pv.PolyData(placed.reshape(-1, 3), np.tile(faces, n) + shift)

    @staticmethod
    def _label_anchor(pts: np.ndarray, size: float) -> np.ndarray:
        """Just before the guide's start, off its line."""
        anchor = pts[0]
        if len(pts) >= 2:
            back = pts[0] - pts[1]
            norm = np.linalg.norm(back)
            if norm > 0:
                anchor = pts[0] + back / norm * size * 0.02
        return anchor

    def _build_label(self, item: GuideItem, pts: np.ndarray, size: float) -> None:
        """The guide's index next to its start, depth-tested so that bones hide it.

        A billboard text is a quad placed at a 3D point: it stays on its guide
        when the camera turns (2D point labels were placed in screen space and
        drawn over everything).
        """
        index = self.scene.index_in_kind(item) if item in self.scene else 0
        anchor = self._label_anchor(pts, size)
        text = vtk.vtkBillboardTextActor3D()
        text.SetInput(str(index))
        text.SetPosition(*anchor)
        tp = text.GetTextProperty()
        tp.SetFontSize(18)
        tp.SetColor(1, 1, 1)
        tp.SetBold(True)
        tp.SetBackgroundColor(*np.asarray(item.colour, float)[:3] * 0.7)
        tp.SetBackgroundOpacity(1.0)
        tp.SetJustificationToCentered()
        tp.SetVerticalJustificationToCentered()
        # Above the start marker, which would cover it; the viewer moves labels that would overlap
        # (guides starting close together) before each frame (declutter.place_labels).
        text.SetDisplayOffset(*(int(v) for v in LABEL_OFFSETS[0]))
        text.SetPickable(False)
        text.SetVisibility(bool(item.visible))
        self.builder.plotter.add_actor(text, name=f"{item.uid}:labels", reset_camera=False, pickable=False,
                                       render=False)
        self.builder.actors.setdefault(item.uid, {})["labels"] = text

    def labels(self) -> list:
        """The visible guides' index label actors with each guide's second point, in guide order."""
        out = []
        for g in self.scene.guides:
            text = self.builder.actors.get(g.uid, {}).get("labels")
            if text is not None and text.GetVisibility():
                pts = g.points
                out.append((text, pts[1] if len(pts) >= 2 else pts[0]))
        return out

    # ----------------------------------------------- handles, outlines
    @staticmethod
    def _handle_points(item, pts) -> np.ndarray:
        """The points that get a handle: those hidden in the point table get none."""
        visible = getattr(item, "point_visible", None)
        if visible is not None and len(visible) == len(pts):
            return np.asarray(pts)[visible]
        return np.asarray(pts)

    def _handles(self, item, pts, size=HANDLE_SIZE) -> None:
        # Lighter and larger than the line, so a handle reads as something to grab.
        pts = self._handle_points(item, pts)
        if not len(pts):
            return
        self.builder.add(item, "points", pv.PolyData(pts), color=lighter(item.colour), point_size=size,
                         render_points_as_spheres=True, pickable=False, opacity=item.opacity)

    def build_outline(self, item: OutlineItem) -> None:
        """Build an outline's ring (or line) with its handles, and its area."""
        self.builder.remove(item.uid)
        pts = item.points
        if len(pts):
            self.builder.add(item, "line", polyline(pts, closed=item.closed and not item.line), color=item.colour,
                             line_width=7 if self.builder.edited_item is item else 4, render_lines_as_tubes=True,
                             pickable=False)
            # Rings read from files can have dozens of points; smaller handles keep the area visible.
            self._handles(item, pts, HANDLE_SIZE if len(pts) <= 16 else HANDLE_SIZE - 4)
        if item.area is not None and item.area.n_points:
            # Lifted a hair towards the viewer in depth so it does not z-fight with the bone.
            self.builder.add(item, "area", item.area, color=item.colour, opacity=0.85 * item.opacity, pickable=False,
                             show_edges=item.fallback, edge_color="red" if item.fallback else None)
            actor = self.builder.actors[item.uid]["area"]
            mapper = actor.GetMapper()
            mapper.SetResolveCoincidentTopologyToPolygonOffset()
            mapper.SetRelativeCoincidentTopologyPolygonOffsetParameters(-2, -2)

    # -------------------------------------------------------- problems
    def set_problems(self, problems: dict[int, list[int | None]]) -> None:
        """Mark guides with problems: uid -> point indices (None marks the whole guide)."""
        old = set(self.problems) | set(problems)
        self.problems = problems
        for uid in old:
            item = self.scene.by_uid(uid)
            if isinstance(item, GuideItem):
                self._build_problem_markers(item)

    def _build_problem_markers(self, item: GuideItem) -> None:
        self.builder.remove(item.uid, only=("problems", "problem_line"))
        marks = self.problems.get(item.uid)
        if not marks or not len(item.points):
            return
        idx = sorted({i for i in marks if i is not None and i < len(item.points)})
        if idx:
            self.builder.add(item, "problems", pv.PolyData(item.points[idx]), color="red",
                             point_size=HANDLE_SIZE + 9, render_points_as_spheres=True, pickable=False, opacity=0.6)
        if None in marks and len(item.points) >= 2:
            self.builder.add(item, "problem_line", polyline(item.points), color="red", line_width=9,
                             render_lines_as_tubes=True, pickable=False, opacity=0.45)
