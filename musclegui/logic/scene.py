"""The scene: a Qt-free model of what is loaded, emitting signals on every change.

The signals are :mod:`psygnal` signals (plain-Python callbacks with Qt's
``connect``/``emit``/``disconnect`` spelling), so the logic layer and its
tests run without Qt while the widgets connect to them exactly as to Qt
signals (see docs/decisions.md, "gui-logic"). Widgets never change each
other; they change the scene (through undoable commands) and observe its
signals. The viewer renders from it, the panels
list it, and :meth:`Scene.to_case` turns it into the engine's
:class:`~musclegui.core.model.MuscleCase`.
"""

from __future__ import annotations

import itertools
import weakref
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path

import numpy as np
import pyvista as pv
from psygnal import Signal

from musclegui.core.cache import mesh_arrays, same_bytes
from musclegui.core.io.case_settings import AREA_KEYS
from musclegui.core.method.lines import is_line
from musclegui.core.model import AttachmentArea, Decomposition, MuscleCase, Side

MUSCLE, BONE, GUIDE, OUTLINE, RESULT = "muscle", "bone", "guide", "outline", "result"

_uids = itertools.count(1)

#: Default colours per kind (RGB in [0, 1]).
DEFAULT_COLOURS = {
    MUSCLE: (0.85, 0.45, 0.42),
    BONE: (0.92, 0.89, 0.80),
    GUIDE: (0.10, 0.75, 0.95),
    OUTLINE: (0.20, 0.85, 0.30),
    RESULT: (1.0, 1.0, 1.0),
}
DEFAULT_OPACITY = {MUSCLE: 0.35, BONE: 1.0, GUIDE: 1.0, OUTLINE: 1.0, RESULT: 1.0}
_GUIDE_PALETTE = [(0.10, 0.75, 0.95), (0.95, 0.75, 0.10), (0.60, 0.40, 0.95), (0.10, 0.90, 0.60),
                  (0.95, 0.40, 0.70), (0.55, 0.85, 0.20)]


@dataclass(eq=False)
class SceneItem:
    """Something shown in the view and listed in the data tree.

    Attributes
    ----------
    kind : str
        One of ``muscle``, ``bone``, ``guide``, ``outline``, ``result``.
    name : str
    colour : tuple of float
    opacity : float
    visible : bool
    uid : int
        Unique, stable identity (actors and tree rows are keyed by it).
    """

    kind: str
    name: str = ""
    colour: tuple = None
    opacity: float = None
    visible: bool = True
    uid: int = field(default_factory=lambda: next(_uids))

    def __post_init__(self):
        if self.colour is None:
            self.colour = DEFAULT_COLOURS[self.kind]
        if self.opacity is None:
            self.opacity = DEFAULT_OPACITY[self.kind]

    def style(self) -> dict:
        return {"name": self.name, "colour": list(self.colour), "opacity": self.opacity, "visible": self.visible}


@dataclass(eq=False)
class MeshItem(SceneItem):
    """The muscle or a bone."""

    mesh: pv.PolyData = None
    path: Path | None = None


def _no_labels() -> list:
    return []


def _no_flags() -> np.ndarray:
    return np.zeros(0, bool)


@dataclass(eq=False)
class PointsItem(SceneItem):
    """Something made of control points (a guide or an outline), with per-point flags.

    Attributes
    ----------
    points : (k, 3) ndarray
    point_labels : list of str
        A label per point ("" when none), as Slicer's Markups show them.
    point_locked : (k,) bool ndarray
        Locked points cannot be dragged or deleted in the view.
    point_visible : (k,) bool ndarray
        Hidden points are not drawn (they still shape the line).

    The three lists always have one entry per point: :meth:`Scene.set_points`
    keeps them aligned when points are inserted or deleted.
    """

    points: np.ndarray = field(default_factory=lambda: np.empty((0, 3)))
    point_labels: list = field(default_factory=_no_labels)
    point_locked: np.ndarray = field(default_factory=_no_flags)
    point_visible: np.ndarray = field(default_factory=_no_flags)

    def __post_init__(self):
        super().__post_init__()
        self.points = np.asarray(self.points, float).reshape(-1, 3)
        fit_point_attributes(self, self.points)

    def is_locked(self, i: int) -> bool:
        return bool(0 <= i < len(self.point_locked) and self.point_locked[i])


def fit_point_attributes(item: PointsItem, old_points: np.ndarray) -> None:
    """Re-align the per-point labels and flags after ``item.points`` replaced ``old_points``.

    Same count: kept index by index (a drag moved a point). Otherwise each new
    point takes the attributes of the old point at exactly the same place
    (an insert or delete leaves the others where they were); new points get
    the defaults.
    """
    new = item.points
    n, old_n = len(new), len(item.point_locked)
    if len(item.point_labels) == n and old_n == n and len(item.point_visible) == n:
        return
    labels, locked, visible = [""] * n, np.zeros(n, bool), np.ones(n, bool)
    old = np.asarray(old_points, float).reshape(-1, 3)
    if len(old) == old_n and old_n and n:
        same = np.all(np.isclose(new[:, None, :], old[None, :, :], rtol=0, atol=1e-12), axis=2)
        hit = same.any(axis=1)
        src = np.argmax(same, axis=1)
        old_labels = list(item.point_labels) + [""] * (old_n - len(item.point_labels))
        for i in np.flatnonzero(hit):
            labels[i] = old_labels[src[i]]
        locked[hit] = item.point_locked[src[hit]]
        if len(item.point_visible) == old_n:
            visible[hit] = item.point_visible[src[hit]]
    item.point_labels, item.point_locked, item.point_visible = labels, locked, visible


@dataclass(eq=False)
class GuideItem(PointsItem):
    """A guide fibre: ordered points on the muscle surface, START to END."""

    path: Path | None = None


@dataclass(eq=False)
class OutlineItem(PointsItem):
    """An attachment area: an outline ring on a bone and its cut-out patch.

    Attributes
    ----------
    side : Side
    bone : MeshItem or None
    points : (k, 3) ndarray
        The ring (implicitly closed once :attr:`closed` is set).
    closed : bool
        The user finished the ring; the area is cut from then on.
    area : pyvista.PolyData or None
        The cut-out patch (or one read from a case folder).
    fallback : bool
        The ring could not be cut; :attr:`area` is the triangulated outline.
    reason : str or None
        Why the fallback was used, or why there is no area.
    share : float or None
        Share of its side's fibres asked for (``case.json``); None: by its surface.
    line : bool or None
        A line attachment (True), a ring (False), or decided by its shape (None);
        for a line, :attr:`closed` means that placing its points is finished.
    band_width : float or None
        Width of a line attachment's band (mm); None: the parameters' default.
    """

    side: Side = Side.START
    bone: MeshItem | None = None
    closed: bool = False
    share: float | None = None
    line: bool | None = None
    band_width: float | None = None

    @property
    def along_line(self) -> bool:
        """Attached along a line: it says so, or, left to its shape, its finished outline is far thinner than long."""
        if self.line is not None:
            return bool(self.line)
        return self.closed and is_line(self.points, self.bone.mesh if self.bone is not None else None, None)
    area: pv.PolyData | None = None
    fallback: bool = False
    reason: str | None = None
    area_from_file: bool = False


@dataclass(eq=False)
class ResultItem(SceneItem):
    """The last decomposition.

    Attributes
    ----------
    decomposition : Decomposition
    stale : bool
        The case was edited since this result was computed (Live off): the
        viewer greys it and the status says it is out of date.
    from_file : bool
        Read back from a saved project rather than computed in this session.
    """

    decomposition: Decomposition = None
    stale: bool = False
    from_file: bool = False


class Change(str, Enum):
    """What :attr:`Scene.itemChanged` says changed about an item.

    A ``str`` enum, so a member equals its name's value (``Change.POINTS == "points"``),
    but subscribers name the member: a typo is an AttributeError, not a branch never taken.
    """

    #: The points were committed (an edit, an undo).
    POINTS = "points"
    #: The points are being dragged (not committed, not undoable).
    PREVIEW = "preview"
    #: Per-point labels, locks or visibility.
    POINT_ATTRIBUTES = "point_attributes"
    #: The result went out of date or became current.
    STALE = "stale"
    #: An outline's cut area was replaced.
    AREA = "area"
    #: An outline's line/ring setting or share.
    SETTINGS = "settings"
    #: Colour, opacity or visibility.
    STYLE = "style"
    NAME = "name"


class Scene:
    """Everything loaded, in order, with change signals.

    Signals
    -------
    itemAdded(item), itemRemoved(item)
    itemChanged(item, what)
        ``what`` is a :class:`Change`.
    orderChanged()
        The guide order changed.
    cleared()
    edited()
        Anything that changes the case (not mere styling): the live run and
        autosave listen to it.
    """

    itemAdded = Signal(object)
    itemRemoved = Signal(object)
    itemChanged = Signal(object, Change)
    orderChanged = Signal()
    cleared = Signal()
    edited = Signal()

    def __init__(self):
        self.items: list[SceneItem] = []
        self.folder: Path | None = None
        self.space: str | None = None
        #: The case's line of action (case.json), kept for the runs' architecture figures.
        self.line_of_action: np.ndarray | None = None
        # Worker copies of meshes, reused while a mesh is unchanged (see _snapshot).
        self._snapshots: dict[int, tuple] = {}

    # ----------------------------------------------------------------- queries
    def of_kind(self, kind: str) -> list:
        return [it for it in self.items if it.kind == kind]

    @property
    def muscle(self) -> MeshItem | None:
        found = self.of_kind(MUSCLE)
        return found[0] if found else None

    @property
    def bones(self) -> list[MeshItem]:
        return self.of_kind(BONE)

    @property
    def guides(self) -> list[GuideItem]:
        return self.of_kind(GUIDE)

    @property
    def outlines(self) -> list[OutlineItem]:
        return self.of_kind(OUTLINE)

    @property
    def result(self) -> ResultItem | None:
        found = self.of_kind(RESULT)
        return found[0] if found else None

    def by_uid(self, uid: int) -> SceneItem | None:
        for it in self.items:
            if it.uid == uid:
                return it
        return None

    def __contains__(self, item) -> bool:
        return any(it is item for it in self.items)

    # ----------------------------------------------------------------- changes
    def add(self, item: SceneItem, index: int | None = None) -> SceneItem:
        """Add an item. ``index`` is its position among the items of its kind."""
        if item.kind == MUSCLE and self.muscle is not None:
            self.remove(self.muscle)
        if item.kind == RESULT and self.result is not None:
            self.remove(self.result)
        same = self.of_kind(item.kind)
        if index is None or index >= len(same):
            self.items.append(item)
        else:
            self.items.insert(self.items.index(same[max(index, 0)]), item)
        self._announce(self.itemAdded, item)
        return item

    def _announce(self, signal, item: SceneItem) -> None:
        """Emit an add/remove signal and what follows from it (guide order, an edit)."""
        signal.emit(item)
        if item.kind == GUIDE:
            self.orderChanged.emit()
        if item.kind != RESULT:
            self.edited.emit()

    def remove(self, item: SceneItem) -> int:
        """Remove an item; returns its former index among its kind."""
        index = self.index_in_kind(item)
        # A removed bone stays referenced by its outlines, so that undo restores them whole.
        self.items = [it for it in self.items if it is not item]
        self._announce(self.itemRemoved, item)
        return index

    def index_in_kind(self, item: SceneItem) -> int:
        return next(i for i, it in enumerate(self.of_kind(item.kind)) if it is item)

    def set_points(self, item, points) -> None:
        old = item.points
        item.points = np.asarray(points, dtype=float).reshape(-1, 3).copy()
        fit_point_attributes(item, old)
        self.itemChanged.emit(item, Change.POINTS)
        self.edited.emit()

    def preview_points(self, item, points) -> None:
        """Show points during a drag without counting it as an edit (the drop does)."""
        item.points = np.asarray(points, dtype=float).reshape(-1, 3).copy()
        self.itemChanged.emit(item, Change.PREVIEW)

    def set_point_attributes(self, item: PointsItem, labels=None, locked=None, visible=None) -> None:
        """Replace the per-point labels and flags (each one entry per point)."""
        n = len(item.points)
        for name, value in (("labels", labels), ("locked", locked), ("visible", visible)):
            if value is not None and len(value) != n:
                raise ValueError(f"{item.name}: {len(value)} point {name} for {n} points")
        if labels is not None:
            item.point_labels = [str(v) for v in labels]
        if locked is not None:
            item.point_locked = np.asarray(locked, bool).copy()
        if visible is not None:
            item.point_visible = np.asarray(visible, bool).copy()
        self.itemChanged.emit(item, Change.POINT_ATTRIBUTES)

    def set_stale(self, stale: bool) -> None:
        """Mark the result out of date (or current again)."""
        res = self.result
        if res is not None and res.stale != bool(stale):
            res.stale = bool(stale)
            self.itemChanged.emit(res, Change.STALE)

    def set_area(self, item: OutlineItem, area, fallback=False, reason=None, from_file=False) -> None:
        item.area, item.fallback, item.reason, item.area_from_file = area, fallback, reason, from_file
        self.itemChanged.emit(item, Change.AREA)

    def set_area_settings(self, item: OutlineItem, **settings) -> None:
        """Set an area's ``share``, ``line`` or ``band_width`` (None for each: the default)."""
        for key, value in settings.items():
            if key not in AREA_KEYS:
                raise TypeError(f"an area has no setting {key!r}")
            setattr(item, key, value)
        self.itemChanged.emit(item, Change.SETTINGS)
        self.edited.emit()

    def set_closed(self, item: OutlineItem, closed: bool) -> None:
        item.closed = closed
        self.itemChanged.emit(item, Change.POINTS)
        self.edited.emit()

    def set_style(self, item, *, colour=None, opacity=None, visible=None) -> None:
        if colour is not None:
            item.colour = tuple(float(c) for c in colour)
        if opacity is not None:
            item.opacity = float(opacity)
        if visible is not None:
            item.visible = bool(visible)
        self.itemChanged.emit(item, Change.STYLE)

    def rename(self, item, name: str) -> None:
        item.name = name
        self.itemChanged.emit(item, Change.NAME)

    def reorder_guides(self, order: list[GuideItem]) -> None:
        """Put the guides in the given order (a permutation of :attr:`guides`)."""
        assert sorted(g.uid for g in order) == sorted(g.uid for g in self.guides)
        slots = [i for i, it in enumerate(self.items) if it.kind == GUIDE]
        for slot, guide in zip(slots, order):
            self.items[slot] = guide
        self.orderChanged.emit()
        self.edited.emit()

    def set_result(self, decomposition: Decomposition | None, from_file: bool = False) -> ResultItem | None:
        if decomposition is None:
            if self.result is not None:
                self.remove(self.result)
            return None
        old = self.result
        item = ResultItem(kind=RESULT, name="Fibres", decomposition=decomposition, from_file=from_file)
        if old is not None:
            item.visible, item.opacity = old.visible, old.opacity
        self.add(item)
        return item

    def clear(self) -> None:
        for it in list(self.items):
            self.remove(it)
        self.folder = None
        self.space = None
        self.line_of_action = None
        self.cleared.emit()

    # ------------------------------------------------------------ engine glue
    def next_guide_colour(self) -> tuple:
        return _GUIDE_PALETTE[len(self.guides) % len(_GUIDE_PALETTE)]

    def _snapshot(self, mesh: pv.PolyData) -> pv.PolyData:
        """A copy of ``mesh`` for the worker, the same copy as long as the mesh is unchanged.

        Handing the engine the same object run after run lets its caches (the
        muscle's locator, the validation, the attachment-point maps) hit in
        live mode; a fresh copy every run made them miss.
        """
        # The copy is compared with the mesh byte for byte (~14x quicker than hashing the muscle,
        # and exact): a mesh edited in place since gets a new copy. The mesh is referenced weakly,
        # so a new mesh that took a dead one's id is not mistaken for it.
        cache = self._snapshots
        hit = cache.get(id(mesh))
        if hit is None or hit[0]() is not mesh or not same_bytes(mesh_arrays(mesh), mesh_arrays(hit[1])):
            hit = (weakref.ref(mesh), mesh.copy())
            cache[id(mesh)] = hit
            if len(cache) > 64:
                cache.pop(next(iter(cache)))
        return hit[1]

    def to_case(self) -> MuscleCase:
        """The scene as the engine's input (copies, so a running worker is safe).

        Outlines that are not closed are left out; areas already cut (or read
        from a file) are passed on so the engine does not cut them again.
        """
        muscle = self.muscle
        case = MuscleCase(
            muscle=self._snapshot(muscle.mesh) if muscle is not None else pv.PolyData(),
            guides=[g.points.copy() for g in self.guides if len(g.points)],
            folder=self.folder,
            space=self.space,
            muscle_path=muscle.path if muscle is not None else None,
            line_of_action=None if self.line_of_action is None else self.line_of_action.copy(),
        )
        counters = {Side.START: 0, Side.END: 0}
        for o in self.outlines:
            has_ring = o.closed and len(o.points) >= (2 if o.line else 3)
            if not has_ring and o.area is None:
                continue
            index = counters[o.side]
            counters[o.side] += 1
            case.areas.append(AttachmentArea(
                side=o.side, index=index,
                bone=self._snapshot(o.bone.mesh) if o.bone is not None else None,
                outline=o.points.copy() if has_ring else None,
                area=self._snapshot(o.area) if o.area is not None else None,
                name=o.name, share=o.share, line=o.line, band_width=o.band_width,
            ))
        return case

    def load_case(self, case: MuscleCase) -> None:
        """Replace the scene's contents with a loaded case."""
        self.clear()
        self.folder, self.space = case.folder, case.space
        self.line_of_action = None if case.line_of_action is None else np.array(case.line_of_action, dtype=float)
        self.add(MeshItem(kind=MUSCLE, name=_stem(case.muscle_path, "Muscle"), mesh=case.muscle,
                          path=case.muscle_path))
        for i, pts in enumerate(case.guides):
            path = case.guide_paths[i] if i < len(case.guide_paths) else None
            self.add(GuideItem(kind=GUIDE, name=f"Guide {i}", colour=self.next_guide_colour(),
                               points=np.asarray(pts, float), path=path))
        bones: dict = {}
        for a in case.areas:
            bone_item = None
            if a.bone is not None:
                key = id(a.bone) if a.bone_path is None else str(a.bone_path)
                bone_item = bones.get(key)
                if bone_item is None:
                    # The same bone file may carry areas of both sides; show it once.
                    bone_item = self._find_same_bone(a.bone, bones)
                if bone_item is None:
                    bone_item = self.add(MeshItem(kind=BONE, name=_stem(a.bone_path, f"Bone {len(bones)}"),
                                                  mesh=a.bone, path=a.bone_path))
                bones[key] = bone_item
            item = OutlineItem(kind=OUTLINE, name=a.name or f"{a.side.name} area {a.index}", side=a.side,
                               bone=bone_item,
                               points=np.asarray(a.outline, float) if a.outline is not None else np.empty((0, 3)),
                               closed=a.outline is not None, area=a.area, area_from_file=a.area is not None,
                               share=a.share, line=a.line, band_width=a.band_width,
                               colour=(0.20, 0.85, 0.30) if a.side is Side.START else (0.95, 0.55, 0.15))
            self.add(item)

    @staticmethod
    def _find_same_bone(mesh, bones: dict):
        for item in bones.values():
            if item.mesh.n_points == mesh.n_points and item.mesh.n_cells == mesh.n_cells and np.array_equal(
                    np.asarray(item.mesh.points), np.asarray(mesh.points)):
                return item
        return None


def _stem(path, default: str) -> str:
    return Path(path).stem if path else default
