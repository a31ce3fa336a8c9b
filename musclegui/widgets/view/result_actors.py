"""The result's actors: its fibres coloured as :class:`ResultOptions` asks, their marks, legend and highlight.

Besides the fibres, a result shows the fibres over the bend threshold, the
trust checks' marks (fibres outside the muscle, areas far from it), the
engine's intermediates on request, a legend or colour bar and the
highlighted fibres. :class:`ResultActors` reuses the previous result's
actors for the next (every live run brings one) and can build a run's
fibres before its result reaches the scene (the drawn-ahead frame).
"""

from __future__ import annotations

import numpy as np
import pyvista as pv

from musclegui.core.angles import to_degrees
from musclegui.core.model import GROUPS
from musclegui.logic.scene import RESULT, ResultItem
from . import vtk_classes as vtk
from .labels import AREA_ARRAY_SIDE, area_label
from .legend import ColourBar, LegendContent, SwatchLegend, colour_bar_content
from .shapes import HIGHLIGHT_COLOUR, many_polylines, segments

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


#: Mark colours (RGB hex): red for fibres over the bend threshold, magenta for what the checks flag.
EXCEEDING_COLOUR = "#ff2060"
OUTSIDE_COLOUR = "#ff00ff"
AREA_FAR_COLOUR = "#ff00ff"
#: Opacity of the other fibres while some are isolated (a warning's fibre).
ISOLATE_OPACITY = 0.08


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


def split_segments(dec) -> tuple[np.ndarray, np.ndarray]:
    """End points of each detected split on its fibre slice (the engine's split edges)."""
    a = np.array([s.edge_a for s in dec.splits], dtype=float).reshape(-1, 3)
    b = np.array([s.edge_b for s in dec.splits], dtype=float).reshape(-1, 3)
    ok = np.isfinite(a).all(axis=1) & np.isfinite(b).all(axis=1)
    return a[ok], b[ok]


class ResultActors:
    """Builds the scene's result's actors into the builder's ``actors``; holds its legend and highlight.

    Parameters
    ----------
    builder : ActorBuilder
        Whose plotter, scene, options and actor table the actors go into.
    """

    def __init__(self, builder):
        self.builder, self.scene, self.options = builder, builder.scene, builder.options
        self.shown_fibres: pv.PolyData | None = None   # the fibre cells currently drawn
        self.highlighted = np.empty(0, int)            # fibres drawn highlighted
        self.isolated = False                          # the others dimmed
        #: The result's actors' styles (name -> style), and those of the result before, kept hidden
        #: in the renderer for the next result to reuse (name -> (style, actor); see _add).
        self._result_styles: dict[str, str] = {}
        self._spare: dict[str, tuple[str, vtk.vtkActor]] = {}
        self.legend: SwatchLegend | ColourBar | None = None   # the legend or colour bar shown
        #: The last legend and the last colour bar built (by class), shown again by an equal result.
        self._corner_kept: dict[type, SwatchLegend | ColourBar] = {}
        #: A run's fibres built before its result reached the scene (build_ahead), as a result item
        #: of their own, and the options they were built with; None when there is none.
        self.ahead: ResultItem | None = None
        self._ahead_look = None
        self._ahead_marks = None   # the checks' marks drawn with it: those of the result it replaces

    # ---------------------------------------------------------- result
    def build(self, item: ResultItem) -> None:
        """Build a result's actors, in the previous result's where their style allows (:meth:`retire`)."""
        if self.ahead is not None and item is not self.ahead:
            self.drop_ahead()          # one result's actors at a time: what was drawn ahead goes
        self.retire(item.uid)      # a rebuild (new options) reuses what it can too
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
                self._add(item, "exceeding", many_polylines([dec.fibres[i] for i in bad]),
                          color=EXCEEDING_COLOUR, line_width=o.line_width + 3, render_lines_as_tubes=True,
                          pickable=False)
        marks = self._ahead_marks if item is self.ahead else self._result_marks(dec, ids)
        self._build_trust_marks(item, dec, marks)
        self._build_intermediates(item, dec)
        self._build_highlight(item)
        self.builder.restyle(item)
        self.drop_spares()

    def _add_fibres(self, item: ResultItem, shown: pv.PolyData, array: str, kw: dict) -> vtk.vtkActor:
        """Show the fibres, reusing the previous result's actor when only the data changed.

        In live mode every run brings a new result; a new actor costs a new
        mapper, lookup table and (on software OpenGL) a much slower frame
        than handing the old actor the new lines. The mapper colours by
        the named cell array, not by whatever array the new data has active:
        that was what turned every fibre one colour on the second run.
        """
        shown.set_active_scalars(array, preference="cell")
        actor = self._add(item, "fibres", shown, **kw)
        mapper = actor.GetMapper()
        mapper.SetScalarModeToUseCellFieldData()
        mapper.SelectColorArray(array)
        mapper.ScalarVisibilityOn()
        return actor

    def _add(self, item: ResultItem, name: str, mesh, **kw) -> vtk.vtkActor | None:
        """:meth:`ActorBuilder.add` for a result's actor: the last result's of that name and style takes the data."""
        if mesh is None or mesh.n_points == 0:
            return None
        # The colour range is not part of the style: bend colouring's range ends at the largest
        # bend, which changes with every live run, and a new actor costs far more than a new range.
        style = repr(sorted((k, v) for k, v in kw.items() if k != "clim"))
        spare = self._spare.pop(name, None)
        if spare is not None and spare[0] == style:
            actor = spare[1]
            self.builder.set_input(actor, mesh)
            if "clim" in kw:
                lo, hi = (float(v) for v in kw["clim"])
                actor.GetMapper().SetScalarRange(lo, hi)
                actor.GetMapper().GetLookupTable().SetRange(lo, hi)
            # What restyle() and the highlight change after a build, back to what the build gives.
            actor.GetProperty().SetOpacity(float(kw.get("opacity", 1.0)))
            actor.SetVisibility(bool(item.visible))
            self.builder.actors.setdefault(item.uid, {})[name] = actor
        else:
            if spare is not None:
                self.builder.plotter.remove_actor(spare[1], render=False)
            self.builder.add(item, name, mesh, **kw)
            actor = self.builder.actors[item.uid][name]
        self._result_styles[name] = style
        return actor

    def retire(self, uid: int) -> None:
        """Hide a result's actors and keep them for the next result (:meth:`_add`).

        In live mode every run brings a new result, removed and added in one
        go. Taking actors out of the renderer and making new ones (mapper,
        lookup table, properties) was half of each result's time before its
        frame on two_head; handing the old actors the new data costs a
        fraction of that. What the next result does not reuse goes at
        :meth:`drop_spares`.
        """
        for name, actor in self.builder.actors.pop(uid, {}).items():
            style = self._result_styles.pop(name, None)
            old = self._spare.pop(name, None)
            if old is not None:
                self.builder.plotter.remove_actor(old[1], render=False)
            if style is None:
                self.builder.plotter.remove_actor(actor, render=False)
            else:
                actor.SetVisibility(False)
                self._spare[name] = (style, actor)
        self._result_styles.clear()

    def drop_spares(self) -> None:
        """Take the kept actors of a replaced result that nothing reused out of the renderer."""
        for _, actor in self._spare.values():
            self.builder.plotter.remove_actor(actor, render=False)
        self._spare.clear()

    def fibre_actor(self) -> vtk.vtkActor | None:
        """The actor of the result's fibres, or None."""
        item = self.scene.result
        return self.builder.actors.get(item.uid, {}).get("fibres") if item is not None else None

    def n_visible_fibres(self) -> int:
        """Number of fibre cells currently drawn (0 when hidden)."""
        item = self.scene.result
        if item is None:
            return 0
        actor = self.builder.actors.get(item.uid, {}).get("fibres")
        if actor is None or not actor.GetVisibility() or self.shown_fibres is None:
            return 0
        return int(self.shown_fibres.n_cells)

    # ----------------------------------------------------------- marks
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
            self._add(item, "outside", many_polylines([dec.fibres[i] for i in outside]),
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
                actor = self._add(item, name, mesh, color=AREA_FAR_COLOUR, line_width=width,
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
            self._add(item, "top_grid", many_polylines(lines), color="#ffe070", line_width=1.5,
                      pickable=False)
        if o.show_normals and grid.ndim == 3 and grid.size:
            normals = np.asarray(dec.slice_normals)
            thick = np.asarray(dec.thickness)
            a = grid.reshape(-1, 3)
            b = (grid + normals[None, :, :] * thick[:, :, None]).reshape(-1, 3)
            self._add(item, "normals", segments(a, b), color="#60d0ff", line_width=1.5, pickable=False)
        if o.show_attachment_points and dec.attachment_points:
            pts = [np.asarray(p) for p in dec.attachment_points if len(p)]
            if pts:
                self._add(item, "attachment_points", pv.PolyData(np.concatenate(pts)), color="#ffffff",
                          point_size=5, render_points_as_spheres=True, pickable=False)
        if o.show_splits and dec.splits and grid.ndim == 3:
            a, b = split_segments(dec)
            if len(a):
                self._add(item, "splits", segments(a, b), color="#ff3030", line_width=6,
                          render_lines_as_tubes=True, pickable=False)

    # ---------------------------------------------------------- legend
    def clear_legend(self) -> None:
        if self.legend is not None:
            self.builder.plotter.renderer.RemoveViewProp(self.legend.actor)
            self.legend = None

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
        self.legend = kept
        self.builder.plotter.renderer.AddViewProp(kept.actor)

    # ------------------------------------------------------- highlight
    def set_highlight(self, fibres, isolate: bool = False) -> None:
        """Draw some fibres highlighted; with ``isolate`` the other fibres fade out."""
        self.highlighted = np.unique(np.asarray(list(fibres) if fibres is not None else [], dtype=int))
        self.isolated = bool(isolate) and len(self.highlighted) > 0
        item = self.scene.result
        if item is not None:
            self._build_highlight(item)

    def _build_highlight(self, item: ResultItem) -> None:
        self.builder.remove(item.uid, only=("highlight",))
        dec = item.decomposition
        ids = [i for i in self.highlighted if dec is not None and 0 <= i < dec.n_fibres]
        fade = ISOLATE_OPACITY if self.isolated and ids else 1.0
        for name in ("fibres", "exceeding", "outside"):
            actor = self.builder.actors.get(item.uid, {}).get(name)
            if actor is not None:
                actor.GetProperty().SetOpacity(fade)
        if ids:
            self.builder.add(item, "highlight", many_polylines([dec.fibres[i] for i in ids]),
                             color=HIGHLIGHT_COLOUR, line_width=self.options.line_width + 5,
                             render_lines_as_tubes=True, pickable=False)

    # ----------------------------------------------------- drawn ahead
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
            self.retire(like.uid)   # the draft's actors take theirs, as a new result's would
        self.ahead, self._ahead_look, self._ahead_marks = item, self._options_look(), marks
        self.build(item)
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
        self.builder.actors[item.uid] = self.builder.actors.pop(ahead.uid, {})
        marks = self._result_marks(dec, visible_fibres(dec, self.options))
        if np.array_equal(marks[0], drawn[0]) and marks[1] == drawn[1]:
            return True
        self.builder.remove(item.uid, only=("outside", "area_far", "area_far_rim"))
        self._build_trust_marks(item, dec, marks)
        return False

    def drop_ahead(self) -> bool:
        """Take the actors built ahead out of view (kept for the next build to reuse); whether there were any."""
        ahead, self.ahead, self._ahead_look, self._ahead_marks = self.ahead, None, None, None
        if ahead is None:
            return False
        self.retire(ahead.uid)
        self.clear_legend()
        self.shown_fibres = None
        return True
