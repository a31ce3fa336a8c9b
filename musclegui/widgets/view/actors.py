"""Building the 3D view's actors from scene items: the builder that owns them, the meshes and editing markers.

Nothing here reads mouse or keys (that is :mod:`.interaction`); the builder
turns the scene's state plus a few display choices (:class:`~.result_actors.ResultOptions`,
the highlighted fibres, the edited point) into VTK actors on one plotter. It
draws the meshes and the editing markers itself, and has
:class:`~.guide_actors.GuideActors` draw the guides and outlines and
:class:`~.result_actors.ResultActors` the result, into its one actor table.
"""

from __future__ import annotations

import numpy as np
import pyvista as pv

from musclegui.logic.scene import GuideItem, MeshItem, OutlineItem, ResultItem
from . import vtk_classes as vtk
from .guide_actors import GuideActors
from .result_actors import ResultActors, ResultOptions
from .shapes import HANDLE_SIZE, HIGHLIGHT_COLOUR, lighter, segments

#: Editing marker colours (RGB hex): white where the cursor is or a click would place, yellow for the selected point.
HOVER_COLOUR = "#ffffff"
SELECTED_COLOUR = "#ffd400"
PREVIEW_COLOUR = "#ffffff"


class ActorBuilder:
    """Owns every actor of one plotter and builds them from scene items.

    Parameters
    ----------
    plotter : pyvista.Plotter
    scene : Scene
    options : ResultOptions

    Attributes
    ----------
    actors : dict
        uid -> actor name -> actor, of every item drawn (the helpers' too).
    guides : GuideActors
        Builds the guides and outlines, and marks the guides' problems.
    results : ResultActors
        Builds the result; holds its legend, its highlight and the fibres drawn ahead.
    """

    def __init__(self, plotter, scene, options: ResultOptions):
        self.plotter, self.scene, self.options = plotter, scene, options
        self.actors: dict[int, dict[str, vtk.vtkProp]] = {}
        self.edited_item = None          # drawn thicker
        self._overlays: dict[str, vtk.vtkActor] = {}
        self.guides = GuideActors(self)
        self.results = ResultActors(self)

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
        """Take an item's actors out of the renderer: all of them, or those named in ``only``."""
        actors = self.actors.get(uid, {})
        for name in list(actors):
            if only is None or name in only:
                self.plotter.remove_actor(actors.pop(name), render=False)
        if only is None:
            self.actors.pop(uid, None)
            self.guides.forget(uid)

    def add(self, item, name: str, mesh, **kw) -> None:
        """Add ``mesh`` as ``item``'s actor ``name`` (``add_mesh`` keywords), shown as the item is; none if empty."""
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
            self.add(item, "mesh", item.mesh, color=item.colour, opacity=item.opacity, smooth_shading=True,
                     pickable=True, specular=0.2)
        elif isinstance(item, GuideItem):
            self.guides.build_guide(item)
        elif isinstance(item, OutlineItem):
            self.guides.build_outline(item)
        elif isinstance(item, ResultItem):
            self.build_result(item)

    def build_result(self, item: ResultItem) -> None:
        """Build the result's actors (:meth:`ResultActors.build`)."""
        self.results.build(item)

    def resize_guides(self) -> None:
        """Build again the guides built for another scene size (:meth:`GuideActors.resize`)."""
        self.guides.resize()

    @property
    def ahead(self) -> ResultItem | None:
        """The result item of a run's fibres built ahead of its result (:meth:`ResultActors.build_ahead`), or None."""
        return self.results.ahead

    def fibre_actor(self) -> vtk.vtkActor | None:
        """The actor of the result's fibres, or None."""
        return self.results.fibre_actor()

    def n_visible_fibres(self) -> int:
        """Number of fibre cells currently drawn (0 when hidden)."""
        return self.results.n_visible_fibres()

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
        return len(self.results.highlighted) > 0 or "split" in self._overlays

    def overlay_point(self, name: str) -> np.ndarray | None:
        """Where an editing marker is shown, or None when hidden."""
        actor = self._overlays.get(name)
        if actor is None or not actor.GetVisibility():
            return None
        return np.array(actor.GetMapper().GetInput().GetPoint(0))

    def close(self) -> None:
        for actor in self._overlays.values():
            self.plotter.remove_actor(actor, render=False)
        self._overlays.clear()

