"""Building the 3D view's actors from scene items: meshes, guides, outlines, the result and overlays.

Nothing here reads mouse or keys (that is :mod:`.interaction`); the builder
turns the scene's state plus a few display choices (:class:`ResultOptions`,
the highlighted fibres, the edited point) into VTK actors on one plotter.
"""

from __future__ import annotations

import numpy as np
import pyvista as pv
from . import vtk_classes as vtk

from musclegui.core.angles import to_degrees
from musclegui.core.model import GROUPS

from musclegui.logic.scene import RESULT, GuideItem, MeshItem, OutlineItem, ResultItem
from .declutter import CANDIDATES as LABEL_OFFSETS
from .labels import AREA_ARRAY_SIDE, area_label
from .legend import ColourBar, LegendContent, SwatchLegend, colour_bar_content

#: What the fibres can be coloured by: label -> (cell array, legend title, categorical).
COLOUR_BY = {
    "Layer": ("layer", "Layer", True),
    "Group": ("group", "Group", True),
    "Bend angle": ("bend", "Bend (°)", False),
    "Start area": ("start_area", "Start area", True),
    "End area": ("end_area", "End area", True),
    # The architecture figures (core.architecture): how pennate, how long the fascicles are.
    "Pennation": ("pennation", "Pennation (°)", False),
    "Fascicle length": ("fascicle_length", "Fascicle length", False),
}

def architecture_values(dec, name: str) -> np.ndarray:
    """Per-fibre ``pennation`` (degrees) or ``fascicle_length`` of a result; NaN where there is no line of action."""
    from musclegui.core.analysis.architecture import architecture

    if dec.checked_case is None:
        return np.full(len(dec.fibres), np.nan)  # no areas to take a line of action from
    try:
        arch = architecture(dec, dec.checked_case)
    except (ValueError, IndexError):
        return np.full(len(dec.fibres), np.nan)
    return np.asarray(arch.pennation if name == "pennation" else arch.fascicle_length, float)


#: Overlay colours (RGB hex). Yellow for what the user points at, red for problems.
HOVER_COLOUR = "#ffffff"
SELECTED_COLOUR = "#ffd400"
PREVIEW_COLOUR = "#ffffff"
HIGHLIGHT_COLOUR = "#ffe600"
EXCEEDING_COLOUR = "#ff2060"
OUTSIDE_COLOUR = "#ff00ff"
AREA_FAR_COLOUR = "#ff00ff"
#: Opacity of the other fibres while some are isolated (a warning's fibre).
ISOLATE_OPACITY = 0.08
#: Size (pixels) of point handles; overlays are drawn larger around them.
HANDLE_SIZE = 13.0


def polyline(points: np.ndarray, closed: bool = False) -> pv.PolyData:
    pts = np.asarray(points, float)
    n = len(pts)
    if n == 0:
        return pv.PolyData()
    if n == 1:
        return pv.PolyData(pts)
    ids = list(range(n)) + ([0] if closed and n > 2 else [])
    return pv.PolyData(pts, lines=np.array([len(ids)] + ids))


def segments(a: np.ndarray, b: np.ndarray) -> pv.PolyData:
    """Line segments a[i] -> b[i]."""
    n = len(a)
    if n == 0:
        return pv.PolyData()
    pts = np.empty((2 * n, 3))
    pts[0::2], pts[1::2] = a, b
    lines = np.column_stack([np.full(n, 2), np.arange(0, 2 * n, 2), np.arange(1, 2 * n, 2)]).ravel()
    return pv.PolyData(pts, lines=lines)


def many_polylines(lines: list[np.ndarray]) -> pv.PolyData:
    lines = [np.asarray(l, float) for l in lines if len(l) >= 2]
    if not lines:
        return pv.PolyData()
    sizes = np.fromiter((len(l) for l in lines), dtype=np.int64, count=len(lines))
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    cells = np.empty(sizes.sum() + len(sizes), dtype=np.int64)
    heads = starts + np.arange(len(sizes))
    cells[heads] = sizes
    mask = np.ones(len(cells), bool)
    mask[heads] = False
    cells[mask] = np.arange(sizes.sum())
    return pv.PolyData(np.concatenate(lines), lines=cells)


def lighter(colour, amount: float = 0.55) -> tuple:
    """``colour`` mixed with white: handles read as distinct from their line."""
    c = np.asarray(colour, float)[:3]
    return tuple(c + (1.0 - c) * amount)


class ResultOptions:
    """How the decomposition is shown (set by the inspection panel)."""

    def __init__(self):
        self.colour_by = "Layer"
        self.layers: set | None = None      # visible layer indices of inner fibres; None = all
        self.show_top = self.show_bottom = self.show_sides = True
        self.show_top_grid = False
        self.show_normals = False
        self.show_attachment_points = False
        self.show_splits = True
        self.highlight_exceeding = True
        self.line_width = 2.0


def visible_fibres(dec, o: ResultOptions) -> np.ndarray:
    """Indices of the fibres the layer/group switches of ``o`` let through."""
    group = np.asarray(dec.group)
    layer = np.asarray(dec.layer)
    keep = np.zeros(len(group), bool)
    keep |= (group == GROUPS.index("top")) & o.show_top
    keep |= (group == GROUPS.index("bottom")) & o.show_bottom
    keep |= np.isin(group, [GROUPS.index("left"), GROUPS.index("right")]) & o.show_sides
    inner = group == GROUPS.index("inner")
    if o.layers is None:
        keep |= inner
    else:
        keep |= inner & np.isin(layer, sorted(o.layers))
    return np.flatnonzero(keep)


def notice_fibres(dec, code: str) -> np.ndarray:
    """Fibre indices named by the result's notices with ``code`` (e.g. ``"fibres-outside"``)."""
    ids = [i for n in dec.notices if n.code == code for i in n.fibres if 0 <= i < dec.n_fibres]
    return np.unique(np.asarray(ids, dtype=int))


def notice_areas(dec, code: str) -> list[int]:
    """Area indices (into the case's areas) named by the result's notices with ``code``."""
    return sorted({n.area for n in dec.notices if n.code == code and n.area is not None
                   and 0 <= n.area < len(dec.area_meshes)})


def category_legend(array: str, values: np.ndarray) -> tuple[list[int], list[str]]:
    """The categories present in a categorical cell array and their labels."""
    cats = sorted(set(np.asarray(values, int).tolist()))
    side = AREA_ARRAY_SIDE.get(array)
    if array == "group":
        names = [GROUPS[v] if 0 <= v < len(GROUPS) else str(v) for v in cats]
    elif side is not None:
        names = [area_label(side, v) for v in cats]
    else:
        names = [f"{v}" for v in cats]
    return cats, names


class ActorBuilder:
    """Owns every actor of one plotter and builds them from scene items.

    Parameters
    ----------
    plotter : pyvista.Plotter
    scene : Scene
    options : ResultOptions
    """

    def __init__(self, plotter, scene, options: ResultOptions):
        self.plotter, self.scene, self.options = plotter, scene, options
        self.actors: dict[int, dict[str, vtk.vtkProp]] = {}
        self.edited_item = None          # drawn thicker
        self.problems: dict[int, list[int | None]] = {}
        self.shown_fibres: pv.PolyData | None = None   # the fibre cells currently drawn
        self.highlighted = np.empty(0, int)            # fibres drawn highlighted
        self.isolated = False                          # the others dimmed
        #: The result's actors' styles (name -> style), and those of the result before, kept hidden
        #: in the renderer for the next result to reuse (name -> (style, actor); see _add_result).
        self._result_styles: dict[str, str] = {}
        self._spare: dict[str, tuple[str, vtk.vtkActor]] = {}
        self._legend: SwatchLegend | ColourBar | None = None   # the legend or colour bar shown
        #: The last legend and the last colour bar built (by class), shown again by an equal result.
        self._corner_kept: dict[type, SwatchLegend | ColourBar] = {}
        self._overlays: dict[str, vtk.vtkActor] = {}
        self._looks: dict[int, tuple] = {}   # a guide's look when its actors were built (_move_guide)
        self._cone = None                    # (scene size, corners, faces, index mask) of a guide's arrow
        #: A run's fibres built before its result reached the scene (build_ahead), as a result item
        #: of their own, and the options they were built with; None when there is none.
        self.ahead: ResultItem | None = None
        self._ahead_look = None
        self._ahead_marks = None   # the checks' marks drawn with it: those of the result it replaces

    # ------------------------------------------------------------- basics
    def scene_size(self) -> float:
        b = None
        for it in self.scene.items:
            if isinstance(it, MeshItem) and it.mesh is not None and it.mesh.n_points:
                bb = np.array(it.mesh.bounds).reshape(3, 2)
                b = bb if b is None else np.column_stack([np.minimum(b[:, 0], bb[:, 0]), np.maximum(b[:, 1], bb[:, 1])])
        if b is None:
            return 1.0
        return float(np.linalg.norm(b[:, 1] - b[:, 0])) or 1.0

    def set_input(self, actor, data) -> None:
        """Give ``actor``'s mapper new data, and its inner mapper too, so that no render frees the old.

        Why: pyvista's mappers are ``vtkDataSetMapper``s, whose inner polydata
        mapper takes a new input only inside the next render that draws the
        actor (and a hidden actor is not drawn). That render let the old input
        go in VTK's garbage collector, which holds a process-wide lock while it
        deletes; data made in Python (pyvista meshes, numpy-backed arrays) then
        calls back into Python and must take the GIL, which a worker thread may
        hold while it waits for that same lock to construct a VTK object. The
        window hung so (decisions 138, 150, 152). Handed to the inner mapper
        here, the old input goes now, on the GUI thread with the GIL held, and
        the render finds nothing to change.

        Parameters
        ----------
        actor : vtk.vtkActor
            An actor whose mapper pyvista made (or any ``vtkPolyDataMapper``).
        data : vtk.vtkPolyData
            The new input. Only polydata: any other data would go through the
            mapper's geometry filter, whose old input a render would free.
        """
        if not data.IsA("vtkPolyData"):
            raise TypeError(f"set_input takes polydata, not {data.GetClassName()}")
        mapper = actor.GetMapper()
        mapper.SetInputData(data)
        inner = mapper.GetPolyDataMapper() if hasattr(mapper, "GetPolyDataMapper") else None
        if inner is not None:   # None until the actor's first render, which makes it
            inner.SetInputConnection(mapper.GetInputConnection(0, 0))

    def remove(self, uid: int, only: tuple | None = None) -> None:
        actors = self.actors.get(uid, {})
        for name in list(actors):
            if only is None or name in only:
                self.plotter.remove_actor(actors.pop(name), render=False)
        if only is None:
            self.actors.pop(uid, None)
            self._looks.pop(uid, None)

    def _add(self, item, name: str, mesh, **kw) -> None:
        if mesh is None or mesh.n_points == 0:
            return
        kw.setdefault("reset_camera", False)
        actor = self.plotter.add_mesh(mesh, name=f"{item.uid}:{name}", render=False, **kw)
        actor.SetVisibility(bool(item.visible))
        self.actors.setdefault(item.uid, {})[name] = actor

    def restyle(self, item) -> None:
        if isinstance(item, ResultItem):
            for actor in self.actors.get(item.uid, {}).values():
                actor.SetVisibility(bool(item.visible))
                if hasattr(actor, "GetProperty") and getattr(item, "stale", False):
                    actor.GetProperty().SetOpacity(0.25)  # out-of-date fibres are drawn faded
            return
        for name, actor in self.actors.get(item.uid, {}).items():
            actor.SetVisibility(bool(item.visible))
            prop = actor.GetProperty() if hasattr(actor, "GetProperty") else None
            if prop is None or name in ("problems", "labels", "arrows", "start"):
                continue
            if name in ("mesh", "area", "line"):
                prop.SetColor(*item.colour)
                prop.SetOpacity(item.opacity)
            elif name == "points":
                prop.SetColor(*lighter(item.colour))
                prop.SetOpacity(item.opacity)

    def build(self, item) -> None:
        if isinstance(item, MeshItem):
            self.remove(item.uid)
            self._add(item, "mesh", item.mesh, color=item.colour, opacity=item.opacity, smooth_shading=True,
                      pickable=True, specular=0.2)
        elif isinstance(item, GuideItem):
            self._build_guide(item)
        elif isinstance(item, OutlineItem):
            self._build_outline(item)
        elif isinstance(item, ResultItem):
            self.build_result(item)

    # ------------------------------------------------------- guides, outlines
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
        self._add(item, "points", pv.PolyData(pts), color=lighter(item.colour), point_size=size,
                  render_points_as_spheres=True, pickable=False, opacity=item.opacity)

    def _guide_look(self, item: GuideItem, size: float) -> tuple:
        """Everything a guide's actors show except where its points are (see :meth:`_move_guide`)."""
        visible = getattr(item, "point_visible", None)
        return (len(item.points), self.edited_item is item, bool(item.visible), tuple(item.colour),
                float(item.opacity), None if visible is None else tuple(bool(v) for v in visible),
                self.scene.index_in_kind(item) if item in self.scene else 0, size)

    def resize_guides(self) -> None:
        """Build again the guides built for another scene size (a mesh came or went).

        A guide's arrows are sized by the whole scene: a case opens with its
        muscle, then its guides, then its bones, so the guides were built for
        the muscle alone and grew at their first edit.
        """
        size = self.scene_size()
        for g in self.scene.guides:
            look = self._looks.get(g.uid)
            if look is not None and look[-1] != size:   # a look ends with the size it was built for
                if not self._resize_guide(g, size):
                    self.build(g)

    def _resize_guide(self, item: GuideItem, size: float) -> bool:
        """Give a guide's arrows and label the new scene size in place; False when it must be built anew.

        Only the arrows and the label's offset depend on the size: new data for the arrows'
        actor instead of five actors built again, for every guide at each bone a case opens with.
        """
        acts = self.actors.get(item.uid)
        look = self._looks.get(item.uid)
        if not acts or "arrows" not in acts or "labels" not in acts or look is None \
                or look[:-1] != self._guide_look(item, size)[:-1]:
            return False
        pts = item.points
        self.set_input(acts["arrows"], self._guide_arrows(pts, size))
        acts["labels"].SetPosition(*self._label_anchor(pts, size))
        self._looks[item.uid] = self._guide_look(item, size)
        return True

    def _move_guide(self, item: GuideItem) -> bool:
        """Move a guide's actors to its new points in place; False when they must be built anew.

        A dragged point changes only coordinates: new data for the same
        actors costs ~1 ms, building them ~6 ms (five add_mesh calls), and a
        drag does it at every move and once more on release.
        """
        acts = self.actors.get(item.uid)
        if not acts or "line" not in acts or len(item.points) < 2:
            return False
        pts, size = item.points, self.scene_size()
        if self._looks.get(item.uid) != self._guide_look(item, size):
            return False
        self.set_input(acts["line"], polyline(pts))
        if "points" in acts:
            self.set_input(acts["points"], pv.PolyData(self._handle_points(item, pts)))
        self.set_input(acts["start"], pv.PolyData(pts[:1]))
        self.set_input(acts["arrows"], self._guide_arrows(pts, size))
        acts["labels"].SetPosition(*self._label_anchor(pts, size))
        self._build_problem_markers(item)
        return True

    def _guide_arrows(self, pts: np.ndarray, size: float) -> pv.PolyData:
        """Cones on each segment pointing from START to END.

        One cone, made once per scene size, turned onto every segment in
        NumPy: pyvista's glyph filter cost ~1.5 ms per guide, and a dragged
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

    def _build_guide(self, item: GuideItem) -> None:
        if self._move_guide(item):
            return
        self.remove(item.uid)
        pts = item.points
        if not len(pts):
            return
        size = self.scene_size()
        editing = self.edited_item is item
        self._add(item, "line", polyline(pts), color=item.colour, line_width=7 if editing else 4,
                  render_lines_as_tubes=True, pickable=False, opacity=item.opacity)
        self._handles(item, pts)
        # The start is marked white so that the direction reads at a glance,
        # and cones on each segment point from START to END.
        self._add(item, "start", pv.PolyData(pts[:1]), color="white", point_size=HANDLE_SIZE + 5,
                  render_points_as_spheres=True, pickable=False)
        if len(pts) >= 2:
            self._add(item, "arrows", self._guide_arrows(pts, size), color=item.colour, pickable=False)
        self._build_guide_label(item, pts, size)
        self._build_problem_markers(item)
        self._looks[item.uid] = self._guide_look(item, size)

    def _build_guide_label(self, item: GuideItem, pts: np.ndarray, size: float) -> None:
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
        self.plotter.add_actor(text, name=f"{item.uid}:labels", reset_camera=False, pickable=False, render=False)
        self.actors.setdefault(item.uid, {})["labels"] = text

    def guide_labels(self) -> list:
        """The visible guides' index label actors with each guide's second point, in guide order."""
        out = []
        for g in self.scene.guides:
            text = self.actors.get(g.uid, {}).get("labels")
            if text is not None and text.GetVisibility():
                pts = g.points
                out.append((text, pts[1] if len(pts) >= 2 else pts[0]))
        return out

    def _build_outline(self, item: OutlineItem) -> None:
        self.remove(item.uid)
        pts = item.points
        if len(pts):
            self._add(item, "line", polyline(pts, closed=item.closed and not item.line), color=item.colour,
                      line_width=7 if self.edited_item is item else 4, render_lines_as_tubes=True, pickable=False)
            # Rings read from files can have dozens of points; smaller handles keep the area visible.
            self._handles(item, pts, HANDLE_SIZE if len(pts) <= 16 else HANDLE_SIZE - 4)
        if item.area is not None and item.area.n_points:
            # Lifted a hair towards the viewer in depth so it does not z-fight with the bone.
            self._add(item, "area", item.area, color=item.colour, opacity=0.85 * item.opacity, pickable=False,
                      show_edges=item.fallback, edge_color="red" if item.fallback else None)
            actor = self.actors[item.uid]["area"]
            mapper = actor.GetMapper()
            mapper.SetResolveCoincidentTopologyToPolygonOffset()
            mapper.SetRelativeCoincidentTopologyPolygonOffsetParameters(-2, -2)

    # ------------------------------------------------------------ problems
    def set_problems(self, problems: dict[int, list[int | None]]) -> None:
        old = set(self.problems) | set(problems)
        self.problems = problems
        for uid in old:
            item = self.scene.by_uid(uid)
            if isinstance(item, GuideItem):
                self._build_problem_markers(item)

    def _build_problem_markers(self, item: GuideItem) -> None:
        self.remove(item.uid, only=("problems", "problem_line"))
        marks = self.problems.get(item.uid)
        if not marks or not len(item.points):
            return
        idx = sorted({i for i in marks if i is not None and i < len(item.points)})
        if idx:
            self._add(item, "problems", pv.PolyData(item.points[idx]), color="red",
                      point_size=HANDLE_SIZE + 9, render_points_as_spheres=True, pickable=False, opacity=0.6)
        if None in marks and len(item.points) >= 2:
            self._add(item, "problem_line", polyline(item.points), color="red", line_width=9,
                      render_lines_as_tubes=True, pickable=False, opacity=0.45)

    # ------------------------------------------------------ editing overlays
    def _overlay(self, name: str, colour: str, size: float, opacity: float) -> vtk.vtkActor:
        actor = self._overlays.get(name)
        if actor is None:
            mapper = vtk.vtkPolyDataMapper()
            actor = vtk.vtkActor()
            actor.SetMapper(mapper)
            prop = actor.GetProperty()
            prop.SetColor(*pv.Color(colour).float_rgb)
            prop.SetPointSize(size)
            prop.SetRenderPointsAsSpheres(True)
            prop.SetOpacity(opacity)
            prop.SetAmbient(0.6)   # reads as lit from every side: a marker, not geometry
            actor.SetPickable(False)
            actor.SetVisibility(False)
            self.plotter.add_actor(actor, name=f"overlay:{name}", reset_camera=False, pickable=False,
                                   render=False)
            self._overlays[name] = actor
        return actor

    def set_overlay(self, name: str, point) -> bool:
        """Show (or hide, ``point=None``) one editing marker; returns whether anything changed.

        ``name`` is ``"hover"`` (the point under the cursor), ``"selected"``
        (the point Delete acts on) or ``"preview"`` (where a click would place).
        """
        style = {"hover": (HOVER_COLOUR, HANDLE_SIZE + 9, 0.75), "selected": (SELECTED_COLOUR, HANDLE_SIZE + 7, 1.0),
                 "preview": (PREVIEW_COLOUR, HANDLE_SIZE - 2, 0.85)}[name]
        actor = self._overlay(name, *style)
        if point is None:
            changed = bool(actor.GetVisibility())
            actor.SetVisibility(False)
            return changed
        p = np.asarray(point, float).reshape(1, 3)
        old = actor.GetMapper().GetInput()
        if actor.GetVisibility() and old is not None and old.GetNumberOfPoints() == 1 and np.allclose(
                old.GetPoint(0), p[0]):
            return False
        self.set_input(actor, pv.PolyData(p))
        actor.SetVisibility(True)
        return True

    def set_split_mark(self, a, b) -> None:
        """Mark one split segment a-b (None hides the mark)."""
        actor = self._overlays.get("split")
        if actor is not None:
            self.plotter.remove_actor(actor, render=False)
            self._overlays.pop("split")
        if a is None or b is None or not (np.isfinite(a).all() and np.isfinite(b).all()):
            return
        actor = self.plotter.add_mesh(segments(np.asarray(a, float)[None], np.asarray(b, float)[None]),
                                      color=HIGHLIGHT_COLOUR, line_width=10, render_lines_as_tubes=True,
                                      pickable=False, reset_camera=False, render=False, name="overlay:split")
        self._overlays["split"] = actor

    def marks_fibres(self) -> bool:
        """Whether something drawn names the result's fibres or slices: a highlight or a split mark."""
        return len(self.highlighted) > 0 or "split" in self._overlays

    def overlay_point(self, name: str) -> np.ndarray | None:
        """Where an editing marker is shown, or None when hidden."""
        actor = self._overlays.get(name)
        if actor is None or not actor.GetVisibility():
            return None
        return np.array(actor.GetMapper().GetInput().GetPoint(0))

    # -------------------------------------------------------------- result
    def clear_legend(self) -> None:
        if self._legend is not None:
            self.plotter.renderer.RemoveViewProp(self._legend.actor)
            self._legend = None

    def _category_legend(self, title: str, cats, names, lut) -> None:
        """A swatch legend at a fixed place and size: labels never sit on the colours or move.

        The same legend as the last one (every live re-run) is shown again, not painted again.
        """
        colours = []
        for v in cats:
            rgb = [0.0, 0.0, 0.0]
            lut.GetColor(float(v), rgb)
            colours.append(tuple(rgb))
        self._show_corner(SwatchLegend, LegendContent(title, tuple(names), tuple(colours)))

    def _colour_bar(self, title: str, actor, clim: tuple[float, float]) -> None:
        """The bend colour bar over ``clim``, with its values beside the colours, where the legend goes."""
        lo, hi = clim
        self._show_corner(ColourBar, colour_bar_content(title, actor.GetMapper().GetLookupTable(), lo, hi))

    def _show_corner(self, kind: type, content) -> None:
        """Show a legend or colour bar of ``content``: the last one of its kind again if it shows the same."""
        kept = self._corner_kept.get(kind)
        if kept is None or kept.content != content:
            kept = self._corner_kept[kind] = kind(content)
        self._legend = kept
        self.plotter.renderer.AddViewProp(kept.actor)

    def retire_result(self, uid: int) -> None:
        """Hide a result's actors and keep them for the next result (:meth:`_add_result`).

        In live mode every run brings a new result, removed and added in one
        go. Taking actors out of the renderer and making new ones (mapper,
        lookup table, properties) was ~4 ms of each result's ~8 ms before its
        frame on two_head; handing the old actors the new data costs a
        fraction of that. What the next result does not reuse goes at
        :meth:`drop_spares`.
        """
        for name, actor in self.actors.pop(uid, {}).items():
            style = self._result_styles.pop(name, None)
            old = self._spare.pop(name, None)
            if old is not None:
                self.plotter.remove_actor(old[1], render=False)
            if style is None:
                self.plotter.remove_actor(actor, render=False)
            else:
                actor.SetVisibility(False)
                self._spare[name] = (style, actor)
        self._result_styles.clear()

    def drop_spares(self) -> None:
        """Take the kept actors of a replaced result that nothing reused out of the renderer."""
        for _, actor in self._spare.values():
            self.plotter.remove_actor(actor, render=False)
        self._spare.clear()

    def _add_result(self, item: ResultItem, name: str, mesh, **kw) -> vtk.vtkActor | None:
        """:meth:`_add` for a result's actor: the previous result's actor of that name and style takes the data."""
        if mesh is None or mesh.n_points == 0:
            return None
        # The colour range is not part of the style: bend colouring's range ends at the largest
        # bend, which changes with every live run, and a new actor costs ~4 ms more than a new range.
        style = repr(sorted((k, v) for k, v in kw.items() if k != "clim"))
        spare = self._spare.pop(name, None)
        if spare is not None and spare[0] == style:
            actor = spare[1]
            self.set_input(actor, mesh)
            if "clim" in kw:
                lo, hi = (float(v) for v in kw["clim"])
                actor.GetMapper().SetScalarRange(lo, hi)
                actor.GetMapper().GetLookupTable().SetRange(lo, hi)
            # What restyle() and the highlight change after a build, back to what the build gives.
            actor.GetProperty().SetOpacity(float(kw.get("opacity", 1.0)))
            actor.SetVisibility(bool(item.visible))
            self.actors.setdefault(item.uid, {})[name] = actor
        else:
            if spare is not None:
                self.plotter.remove_actor(spare[1], render=False)
            self._add(item, name, mesh, **kw)
            actor = self.actors[item.uid][name]
        self._result_styles[name] = style
        return actor

    def fibre_actor(self) -> vtk.vtkActor | None:
        """The actor of the result's fibres, or None."""
        item = self.scene.result
        return self.actors.get(item.uid, {}).get("fibres") if item is not None else None

    def _add_fibres(self, item: ResultItem, shown: pv.PolyData, array: str, kw: dict) -> vtk.vtkActor:
        """Show the fibres, reusing the previous result's actor when only the data changed.

        In live mode every run brings a new result; a new actor costs a new
        mapper, lookup table and (on software OpenGL) about 50 ms more per
        frame than handing the old actor the new lines. The mapper colours by
        the named cell array, not by whatever array the new data has active:
        that was what turned every fibre one colour on the second run.
        """
        shown.set_active_scalars(array, preference="cell")
        actor = self._add_result(item, "fibres", shown, **kw)
        mapper = actor.GetMapper()
        mapper.SetScalarModeToUseCellFieldData()
        mapper.SelectColorArray(array)
        mapper.ScalarVisibilityOn()
        return actor

    # ------------------------------------------------------------ drawn ahead
    def _options_look(self) -> str:
        return repr(sorted((k, sorted(v) if isinstance(v, set) else v) for k, v in vars(self.options).items()))

    def build_ahead(self, draft, like: ResultItem | None) -> ResultItem:
        """Build a run's fibres before its result reaches the scene, in place of the result ``like``.

        ``draft`` is the run's :class:`~musclegui.core.model.Decomposition`
        before its trust checks (the runner's ``drafted``): everything the
        view shows of a result but the checks' marks. Those are drawn as the
        result before had them (the same fibre numbers outside the muscle,
        the same areas far from it), which a drag seldom changes. The viewer
        draws it while the checks run and keeps it from the screen until the
        result comes (:meth:`adopt_ahead`) or it is dropped (:meth:`drop_ahead`).
        """
        self.drop_ahead()
        item = ResultItem(kind=RESULT, name="Fibres", decomposition=draft)
        ids = visible_fibres(draft, self.options)
        marks = (np.empty(0, int), [])
        if like is not None:
            item.visible, item.opacity = like.visible, like.opacity
            if like.decomposition is not None:
                old = like.decomposition
                outside = notice_fibres(old, "fibres-outside")
                marks = self._trust_marks(outside[outside < draft.n_fibres], notice_areas(old, "area-far"), draft, ids)
            self.retire_result(like.uid)   # the draft's actors take theirs, as a new result's would
        self.ahead, self._ahead_look, self._ahead_marks = item, self._options_look(), marks
        self.build_result(item)
        return item

    def adopt_ahead(self, item: ResultItem) -> bool | None:
        """Give ``item`` the actors built ahead for its fibres.

        Returns
        -------
        bool or None
            None when nothing was built ahead for it (those actors are
            dropped, and the item is to be built as usual); True when the
            actors show it as they are; False when its trust checks' marks
            were added, so it must be drawn again.
        """
        ahead = self.ahead
        if ahead is None:
            return None
        dec = item.decomposition
        same = (dec is not None and ahead.decomposition is not None and dec.fibres is ahead.decomposition.fibres
                and (item.visible, item.opacity, item.stale) == (ahead.visible, ahead.opacity, False)
                and self._options_look() == self._ahead_look)
        if not same:
            self.drop_ahead()
            return None
        drawn = self._ahead_marks
        self.ahead = self._ahead_look = self._ahead_marks = None
        self.actors[item.uid] = self.actors.pop(ahead.uid, {})
        marks = self._result_marks(dec, visible_fibres(dec, self.options))
        if np.array_equal(marks[0], drawn[0]) and marks[1] == drawn[1]:
            return True
        self.remove(item.uid, only=("outside", "area_far", "area_far_rim"))
        self._build_trust_marks(item, dec, marks)
        return False

    def drop_ahead(self) -> bool:
        """Take the actors built ahead out of view (kept for the next build to reuse); whether there were any."""
        ahead, self.ahead, self._ahead_look, self._ahead_marks = self.ahead, None, None, None
        if ahead is None:
            return False
        self.retire_result(ahead.uid)
        self.clear_legend()
        self.shown_fibres = None
        return True

    def build_result(self, item: ResultItem) -> None:
        if self.ahead is not None and item is not self.ahead:
            self.drop_ahead()          # one result's actors at a time: what was drawn ahead goes
        self.retire_result(item.uid)   # a rebuild (new options) reuses what it can too
        self.clear_legend()
        self.shown_fibres = None
        dec = item.decomposition
        if dec is None or not dec.fibres:
            return
        o = self.options
        full = dec.to_polydata()
        full.cell_data["bend"] = np.maximum(full.cell_data["start_angle"], full.cell_data["end_angle"])
        ids = visible_fibres(dec, o)
        array, title, categorical = COLOUR_BY[o.colour_by]
        if array in ("pennation", "fascicle_length"):
            full.cell_data[array] = architecture_values(dec, array)
        if len(ids):
            # Lines as PolyData (not the UnstructuredGrid extract_cells gives) so the
            # mapper's input is the data itself, countable before any render.
            # All drawn (the usual case, and every live re-run): the data itself, no extraction.
            shown = full if len(ids) == dec.n_fibres else full.extract_cells(ids).extract_surface(algorithm=None)
            self.shown_fibres = shown
            values = full.cell_data[array]
            # The colour bar is added here, not by add_mesh: a reused fibre actor (every run after
            # the first) goes through no add_mesh, and the bar vanished on the second run.
            kw = dict(scalars=array, preference="cell", line_width=o.line_width, pickable=True,
                      show_scalar_bar=False)
            if categorical:
                lo, hi = int(values.min()), int(values.max())
                kw.update(cmap="tab10" if hi - lo < 10 else "turbo", clim=(lo - 0.5, hi + 0.5),
                          n_colors=max(hi - lo + 1, 1))
            elif array == "bend":
                kw.update(cmap="viridis", clim=(0.0, max(float(to_degrees(dec.params.pennation_threshold)),
                                                         float(values.max()))))
            else:
                finite = values[np.isfinite(values)]
                lo, hi = (float(finite.min()), float(finite.max())) if len(finite) else (0.0, 1.0)
                kw.update(cmap="viridis", clim=(lo, hi if hi > lo else lo + 1.0))
            actor = self._add_fibres(item, shown, array, kw)
            if categorical:
                cats, names = category_legend(array, values)
                self._category_legend(title, cats, names, actor.GetMapper().GetLookupTable())
            else:
                self._colour_bar(title, actor, kw["clim"])
        # Overlays follow the layer switches: a hidden layer shows no marks either.
        if o.highlight_exceeding and len(dec.exceeding):
            bad = np.intersect1d(dec.exceeding, ids)
            if len(bad):
                self._add_result(item, "exceeding", many_polylines([dec.fibres[i] for i in bad]),
                                 color=EXCEEDING_COLOUR, line_width=o.line_width + 3, render_lines_as_tubes=True,
                                 pickable=False)
        marks = self._ahead_marks if item is self.ahead else self._result_marks(dec, ids)
        self._build_trust_marks(item, dec, marks)
        self._build_intermediates(item, dec)
        self._build_highlight(item)
        self.restyle(item)
        self.drop_spares()

    @classmethod
    def _result_marks(cls, dec, ids: np.ndarray) -> tuple:
        """What the trust checks' notices of ``dec`` mark: see :meth:`_trust_marks`."""
        return cls._trust_marks(notice_fibres(dec, "fibres-outside"), notice_areas(dec, "area-far"), dec, ids)

    @staticmethod
    def _trust_marks(outside, far, dec, ids: np.ndarray) -> tuple:
        """(fibres marked outside the muscle among the drawn ``ids``, areas marked far that ``dec`` has a mesh for)."""
        meshes = dec.area_meshes or []
        far = [a for a in far if 0 <= a < len(meshes) and meshes[a] is not None and meshes[a].n_points]
        return np.intersect1d(np.asarray(outside, dtype=int), ids), far

    def _build_trust_marks(self, item: ResultItem, dec, marks: tuple) -> None:
        """The marks of the trust checks (fibres outside, areas far: :meth:`_trust_marks`)."""
        o = self.options
        outside, far = marks
        if len(outside):
            self._add_result(item, "outside", many_polylines([dec.fibres[i] for i in outside]),
                             color=OUTSIDE_COLOUR, line_width=o.line_width + 3, render_lines_as_tubes=True,
                             pickable=False)
        if far:
            meshes = [dec.area_meshes[a] for a in far]
            merged = pv.merge(meshes) if len(meshes) > 1 else meshes[0]
            # The rim as thick tubes, the triangles' edges thin, both drawn in front of the area's own
            # patch (lifted towards the viewer) and of the outline: a faint mark under them went unseen.
            rim = merged.extract_feature_edges(boundary_edges=True, feature_edges=False, manifold_edges=False,
                                               non_manifold_edges=False)
            for name, mesh, width, tubes in (("area_far", merged.extract_all_edges(), 2, False),
                                             ("area_far_rim", rim, 8, True)):
                actor = self._add_result(item, name, mesh, color=AREA_FAR_COLOUR, line_width=width,
                                         render_lines_as_tubes=tubes, pickable=False)
                if actor is not None:
                    mapper = actor.GetMapper()
                    mapper.SetResolveCoincidentTopologyToPolygonOffset()
                    mapper.SetRelativeCoincidentTopologyLineOffsetParameters(-4, -4)

    def _build_intermediates(self, item: ResultItem, dec) -> None:
        o = self.options
        grid = np.asarray(dec.top_grid)
        if o.show_top_grid and grid.ndim == 3 and grid.size:
            lines = [grid[i] for i in range(grid.shape[0])] + [grid[:, j] for j in range(grid.shape[1])]
            self._add_result(item, "top_grid", many_polylines(lines), color="#ffe070", line_width=1.5,
                             pickable=False)
        if o.show_normals and grid.ndim == 3 and grid.size:
            normals = np.asarray(dec.slice_normals)
            thick = np.asarray(dec.thickness)
            a = grid.reshape(-1, 3)
            b = (grid + normals[None, :, :] * thick[:, :, None]).reshape(-1, 3)
            self._add_result(item, "normals", segments(a, b), color="#60d0ff", line_width=1.5, pickable=False)
        if o.show_attachment_points and dec.attachment_points:
            pts = [np.asarray(p) for p in dec.attachment_points if len(p)]
            if pts:
                self._add_result(item, "attachment_points", pv.PolyData(np.concatenate(pts)), color="#ffffff",
                                 point_size=5, render_points_as_spheres=True, pickable=False)
        if o.show_splits and dec.splits and grid.ndim == 3:
            a, b = split_segments(dec)
            if len(a):
                self._add_result(item, "splits", segments(a, b), color="#ff3030", line_width=6,
                                 render_lines_as_tubes=True, pickable=False)

    # ----------------------------------------------------------- highlight
    def set_highlight(self, fibres, isolate: bool = False) -> None:
        """Draw some fibres highlighted; with ``isolate`` the other fibres fade out."""
        self.highlighted = np.unique(np.asarray(list(fibres) if fibres is not None else [], dtype=int))
        self.isolated = bool(isolate) and len(self.highlighted) > 0
        item = self.scene.result
        if item is not None:
            self._build_highlight(item)

    def _build_highlight(self, item: ResultItem) -> None:
        self.remove(item.uid, only=("highlight",))
        dec = item.decomposition
        ids = [i for i in self.highlighted if dec is not None and 0 <= i < dec.n_fibres]
        fade = ISOLATE_OPACITY if self.isolated and ids else 1.0
        for name in ("fibres", "exceeding", "outside"):
            actor = self.actors.get(item.uid, {}).get(name)
            if actor is not None:
                actor.GetProperty().SetOpacity(fade)
        if ids:
            self._add(item, "highlight", many_polylines([dec.fibres[i] for i in ids]), color=HIGHLIGHT_COLOUR,
                      line_width=self.options.line_width + 5, render_lines_as_tubes=True, pickable=False)

    def n_visible_fibres(self) -> int:
        """Number of fibre cells currently drawn (0 when hidden)."""
        item = self.scene.result
        if item is None:
            return 0
        actor = self.actors.get(item.uid, {}).get("fibres")
        if actor is None or not actor.GetVisibility() or self.shown_fibres is None:
            return 0
        return int(self.shown_fibres.n_cells)

    def close(self) -> None:
        for actor in self._overlays.values():
            self.plotter.remove_actor(actor, render=False)
        self._overlays.clear()


def split_segments(dec) -> tuple[np.ndarray, np.ndarray]:
    """End points of each detected split on its fibre slice (the engine's split edges)."""
    a = np.array([s.edge_a for s in dec.splits], dtype=float).reshape(-1, 3)
    b = np.array([s.edge_b for s in dec.splits], dtype=float).reshape(-1, 3)
    ok = np.isfinite(a).all(axis=1) & np.isfinite(b).all(axis=1)
    return a[ok], b[ok]
